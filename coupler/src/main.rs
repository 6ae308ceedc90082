//! `coupler`: the coupling process of a run (`coupler run`), and the coupling area's
//! verification (`coupler verify`) and benchmark (`coupler bench`).

use clap::{Parser, Subcommand};
use coupler::bench::round_trip;
use coupler::config::CouplingConfig;
use coupler::restart::Checkpoints;
use coupler::scheme::{self, Participants};
use ipc_schema::report::{Entry, VerifyReport, write_json};
use ipc_schema::{Link, ParticipantLink, Role};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

/// Coupler of the wave-ice co-simulation (Dirichlet-Neumann iterations, Aitken and IQN-ILS acceleration, non-conformal mapping) and the `fsi` supervisor.
#[derive(Parser)]
#[command(version)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Couple the fluid and solid participants of one run (started by `fsi run`).
    Run {
        /// Case folder holding case.toml (or the case file itself).
        case: PathBuf,
        /// Run folder for the convergence history.
        #[arg(long)]
        out: PathBuf,
        /// Run id shared with the participants (default: the FSI_RUN_ID environment variable).
        #[arg(long)]
        run_id: Option<String>,
        /// Go on from the last complete restart checkpoint in `<out>/checkpoints`.
        #[arg(long)]
        resume: bool,
        /// With --resume: take participant states written by another build (warned).
        #[arg(long)]
        any_build: bool,
    },
    /// Verification entries of the coupling numerics -> JSON list.
    Verify {
        #[arg(long)]
        out: PathBuf,
        /// Only the numerics entries (no coupled runs).
        #[arg(long)]
        quick: bool,
        /// The coarse case 19 run with Aitken and with IQN-ILS.
        #[arg(long, default_value = "cases/case19")]
        case19: PathBuf,
    },
    /// Transport round trip (header + 1000-point displacement out, 1000 tractions back).
    Bench {
        #[arg(long)]
        out: PathBuf,
        /// Measured round trips.
        #[arg(long, default_value_t = 5000)]
        samples: usize,
        /// Coupled runs, `name=case-folder` (comma-separated), each run with Aitken and with
        /// IQN-ILS; "none" for the round trip only.
        #[arg(long, default_value = "case19=cases/case19,case01=cases/case01")]
        cases: String,
        /// Simulated time of each coupled run (s); default: the case's own end time.
        #[arg(long)]
        end_time: Option<f64>,
    },
    /// The echo participant of `bench` (started by it in a separate process).
    #[command(hide = true)]
    BenchEcho {
        #[arg(long)]
        points: usize,
    },
}

type BoxError = Box<dyn std::error::Error>;

use coupler::supervisor::CONNECTED_PREFIX;

fn case_file(case: &Path) -> PathBuf {
    if case.is_dir() {
        case.join("case.toml")
    } else {
        case.to_path_buf()
    }
}

