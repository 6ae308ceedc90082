//! Supervision of the three processes of a coupled run (`fsi run [CASE]`).
//!
//! * creates `results/<case>/<run-id>/`, copies the case folder into `case/` there, and
//!   starts fluid, solid and coupler (the executables the case names) with `FSI_RUN_ID` set;
//! * writes each one's stdout and stderr to `<name>.log`, echoes them prefixed `[name]`, and
//!   turns the coupler's `progress ...` lines into a status line (simulated time, dt,
//!   coupling iterations, estimated time left);
//! * stops everything as soon as one process fails, and names the one that failed; on
//!   Ctrl-C, SIGTERM or SIGHUP the coupler first finishes its window and writes a checkpoint
//!   if the run writes them (a second signal stops at once);
//! * leaves no orphan: every child is in its own process group (a Ctrl-C at the terminal
//!   reaches only the supervisor, which then tears down in order), gets `SIGKILL` when the
//!   supervisor dies (`PR_SET_PDEATHSIG`), and is killed and reaped on drop;
//! * removes the run's shared memory at the end.
//!
//! Bad input is refused before anything starts where the supervisor can judge it: the
//! `FSI_*` environment variables ([`ipc_schema::transport::check_env`]), unknown top-level
//! sections and `[coupling]` (through `ipc_schema::case`), and what fluid and solid must
//! agree on ([`crate::agreement`]). The participants' own sections belong to their crates,
//! which this one does not depend on, and a participant is any executable the case names
//! (`coupling.fluid`, `coupling.solid`, with their own arguments), so there is no
//! `check` command the supervisor could rely on: each participant validates its sections at
//! start, and its messages name the file the user edited rather than the run's copy,
//! because the supervisor passes both folders in `FSI_CASE_SOURCE` and `FSI_CASE_COPY`
//! (`ipc_schema::case::shown_path`). A participant that fails, or exits, before it has
//! connected stops the run at once (no grace period: there is no window to finish), and the
//! last line names it with its own error text.

use crate::config::{CouplingConfig, expand_args, resolve_executable};
use ipc_schema::Link;
use std::io::{BufRead, IsTerminal, Write};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicI32, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Why `fsi run` failed; the text is the user's last line.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The case file does not read or is refused (`[coupling]`, unknown sections, what fluid
    /// and solid must agree on).
    #[error(transparent)]
    Case(#[from] ipc_schema::case::CaseError),
    /// The run could not be set up or started: bad `FSI_*` environment, the shared memory,
    /// a results folder inside the case folder, a run that cannot be resumed, a case that
    /// cannot be copied, an executable that is missing or does not start, a log that cannot
    /// be created.
    #[error("{0}")]
    Setup(String),
    /// A process failed, or ended too early; the one to blame.
    #[error("{who} failed: {reason}")]
    Failed {
        /// `fluid`, `solid` or `coupler` (`a participant` when none can be named).
        who: String,
        /// Its exit status with its own last error line (or why it is to blame).
        reason: String,
    },
    /// Stopped by SIGINT, SIGTERM or SIGHUP (holds the signal number).
    #[error("interrupted by {}; all processes stopped", signal_name(*.0))]
    Interrupted(i32),
}

fn signal_name(sig: i32) -> &'static str {
    match sig {
        libc::SIGINT => "Ctrl-C (SIGINT)",
        libc::SIGTERM => "SIGTERM",
        libc::SIGHUP => "SIGHUP",
        _ => "a signal",
    }
}

impl RunError {
    /// The exit status of `fsi run` for this error: 128 + the signal for an interrupted
    /// run (130 for SIGINT, 143 for SIGTERM), else 1.
    pub fn exit_code(&self) -> u8 {
        match self {
            RunError::Interrupted(sig) => (128 + sig).clamp(0, 255) as u8,
            _ => 1,
        }
    }
}

/// Last signal received (0 = none), set by the handler.
static SIGNAL: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_signal(sig: libc::c_int) {
    SIGNAL.store(sig, Ordering::SeqCst);
}

/// Catches Ctrl-C, SIGTERM and SIGHUP into a flag that [`take_signal`] reads (the run loop
/// here, and `fsi reproduce` between and around its runs).
pub fn install_signal_handlers() {
    let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
    // SAFETY: the handler only stores into an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, handler);
        libc::signal(libc::SIGTERM, handler);
        libc::signal(libc::SIGHUP, handler);
    }
}

