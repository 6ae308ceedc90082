//! Numerical settings and the phases' properties of the flow solver.

use serde::{Deserialize, Serialize};

/// Boundary condition of a patch.
#[derive(Debug, Clone, PartialEq)]
pub enum PatchKind {
    /// No-slip wall moving with the given velocity (per face velocities can be set for moving
    /// patches with [`Solver::set_wall_velocity`](super::Solver::set_wall_velocity)).
    Wall {
        /// Wall velocity (m/s).
        velocity: [f64; 2],
    },
    /// Velocity inlet: the velocity is given (as on a wall, and per face with
    /// [`Solver::set_wall_velocity`](super::Solver::set_wall_velocity), e.g. a profile
    /// ramped in time), so is the volume flux through it, `U·S` (plus the mesh's own
    /// motion); zero-gradient pressure; water (α = 1) comes in.
    Inlet {
        /// Inflow velocity (m/s).
        velocity: [f64; 2],
    },
    /// Open boundary: pressure p = 0 (p_rgh = −ρ g·(x − x_ref)), zero-gradient velocity on
    /// outflow, air on inflow: the tank's open top, or a channel's outlet (a "do-nothing"
    /// outflow without gravity).
    Atmosphere,
}

/// Convection scheme of momentum (deferred correction on the upwind matrix).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Convection {
    /// First-order upwind (no deferred correction).
    Upwind,
    /// Central differences (second order).
    Linear,
    /// Upwind-biased linear extrapolation with the cell gradient (second order).
    LinearUpwind,
}

/// Material properties of the two phases (water α = 1, air α = 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Phases {
    /// Water density (kg/m³).
    pub rho_water: f64,
    /// Water dynamic viscosity (Pa s).
    pub mu_water: f64,
    /// Air density (kg/m³).
    pub rho_air: f64,
    /// Air dynamic viscosity (Pa s).
    pub mu_air: f64,
}

impl Phases {
    /// The paper's values (section 2.3).
    pub const PAPER: Phases = Phases {
        rho_water: 1000.0,
        mu_water: 1e-3,
        rho_air: 1.0,
        mu_air: 1.48e-5,
    };
}

/// Numerical settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Water and air with a transported α; `false`: water only (α ignored, ρ and μ of water).
    pub two_phase: bool,
    /// Densities and viscosities of the two phases.
    pub phases: Phases,
    /// Gravitational acceleration (m/s²), e.g. `[0, -9.81]`.
    pub gravity: [f64; 2],
    /// Reference point of the hydrostatic part `ρ g·(x − x_ref)`.
    pub x_ref: [f64; 2],
    /// Convection scheme of momentum.
    pub convection: Convection,
    /// PIMPLE outer iterations per step (1: plain PISO; at least 2 in a two-phase
    /// [`TimeScheme::Trapezoidal`] step).
    pub n_outer: usize,
    /// PISO pressure correctors per outer iteration.
    pub n_corr: usize,
    /// Solve the momentum equation for a predicted velocity before the pressure correctors.
    pub momentum_predictor: bool,
    /// Explicit α sub-steps per time step (0 is taken as 1).
    pub alpha_subcycles: usize,
    /// Interface compression coefficient c_α.
    pub c_alpha: f64,
    /// Pressure solver tolerance as a velocity (m/s): RMS continuity error of a cell over
    /// the mean face area.
    pub p_tol: f64,
    /// Relative tolerance of the pressure solves before the last corrector of a step.
    pub p_rel_tol: f64,
    /// Relative tolerance of the last pressure solve of a step (p_tol applies too).
    pub p_final_rel_tol: f64,
    /// Absolute tolerance of the flux correction after a mesh motion as a velocity (m/s),
    /// like `p_tol`; `None`: `p_tol`.
    pub flux_correction_tol: Option<f64>,
    /// Absolute residual 2-norm at which the momentum predictor's Gauss–Seidel stops (with a
    /// relative tolerance of 1e-4 and at most 50 sweeps).
    pub u_tol: f64,
    /// The time scheme ([`TimeScheme`]).
    pub time_scheme: TimeScheme,
    /// Iteration limit of each pressure solve and of the flux correction after a mesh
    /// motion (AMG-preconditioned CG), default 500. A solve that stops there short of its
    /// tolerance is a failed solve ([`crate::solver::StepReport::failed_solves`]).
    pub p_max_iterations: usize,
    /// Successive steps with failed linear solves (pressure, flux correction, momentum
    /// predictor) that a run tolerates: [`crate::solver::Solver::step`] fails with
    /// [`crate::solver::SolveError::FailedSolves`] in the next one. Default
    /// [`DEFAULT_MAX_FAILED_STEPS`]; 0 stops at the first step with a failed solve.
    pub max_failed_steps: usize,
    /// Non-orthogonal correction of the face gradients (OpenFOAM's `corrected` Laplacian):
    /// `None` takes the orthogonal part `δ_f (x_N − x_P)` alone (the wave tank's meshes are
    /// orthogonal up to their motion); `Some(n)` adds the explicit part `k_f·(∇x)_f`,
    /// `k_f = S_f − δ_f d_f`, to the pressure equation, its fluxes and forces and to the
    /// viscous term of the momentum equation, and repeats each pressure solve `n` times with
    /// the correction of the last one (`nNonOrthogonalCorrectors`).
    pub non_orthogonal_correctors: Option<usize>,
}

/// Default [`Settings::max_failed_steps`] and `fluid.tank.max_failed_steps`: a solve that
/// stops short of its tolerance now and then (a pressure solve in a step of violent
/// interface motion, say) leaves an error the next steps correct; ten steps in a row mean
/// the solves no longer reach their tolerance at all (a tolerance below the round-off
/// floor, a diverging flow) and the results are not what was asked for.
pub const DEFAULT_MAX_FAILED_STEPS: usize = 10;

