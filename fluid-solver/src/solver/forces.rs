//! Forces of the fluid on the patches, the water volume, the Courant number and the
//! adaptive time step.

use super::Solver;
use crate::fvm;
use crate::parallel;
use serde::Serialize;

/// Forces of the fluid on a patch (N per m width, global axes).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct PatchForce {
    pub pressure: [f64; 2],
    pub viscous: [f64; 2],
}

impl Solver {
    /// Largest face Courant number |φ| dt δ / |S|² per cell (sum of outflows over V).
    pub fn courant(&self, dt: f64) -> f64 {
        let m = &self.mesh;
        let mut out = parallel::filled(m.n_cells, 0.0);
        let q = |f: usize| (self.state.phi[f] - self.mesh_phi[f]).abs();
        fvm::scatter_faces(
            m,
            &mut out,
            #[inline(always)]
            |f| (q(f), q(f)),
            Some(&q),
        );
        parallel::max_par(
            m.n_cells,
            #[inline(always)]
            |c| 0.5 * out[c] * dt / m.volumes[c],
        )
    }

    /// Water volume Σ α V.
    pub fn water_volume(&self) -> f64 {
        (0..self.mesh.n_cells)
            .map(|c| self.state.alpha[c] * self.mesh.volumes[c])
            .sum()
    }

    /// Force of the fluid on each boundary face of patch `name` (pressure and viscous).
    pub fn face_forces(&self, name: &str) -> Vec<PatchForce> {
        let Some(p) = self.mesh.patch(name) else {
            return Vec::new();
        };
        let m = &self.mesh;
        p.faces()
            .map(|f| {
                let o = m.owner[f];
                let s = m.face_areas[f];
                let pb = self.p_rgh_boundary(f) + self.rho[o] * self.gh(m.face_centres[f]);
                let ub = self.u_boundary(&self.state.u, f);
                let uo = self.state.u[o];
                let dc = self.mu[o] * m.delta_coeff[f];
                PatchForce {
                    pressure: [pb * s[0], pb * s[1]],
                    viscous: [dc * (uo[0] - ub[0]), dc * (uo[1] - ub[1])],
                }
            })
            .collect()
    }

    /// Total force on patch `name`.
    pub fn patch_force(&self, name: &str) -> PatchForce {
        let mut t = PatchForce::default();
        for f in self.face_forces(name) {
            for d in 0..2 {
                t.pressure[d] += f.pressure[d];
                t.viscous[d] += f.viscous[d];
            }
        }
        t
    }
}

impl Solver {
    /// Time step for a largest Courant number `max_co`, growing by at most 20% per step and
    /// never above `dt_max`.
    pub fn adaptive_dt(&self, dt_prev: f64, max_co: f64, dt_max: f64) -> f64 {
        let co1 = self.courant(1.0);
        let target = if co1 > 0.0 { max_co / co1 } else { dt_max };
        target.min(1.2 * dt_prev).min(dt_max)
    }
}
