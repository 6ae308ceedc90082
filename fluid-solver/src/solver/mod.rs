//! Incompressible two-phase (VOF) Navier–Stokes on a collocated mesh, paper eq. 7–12:
//!
//! `∂(ρU)/∂t + ∇·(ρφU) = −∇p_rgh − (g·x)∇ρ + ∇·(μ(∇U + ∇Uᵀ))`, `∇·U = 0`,
//! `∂α/∂t + ∇·(φα) + ∇·(φ_r α(1−α)) = 0`, `ρ = αρ_w + (1−α)ρ_a`, `μ = αμ_w + (1−α)μ_a`,
//! with `p = p_rgh + ρ g·(x − x_ref)`.
//!
//! Pressure–velocity coupling is PISO (inside an optional PIMPLE outer loop) with
//! momentum-interpolated face fluxes (Rhie–Chow, with the time-derivative correction):
//! `φ = (H/A)_f·S + ddtCorr + φ_g − (V/A)_f ∇_f p_rgh |S|`, `φ_g = −(g·x_f) ∇_f ρ (V/A)_f |S|`.
//! The cell velocity is corrected by the *reconstruction* of the same face forces, so the
//! buoyancy and pressure gradient balance face by face and still water stays still.
//!
//! The volume fraction is advanced explicitly with a bounded, conservative flux-corrected
//! scheme (upwind low-order flux, van Leer plus interface compression high-order flux,
//! Zalesak/MULES limiter against the local extrema), in sub-cycles.
//!
//! A linear solve of a step that stops at its iteration limit short of its tolerance (a
//! pressure corrector, the flux correction after a mesh motion, a momentum predictor
//! component; α is explicit) is a failed solve: the step counts them and names the worst in
//! its [`StepReport`], warns, and fails with [`SolveError::FailedSolves`] once they came in
//! more successive steps than [`Settings::max_failed_steps`].
//!
//! The step ([`Solver::step`], here) and its parts, in child modules of `impl Solver`:
//! `settings`, `state`, `alpha` (VOF), `momentum`, `pressure` (PISO), `mesh_motion` (mesh
//! fluxes, correctPhi) and `forces`.

mod alpha;
mod forces;
mod mesh_motion;
mod momentum;
mod pressure;
mod settings;
mod state;

pub use forces::PatchForce;
pub use settings::{Convection, DEFAULT_MAX_FAILED_STEPS, PatchKind, Phases, Settings, TimeScheme};
pub use state::{FailedSolve, SolveError, State, StepReport};

use crate::fvm;
use crate::linalg::{self, Amg, MeshPattern, SolveStats};
use crate::mesh::{Mesh, dot, sub};
use crate::parallel;
use momentum::TimeTerms;
use state::{FailedSteps, Failures};

