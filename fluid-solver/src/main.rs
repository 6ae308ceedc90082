use clap::{Parser, Subcommand};
use fluid_solver::verify;
use std::path::PathBuf;
use std::process::ExitCode;

/// Two-phase (VOF) incompressible finite-volume numerical wave tank on a moving body-fitted mesh (library and participant executable).
#[derive(Parser)]
#[command(version)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run the verification cases and write their entries to a JSON file.
    Verify {
        /// Output file (results/verify/fluid.json).
        #[arg(long)]
        out: PathBuf,
        /// Only the short cases (long ones are skipped and get no entry).
        #[arg(long)]
        quick: bool,
        /// Only these cases (comma-separated: cavity_re100, cavity_re1000, dam_break,
        /// still_water, moving_mesh_gcl, forced_heave).
        #[arg(long)]
        only: Option<String>,
        /// Folder of the verification cases.
        #[arg(long, default_value = "cases/verify")]
        cases: PathBuf,
    },
    /// Run one case folder (its `case.toml`) and print the results.
    Run {
        /// Case folder or case.toml.
        case: PathBuf,
    },
}

fn main() -> ExitCode {
    ipc_schema::logging::init();
    let cli = Cli::parse();
    let r = match cli.command {
        Cmd::Verify {
            out,
            quick,
            cases,
            only,
        } => verify::run_all(&out, quick, &cases, only.as_deref()),
        Cmd::Run { case } => verify::run_case(&case),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("fluid-solver: {e}");
            ExitCode::FAILURE
        }
    }
}
