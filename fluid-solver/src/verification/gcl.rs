//! Space-conservation (GCL) check: a closed box full of water at rest whose interior points
//! oscillate, `x = x₀ + A sin(ωt) sin(πx₀/Lx) sin(πy₀/Ly) e`, with the boundary fixed. With
//! mesh fluxes from swept areas the velocity stays zero and α stays one to round-off.
//!
//! * **Checked:** the largest speed, the largest |α − 1| and the space-conservation error
//!   |V_new − V_old − Σ swept| / V of any cell at any step (`moving_mesh_gcl`).
//! * **Reference:** exact: 0 for all three (the fluid is at rest whatever the mesh does).
//! * **Tolerance:** round-off: absolute 1e-10 m/s on the speed and 1e-12 on α (acceptance,
//!   item 5), and [`scl_round_off`] on the conservation error: the swept volumes are
//!   differences of products of point coordinates of order L = 1 m, rounded to about
//!   ε L², which relative to a cell of volume L²/n² is ε n²; 64 of those (2e-12 on 12 × 12,
//!   1.5e-11 on the 32 × 32 box of the verification; measured 2.3e-13 there).

use crate::mesh::blockmesh;
use crate::solver::{Convection, PatchKind, Settings, SolveError, Solver};

/// Round-off bound of the space-conservation error on an n × n unit box: 64 ε n² (see the
/// module documentation).
pub fn scl_round_off(n: usize) -> f64 {
    64.0 * f64::EPSILON * (n * n) as f64
}

/// GCL result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GclResult {
    /// Largest |U| of any cell at any step (m/s; 0 for a flow that stays at rest).
    pub max_speed: f64,
    /// Largest |α − 1| of any cell at any step.
    pub alpha_change: f64,
    /// Largest |V_new − V_old − Σ swept| / V of any cell and step.
    pub max_scl_error: f64,
    /// Steps taken.
    pub steps: usize,
}

/// Runs `periods` oscillation periods with `steps_per_period` steps on an `n × n` box.
pub fn run(n: usize, periods: usize, steps_per_period: usize) -> Result<GclResult, SolveError> {
    let (lx, ly) = (1.0, 1.0);
    let mesh = blockmesh::box_mesh(lx, ly, n, n, false);
    let kinds = vec![PatchKind::Wall { velocity: [0.0; 2] }; mesh.patches.len()];
    let settings = Settings {
        convection: Convection::LinearUpwind,
        n_corr: 2,
        p_tol: 1e-14,
        ..Settings::default()
    };
    let mut s = Solver::new(mesh, kinds, settings);
    s.state.alpha = vec![1.0; s.mesh.n_cells];
    s.update_properties();
    s.set_hydrostatic_p_rgh();
    let x0 = s.mesh.points.clone();
    let period = 1.0;
    let dt = period / steps_per_period as f64;
    let amp = 0.3 / n as f64;
    let omega = 2.0 * std::f64::consts::PI / period;
    let pi = std::f64::consts::PI;
    let mut res = GclResult {
        max_speed: 0.0,
        alpha_change: 0.0,
        max_scl_error: 0.0,
        steps: 0,
    };
    for _ in 0..periods * steps_per_period {
        let t = s.state.time + dt;
        let w = amp * (omega * t).sin();
        let pts: Vec<[f64; 2]> = x0
            .iter()
            .map(|p| {
                let b = (pi * p[0] / lx).sin() * (pi * p[1] / ly).sin();
                [p[0] + w * b, p[1] + 0.7 * w * b * (pi * p[0] / lx).cos()]
            })
            .collect();
        let v_old = s.mesh.volumes.clone();
        s.move_points(pts, dt);
        // space conservation: V_new − V_old = dt Σ_f mesh flux
        let m = &s.mesh;
        let mut sw = vec![0.0; m.n_cells];
        for f in 0..m.n_faces() {
            sw[m.owner[f]] += s.mesh_flux()[f] * dt;
            if f < m.n_internal() {
                sw[m.neighbour[f]] -= s.mesh_flux()[f] * dt;
            }
        }
        for c in 0..m.n_cells {
            let e = (m.volumes[c] - v_old[c] - sw[c]).abs() / m.volumes[c];
            res.max_scl_error = res.max_scl_error.max(e);
        }
        s.step(dt)?;
        res.steps += 1;
        for c in 0..s.mesh.n_cells {
            let u = s.state.u[c];
            res.max_speed = res.max_speed.max(u[0].hypot(u[1]));
            res.alpha_change = res.alpha_change.max((s.state.alpha[c] - 1.0).abs());
        }
    }
    Ok(res)
}

#[cfg(test)]
mod tests {
    #[test]
    fn oscillating_mesh_keeps_rest_and_alpha() {
        let r = super::run(12, 1, 16).unwrap();
        assert!(r.max_scl_error < 1e-13, "{r:?}");
        assert!(r.max_speed <= 1e-10, "{r:?}");
        assert!(r.alpha_change <= 1e-12, "{r:?}");
    }
}
