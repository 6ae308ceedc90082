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

use super::state::Failures;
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

    /// The mesh flux that the momentum's convection is relative to. With BDF2 momentum
    /// (`history`, the time derivative's weights `coef`) the mesh velocity at tⁿ⁺¹ of the
    /// same weights, `(a₀ Sⁿ − a₂ Sⁿ⁻¹) / Δt` from the swept volumes S of this step and the
    /// last (OpenFOAM's backwardDdtScheme::meshPhi); else this step's `Sⁿ / Δt`. In the
    /// convective form that BDF2 takes no space conservation law is needed (a uniform
    /// velocity stays uniform on any mesh motion), but the convecting velocity must be the
    /// relative one at tⁿ⁺¹: `Sⁿ / Δt` is the mesh's at the middle of the step, O(Δt) off.
    pub(super) fn momentum_mesh_flux(
        &self,
        moved: bool,
        history: bool,
        coef: [f64; 3],
        dt: f64,
    ) -> std::borrow::Cow<'_, [f64]> {
        let prev = &self.state.mesh_phi_prev;
        if !history || (!moved && prev.is_empty()) {
            return std::borrow::Cow::Borrowed(&self.mesh_phi);
        }
        let [a0, _, a2] = coef;
        // Sⁿ⁻¹ / Δt = φ_m,prev Δt_prev / Δt
        let b = a2 * self.state.dt_prev / dt;
        std::borrow::Cow::Owned(
            (0..self.mesh_phi.len())
                .map(|f| a0 * self.mesh_phi[f] - prev.get(f).map_or(0.0, |p| b * p))
                .collect(),
        )
    }

    /// The single-phase mass flux relative to the mesh, `ρ (φ − φ_m)`, for the mesh flux
    /// `mesh_phi` ([`Solver::momentum_mesh_flux`]).
    pub(super) fn single_phase_mass_flux(&self, mesh_phi: &[f64]) -> Vec<f64> {
        let r = self.settings.phases.rho_water;
        (0..self.mesh.n_faces())
            .map(|f| r * (self.state.phi[f] - mesh_phi[f]))
            .collect()
    }
}

impl Solver {
    /// The step's mesh phase: whether the mesh was moved for this step and some face swept
    /// a volume (a fixed mesh skips this pass over the faces), with the motion's bookkeeping
    /// reset, and the walls' fluxes of this step set.
    pub(super) fn take_mesh_motion(&mut self) -> bool {
        let moved = self.moved && self.mesh_phi.iter().any(|v| *v != 0.0);
        if !self.moved && !self.at_rest {
            self.mesh_phi.iter_mut().for_each(|v| *v = 0.0);
            self.v_old.clone_from(&self.mesh.volumes);
        }
        self.at_rest = !self.moved;
        self.moved = false;
        // walls carry their own motion: no flow through them relative to the mesh; inlets
        // carry their given velocity's flux
        for f in self.mesh.n_internal()..self.mesh.n_faces() {
            if self.is_wall(f) {
                self.state.phi[f] = self.given_flux(f);
            }
        }
        moved
    }

    /// The flux correction phase: on a moved two-phase mesh, φ made divergence-free
    /// ([`Solver::correct_moved_flux`], from the last coupling iteration's ψ where there is
    /// one); its iterations (0 when skipped).
    pub(super) fn flux_correction_phase(&mut self, moved: bool, failures: &mut Failures) -> usize {
        // the α transport gets divergence-free fluxes on the moved mesh; the Rhie–Chow time
        // term keeps the old flux as it was (OpenFOAM: correctPhi acts on φ, not φ.oldTime())
        if moved && self.settings.two_phase {
            let guess = self.psi_guess.take();
            let st = self.correct_moved_flux(guess);
            failures.check("flux_correction", &st);
            st.iterations
        } else {
            0
        }
    }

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

#[cfg(test)]
mod tests {
    use crate::mesh::blockmesh::box_mesh;
    use crate::mesh::dot;
    use crate::solver::{PatchKind, Settings, Solver};

    /// The BDF2 mesh flux is the face's swept rate at tⁿ⁺¹, exactly for a motion quadratic
    /// in time (BDF2 differentiates quadratics exactly), with unequal steps; this step's
    /// swept volume over Δt (Euler's, the space conservation law's) is the rate at the
    /// middle of the step, Δt ẍ / 2 off.
    #[test]
    fn backward_mesh_flux_is_the_end_of_step_velocity() {
        let m = box_mesh(1.0, 1.0, 3, 2, true);
        let kinds = vec![PatchKind::Wall { velocity: [0.0; 2] }; m.patches.len()];
        let mut s = Solver::new(m, kinds, Settings::default());
        let rest = s.mesh.points.clone();
        // rigid translation x(t) = x₀ + v t + ½ a t²
        let (v, a) = ([0.3, -0.2], [2.0, 5.0]);
        let at = |t: f64| -> Vec<[f64; 2]> {
            rest.iter()
                .map(|p| [0, 1].map(|d| p[d] + v[d] * t + 0.5 * a[d] * t * t))
                .collect()
        };
        let (t1, t2) = (0.01, 0.025);
        s.move_points(at(t1), t1);
        // what a step commits
        s.state.mesh_phi_prev = s.mesh_phi.clone();
        s.state.dt_prev = t1;
        let dt = t2 - t1;
        s.move_points(at(t2), dt);
        let w = dt / t1;
        let coef = [(1.0 + 2.0 * w) / (1.0 + w), -(1.0 + w), w * w / (1.0 + w)];
        let bdf2 = s.momentum_mesh_flux(true, true, coef, dt).into_owned();
        let euler = s.momentum_mesh_flux(true, false, coef, dt).into_owned();
        let vel = |t: f64| [0, 1].map(|d| v[d] + a[d] * t);
        for f in 0..s.mesh.n_faces() {
            let sf = s.mesh.face_areas[f];
            let exact = dot(vel(t2), sf);
            assert!(
                (bdf2[f] - exact).abs() < 1e-12,
                "face {f}: {} vs {exact}",
                bdf2[f]
            );
            let mid = dot(vel(0.5 * (t1 + t2)), sf);
            assert!(
                (euler[f] - mid).abs() < 1e-12,
                "face {f}: {} vs {mid}",
                euler[f]
            );
        }
    }
}
