//! The solution state, the report of a step and the error of a failed one; saving and
//! restoring the state (what a coupling iteration does before it re-solves a step).

use super::Solver;
use crate::fvm;
use crate::linalg::SolveStats;
use serde::{Deserialize, Serialize};

/// Complete solution state: what a coupling iteration restores to re-solve a step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Simulated time at the end of the last step (s).
    pub time: f64,
    /// Number of steps taken.
    pub step: usize,
    /// Cell velocity (m/s).
    pub u: Vec<[f64; 2]>,
    /// Cell pressure less the hydrostatic part, `p_rgh = p − ρ g·(x − x_ref)` (Pa).
    pub p_rgh: Vec<f64>,
    /// Cell water volume fraction α (1 water, 0 air).
    pub alpha: Vec<f64>,
    /// Volumetric face flux (absolute), m²/s per m width.
    pub phi: Vec<f64>,
    /// Mesh point positions (m), which move with the ice.
    pub points: Vec<[f64; 2]>,
    /// Velocity one step back (m/s; second-order backward time scheme).
    #[serde(default)]
    pub u_prev: Vec<[f64; 2]>,
    /// Volume fraction α one step back (second-order backward time scheme).
    #[serde(default)]
    pub alpha_prev: Vec<f64>,
    /// Face flux one step back (the BDF2 part of the Rhie–Chow time correction).
    #[serde(default)]
    pub phi_prev: Vec<f64>,
    /// Length of the previous step (0: no history yet).
    #[serde(default)]
    pub dt_prev: f64,
    /// p_rgh one step back, for the initial guess of a step's first pressure solve (empty:
    /// none).
    #[serde(default)]
    pub p_rgh_prev: Vec<f64>,
    /// Mesh flux of the last step, `swept volume / dt` of each face (m²/s per m width;
    /// empty: the mesh did not move in it): the older level of the BDF2 mesh velocity on
    /// a moving mesh ([`super::TimeScheme::Backward`]).
    #[serde(default)]
    pub mesh_phi_prev: Vec<f64>,
    /// Potential ψ of the last step's flux correction on a moved mesh, the initial guess of
    /// the next one (empty: none).
    #[serde(default)]
    pub psi: Vec<f64>,
}

/// Report of one time step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// Length of the step (s).
    pub dt: f64,
    /// The last pressure solve of the step.
    pub pressure: SolveStats,
    /// CG iterations of all pressure solves of the step, summed.
    pub pressure_iterations: usize,
    /// Gauss–Seidel sweeps of the momentum predictor (both components).
    pub momentum_iterations: usize,
    /// Iterations of the flux correction after a mesh motion (0: the mesh did not move).
    pub flux_correction_iterations: usize,
    /// Largest cell Courant number at the start of the step ([`Solver::courant`]).
    pub courant: f64,
    /// Smallest cell α after the step (slightly below 0 is a bounding error).
    pub alpha_min: f64,
    /// Largest cell α after the step (slightly above 1 is a bounding error).
    pub alpha_max: f64,
    /// Linear solves of the step that stopped short of their tolerance (pressure correctors,
    /// flux correction, momentum predictor components; α is explicit and does not iterate).
    pub failed_solves: usize,
    /// The worst of them: the largest final residual over its tolerance.
    pub worst_failed: Option<FailedSolve>,
    /// Successive steps up to this one with failed solves (0: none in this one); the step
    /// fails once it passes [`super::Settings::max_failed_steps`].
    pub failed_steps_in_row: usize,
}

/// A linear solve of a step that stopped short of its tolerance (at its iteration limit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FailedSolve {
    /// Which solve: `"pressure"`, `"flux_correction"`, `"momentum_x"` or `"momentum_y"`.
    pub solver: &'static str,
    /// Iterations it ran.
    pub iterations: usize,
    /// The residual 2-norm reached.
    pub residual: f64,
    /// The residual 2-norm asked for.
    pub tolerance: f64,
}

impl FailedSolve {
    /// `residual / tolerance` (how far short the solve stopped).
    pub fn excess(&self) -> f64 {
        self.residual / self.tolerance
    }
}

impl std::fmt::Display for FailedSolve {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(
            f,
            "{} solve stopped after {} iterations at residual {:.3e} (tolerance {:.3e})",
            self.solver, self.iterations, self.residual, self.tolerance
        )
    }
}

/// The failed solves of one step, as they come ([`StepReport::failed_solves`]).
#[derive(Debug, Default)]
pub(super) struct Failures {
    pub(super) count: usize,
    pub(super) worst: Option<FailedSolve>,
}

impl Failures {
    /// Counts the solve `st` of `solver` if it did not converge.
    pub(super) fn check(&mut self, solver: &'static str, st: &SolveStats) {
        if st.converged {
            return;
        }
        self.count += 1;
        let f = FailedSolve {
            solver,
            iterations: st.iterations,
            residual: st.final_residual,
            tolerance: st.tolerance,
        };
        // a NaN excess (0/0) is no worse than what is there
        if self.worst.is_none_or(|w| f.excess() > w.excess()) {
            self.worst = Some(f);
        }
    }
}

/// The successive steps with failed solves, kept by step number so that a re-solve of a
/// step from its start (a coupling iteration) counts once: the count ending at the last
/// step recorded and the one ending at the step before it. Not part of [`State`]: a run
/// resumed from a restart file counts afresh.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct FailedSteps {
    step: usize,
    in_row: usize,
    before: usize,
}

