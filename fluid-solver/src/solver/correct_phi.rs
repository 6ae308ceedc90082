//! Flux correction after a mesh motion (OpenFOAM's `correctPhi`).
//!
//! The α transport of a step uses the absolute face fluxes of the previous step, with the
//! walls' flux set to their new motion (no flow through a wall relative to it). When a
//! wall's motion changes from one step to the next, as the heaving ice sheet's does, these
//! fluxes are no longer divergence-free, and the transport then creates or destroys water
//! in the cells along the wall: α rose to 1.07 under a floating sheet in waves (and past
//! the 1.1 limit once the waves washed over it). The correction projects them back:
//! `φ ← φ − δ_f Δψ`, `Σ_f δ_f (ψ_N − ψ_P) = Σ_f φ_f` per cell, ψ = 0 on open boundaries,
//! ∂ψ/∂n = 0 on walls (whose flux stays the wall's own).

use super::Solver;
use crate::linalg::{self, Amg};

impl Solver {
    /// Makes `state.phi` divergence-free on the current mesh, wall fluxes unchanged.
    pub(super) fn correct_moved_flux(&mut self) {
        let m = &self.mesh;
        let ni = m.n_internal();
        let nc = m.n_cells;
        let mut diag = vec![0.0; nc];
        let mut up = vec![0.0; ni];
        let mut rhs = vec![0.0; nc];
        let phi = &self.state.phi;
        for f in 0..ni {
            let (o, n) = (m.owner[f], m.neighbour[f]);
            let c = m.delta_coeff[f];
            up[f] = -c;
            diag[o] += c;
            diag[n] += c;
            rhs[o] -= phi[f];
            rhs[n] += phi[f];
        }
        for f in ni..m.n_faces() {
            let o = m.owner[f];
            rhs[o] -= phi[f];
            if !self.is_wall(f) {
                diag[o] += m.delta_coeff[f];
            }
        }
        if self.closed {
            // a closed box: the level of ψ is free (the rhs sums to zero when the walls'
            // swept volumes do, as they must for incompressible water)
            diag[0] *= 2.0;
        }
        self.pattern.fill(&diag, &up, &up);
        match &mut self.amg {
            Some(a) => a.update(&self.pattern.csr),
            None => self.amg = Some(Amg::new(&self.pattern.csr)),
        }
        let mut psi = vec![0.0; nc];
        let amg = self.amg.as_mut().expect("built above");
        let _ = linalg::pcg_amg(
            &self.pattern.csr,
            amg,
            &mut psi,
            &rhs,
            self.settings.p_final_rel_tol,
            self.settings.p_tol * (nc as f64).sqrt() * self.mean_face,
            500,
        );
        let open: Vec<bool> = (ni..self.mesh.n_faces())
            .map(|f| !self.is_wall(f))
            .collect();
        let m = &self.mesh;
        let phi = &mut self.state.phi;
        for f in 0..ni {
            let (o, n) = (m.owner[f], m.neighbour[f]);
            phi[f] -= m.delta_coeff[f] * (psi[n] - psi[o]);
        }
        for (f, open) in (ni..m.n_faces()).zip(open) {
            if open {
                phi[f] += m.delta_coeff[f] * psi[m.owner[f]];
            }
        }
    }
}