/// The signal received since the last call (0 = none), cleared.
pub fn take_signal() -> i32 {
    SIGNAL.swap(0, Ordering::SeqCst)
}

/// What the coupler prints on stdout when a participant has connected (`connected fluid`),
/// whatever the log level; the supervisor reads it to know who is still starting.
pub const CONNECTED_PREFIX: &str = "connected ";

/// One supervised child.
struct Supervised {
    name: &'static str,
    child: Child,
    status: Option<ExitStatus>,
    /// Its last line containing "error", for the final message.
    last_error: Arc<Mutex<Option<String>>>,
    /// Its last line of any kind (but progress lines), for a failure without an error line.
    last_line: Arc<Mutex<Option<String>>>,
    /// The names the coupler has reported connected (shared by all children).
    connected: Arc<Mutex<Vec<String>>>,
    /// We sent it a signal (so its death by signal is not its fault).
    stopped_by_us: bool,
    readers: Vec<std::thread::JoinHandle<()>>,
}

impl Supervised {
    fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            self.status = self.child.try_wait().ok().flatten();
        }
        self.status
    }

    fn signal(&mut self, sig: libc::c_int) {
        if self.poll().is_none() {
            self.stopped_by_us = true;
            // SAFETY: plain kill(2) on our own child's pid (not yet reaped, so not reused).
            unsafe {
                libc::kill(self.child.id() as libc::pid_t, sig);
            }
            self.signal_group(sig);
        }
    }

    fn pid(&self) -> u32 {
        self.child.id()
    }

    /// `sig` to the child's process group: the processes it started (a participant that is
    /// a shell script, say), which would otherwise keep its output pipes open.
    fn signal_group(&self, sig: libc::c_int) {
        // SAFETY: kill(2) on the process group the child leads (setpgid in spawn); the id
        // is not reused while the group exists.
        unsafe {
            libc::kill(-(self.child.id() as libc::pid_t), sig);
        }
    }

    /// SIGKILL to the child and its process group, then reaps it.
    fn kill_all(&mut self) {
        self.signal_group(libc::SIGKILL);
        if self.poll().is_none() {
            let _ = self.child.kill();
            self.status = self.child.wait().ok();
        }
    }

    /// Whether the coupler has reported this participant connected.
    fn is_connected(&self) -> bool {
        self.connected
            .lock()
            .is_ok_and(|c| c.iter().any(|n| n == self.name))
    }

    /// Waits (at most `limit`) for its output to be read to the end, so that its last lines
    /// (and the coupler's) have been seen.
    fn drain(&self, limit: Duration) {
        let t = Instant::now();
        while t.elapsed() < limit && self.readers.iter().any(|r| !r.is_finished()) {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

impl Drop for Supervised {
    fn drop(&mut self) {
        self.kill_all();
        for r in self.readers.drain(..) {
            let _ = r.join();
        }
    }
}

fn describe(status: ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit status {c}"),
        (None, Some(9)) => "killed by SIGKILL (signal 9)".into(),
        (None, Some(s)) => format!("killed by signal {s}"),
        _ => status.to_string(),
    }
}

/// The status line shown while the run goes on.
#[derive(Debug, Default, Clone)]
struct Progress {
    line: Option<String>,
}

/// Parses a coupler progress line (`progress time=.. end=.. dt=.. step=.. windows=..
/// iterations=.. converged=.. elapsed=.. remaining=..`) into the status text.
pub fn format_progress(line: &str) -> Option<String> {
    let rest = line.strip_prefix("progress ")?;
    let get = |key: &str| {
        rest.split_whitespace()
            .find_map(|kv| kv.strip_prefix(key)?.strip_prefix('='))
    };
    let num = |key: &str| get(key).and_then(|v| v.parse::<f64>().ok());
    let (t, end, remaining) = (num("time")?, num("end")?, num("remaining")?);
    Some(format!(
        "t = {t:.4} / {end:.4} s ({:.0} %)  dt = {}  window {}/{}  coupling iterations {}{}  about {} left",
        100.0 * t / end.max(f64::MIN_POSITIVE),
        get("dt")?,
        get("step")?,
        get("windows")?,
        get("iterations")?,
        if get("converged") == Some("0") {
            " (not converged)"
        } else {
            ""
        },
        human(remaining)
    ))
}

fn human(secs: f64) -> String {
    if !secs.is_finite() {
        return "?".into();
    }
    let s = secs.round() as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    } else if s >= 60 {
        format!("{}m{:02}s", s / 60, s % 60)
    } else {
        format!("{s}s")
    }
}

