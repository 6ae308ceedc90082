//! Collapse of a water column (Martin & Moyce 1952, n² = height / width = 2).
//!
//! A column of width `a` and height `n² a` stands at the left wall of a box; the surge front
//! `z` is the largest x of the water on the floor, reported as `Z = z / a` at
//! `T = t sqrt(2 g / a)`.
//!
//! * **Checked:** the front `front_at_T=<T>` at the experiment's times T ≤ 3, compared at
//!   T − ΔT with the time-origin shift ΔT ([`best_shift`], reported as `time_shift`); beside
//!   it the unshifted front (not judged); the water volume and the bounds of α.
//! * **Reference:** Martin & Moyce, Phil. Trans. R. Soc. A 244 (1952) 312–324, column
//!   a = 2.25 in, n² = 2 (`data/dam_break_martin_moyce.json`). The experiment's gate takes
//!   time to open, so its time origin lags the simulation's.
//! * **Tolerance:** relative [`FRONT_TOLERANCE`] = 5 % on the shifted front (the acceptance
//!   criterion against the experiment, with the shift stated); volume drift absolute 1e-12
//!   and α within 1e-6 of [0, 1] (the unit test's bounds: the VOF scheme conserves and
//!   bounds to round-off).

/// Relative tolerance of the surge front against Martin & Moyce.
pub const FRONT_TOLERANCE: f64 = 0.05;

use crate::config::DamBreakConfig;
use crate::mesh::blockmesh;
use crate::solver::{Convection, PatchKind, Settings, SolveError, Solver};

/// Martin & Moyce data for n² = 2, a = 2.25 in, copied into `data/dam_break_martin_moyce.json`.
pub const DATA_JSON: &str = include_str!("../../data/dam_break_martin_moyce.json");

/// The (T, Z) points of Martin & Moyce.
pub fn reference() -> Vec<(f64, f64)> {
    let v: serde_json::Value = serde_json::from_str(DATA_JSON).unwrap_or_default();
    v["n2_2_a_2.25in"]["data"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|p| Some((p[0].as_f64()?, p[1].as_f64()?)))
                .collect()
        })
        .unwrap_or_default()
}

/// Front position history (T, Z).
#[derive(Debug, Clone, PartialEq)]
pub struct DamBreakResult {
    /// (T, Z) after every step, from (0, Z₀).
    pub history: Vec<(f64, f64)>,
    /// Steps taken.
    pub steps: usize,
    /// Smallest cell α of any step.
    pub alpha_min: f64,
    /// Largest cell α of any step.
    pub alpha_max: f64,
    /// Relative change of the water volume Σ α V over the run.
    pub volume_drift: f64,
}

/// Builds the dam-break solver with the column as initial condition.
pub fn solver(cfg: &DamBreakConfig) -> Solver {
    let a = cfg.width;
    let n = cfg.cells_per_width;
    let nx = (cfg.box_length * n as f64).round() as usize;
    let ny = (cfg.box_height * n as f64).round() as usize;
    let mesh = blockmesh::box_mesh(cfg.box_length * a, cfg.box_height * a, nx, ny, true);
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
        n_corr: 3,
        alpha_subcycles: 2,
        p_tol: 1e-9,
        ..Settings::default()
    };
    let mut s = Solver::new(mesh, kinds, settings);
    let h = cfg.height_ratio * a;
    for c in 0..s.mesh.n_cells {
        let x = s.mesh.cell_centres[c];
        s.state.alpha[c] = if x[0] < a && x[1] < h { 1.0 } else { 0.0 };
    }
    s.update_properties();
    s.set_hydrostatic_p_rgh();
    s
}

/// Front position: the x where α on the bottom cell row first falls below 0.5, linearly
/// interpolated between cell centres.
pub fn front(s: &Solver, dx: f64) -> f64 {
    let m = &s.mesh;
    let mut row: Vec<(f64, f64)> = (0..m.n_cells)
        .filter(|&c| m.cell_centres[c][1] < dx)
        .map(|c| (m.cell_centres[c][0], s.state.alpha[c]))
        .collect();
    row.sort_by(|a, b| a.0.total_cmp(&b.0));
    for k in 1..row.len() {
        let (x0, a0) = row[k - 1];
        let (x1, a1) = row[k];
        if a0 >= 0.5 && a1 < 0.5 {
            return x0 + (a0 - 0.5) / (a0 - a1) * (x1 - x0);
        }
    }
    row.last().map(|r| r.0).unwrap_or(0.0)
}

