//! The numerical wave tank (paper section 2.1): bottom `seabed`, end walls `inlet` and
//! `outlet`, `atmosphere` on top, and the ice sheet as a body-fitted hole at its
//! equilibrium draft with patches `top`, `bottom`, `left`, `right` (and `barrier_left`,
//! `barrier_right`).

pub mod run;

use crate::config::TankConfig;
use crate::mesh::blockmesh::{self, IceGeometry, TankGeometry};
use crate::solver::{Convection, PatchKind, Settings, Solver};

/// Names of the ice patches (the fluid–solid interface).
pub const ICE_PATCHES: [&str; 6] = [
    "top",
    "bottom",
    "left",
    "right",
    "barrier_left",
    "barrier_right",
];

/// Block-mesher geometry of a tank case.
pub fn geometry(cfg: &TankConfig) -> TankGeometry {
    TankGeometry {
        length: cfg.length,
        height: cfg.height,
        depth: cfg.depth,
        dx: cfg.dx,
        dy_surface: cfg.dy_surface,
        band_half_height: cfg.band_half_height,
        cells_below: cfg.cells_below,
        cells_above: cfg.cells_above,
        grading: cfg.grading,
        still_water_line: cfg.still_water_line,
        ice: cfg.ice.as_ref().map(|i| IceGeometry {
            x0: i.x0,
            length: i.length,
            thickness: i.thickness,
            draft: i.draft(),
            barriers: i
                .barriers
                .then_some((i.barrier_thickness, i.barrier_height)),
        }),
    }
}

/// Volume fraction of water below the level `eta` in each cell (cells are rectangles of
/// the block mesh: exact).
pub fn alpha_below(s: &Solver, eta: impl Fn(f64) -> f64) -> Vec<f64> {
    let m = &s.mesh;
    let mut lo = vec![[f64::INFINITY; 2]; m.n_cells];
    let mut hi = vec![[f64::NEG_INFINITY; 2]; m.n_cells];
    for f in 0..m.n_faces() {
        let mut upd = |c: usize| {
            for &p in &m.faces[f] {
                let x = m.points[p];
                for d in 0..2 {
                    lo[c][d] = lo[c][d].min(x[d]);
                    hi[c][d] = hi[c][d].max(x[d]);
                }
            }
        };
        upd(m.owner[f]);
        if f < m.n_internal() {
            upd(m.neighbour[f]);
        }
    }
    (0..m.n_cells)
        .map(|c| {
            let e = eta(m.cell_centres[c][0]);
            ((e - lo[c][1]) / (hi[c][1] - lo[c][1])).clamp(0.0, 1.0)
        })
        .collect()
}

/// Builds the tank solver with still water at y = depth.
pub fn solver(cfg: &TankConfig) -> Solver {
    let mesh = blockmesh::tank(&geometry(cfg));
    let kinds = mesh
        .patches
        .iter()
        .map(|p| {
            if p.name == "atmosphere" {
                PatchKind::Atmosphere
            } else {
                PatchKind::Wall { velocity: [0.0; 2] }
            }
        })
        .collect();
    let settings = Settings {
        convection: Convection::LinearUpwind,
        n_corr: cfg.pressure_correctors,
        alpha_subcycles: cfg.alpha_subcycles,
        // hydrostatic part measured from the still-water level
        x_ref: [0.0, cfg.depth],
        p_tol: cfg.pressure_tolerance,
        flux_correction_tol: cfg.flux_correction_tolerance,
        time_scheme: cfg.time_scheme,
        max_failed_steps: cfg.max_failed_steps,
        ..Settings::default()
    };
    let mut s = Solver::new(mesh, kinds, settings);
    s.state.alpha = alpha_below(&s, |_| cfg.depth);
    s.update_properties();
    s.set_hydrostatic_p_rgh();
    s
}

