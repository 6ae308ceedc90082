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

mod correct_phi;

use crate::fvm;
use crate::linalg::{self, Amg, MeshPattern, SolveStats};
use crate::mesh::{Mesh, dot, sub};
use crate::parallel;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicU64, Ordering};

/// Boundary condition of a patch.
#[derive(Debug, Clone, PartialEq)]
pub enum PatchKind {
    /// No-slip wall moving with the given velocity (per face velocities can be set for moving
    /// patches with [`Solver::set_wall_velocity`]).
    Wall { velocity: [f64; 2] },
    /// Open top: total pressure p = 0, zero-gradient velocity on outflow, air on inflow.
    Atmosphere,
}

/// Convection scheme of momentum (deferred correction on the upwind matrix).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Convection {
    Upwind,
    /// Central differences (second order).
    Linear,
    /// Upwind-biased linear extrapolation with the cell gradient (second order).
    LinearUpwind,
}

/// Material properties of the two phases (water α = 1, air α = 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Phases {
    pub rho_water: f64,
    pub mu_water: f64,
    pub rho_air: f64,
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
    pub two_phase: bool,
    pub phases: Phases,
    pub gravity: [f64; 2],
    /// Reference point of the hydrostatic part `ρ g·(x − x_ref)`.
    pub x_ref: [f64; 2],
    pub convection: Convection,
    pub n_outer: usize,
    pub n_corr: usize,
    pub momentum_predictor: bool,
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
    pub u_tol: f64,
    /// Second-order backward (BDF2) time derivative of momentum on a static mesh (Euler on
    /// the first step and while the mesh moves).
    pub bdf2: bool,
    /// Euler time derivative in convective form, ρⁿ⁺¹ (Uⁿ⁺¹ − Uⁿ)/Δt, with the convection
    /// Crank–Nicolson-centred, ½ (Uⁿ + Uⁿ⁺¹), on the mass flux of the α step (ignored while
    /// BDF2 is on). The conservative Euler form leaves a first-order term
    /// (Uⁿ⁺¹ − Uⁿ) ∇·(ρφ) = −Δt ∂U/∂t ∂ρ/∂t at the free surface whose mean over a wave period
    /// is a forward stress: a surface current spins up that lengthens the waves by ~3 % at
    /// Co 0.3 in 15 s. This form takes most of it out.
    pub euler_cn: bool,
    /// Second-order trapezoidal step (with `euler_cn`): a first iterate as above, then α
    /// again from αⁿ with the mean flux ½ (φⁿ + φⁿ⁺¹) (two Euler stages averaged, SSP-RK2,
    /// on a static mesh; one on a moving mesh), and momentum with the density
    /// ½ (ρⁿ + ρⁿ⁺¹) in its time derivative and in the buoyancy (two outer iterations).
    /// The explicit half of the Crank–Nicolson convection stays of Uⁿ on the second
    /// iteration. Coarse case-1 tank (8 m, x = 3 m, 1.5 cm below the still-water level,
    /// mean U over 14.4–16 s): a counter-current of −13.4 mm/s with one α stage and that
    /// half of the iterate, −9.5 with the second α stage, +5.9 with Uⁿ (Co 0.4: −26, −15,
    /// +6.6); with it the wavelength holds at +0.1 % (was drifting −0.1 %/s) and the height
    /// 1 m after the generation zone at +0.1 % (was creeping up to +1.4 %).
    /// The first iterate alone (α with φⁿ, buoyancy on ρⁿ⁺¹) is the neutral symplectic
    /// Euler pair of the free surface: first order, its O(Δt) error at the surface leaves a
    /// standing component in the tank (coarse case-1 tank, 8 m, 2–4 m array at 14.4–16 s:
    /// R 0.010 against 0.0016 trapezoidal); the trapezoidal α with the buoyancy on ρⁿ⁺¹
    /// damps the waves (0.81 and 0.62 of the target height 1 and 3 m after the generation
    /// zone: the trapezoidal–implicit pair loses amplitude at ~(ωΔt)²/4 per step).
    pub trapezoidal: bool,
}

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
            // tutorials). The last corrector solves to p_tol, so the waves do not see it:
            // a 12 m tank at dx 0.02 (40 800 cells), 5.6 s of case-1 waves, elevations at 26
            // gauges differ from those with 0.01 by 1.1e-9 m at most (H = 0.025 m); with
            // the extrapolated first guess the bench tank takes 7.63 pressure iterations a
            // step instead of 9.70 (20 + 200 steps)
            p_rel_tol: 0.05,
            p_final_rel_tol: 1e-6,
            u_tol: 1e-9,
            bdf2: false,
            euler_cn: false,
            trapezoidal: false,
        }
    }
}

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
}

/// Report of one time step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    pub dt: f64,
    pub pressure: SolveStats,
    pub pressure_iterations: usize,
    /// Gauss–Seidel sweeps of the momentum predictor (both components).
    pub momentum_iterations: usize,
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

/// Forces of the fluid on a patch (N per m width, global axes).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct PatchForce {
    pub pressure: [f64; 2],
    pub viscous: [f64; 2],
}