/// Where output goes: log files, the terminal, the status line.
struct Console {
    tty: bool,
    progress: Mutex<(Progress, Instant)>,
}

impl Console {
    fn line(&self, name: &str, text: &str) {
        let mut err = std::io::stderr().lock();
        if self.tty {
            let _ = write!(err, "\r\x1b[2K");
        }
        let _ = writeln!(err, "[{name}] {text}");
        if self.tty
            && let Ok(p) = self.progress.lock()
            && let Some(l) = &p.0.line
        {
            let _ = write!(err, "{l}");
        }
        let _ = err.flush();
    }

    fn progress(&self, status: String) {
        let Ok(mut p) = self.progress.lock() else {
            return;
        };
        let mut err = std::io::stderr().lock();
        if self.tty {
            let _ = write!(err, "\r\x1b[2K{status}");
        } else if p.1.elapsed() >= Duration::from_secs(5) {
            // Not a terminal: one status line every few seconds.
            let _ = writeln!(err, "[fsi] {status}");
            p.1 = Instant::now();
        }
        let _ = err.flush();
        p.0.line = Some(status);
    }

    fn finish(&self) {
        if self.tty {
            let _ = writeln!(std::io::stderr());
        }
    }
}

/// Copies the regular files and folders of `from` into `to` (the case as run; the study's
/// archive copies a run's `case/` with it).
pub(crate) fn copy_dir(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)? {
        let e = e?;
        let ty = e.file_type()?;
        let target = to.join(e.file_name());
        if ty.is_dir() {
            copy_dir(&e.path(), &target)?;
        } else if ty.is_file() {
            std::fs::copy(e.path(), target)?;
        }
    }
    Ok(())
}

/// `results/<case>/<run-id>/`: the case's path below `cases/` when it is there
/// (`cases/test/dummy` → `test/dummy`), else its folder name.
pub fn run_folder(results: &Path, case_dir: &Path, run_id: &str) -> PathBuf {
    let canon = case_dir
        .canonicalize()
        .unwrap_or_else(|_| case_dir.to_path_buf());
    let comps: Vec<String> = canon
        .components()
        .map(|c| c.as_os_str().to_string_lossy().to_string())
        .collect();
    let name = match comps.iter().rposition(|c| c == "cases") {
        Some(i) if i + 1 < comps.len() => comps[i + 1..].join("/"),
        _ => comps.last().cloned().unwrap_or_else(|| "case".into()),
    };
    results.join(name).join(run_id)
}

/// Checks before a resume that `run_dir` holds a complete checkpoint of the case in
/// `case_file` (the coupler checks again; here the error comes before any process starts).
fn check_resumable(
    run_dir: &Path,
    case_file: &Path,
    config: &CouplingConfig,
) -> Result<(), RunError> {
    let setup = |m: String| RunError::Setup(format!("--resume {}: {m}", run_dir.display()));
    if config.checkpoint_interval <= 0.0 {
        return Err(setup(format!(
            "{} has coupling.checkpoint_interval = 0: its runs write no checkpoints",
            case_file.display()
        )));
    }
    let root = run_dir.join("checkpoints");
    let manifest =
        ipc_schema::checkpoint::Manifest::read(&root).map_err(|e| setup(e.to_string()))?;
    let text = std::fs::read_to_string(case_file)
        .map_err(|e| setup(format!("cannot read {}: {e}", case_file.display())))?;
    manifest
        .check_case(&root, &text)
        .map_err(|e| setup(format!("{e} (the case given is {})", case_file.display())))?;
    let before =
        std::fs::read_to_string(run_dir.join("case").join("case.toml")).unwrap_or_default();
    let changed = ipc_schema::checkpoint::numerics_changed(&before, &text);
    if !changed.is_empty() {
        eprintln!(
            "[fsi] warning: changed since the checkpoint: coupling.{}; the resumed run goes on \
             with the new numerics and does not repeat the run it resumes",
            changed.join(", coupling.")
        );
    }
    eprintln!(
        "[fsi] resuming {} from its checkpoint at t = {} s (window {})",
        run_dir.display(),
        manifest.time,
        manifest.step
    );
    Ok(())
}