/// The flow solver on one mesh.
pub struct Solver {
    /// The mesh, in its current (moved) position.
    pub mesh: Mesh,
    /// Numerical and physical settings.
    pub settings: Settings,
    /// Boundary condition of each patch (`kinds[k]` for `mesh.patches[k]`).
    pub kinds: Vec<PatchKind>,
    /// Kind index (into `kinds`) of each boundary face.
    bkind: Vec<usize>,
    /// Given velocity of each boundary face of a wall or an inlet.
    wall_u: Vec<[f64; 2]>,
    /// Boundary faces of inlets ([`PatchKind::Inlet`]): their flux is `U·S` + the mesh flux.
    inlet: Vec<bool>,
    pattern: MeshPattern,
    /// Storage of the momentum matrix, reused from step to step.
    mom_pattern: Option<MeshPattern>,
    amg: Option<Amg>,
    /// Id of the [`FaceLaplacian`] that `pattern` and `amg` hold (0: none yet).
    amg_of: u64,
    /// Aggregates of a saved hierarchy that `amg` is to be built on
    /// ([`Solver::use_amg_aggregates`]).
    amg_aggregates: Option<Vec<Vec<u32>>>,
    recon_inv: Vec<[f64; 3]>,
    /// The solution (fields, history, mesh points).
    pub state: State,
    /// Mesh flux of each face over the last step (swept volume / dt).
    mesh_phi: Vec<f64>,
    /// Closed domain (no atmosphere): pressure level fixed in cell 0.
    closed: bool,
    /// Cell density `ρ = α ρ_water + (1 − α) ρ_air` (kg/m³).
    pub rho: Vec<f64>,
    /// Cell dynamic viscosity, blended with α as ρ is (Pa s).
    pub mu: Vec<f64>,
    mean_face: f64,
    /// Cell volumes at the start of the step (before the mesh moved).
    v_old: Vec<f64>,
    /// The mesh was moved for the coming step.
    moved: bool,
    /// The mesh fluxes are zero and `v_old` holds the volumes (a step ran on the unmoved
    /// mesh since the last move or restore): nothing to reset.
    at_rest: bool,
    /// Relative tolerance of the current pressure solve.
    p_rel: f64,
    /// Initial guess of the next pressure solve instead of p_rgh, once ([`Solver::step`]).
    p_guess: Option<Vec<f64>>,
    /// Initial guess of the next step's flux correction, once
    /// ([`Solver::flux_correction_guess`]).
    psi_guess: Option<Vec<f64>>,
    /// Initial guesses of the pressure solves of the next step, one per solve in their
    /// order, once ([`Solver::pressure_guesses`]).
    p_iterate_guesses: Vec<Vec<f64>>,
    /// The guess of the current pressure solve, from `p_iterate_guesses`.
    p_better: Option<Vec<f64>>,
    /// p_rgh after each pressure solve of the last step, in their order, when
    /// `keep_p_solutions` ([`Solver::take_pressure_solutions`]).
    p_solutions: Vec<Vec<f64>>,
    keep_p_solutions: bool,
    /// Successive steps with failed linear solves ([`Settings::max_failed_steps`]).
    failed_steps: FailedSteps,
}

fn bad(step: usize, time: f64, cause: String) -> SolveError {
    SolveError::Diverged { step, time, cause }
}

impl Solver {
    /// `kinds[k]` is the condition of `mesh.patches[k]`.
    pub fn new(mesh: Mesh, kinds: Vec<PatchKind>, settings: Settings) -> Solver {
        let ni = mesh.n_internal();
        let nb = mesh.n_faces() - ni;
        let mut bkind = vec![0; nb];
        let mut wall_u = vec![[0.0; 2]; nb];
        let mut inlet = vec![false; nb];
        for (k, p) in mesh.patches.iter().enumerate() {
            for f in p.faces() {
                bkind[f - ni] = k;
                match kinds.get(k) {
                    Some(PatchKind::Wall { velocity }) => wall_u[f - ni] = *velocity,
                    Some(PatchKind::Inlet { velocity }) => {
                        wall_u[f - ni] = *velocity;
                        inlet[f - ni] = true;
                    }
                    _ => {}
                }
            }
        }
        let closed = !kinds.contains(&PatchKind::Atmosphere);
        let pattern = MeshPattern::new(&mesh);
        let recon_inv = fvm::reconstruct_inverse(&mesh);
        let nc = mesh.n_cells;
        let state = State {
            time: 0.0,
            step: 0,
            u: vec![[0.0; 2]; nc],
            p_rgh: vec![0.0; nc],
            alpha: vec![1.0; nc],
            phi: vec![0.0; mesh.n_faces()],
            points: mesh.points.clone(),
            u_prev: Vec::new(),
            alpha_prev: Vec::new(),
            phi_prev: Vec::new(),
            dt_prev: 0.0,
            p_rgh_prev: Vec::new(),
            psi: Vec::new(),
            mesh_phi_prev: Vec::new(),
        };
        let mut s = Solver {
            mesh_phi: vec![0.0; mesh.n_faces()],
            mesh,
            settings,
            kinds,
            bkind,
            wall_u,
            inlet,
            pattern,
            mom_pattern: None,
            amg: None,
            amg_of: 0,
            amg_aggregates: None,
            recon_inv,
            state,
            closed,
            rho: vec![0.0; nc],
            mu: vec![0.0; nc],
            mean_face: 0.0,
            v_old: Vec::new(),
            moved: false,
            at_rest: false,
            p_rel: 0.0,
            p_guess: None,
            psi_guess: None,
            p_iterate_guesses: Vec::new(),
            p_better: None,
            p_solutions: Vec::new(),
            keep_p_solutions: false,
            failed_steps: FailedSteps::default(),
        };
        s.v_old = s.mesh.volumes.clone();
        s.mean_face = s.mesh.face_mag.iter().sum::<f64>() / s.mesh.n_faces().max(1) as f64;
        s.update_properties();
        s
    }