/// The flow solver on one mesh.
pub struct Solver {
    pub mesh: Mesh,
    pub settings: Settings,
    pub kinds: Vec<PatchKind>,
    /// Kind index (into `kinds`) of each boundary face.
    bkind: Vec<usize>,
    /// Wall velocity of each boundary face.
    wall_u: Vec<[f64; 2]>,
    pattern: MeshPattern,
    /// Storage of the momentum matrix, reused from step to step.
    mom_pattern: Option<MeshPattern>,
    amg: Option<Amg>,
    /// Id of the [`FaceLaplacian`] that `pattern` and `amg` hold (0: none yet).
    amg_of: u64,
    recon_inv: Vec<[f64; 3]>,
    pub state: State,
    /// Mesh flux of each face over the last step (swept volume / dt).
    mesh_phi: Vec<f64>,
    /// Closed domain (no atmosphere): pressure level fixed in cell 0.
    closed: bool,
    pub rho: Vec<f64>,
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
        for (k, p) in mesh.patches.iter().enumerate() {
            for f in p.faces() {
                bkind[f - ni] = k;
                if let Some(PatchKind::Wall { velocity }) = kinds.get(k) {
                    wall_u[f - ni] = *velocity;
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
        };
        let mut s = Solver {
            mesh_phi: vec![0.0; mesh.n_faces()],
            mesh,
            settings,
            kinds,
            bkind,
            wall_u,
            pattern,
            mom_pattern: None,
            amg: None,
            amg_of: 0,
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
        };
        s.v_old = s.mesh.volumes.clone();
        s.mean_face = s.mesh.face_mag.iter().sum::<f64>() / s.mesh.n_faces().max(1) as f64;
        s.update_properties();
        s
    }

    fn is_wall(&self, f: usize) -> bool {
        matches!(
            self.kinds[self.bkind[f - self.mesh.n_internal()]],
            PatchKind::Wall { .. }
        )
    }

    /// Sets the wall velocity of every face of patch `name`.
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

    /// Sets p_rgh to the discrete hydrostatic state of the current α (p = 0 at the
    /// atmosphere) and the fluxes to zero.
    pub fn set_hydrostatic_p_rgh(&mut self) {
        // the pressure equation with φ* = φ_g: its solution balances φ_g on every face
        let rau = vec![1.0; self.mesh.n_cells];
        let phig = self.buoyancy_flux(&rau);
        self.p_guess = None;
        let _ = self.solve_pressure(&rau, &phig);
        self.state.phi = vec![0.0; self.mesh.n_faces()];
        self.state.p_rgh_prev.clear();
    }

    /// The initial guess of a step's first pressure solve: p_rgh extrapolated linearly in
    /// time from this step's start and the one before, `pⁿ + (Δt/Δtⁿ⁻¹)(pⁿ − pⁿ⁻¹)` (None
    /// without history); `state.p_rgh_prev` is advanced to pⁿ. On the bench
    /// tank (102 600 cells, 20 + 100 steps) the first solve's initial residual falls from
    /// 1.1e-5 to 5e-7 once the waves are in, and the pressure iterations of a step from
    /// 9.80 to 8.30. In a closed box, whose pressure level the solve fixes at the guess's
    /// x[0] ([`Solver::face_laplacian`]), the guess is shifted to keep x[0] = pⁿ[0]: the
    /// level stays where it was instead of drifting on linearly.
    fn extrapolated_p_rgh(&mut self, dt: f64) -> Option<Vec<f64>> {
        let st = &mut self.state;
        let nc = st.p_rgh.len();
        if st.p_rgh_prev.len() != nc || st.dt_prev <= 0.0 || nc == 0 {
            st.p_rgh_prev = parallel::par_copy(&st.p_rgh);
            return None;
        }
        let r = dt / st.dt_prev;
        let (p, prev) = (&st.p_rgh, &mut st.p_rgh_prev);
        let shift = if self.closed {
            r * (p[0] - prev[0])
        } else {
            0.0
        };
        let guess = parallel::par_map(nc, |c| p[c] + r * (p[c] - prev[c]) - shift);
        parallel::for_each_par(prev, |c, v| *v = p[c]);
        Some(guess)
    }

    /// Total pressure p = p_rgh + ρ g·(x − x_ref) in each cell.
    pub fn pressure(&self) -> Vec<f64> {
        (0..self.mesh.n_cells)
            .map(|c| self.state.p_rgh[c] + self.rho[c] * self.gh(self.mesh.cell_centres[c]))
            .collect()
    }

    /// Boundary value of p_rgh on boundary face `f`.
    fn p_rgh_boundary(&self, f: usize) -> f64 {
        let o = self.mesh.owner[f];
        if self.is_wall(f) {
            self.state.p_rgh[o]
        } else {
            -self.rho[o] * self.gh(self.mesh.face_centres[f])
        }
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

    fn grad_u(&self, u: &[[f64; 2]]) -> [Vec<[f64; 2]>; 2] {
        let ni = self.mesh.n_internal();
        let nf = self.mesh.n_faces();
        let b: Vec<[f64; 2]> = (ni..nf).map(|f| self.u_boundary(u, f)).collect();
        fvm::grad_components(&self.mesh, u, &b)
    }

    /// Face buoyancy flux φ_g = −(g·x_f)(ρ_N − ρ_P) δ_f (V/A)_f on internal faces.
    fn buoyancy_flux(&self, rau: &[f64]) -> Vec<f64> {
        let m = &self.mesh;
        let ni = m.n_internal();
        parallel::par_map(
            m.n_faces(),
            #[inline(always)]
            |f| {
                if f < ni {
                    self.buoyancy_flux_face(rau, f)
                } else {
                    0.0
                }
            },
        )
    }

    #[inline]
    fn buoyancy_flux_face(&self, rau: &[f64], f: usize) -> f64 {
        let m = &self.mesh;
        let (o, n) = (m.owner[f], m.neighbour[f]);
        let w = m.weights[f];
        let rauf = w * rau[o] + (1.0 - w) * rau[n];
        -self.gh(m.face_centres[f]) * (self.rho[n] - self.rho[o]) * m.delta_coeff[f] * rauf
    }

    /// The matrix of `Σ_f a_f δ_f (x_N − x_P) = Σ_f φ_f` for the face coefficients
    /// `coeff` (a_f), with `boundary(f)` the value of x on the open boundary faces (zero
    /// gradient at walls); in a closed box the level is fixed at x[0]'s. Used by the
    /// pressure equation (built once per outer iteration for all its PISO correctors) and by
    /// the flux correction after mesh motion.
    fn face_laplacian(
        &self,
        coeff: &[f64],
        boundary: impl Fn(&Self, usize) -> f64 + Sync,
    ) -> FaceLaplacian {
        let m = &self.mesh;
        let ni = m.n_internal();
        let nc = m.n_cells;
        let up = parallel::par_map(
            ni,
            #[inline(always)]
            |f| -(coeff[f] * m.delta_coeff[f]),
        );
        // [diagonal, open-boundary part of the rhs] of each cell
        let bnd = |f: usize| {
            if self.is_wall(f) {
                [0.0; 2]
            } else {
                let c = coeff[f] * m.delta_coeff[f];
                [c, c * boundary(self, f)]
            }
        };
        let acc = fvm::face_sums(
            m,
            |_| [0.0; 2],
            #[inline(always)]
            |f| {
                let c = coeff[f] * m.delta_coeff[f];
                ([c, 0.0], [c, 0.0])
            },
            Some(&bnd),
            |_, a| a,
        );
        let [mut diag, bnd_rhs] = parallel::par_columns(nc, |c| acc[c]);
        if self.closed {
            // fix the level in cell 0 (consistent: the rhs sums to zero); the rhs gets the
            // other half of this diagonal times x[0] in each solve
            diag[0] *= 2.0;
        }
        static NEXT_ID: AtomicU64 = AtomicU64::new(1);
        FaceLaplacian {
            up,
            diag,
            bnd_rhs,
            id: NEXT_ID.fetch_add(1, Ordering::Relaxed),
        }
    }

    /// Solves `lap` ([`Solver::face_laplacian`]) with the fluxes `phi` for `x` (initial
    /// guess on entry) by the AMG-preconditioned CG. The matrix goes into the shared pattern
    /// and AMG hierarchy unless they hold it already.
    fn solve_face_laplacian(
        &mut self,
        lap: &FaceLaplacian,
        phi: &[f64],
        x: &mut [f64],
        rel_tol: f64,
    ) -> SolveStats {
        let m = &self.mesh;
        let nc = m.n_cells;
        // the divergence of phi, then the boundary part of the matrix's rhs
        let mut rhs = fvm::face_sums(
            m,
            |_| 0.0,
            #[inline(always)]
            |f| (-phi[f], phi[f]),
            Some(&|f: usize| -phi[f]),
            #[inline(always)]
            |c, div| div + lap.bnd_rhs[c],
        );
        if self.closed {
            rhs[0] += 0.5 * lap.diag[0] * x[0];
        }
        if self.amg_of != lap.id {
            self.pattern.fill(&lap.diag, &lap.up, &lap.up);
            match &mut self.amg {
                Some(a) => a.update(&self.pattern.csr),
                None => self.amg = Some(Amg::new(&self.pattern.csr)),
            }
            self.amg_of = lap.id;
        }
        let amg = self.amg.as_mut().expect("built above");
        linalg::pcg_amg(
            &self.pattern.csr,
            amg,
            x,
            &rhs,
            rel_tol,
            // p_tol is a velocity: the RMS continuity error per cell over a mean face area
            self.settings.p_tol * (nc as f64).sqrt() * self.mean_face,
            500,
        )
    }

    /// Solves the p_rgh equation `Σ_f (V/A)_f δ_f (p_N − p_P) = Σ_f φ*_f` and returns the
    /// conservative fluxes `φ = φ* − (V/A)_f δ_f Δp` and the face pressure-force flux
    /// `(φ_g − (V/A)_f δ_f Δp)/(V/A)_f` used to correct the cell velocity.
    fn solve_pressure(&mut self, rau: &[f64], phi_star: &[f64]) -> (Vec<f64>, SolveStats) {
        let rauf = self.face_rau(rau);
        let lap = self.face_laplacian(&rauf, Self::p_rgh_boundary);
        self.solve_pressure_faces(&rauf, &lap, None, phi_star)
    }

    /// (V/A)_f: linear interpolation on internal faces, the owner's on boundary faces.
    fn face_rau(&self, rau: &[f64]) -> Vec<f64> {
        let m = &self.mesh;
        let ni = m.n_internal();
        parallel::par_map(
            m.n_faces(),
            #[inline(always)]
            |f| {
                if f < ni {
                    let (o, n) = (m.owner[f], m.neighbour[f]);
                    let w = m.weights[f];
                    w * rau[o] + (1.0 - w) * rau[n]
                } else {
                    rau[m.owner[f]]
                }
            },
        )
    }

    /// The buoyancy part `(g·x_f) (ρ_N − ρ_P) δ_f` of the face force of each internal face.
    fn face_buoyancy(&self) -> Vec<f64> {
        let m = &self.mesh;
        parallel::par_map(
            m.n_internal(),
            #[inline(always)]
            |f| {
                let (o, n) = (m.owner[f], m.neighbour[f]);
                self.gh(m.face_centres[f]) * (self.rho[n] - self.rho[o]) * m.delta_coeff[f]
            },
        )
    }

    /// [`Solver::solve_pressure`] with the face coefficients `rauf` ([`Solver::face_rau`]),
    /// their matrix `lap` and, if known, the buoyancy parts of the face forces
    /// ([`Solver::face_buoyancy`]).
    fn solve_pressure_faces(
        &mut self,
        rauf: &[f64],
        lap: &FaceLaplacian,
        buoy: Option<&[f64]>,
        phi_star: &[f64],
    ) -> (Vec<f64>, SolveStats) {
        let ni = self.mesh.n_internal();
        let mut p = self
            .p_guess
            .take()
            .unwrap_or_else(|| parallel::par_copy(&self.state.p_rgh));
        let stats = self.solve_face_laplacian(lap, phi_star, &mut p, self.p_rel);
        let m = &self.mesh;
        self.state.p_rgh = p;
        // φ = φ* − (V/A)_f Δp δ and the face force flux −δ Δp − (g·x_f) δ (ρ_N − ρ_P)
        let pr = &self.state.p_rgh;
        let [phi, force] = parallel::par_columns(
            m.n_faces(),
            #[inline(always)]
            |f| {
                let o = m.owner[f];
                if f < ni {
                    let n = m.neighbour[f];
                    let dp = m.delta_coeff[f] * (pr[n] - pr[o]);
                    let buoy = match buoy {
                        Some(b) => b[f],
                        None => {
                            self.gh(m.face_centres[f])
                                * (self.rho[n] - self.rho[o])
                                * m.delta_coeff[f]
                        }
                    };
                    [phi_star[f] - rauf[f] * dp, -dp - buoy]
                } else if !self.is_wall(f) {
                    let dp = m.delta_coeff[f] * (self.p_rgh_boundary(f) - pr[o]);
                    [phi_star[f] - rauf[f] * dp, -dp]
                } else {
                    [phi_star[f], 0.0]
                }
            },
        );
        self.state.phi = phi;
        (force, stats)
    }

    /// Saves the complete state.
    pub fn save_state(&self) -> State {
        let mut st = self.state.clone();
        st.points.clone_from(&self.mesh.points);
        st
    }

    /// Restores a saved state (fields and mesh points).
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
        // walls carry their own motion: no flow through them relative to the mesh
        for f in self.mesh.n_internal()..self.mesh.n_faces() {
            if self.is_wall(f) {
                self.state.phi[f] = self.mesh_phi[f];
            }
        }
        let u_old = parallel::par_copy(&self.state.u);
        let alpha_old = parallel::par_copy(&self.state.alpha);
        let phi_old = parallel::par_copy(&self.state.phi);
        let rho_old = parallel::par_copy(&self.rho);
        // the α transport gets divergence-free fluxes on the moved mesh; the Rhie–Chow time
        // term keeps the old flux as it was (OpenFOAM: correctPhi acts on φ, not φ.oldTime())
        if moved && self.settings.two_phase {
            self.correct_moved_flux();
        }
        // φⁿ as the α step sees it (corrected on a moved mesh), for the trapezoidal mean
        let phi_alpha = if self.settings.trapezoidal {
            parallel::par_copy(&self.state.phi)
        } else {
            Vec::new()
        };
        // time derivative (a0 φⁿ⁺¹ + a1 φⁿ + a2 φⁿ⁻¹) / dt, variable-step BDF2 or Euler
        let history = self.settings.bdf2
            && !moved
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
            let r = self.settings.phases.rho_water;
            rho_phi = (0..self.mesh.n_faces())
                .map(|f| r * (self.state.phi[f] - self.mesh_phi[f]))
                .collect();
        }
        // density of the time derivative: ρⁿ⁺¹, or in the trapezoidal step the mean
        // ½ (ρⁿ + ρⁿ⁺¹), with which the convective form is the conservative one exactly
        // (discrete continuity of the α step). With the symplectic Euler pair the mean made
        // things worse (coarse case-1 tank: R 0.021 against 0.010 with ρⁿ⁺¹).
        let cn_alpha = self.settings.two_phase
            && self.settings.trapezoidal
            && self.settings.euler_cn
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
            converged: true,
        };
        let mut p_its = 0;
        let mut u_its = 0;
        // consumed by the first pressure solve (the momentum predictor before it uses pⁿ)
        self.p_guess = self.extrapolated_p_rgh(dt);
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
                let r = self.settings.phases.rho_water;
                rho_phi = (0..self.mesh.n_faces())
                    .map(|f| r * (self.state.phi[f] - self.mesh_phi[f]))
                    .collect();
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
                for (x, b) in xs.iter_mut().zip(&bs) {
                    let st = linalg::gauss_seidel(&eq.a.csr, x, b, 1e-4, self.settings.u_tol, 50);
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
                let st = self.piso_corrector(&eq, &cf);
                tracing::trace!(
                    step,
                    outer,
                    corr,
                    iterations = st.iterations,
                    initial = st.initial_residual,
                    final_residual = st.final_residual,
                    "pressure solve"
                );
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
        self.state.step = step;
        self.state.time = time;
        self.state.u_prev = u_old;
        self.state.alpha_prev = alpha_old;
        self.state.phi_prev = phi_old;
        self.state.dt_prev = dt;
        Ok(StepReport {
            dt,
            pressure: pstats,
            pressure_iterations: p_its,
            momentum_iterations: u_its,
            courant,
            alpha_min: amin,
            alpha_max: amax,
        })
    }

