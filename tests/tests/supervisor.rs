//! `fsi run` as a user runs it: the supervisor starts the three processes of a case (here
//! the dummy participants), and stops all of them when one fails, on Ctrl-C, or when the
//! supervisor itself is killed.

use fsi_tests::{Proc, TestRun, bin_dir, random_ms, repo_root, wait_all};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Starts `fsi --results <dir>/results run <case>` from the repository root.
fn fsi_run(run: &TestRun, case: &Path) -> Proc {
    let results = run.dir.join("results");
    let mut p = Proc::spawn(
        "fsi",
        &bin_dir().join("fsi"),
        &[
            "--results",
            results.to_str().unwrap(),
            "run",
            case.to_str().unwrap(),
        ],
        run.id(),
        &run.dir,
    );
    p.name = "fsi".into();
    p
}

/// The run folder (results/<case>/<run-id>) once it exists.
fn run_folder(run: &TestRun) -> Option<PathBuf> {
    let case = run.dir.join("results").join("case");
    std::fs::read_dir(case)
        .ok()?
        .flatten()
        .map(|e| e.path())
        .next()
}

/// The children's pids from processes.json, waiting for it at most 10 s.
fn pids(run: &TestRun) -> Vec<(String, u32)> {
    let t = Instant::now();
    while t.elapsed() < Duration::from_secs(10) {
        if let Some(dir) = run_folder(run)
            && let Ok(text) = std::fs::read_to_string(dir.join("processes.json"))
            && let Ok(v) = serde_json::from_str::<serde_json::Value>(&text)
            && let Some(m) = v.as_object()
        {
            return m
                .iter()
                .filter_map(|(k, v)| Some((k.clone(), v.as_u64()? as u32)))
                .collect();
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    panic!("no processes.json under {}", run.dir.display());
}

/// Alive = exists and is not a zombie.
fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .and_then(|s| {
            s.rsplit(')')
                .next()
                .map(|r| !r.trim_start().starts_with('Z'))
        })
        .unwrap_or(false)
}

fn all_gone(pids: &[(String, u32)], within: Duration) -> bool {
    let t = Instant::now();
    while t.elapsed() < within {
        if pids.iter().all(|(_, p)| !alive(*p)) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

fn signal(pid: u32, sig: &str) {
    let ok = std::process::Command::new("kill")
        .args([sig, &pid.to_string()])
        .status()
        .is_ok_and(|s| s.success());
    assert!(ok, "kill {sig} {pid}");
}

fn slow_case(run: &TestRun) -> PathBuf {
    run.write_case("end_time = 100.0", "delay_ms = 5")
}

#[test]
fn fsi_run_of_the_dummy_case_succeeds() {
    let run = TestRun::new("sv");
    let case = repo_root().join("cases/test/dummy");
    let mut fsi = fsi_run(&run, &case);
    let (st, _) = wait_all(&mut [&mut fsi], Duration::from_secs(30));
    let text = fsi.log_text();
    assert!(st[0].is_some_and(|s| s.success()), "{st:?}\n{text}");
    let dir = run.dir.join("results/test/dummy");
    let folder = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .next()
        .unwrap()
        .path();
    for f in [
        "fluid.log",
        "solid.log",
        "coupler.log",
        "case/case.toml",
        "coupling_steps.csv",
    ] {
        assert!(
            folder.join(f).is_file(),
            "{f} missing in {}",
            folder.display()
        );
    }
    let steps = std::fs::read_to_string(folder.join("coupling_steps.csv")).unwrap();
    assert_eq!(steps.lines().count(), 51, "header + 50 windows");
    // the coupler's lines are echoed; the participants' routine INFO lines stay in their logs
    assert!(
        text.contains("[coupler]") && text.contains("finished"),
        "{text}"
    );
    let fluid_log = std::fs::read_to_string(folder.join("fluid.log")).unwrap();
    assert!(fluid_log.contains("accepted by the coupler"), "{fluid_log}");
}

#[test]
fn fsi_names_a_killed_participant_and_stops_the_others() {
    let run = TestRun::new("svk");
    let case = slow_case(&run);
    let mut fsi = fsi_run(&run, &case);
    let pids = pids(&run);
    std::thread::sleep(random_ms(300, 1200));
    let victim = ["fluid", "solid"][random_ms(0, 2).as_millis() as usize];
    let pid = pids.iter().find(|(n, _)| n == victim).unwrap().1;
    signal(pid, "-9");
    let (st, took) = wait_all(&mut [&mut fsi], Duration::from_secs(5));
    let text = fsi.log_text();
    assert!(
        st[0].is_some_and(|s| !s.success()),
        "fsi still running {took:?} after the kill\n{text}"
    );
    assert!(
        text.contains(&format!("{victim} failed: killed by SIGKILL")),
        "{text}"
    );
    assert!(all_gone(&pids, Duration::from_secs(1)), "orphans: {pids:?}");
}

#[test]
fn ctrl_c_stops_all_three() {
    let run = TestRun::new("svc");
    let case = slow_case(&run);
    let mut fsi = fsi_run(&run, &case);
    let pids = pids(&run);
    std::thread::sleep(random_ms(200, 800));
    signal(fsi.child.id(), "-INT");
    let (st, _) = wait_all(&mut [&mut fsi], Duration::from_secs(5));
    let text = fsi.log_text();
    assert_eq!(st[0].and_then(|s| s.code()), Some(130), "{text}");
    assert!(text.contains("interrupted by Ctrl-C"), "{text}");
    assert!(all_gone(&pids, Duration::from_secs(1)), "orphans: {pids:?}");
}

#[test]
fn killed_supervisor_leaves_no_orphans() {
    let run = TestRun::new("svx");
    let case = slow_case(&run);
    let mut fsi = fsi_run(&run, &case);
    let pids = pids(&run);
    std::thread::sleep(random_ms(200, 800));
    fsi.kill();
    assert!(all_gone(&pids, Duration::from_secs(5)), "orphans: {pids:?}");
    // Nobody cleaned up after the killed supervisor: its run is stale now (the next
    // `fsi run` removes such runs); remove it here.
    let folder = run_folder(&run).expect("run folder");
    let id = folder.file_name().unwrap().to_string_lossy().to_string();
    let link = ipc_schema::Link::new(&id).unwrap();
    assert!(link.is_stale().unwrap());
    link.remove_resources();
}

/// Class "leftovers of a killed supervisor": the next run removes them at once (their
/// supervisor, named by the run id, is dead and so are their nodes), not a minute later.
#[test]
fn the_next_run_removes_a_killed_runs_shared_memory_at_once() {
    let run = TestRun::new("svl");
    let case = slow_case(&run);
    let mut fsi = fsi_run(&run, &case);
    let pids = pids(&run);
    std::thread::sleep(random_ms(300, 800));
    fsi.kill();
    assert!(all_gone(&pids, Duration::from_secs(5)), "orphans: {pids:?}");
    let folder = run_folder(&run).expect("run folder");
    let id = folder.file_name().unwrap().to_string_lossy().to_string();
    let link = ipc_schema::Link::new(&id).unwrap();
    assert!(
        link.root_path().exists(),
        "the killed run left nothing to clean"
    );
    let next = TestRun::new("svm");
    let mut fsi = fsi_run(&next, &repo_root().join("cases/test/dummy"));
    let (st, _) = wait_all(&mut [&mut fsi], Duration::from_secs(30));
    let text = fsi.log_text();
    assert!(st[0].is_some_and(|s| s.success()), "{text}");
    assert!(
        text.contains(&format!(
            "removed the shared memory left by killed run {id}"
        )),
        "{text}"
    );
    assert!(!link.root_path().exists());
    let prefix = link.prefix();
    let left: Vec<_> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}