impl Default for Settings {
    fn default() -> Self {
        Settings {
            two_phase: true,
            phases: Phases::PAPER,
            gravity: [0.0, -9.81],
            x_ref: [0.0, 0.0],
            convection: Convection::LinearUpwind,
            n_outer: 1,
            n_corr: 2,
            momentum_predictor: true,
            alpha_subcycles: 1,
            c_alpha: 1.0,
            p_tol: 1e-9,
            // interFoam's relTol of p_rgh in the benchmark's peer case (and OpenFOAM's
            // tutorials). The last corrector solves to p_tol, so the waves do not see it,
            // and the looser solves before it save pressure iterations (measurements:
            // docs/verification/fluid.md, section "`Settings::p_rel_tol`, the default")
            p_rel_tol: 0.05,
            p_final_rel_tol: 1e-6,
            flux_correction_tol: None,
            u_tol: 1e-9,
            time_scheme: TimeScheme::Euler,
            p_max_iterations: 500,
            max_failed_steps: DEFAULT_MAX_FAILED_STEPS,
            non_orthogonal_correctors: None,
        }
    }
}

/// The time scheme of a step: `fluid.tank.time_scheme` of a case, one of "euler" (the
/// default: the cavity, dam-break, still-water and forced-heave verifications, the coupled
/// cases and the demo run it), "euler-cn", "trapezoidal" (the verified wave tanks
/// `cases/verify/tank_case01` and `tank_case19` run it), "backward".
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TimeScheme {
    /// Euler: first-order implicit momentum in conservative form, α explicit with φⁿ.
    #[default]
    Euler,
    /// Euler time derivative in convective form, ρⁿ⁺¹ (Uⁿ⁺¹ − Uⁿ)/Δt, with the convection
    /// Crank–Nicolson-centred, ½ (Uⁿ + Uⁿ⁺¹), on the mass flux of the α step (ignored while
    /// BDF2 is on). The conservative Euler form leaves a first-order term
    /// (Uⁿ⁺¹ − Uⁿ) ∇·(ρφ) = −Δt ∂U/∂t ∂ρ/∂t at the free surface whose mean over a wave period
    /// is a forward stress: a surface current spins up that lengthens the waves. This form
    /// takes most of it out (measurements: docs/verification/fluid.md, section
    /// "`TimeScheme::EulerCn`").
    EulerCn,
    /// Second-order trapezoidal step (with the convective form and Crank–Nicolson convection of [`TimeScheme::EulerCn`]): a first iterate as above, then α
    /// again from αⁿ with the mean flux ½ (φⁿ + φⁿ⁺¹) (two Euler stages averaged, SSP-RK2,
    /// on a static mesh; one on a moving mesh), and momentum with the density
    /// ½ (ρⁿ + ρⁿ⁺¹) in its time derivative and in the buoyancy (two outer iterations).
    /// The explicit half of the Crank–Nicolson convection stays of Uⁿ on the second
    /// iteration: with one α stage, or that half of the iterate, a spurious near-surface
    /// counter-current remains, the wavelength drifts and the height after the generation
    /// zone creeps up; the second α stage and Uⁿ take the counter-current out.
    /// The first iterate alone (α with φⁿ, buoyancy on ρⁿ⁺¹) is the neutral symplectic
    /// Euler pair of the free surface: first order, its O(Δt) error at the surface leaves a
    /// standing component in the tank; the trapezoidal α with the buoyancy on ρⁿ⁺¹
    /// damps the waves (the trapezoidal–implicit pair loses amplitude at ~(ωΔt)²/4 per
    /// step). Measurements: docs/verification/fluid.md, section "`TimeScheme::Trapezoidal`".
    Trapezoidal,
    /// Second-order backward (BDF2) time derivative of momentum in convective form, on a
    /// static mesh and, for one phase (the Turek–Hron channel), on a moving one, where the
    /// convection is relative to the mesh velocity at tⁿ⁺¹ of the same weights
    /// ([`Solver::momentum_mesh_flux`](super::Solver)). Euler on the first step, and
    /// two-phase while the mesh moves (the explicit α step's Euler mesh flux and BDF2
    /// momentum are not mass-consistent; a coupled tank refuses it).
    Backward,
}

impl TimeScheme {
    /// Every scheme, in the order of the documentation.
    pub const ALL: [TimeScheme; 4] = [
        TimeScheme::Euler,
        TimeScheme::EulerCn,
        TimeScheme::Trapezoidal,
        TimeScheme::Backward,
    ];

    /// The name in a case file.
    pub fn as_str(self) -> &'static str {
        match self {
            TimeScheme::Euler => "euler",
            TimeScheme::EulerCn => "euler-cn",
            TimeScheme::Trapezoidal => "trapezoidal",
            TimeScheme::Backward => "backward",
        }
    }

    /// BDF2 momentum (backward).
    pub fn bdf2(self) -> bool {
        self == TimeScheme::Backward
    }

    /// Euler momentum in convective form with Crank–Nicolson convection (euler-cn, and the
    /// first iterate of trapezoidal).
    pub fn euler_cn(self) -> bool {
        matches!(self, TimeScheme::EulerCn | TimeScheme::Trapezoidal)
    }

    /// The second-order trapezoidal step.
    pub fn trapezoidal(self) -> bool {
        self == TimeScheme::Trapezoidal
    }
}

impl std::str::FromStr for TimeScheme {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        TimeScheme::ALL
            .into_iter()
            .find(|t| t.as_str() == s)
            .ok_or_else(|| {
                format!("unknown time scheme {s:?}: \"euler\", \"euler-cn\", \"trapezoidal\" or \"backward\"")
            })
    }
}