    /// Mass flux relative to the mesh of every face from the water-volume flux `alpha_phi`
    /// of the α step and the volume flux it was advected with (`state.phi`).
    fn mass_flux(&self, alpha_phi: &[f64], rho_phi: &mut [f64]) {
        let ph = self.settings.phases;
        parallel::for_each_par(
            rho_phi,
            #[inline(always)]
            |f, r| {
                *r = alpha_phi[f] * (ph.rho_water - ph.rho_air)
                    + (self.state.phi[f] - self.mesh_phi[f]) * ph.rho_air
            },
        );
    }

    /// Face pressure-plus-buoyancy force flux `(−(g·x_f)∇_f ρ − ∇_f p_rgh)|S|` on every face
    /// (zero on walls, where the flux is imposed).
    fn face_force_flux(&self) -> Vec<f64> {
        let m = &self.mesh;
        let ni = m.n_internal();
        let pr = &self.state.p_rgh;
        parallel::par_map(
            m.n_faces(),
            #[inline(always)]
            |f| {
                if f < ni {
                    let (o, n) = (m.owner[f], m.neighbour[f]);
                    -m.delta_coeff[f]
                        * ((pr[n] - pr[o])
                            + self.gh(m.face_centres[f]) * (self.rho[n] - self.rho[o]))
                } else if !self.is_wall(f) {
                    let o = m.owner[f];
                    -m.delta_coeff[f] * (self.p_rgh_boundary(f) - pr[o])
                } else {
                    0.0
                }
            },
        )
    }

