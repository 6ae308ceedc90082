//! `fsi`: the one entry point (started by the `./fsi` script at the repository root, which
//! builds the workspace first).
//!
//! * `fsi verify <area>` and `fsi bench <area>` hand over to the executable that owns the
//!   area, which writes `results/verify/<area>.json` or `results/bench/<area>.json`.
//! * `fsi run [CASE]` starts the three participants of a coupled run.

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::{Command, ExitCode};

#[derive(Parser)]
#[command(
    name = "fsi",
    version,
    about = "Wave-ice fluid-structure co-simulation: run, verify, benchmark"
)]
struct Cli {
    /// Folder under which `verify/`, `bench/` and run folders are written.
    #[arg(long, global = true, default_value = "results")]
    results: PathBuf,
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a coupled case as three processes (fluid, solid, coupler) under supervision;
    /// results in <results>/<case>/<run-id>/.
    Run {
        /// Case folder holding case.toml (default: the built-in demo, cases/case19).
        case: Option<PathBuf>,
    },
    /// Run the verification cases of one area and write results/verify/<area>.json.
    Verify {
        /// One of: solid, beam, fluid, coupling, theory.
        area: String,
        /// Further arguments for the area's executable (e.g. `--quick`).
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Run the benchmark of one area and write results/bench/<area>.json.
    Bench {
        /// One of: solid, fluid, coupling.
        area: String,
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Analyse a finished run folder: R, T, overwash depth, vibration amplitudes, plots.
    Analyse {
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Linear thin-plate theory for a case: R, T, plate displacement, wavelengths.
    Theory {
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
}

/// Which executable owns each verification/benchmark area.
const AREAS: &[(&str, &str)] = &[
    ("solid", "solid-solver"),
    ("beam", "beam-solver"),
    ("fluid", "fluid-solver"),
    ("coupling", "coupler"),
    ("theory", "wave-analysis"),
];

fn owner(area: &str) -> Result<&'static str, String> {
    AREAS
        .iter()
        .find(|(a, _)| *a == area)
        .map(|(_, exe)| *exe)
        .ok_or_else(|| {
            let names: Vec<_> = AREAS.iter().map(|(a, _)| *a).collect();
            format!("unknown area '{area}'; allowed: {}", names.join(", "))
        })
}

/// The sibling executable `name` in the folder of this one.
fn sibling(name: &str) -> Result<PathBuf, String> {
    let here = std::env::current_exe().map_err(|e| format!("cannot locate fsi executable: {e}"))?;
    Ok(here.with_file_name(name))
}

/// Runs `<exe> <verb> [args...]` and maps its exit status.
fn pass_through(exe_name: &str, verb: &str, args: &[String]) -> Result<ExitCode, String> {
    let exe = sibling(exe_name)?;
    let status = Command::new(&exe)
        .arg(verb)
        .args(args)
        .status()
        .map_err(|e| format!("cannot start {}: {e}", exe.display()))?;
    if status.success() {
        Ok(ExitCode::SUCCESS)
    } else {
        Err(format!("{exe_name} {verb} failed ({status})"))
    }
}

/// Runs `<owner> <verb> --out <results>/<verb>/<area>.json [args...]` from the folder of this
/// executable and returns its exit status.
fn delegate(
    verb: &str,
    area: &str,
    args: &[String],
    results: &std::path::Path,
) -> Result<ExitCode, String> {
    let exe_name = owner(area)?;
    let exe = sibling(exe_name)?;
    let out = results.join(verb).join(format!("{area}.json"));
    let status = Command::new(&exe)
        .arg(verb)
        .arg("--out")
        .arg(&out)
        .args(args)
        .status()
        .map_err(|e| format!("cannot start {}: {e}", exe.display()))?;
    if status.success() {
        eprintln!("fsi: wrote {}", out.display());
        Ok(ExitCode::SUCCESS)
    } else {
        Err(format!(
            "{exe_name} {verb} failed ({status}); entries written so far are in {}",
            out.display()
        ))
    }
}

/// `fsi run [CASE]`.
fn run(case: Option<&std::path::Path>, results: &std::path::Path) -> Result<ExitCode, String> {
    let case_dir = case
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("cases/case19"));
    let case_dir = if case_dir.is_file() {
        case_dir.parent().map(PathBuf::from).unwrap_or_default()
    } else {
        case_dir
    };
    if !case_dir.join("case.toml").is_file() {
        return Err(format!("{} holds no case.toml", case_dir.display()));
    }
    let exe_dir = sibling("fsi")?
        .parent()
        .map(PathBuf::from)
        .ok_or("cannot locate the folder of the fsi executable")?;
    let options = coupler::supervisor::RunOptions {
        case_dir,
        results: results.to_path_buf(),
        exe_dir,
    };
    match coupler::supervisor::run(&options) {
        // A case that carries an `analysis.toml` is analysed at once (R, T, overwash,
        // vibration amplitudes into RUN/analysis/); the run's own results stay either way.
        Ok(run_dir) if run_dir.join("case").join("analysis.toml").is_file() => {
            let dir = run_dir.display().to_string();
            eprintln!("[fsi] analysing {dir} (case/analysis.toml)");
            pass_through("wave-analysis", "analyse", std::slice::from_ref(&dir))
                .map_err(|e| format!("the run finished ({dir}) but its analysis failed: {e}"))
        }
        Ok(_) => Ok(ExitCode::SUCCESS),
        Err(e @ coupler::supervisor::RunError::Interrupted(_)) => {
            eprintln!("fsi: {e}");
            Ok(ExitCode::from(130))
        }
        Err(e) => Err(e.to_string()),
    }
}

fn main() -> ExitCode {
    ipc_schema::logging::init();
    let cli = Cli::parse();
    let result = match &cli.command {
        Cmd::Run { case } => run(case.as_deref(), &cli.results),
        Cmd::Verify { area, args } => delegate("verify", area, args, &cli.results),
        Cmd::Bench { area, args } => delegate("bench", area, args, &cli.results),
        Cmd::Analyse { args } => pass_through("wave-analysis", "analyse", args),
        Cmd::Theory { args } => pass_through("wave-analysis", "theory", args),
    };
    match result {
        Ok(code) => code,
        Err(msg) => {
            eprintln!("fsi: error: {msg}");
            ExitCode::FAILURE
        }
    }
}
