//! `wave-analysis`: gauge analysis of finished runs and the linear thin-plate theory.
use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;
use std::process::ExitCode;
use wave_analysis::cli;

/// Wave-gauge analysis (energy, R, T, incident/reflected separation, overwash, vibration amplitude) and linear hydroelastic thin-plate theory.
#[derive(Parser)]
#[command(version)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Clone, Copy, ValueEnum)]
enum Incident {
    /// A companion run of the same tank without ice.
    Run,
    /// The target wave, E = (H/2)²/2.
    Target,
}

#[derive(Subcommand)]
enum Cmd {
    /// Linear theory of a finite floating thin plate: prints R, T and wavelengths, writes
    /// W(x) as CSV and PNG, and R, T against λ/L for the same ice and depth.
    Theory {
        /// A case of the paper's Table 1: `case19`, `19` (same as --paper-case 19).
        case: Option<String>,
        /// A case of the paper's Table 1 (1–19); explicit values below override its fields.
        #[arg(long)]
        paper_case: Option<usize>,
        /// Young's modulus E (Pa).
        #[arg(long = "E", alias = "youngs-modulus")]
        youngs_modulus: Option<f64>,
        /// Poisson's ratio ν.
        #[arg(long)]
        nu: Option<f64>,
        /// Ice density ρ_i (kg/m³).
        #[arg(long)]
        rho_i: Option<f64>,
        /// Ice thickness t (m).
        #[arg(long)]
        thickness: Option<f64>,
        /// Ice length L (m).
        #[arg(long)]
        length: Option<f64>,
        /// Water depth h (m).
        #[arg(long)]
        depth: Option<f64>,
        /// Wave period (s).
        #[arg(long)]
        period: Option<f64>,
        /// Wave height H (m); W is given for the incident amplitude H/2.
        #[arg(long)]
        height: Option<f64>,
        /// Number of evanescent open-water modes N (plate: N + 3); default: converge.
        #[arg(long)]
        modes: Option<usize>,
        /// Output folder (default results/theory/<case>).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Analyse finished run folders (gauges.csv, ice_points.csv, overwash.csv,
    /// analysis.toml; see the library documentation of `wave_analysis::run`).
    Analyse {
        /// Run folders; results go to <run>/analysis/, and R, T vs λ/L and overwash vs H
        /// over all the runs to --out.
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// Analysis configuration instead of <run>/analysis.toml.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Where E_incident comes from (default: the configuration's `incident`, else run).
        #[arg(long, value_enum)]
        incident: Option<Incident>,
        /// Folder for the plots over all runs (default: <run>/analysis for one run,
        /// <first run>/../analysis-summary for several).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Linear theory for every case of Table 1 -> JSON entries.
    Verify {
        #[arg(long)]
        out: PathBuf,
        /// Fewer modes (faster, less converged).
        #[arg(long)]
        quick: bool,
    },
}

fn main() -> ExitCode {
    ipc_schema::logging::init();
    let parsed = Cli::parse();
    let result = match parsed.command {
        Cmd::Theory {
            case,
            paper_case,
            youngs_modulus,
            nu,
            rho_i,
            thickness,
            length,
            depth,
            period,
            height,
            modes,
            out,
        } => cli::parse_case(case.as_deref(), paper_case).and_then(|paper_case| {
            cli::theory(
                cli::TheoryArgs {
                    paper_case,
                    youngs_modulus,
                    nu,
                    rho_i,
                    thickness,
                    length,
                    depth,
                    period,
                    height,
                },
                modes,
                out,
            )
        }),
        Cmd::Analyse {
            runs,
            config,
            incident,
            out,
        } => cli::analyse(
            &runs,
            config.as_deref(),
            incident.map(|i| match i {
                Incident::Run => wave_analysis::run::IncidentSource::Run,
                Incident::Target => wave_analysis::run::IncidentSource::Target,
            }),
            out,
        ),
        Cmd::Verify { out, quick } => cli::verify(&out, quick),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("wave-analysis: {e}");
            ExitCode::FAILURE
        }
    }
}
