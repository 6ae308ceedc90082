//! The participant API (checkpoint, coupling iterations, interface), time integrators, and
//! failure handling.

use solid_solver::config::{Fixed, Integrator, Probe, Traction};
use solid_solver::{Solid, SolidConfig};

/// A clamped 0.5 m x 0.02 m strip (steel-like rubber, soft enough for visible motion).
fn strip() -> SolidConfig {
    let mut cfg = SolidConfig::rectangle(0.5, 0.02, [10, 2], 1000.0, 1e6, 0.3);
    cfg.fixed.push(Fixed {
        patch: Some("left".into()),
        point: None,
        components: solid_solver::config::HeldComponents::Xy,
    });
    cfg.interface = vec!["top".into(), "right".into(), "bottom".into()];
    cfg
}

#[test]
fn interface_geometry_lists_patch_nodes_and_outward_normals() {
    let s = Solid::new(strip()).unwrap();
    let g = s.interface();
    // top 21 nodes + right 5 (one shared corner) + bottom 21 (one shared corner).
    assert_eq!(g.points.len(), 21 + 4 + 20);
    assert_eq!(g.segments.len(), 10 + 2 + 10);
    assert_eq!(g.patches, ["top", "right", "bottom"]);
    for (seg, (n, p)) in g
        .segments
        .iter()
        .zip(g.normals.iter().zip(&g.segment_patch))
    {
        let want = match g.patches[*p as usize].as_str() {
            "top" => [0.0, 1.0],
            "right" => [1.0, 0.0],
            _ => [0.0, -1.0],
        };
        assert_eq!(*n, want);
        // The mid node lies halfway between the ends.
        let [a, b, m] = [0, 1, 2].map(|k| g.points[seg[k] as usize]);
        assert!(((a[0] + b[0]) / 2.0 - m[0]).abs() < 1e-12);
    }
}

#[test]
fn coupling_iterations_resolve_the_same_step_and_restore_is_exact() {
    let mut s = Solid::new(strip()).unwrap();
    let n_if = s.interface().points.len();
    let mut f = vec![0.0; 2 * n_if];
    // Downward force on the right-end interface nodes.
    for (k, p) in s.interface().points.iter().enumerate() {
        if p[0] > 0.5 - 1e-9 {
            f[2 * k + 1] = -2.0;
        }
    }
    s.set_interface_nodal_forces(&f).unwrap();
    for _ in 0..5 {
        s.solve_step(0.01).unwrap();
        s.advance();
    }
    let start = s.save_state();
    let first = s.solve_step(0.01).unwrap();
    let (d1, v1) = (s.interface_displacement(), s.interface_velocity());
    // A second coupling iteration with other forces, then back to the first forces.
    let f2: Vec<f64> = f.iter().map(|x| 3.0 * x).collect();
    s.restore_state(&start).unwrap();
    s.set_interface_nodal_forces(&f2).unwrap();
    s.solve_step(0.01).unwrap();
    assert_ne!(s.interface_displacement(), d1);
    s.restore_state(&start).unwrap();
    s.set_interface_nodal_forces(&f).unwrap();
    let again = s.solve_step(0.01).unwrap();
    assert_eq!(s.interface_displacement(), d1);
    assert_eq!(s.interface_velocity(), v1);
    assert_eq!(first, again);
    assert!(s.advance());
    assert!(!s.advance());
    assert!((s.state().time - 0.06).abs() < 1e-12);
    // The state serializes for restart (JSON here; to the last bit or so).
    let text = serde_json::to_string(&start).unwrap();
    let back: solid_solver::State = serde_json::from_str(&text).unwrap();
    for (a, b) in back
        .u
        .iter()
        .zip(&start.u)
        .chain(back.v.iter().zip(&start.v))
    {
        assert!((a - b).abs() <= 1e-15 * b.abs());
    }
    // Wrong sizes are errors.
    let e = s.set_interface_nodal_forces(&[1.0]).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "interface nodal forces: expected {} values, got 1",
            2 * n_if
        )
    );
}