fn run(
    case: &Path,
    out: &Path,
    run_id: Option<String>,
    resume: bool,
    any_build: bool,
) -> Result<(), BoxError> {
    let file = case_file(case);
    let config = CouplingConfig::read(&file)?;
    let mut checkpoints = if config.checkpoint_interval > 0.0 {
        let text = std::fs::read_to_string(&file)?;
        let mut c = Checkpoints::new(out, config.checkpoint_interval, &text, resume)?;
        c.any_build = any_build;
        Some(c)
    } else if resume {
        return Err(format!(
            "--resume: {} has coupling.checkpoint_interval = 0, so its runs write no checkpoints",
            file.display()
        )
        .into());
    } else {
        None
    };
    coupler::restart::stop_on_signals();
    let mut link = match run_id {
        Some(id) => Link::new(&id)?,
        None => Link::from_env()?,
    };
    link.timeout = Duration::from_secs_f64(config.timeout);
    link.checkpoints = checkpoints.as_ref().map(|c| c.root.clone());
    let node = link.create_node(ipc_schema::transport::COUPLER_NODE)?;
    let startup = Duration::from_secs_f64(config.startup_timeout);
    tracing::info!(
        "run {}: {} time windows of {} s, waiting for fluid and solid",
        link.run_id(),
        config.windows(),
        config.dt
    );
    let fluid = ParticipantLink::accept(&node, &link, Role::Fluid, startup)?;
    // for the supervisor (`fsi run`): who has connected, whatever the log level
    println!("{CONNECTED_PREFIX}{}", Role::Fluid.as_str());
    let solid = match ParticipantLink::accept(&node, &link, Role::Solid, startup) {
        Ok(s) => {
            println!("{CONNECTED_PREFIX}{}", Role::Solid.as_str());
            s
        }
        Err(e) => {
            let mut fluid = fluid;
            let w = ipc_schema::Window {
                step: 0,
                iteration: 0,
                time: 0.0,
                dt: config.dt,
            };
            let _ = fluid.stop(&w, true, Duration::from_secs(2));
            return Err(e.into());
        }
    };
    let mut parts = Participants { fluid, solid };
    let s = scheme::run(&config, &mut parts, out, checkpoints.as_mut())?;
    tracing::info!(
        "finished: {} windows, {:.2} coupling iterations per window (max {}), {} not converged, coupler share {:.3} %",
        s.windows,
        s.mean_iterations,
        s.max_iterations_in_a_window,
        s.non_converged_windows,
        100.0 * s.coupler_share
    );
    Ok(())
}

fn verify(out: &Path, quick: bool, case19: &Path) -> Result<(), BoxError> {
    let mut report = VerifyReport::create(out)?;
    for entry in coupler::verify::numerics_entries() {
        report.push(entry)?;
    }
    if !quick {
        case19_entries(&mut report, out, case19)?;
    }
    // a failing entry: the table of failures, then a non-zero exit
    let verdict = report.finish();
    eprint!("{verdict}");
    Ok(verdict.into_result()?)
}

/// The coarse case 19 with Aitken and IQN-ILS: iterations per window and amplitudes at A-E,
/// reported only.
fn case19_entries(report: &mut VerifyReport, out: &Path, case19: &Path) -> Result<(), BoxError> {
    // The coarse case 19 as three processes, with Aitken and with IQN-ILS (same tolerance,
    // predictor and initial relaxation); the IQN-ILS run is analysed for the amplitudes.
    let root = out.with_extension("runs");
    let exe_dir = exe_dir()?;
    for acc in ["aitken", "iqn-ils"] {
        let analyse = acc == "iqn-ils";
        let r =
            coupler::bench::runs::run_one("case19", case19, acc, None, &root, &exe_dir, analyse)?;
        let tag = if acc == "aitken" { "aitken" } else { "iqn" };
        tracing::info!(
            "case19 {acc}: {} windows, {:.2} iterations per window (max {}), {} not converged",
            r.windows,
            r.mean_iterations,
            r.max_iterations_in_a_window,
            r.non_converged_windows
        );
        report.push(Entry::reported(
            "case19",
            format!("mean_iterations_{tag}"),
            r.mean_iterations,
            "1",
        ))?;
        if analyse {
            for (name, a) in coupler::bench::runs::amplitudes(&r.run_dir)? {
                report.push(Entry::reported(
                    "case19",
                    format!("amplitude_{name}"),
                    a,
                    "m",
                ))?;
            }
        }
    }
    Ok(())
}

fn exe_dir() -> Result<PathBuf, BoxError> {
    Ok(std::env::current_exe()?
        .parent()
        .map(Path::to_path_buf)
        .ok_or("cannot locate the folder of the coupler executable")?)
}

