//! Helpers for the process-spawning integration tests in `tests/tests/`.

#![warn(missing_docs)]

pub mod dummy;
pub mod restart;

use std::path::PathBuf;

/// The folder holding the workspace's executables for the profile the tests were built with
/// (`target/debug` or `target/release`). `.ci/run` builds them with `cargo build --workspace
/// --bins` before `cargo test`, because a test crate cannot make cargo build a sibling
/// package's binaries.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test-binary>, or target/<profile>/<binary> of this crate
    let dir = exe.parent().expect("target/<profile>");
    if dir.file_name().is_some_and(|n| n == "deps") {
        dir.parent().expect("target/<profile>").to_path_buf()
    } else {
        dir.to_path_buf()
    }
}

/// The repository root.
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

/// A spawned process, killed (SIGKILL) and reaped on drop so a failing assertion never
/// leaks one. Its stdout and stderr go to `<dir>/<name>.out` and `<dir>/<name>.log`.
pub struct Proc {
    /// Its name in messages and log files (`fluid`, `coupler`, ...).
    pub name: String,
    /// The process.
    pub child: std::process::Child,
    /// `<dir>/<name>.log`: its stderr.
    pub log: PathBuf,
    status: Option<std::process::ExitStatus>,
}

impl Proc {
    /// Starts `exe args...` with `FSI_RUN_ID = run_id`.
    pub fn spawn(
        name: &str,
        exe: &std::path::Path,
        args: &[&str],
        run_id: &str,
        dir: &std::path::Path,
    ) -> Proc {
        std::fs::create_dir_all(dir).expect("log folder");
        let log = dir.join(format!("{name}.log"));
        let out = std::fs::File::create(dir.join(format!("{name}.out"))).expect("stdout file");
        let err = std::fs::File::create(&log).expect("log file");
        let child = std::process::Command::new(exe)
            .args(args)
            .env(ipc_schema::transport::ENV_RUN_ID, run_id)
            .env("RUST_LOG", "info")
            .stdin(std::process::Stdio::null())
            .stdout(out)
            .stderr(err)
            .spawn()
            .unwrap_or_else(|e| {
                panic!(
                    "cannot start {}: {e} (run `cargo build --workspace --bins`)",
                    exe.display()
                )
            });
        Proc {
            name: name.to_string(),
            child,
            log,
            status: None,
        }
    }

    /// The exit status if it has exited (polled, never blocking).
    pub fn poll(&mut self) -> Option<std::process::ExitStatus> {
        if self.status.is_none() {
            self.status = self.child.try_wait().ok().flatten();
        }
        self.status
    }