impl FailedSteps {
    /// Records the outcome of step `step` (a step after a restore to an earlier state starts
    /// a new count); returns the successive steps with failures ending at it.
    pub(super) fn record(&mut self, step: usize, failed: bool) -> usize {
        let before = if step == self.step {
            self.before
        } else if step == self.step + 1 {
            self.in_row
        } else {
            0
        };
        *self = FailedSteps {
            step,
            in_row: if failed { before + 1 } else { 0 },
            before,
        };
        self.in_row
    }
}

/// Why a step could not be completed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolveError {
    /// The solution blew up: a Courant number above 50 or not finite, a non-finite
    /// velocity or pressure, or (two-phase) α outside [-0.1, 1.1].
    #[error("step {step}, time {time} s: {cause}")]
    Diverged {
        /// Number of the step that failed.
        step: usize,
        /// Time at the end of that step (s).
        time: f64,
        /// What blew up.
        cause: String,
    },
    /// Linear solves failed in more successive steps than
    /// [`super::Settings::max_failed_steps`] allows.
    #[error(
        "step {step}, time {time} s: linear solves stopped short of their tolerance in {steps} \
         successive steps, more than the {limit} allowed (fluid.tank.max_failed_steps); the \
         worst of this step: {worst}"
    )]
    FailedSolves {
        /// Number of the step that failed.
        step: usize,
        /// Time at the end of that step (s).
        time: f64,
        /// Successive steps with failed solves, this one included.
        steps: usize,
        /// `max_failed_steps`.
        limit: usize,
        /// The worst failed solve of this step.
        worst: FailedSolve,
    },
}

impl Solver {
    /// Initial guess of the next step's flux correction on a moved mesh (instead of the
    /// last step's ψ), from an earlier solve of the same step: the coupling iterations of a
    /// window re-solve one step from the same start with nearly the same interface motion.
    /// It changes where the solve starts, not what it converges to; a wrong length is
    /// ignored. (The same for the pressure was tried: its solves stop at a tolerance
    /// relative to their initial residual, and the coupled solves took more iterations:
    /// [`Solver::pressure_guesses`] keeps the tolerance of the usual start.)
    pub fn flux_correction_guess(&mut self, psi: Vec<f64>) {
        self.psi_guess = Some(psi);
    }

    /// Initial guesses of the next step's pressure solves, one per solve in their order,
    /// from an earlier solve of the same step ([`Solver::take_pressure_solutions`]): as
    /// [`Solver::flux_correction_guess`]. Each solve starts from its guess but stops where
    /// it would have without it: at its tolerance relative to the initial residual of its
    /// usual start (the extrapolated p_rgh, or the solve before), or at the absolute one.
    /// The converged answer is the same to the solver's tolerance; only the work differs.
    /// Guesses of a wrong length are ignored.
    pub fn pressure_guesses(&mut self, p: Vec<Vec<f64>>) {
        self.p_iterate_guesses = p;
    }

    /// Keep p_rgh after each pressure solve of a step for [`Solver::take_pressure_solutions`]
    /// (off by default: a copy per solve).
    pub fn keep_pressure_solutions(&mut self, on: bool) {
        self.keep_p_solutions = on;
        self.p_solutions.clear();
    }

    /// p_rgh after each pressure solve of the last step, in their order, when kept
    /// ([`Solver::keep_pressure_solutions`]; taken: empty afterwards).
    pub fn take_pressure_solutions(&mut self) -> Vec<Vec<f64>> {
        std::mem::take(&mut self.p_solutions)
    }

    /// Saves the complete state.
    pub fn save_state(&self) -> State {
        let mut st = self.state.clone();
        st.points.clone_from(&self.mesh.points);
        st
    }

    /// Restores a saved state (fields and mesh points).
    /// The aggregates of the pressure hierarchy (`None` before the first pressure solve):
    /// with the [`State`], what a restart needs to solve bitwise as the run before it
    /// (the aggregation is made once, from the first step's matrix).
    pub fn amg_aggregates(&self) -> Option<Vec<Vec<u32>>> {
        self.amg.as_ref().map(|a| a.aggregates())
    }

    /// Builds the pressure hierarchy on `aggregates` ([`Solver::amg_aggregates`] of the run
    /// being restarted) instead of aggregating afresh, at the next pressure solve.
    pub fn use_amg_aggregates(&mut self, aggregates: Vec<Vec<u32>>) {
        self.amg = None;
        self.amg_of = 0;
        self.amg_aggregates = Some(aggregates);
    }

    /// Puts the solver back to the state `s` (fields, history and mesh points, with the
    /// geometry recomputed if the points differ); the mesh counts as unmoved.
    pub fn restore_state(&mut self, s: &State) {
        self.restore_fields(s);
        self.moved = false;
        self.at_rest = false;
        if self.mesh.points != s.points {
            self.mesh.set_points(s.points.clone());
            self.recon_inv = fvm::reconstruct_inverse(&self.mesh);
        }
    }

    /// The fields of `s` and what follows from them (ρ, μ); the mesh stays as it is.
    pub(super) fn restore_fields(&mut self, s: &State) {
        self.state = s.clone();
        self.p_guess = None;
        self.update_properties();
    }
}
