//! Running the study: every job of the [`Plan`] that has not finished, one after the other,
//! with the study's progress and an estimate of the time left before each; then the
//! analysis and the report ([`super::report`]).
//!
//! A coupled job runs as `fsi run` does (three processes, [`crate::supervisor::run`]); a
//! stopped one goes on from its last checkpoint. A companion job runs `fluid-solver tank`,
//! which goes on from its own restart file. Ctrl-C or SIGTERM stops the job at hand (the
//! coupled run after a checkpoint at its next window) and the study with it; the next
//! `fsi reproduce` goes on from there. A job that fails is reported and the study goes on
//! with the others; `fsi reproduce` then exits non-zero.
//!
//! The study runs the executables copied into `ROOT/bin/` at its first start
//! ([`frozen_executables`]): a run stopped by the end of a session goes on from its
//! checkpoint with the build that wrote it (a checkpoint refuses another build), however
//! often the workspace is rebuilt meanwhile, and the whole study runs at one commit.

use super::study::{Job, Kind, Plan, Record, State};
use crate::supervisor::{self, RunError, RunOptions};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// What `fsi reproduce` was asked.
#[derive(Debug, Clone)]
pub struct Options {
    /// Keep finished runs whose case has changed since (the table or the template).
    pub only_missing: bool,
    /// Start stopped runs again instead of going on from their checkpoints (the executables
    /// were copied afresh: the checkpoints belong to another build, which a resume refuses).
    pub restart_stopped: bool,
    /// The folder of the executables (`fsi`'s).
    pub exe_dir: PathBuf,
}

/// How the study's running ended.
#[derive(Debug, Default)]
pub struct Outcome {
    /// Jobs that failed, with the reason.
    pub failed: Vec<(String, String)>,
    /// Stopped by this signal (the study goes on at the next start).
    pub interrupted: Option<i32>,
}

/// The executables of a run: the supervisor's participants and coupler, and the tank.
const EXECUTABLES: &[&str] = &["coupler", "fluid-solver", "solid-solver", "beam-solver"];

/// `ROOT/bin/`: the study's own copy of the executables, made from `exe_dir` at the first
/// start (with `build.json`: the commit and when), or again with `fresh` (stopped runs
/// then start again: their checkpoints belong to the old build).
pub fn frozen_executables(root: &Path, exe_dir: &Path, fresh: bool) -> Result<PathBuf, String> {
    let bin = root.join("bin");
    if bin.join("build.json").is_file() && !fresh {
        return Ok(bin);
    }
    std::fs::create_dir_all(&bin).map_err(|e| format!("{}: {e}", bin.display()))?;
    for name in EXECUTABLES {
        let from = exe_dir.join(name);
        if !from.is_file() {
            continue;
        }
        // through a temporary name: a running copy is not overwritten in place
        let tmp = bin.join(format!(".{name}.tmp"));
        std::fs::copy(&from, &tmp).map_err(|e| format!("{}: {e}", from.display()))?;
        std::fs::rename(&tmp, bin.join(name)).map_err(|e| format!("{}: {e}", bin.display()))?;
    }
    let json = serde_json::json!({
        "commit": super::report::commit(),
        "copied_from": exe_dir,
        "copied_at_unix_s": std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs()),
    });
    ipc_schema::report::write_json(&bin.join("build.json"), &json)
        .map_err(|e| format!("{}: {e}", bin.display()))?;
    eprintln!(
        "[reproduce] the study runs the executables copied to {} (commit {})",
        bin.display(),
        json["commit"]
    );
    Ok(bin)
}

/// Seconds of wall per unit of work (fluid cells x windows) before any job of the kind
/// has finished: `fsi bench coupled` (paper case 1, 514 s per simulated second at 1 000
/// windows a second on 102 650 cells) and, for the tank alone, a third of it.
const DEFAULT_COUPLED_RATE: f64 = 5.0e-6;
const DEFAULT_COMPANION_RATE: f64 = 1.7e-6;

fn is_coupled(j: &Job) -> bool {
    matches!(j.kind, Kind::Coupled(_))
}

/// The first column of the last line of a CSV history (its time), if any.
fn last_time(path: &Path) -> Option<f64> {
    let text = std::fs::read_to_string(path).ok()?;
    text.lines()
        .rev()
        .find_map(|l| l.split(',').next()?.parse().ok())
}

