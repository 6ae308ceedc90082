//! One time step as its phases ([`Solver::step`]): the mesh fluxes of the motion, the
//! flux correction (correctPhi), the time terms, α, then the outer iterations of the
//! momentum predictor and the PISO correctors, the bounds, the failed solves and the commit.
//! Each phase's work is in the file of its concept (`mesh_motion`, `momentum`, `alpha`,
//! `pressure`); this file is their order.

use super::momentum::TimeTerms;
use super::state::Failures;
use super::{SolveError, Solver, StepReport, bad};
use crate::linalg::SolveStats;
use crate::parallel;

/// What the phases of a step read of its start: the fields at tⁿ, and the fluxes fixed over
/// the step.
pub(super) struct Start {
    /// The step's number and size.
    pub(super) step: usize,
    pub(super) dt: f64,
    /// The mesh was moved for this step (some face swept a volume).
    pub(super) moved: bool,
    /// Uⁿ, αⁿ, φⁿ (after the walls' fluxes of this step), ρⁿ.
    pub(super) u: Vec<[f64; 2]>,
    pub(super) alpha: Vec<f64>,
    pub(super) phi: Vec<f64>,
    pub(super) rho: Vec<f64>,
    /// φⁿ as the α step sees it (corrected on a moved mesh), for the trapezoidal mean
    /// (empty otherwise).
    pub(super) phi_alpha: Vec<f64>,
    /// The single phase's mesh flux of the momentum convection (empty with two phases).
    pub(super) mesh_flux: Vec<f64>,
}

