//! The swapped solid: the real fluid-solver coupled to `beam-solver` (the geometrically exact
//! beam, `solid-solver/src/beam`) by the unchanged coupler, on `cases/test/beam-smoke` (the
//! ice-smoke tank with `coupling.solid = "beam-solver"` and a `[beam]` section, ten windows).

use fsi_tests::{TestRun, csv, wait_all};
use std::time::Duration;

/// Every window converges, the sheet starts from its floating equilibrium (the vertical
/// fluid force equals its weight ρ_ice g L t and its mid-point hardly moves), and the beam
/// writes the continuum solid's histories (same `points.csv` columns) and VTK.
#[test]
fn fluid_with_beam_solid() {
    let run = TestRun::new("beam");
    let case = fsi_tests::repo_root().join("cases/test/beam-smoke");
    let [mut coupler, mut fluid, mut solid] =
        run.spawn_with(&case, ("fluid-solver", &[]), ("beam-solver", &[]));
    let (st, _) = wait_all(
        &mut [&mut coupler, &mut fluid, &mut solid],
        Duration::from_secs(300),
    );
    let all: String = [&coupler, &fluid, &solid]
        .iter()
        .map(|p| format!("--- {}\n{}", p.name, p.log_text()))
        .collect();
    assert!(
        st.iter().all(|s| s.is_some_and(|s| s.success())),
        "{st:?}\n{all}"
    );
    assert!(solid.log_text().contains("beam participant ready"), "{all}");
    let out = run.dir.join("out");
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
    let points = csv(&out.join("points.csv"));
    assert_eq!(points.len(), 11);
    for r in &points {
        let uy: f64 = r["C_uy"].parse().unwrap();
        assert!(
            uy.abs() < 1e-5,
            "mid-point moved {uy} m at t = {}",
            r["time"]
        );
        for c in ["C_ux", "C_vx", "C_vy"] {
            assert!(r[c].parse::<f64>().unwrap().is_finite(), "{c}");
        }
    }
    assert_eq!(csv(&out.join("energy.csv")).len(), 11);
    assert!(out.join("solid.pvd").is_file() && out.join("solid_00000.vtu").is_file());
}