/// Options of [`run`].
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Case folder (holding case.toml).
    pub case_dir: PathBuf,
    /// Results root (`results`).
    pub results: PathBuf,
    /// Folder of the executables named by bare names (the folder of `fsi`).
    pub exe_dir: PathBuf,
    /// Go on in this run folder from its last complete checkpoint instead of starting a
    /// new run (`fsi run CASE --resume RUN`).
    pub resume: Option<PathBuf>,
    /// With `resume`: take participant states written by another build (`--any-build`).
    pub any_build: bool,
}

/// Runs one coupled case under supervision; returns the run folder.
pub fn run(options: &RunOptions) -> Result<PathBuf, RunError> {
    let case_dir = &options.case_dir;
    let case_file = case_dir.join("case.toml");
    ipc_schema::transport::check_env().map_err(|e| RunError::Setup(e.to_string()))?;
    let config = CouplingConfig::read(&case_file)?;
    let text = ipc_schema::case::read(&case_file)?;
    ipc_schema::case::check_top_level(&text, &case_file)?;
    crate::agreement::check(&text, &case_file)?;
    for id in ipc_schema::transport::remove_stale_runs(Duration::from_secs(60)) {
        eprintln!("[fsi] removed the shared memory left by killed run {id}");
    }
    let run_id = Link::new_run_id();
    let link = Link::new(&run_id).map_err(|e| RunError::Setup(e.to_string()))?;
    let run_dir = match &options.resume {
        None => run_folder(&options.results, case_dir, &run_id),
        Some(dir) => {
            check_resumable(dir, &case_file, &config)?;
            dir.clone()
        }
    };
    // a run folder inside the case folder would copy the case into itself without end
    // (the run folder does not exist yet: its deepest existing ancestor is resolved)
    let abs = |p: &Path| {
        let p = std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
        let mut base = p.as_path();
        let mut rest = Vec::new();
        while !base.exists() {
            match (base.parent(), base.file_name()) {
                (Some(parent), Some(name)) => {
                    rest.push(name.to_os_string());
                    base = parent;
                }
                _ => break,
            }
        }
        let mut out = base.canonicalize().unwrap_or_else(|_| base.to_path_buf());
        out.extend(rest.iter().rev());
        out
    };
    if options.resume.is_none() && abs(&run_dir).starts_with(abs(case_dir)) {
        return Err(RunError::Setup(format!(
            "the results folder {} lies inside the case folder {}: choose results outside it (fsi --results DIR)",
            options.results.display(),
            case_dir.display()
        )));
    }
    let case_copy = run_dir.join("case");
    let same = |a: &Path, b: &Path| {
        a.canonicalize()
            .ok()
            .is_some_and(|a| b.canonicalize().ok() == Some(a))
    };
    // (a resume may be given the run's own copy of the case)
    let copied = if same(case_dir, &case_copy) {
        Ok(())
    } else {
        copy_dir(case_dir, &case_copy)
    };
    copied.map_err(|e| {
        RunError::Setup(format!(
            "cannot copy the case into {}: {e}",
            case_copy.display()
        ))
    })?;
    install_signal_handlers();
    let console = Arc::new(Console {
        tty: std::io::stderr().is_terminal(),
        progress: Mutex::new((Progress::default(), Instant::now())),
    });
    eprintln!(
        "[fsi] run {run_id}: {} -> {}",
        case_dir.display(),
        run_dir.display()
    );

    let fluid_exe = resolve_executable(&config.fluid, &options.exe_dir, case_dir);
    let solid_exe = resolve_executable(&config.solid, &options.exe_dir, case_dir);
    let coupler_exe = options.exe_dir.join("coupler");
    let mut coupler_args: Vec<String> = vec![
        "run".into(),
        case_copy.display().to_string(),
        "--out".into(),
        run_dir.display().to_string(),
    ];
    if options.resume.is_some() {
        coupler_args.push("--resume".into());
        if options.any_build {
            coupler_args.push("--any-build".into());
        }
    }
    let append = options.resume.is_some();
    let plan = [
        (
            "fluid",
            fluid_exe,
            expand_args(&config.fluid_args, &case_copy, &run_dir),
        ),
        (
            "solid",
            solid_exe,
            expand_args(&config.solid_args, &case_copy, &run_dir),
        ),
        ("coupler", coupler_exe, coupler_args),
    ];
    let mut procs: Vec<Supervised> = Vec::new();
    let connected = Arc::new(Mutex::new(Vec::new()));
    let env = [
        (ipc_schema::case::ENV_CASE_SOURCE, case_dir.clone()),
        (ipc_schema::case::ENV_CASE_COPY, case_copy.clone()),
    ];
    for (name, exe, args) in plan {
        let spawned = spawn(
            name, &exe, &args, &run_id, &run_dir, &console, append, &env, &connected,
        );
        match spawned {
            Ok(p) => procs.push(p),
            Err(e) => {
                drop(procs);
                link.remove_resources();
                return Err(RunError::Setup(e));
            }
        }
    }
    let pids: serde_json::Map<String, serde_json::Value> = procs
        .iter()
        .map(|p| (p.name.to_string(), p.pid().into()))
        .collect();
    let _ = ipc_schema::report::write_json(&run_dir.join("processes.json"), &pids);

    let outcome = watch(&mut procs);
    console.finish();
    // Reap everything and let the log readers drain before the summary.
    for p in procs.iter() {
        p.drain(Duration::from_millis(500));
    }
    let statuses: Vec<Ended> = procs
        .iter_mut()
        .map(|p| Ended {
            name: p.name,
            status: p.poll(),
            ours: p.stopped_by_us,
            error: p.last_error.lock().ok().and_then(|e| e.clone()),
            last_line: p.last_line.lock().ok().and_then(|e| e.clone()),
            connected: p.name == "coupler" || p.is_connected(),
        })
        .collect();
    drop(procs);
    link.remove_resources();
    match outcome {
        Outcome::Success => {
            eprintln!(
                "[fsi] run {run_id} finished; results in {}",
                run_dir.display()
            );
            Ok(run_dir)
        }
        Outcome::Interrupted(sig) => Err(RunError::Interrupted(sig)),
        Outcome::Failed => Err(blame(&statuses)),
    }
}

