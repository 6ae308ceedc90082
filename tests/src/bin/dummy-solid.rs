//! A dummy linear-spring "solid" participant (tests of the coupled pipeline).
use clap::{Parser, Subcommand};
use fsi_tests::dummy::{DummyArgs, SpringSolid, main_of};

/// A dummy linear-spring "solid" participant (tests of the coupled pipeline).
#[derive(Parser)]
#[command(name = "dummy-solid", version)]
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
    main_of(|c, a| Box::new(SpringSolid::new(c, a)), args)
}
