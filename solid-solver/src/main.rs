//! `solid-solver`: standalone runs, verification and benchmark of the St. Venant–Kirchhoff
//! solid (paper section 2.4).
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// St. Venant-Kirchhoff total-Lagrangian solid solver for the floating ice sheet.
#[derive(Parser)]
#[command(version)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a case folder standalone under its prescribed loads ([solid] of CASE_DIR/case.toml).
    Run {
        /// Folder holding case.toml.
        case_dir: PathBuf,
        /// Output folder (default results/solid/<case folder name>).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Run the verification cases and write a JSON list of entries.
    Verify {
        /// Output JSON file.
        #[arg(long)]
        out: PathBuf,
        /// Coarser meshes and a shorter CSM3 (a minute instead of several).
        #[arg(long)]
        quick: bool,
        /// Folder of the case files (holds verify/csm1, verify/csm3).
        #[arg(long)]
        cases: Option<PathBuf>,
    },
    /// Time one implicit step of the 100 x 4 ice mesh and write a JSON object.
    Bench {
        /// Output JSON file.
        #[arg(long)]
        out: PathBuf,
        /// Steps run before timing (to reach a deformed, moving state).
        #[arg(long, default_value_t = 200)]
        warmup: usize,
        /// Timed steps.
        #[arg(long, default_value_t = 200)]
        steps: usize,
    },
}

type BoxError = Box<dyn std::error::Error + Send + Sync>;

fn run(cli: Cli) -> Result<(), BoxError> {
    // Two cores shared by everyone: the sparse factorizations run sequentially.
    faer::set_global_parallelism(faer::Par::Seq);
    match cli.command {
        Cmd::Run { case_dir, out } => {
            let out = out.unwrap_or_else(|| {
                let name = case_dir
                    .file_name()
                    .map(|n| n.to_string_lossy().to_string())
                    .unwrap_or_else(|| "case".into());
                PathBuf::from("results/solid").join(name)
            });
            let s = solid_solver::run::run_case(&case_dir, &out)?;
            tracing::info!(
                "finished: {} steps, {} Newton iterations, t = {:.6e}; wrote {}",
                s.steps,
                s.newton_iterations,
                s.time,
                s.out.display()
            );
        }
        Cmd::Verify { out, quick, cases } => {
            let sizes = if quick {
                solid_solver::verify::Sizes::quick()
            } else {
                solid_solver::verify::Sizes::full()
            };
            let cases = cases.unwrap_or_else(solid_solver::verify::default_cases_dir);
            let report = solid_solver::verify::run_all(&out, &cases, sizes)?;
            for e in report.entries() {
                println!(
                    "{:<16} {:<26} {:>14} {:>14} {}",
                    e.case,
                    e.quantity,
                    e.value.map_or("null".into(), |v| format!("{v:.6e}")),
                    e.reference.map_or("-".into(), |v| format!("{v:.6e}")),
                    e.unit
                );
            }
        }
        Cmd::Bench { out, warmup, steps } => {
            let r = solid_solver::bench::run(warmup, steps)?;
            println!(
                "solid bench: {} DOFs, step_ms median {:.3} (min {:.3}, max {:.3}), Newton \
                 iterations {:.2} per step (max {})",
                r.dofs,
                r.step_ms_median,
                r.step_ms_min,
                r.step_ms_max,
                r.newton_iterations,
                r.newton_iterations_max
            );
            ipc_schema::report::write_json(&out, &r)?;
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    ipc_schema::logging::init();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("solid-solver: error: {e}");
            ExitCode::FAILURE
        }
    }
}
