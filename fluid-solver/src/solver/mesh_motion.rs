//! Mesh motion: the mesh fluxes of a move (swept volumes, space conservation law), and the
//! flux correction after it.
//!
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

use super::{Solver, State};
use crate::fvm;
use crate::linalg::SolveStats;

impl Solver {
    /// Moves the mesh points to `new_points` for the coming step of length `dt`. The mesh
    /// flux of each face is its swept area over dt, the signed area of the quadrilateral
    /// (a₀, a₁, b₁, b₀), so that `V_new − V_old = Σ_f swept_f` holds to round-off (space
    /// conservation law).
    pub fn move_points(&mut self, new_points: Vec<[f64; 2]>, dt: f64) {
        let mphi = self.swept_fluxes(&self.mesh.points, &new_points, dt);
        self.v_old = self.mesh.volumes.clone();
        self.set_moved(new_points, mphi);
    }

    /// [`Solver::restore_state`] of `s` then [`Solver::move_points`] to `new_points`, with
    /// the mesh geometry computed once, for the new points: `volumes` are the cell volumes
    /// on `s.points`, which the caller keeps (a coupling iteration re-solves the window
    /// from the same start). The same state, bit for bit, as the two calls.
    pub fn restore_and_move(
        &mut self,
        s: &State,
        volumes: &[f64],
        new_points: Vec<[f64; 2]>,
        dt: f64,
    ) {
        let mphi = self.swept_fluxes(&s.points, &new_points, dt);
        self.restore_fields(s);
        self.v_old = volumes.to_vec();
        self.set_moved(new_points, mphi);
    }

    /// The mesh flux of each face moving from `old` to `new` points in `dt`: its swept
    /// area, the signed area of the quadrilateral (a₀, a₁, b₁, b₀), over dt.
    fn swept_fluxes(&self, old: &[[f64; 2]], new: &[[f64; 2]], dt: f64) -> Vec<f64> {
        let m = &self.mesh;
        (0..m.n_faces())
            .map(|f| {
                let [a, b] = m.faces[f];
                let q = [old[a], new[a], new[b], old[b]];
                let mut area = 0.0;
                for k in 0..4 {
                    let (p, r) = (q[k], q[(k + 1) % 4]);
                    area += p[0] * r[1] - r[0] * p[1];
                }
                0.5 * area / dt
            })
            .collect()
    }

    /// Puts the mesh on `new_points` with the mesh fluxes `mphi` of the move.
    fn set_moved(&mut self, new_points: Vec<[f64; 2]>, mphi: Vec<f64>) {
        self.mesh.set_points(new_points);
        self.recon_inv = fvm::reconstruct_inverse(&self.mesh);
        self.mesh_phi = mphi;
        self.moved = true;
        self.at_rest = false;
    }

    /// Mesh flux of each face in the last step (m²/s per m width).
    pub fn mesh_flux(&self) -> &[f64] {
        &self.mesh_phi
    }
}

impl Solver {
    /// Makes `state.phi` divergence-free on the current mesh, wall fluxes unchanged. The
    /// solve for ψ starts from `guess` (a coupling iteration before), else from the last
    /// step's ψ (`state.psi`), else from zero; `state.psi` keeps the result. Returns the
    /// statistics of the solve for ψ.
    pub(super) fn correct_moved_flux(&mut self, guess: Option<Vec<f64>>) -> SolveStats {
        let nc = self.mesh.n_cells;
        let ni = self.mesh.n_internal();
        // ψ = 0 on open boundaries; in a closed box the level of ψ is free (the rhs sums
        // to zero when the walls' swept volumes do, as they must for incompressible water)
        let ones = vec![1.0; self.mesh.n_faces()];
        let phi = self.state.phi.clone();
        let mut psi = match guess {
            Some(g) if g.len() == nc => g,
            _ if self.state.psi.len() == nc => std::mem::take(&mut self.state.psi),
            _ => vec![0.0; nc],
        };
        // to an absolute tolerance only (by default the pressure solves', the continuity
        // error the step's last pressure solve leaves too): a tolerance relative to the
        // initial residual would make a good guess no cheaper
        let lap = self.face_laplacian(&ones, |_, _| 0.0);
        let tol = self
            .settings
            .flux_correction_tol
            .unwrap_or(self.settings.p_tol);
        let stats = self.solve_face_laplacian(&lap, &phi, &mut psi, 0.0, tol, None);
        let open: Vec<bool> = (ni..self.mesh.n_faces())
            .map(|f| !self.is_wall(f))
            .collect();
        self.state.psi = psi;
        let psi = &self.state.psi;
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
        stats
    }
}
