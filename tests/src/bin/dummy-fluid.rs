//! A dummy pressure "fluid" participant (tests of the coupled pipeline).
use clap::{Parser, Subcommand};
use fsi_tests::dummy::{DummyArgs, PressureFluid, main_of};

/// A dummy pressure "fluid" participant (tests of the coupled pipeline).
#[derive(Parser)]
#[command(name = "dummy-fluid", version)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Join the coupled run named by FSI_RUN_ID.
    Couple(DummyArgs),
}

fn main() -> std::process::ExitCode {
    let Cmd::Couple(args) = Cli::parse().command;
    main_of(|c, a| Box::new(PressureFluid::new(c, a)), args)
}
