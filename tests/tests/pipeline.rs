//! The three-process pipeline with the dummy participants: coupler + dummy-fluid +
//! dummy-solid as separate processes over iceoryx2, each test in its own run (domain).

use fsi_tests::{Proc, TestRun, csv, random_ms, wait_all};
use std::time::Duration;

/// ∫ d_y dx over the sheet from the dummy solid's final state (trapezoidal weights). Its
/// exact value is 2 L P sin(2π t/T) / (π (k + c)); nodal values themselves oscillate by a few
/// per cent because a conservative mapping onto a spring bed with no stiffness between
/// nodes passes the face-to-node load splitting straight into the displacement.
fn displaced_area(out: &std::path::Path) -> f64 {
    let rows = csv(&out.join("dummy_solid.csv"));
    let x: Vec<f64> = rows.iter().map(|r| r["x"].parse().unwrap()).collect();
    let d: Vec<f64> = rows.iter().map(|r| r["d_y"].parse().unwrap()).collect();
    (1..x.len())
        .map(|i| 0.5 * (d[i] + d[i - 1]) * (x[i] - x[i - 1]))
        .sum()
}

/// Waits (at most 20 s) until `p`'s log contains `text`.
fn wait_for_log(p: &Proc, text: &str) {
    let t = std::time::Instant::now();
    while t.elapsed() < Duration::from_secs(20) {
        if p.log_text().contains(text) {
            return;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    panic!("{} never logged {text:?}:\n{}", p.name, p.log_text());
}

/// Both participants connected: from here on a kill is a kill "mid-run".
fn wait_connected(procs: &[Proc; 3]) {
    wait_for_log(&procs[1], "accepted by the coupler");
    wait_for_log(&procs[2], "accepted by the coupler");
}

fn logs(procs: &[&Proc]) -> String {
    procs
        .iter()
        .map(|p| format!("--- {}\n{}", p.name, p.log_text()))
        .collect()
}

/// Runs a normal coupled run to the end and checks it; returns the mean iterations.
fn normal_run(run: &TestRun, acceleration: &str) -> f64 {
    // end_time 0.25 s = a quarter period: the forcing is at its maximum at the end.
    let case = run.write_case(
        &format!("end_time = 0.25\nacceleration = {acceleration}"),
        "",
    );
    let [mut coupler, mut fluid, mut solid] = run.spawn_three(&case, &[], &[]);
    let (st, _) = wait_all(
        &mut [&mut coupler, &mut fluid, &mut solid],
        Duration::from_secs(30),
    );
    let all = logs(&[&coupler, &fluid, &solid]);
    assert!(
        st.iter().all(|s| s.is_some_and(|s| s.success())),
        "{st:?}\n{all}"
    );
    let out = run.dir.join("out");
    let steps = csv(&out.join("coupling_steps.csv"));
    assert_eq!(steps.len(), 25);
    assert!(
        steps.iter().all(|r| r["converged"] == "1"),
        "a window did not converge"
    );
    let iterations = csv(&out.join("coupling_iterations.csv"));
    let total: usize = steps
        .iter()
        .map(|r| r["iterations"].parse::<usize>().unwrap())
        .sum();
    assert_eq!(iterations.len(), total);
    let area = displaced_area(&out);
    let exact = 2.0 / std::f64::consts::PI * 10.0 / 300.0;
    assert!(
        (area - exact).abs() < 1e-2 * exact,
        "displaced area {area} vs {exact}"
    );
    total as f64 / steps.len() as f64
}

#[test]
fn coupled_run_converges_every_window_and_iqn_beats_aitken() {
    let run = TestRun::new("ok");
    let iqn = normal_run(
        &run,
        "{ type = \"iqn-ils\", initial_relaxation = 0.3, reuse = 4 }",
    );
    let run = TestRun::new("oka");
    let aitken = normal_run(&run, "{ type = \"aitken\", initial_relaxation = 0.3 }");
    eprintln!("mean coupling iterations per window: IQN-ILS {iqn:.2}, Aitken {aitken:.2}");
    assert!(iqn < aitken, "IQN-ILS {iqn} vs Aitken {aitken}");
}

/// Starts a slow run (5 ms per solve, far longer than the test), kills one process at a
/// random moment after both participants have connected, and checks the others end within
/// 5 s, non-zero, naming the dead one.
fn kill_one(victim: usize) {
    let run = TestRun::new(["kc", "kf", "ks"][victim]);
    let case = run.write_case("end_time = 100.0", "delay_ms = 5");
    let mut procs = run.spawn_three(&case, &[], &[]);
    wait_connected(&procs);
    let at = random_ms(0, 1200);
    std::thread::sleep(at);
    for p in procs.iter_mut() {
        assert!(
            p.poll().is_none(),
            "{} ended before the kill:\n{}",
            p.name,
            p.log_text()
        );
    }
    procs[victim].kill();
    let [coupler, fluid, solid] = &mut procs;
    let (st, took) = wait_all(&mut [coupler, fluid, solid], Duration::from_secs(5));
    let all = logs(&[&procs[0], &procs[1], &procs[2]]);
    assert!(
        st.iter().all(Option::is_some),
        "still running 5 s after the kill at {at:?}:\n{all}"
    );
    for (i, s) in st.iter().enumerate() {
        assert!(
            !s.unwrap().success(),
            "{} exited 0 after the kill:\n{all}",
            procs[i].name
        );
    }
    let expected = [
        "coupler died",
        "fluid (dummy-fluid, pid",
        "solid (dummy-solid, pid",
    ][victim];
    let reporter = if victim == 0 { &procs[1] } else { &procs[0] };
    let text = reporter.log_text();
    assert!(
        text.contains(expected) && text.contains("died"),
        "{}: {text}",
        reporter.name
    );
    eprintln!(
        "killed {} at {at:?}; the run ended {took:?} later",
        procs[victim].name
    );
}

#[test]
fn killed_coupler_ends_the_run() {
    kill_one(0);
}

#[test]
fn killed_fluid_ends_the_run() {
    kill_one(1);
}

#[test]
fn killed_solid_ends_the_run() {
    kill_one(2);
}

#[test]
fn version_mismatch_is_refused() {
    let run = TestRun::new("vm");
    let case = run.write_case("end_time = 0.1", "");
    let theirs = (ipc_schema::SCHEMA_VERSION + 1).to_string();
    let [mut coupler, mut fluid, mut solid] =
        run.spawn_three(&case, &[], &["--schema-version", &theirs]);
    let (st, _) = wait_all(
        &mut [&mut coupler, &mut fluid, &mut solid],
        Duration::from_secs(10),
    );
    let all = logs(&[&coupler, &fluid, &solid]);
    assert!(
        st.iter().all(|s| s.is_some_and(|s| !s.success())),
        "{st:?}\n{all}"
    );
    let ours = ipc_schema::SCHEMA_VERSION;
    for p in [&coupler, &solid] {
        let text = p.log_text();
        assert!(
            text.contains(&format!("ipc-schema version {theirs}"))
                && text.contains(&format!("version {ours}")),
            "{}: {text}",
            p.name
        );
    }
}

#[test]
fn failing_participant_is_named() {
    let run = TestRun::new("fail");
    let case = run.write_case("end_time = 0.1", "");
    let [mut coupler, mut fluid, mut solid] = run.spawn_three(&case, &["--fail-at-step", "3"], &[]);
    let (st, _) = wait_all(
        &mut [&mut coupler, &mut fluid, &mut solid],
        Duration::from_secs(10),
    );
    let all = logs(&[&coupler, &fluid, &solid]);
    assert!(
        st.iter().all(|s| s.is_some_and(|s| !s.success())),
        "{st:?}\n{all}"
    );
    let text = coupler.log_text();
    assert!(
        text.contains("fluid (dummy-fluid, pid") && text.contains("failed in step 3"),
        "{text}"
    );
    assert!(
        fluid.log_text().contains("deliberate failure at step 3"),
        "{all}"
    );
}

/// A participant that returns a NaN stops the run with a message naming the window, the
/// iteration, the participant and the quantity.
#[test]
fn a_non_finite_output_stops_the_run_naming_who_and_what() {
    let run = TestRun::new("nan");
    let case = run.write_case("end_time = 0.1", "");
    let [mut coupler, mut fluid, mut solid] = run.spawn_three(&case, &["--nan-at-step", "3"], &[]);
    let (st, _) = wait_all(
        &mut [&mut coupler, &mut fluid, &mut solid],
        Duration::from_secs(10),
    );
    let all = logs(&[&coupler, &fluid, &solid]);
    assert!(st[0].is_some_and(|s| !s.success()), "{st:?}\n{all}");
    let text = coupler.log_text();
    assert!(
        text.contains("fluid (dummy-fluid, pid")
            && text.contains("non-finite interface face force (value 1) in time window 3")
            && text.contains("iteration 0"),
        "{text}"
    );
}

/// Plain (unrelaxed) iterations with a restoring pressure four times the spring's
/// stiffness grow the residual fourfold each iteration: the run stops as diverging, naming
/// the window, long before max_iterations.
#[test]
fn diverging_coupling_iterations_stop_the_run() {
    let run = TestRun::new("div");
    let case = run.write_case(
        "end_time = 0.1\nacceleration = { type = \"constant\", relaxation = 1.0 }\nmax_iterations = 50",
        "restoring = 400.0",
    );
    let [mut coupler, mut fluid, mut solid] = run.spawn_three(&case, &[], &[]);
    let (st, _) = wait_all(
        &mut [&mut coupler, &mut fluid, &mut solid],
        Duration::from_secs(20),
    );
    let all = logs(&[&coupler, &fluid, &solid]);
    assert!(st[0].is_some_and(|s| !s.success()), "{st:?}\n{all}");
    let text = coupler.log_text();
    assert!(
        text.contains("the coupling iterations diverge in time window 0"),
        "{text}"
    );
}

#[test]
fn two_concurrent_runs_do_not_interfere() {
    let (a, b) = (TestRun::new("ca"), TestRun::new("cb"));
    // Different forcing so that a mixed-up exchange would show in the results.
    let case_a = a.write_case("end_time = 0.25", "pressure = 10.0\ndelay_ms = 1");
    let case_b = b.write_case("end_time = 0.25", "pressure = -20.0\ndelay_ms = 1");
    let [mut c1, mut f1, mut s1] = a.spawn_three(&case_a, &[], &[]);
    let [mut c2, mut f2, mut s2] = b.spawn_three(&case_b, &[], &[]);
    let (st, _) = wait_all(
        &mut [&mut c1, &mut f1, &mut s1, &mut c2, &mut f2, &mut s2],
        Duration::from_secs(30),
    );
    let all = logs(&[&c1, &f1, &s1, &c2, &f2, &s2]);
    assert!(
        st.iter().all(|s| s.is_some_and(|s| s.success())),
        "{st:?}\n{all}"
    );
    for (run, p) in [(&a, 10.0), (&b, -20.0)] {
        let area = displaced_area(&run.dir.join("out"));
        let exact = 2.0 / std::f64::consts::PI * p / 300.0;
        assert!(
            (area - exact).abs() < 1e-2 * exact.abs(),
            "run {}: {area} vs {exact}",
            run.id()
        );
    }
}

#[test]
fn leftovers_of_a_killed_run_do_not_block_the_next() {
    let id = format!("t{}-left", std::process::id());
    {
        // A run killed -9 all at once leaves its shared memory and node files behind.
        let run = TestRun::with_id(&id);
        let case = run.write_case("end_time = 100.0", "delay_ms = 2");
        let mut procs = run.spawn_three(&case, &[], &[]);
        wait_connected(&procs);
        std::thread::sleep(Duration::from_millis(300));
        assert!(!run.link.is_stale().unwrap(), "a live run is not stale");
        for p in procs.iter_mut() {
            assert!(
                p.poll().is_none(),
                "{} ended early:\n{}",
                p.name,
                p.log_text()
            );
            p.kill();
        }
        assert!(run.link.is_stale().unwrap(), "a killed run is stale");
        std::mem::forget(run); // keep its leftovers: no cleanup on drop
    }
    let leftovers = std::fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with(&format!("fsi_{id}_"))
        })
        .count();
    eprintln!("{leftovers} shared-memory files left by the killed run");
    // The same run id again (the worst case: same prefix, same service names).
    let run = TestRun::with_id(&id);
    let case = run.write_case("end_time = 0.1", "");
    let [mut coupler, mut fluid, mut solid] = run.spawn_three(&case, &[], &[]);
    let (st, _) = wait_all(
        &mut [&mut coupler, &mut fluid, &mut solid],
        Duration::from_secs(20),
    );
    let all = logs(&[&coupler, &fluid, &solid]);
    assert!(
        st.iter().all(|s| s.is_some_and(|s| s.success())),
        "{st:?}\n{all}"
    );
}