    fn momentum_matrix(
        &self,
        mut pat: MeshPattern,
        dt: f64,
        ddt: &TimeTerms,
        u_old: &[[f64; 2]],
        rho_old: &[f64],
        rho_phi: &[f64],
    ) -> MomentumEq {
        let m = &self.mesh;
        let ni = m.n_internal();
        // the time derivative's part of each cell's row, where the face sums start
        let ddt_part = {
            #[inline(always)]
            |c: usize| {
                let mut acc = MomAcc::default();
                let v = m.volumes[c];
                let rho_t = ddt.rho.as_deref().unwrap_or(&self.rho);
                // ALE: ρ V_new U_new − ρ_old V_old U_old (old volume from the swept fluxes)
                let [a0, a1, a2] = ddt.coef;
                acc.diag = a0 * rho_t[c] * v / dt;
                let v_old = self.v_old[c];
                for d in 0..2 {
                    acc.b[d][0] = if let Some((u_prev, _)) = &ddt.prev {
                        // BDF2 in convective form, ρⁿ⁺¹ (a0 Uⁿ⁺¹ + a1 Uⁿ + a2 Uⁿ⁻¹) / dt: the
                        // conservative form with the explicit (Euler) α transport is not
                        // mass-consistent at the interface and amplifies waves
                        -(rho_t[c] * v * (a1 * u_old[c][d] + a2 * u_prev[c][d]) / dt)
                    } else if self.settings.euler_cn {
                        -(a1 * rho_t[c] * v * u_old[c][d] / dt)
                    } else {
                        -(a1 * rho_old[c] * v_old * u_old[c][d] / dt)
                    };
                }
                acc
            }
        };
        let convective = ddt.prev.is_some() || self.settings.euler_cn;
        // implicit share of the convection: ½ with Crank–Nicolson, else all
        let theta = if ddt.prev.is_none() && self.settings.euler_cn {
            0.5
        } else {
            1.0
        };
        let u = &self.state.u;
        let gu = self.grad_u(u);
        // the explicit half of Crank–Nicolson convection is of Uⁿ; the current iterate is
        // Uⁿ on the first outer iteration, not on the trapezoidal step's second
        let gu_old = (theta < 1.0 && u_old != u.as_slice()).then(|| self.grad_u(u_old));
        let ue = if gu_old.is_some() { u_old } else { u };
        let conv = self.settings.convection;
        /// θ F, μ_f and μ_f δ_f of internal face f.
        #[inline(always)]
        fn face_coeffs(m: &Mesh, mu: &[f64], rho_phi: &[f64], theta: f64, f: usize) -> [f64; 3] {
            let (o, n) = (m.owner[f], m.neighbour[f]);
            let w = m.weights[f];
            let fl = theta * rho_phi[f];
            let muf = w * mu[o] + (1.0 - w) * mu[n];
            [fl, muf, muf * m.delta_coeff[f]]
        }
        let coeffs = |f: usize| face_coeffs(m, &self.mu, rho_phi, theta, f);
        let [up, lo] = parallel::par_columns(
            ni,
            #[inline(always)]
            |f| {
                let [fl, _, dcoef] = coeffs(f);
                [fl.min(0.0) - dcoef, -fl.max(0.0) - dcoef]
            },
        );
        let wall_or_outflow = |f: usize| {
            let o = m.owner[f];
            let mut a = MomAcc::default();
            if self.is_wall(f) {
                let dcoef = self.mu[o] * m.delta_coeff[f];
                a.diag = dcoef;
                let uw = self.wall_u[f - ni];
                for d in 0..2 {
                    a.b[d][0] = dcoef * uw[d];
                }
            } else if !convective {
                let fl = rho_phi[f];
                if fl >= 0.0 {
                    a.diag = fl;
                } else {
                    for d in 0..2 {
                        a.b[d][0] = -(fl * u[o][d]);
                    }
                }
            }
            a
        };
        let mut acc = fvm::face_sums(
            m,
            ddt_part,
            #[inline(always)]
            |f| {
                let (o, n) = (m.owner[f], m.neighbour[f]);
                let w = m.weights[f];
                let fl_all = rho_phi[f];
                let [fl, muf, dcoef] = coeffs(f);
                let mut ao = MomAcc {
                    diag: fl.max(0.0) + dcoef,
                    ..Default::default()
                };
                let mut an = MomAcc {
                    diag: (-fl).max(0.0) + dcoef,
                    ..Default::default()
                };
                let xf = m.face_centres[f];
                // the cell upwind of the face for this face's flux
                let up_cell = if fl >= 0.0 { o } else { n };
                for d in 0..2 {
                    let uud = u[up_cell][d];
                    let ho = |u: &[[f64; 2]], gu: &[Vec<[f64; 2]>; 2]| match conv {
                        Convection::Upwind => u[up_cell][d],
                        Convection::Linear => w * u[o][d] + (1.0 - w) * u[n][d],
                        Convection::LinearUpwind => {
                            u[up_cell][d] + dot(gu[d][up_cell], sub(xf, m.cell_centres[up_cell]))
                        }
                    };
                    let uho = ho(u, &gu);
                    // implicit θ F u_upwind(new); explicit θ F (u_HO − u_upwind) (iterate)
                    // + (1 − θ) F u_HO (of Uⁿ)
                    let uho_e = gu_old.as_ref().map_or(uho, |g| ho(u_old, g));
                    let corr = fl * (uho - uud) + (fl_all - fl) * uho_e;
                    // transpose part ∇·(μ ∇Uᵀ), explicit
                    let s = m.face_areas[f];
                    let gt = [
                        w * gu[0][o][d] + (1.0 - w) * gu[0][n][d],
                        w * gu[1][o][d] + (1.0 - w) * gu[1][n][d],
                    ];
                    let t = muf * (gt[0] * s[0] + gt[1] * s[1]);
                    ao.b[d] = [-corr, t];
                    an.b[d] = [corr, -t];
                }
                (ao, an)
            },
            Some(&wall_or_outflow),
            |_, a| a,
        );
        if convective {
            // convective form ρ DU/Dt: subtract U_P Σ_f F_f (zero-gradient atmosphere faces
            // then contribute nothing)
            fvm::scatter_faces(
                m,
                &mut acc,
                #[inline(always)]
                |f| {
                    let (o, n) = (m.owner[f], m.neighbour[f]);
                    let mut ao = MomAcc {
                        diag: -(theta * rho_phi[f]),
                        ..Default::default()
                    };
                    let mut an = MomAcc {
                        diag: theta * rho_phi[f],
                        ..Default::default()
                    };
                    if theta < 1.0 {
                        for d in 0..2 {
                            ao.b[d][0] = (1.0 - theta) * rho_phi[f] * ue[o][d];
                            an.b[d][0] = -((1.0 - theta) * rho_phi[f] * ue[n][d]);
                        }
                    }
                    (ao, an)
                },
                None,
            );
        }
        let [diag, b0, b1] = parallel::par_columns(m.n_cells, |c| {
            let a = &acc[c];
            [a.diag, a.b[0][0], a.b[1][0]]
        });
        let b = [b0, b1];
        pat.fill(&diag, &up, &lo);
        MomentumEq {
            a: pat,
            diag,
            up,
            lo,
            b,
        }
    }

