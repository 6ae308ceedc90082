//! Small versions of the verification cases (the full ones run in
//! `solid-solver verify`, release build).
//!
//! References: Euler–Bernoulli beam theory with the plane-strain bending stiffness
//! D = E t³/(12(1−ν²)); Turek & Hron (2006) CSM1/CSM3 (values in `verify::turek_hron`);
//! the inextensible elastica for the large-rotation cantilever. Sheet 1 m x 0.01 m with the
//! ice of paper case 1 (E = 1.6 GPa, ν = 0.4, ρ = 905 kg/m³), clamped at x = 0.

use solid_solver::verify::{self, turek_hron as th};

fn rel(v: f64, r: f64) -> f64 {
    (v - r).abs() / r.abs()
}

#[test]
fn cantilever_tip_deflection_within_1_percent_without_locking() {
    // 4 cells through the thickness (the paper's), and even 1: quadratic elements don't lock.
    for cells in [[50, 4], [50, 1]] {
        let (v, r) = verify::cantilever_tip(cells).unwrap();
        assert!(rel(v, r) < 0.01, "{cells:?}: {v} vs {r}");
    }
}

#[test]
fn bending_frequencies_within_1_percent() {
    for clamped in [false, true] {
        let (f, r) = verify::sheet_frequencies([40, 2], clamped).unwrap();
        for i in 0..3 {
            assert!(
                rel(f[i], r[i]) < 0.01,
                "clamped {clamped} f{}: {} vs {}",
                i + 1,
                f[i],
                r[i]
            );
        }
    }
}

fn case(name: &str) -> solid_solver::SolidConfig {
    solid_solver::run::read_case(&verify::default_cases_dir().join("verify").join(name)).unwrap()
}

#[test]
fn turek_hron_csm1_within_1_percent_on_a_coarse_mesh() {
    let mut cfg = case("csm1");
    cfg.cells = [30, 2];
    let (ux, uy) = verify::csm1(cfg).unwrap();
    assert!(rel(ux, th::CSM1_UX) < 0.01, "ux {ux}");
    assert!(rel(uy, th::CSM1_UY) < 0.01, "uy {uy}");
}

#[test]
fn turek_hron_csm3_within_2_percent_on_a_coarse_mesh_over_3_s() {
    let mut cfg = case("csm3");
    cfg.cells = [30, 2];
    cfg.end_time = 3.0;
    let o = verify::csm3(cfg).unwrap();
    for (v, r, what) in [
        (o.ux_mean, th::CSM3_UX_MEAN, "ux_mean"),
        (o.ux_amp, th::CSM3_UX_AMP, "ux_amp"),
        (o.uy_mean, th::CSM3_UY_MEAN, "uy_mean"),
        (o.uy_amp, th::CSM3_UY_AMP, "uy_amp"),
        (o.freq, th::CSM3_FREQ, "freq"),
    ] {
        assert!(rel(v, r) < 0.02, "{what}: {v} vs {r}");
    }
}

#[test]
fn newmark_energy_drift_below_0_1_percent_over_50_periods() {
    let drift = verify::energy_drift([20, 2], 50.0, 40).unwrap();
    assert!(drift < 1e-3, "drift {drift}");
}

#[test]
fn large_rotation_converges_and_matches_the_elastica() {
    let load = 5.0;
    let (rot, its) = verify::large_rotation([40, 2], load, 10).unwrap();
    let elastica = verify::elastica_tip_rotation(load);
    assert!(rot > 45.0, "{rot}");
    assert!(rel(rot, elastica) < 0.01, "{rot} vs elastica {elastica}");
    // Pin the algorithm: Newton with the consistent tangent needs few iterations per step.
    assert!(its.iter().all(|&n| (2..=10).contains(&n)), "{its:?}");
}
