//! The solution state, the report of a step and the error of a failed one; saving and
//! restoring the state (what a coupling iteration does before it re-solves a step).

use super::Solver;
use crate::fvm;
use crate::linalg::SolveStats;
use serde::{Deserialize, Serialize};

/// Complete solution state: what a coupling iteration restores to re-solve a step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct State {
    pub time: f64,
    pub step: usize,
    pub u: Vec<[f64; 2]>,
    pub p_rgh: Vec<f64>,
    pub alpha: Vec<f64>,
    /// Volumetric face flux (absolute), m²/s per m width.
    pub phi: Vec<f64>,
    pub points: Vec<[f64; 2]>,
    /// Velocity and volume fraction one step back (second-order backward time scheme).
    #[serde(default)]
    pub u_prev: Vec<[f64; 2]>,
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
    /// Potential ψ of the last step's flux correction on a moved mesh, the initial guess of
    /// the next one (empty: none).
    #[serde(default)]
    pub psi: Vec<f64>,
}

/// Report of one time step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    pub dt: f64,
    pub pressure: SolveStats,
    pub pressure_iterations: usize,
    /// Gauss–Seidel sweeps of the momentum predictor (both components).
    pub momentum_iterations: usize,
    /// Iterations of the flux correction after a mesh motion (0: the mesh did not move).
    pub flux_correction_iterations: usize,
    pub courant: f64,
    pub alpha_min: f64,
    pub alpha_max: f64,
}

/// Why a step could not be completed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolveError {
    #[error("step {step}, time {time} s: {cause}")]
    Diverged {
        step: usize,
        time: f64,
        cause: String,
    },
}

impl Solver {
    /// Initial guess of the next step's flux correction on a moved mesh (instead of the
    /// last step's ψ), from an earlier solve of the same step: the coupling iterations of a
    /// window re-solve one step from the same start with nearly the same interface motion.
    /// It changes where the solve starts, not what it converges to; a wrong length is
    /// ignored. (The same for the pressure was tried: its solves stop at a tolerance
    /// relative to their initial residual, and the coupled solves took more iterations.)
    pub fn flux_correction_guess(&mut self, psi: Vec<f64>) {
        self.psi_guess = Some(psi);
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

    pub fn restore_state(&mut self, s: &State) {
        self.state = s.clone();
        self.p_guess = None;
        self.moved = false;
        self.at_rest = false;
        if self.mesh.points != s.points {
            self.mesh.set_points(s.points.clone());
            self.recon_inv = fvm::reconstruct_inverse(&self.mesh);
        }
        self.update_properties();
    }
}