enum Outcome {
    Success,
    Failed,
    /// By this signal.
    Interrupted(i32),
}

/// How one child ended, for [`blame`].
#[derive(Debug, Clone)]
struct Ended {
    name: &'static str,
    status: Option<ExitStatus>,
    /// We sent it a signal.
    ours: bool,
    /// Its last error line.
    error: Option<String>,
    /// Its last line of any kind.
    last_line: Option<String>,
    /// It had connected to the coupler (always true for the coupler).
    connected: bool,
}

impl Ended {
    fn failed(&self) -> bool {
        self.status.is_some_and(|s| !s.success())
    }
    /// Its own words: the last error line, else its last line.
    fn text(&self) -> Option<&str> {
        self.error.as_deref().or(self.last_line.as_deref())
    }
    /// It stopped because another one did (the coupler died or stopped it).
    fn follows_another(&self) -> bool {
        self.error
            .as_deref()
            .is_some_and(|e| e.contains("coupler died") || e.contains("stopped by the coupler"))
    }
    /// It gave up waiting (a timeout).
    fn timed_out(&self) -> bool {
        self.text().is_some_and(|e| e.contains("timed out"))
    }
    /// Its status with its own words: `exit status 1: <its error>`.
    fn reason(&self) -> String {
        let status = match self.status {
            Some(s) => describe(s),
            None => "did not exit".into(),
        };
        match self.text() {
            Some(t) => format!("{status}: {t}"),
            None => format!("{status}, without a message (see {}.log)", self.name),
        }
    }
}