    /// The velocity is given on boundary face `f` (a wall or an inlet; zero-gradient
    /// pressure there).
    fn is_wall(&self, f: usize) -> bool {
        matches!(
            self.kinds[self.bkind[f - self.mesh.n_internal()]],
            PatchKind::Wall { .. } | PatchKind::Inlet { .. }
        )
    }

    /// Boundary face `f` is on an inlet.
    fn is_inlet(&self, f: usize) -> bool {
        self.inlet[f - self.mesh.n_internal()]
    }

    /// The volume flux through wall or inlet face `f`: the mesh's own motion on a wall, and
    /// on an inlet `U·S` as well.
    fn given_flux(&self, f: usize) -> f64 {
        let ni = self.mesh.n_internal();
        if self.inlet[f - ni] {
            self.mesh_phi[f] + dot(self.wall_u[f - ni], self.mesh.face_areas[f])
        } else {
            self.mesh_phi[f]
        }
    }

    /// Sets the given velocity of every face of patch `name` (a wall or an inlet).
    pub fn set_wall_velocity(&mut self, name: &str, velocity: &[[f64; 2]]) {
        if let Some(p) = self.mesh.patch(name) {
            let ni = self.mesh.n_internal();
            for (k, f) in p.faces().enumerate() {
                if let Some(v) = velocity.get(k) {
                    self.wall_u[f - ni] = *v;
                }
            }
        }
    }

    /// ρ and μ from α.
    pub fn update_properties(&mut self) {
        let ph = self.settings.phases;
        let (alpha, two_phase) = (&self.state.alpha, self.settings.two_phase);
        let a = |c: usize| {
            if two_phase {
                alpha[c].clamp(0.0, 1.0)
            } else {
                1.0
            }
        };
        [self.rho, self.mu] = parallel::par_columns(
            self.mesh.n_cells,
            #[inline(always)]
            |c| {
                let a = a(c);
                [
                    a * ph.rho_water + (1.0 - a) * ph.rho_air,
                    a * ph.mu_water + (1.0 - a) * ph.mu_air,
                ]
            },
        );
    }

    /// `g·(x − x_ref)` at a point.
    pub fn gh(&self, x: [f64; 2]) -> f64 {
        dot(self.settings.gravity, sub(x, self.settings.x_ref))
    }

    /// Boundary value of U on boundary face `f`.
    fn u_boundary(&self, u: &[[f64; 2]], f: usize) -> [f64; 2] {
        let ni = self.mesh.n_internal();
        if self.is_wall(f) {
            self.wall_u[f - ni]
        } else {
            u[self.mesh.owner[f]]
        }
    }