/// How far a started job has come (0 to 1).
fn done_fraction(j: &Job, st: &State) -> f64 {
    let State::Partial(dir) = st else {
        return 0.0;
    };
    let end = j
        .case
        .get("coupling")
        .and_then(|c| c.get("end_time"))
        .and_then(toml::Value::as_float)
        .unwrap_or(20.0);
    let t = if is_coupled(j) {
        // coupling_steps.csv: step,time,...
        std::fs::read_to_string(dir.join("coupling_steps.csv"))
            .ok()
            .and_then(|s| {
                s.lines()
                    .rev()
                    .find_map(|l| l.split(',').nth(1)?.parse::<f64>().ok())
            })
    } else {
        last_time(&dir.join("fluid_steps.csv"))
    };
    (t.unwrap_or(0.0) / end).clamp(0.0, 1.0)
}

/// Wall per unit of work of each kind, from the finished jobs that `fsi reproduce` timed.
fn rates(jobs: &[Job], states: &[State]) -> (f64, f64) {
    let mut sum = [(0.0, 0.0); 2];
    for (j, st) in jobs.iter().zip(states) {
        if let State::Done(_) = st {
            let rec = Record::read(&j.dir);
            if rec.finished && rec.wall_s > 0.0 {
                let k = usize::from(!is_coupled(j));
                sum[k].0 += rec.wall_s;
                sum[k].1 += j.work;
            }
        }
    }
    let rate = |(w, u): (f64, f64), default| if u > 0.0 { w / u } else { default };
    (
        rate(sum[0], DEFAULT_COUPLED_RATE),
        rate(sum[1], DEFAULT_COMPANION_RATE),
    )
}

fn hms(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    } else {
        format!("{}m{:02}s", s / 60, s % 60)
    }
}

/// Whether `fsi reproduce` runs this job now.
fn wanted(st: &State, only_missing: bool) -> bool {
    match st {
        State::Done(_) => false,
        State::Stale(_) => !only_missing,
        State::Partial(_) | State::New => true,
    }
}

/// One line of the study's progress and `ROOT/progress.json`.
fn progress(plan: &Plan, jobs: &[Job], states: &[State], now: usize, only_missing: bool) {
    let (rc, rt) = rates(jobs, states);
    let mut left_s = 0.0;
    let (mut done, mut left) = (0, 0);
    for (j, st) in jobs.iter().zip(states) {
        if wanted(st, only_missing) {
            left += 1;
            let rate = if is_coupled(j) { rc } else { rt };
            left_s += rate * j.work * (1.0 - done_fraction(j, st));
        } else {
            done += 1;
        }
    }
    let j = &jobs[now];
    eprintln!(
        "[reproduce] {done} of {} runs done, running {} ({}), {} left after it; about {} left in all",
        jobs.len(),
        j.label(),
        match &states[now] {
            State::Partial(_) => format!(
                "going on from {:.0} %",
                100.0 * done_fraction(j, &states[now])
            ),
            State::Stale(_) => "again: its case changed".into(),
            _ => "new".into(),
        },
        left - 1,
        hms(left_s)
    );
    let json = serde_json::json!({
        "runs": jobs.len(),
        "done": done,
        "running": j.label(),
        "left_after_it": left - 1,
        "estimated_s_left": left_s,
        "seconds_per_unit": { "coupled": rc, "companion": rt },
    });
    let _ = ipc_schema::report::write_json(&plan.root.join("progress.json"), &json);
}