/// Who is to blame, with its own words: a process killed by a signal we did not send; else a
/// participant that failed by itself (not merely stopped because of another, nor timed out
/// waiting for one that never connected); else a participant that exited, even with status
/// 0, before it connected; else one that never connected while another gave up waiting;
/// else the coupler.
fn blame(statuses: &[Ended]) -> RunError {
    let participant = |e: &&Ended| e.name != "coupler";
    let not_connected = statuses.iter().find(|e| participant(e) && !e.connected);
    let failed = |who: &Ended, reason: String| RunError::Failed {
        who: who.name.to_string(),
        reason,
    };
    if let Some(e) = statuses
        .iter()
        .find(|e| !e.ours && e.status.is_some_and(|s| s.signal().is_some()))
    {
        return failed(e, e.reason());
    }
    // gave up waiting for another participant that never connected
    let waited_in_vain =
        |e: &Ended| e.timed_out() && not_connected.is_some_and(|n| n.name != e.name);
    if let Some(e) = statuses
        .iter()
        .filter(participant)
        .find(|e| !e.ours && e.failed() && !e.follows_another() && !waited_in_vain(e))
    {
        return failed(e, e.reason());
    }
    if let Some(e) = statuses
        .iter()
        .filter(participant)
        .find(|e| !e.ours && !e.connected && e.status.is_some_and(|s| s.success()))
    {
        return failed(
            e,
            format!(
                "exited with status 0 before it connected to the coupler{}",
                e.text()
                    .map(|t| format!("; its last line: {t}"))
                    .unwrap_or_default()
            ),
        );
    }
    if let Some(n) = not_connected
        && let Some(other) = statuses
            .iter()
            .find(|e| e.name != n.name && e.failed() && !e.ours && e.timed_out())
    {
        return failed(
            n,
            format!(
                "did not connect to the coupler: {} gave up waiting ({})",
                other.name,
                other.reason()
            ),
        );
    }
    if let Some(e) = statuses.iter().find(|e| e.name == "coupler" && e.failed()) {
        return failed(e, e.reason());
    }
    match statuses.iter().find(|e| e.failed()) {
        Some(e) => failed(e, e.reason()),
        None => RunError::Failed {
            who: "a participant".into(),
            reason: "exited early".into(),
        },
    }
}

/// How long a stop by a signal waits for the coupler to finish its window, write a
/// checkpoint and stop the participants before everything is killed.
const STOP_GRACE: Duration = Duration::from_secs(300);