/// With 1.5 s solves a kill almost always lands inside a solve: the coupler must notice the
/// death of the participant it is *not* waiting for, and a participant stuck in a solve
/// must notice a dead coupler (driver watchdog), both well within 5 s.
#[test]
fn death_during_a_long_solve_ends_the_run() {
    let (a, b) = (TestRun::new("lc"), TestRun::new("ls"));
    let case_a = a.write_case("end_time = 100.0", "delay_ms = 1500");
    let case_b = b.write_case("end_time = 100.0", "delay_ms = 1500");
    let mut pa = a.spawn_three(&case_a, &[], &[]);
    let mut pb = b.spawn_three(&case_b, &[], &[]);
    wait_connected(&pa);
    wait_connected(&pb);
    std::thread::sleep(random_ms(0, 1500));
    pa[0].kill(); // coupler of run a
    pb[2].kill(); // solid of run b, while the coupler waits for the fluid's solve
    let [c1, f1, s1] = &mut pa;
    let [c2, f2, s2] = &mut pb;
    let (st, took) = wait_all(&mut [c1, f1, s1, c2, f2, s2], Duration::from_secs(5));
    let all = logs(&[&pa[0], &pa[1], &pa[2], &pb[0], &pb[1], &pb[2]]);
    assert!(
        st.iter().all(|s| s.is_some_and(|s| !s.success())),
        "{st:?} after {took:?}\n{all}"
    );
    assert!(
        pb[0].log_text().contains("solid (dummy-solid, pid"),
        "{all}"
    );
    eprintln!("both runs ended {took:?} after the kills");
}