#[test]
fn generalized_alpha_damps_and_newmark_keeps_energy() {
    let run = |integrator: Integrator| {
        let mut cfg = strip();
        cfg.integrator = integrator;
        cfg.rho_infinity = 0.0;
        // Suddenly applied tip traction: excites many modes.
        cfg.traction.push(Traction {
            patch: "right".into(),
            x: "0".into(),
            y: "-200".into(),
        });
        let mut s = Solid::new(cfg).unwrap();
        let mut last = 0.0;
        for _ in 0..200 {
            s.solve_step(0.005).unwrap();
            s.advance();
            last = s.energies(&s.state().clone()).total();
        }
        let e = s.energies(&s.state().clone());
        (last, e.external_work)
    };
    let (newmark, work) = run(Integrator::Newmark);
    // Average acceleration conserves energy exactly for a linear system; for this moderately
    // nonlinear strip it is second-order accurate: a few 1e-6 of the work here.
    assert!(
        newmark.abs() < 1e-4 * work,
        "Newmark energy balance {newmark} of {work}"
    );
    let (alpha, work) = run(Integrator::GeneralizedAlpha);
    // Numerical dissipation (rho_inf = 0): the stored energy falls short of the work done, by
    // far more than Newmark's error (mostly the high modes are damped, so it is small).
    assert!(
        alpha < -100.0 * newmark.abs(),
        "generalized-alpha balance {alpha} of {work}, Newmark {newmark}"
    );
}

#[test]
fn newton_failure_names_step_time_residual_and_keeps_histories() {
    let mut cfg = strip();
    cfg.newton_max_iterations = 1;
    cfg.time_step = 0.01;
    cfg.end_time = 1.0;
    cfg.probe.push(Probe {
        name: "tip".into(),
        position: [0.5, 0.01],
    });
    // A load that grows fast: a single Newton iteration is enough at first, not later.
    cfg.traction.push(Traction {
        patch: "right".into(),
        x: "0".into(),
        y: "-1e5*t^2".into(),
    });
    let dir_tmp = tempfile::tempdir().expect("a temporary folder");
    let dir = dir_tmp.path().to_path_buf();
    let err = solid_solver::run::run_config(cfg, &dir)
        .unwrap_err()
        .to_string();
    assert!(err.starts_with("Newton failed at step "), "{err}");
    assert!(
        err.contains("no convergence after 1 iterations, residual"),
        "{err}"
    );
    let step: usize = err["Newton failed at step ".len()..]
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let points = std::fs::read_to_string(dir.join("points.csv")).unwrap();
    // Header, t = 0, and every committed step before the failed one.
    assert_eq!(points.lines().count(), 1 + step);
    let energy = std::fs::read_to_string(dir.join("energy.csv")).unwrap();
    assert_eq!(energy.lines().count(), 1 + step);
    let pvd = std::fs::read_to_string(dir.join("solid.pvd")).unwrap();
    assert!(pvd.contains("solid_00001.vtu"));
    std::fs::remove_dir_all(dir).unwrap();
}

