//! Restart of a coupled run (issue 20): a run stopped at any window and resumed from its
//! last checkpoint ends with the same histories as the run that was not stopped, bitwise
//! (same machine, same thread counts); checkpoints of another case are refused.
//!
//! The random choices (which process is killed, at which window) print their seed; give
//! it back with `FSI_TEST_SEED=<seed>` to replay a failure.

use fsi_tests::restart::{
    Rng, differences, killed_and_resumed, leftovers, start_fsi, straight_run, wait, write_case,
};
use std::path::PathBuf;
use std::time::Duration;

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir()
        .join("fsi-tests")
        .join(format!("restart-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// 20 windows of 5 ms with a checkpoint every 4 (`cases/test/ice-smoke`, real solvers): a
/// random process gets SIGKILL after a random window past the first checkpoint; the resumed
/// run's histories equal the straight run's bitwise.
#[test]
fn a_run_killed_at_a_random_window_and_resumed_ends_as_the_straight_run() {
    let mut rng = Rng::from_env("killed-and-resumed");
    let root = scratch("kill");
    let case = write_case(&root.join("restart-case"), 0.1, 0.02);
    let straight = straight_run(&root.join("straight"), &case);
    let victim = ["fluid", "solid", "coupler"][rng.range(0, 3) as usize];
    let at = rng.range(5, 18) as usize;
    let stopped = killed_and_resumed(&root.join("killed"), &case, victim, at)
        .unwrap_or_else(|e| panic!("{victim} killed after window {at}: {e}"));
    let d = differences(&straight, &stopped.run_dir);
    assert!(
        d.is_empty(),
        "{victim} killed after {} windows: {d:?}",
        stopped.at_window
    );
    assert!(
        leftovers().iter().all(|l| !l.contains("restart-")),
        "{:?}",
        leftovers()
    );
    let _ = std::fs::remove_dir_all(&root);
}

/// SIGTERM to `fsi run`: the run stops at the next window after a checkpoint and exits
/// 143; `--resume` finishes it as the straight run. A resume with other physics (another
/// Young's modulus) or of a folder without a checkpoint is refused, saying why. The
/// processes never spin (`FSI_SPIN_US=0`), so the signal reaches the coupler asleep in its
/// wait for a reply, which must not end the run with an error (it did: "listener wait:
/// InterruptSignal", no checkpoint).
#[test]
fn a_run_stopped_by_sigterm_resumes_and_other_cases_are_refused() {
    let root = scratch("term");
    // 60 windows, checkpoints every 10
    let case = write_case(&root.join("term-case"), 0.3, 0.05);
    let results = root.join("stopped");
    std::fs::create_dir_all(&results).unwrap();
    let log = root.join("stopped.log");
    let mut child = fsi_tests::restart::start_fsi_with(
        &results,
        &[case.to_str().unwrap()],
        &log,
        &[("FSI_SPIN_US", "0")],
    );
    let t = std::time::Instant::now();
    let run_dir = loop {
        if let Some(d) = fsi_tests::restart::run_folder(&results, "term-case")
            && fsi_tests::restart::windows_done(&d) >= 15
        {
            break d;
        }
        assert!(t.elapsed() < Duration::from_secs(120), "no progress");
        std::thread::sleep(Duration::from_millis(5));
    };
    // SAFETY: kill(2) of our own child.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
    }
    let status = wait(&mut child, Duration::from_secs(120)).expect("fsi stops");
    let text = std::fs::read_to_string(&log).unwrap();
    assert_eq!(status.code(), Some(143), "{text}");
    assert!(text.contains("stopped by signal 15"), "{text}");
    let windows = fsi_tests::restart::windows_done(&run_dir);
    assert!(windows < 60, "stopped before the end: {windows} windows");

    // other physics (another Young's modulus): refused before anything starts
    let other = root.join("other-case");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(
        other.join("case.toml"),
        std::fs::read_to_string(case.join("case.toml"))
            .unwrap()
            .replace("youngs_modulus = 0.87e9", "youngs_modulus = 0.9e9"),
    )
    .unwrap();
    let dir = run_dir.to_str().unwrap();
    let log2 = root.join("other.log");
    let mut c = start_fsi(&results, &[other.to_str().unwrap(), "--resume", dir], &log2);
    let s = wait(&mut c, Duration::from_secs(60)).expect("exits");
    let text = std::fs::read_to_string(&log2).unwrap();
    assert!(!s.success() && text.contains("another case"), "{text}");
    // a folder without checkpoints
    let mut c = start_fsi(
        &results,
        &[case.to_str().unwrap(), "--resume", root.to_str().unwrap()],
        &log2,
    );
    let s = wait(&mut c, Duration::from_secs(60)).expect("exits");
    let text = std::fs::read_to_string(&log2).unwrap();
    assert!(
        !s.success() && text.contains("no complete checkpoint"),
        "{text}"
    );

    // the resume (case taken from the run folder) ends as the straight run
    let mut c = start_fsi(&results, &["--resume", dir], &log2);
    let s = wait(&mut c, Duration::from_secs(300)).expect("exits");
    assert!(s.success(), "{}", std::fs::read_to_string(&log2).unwrap());
    let straight = straight_run(&root.join("straight"), &case);
    let d = differences(&straight, &run_dir);
    assert!(d.is_empty(), "stopped after {windows} windows: {d:?}");
    let _ = std::fs::remove_dir_all(&root);
}