/// Windows that do not converge within `max_iterations` are counted and reported, and stop
/// the run only when `non_converged_fatal = true`.
#[test]
fn non_converged_windows_are_counted_or_fatal() {
    let (a, b) = (TestRun::new("nc"), TestRun::new("ncf"));
    // Constant relaxation 0.3 on a map with factor c/k = 2 contracts by 0.1 per iteration:
    // 3 iterations cannot reach 1e-8.
    let slow = "end_time = 0.05\nacceleration = { type = \"constant\", relaxation = 0.3 }\nmax_iterations = 3";
    let case_a = a.write_case(&format!("{slow}\nnon_converged_fatal = false"), "");
    let case_b = b.write_case(slow, "");
    let mut pa = a.spawn_three(&case_a, &[], &[]);
    let mut pb = b.spawn_three(&case_b, &[], &[]);
    let [c1, f1, s1] = &mut pa;
    let [c2, f2, s2] = &mut pb;
    let (st, _) = wait_all(&mut [c1, f1, s1, c2, f2, s2], Duration::from_secs(20));
    let all = logs(&[&pa[0], &pa[1], &pa[2], &pb[0], &pb[1], &pb[2]]);
    assert!(
        st[..3].iter().all(|s| s.is_some_and(|s| s.success())),
        "{st:?}\n{all}"
    );
    assert!(
        st[3..].iter().all(|s| s.is_some_and(|s| !s.success())),
        "{st:?}\n{all}"
    );
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(a.dir.join("out/coupling_summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(summary["non_converged_windows"], 5, "{summary}");
    assert!(
        pa[0]
            .log_text()
            .contains("not converged after 3 iterations"),
        "{all}"
    );
    let text = pb[0].log_text();
    assert!(
        text.contains("time window 0 (t = 0.000000 s) did not converge in 3 iterations")
            && text.contains("non_converged_fatal = true"),
        "{text}"
    );
}

/// The real solid-solver in the pipeline, against the dummy pressure "fluid"
/// (`cases/test/solid-dummy`): every window converges and the sheet's bottom mid-point
/// rises by a few mm at t = T/4, between the bending-shared estimate P/(c + D π⁴/L⁴) = 2.0 mm
/// and the bed-only bound P/c = 5.1 mm.
#[test]
fn real_solid_with_the_dummy_fluid() {
    let run = TestRun::new("rs");
    let case = fsi_tests::repo_root().join("cases/test/solid-dummy");
    let [mut coupler, mut fluid, mut solid] =
        run.spawn_with(&case, ("dummy-fluid", &[]), ("solid-solver", &[]));
    let (st, _) = wait_all(
        &mut [&mut coupler, &mut fluid, &mut solid],
        Duration::from_secs(60),
    );
    let all = logs(&[&coupler, &fluid, &solid]);
    assert!(
        st.iter().all(|s| s.is_some_and(|s| s.success())),
        "{st:?}\n{all}"
    );
    let out = run.dir.join("out");
    let steps = csv(&out.join("coupling_steps.csv"));
    assert_eq!(steps.len(), 50);
    assert!(
        steps.iter().all(|r| r["converged"] == "1"),
        "a window did not converge"
    );
    let points = csv(&out.join("points.csv"));
    let quarter = points
        .iter()
        .find(|r| (r["time"].parse::<f64>().unwrap() - 0.25).abs() < 1e-9)
        .expect("row at t = 0.25");
    let uy: f64 = quarter["mid_uy"].parse().unwrap();
    assert!(
        (2.0e-3..5.1e-3).contains(&uy),
        "mid-point rise {uy} m at t = T/4"
    );
}

/// Runs `case` with the real fluid-solver and solid-solver, asserts that all three processes
/// succeed (their logs in the message otherwise) and returns the run folder.
fn run_real(run: &TestRun, case: &std::path::Path) -> std::path::PathBuf {
    let [mut coupler, mut fluid, mut solid] =
        run.spawn_with(case, ("fluid-solver", &[]), ("solid-solver", &[]));
    let (st, _) = wait_all(
        &mut [&mut coupler, &mut fluid, &mut solid],
        Duration::from_secs(300),
    );
    let all = logs(&[&coupler, &fluid, &solid]);
    assert!(
        st.iter().all(|s| s.is_some_and(|s| s.success())),
        "{st:?}\n{all}"
    );
    run.dir.join("out")
}

/// The real fluid-solver and solid-solver through the pipeline (`cases/test/ice-smoke`: a
/// coarse tank with the case-19 ice and barriers, ten windows): every window converges, the
/// sheet starts from its floating equilibrium (the vertical fluid force equals its weight
/// ρ_ice g L t and its mid-point hardly moves), and every history is written.
#[test]
fn real_fluid_and_solid() {
    let run = TestRun::new("fs");
    let case = fsi_tests::repo_root().join("cases/test/ice-smoke");
    let out = run_real(&run, &case);
    let steps = csv(&out.join("coupling_steps.csv"));
    assert_eq!(steps.len(), 10);
    assert!(
        steps.iter().all(|r| r["converged"] == "1"),
        "a window did not converge"
    );
    let weight = 910.0 * 9.81 * 1.0 * 0.01;
    for r in csv(&out.join("fluid_forces.csv")) {
        let fy: f64 =
            r["fy_pressure"].parse::<f64>().unwrap() + r["fy_viscous"].parse::<f64>().unwrap();
        assert!(
            (fy / weight - 1.0).abs() < 1e-3,
            "vertical force {fy} N/m vs weight {weight}"
        );
    }
    for r in csv(&out.join("points.csv")) {
        let uy: f64 = r["C_uy"].parse().unwrap();
        assert!(
            uy.abs() < 1e-5,
            "mid-point moved {uy} m at t = {}",
            r["time"]
        );
    }
    // a row per committed window plus the initial state (fluid_steps: per solve only)
    for (f, rows) in [
        ("gauges.csv", 11),
        ("overwash.csv", 11),
        ("fluid_points.csv", 11),
        ("fluid_steps.csv", 10),
        ("energy.csv", 11),
    ] {
        assert_eq!(csv(&out.join(f)).len(), rows, "{f}");
    }
}

/// Adaptive time windows (`coupling.time_window = { type = "adaptive", ... }`) on the real
/// fluid and solid (`cases/test/ice-smoke`, the first window 2 ms): each window is at most
/// `max_growth` (1.2) times the one before and `max_dt`, the fluid's Courant number stays at
/// its `max_courant`, the windows end exactly at `end_time`, and every window converges.
#[test]
fn adaptive_windows_follow_the_fluids_courant_number() {
    let run = TestRun::new("aw");
    let text =
        std::fs::read_to_string(fsi_tests::repo_root().join("cases/test/ice-smoke/case.toml"))
            .unwrap()
            .replace(
                "dt = 0.005\nend_time = 0.05",
                "dt = 0.002\nend_time = 0.05\ntime_window = { type = \"adaptive\", max_dt = 0.01 }",
            )
            .replacen("grading = 4.0\n", "grading = 4.0\nmax_courant = 3e-4\n", 1);
    assert!(text.contains("adaptive") && text.contains("max_courant"));
    let case = run.dir.join("case");
    std::fs::create_dir_all(&case).unwrap();
    std::fs::write(case.join("case.toml"), text).unwrap();
    let out = run_real(&run, &case);
    let steps = csv(&out.join("coupling_steps.csv"));
    let num = |r: &std::collections::HashMap<String, String>, k: &str| r[k].parse::<f64>().unwrap();
    let dts: Vec<f64> = steps.iter().map(|r| num(r, "dt")).collect();
    assert_eq!(dts[0], 0.002);
    for w in dts.windows(2) {
        assert!(
            w[1] <= 1.2 * w[0] * (1.0 + 1e-12) && w[1] <= 0.01 + 1e-15,
            "{dts:?}"
        );
    }
    assert!(
        steps.iter().all(|r| r["converged"] == "1"),
        "a window did not converge"
    );
    let end = num(steps.last().unwrap(), "time");
    assert!((end - 0.05).abs() < 1e-12, "last window ends at {end}");
    assert!((dts.iter().sum::<f64>() - 0.05).abs() < 1e-12);
    // the Courant number of each committed solve (taken at its start) against the limit
    let courant: Vec<f64> = csv(&out.join("fluid_steps.csv"))
        .iter()
        .map(|r| num(r, "courant"))
        .collect();
    assert_eq!(courant.len(), dts.len());
    let limited = dts
        .windows(2)
        .filter(|w| w[1] < 1.2 * w[0] * (1.0 - 1e-9))
        .count();
    assert!(
        courant.iter().all(|&c| c < 3e-4 * 1.2),
        "Courant numbers {courant:?} for windows {dts:?}"
    );
    assert!(
        limited > 0,
        "the Courant limit never bit: {dts:?} {courant:?}"
    );
}