/// Runs a companion job: `fluid-solver tank CASE --out DIR`, stopped with SIGTERM when
/// the study is.
fn run_companion(j: &Job, st: &State, exe_dir: &Path) -> Result<(), RunError> {
    let setup = |e: String| RunError::Setup(e);
    std::fs::create_dir_all(&j.dir).map_err(|e| setup(format!("{}: {e}", j.dir.display())))?;
    if !matches!(st, State::Partial(_)) {
        // a restart of another case is not to be resumed
        let _ = std::fs::remove_file(j.dir.join("fluid_restart.bin"));
    }
    let case = j.case_dir.join("case.toml");
    std::fs::copy(&case, j.dir.join("case.toml"))
        .map_err(|e| setup(format!("{}: {e}", case.display())))?;
    let exe = exe_dir.join("fluid-solver");
    let log_path = j.dir.join("fluid.log");
    let log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .map_err(|e| setup(format!("{}: {e}", log_path.display())))?;
    let mut child = Command::new(&exe)
        .arg("tank")
        .arg(&case)
        .arg("--out")
        .arg(&j.dir)
        .stdout(log.try_clone().map_err(|e| setup(e.to_string()))?)
        .stderr(log)
        .spawn()
        .map_err(|e| setup(format!("cannot start {}: {e}", exe.display())))?;
    let mut stopped = None;
    loop {
        if let Some(status) = child.try_wait().map_err(|e| setup(e.to_string()))? {
            return match (stopped, status.success()) {
                (Some(sig), _) => Err(RunError::Interrupted(sig)),
                (None, true) => Ok(()),
                (None, false) => Err(RunError::Failed {
                    who: format!("fluid-solver tank ({})", j.label()),
                    reason: format!("{status}; its log: {}", log_path.display()),
                }),
            };
        }
        let sig = supervisor::take_signal();
        if sig != 0 && stopped.is_none() {
            stopped = Some(sig);
            // SAFETY: kill() on our own child's pid has no memory effects.
            unsafe {
                libc::kill(child.id() as i32, libc::SIGTERM);
            }
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// Runs a coupled job as `fsi run` does, from its last checkpoint when it has one.
fn run_coupled(plan: &Plan, j: &Job, st: &State, exe_dir: &Path) -> Result<PathBuf, RunError> {
    let level = plan
        .level(&j.level)
        .ok_or_else(|| RunError::Setup(format!("no level {}", j.level)))?;
    let opts = |resume: Option<PathBuf>| RunOptions {
        case_dir: j.case_dir.clone(),
        results: level.runs_dir(),
        exe_dir: exe_dir.to_path_buf(),
        resume,
        any_build: false,
    };
    if let State::Partial(dir) = st {
        match supervisor::run(&opts(Some(dir.clone()))) {
            // a checkpoint that cannot be resumed (another build, an incomplete write):
            // the run starts again
            Err(RunError::Setup(e)) => {
                eprintln!(
                    "[reproduce] {}: cannot go on ({e}); starting it again",
                    j.label()
                )
            }
            other => return other,
        }
    }
    supervisor::run(&opts(None))
}

/// Writes the reduced copy of a finished job to the plan's archive, if it has one; a
/// failure is reported (the run itself stays in `results/`).
pub fn archive(plan: &Plan, j: &Job) {
    let Some(dir) = &plan.archive else {
        return;
    };
    match super::archive::store(plan, j, dir) {
        Ok(Some(to)) => eprintln!("[reproduce] {}: archived in {}", j.label(), to.display()),
        Ok(None) => {}
        Err(e) => eprintln!("[reproduce] {}: not archived: {e}", j.label()),
    }
}

/// Runs every job that is wanted, in the plan's order. Returns how it ended.
pub fn run_all(plan: &Plan, jobs: &[Job], opts: &Options) -> Outcome {
    supervisor::install_signal_handlers();
    let mut out = Outcome::default();
    let mut states: Vec<State> = jobs
        .iter()
        .map(|j| match j.state() {
            State::Partial(_) if opts.restart_stopped => State::New,
            s => s,
        })
        .collect();
    for i in 0..jobs.len() {
        if !wanted(&states[i], opts.only_missing) {
            continue;
        }
        let sig = supervisor::take_signal();
        if sig != 0 {
            out.interrupted = Some(sig);
            break;
        }
        let j = &jobs[i];
        progress(plan, jobs, &states, i, opts.only_missing);
        let start = Instant::now();
        let result = if is_coupled(j) {
            run_coupled(plan, j, &states[i], &opts.exe_dir).map(|_| ())
        } else {
            run_companion(j, &states[i], &opts.exe_dir)
        };
        let mut rec = Record::read(&j.dir);
        if matches!(states[i], State::New | State::Stale(_)) {
            rec.wall_s = 0.0;
        }
        rec.wall_s += start.elapsed().as_secs_f64();
        rec.finished = result.is_ok();
        rec.case = (!is_coupled(j)).then(|| j.case.clone());
        if let Err(e) = rec.write(&j.dir) {
            eprintln!("[reproduce] {}: {e}", j.label());
        }
        states[i] = j.state();
        match result {
            Ok(()) => {
                eprintln!(
                    "[reproduce] {} finished in {}",
                    j.label(),
                    hms(start.elapsed().as_secs_f64())
                );
                archive(plan, j);
            }
            Err(RunError::Interrupted(sig)) => {
                eprintln!(
                    "[reproduce] {} stopped; `fsi reproduce` goes on from here",
                    j.label()
                );
                out.interrupted = Some(sig);
                break;
            }
            Err(e) => {
                eprintln!("[reproduce] {} FAILED: {e}", j.label());
                out.failed.push((j.label(), e.to_string()));
            }
        }
    }
    out
}