fn bench(out: &Path, samples: usize, cases: &str, end_time: Option<f64>) -> Result<(), BoxError> {
    let exe = std::env::current_exe()?;
    let process = || round_trip::EchoIn::Process(exe.clone());
    let p = round_trip::bench_round_trip(1000, samples, Duration::ZERO, process())?;
    let t =
        round_trip::bench_round_trip(1000, samples, Duration::ZERO, round_trip::EchoIn::Thread)?;
    // As in a coupled run, where the solid sleeps through the fluid's solve: both sides
    // have slept 15 ms before each round trip.
    let idle = Duration::from_millis(15);
    let s = round_trip::bench_round_trip(1000, samples.min(300), idle, process())?;
    for (what, r) in [
        ("separate process", &p),
        ("thread of the coupler", &t),
        ("separate process, after 15 ms asleep", &s),
    ] {
        tracing::info!(
            "round trip to a {what} (header + {} values out, {} back): median {:.1} µs, p90 {:.1} µs, min {:.1} µs",
            r.values_out,
            r.values_back,
            r.median_us,
            r.p90_us,
            r.min_us
        );
    }
    let mut json = serde_json::json!({
        "round_trip_us_median": p.median_us,
        "round_trip_us_p90": p.p90_us,
        "round_trip_us_min": p.min_us,
        "round_trip_samples": p.samples,
        "round_trip_values_out": p.values_out,
        "round_trip_values_back": p.values_back,
        "round_trip_in_process_us_median": t.median_us,
        "round_trip_after_15ms_asleep_us_median": s.median_us,
    });
    write_json(out, &json)?;
    if cases == "none" {
        return Ok(());
    }
    if let Some(t) = end_time
        && !(t.is_finite() && t > 0.0)
    {
        return Err(format!("--end-time {t}: must be > 0 (s)").into());
    }
    let exe_dir = exe_dir()?;
    let root = out.with_extension("runs");
    let mut runs = Vec::new();
    let mut share: f64 = 0.0;
    for item in cases.split(',') {
        let Some((name, dir)) = item.split_once('=') else {
            return Err(format!("--cases: `{item}` is not name=case-folder").into());
        };
        for acc in ["aitken", "iqn-ils"] {
            let r = coupler::bench::runs::run_one(
                name,
                Path::new(dir),
                acc,
                end_time,
                &root,
                &exe_dir,
                false,
            )?;
            tracing::info!(
                "{name} {acc}: {} windows, {:.2} iterations per window (max {}), {} not converged, coupler share {:.3} %",
                r.windows,
                r.mean_iterations,
                r.max_iterations_in_a_window,
                r.non_converged_windows,
                100.0 * r.coupler_share
            );
            let tag = if acc == "aitken" { "aitken" } else { "iqn" };
            share = share.max(r.coupler_share);
            if let Some(obj) = json.as_object_mut() {
                obj.insert(
                    format!("mean_iterations_{tag}_{name}"),
                    r.mean_iterations.into(),
                );
                obj.insert("coupler_share".into(), share.into());
                obj.insert(
                    "coupled_end_time_s".into(),
                    end_time.map_or("the case's".into(), serde_json::Value::from),
                );
                runs.push(serde_json::to_value(&r)?);
                obj.insert("runs".into(), runs.clone().into());
            }
            // written after every run: a failed run keeps the ones before
            write_json(out, &json)?;
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    ipc_schema::logging::init();
    let cli = Cli::parse();
    let result = match cli.command {
        Cmd::Run {
            case,
            out,
            run_id,
            resume,
            any_build,
        } => run(&case, &out, run_id, resume, any_build),
        Cmd::Verify { out, quick, case19 } => verify(&out, quick, &case19),
        Cmd::Bench {
            out,
            samples,
            cases,
            end_time,
        } => bench(&out, samples, &cases, end_time),
        Cmd::BenchEcho { points } => Link::from_env()
            .and_then(|link| round_trip::run_bench_echo(points, &link))
            .map_err(Into::into),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // a stop asked for by a signal exits as the signal's default would (128 + n)
            if let Some(coupler::scheme::CouplerError::Interrupted { signal, .. }) =
                e.downcast_ref::<coupler::scheme::CouplerError>()
            {
                tracing::warn!("{e}");
                eprintln!("coupler: {e}");
                return ExitCode::from((128 + signal).clamp(0, 255) as u8);
            }
            tracing::error!("{e}");
            eprintln!("coupler: error: {e}");
            ExitCode::FAILURE
        }
    }
}