/// Polls the children until all are done, one fails, or a signal comes; then tears down.
/// A signal is passed on to the coupler (SIGTERM), which stops the run at the next window's
/// start after a checkpoint; a second signal, or the coupler taking longer than
/// [`STOP_GRACE`], tears everything down at once.
fn watch(procs: &mut [Supervised]) -> Outcome {
    let mut stopping: Option<(i32, Instant)> = None;
    loop {
        let sig = take_signal();
        if let Some((first, since)) = stopping {
            let all_done = procs.iter_mut().all(|p| p.poll().is_some());
            if sig != 0 || all_done || since.elapsed() > STOP_GRACE {
                teardown(procs, Duration::from_millis(0));
                return Outcome::Interrupted(first);
            }
            std::thread::sleep(Duration::from_millis(50));
            continue;
        }
        if sig != 0 {
            eprintln!(
                "[fsi] stopping at the next time window, after a checkpoint (a second signal stops at once)"
            );
            for p in procs.iter_mut().filter(|p| p.name == "coupler") {
                p.signal(libc::SIGTERM);
            }
            stopping = Some((sig, Instant::now()));
            continue;
        }
        let mut all_done = true;
        // Before every participant has connected no window has begun: nothing to wait for.
        let started = procs
            .iter()
            .all(|p| p.name == "coupler" || p.is_connected());
        let coupler_running = procs
            .iter_mut()
            .any(|p| p.name == "coupler" && p.poll().is_none());
        for i in 0..procs.len() {
            match procs[i].poll() {
                Some(s) if !s.success() => {
                    // The others notice within a fraction of a second (dead-peer checks);
                    // give them that before signals, once the run is under way.
                    let grace = if started {
                        Duration::from_secs(3)
                    } else {
                        Duration::ZERO
                    };
                    teardown(procs, grace);
                    return Outcome::Failed;
                }
                Some(_) if procs[i].name != "coupler" && coupler_running => {
                    // A participant that ends (even with status 0) before it connected
                    // would leave the coupler waiting out its start-up timeout.
                    procs[i].drain(Duration::from_millis(300));
                    let coupler = procs.iter().position(|p| p.name == "coupler");
                    if let Some(c) = coupler {
                        procs[c].drain(Duration::ZERO);
                    }
                    if !procs[i].is_connected() {
                        teardown(procs, Duration::ZERO);
                        return Outcome::Failed;
                    }
                }
                Some(_) => {}
                None => all_done = false,
            }
        }
        if all_done {
            return Outcome::Success;
        }
        // The coupler finished cleanly: the participants follow at once.
        if procs
            .iter_mut()
            .any(|p| p.name == "coupler" && p.poll().is_some())
        {
            let t = Instant::now();
            while t.elapsed() < Duration::from_secs(10)
                && procs.iter_mut().any(|p| p.poll().is_none())
            {
                std::thread::sleep(Duration::from_millis(20));
            }
            if procs.iter_mut().any(|p| p.poll().is_none()) {
                teardown(procs, Duration::from_millis(0));
                return Outcome::Failed;
            }
            if procs
                .iter_mut()
                .all(|p| p.poll().is_some_and(|s| s.success()))
            {
                return Outcome::Success;
            }
            return Outcome::Failed;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Waits up to `grace` for the others to exit by themselves, then SIGTERM, 1 s (200 ms with
/// no grace: nothing has begun that a process could finish), SIGKILL.
fn teardown(procs: &mut [Supervised], grace: Duration) {
    let wait = |procs: &mut [Supervised], d: Duration| {
        let t = Instant::now();
        while t.elapsed() < d && procs.iter_mut().any(|p| p.poll().is_none()) {
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    wait(procs, grace);
    for p in procs.iter_mut() {
        p.signal(libc::SIGTERM);
    }
    wait(
        procs,
        if grace.is_zero() {
            Duration::from_millis(200)
        } else {
            Duration::from_secs(1)
        },
    );
    for p in procs.iter_mut() {
        if p.poll().is_none() {
            p.stopped_by_us = true;
        }
        p.kill_all();
    }
}

#[allow(clippy::too_many_arguments)]
fn spawn(
    name: &'static str,
    exe: &Path,
    args: &[String],
    run_id: &str,
    run_dir: &Path,
    console: &Arc<Console>,
    append: bool,
    env: &[(&str, PathBuf)],
    connected: &Arc<Mutex<Vec<String>>>,
) -> Result<Supervised, String> {
    if !exe.is_file() {
        return Err(format!(
            "the {name} executable {} does not exist (build it, or fix coupling.{name} in the case)",
            exe.display()
        ));
    }
    let log_path = run_dir.join(format!("{name}.log"));
    let log = std::fs::OpenOptions::new()
        .create(true)
        .write(true)
        .append(append)
        .truncate(!append)
        .open(&log_path)
        .map_err(|e| format!("cannot create {}: {e}", log_path.display()))?;
    let log = Arc::new(Mutex::new(std::io::BufWriter::new(log)));
    let mut cmd = Command::new(exe);
    cmd.args(args)
        .env(ipc_schema::transport::ENV_RUN_ID, run_id)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        // No colour codes in the log files.
        .env("NO_COLOR", "1");
    for (k, v) in env {
        cmd.env(k, v);
    }
    // SAFETY: only async-signal-safe calls between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            // Own process group: a terminal Ctrl-C reaches the supervisor only.
            libc::setpgid(0, 0);
            // Killed when the supervisor dies, whatever the cause.
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
            Ok(())
        });
    }
    let mut child = cmd
        .spawn()
        .map_err(|e| format!("cannot start {name} ({}): {e}", exe.display()))?;
    let last_error = Arc::new(Mutex::new(None));
    let last_line = Arc::new(Mutex::new(None));
    let mut readers = Vec::new();
    let pipes: Vec<Box<dyn std::io::Read + Send>> = [
        child
            .stdout
            .take()
            .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
        child
            .stderr
            .take()
            .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
    ]
    .into_iter()
    .flatten()
    .collect();
    for pipe in pipes {
        let (log, console, last_error) = (log.clone(), console.clone(), last_error.clone());
        let (last_line, connected) = (last_line.clone(), connected.clone());
        readers.push(std::thread::spawn(move || {
            for line in std::io::BufReader::new(pipe).lines() {
                let Ok(line) = line else { break };
                if let Ok(mut f) = log.lock() {
                    let _ = writeln!(f, "{line}");
                    let _ = f.flush();
                }
                if let Some(status) = format_progress(&line) {
                    console.progress(status);
                    continue;
                }
                if name == "coupler"
                    && let Some(who) = line.strip_prefix(CONNECTED_PREFIX)
                {
                    if let Ok(mut c) = connected.lock() {
                        c.push(who.trim().to_string());
                    }
                    continue;
                }
                if !line.trim().is_empty()
                    && let Ok(mut l) = last_line.lock()
                {
                    *l = Some(strip_log_prefix(&line).to_string());
                }
                if (line.contains("ERROR")
                    || line.starts_with("error")
                    || line.contains(": error:"))
                    && let Ok(mut e) = last_error.lock()
                {
                    *e = Some(strip_log_prefix(&line).to_string());
                }
                if echoed(name, &line) {
                    console.line(name, &line);
                }
            }
        }));
    }
    Ok(Supervised {
        name,
        child,
        status: None,
        last_error,
        last_line,
        connected: connected.clone(),
        stopped_by_us: false,
        readers,
    })
}

/// The message of a log line without timestamp and level.
/// Whether a participant's log line is echoed on the console: everything the coupler says,
/// and from fluid and solid all but their routine `INFO`/`DEBUG`/`TRACE` lines (the
/// solid's Newton history of every solve, for one), which stay in `<name>.log`.
/// `FSI_ECHO=all` echoes every line.
fn echoed(name: &str, line: &str) -> bool {
    if name == "coupler" || std::env::var(ipc_schema::transport::ENV_ECHO).is_ok_and(|v| v == "all")
    {
        return true;
    }
    let level = line.split_whitespace().nth(1).unwrap_or("");
    !matches!(level, "INFO" | "DEBUG" | "TRACE")
}

fn strip_log_prefix(line: &str) -> &str {
    for marker in ["ERROR ", "error: "] {
        if let Some(i) = line.find(marker) {
            return line[i + marker.len()..].trim();
        }
    }
    // `<time stamp>  WARN text`: the text
    let mut words = line.split_whitespace();
    if let (Some(stamp), Some(level)) = (words.next(), words.next())
        && stamp.starts_with(|c: char| c.is_ascii_digit())
        && matches!(level, "WARN" | "INFO" | "DEBUG" | "TRACE")
        && let Some(i) = line.find(level)
    {
        return line[i + level.len()..].trim();
    }
    line.trim()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_line_is_shown_readably() {
        let s = format_progress(
            "progress time=0.120000 end=0.500000 dt=0.01 step=12 windows=50 iterations=5 converged=1 elapsed=1.5 remaining=75.2",
        )
        .unwrap();
        assert_eq!(
            s,
            "t = 0.1200 / 0.5000 s (24 %)  dt = 0.01  window 12/50  coupling iterations 5  about 1m15s left"
        );
        assert!(format_progress("INFO something").is_none());
    }

    #[test]
    fn run_folder_keeps_the_path_below_cases() {
        let f = run_folder(Path::new("results"), Path::new("/x/cases/test/dummy"), "r1");
        assert_eq!(f, PathBuf::from("results/test/dummy/r1"));
        let f = run_folder(Path::new("results"), Path::new("/tmp/mycase"), "r1");
        assert_eq!(f, PathBuf::from("results/mycase/r1"));
    }

    #[test]
    fn results_inside_the_case_folder_are_refused() {
        let case = Path::new(env!("CARGO_MANIFEST_DIR")).join("../cases/test/dummy");
        let e = run(&RunOptions {
            case_dir: case.clone(),
            results: case.join("results"),
            exe_dir: PathBuf::from("."),
            resume: None,
            any_build: false,
        })
        .unwrap_err()
        .to_string();
        assert!(e.contains("lies inside the case folder"), "{e}");
        assert!(!case.join("results").exists());
    }

    #[test]
    fn routine_participant_lines_stay_in_the_log() {
        let info = "2026-12-13T09:00:00.1Z  INFO Newton residuals [1e2, 1e-3]";
        assert!(!echoed("solid", info));
        assert!(echoed("coupler", info));
        assert!(echoed("fluid", "2026-12-13T09:00:00.1Z  WARN slow"));
        assert!(echoed("fluid", "fluid-solver: bad case"));
    }

    #[test]
    fn error_text_loses_its_log_prefix() {
        assert_eq!(
            strip_log_prefix("2026-12-13T09:00:00Z ERROR fluid died (x)"),
            "fluid died (x)"
        );
        assert_eq!(strip_log_prefix("error: bad case"), "bad case");
    }
}