/// Vertical force of the fluid on the ice patches (pressure + viscous).
pub fn ice_vertical_force(s: &Solver) -> f64 {
    ICE_PATCHES
        .iter()
        .map(|p| {
            let f = s.patch_force(p);
            f.pressure[1] + f.viscous[1]
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::probes;

    /// The closed 1 m box of [`sloshing`] with its surface displaced by 5 mm in mode 1, at
    /// rest in the discrete hydrostatic state.
    fn sloshing_tank(scheme: &str) -> (Solver, TankConfig) {
        let cfg = TankConfig {
            length: 1.0,
            height: 0.7,
            depth: 0.5,
            dx: 0.025,
            dy_surface: 0.0025,
            band_half_height: 0.015,
            cells_below: 10,
            cells_above: 6,
            grading: 4.0,
            dt: 0.005,
            max_courant: None,
            max_interface_courant: None,
            still_water_line: true,
            end_time: 1.0,
            time_scheme: scheme.parse().expect("a time scheme"),
            alpha_subcycles: 1,
            pressure_correctors: crate::config::DEFAULT_TANK_CORRECTORS,
            pressure_tolerance: 1e-13,
            flux_correction_tolerance: None,
            max_failed_steps: crate::solver::DEFAULT_MAX_FAILED_STEPS,
            ice: None,
        };
        let mut s = solver(&cfg);
        let (a, k) = (0.005, std::f64::consts::PI / cfg.length);
        s.state.alpha = alpha_below(&s, |x| cfg.depth + a * (k * x).cos());
        s.update_properties();
        s.set_hydrostatic_p_rgh();
        (s, cfg)
    }

    /// A step's first pressure solve starts from p_rgh extrapolated in time
    /// (`Solver::extrapolated_p_rgh`): the state carries p_rgh one step back, so a step
    /// re-solved from a saved state is the same bitwise, and the guess saves iterations.
    #[test]
    fn pressure_guess_from_the_step_before_is_part_of_the_state() {
        let (mut s, cfg) = sloshing_tank("euler");
        assert!(s.state.p_rgh_prev.is_empty());
        for _ in 0..3 {
            s.step(cfg.dt).unwrap();
        }
        let p2 = s.state.p_rgh.clone();
        let saved = s.save_state();
        s.step(cfg.dt).unwrap();
        assert_eq!(s.state.p_rgh_prev, p2, "p_rgh one step back");
        let after = s.save_state();
        s.restore_state(&saved);
        s.step(cfg.dt).unwrap();
        assert!(s.save_state() == after, "the step re-solved from its start");
        // the guess is nearer the new pressure than pⁿ (here the coarsest level is the whole
        // mesh, solved directly, so the iteration counts cannot tell)
        let (p3, prev) = (&saved.p_rgh, &saved.p_rgh_prev);
        let dist = |f: &dyn Fn(usize) -> f64| -> f64 {
            (0..p3.len())
                .map(|c| (f(c) - after.p_rgh[c]).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        let from_guess = dist(&|c| 2.0 * p3[c] - prev[c]);
        let from_old = dist(&|c| p3[c]);
        // (0.28 of the distance from pⁿ in the 4th step from rest)
        assert!(from_guess < 0.5 * from_old, "{from_guess} vs {from_old}");
    }

    /// Mode-1 sloshing in a closed 1 m box (h = 0.5 m, amplitude 5 mm, ωΔt = 0.027): the
    /// elevation at the left wall (first column, 12.5 mm from it) around two periods.
    /// Returns (amplitude of the maximum there / initial, its time / two linear periods).
    fn sloshing(scheme: &str) -> (f64, f64) {
        let (mut s, cfg) = sloshing_tank(scheme);
        let k = std::f64::consts::PI / cfg.length;
        let omega = (9.81 * k * (k * cfg.depth).tanh()).sqrt();
        let period = 2.0 * std::f64::consts::PI / omega;
        let wall = probes::Column::new(&s, 0.5 * cfg.dx, None);
        let mut eta = vec![(0.0, wall.water(&s) - cfg.depth)];
        while s.state.time < 2.25 * period {
            s.step(cfg.dt).unwrap();
            eta.push((s.state.time, wall.water(&s) - cfg.depth));
        }
        // the last maximum and its time (parabola through the three samples around it)
        let k_max = (((1.75 * period / cfg.dt) as usize)..eta.len() - 1)
            .max_by(|&i, &j| eta[i].1.total_cmp(&eta[j].1))
            .unwrap();
        let [(t0, e0), (_, e1), (_, e2)] = [eta[k_max - 1], eta[k_max], eta[k_max + 1]];
        let d = 0.5 * (e0 - e2) / (e0 - 2.0 * e1 + e2);
        let peak = e1 - 0.25 * (e0 - e2) * d;
        let t_peak = t0 + (1.0 + d) * cfg.dt;
        (peak / eta[0].1, t_peak / (2.0 * period))
    }

    #[test]
    fn trapezoidal_step_keeps_sloshing_amplitude() {
        let (amp, per) = sloshing("trapezoidal");
        eprintln!("trapezoidal: amplitude ratio {amp:.4}, period ratio {per:.4}");
        // measured 0.9967 and 1.0020 (euler-cn 0.9970, 1.0029)
        assert!(
            amp > 0.99 && amp < 1.005,
            "amplitude after two periods {amp}"
        );
        assert!((per - 1.0).abs() < 0.005, "period / linear period {per}");
    }
}