    /// Moves the mesh points to `new_points` for the coming step of length `dt`. The mesh
    /// flux of each face is its swept area over dt, the signed area of the quadrilateral
    /// (a₀, a₁, b₁, b₀), so that `V_new − V_old = Σ_f swept_f` holds to round-off (space
    /// conservation law).
    pub fn move_points(&mut self, new_points: Vec<[f64; 2]>, dt: f64) {
        let m = &self.mesh;
        let mut mphi = vec![0.0; m.n_faces()];
        for f in 0..m.n_faces() {
            let [a, b] = m.faces[f];
            let q = [m.points[a], new_points[a], new_points[b], m.points[b]];
            let mut area = 0.0;
            for k in 0..4 {
                let (p, r) = (q[k], q[(k + 1) % 4]);
                area += p[0] * r[1] - r[0] * p[1];
            }
            mphi[f] = 0.5 * area / dt;
        }
        self.v_old = self.mesh.volumes.clone();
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

    /// The face terms of the PISO correctors that stay the same within an outer iteration:
    /// they depend on the momentum matrix's diagonal, ρ and the old levels only.
    fn corrector_faces(
        &self,
        dt: f64,
        ddt: &TimeTerms,
        eq: &MomentumEq,
        u_old: &[[f64; 2]],
        phi_old: &[f64],
    ) -> CorrectorFaces {
        let m = &self.mesh;
        let ni = m.n_internal();
        let nc = m.n_cells;
        let rau = parallel::par_map(
            nc,
            #[inline(always)]
            |c| m.volumes[c] / eq.diag[c],
        );
        let [_, a1, a2] = ddt.coef;
        let prev = match &ddt.prev {
            Some((u_prev, _)) if self.state.phi_prev.len() == m.n_faces() => {
                Some((u_prev, &self.state.phi_prev))
            }
            _ => None,
        };
        // [Rhie–Chow time-derivative term, buoyancy flux φ_g] of each internal face
        let [ddt_corr, phig] = parallel::par_columns(
            ni,
            #[inline(always)]
            |f| {
                let s = m.face_areas[f];
                let (o, n) = (m.owner[f], m.neighbour[f]);
                let w = m.weights[f];
                let uof = [
                    w * u_old[o][0] + (1.0 - w) * u_old[n][0],
                    w * u_old[o][1] + (1.0 - w) * u_old[n][1],
                ];
                let diff = phi_old[f] - dot(uof, s);
                let coupling = 1.0 - (diff.abs() / (phi_old[f].abs() + 1e-300)).min(1.0);
                let rho_t = ddt.rho.as_deref().unwrap_or(&self.rho);
                let rhorauf = w * rho_t[o] * rau[o] + (1.0 - w) * rho_t[n] * rau[n];
                let mut corr = -a1 * diff;
                if let Some((u_prev, phi_prev)) = prev {
                    let upf = [
                        w * u_prev[o][0] + (1.0 - w) * u_prev[n][0],
                        w * u_prev[o][1] + (1.0 - w) * u_prev[n][1],
                    ];
                    corr -= a2 * (phi_prev[f] - dot(upf, s));
                }
                [
                    coupling * rhorauf / dt * corr,
                    self.buoyancy_flux_face(&rau, f),
                ]
            },
        );
        let rauf = self.face_rau(&rau);
        CorrectorFaces {
            lap: self.face_laplacian(&rauf, Self::p_rgh_boundary),
            rauf,
            rau,
            ddt_corr,
            phig,
            buoy: self.face_buoyancy(),
        }
    }

    /// One pressure correction. The Rhie–Chow time term uses the old levels with the
    /// weights of the time derivative: `−(a₁ (φⁿ − Uⁿ_f·S) + a₂ (φⁿ⁻¹ − Uⁿ⁻¹_f·S)) (ρ V/A)_f / dt`
    /// (OpenFOAM's ddtCorr of the backward scheme; Euler: a₁ = −1, a₂ = 0), in `cf`
    /// ([`Solver::corrector_faces`]).
    fn piso_corrector(&mut self, eq: &MomentumEq, cf: &CorrectorFaces) -> SolveStats {
        let m = &self.mesh;
        let ni = m.n_internal();
        let u = &self.state.u;
        // H/A per cell
        let hbya = fvm::face_sums(
            m,
            |c| [eq.b[0][c], eq.b[1][c]],
            #[inline(always)]
            |f| {
                let (o, n) = (m.owner[f], m.neighbour[f]);
                (
                    [-(eq.up[f] * u[n][0]), -(eq.up[f] * u[n][1])],
                    [-(eq.lo[f] * u[o][0]), -(eq.lo[f] * u[o][1])],
                )
            },
            None,
            #[inline(always)]
            |c, h| [h[0] / eq.diag[c], h[1] / eq.diag[c]],
        );
        let phi_star = parallel::par_map(
            m.n_faces(),
            #[inline(always)]
            |f| {
                let s = m.face_areas[f];
                if f >= ni {
                    return if self.is_wall(f) {
                        // wall: the flux of the wall's own motion
                        self.mesh_phi[f]
                    } else {
                        dot(hbya[m.owner[f]], s)
                    };
                }
                let (o, n) = (m.owner[f], m.neighbour[f]);
                let w = m.weights[f];
                let hf = [
                    w * hbya[o][0] + (1.0 - w) * hbya[n][0],
                    w * hbya[o][1] + (1.0 - w) * hbya[n][1],
                ];
                let v = dot(hf, s) + cf.ddt_corr[f];
                v + cf.phig[f]
            },
        );
        let (force, stats) =
            self.solve_pressure_faces(&cf.rauf, &cf.lap, Some(&cf.buoy), &phi_star);
        let (rau, inv) = (&cf.rau, &self.recon_inv);
        self.state.u = fvm::reconstruct_then(
            &self.mesh,
            &force,
            #[inline(always)]
            |c, sum| {
                let g = fvm::apply_inverse(inv[c], sum);
                [hbya[c][0] + rau[c] * g[0], hbya[c][1] + rau[c] * g[1]]
            },
        );
        stats
    }

    /// Explicit bounded VOF step (sub-cycled); returns the time-averaged α flux per face.
    fn advect_alpha(&mut self, dt: f64) -> Vec<f64> {
        let nsub = self.settings.alpha_subcycles.max(1);
        let h = dt / nsub as f64;
        let nf = self.mesh.n_faces();
        let nc = self.mesh.n_cells;
        let mut total = parallel::filled(nf, 0.0);
        for k in 0..nsub {
            // volumes change linearly over the step (constant mesh flux)
            let vol = |c: usize, j: usize| {
                let r = j as f64 / nsub as f64;
                (1.0 - r) * self.v_old[c] + r * self.mesh.volumes[c]
            };
            let v0 = parallel::par_map(
                nc,
                #[inline(always)]
                |c| vol(c, k),
            );
            let v1 = parallel::par_map(
                nc,
                #[inline(always)]
                |c| vol(c, k + 1),
            );
            let fl = self.alpha_flux_limited(h, &v0, &v1);
            let m = &self.mesh;
            let alpha = &self.state.alpha;
            self.state.alpha = fvm::face_sums(
                m,
                |_| 0.0,
                #[inline(always)]
                |f| (fl[f], -fl[f]),
                Some(&|f: usize| fl[f]),
                #[inline(always)]
                |c, div| (alpha[c] * v0[c] - h * div) / v1[c],
            );
            parallel::for_each_par(
                &mut total,
                #[inline(always)]
                |f, t| *t += fl[f] / nsub as f64,
            );
        }
        total
    }

    /// Limited α flux (flux-corrected transport): `F = F_upwind + λ (F_HO − F_upwind)` with
    /// Zalesak's λ keeping each cell within the extrema of its neighbourhood and [0, 1].
    fn alpha_flux_limited(&self, h: f64, v0: &[f64], v1: &[f64]) -> Vec<f64> {
        let m = &self.mesh;
        let ni = m.n_internal();
        let nf = m.n_faces();
        let nc = m.n_cells;
        let a = &self.state.alpha;
        let phi = parallel::par_map(
            nf,
            #[inline(always)]
            |f| self.state.phi[f] - self.mesh_phi[f],
        );
        // boundary α: inflow air at the atmosphere, zero gradient otherwise
        let ab: Vec<f64> = (ni..nf)
            .map(|f| {
                if !self.is_wall(f) && phi[f] < 0.0 {
                    0.0
                } else {
                    a[m.owner[f]]
                }
            })
            .collect();
        let ga = fvm::grad(m, a, &ab);
        // [low-order flux, antidiffusive flux] of each face
        let la = parallel::par_map(
            nf,
            #[inline(always)]
            |f| {
                if f >= ni {
                    return [phi[f] * ab[f - ni], 0.0];
                }
                let (o, n) = (m.owner[f], m.neighbour[f]);
                let fl = phi[f];
                let (c, d) = if fl >= 0.0 { (o, n) } else { (n, o) };
                let au = a[c];
                let low = fl * au;
                // van Leer TVD face value
                let dx = sub(m.cell_centres[d], m.cell_centres[c]);
                let delta = a[d] - au;
                let r = if delta.abs() > 1e-12 {
                    2.0 * dot(ga[c], dx) / delta - 1.0
                } else {
                    0.0
                };
                let lim = (r + r.abs()) / (1.0 + r.abs());
                let wc = if c == o {
                    m.weights[f]
                } else {
                    1.0 - m.weights[f]
                };
                let ahigh = au + lim * (1.0 - wc) * delta;
                // interface compression: φ_r = c_α |φ| n̂·S/|S|
                let gf = [
                    m.weights[f] * ga[o][0] + (1.0 - m.weights[f]) * ga[n][0],
                    m.weights[f] * ga[o][1] + (1.0 - m.weights[f]) * ga[n][1],
                ];
                // (not hypot: no overflow to guard against here, and glibc's took 2 % of
                // a step)
                let gm = (gf[0] * gf[0] + gf[1] * gf[1]).sqrt();
                let mut comp = 0.0;
                if gm > 1e-8 / m.face_mag[f] {
                    let nhat = dot(gf, m.face_areas[f]) / (gm * m.face_mag[f]);
                    let phir = self.settings.c_alpha * fl.abs() * nhat;
                    let (ap, am) = if phir >= 0.0 {
                        (a[o], 1.0 - a[n])
                    } else {
                        (a[n], 1.0 - a[o])
                    };
                    comp = phir * ap.clamp(0.0, 1.0) * am.clamp(0.0, 1.0);
                }
                [low, fl * ahigh + comp - low]
            },
        );
        // Zalesak limiter: the extrema of each cell's neighbourhood, and [Σ low-order
        // outflux, Σ antidiffusive influx, Σ antidiffusive outflux]
        let acc = fvm::face_sums(
            m,
            |c| (MaxMin([a[c], a[c]]), [0.0; 3]),
            #[inline(always)]
            |f| {
                let (o, n) = (m.owner[f], m.neighbour[f]);
                let [low, anti] = la[f];
                // anti > 0 takes α out of o into n
                let (so, sn) = if anti > 0.0 {
                    ([low, 0.0, anti], [-low, anti, 0.0])
                } else {
                    ([low, -anti, 0.0], [-low, 0.0, -anti])
                };
                ((MaxMin([a[n], a[n]]), so), (MaxMin([a[o], a[o]]), sn))
            },
            Some(&|f: usize| (MaxMin::NONE, [la[f][0], 0.0, 0.0])),
            |_, v| v,
        );
        // [R+, R−] of each cell
        let rpm = parallel::par_map(
            nc,
            #[inline(always)]
            |c| {
                let (MaxMin([amax, amin]), [div_low, pp, pm]) = acc[c];
                let v = v1[c];
                let alow = (a[c] * v0[c] - h * div_low) / v;
                let qp = (amax.min(1.0) - alow).max(0.0) * v / h;
                let qm = (alow - amin.max(0.0)).max(0.0) * v / h;
                let rp = if pp > 0.0 { (qp / pp).min(1.0) } else { 0.0 };
                let rm = if pm > 0.0 { (qm / pm).min(1.0) } else { 0.0 };
                [rp, rm]
            },
        );
        parallel::par_map(
            nf,
            #[inline(always)]
            |f| {
                let [low, anti] = la[f];
                if f < ni {
                    let (o, n) = (m.owner[f], m.neighbour[f]);
                    let lam = if anti > 0.0 {
                        rpm[o][1].min(rpm[n][0])
                    } else {
                        rpm[o][0].min(rpm[n][1])
                    };
                    low + lam * anti
                } else {
                    low
                }
            },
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
        let ni = m.n_internal();
        p.faces()
            .map(|f| {
                let o = m.owner[f];
                let s = m.face_areas[f];
                let pb = self.p_rgh_boundary(f) + self.rho[o] * self.gh(m.face_centres[f]);
                let ub = self.u_boundary(&self.state.u, f);
                let uo = self.state.u[o];
                let dc = self.mu[o] * m.delta_coeff[f];
                let _ = ni;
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

/// Time-derivative coefficients and the state one step back.
struct TimeTerms {
    coef: [f64; 3],
    prev: Option<(Vec<[f64; 2]>, Vec<f64>)>,
    /// Density of the time derivative, per cell, where it is not ρⁿ⁺¹ (trapezoidal step).
    rho: Option<Vec<f64>>,
}

/// The largest and smallest value of a cell's neighbourhood while a face loop collects them.
#[derive(Debug, Clone, Copy)]
struct MaxMin([f64; 2]);

impl MaxMin {
    /// Of no value: leaves the extrema as they are.
    const NONE: MaxMin = MaxMin([f64::NEG_INFINITY, f64::INFINITY]);
}

impl fvm::Acc for MaxMin {
    #[inline(always)]
    fn add(&mut self, o: MaxMin) {
        self.0 = [self.0[0].max(o.0[0]), self.0[1].min(o.0[1])];
    }
}

/// Momentum matrix diagonal and right-hand side of a cell while the face loops add to it:
/// `b[d][0]` is the sum; a face's contribution adds its `b[d][0]`, then its `b[d][1]`.
#[derive(Debug, Clone, Copy, Default)]
struct MomAcc {
    diag: f64,
    b: [[f64; 2]; 2],
}

impl fvm::Acc for MomAcc {
    #[inline(always)]
    fn add(&mut self, o: MomAcc) {
        self.diag += o.diag;
        for d in 0..2 {
            self.b[d][0] = self.b[d][0] + o.b[d][0] + o.b[d][1];
        }
    }
}

/// See [`Solver::corrector_faces`].
struct CorrectorFaces {
    /// V/A of each cell and face.
    rau: Vec<f64>,
    rauf: Vec<f64>,
    /// Rhie–Chow time-derivative flux of each internal face.
    ddt_corr: Vec<f64>,
    /// Buoyancy flux φ_g of each internal face.
    phig: Vec<f64>,
    /// Buoyancy part of the face force of each internal face ([`Solver::face_buoyancy`]).
    buoy: Vec<f64>,
    /// The pressure equation's matrix (of `rauf`).
    lap: FaceLaplacian,
}

/// A matrix of [`Solver::face_laplacian`].
struct FaceLaplacian {
    /// −a_f δ_f of each internal face.
    up: Vec<f64>,
    diag: Vec<f64>,
    /// The open boundaries' part of the rhs of each cell.
    bnd_rhs: Vec<f64>,
    /// Tells the matrices apart (whether the AMG hierarchy holds this one).
    id: u64,
}

struct MomentumEq {
    a: MeshPattern,
    diag: Vec<f64>,
    up: Vec<f64>,
    lo: Vec<f64>,
    b: [Vec<f64>; 2],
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
}
