//! Stop and resume of coupled runs, shared by the restart tests (`tests/tests/restart.rs`)
//! and the soak command (`restart-soak`): a short real coupled case, a run killed with
//! SIGKILL at a chosen window and resumed from its last checkpoint, and the comparison of
//! its histories with those of the run that was not stopped.

use crate::bin_dir;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// A small reproducible random generator (splitmix64). Its seed is printed, and can be
/// given back through `FSI_TEST_SEED` to replay a failure.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// From `FSI_TEST_SEED` if set, else from the clock; prints the seed either way.
    pub fn from_env(what: &str) -> Rng {
        let seed = std::env::var("FSI_TEST_SEED")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| {
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map(|d| d.as_nanos() as u64)
                    .unwrap_or(1)
            });
        eprintln!("{what}: seed {seed} (replay with FSI_TEST_SEED={seed})");
        Rng(seed)
    }

    /// The next number (splitmix64).
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `lo..hi`.
    pub fn range(&mut self, lo: u64, hi: u64) -> u64 {
        lo + self.next_u64() % (hi - lo).max(1)
    }
}

/// Writes `dir/case.toml`: the real fluid and solid of `cases/test/ice-smoke` (5 ms
/// windows) run to `end_time` with a checkpoint every `interval` s.
pub fn write_case(dir: &Path, end_time: f64, interval: f64) -> PathBuf {
    let text = std::fs::read_to_string(crate::repo_root().join("cases/test/ice-smoke/case.toml"))
        .expect("cases/test/ice-smoke/case.toml");
    let text = text.replace(
        "end_time = 0.05\n",
        &format!("end_time = {end_time}\ncheckpoint_interval = {interval}\n"),
    );
    assert!(text.contains("checkpoint_interval"), "ice-smoke changed");
    std::fs::create_dir_all(dir).expect("case folder");
    std::fs::write(dir.join("case.toml"), text).expect("case file");
    dir.to_path_buf()
}

/// `fsi --results <results> run <args...>`, started (stdout and stderr to `<log>`).
pub fn start_fsi(results: &Path, args: &[&str], log: &Path) -> std::process::Child {
    start_fsi_with(results, args, log, &[])
}

/// [`start_fsi`] with extra environment variables.
pub fn start_fsi_with(
    results: &Path,
    args: &[&str],
    log: &Path,
    env: &[(&str, &str)],
) -> std::process::Child {
    let out = std::fs::File::create(log).expect("log file");
    Command::new(bin_dir().join("fsi"))
        .envs(env.iter().copied())
        .arg("--results")
        .arg(results)
        .arg("run")
        .args(args)
        .current_dir(crate::repo_root())
        .stdin(Stdio::null())
        .stdout(out.try_clone().expect("log file"))
        .stderr(out)
        .spawn()
        .expect("cannot start fsi (run `cargo build --workspace --bins`)")
}