    /// SIGKILL and reap.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        self.status = self.child.wait().ok();
    }

    /// What it wrote on stderr so far.
    pub fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Polls until every process has exited or `limit` has passed; the statuses (None = still
/// running) and the time it took.
pub fn wait_all(
    procs: &mut [&mut Proc],
    limit: std::time::Duration,
) -> (Vec<Option<std::process::ExitStatus>>, std::time::Duration) {
    let start = std::time::Instant::now();
    loop {
        let statuses: Vec<_> = procs.iter_mut().map(|p| p.poll()).collect();
        if statuses.iter().all(Option::is_some) || start.elapsed() >= limit {
            return (statuses, start.elapsed());
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

/// One test run: a unique run id, a scratch folder, and removal of both on drop (the
/// iceoryx2 resources through `Link::remove_resources`). Declare it before the `Proc`s so it
/// is dropped after them.
pub struct TestRun {
    /// The run's iceoryx2 link (its run id and services).
    pub link: ipc_schema::Link,
    /// The scratch folder of the run.
    pub dir: PathBuf,
}

impl TestRun {
    /// `tag` (a few characters) makes the id readable; pid and a counter make it unique.
    pub fn new(tag: &str) -> TestRun {
        use std::sync::atomic::{AtomicU32, Ordering};
        static N: AtomicU32 = AtomicU32::new(0);
        let id = format!(
            "t{}-{}-{tag}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        );
        Self::with_id(&id)
    }

    /// A run with a given id (to test that a killed run's leftovers do not block a new one).
    pub fn with_id(id: &str) -> TestRun {
        let link = ipc_schema::Link::new(id).expect("valid run id");
        let dir = std::env::temp_dir().join("fsi-tests").join(id);
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("scratch folder");
        TestRun { link, dir }
    }

    /// The run id.
    pub fn id(&self) -> &str {
        self.link.run_id()
    }

    /// Writes `<dir>/case/case.toml` for the dummies: `[coupling]` with the given lines on top
    /// of defaults (a key given replaces the default), and `[dummy]` with the given lines.
    pub fn write_case(&self, coupling: &str, dummy: &str) -> PathBuf {
        let case = self.dir.join("case");
        std::fs::create_dir_all(&case).expect("case folder");
        let defaults = [
            "dt = 0.01",
            "tolerance = 1e-8",
            "max_iterations = 30",
            "non_converged_fatal = true",
            "predictor = { type = \"linear\" }",
            "fluid = \"dummy-fluid\"",
            "solid = \"dummy-solid\"",
        ];
        let given = |key: &str| {
            coupling
                .lines()
                .any(|l| l.trim_start().starts_with(&format!("{key} ")))
        };
        let mut text = String::from("[coupling]\n");
        for d in defaults {
            let key = d.split(' ').next().unwrap_or("");
            if !given(key) {
                text += d;
                text += "\n";
            }
        }
        text += &format!("{coupling}\n[dummy]\n{dummy}\n");
        std::fs::write(case.join("case.toml"), text).expect("case file");
        case
    }

    /// Starts coupler, dummy fluid and dummy solid on `case`, writing into `<dir>/out`; extra
    /// arguments per participant.
    pub fn spawn_three(
        &self,
        case: &std::path::Path,
        fluid_extra: &[&str],
        solid_extra: &[&str],
    ) -> [Proc; 3] {
        self.spawn_with(
            case,
            ("dummy-fluid", fluid_extra),
            ("dummy-solid", solid_extra),
        )
    }

    /// Starts coupler and the named fluid and solid executables (with extra arguments) on
    /// `case`, writing into `<dir>/out`.
    pub fn spawn_with(
        &self,
        case: &std::path::Path,
        fluid: (&str, &[&str]),
        solid: (&str, &[&str]),
    ) -> [Proc; 3] {
        let out = self.dir.join("out");
        let (c, o) = (case.to_str().expect("utf-8"), out.to_str().expect("utf-8"));
        let bin = bin_dir();
        let participant = |name: &str, extra: &[&str]| {
            let mut args = vec!["couple", c, "--out", o];
            args.extend_from_slice(extra);
            Proc::spawn(name, &bin.join(name), &args, self.id(), &self.dir)
        };
        let fluid = participant(fluid.0, fluid.1);
        let solid = participant(solid.0, solid.1);
        let coupler = Proc::spawn(
            "coupler",
            &bin.join("coupler"),
            &["run", c, "--out", o],
            self.id(),
            &self.dir,
        );
        [coupler, fluid, solid]
    }
}

impl Drop for TestRun {
    fn drop(&mut self) {
        self.link.remove_resources();
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// A pseudo-random duration in [lo, hi) ms, different per call (no seed to manage).
pub fn random_ms(lo: u64, hi: u64) -> std::time::Duration {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos() as u64 ^ d.as_secs())
        .unwrap_or(0);
    // splitmix64 step
    let mut z = nanos.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    std::time::Duration::from_millis(lo + z % (hi - lo).max(1))
}

/// The rows of a CSV file with a header line, each as column name -> text (panics naming
/// the file if it cannot be read).
pub fn csv(path: &std::path::Path) -> Vec<std::collections::HashMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let head: Vec<String> = lines
        .next()
        .unwrap_or("")
        .split(',')
        .map(String::from)
        .collect();
    lines
        .map(|l| {
            head.iter()
                .cloned()
                .zip(l.split(',').map(String::from))
                .collect()
        })
        .collect()
}