impl Solver {
    /// Advances the solution by `dt`.
    pub fn step(&mut self, dt: f64) -> Result<StepReport, SolveError> {
        let (step, time) = (self.state.step + 1, self.state.time + dt);
        let moved = self.take_mesh_motion();
        let (u, alpha, phi, rho) = (
            parallel::par_copy(&self.state.u),
            parallel::par_copy(&self.state.alpha),
            parallel::par_copy(&self.state.phi),
            parallel::par_copy(&self.rho),
        );
        let mut failures = Failures::default();
        let flux_correction_iterations = self.flux_correction_phase(moved, &mut failures);
        // φⁿ as the α step sees it (corrected on a moved mesh), for the trapezoidal mean
        let phi_alpha = if self.settings.time_scheme.trapezoidal() {
            parallel::par_copy(&self.state.phi)
        } else {
            Vec::new()
        };
        let mut ddt = self.time_terms(moved, dt, &u);
        let courant = self.courant(dt);
        if !courant.is_finite() || courant > 50.0 {
            return Err(bad(step, time, format!("Courant number {courant} blew up")));
        }
        // the single phase's convection is relative to this mesh flux in every outer
        // iteration (the step's and the last step's swept volumes: fixed over the step)
        let mesh_flux: Vec<f64> = if self.settings.two_phase {
            Vec::new()
        } else {
            self.momentum_mesh_flux(moved, ddt.prev.is_some(), ddt.coef, dt)
                .into_owned()
        };
        let start = Start {
            step,
            dt,
            moved,
            u,
            alpha,
            phi,
            rho,
            phi_alpha,
            mesh_flux,
        };
        let mut rho_phi = self.alpha_phase(&start, &ddt);
        // density of the time derivative: ρⁿ⁺¹, or in the trapezoidal step the mean
        // ½ (ρⁿ + ρⁿ⁺¹), with which the convective form is the conservative one exactly
        // (discrete continuity of the α step). With the symplectic Euler pair the mean made
        // things worse (coarse case-1 tank: R 0.021 against 0.010 with ρⁿ⁺¹).
        let cn_alpha = self.settings.two_phase
            && self.settings.time_scheme.trapezoidal()
            && self.settings.time_scheme.euler_cn()
            && ddt.prev.is_none();
        ddt.rho = self.ddt_density(cn_alpha, &start.rho);
        let n_outer = if cn_alpha {
            self.settings.n_outer.max(2)
        } else {
            self.settings.n_outer
        };
        let (pstats, p_its, u_its) = self.outer_iterations(
            &start,
            n_outer,
            cn_alpha,
            &mut ddt,
            &mut rho_phi,
            &mut failures,
        );
        if cn_alpha {
            self.update_properties();
        }
        let (amin, amax) = self.check_bounds(step, time)?;
        let failed_steps_in_row = self.record_failed_solves(step, time, &failures)?;
        self.commit_step(start, time);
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

    /// The density of the time derivative in the trapezoidal step, ½ (ρⁿ + ρⁿ⁺¹) (`None`
    /// otherwise: ρⁿ⁺¹).
    pub(super) fn ddt_density(&self, cn_alpha: bool, rho_old: &[f64]) -> Option<Vec<f64>> {
        cn_alpha.then(|| {
            rho_old
                .iter()
                .zip(&self.rho)
                .map(|(a, b)| 0.5 * (a + b))
                .collect()
        })
    }

    /// The outer (PIMPLE) iterations: in the trapezoidal step's second, α again with the
    /// mean flux; then the momentum matrix, its predictor and the PISO correctors. Returns
    /// the last pressure solve's figures and the pressure and momentum iterations.
    fn outer_iterations(
        &mut self,
        s: &Start,
        n_outer: usize,
        cn_alpha: bool,
        ddt: &mut TimeTerms,
        rho_phi: &mut Vec<f64>,
        failures: &mut Failures,
    ) -> (SolveStats, usize, usize) {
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
        self.p_guess = self.extrapolated_p_rgh(s.dt);
        let mut p_guesses = std::mem::take(&mut self.p_iterate_guesses).into_iter();
        self.p_solutions.clear();
        for outer in 0..n_outer {
            if outer > 0 && cn_alpha {
                self.alpha_again(s, rho_phi);
                ddt.rho = self.ddt_density(cn_alpha, &s.rho);
                // the buoyancy on the mid-step density (ρⁿ⁺¹ comes back after the loop)
                for (r, o) in self.rho.iter_mut().zip(&s.rho) {
                    *r = 0.5 * (*r + o);
                }
            }
            if outer > 0 && !self.settings.two_phase {
                *rho_phi = self.single_phase_mass_flux(&s.mesh_flux);
            }
            let pat = self
                .mom_pattern
                .take()
                .unwrap_or_else(|| self.pattern.clone());
            let eq = self.momentum_matrix(pat, s.dt, ddt, &s.u, &s.rho, rho_phi);
            if self.settings.momentum_predictor {
                u_its += self.momentum_predictor(&eq, failures);
            }
            let cf = self.corrector_faces(s.dt, ddt, &eq, &s.u, &s.phi);
            let (st, its) = self.piso_correctors(
                &eq,
                &cf,
                (s.step, outer, outer + 1 == n_outer),
                &mut p_guesses,
                failures,
            );
            if let Some(st) = st {
                pstats = st;
            }
            p_its += its;
            self.mom_pattern = Some(eq.a);
        }
        (pstats, p_its, u_its)
    }

    /// The α range, failing when U or p_rgh is not finite or α far out of [0, 1].
    fn check_bounds(&self, step: usize, time: f64) -> Result<(f64, f64), SolveError> {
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
        Ok((amin, amax))
    }

    /// Failed linear solves: counted, warned about, and the end of the run once they come
    /// in more successive steps than allowed. Returns the successive steps with failures.
    fn record_failed_solves(
        &mut self,
        step: usize,
        time: f64,
        failures: &Failures,
    ) -> Result<usize, SolveError> {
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
        Ok(failed_steps_in_row)
    }

    /// The step's end becomes the state: its number and time, and tⁿ's fields as the
    /// history of the next step's time terms.
    fn commit_step(&mut self, s: Start, time: f64) {
        self.state.step = s.step;
        self.state.time = time;
        self.state.u_prev = s.u;
        self.state.alpha_prev = s.alpha;
        self.state.phi_prev = s.phi;
        self.state.dt_prev = s.dt;
        if s.moved {
            self.state.mesh_phi_prev.clone_from(&self.mesh_phi);
        } else {
            self.state.mesh_phi_prev.clear();
        }
    }
}