/// With `max_failed_steps = 2` the steps whose single Newton iteration falls short keep
/// their iterate and report it; the third in a row stops the run, naming the limit; the
/// histories hold every step before.
#[test]
fn newton_failures_are_counted_and_stop_the_run_past_the_limit() {
    let mut cfg = strip();
    cfg.newton_max_iterations = 1;
    cfg.max_failed_steps = 2;
    cfg.time_step = 0.01;
    cfg.end_time = 1.0;
    cfg.traction.push(Traction {
        patch: "right".into(),
        x: "0".into(),
        y: "-1e5*t^2".into(),
    });
    let mut s = Solid::new(cfg.clone()).unwrap();
    let mut reports = Vec::new();
    let err = loop {
        let start = s.save_state();
        match s.solve_step(0.01) {
            Ok(r) => {
                if r.failed_solves > 0 {
                    // a re-solve of the step (a coupling iteration) counts once
                    s.restore_state(&start).unwrap();
                    let again = s.solve_step(0.01).unwrap();
                    assert_eq!(again.failed_steps_in_row, r.failed_steps_in_row);
                }
                reports.push(r);
                assert!(s.advance());
            }
            Err(e) => break e,
        }
        assert!(reports.len() < 100, "no failure");
    };
    let n = reports.len();
    assert!(n >= 2);
    for (k, r) in reports[n - 2..].iter().enumerate() {
        assert_eq!(
            (r.failed_solves, r.failed_steps_in_row),
            (1, k + 1),
            "{r:?}"
        );
        let w = r.worst_failed.unwrap();
        assert_eq!((w.solver, w.iterations), ("newton", 1));
        assert!(w.residual > w.tolerance);
    }
    assert!(reports[..n - 2].iter().all(|r| r.failed_solves == 0));
    let text = err.to_string();
    assert!(
        text.starts_with(&format!("Newton failed at step {}, ", n + 1))
            && text.contains(
                "no convergence in 3 successive steps (more than solid.max_failed_steps = 2) \
                 after 1 iterations, residual"
            ),
        "{text}"
    );
    // the standalone run: the same steps, its histories up to the step before
    let dir_tmp = tempfile::tempdir().expect("a temporary folder");
    let dir = dir_tmp.path().to_path_buf();
    let e = solid_solver::run::run_config(cfg, &dir).unwrap_err();
    assert_eq!(e.to_string(), text);
    let points = std::fs::read_to_string(dir.join("energy.csv")).unwrap();
    assert_eq!(points.lines().count(), 1 + 1 + n);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn max_failed_steps_is_validated_by_name() {
    let mut cfg = strip();
    cfg.max_failed_steps = 2_000_000;
    let e = cfg.validate().unwrap_err().to_string();
    assert!(
        e.contains("solid.max_failed_steps = 2000000: must be 0..=1000000"),
        "{e}"
    );
}

#[test]
fn standalone_static_run_of_the_csm1_case_writes_outputs() {
    let dir_tmp = tempfile::tempdir().expect("a temporary folder");
    let dir = dir_tmp.path().to_path_buf();
    let mut cfg = solid_solver::run::read_case(
        &solid_solver::verify::default_cases_dir().join("verify/csm1"),
    )
    .unwrap();
    cfg.cells = [10, 2];
    cfg.load_steps = 4;
    let s = solid_solver::run::run_config(cfg, &dir).unwrap();
    assert_eq!(s.steps, 4);
    let vtu = std::fs::read_to_string(dir.join("solid_00004.vtu")).unwrap();
    assert!(vtu.contains("NumberOfCells=\"20\"") && vtu.contains("sigma_xy"));
    assert!(
        std::fs::read_to_string(dir.join("points.csv"))
            .unwrap()
            .starts_with("time,A_ux,A_uy,A_vx,A_vy")
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn modified_newton_option_reaches_the_same_steps() {
    use solid_solver::config::Tangent;
    let run = |tangent: Tangent| {
        let mut cfg = strip();
        cfg.tangent = tangent;
        cfg.gravity = [0.0, -9.81];
        let mut s = Solid::new(cfg).unwrap();
        let mut its = Vec::new();
        for _ in 0..50 {
            its.push(s.solve_step(0.002).unwrap().iterations);
            s.advance();
        }
        (s.state().u.clone(), its)
    };
    let (full, its_full) = run(Tangent::EveryIteration);
    let (modified, its_mod) = run(Tangent::FirstIteration);
    let scale = full.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (a, b) in full.iter().zip(&modified) {
        assert!((a - b).abs() <= 1e-6 * scale, "{a} {b}");
    }
    // Full Newton converges in 2-3 iterations per step here; the kept tangent costs at most one
    // more.
    assert!(
        its_full.iter().all(|&n| (1..=3).contains(&n)),
        "{its_full:?}"
    );
    assert!(
        its_mod.iter().zip(&its_full).all(|(m, f)| m <= &(f + 1)),
        "{its_mod:?}"
    );
}