/// Runs to `cfg.t_end` and records the front every step.
pub fn run(cfg: &DamBreakConfig) -> Result<DamBreakResult, SolveError> {
    let g = 9.81;
    let a = cfg.width;
    let tscale = (2.0 * g / a).sqrt();
    let t_end = cfg.t_end / tscale;
    let dx = a / cfg.cells_per_width as f64;
    let mut s = solver(cfg);
    let v0 = s.water_volume();
    // velocity scale sqrt(g a) bounds the first steps, before the flow sets the Courant number
    let dt_max = cfg.max_courant * dx / (g * a).sqrt();
    let mut dt = 0.1 * dt_max;
    let mut history = vec![(0.0, front(&s, dx) / a)];
    let (mut amin, mut amax) = (0.0f64, 1.0f64);
    let mut steps = 0;
    while s.state.time < t_end - 1e-12 {
        dt = s.adaptive_dt(dt, cfg.max_courant, None, dt_max);
        dt = dt.min(t_end - s.state.time);
        let r = s.step(dt)?;
        amin = amin.min(r.alpha_min);
        amax = amax.max(r.alpha_max);
        steps += 1;
        history.push((s.state.time * tscale, front(&s, dx) / a));
        if steps % 100 == 0 {
            tracing::info!(
                T = s.state.time * tscale,
                Z = history.last().map(|h| h.1),
                dt,
                p_iters = r.pressure_iterations,
                "dam break"
            );
        }
    }
    Ok(DamBreakResult {
        history,
        steps,
        alpha_min: amin,
        alpha_max: amax,
        volume_drift: (s.water_volume() - v0) / v0,
    })
}

/// Z at time T, linearly interpolated in the history.
pub fn z_at(history: &[(f64, f64)], t: f64) -> f64 {
    let k = history
        .partition_point(|h| h.0 < t)
        .clamp(1, history.len() - 1);
    let (a, b) = (history[k - 1], history[k]);
    a.1 + (b.1 - a.1) * (t - a.0) / (b.0 - a.0).max(1e-300)
}

/// Time-origin shift ΔT ≥ 0 (in units of T) minimising the largest relative deviation
/// |Z_sim(T − ΔT) − Z_exp| / Z_exp over the points with T ≤ `t_max` (golden-section search
/// on [0, 1]; the experiment's gate opening delays its front).
pub fn best_shift(history: &[(f64, f64)], data: &[(f64, f64)], t_max: f64) -> (f64, f64) {
    let pts: Vec<(f64, f64)> = data.iter().copied().filter(|p| p.0 <= t_max).collect();
    let err = |dt: f64| -> f64 {
        pts.iter()
            .map(|&(t, z)| ((z_at(history, (t - dt).max(0.0)) - z) / z).abs())
            .fold(0.0, f64::max)
    };
    // coarse scan, then golden-section refinement around the best
    let mut best = (0.0, err(0.0));
    for k in 1..=100 {
        let d = k as f64 * 0.01;
        let e = err(d);
        if e < best.1 {
            best = (d, e);
        }
    }
    let (mut a, mut b) = ((best.0 - 0.01).max(0.0), best.0 + 0.01);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..40 {
        let c = b - g * (b - a);
        let d = a + g * (b - a);
        if err(c) < err(d) {
            b = d;
        } else {
            a = c;
        }
    }
    let d = 0.5 * (a + b);
    (d, err(d))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coarse_dam_break_is_bounded_conservative_and_runs_out() {
        let cfg = DamBreakConfig {
            cells_per_width: 6,
            box_length: 5.0,
            box_height: 3.0,
            t_end: 1.5,
            ..DamBreakConfig::default()
        };
        let r = run(&cfg).unwrap();
        assert!(r.volume_drift.abs() < 1e-12, "{r:?}");
        assert!(r.alpha_min > -1e-6 && r.alpha_max < 1.0 + 1e-6, "{r:?}");
        // the front has left the column and runs ahead of the experiment's lagging origin
        let z = z_at(&r.history, 1.219);
        assert!(z > 1.4 && z < 2.2, "{z}");
        assert!(!reference().is_empty());
    }
}