    /// Advances the solution by `dt`.
    pub fn step(&mut self, dt: f64) -> Result<StepReport, SolveError> {
        let (step, time) = (self.state.step + 1, self.state.time + dt);
        // the mesh was moved for this step and some face swept a volume (a fixed mesh skips
        // this pass over the faces)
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
        let u_old = parallel::par_copy(&self.state.u);
        let alpha_old = parallel::par_copy(&self.state.alpha);
        let phi_old = parallel::par_copy(&self.state.phi);
        let rho_old = parallel::par_copy(&self.rho);
        // the α transport gets divergence-free fluxes on the moved mesh; the Rhie–Chow time
        // term keeps the old flux as it was (OpenFOAM: correctPhi acts on φ, not φ.oldTime())
        let mut failures = Failures::default();
        let flux_correction_iterations = if moved && self.settings.two_phase {
            let guess = self.psi_guess.take();
            let st = self.correct_moved_flux(guess);
            failures.check("flux_correction", &st);
            st.iterations
        } else {
            0
        };
        // φⁿ as the α step sees it (corrected on a moved mesh), for the trapezoidal mean
        let phi_alpha = if self.settings.time_scheme.trapezoidal() {
            parallel::par_copy(&self.state.phi)
        } else {
            Vec::new()
        };
        // time derivative (a0 φⁿ⁺¹ + a1 φⁿ + a2 φⁿ⁻¹) / dt, variable-step BDF2 or Euler;
        // on a moving mesh BDF2 for one phase only (the two-phase α step's Euler mesh flux
        // and BDF2 momentum are not mass-consistent)
        let history = self.settings.time_scheme.bdf2()
            && !(moved && self.settings.two_phase)
            && self.state.dt_prev > 0.0
            && self.state.u_prev.len() == u_old.len()
            && self.state.alpha_prev.len() == u_old.len();
        let coef = if history {
            let w = dt / self.state.dt_prev;
            [(1.0 + 2.0 * w) / (1.0 + w), -(1.0 + w), w * w / (1.0 + w)]
        } else {
            [1.0, -1.0, 0.0]
        };
        let ph = self.settings.phases;
        let prev: Option<(Vec<[f64; 2]>, Vec<f64>)> = history.then(|| {
            let rp = self
                .state
                .alpha_prev
                .iter()
                .map(|&a| {
                    let a = if self.settings.two_phase {
                        a.clamp(0.0, 1.0)
                    } else {
                        1.0
                    };
                    a * ph.rho_water + (1.0 - a) * ph.rho_air
                })
                .collect();
            (self.state.u_prev.clone(), rp)
        });
        let mut ddt = TimeTerms {
            coef,
            prev,
            rho: None,
        };
        let courant = self.courant(dt);
        if !courant.is_finite() || courant > 50.0 {
            return Err(bad(step, time, format!("Courant number {courant} blew up")));
        }
        // the single phase's convection is relative to this mesh flux in every outer
        // iteration (the step's and the last step's swept volumes: fixed over the step)
        let mesh_flux: Vec<f64> = if self.settings.two_phase {
            Vec::new()
        } else {
            self.momentum_mesh_flux(moved, history, coef, dt)
                .into_owned()
        };
        let mut rho_phi: Vec<f64>;
        if self.settings.two_phase {
            // With BDF2 momentum the explicit α step takes the flux extrapolated to the
            // middle of the step, φⁿ + (ω/2)(φⁿ − φⁿ⁻¹) (Adams–Bashforth): with φⁿ alone the
            // free surface (explicit) and momentum (BDF2) together amplify an oscillation by
            // ~3% per wave period at 160 steps per period; Euler momentum with φⁿ is the
            // neutral symplectic pair.
            let extrapolate = ddt.prev.is_some() && self.state.phi_prev.len() == phi_old.len();
            if extrapolate {
                let r = 0.5 * dt / self.state.dt_prev;
                for (p, q) in self.state.phi.iter_mut().zip(&self.state.phi_prev) {
                    *p += r * (*p - q);
                }
            }
            let alpha_phi = self.advect_alpha(dt);
            rho_phi = parallel::filled(self.mesh.n_faces(), 0.0);
            self.mass_flux(&alpha_phi, &mut rho_phi);
            if extrapolate {
                self.state.phi.clone_from(&phi_old);
            }
            self.update_properties();
        } else {
            rho_phi = self.single_phase_mass_flux(&mesh_flux);
        }
        // density of the time derivative: ρⁿ⁺¹, or in the trapezoidal step the mean
        // ½ (ρⁿ + ρⁿ⁺¹), with which the convective form is the conservative one exactly
        // (discrete continuity of the α step). With the symplectic Euler pair the mean made
        // things worse (coarse case-1 tank: R 0.021 against 0.010 with ρⁿ⁺¹).
        let cn_alpha = self.settings.two_phase
            && self.settings.time_scheme.trapezoidal()
            && self.settings.time_scheme.euler_cn()
            && ddt.prev.is_none();
        let ddt_rho = |s: &Solver| -> Option<Vec<f64>> {
            cn_alpha.then(|| {
                rho_old
                    .iter()
                    .zip(&s.rho)
                    .map(|(a, b)| 0.5 * (a + b))
                    .collect()
            })
        };
        ddt.rho = ddt_rho(self);
        let n_outer = if cn_alpha {
            self.settings.n_outer.max(2)
        } else {
            self.settings.n_outer
        };
        let mut pstats = SolveStats {
            iterations: 0,
            initial_residual: 0.0,
            final_residual: 0.0,
            tolerance: 0.0,
            converged: true,
        };
        let mut p_its = 0;
        let mut u_its = 0;
        // consumed by the first pressure solve (the momentum predictor before it uses pⁿ)
        self.p_guess = self.extrapolated_p_rgh(dt);
        let mut p_guesses = std::mem::take(&mut self.p_iterate_guesses).into_iter();
        self.p_solutions.clear();
        for outer in 0..n_outer {
            if outer > 0 && cn_alpha {
                // α again from αⁿ with the mean flux ½ (φⁿ + φⁿ⁺¹) of the last iterate
                self.state.alpha.clone_from(&alpha_old);
                let latest = parallel::par_copy(&self.state.phi);
                for (p, q) in self.state.phi.iter_mut().zip(&phi_alpha) {
                    *p = 0.5 * (*p + q);
                }
                let mut alpha_phi = self.advect_alpha(dt);
                if !moved {
                    // SSP-RK2 (Heun) in α: αⁿ⁺¹ = ½ (αⁿ + α₂), α₂ the second Euler stage
                    // from α₁; bounded as a convex combination of bounded stages
                    let f2 = self.advect_alpha(dt);
                    for (a, a0) in self.state.alpha.iter_mut().zip(&alpha_old) {
                        *a = 0.5 * (*a + a0);
                    }
                    for (f1, f2) in alpha_phi.iter_mut().zip(&f2) {
                        *f1 = 0.5 * (*f1 + f2);
                    }
                }
                self.mass_flux(&alpha_phi, &mut rho_phi);
                self.state.phi = latest;
                self.update_properties();
                ddt.rho = ddt_rho(self);
                // the buoyancy on the mid-step density (ρⁿ⁺¹ comes back after the loop)
                for (r, o) in self.rho.iter_mut().zip(&rho_old) {
                    *r = 0.5 * (*r + o);
                }
            }
            if outer > 0 && !self.settings.two_phase {
                rho_phi = self.single_phase_mass_flux(&mesh_flux);
            }
            let pat = self
                .mom_pattern
                .take()
                .unwrap_or_else(|| self.pattern.clone());
            let eq = self.momentum_matrix(pat, dt, &ddt, &u_old, &rho_old, &rho_phi);
            if self.settings.momentum_predictor {
                // both components' right-hand sides (with the pressure force reconstructed
                // from the faces) and initial guesses, each in one pass; then a
                // Gauss–Seidel solve per component
                let force = self.face_force_flux();
                let g = fvm::reconstruct(&self.mesh, &self.recon_inv, &force);
                let vol = &self.mesh.volumes;
                let nc = self.mesh.n_cells;
                let bs = parallel::par_columns(
                    nc,
                    #[inline(always)]
                    |c| [eq.b[0][c] + g[c][0] * vol[c], eq.b[1][c] + g[c][1] * vol[c]],
                );
                let u = &self.state.u;
                let mut xs = parallel::par_columns(nc, |c| u[c]);
                for ((x, b), name) in xs.iter_mut().zip(&bs).zip(["momentum_x", "momentum_y"]) {
                    let st = linalg::gauss_seidel(&eq.a.csr, x, b, 1e-4, self.settings.u_tol, 50);
                    failures.check(name, &st);
                    u_its += st.iterations;
                }
                let [x0, x1] = &xs;
                parallel::for_each_par(&mut self.state.u, |c, uc| *uc = [x0[c], x1[c]]);
            }
            let cf = self.corrector_faces(dt, &ddt, &eq, &u_old, &phi_old);
            for corr in 0..self.settings.n_corr {
                let last = outer + 1 == n_outer && corr + 1 == self.settings.n_corr;
                self.p_rel = if last {
                    self.settings.p_final_rel_tol
                } else {
                    self.settings.p_rel_tol
                };
                self.p_better = p_guesses.next();
                let st = self.piso_corrector(&eq, &cf);
                if self.keep_p_solutions {
                    self.p_solutions.push(parallel::par_copy(&self.state.p_rgh));
                }
                tracing::trace!(
                    step,
                    outer,
                    corr,
                    iterations = st.iterations,
                    initial = st.initial_residual,
                    final_residual = st.final_residual,
                    "pressure solve"
                );
                failures.check("pressure", &st);
                p_its += st.iterations;
                pstats = st;
            }
            self.mom_pattern = Some(eq.a);
        }
        if cn_alpha {
            self.update_properties();
        }
        // α range and whether U and p_rgh are finite, in one pass over the cells
        let (amin, amax, finite) = {
            let st = &self.state;
            let cell = |c: usize| {
                let (a, u) = (st.alpha[c], st.u[c]);
                let ok = u[0].is_finite() && u[1].is_finite() && st.p_rgh[c].is_finite();
                (a, a, ok)
            };
            let join =
                |x: (f64, f64, bool), y: (f64, f64, bool)| (x.0.min(y.0), x.1.max(y.1), x.2 && y.2);
            let id = (f64::INFINITY, f64::NEG_INFINITY, true);
            let nc = self.mesh.n_cells;
            if parallel::parallel(nc) {
                crate::parallel::team::map_reduce(nc, |r| r.map(cell).fold(id, join), join)
            } else {
                (0..nc).map(cell).fold(id, join)
            }
        };
        if !finite {
            return Err(bad(
                step,
                time,
                "NaN or infinite velocity or pressure".into(),
            ));
        }
        if self.settings.two_phase && (amin < -0.1 || amax > 1.1 || !amin.is_finite()) {
            return Err(bad(
                step,
                time,
                format!("volume fraction out of bounds: [{amin}, {amax}]"),
            ));
        }
        // failed linear solves: counted, warned about, and the end of the run once they come
        // in more successive steps than allowed
        let failed_steps_in_row = self.failed_steps.record(step, failures.count > 0);
        if let Some(worst) = failures.worst {
            tracing::warn!(
                step,
                time,
                solver = worst.solver,
                iterations = worst.iterations,
                residual = worst.residual,
                tolerance = worst.tolerance,
                failed_solves = failures.count,
                successive_steps = failed_steps_in_row,
                "fluid: linear solves stopped short of their tolerance (the worst named)"
            );
            if failed_steps_in_row > self.settings.max_failed_steps {
                return Err(SolveError::FailedSolves {
                    step,
                    time,
                    steps: failed_steps_in_row,
                    limit: self.settings.max_failed_steps,
                    worst,
                });
            }
        }
        self.state.step = step;
        self.state.time = time;
        self.state.u_prev = u_old;
        self.state.alpha_prev = alpha_old;
        self.state.phi_prev = phi_old;
        self.state.dt_prev = dt;
        if moved {
            self.state.mesh_phi_prev.clone_from(&self.mesh_phi);
        } else {
            self.state.mesh_phi_prev.clear();
        }
        Ok(StepReport {
            dt,
            pressure: pstats,
            pressure_iterations: p_its,
            momentum_iterations: u_its,
            flux_correction_iterations,
            courant,
            alpha_min: amin,
            alpha_max: amax,
            failed_solves: failures.count,
            worst_failed: failures.worst,
            failed_steps_in_row,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::blockmesh;

    /// A closed box's pressure level is fixed at the guess's x[0]: the extrapolated guess
    /// keeps x[0] = pⁿ[0] and extrapolates the differences only; an open tank's is the
    /// plain linear extrapolation.
    #[test]
    fn extrapolated_guess_keeps_a_closed_box_level() {
        for closed in [true, false] {
            let m = blockmesh::box_mesh(1.0, 1.0, 4, 3, true);
            let mut kinds = vec![PatchKind::Wall { velocity: [0.0; 2] }; m.patches.len()];
            if !closed {
                kinds[0] = PatchKind::Atmosphere;
            }
            let mut s = Solver::new(m, kinds, Settings::default());
            assert_eq!(s.closed, closed);
            let nc = s.mesh.n_cells;
            s.state.p_rgh = (0..nc).map(|c| 1.0 + c as f64 * c as f64).collect();
            s.state.p_rgh_prev = (0..nc).map(|c| 0.5 + c as f64).collect();
            s.state.dt_prev = 2e-3;
            let (p, prev) = (s.state.p_rgh.clone(), s.state.p_rgh_prev.clone());
            let g = s.extrapolated_p_rgh(1e-3).expect("a guess with history");
            let shift = if closed { 0.5 * (p[0] - prev[0]) } else { 0.0 };
            for c in 0..nc {
                let want = p[c] + 0.5 * (p[c] - prev[c]) - shift;
                assert!((g[c] - want).abs() < 1e-12, "cell {c}: {} vs {want}", g[c]);
            }
            if closed {
                assert_eq!(g[0], p[0]);
            }
            assert_eq!(s.state.p_rgh_prev, p, "history advanced to pⁿ");
        }
    }

    /// Runs `f` with the tracing events of this thread at warn and above written to a
    /// string.
    fn capture_warnings<T>(f: impl FnOnce() -> T) -> (T, String) {
        #[derive(Clone, Default)]
        struct Buf(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);
        impl std::io::Write for Buf {
            fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
                self.0.lock().unwrap().extend_from_slice(b);
                Ok(b.len())
            }
            fn flush(&mut self) -> std::io::Result<()> {
                Ok(())
            }
        }
        let buf = Buf::default();
        let w = buf.clone();
        let sub = tracing_subscriber::fmt()
            .with_max_level(tracing::Level::WARN)
            .with_ansi(false)
            .with_writer(move || w.clone())
            .finish();
        let r = tracing::subscriber::with_default(sub, f);
        let text = String::from_utf8(buf.0.lock().unwrap().clone()).unwrap();
        (r, text)
    }

    /// A closed box of water (64 × 64 cells: the pressure's AMG has two levels) whose
    /// velocity is not divergence-free: its first pressure solves have work to do.
    fn stirred_box(settings: Settings) -> Solver {
        let m = blockmesh::box_mesh(1.0, 1.0, 64, 64, false);
        let kinds = vec![PatchKind::Wall { velocity: [0.0; 2] }; m.patches.len()];
        let mut s = Solver::new(m, kinds, settings);
        s.set_hydrostatic_p_rgh();
        let xs = s.mesh.cell_centres.clone();
        for (u, x) in s.state.u.iter_mut().zip(&xs) {
            *u = [0.1 * (3.0 * x[0]).sin(), 0.05 * (2.0 * x[1]).cos()];
        }
        s
    }

    /// The same steps with enough iterations reach every tolerance: nothing is counted.
    #[test]
    fn converged_solves_are_not_counted() {
        let mut s = stirred_box(Settings::default());
        for _ in 0..2 {
            let r = s.step(1e-3).unwrap();
            assert_eq!(r.failed_solves, 0, "{r:?}");
            assert!(r.worst_failed.is_none() && r.failed_steps_in_row == 0);
            assert!(r.pressure.converged && r.pressure.final_residual <= r.pressure.tolerance);
        }
    }

    /// Pressure solves limited to one iteration stop short of their tolerance: each step
    /// counts them, names the worst and warns with step, time, solver, iterations and
    /// residual; a re-solve of a step from its start (a coupling iteration) counts once;
    /// the step after `max_failed_steps` such steps in a row fails with an error naming the
    /// limit.
    #[test]
    fn failed_pressure_solves_are_counted_warned_and_stop_the_run_past_the_limit() {
        let settings = Settings {
            p_max_iterations: 1,
            max_failed_steps: 2,
            ..Settings::default()
        };
        let mut s = stirred_box(settings);
        let dt = 1e-3;
        let (r, log) = capture_warnings(|| s.step(dt).unwrap());
        assert!(r.failed_solves >= 1, "{r:?}");
        assert_eq!(r.failed_steps_in_row, 1);
        let worst = r.worst_failed.expect("a worst failed solve");
        assert_eq!(
            (worst.solver, worst.iterations),
            ("pressure", 1),
            "{worst:?}"
        );
        assert!(worst.residual > worst.tolerance && worst.tolerance > 0.0);
        assert!(!r.pressure.converged);
        for want in [
            "WARN",
            "step=1",
            "time=0.001",
            "solver=\"pressure\"",
            "iterations=1",
            "residual=",
            "tolerance=",
            "successive_steps=1",
        ] {
            assert!(log.contains(want), "{want} in {log}");
        }
        // step 2, solved twice from the same start: the second counts as the same step
        let start = s.save_state();
        let r = s.step(dt).unwrap();
        assert_eq!(r.failed_steps_in_row, 2, "{r:?}");
        s.restore_state(&start);
        let again = s.step(dt).unwrap();
        assert_eq!(again.failed_steps_in_row, 2, "{again:?}");
        assert_eq!(again.failed_solves, r.failed_solves);
        let time = s.state.time;
        let e = s.step(dt).unwrap_err();
        let SolveError::FailedSolves {
            step,
            steps,
            limit,
            worst,
            ..
        } = &e
        else {
            panic!("{e}");
        };
        assert_eq!((*step, *steps, *limit, worst.solver), (3, 3, 2, "pressure"));
        let text = e.to_string();
        assert!(
            text.contains("step 3, time ")
                && text.contains("in 3 successive steps, more than the 2 allowed")
                && text.contains("fluid.tank.max_failed_steps")
                && text.contains("pressure solve stopped after 1 iterations"),
            "{text}"
        );
        // the failed step is not committed
        assert_eq!((s.state.step, s.state.time), (2, time));
    }

    /// A plane Couette flow U = (y, 0) between a fixed bottom and a top moving at 1 m/s, fed
    /// through its own profile at an inlet and leaving through an open outlet, is a steady
    /// solution of the discrete equations: every gradient is exact for a linear field, so
    /// the transpose viscous term Σ_f μ (∇U)ᵀ_f·S_f vanishes in every cell. Without the
    /// term on the inlet and outlet faces the columns next to them felt μ ∂u/∂y |S|, and the
    /// flow here drifted by 5.9e-2 m/s in three steps.
    #[test]
    fn couette_flow_through_an_inlet_and_an_outlet_stays_steady() {
        let xs = blockmesh::graded_lines(0.0, &[blockmesh::Segment::uniform(1.0, 8)]);
        let ys = blockmesh::graded_lines(0.0, &[blockmesh::Segment::uniform(1.0, 8)]);
        let m = blockmesh::tensor_mesh(&xs, &ys, &[], ["inlet", "outlet", "bottom", "top"]);
        let kinds: Vec<PatchKind> = m
            .patches
            .iter()
            .map(|p| match p.name.as_str() {
                "inlet" => PatchKind::Inlet { velocity: [0.0; 2] },
                "outlet" => PatchKind::Atmosphere,
                "top" => PatchKind::Wall {
                    velocity: [1.0, 0.0],
                },
                _ => PatchKind::Wall { velocity: [0.0; 2] },
            })
            .collect();
        let settings = Settings {
            two_phase: false,
            phases: Phases {
                rho_water: 1.0,
                mu_water: 0.1,
                rho_air: 1.0,
                mu_air: 0.1,
            },
            gravity: [0.0, 0.0],
            ..Settings::default()
        };
        let mut s = Solver::new(m, kinds, settings);
        let inlet: Vec<[f64; 2]> = s
            .mesh
            .patch("inlet")
            .expect("an inlet")
            .faces()
            .map(|f| [s.mesh.face_centres[f][1], 0.0])
            .collect();
        s.set_wall_velocity("inlet", &inlet);
        let nc = s.mesh.n_cells;
        s.state.u = (0..nc).map(|c| [s.mesh.cell_centres[c][1], 0.0]).collect();
        s.state.phi = (0..s.mesh.n_faces())
            .map(|f| s.mesh.face_centres[f][1] * s.mesh.face_areas[f][0])
            .collect();
        for _ in 0..3 {
            s.step(0.05).expect("a step");
        }
        let mut worst: f64 = 0.0;
        for c in 0..nc {
            let want = [s.mesh.cell_centres[c][1], 0.0];
            for d in 0..2 {
                worst = worst.max((s.state.u[c][d] - want[d]).abs());
            }
        }
        assert!(worst < 1e-7, "Couette flow drifted by {worst:e} m/s");
    }
}