/// Waits for `child` at most `limit`; kills it if it is still running then.
pub fn wait(child: &mut std::process::Child, limit: Duration) -> Option<ExitStatus> {
    let t = Instant::now();
    while t.elapsed() < limit {
        if let Ok(Some(s)) = child.try_wait() {
            return Some(s);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = child.kill();
    let _ = child.wait();
    None
}

/// The only run folder under `results/<case name>/`, once it exists.
pub fn run_folder(results: &Path, case_name: &str) -> Option<PathBuf> {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(results.join(case_name))
        .ok()?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_dir())
        .collect();
    dirs.sort();
    dirs.pop()
}

/// Runs `case` to its end; the run folder (panics with the log if the run fails).
pub fn straight_run(results: &Path, case: &Path) -> PathBuf {
    let log = results.with_extension("log");
    std::fs::create_dir_all(results).expect("results folder");
    let mut child = start_fsi(results, &[case.to_str().expect("path")], &log);
    let status = wait(&mut child, Duration::from_secs(300));
    assert!(
        status.is_some_and(|s| s.success()),
        "straight run: {status:?}\n{}",
        std::fs::read_to_string(&log).unwrap_or_default()
    );
    run_folder(results, &name(case)).expect("run folder")
}

fn name(case: &Path) -> String {
    case.file_name()
        .map(|n| n.to_string_lossy().to_string())
        .expect("case folder name")
}

/// The process ids of the run's children (`processes.json`), by name.
pub fn pids(run_dir: &Path) -> Option<Vec<(String, u32)>> {
    let text = std::fs::read_to_string(run_dir.join("processes.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    Some(
        v.as_object()?
            .iter()
            .filter_map(|(k, v)| Some((k.clone(), v.as_u64()? as u32)))
            .collect(),
    )
}

/// Rows of `coupling_steps.csv` written so far (windows finished).
pub fn windows_done(run_dir: &Path) -> usize {
    std::fs::read_to_string(run_dir.join("coupling_steps.csv"))
        .map(|t| t.lines().count().saturating_sub(1))
        .unwrap_or(0)
}

/// What happened to one stopped and resumed run.
#[derive(Debug)]
pub struct Stopped {
    /// The run folder.
    pub run_dir: PathBuf,
    /// The process killed ("fluid", "solid", "coupler").
    pub victim: String,
    /// How many windows were done when it was killed.
    pub at_window: usize,
    /// Resumes needed to finish (1 unless a resume failed).
    pub resumes: u32,
}

/// Runs `case`, kills `victim` with SIGKILL once `at_window` windows are done, checks that
/// the run fails, then resumes it (`fsi run --resume`) to its end.
pub fn killed_and_resumed(
    results: &Path,
    case: &Path,
    victim: &str,
    at_window: usize,
) -> Result<Stopped, String> {
    std::fs::create_dir_all(results).map_err(|e| e.to_string())?;
    let log = results.with_extension("log");
    let mut child = start_fsi(results, &[case.to_str().expect("path")], &log);
    let t = Instant::now();
    let run_dir = loop {
        if let Some(d) = run_folder(results, &name(case))
            && windows_done(&d) >= at_window
        {
            break d;
        }
        if let Ok(Some(s)) = child.try_wait() {
            return Err(format!(
                "the run ended ({s}) before window {at_window}:\n{}",
                std::fs::read_to_string(&log).unwrap_or_default()
            ));
        }
        if t.elapsed() > Duration::from_secs(300) {
            let _ = child.kill();
            return Err("no progress in 300 s".into());
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    let pid = pids(&run_dir)
        .and_then(|p| p.into_iter().find(|(n, _)| n == victim).map(|(_, p)| p))
        .ok_or_else(|| format!("no pid of {victim} in processes.json"))?;
    let done = windows_done(&run_dir);
    // SAFETY: kill(2) of a child process of the run under test.
    unsafe {
        libc::kill(pid as libc::pid_t, libc::SIGKILL);
    }
    let status = wait(&mut child, Duration::from_secs(60));
    if status.is_none_or(|s| s.success()) {
        return Err(format!(
            "the run with a killed {victim} did not fail: {status:?}"
        ));
    }
    let dir = run_dir.to_str().expect("path");
    let log2 = results.with_extension("resume.log");
    let mut child = start_fsi(results, &["--resume", dir], &log2);
    let status = wait(&mut child, Duration::from_secs(300));
    if !status.is_some_and(|s| s.success()) {
        return Err(format!(
            "the resume failed: {status:?}\n{}",
            std::fs::read_to_string(&log2).unwrap_or_default()
        ));
    }
    Ok(Stopped {
        run_dir,
        victim: victim.to_string(),
        at_window: done,
        resumes: 1,
    })
}

/// The histories that must be the same, bitwise, whether a run was stopped or not.
pub const PHYSICS_FILES: [&str; 7] = [
    "gauges.csv",
    "fluid_points.csv",
    "overwash.csv",
    "fluid_forces.csv",
    "fluid_steps.csv",
    "points.csv",
    "energy.csv",
];

/// The differences between the histories of two run folders: the physics files bitwise,
/// and the coupling histories without their wall-time columns (`coupling_steps.csv`:
/// step, time, dt, iterations, converged, residual; `coupling_iterations.csv`: up to the
/// relaxation). Empty when they agree.
pub fn differences(a: &Path, b: &Path) -> Vec<String> {
    let read = |d: &Path, f: &str| std::fs::read_to_string(d.join(f)).unwrap_or_default();
    let mut out = Vec::new();
    for f in PHYSICS_FILES {
        let (x, y) = (read(a, f), read(b, f));
        if x.is_empty() || x != y {
            let line = x
                .lines()
                .zip(y.lines())
                .position(|(p, q)| p != q)
                .map_or("length".to_string(), |l| format!("line {}", l + 1));
            out.push(format!("{f} differs ({line})"));
        }
    }
    for (f, cols) in [("coupling_steps.csv", 6), ("coupling_iterations.csv", 8)] {
        let cut = |t: String| -> Vec<String> {
            t.lines()
                .map(|l| l.split(',').take(cols).collect::<Vec<_>>().join(","))
                .collect()
        };
        let (x, y) = (cut(read(a, f)), cut(read(b, f)));
        if x.is_empty() || x != y {
            out.push(format!("{f} differs"));
        }
    }
    out
}

/// Shared-memory and iceoryx2 files of runs left on the machine: `/dev/shm/fsi_*` and
/// `$TMP/fsi-iox2/*`.
pub fn leftovers() -> Vec<String> {
    let mut out = Vec::new();
    for (dir, prefix) in [
        (PathBuf::from("/dev/shm"), "fsi_"),
        (std::env::temp_dir().join("fsi-iox2"), ""),
    ] {
        if let Ok(entries) = std::fs::read_dir(&dir) {
            for e in entries.flatten() {
                let n = e.file_name().to_string_lossy().to_string();
                if n.starts_with(prefix) {
                    out.push(dir.join(n).display().to_string());
                }
            }
        }
    }
    out
}
