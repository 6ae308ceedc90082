//! The solid participant: assembly, Newton–Raphson, time integration, and the interface API
//! the coupler calls.
//!
//! # Protocol
//! ```text
//! let mut s = Solid::new(cfg)?;             // mesh, pattern, mass, a_0 from the loads at t = 0
//! let geometry = s.interface();             // nodes and segments of the interface patches
//! loop over time windows {
//!     let start = s.save_state();           // checkpoint
//!     loop over coupling iterations {
//!         s.restore_state(&start);
//!         s.set_interface_nodal_forces(&f)?;
//!         s.solve_step(dt)?;                // from the start-of-step state, not committed
//!         let (d, v) = (s.interface_displacement(), s.interface_velocity());
//!     }
//!     s.advance();                          // commit: time += dt
//! }
//! ```
//!
//! # Time integration
//! Chung–Hulbert generalized-α: M a_{n+1−α_m} + f_int(u_{n+1−α_f}) = f_ext(t_{n+1−α_f}), with
//! x_{n+1−α} = (1−α) x_{n+1} + α x_n and the Newmark updates
//! u_{n+1} = u_n + Δt v_n + Δt² ((½ − β) a_n + β a_{n+1}),
//! v_{n+1} = v_n + Δt ((1 − γ) a_n + γ a_{n+1}).
//! Newmark average acceleration is α_m = α_f = 0, γ = ½, β = ¼ (no numerical damping; for a
//! linear system it conserves energy exactly). Generalized-α takes
//! α_m = (2ρ∞ − 1)/(ρ∞ + 1), α_f = ρ∞/(ρ∞ + 1), γ = ½ − α_m + α_f, β = ¼ (1 − α_m + α_f)².
//!
//! Newton solves for u_{n+1} with the consistent Jacobian
//! J = (1 − α_m)/(β Δt²) M + (1 − α_f) K_T(u_{n+1−α_f}).

use crate::config::{Integrator, SolidConfig, Tangent};
use crate::element::{
    self, ElementGeometry, GeometryBatch, LANES, Lanes, Material, UPPER, UPPER_PQ,
};
use crate::expr::Expr;
use crate::mesh::Mesh;
use crate::sparse::{EnvelopeSystem, FactorError, LinearSolver, Pattern};
use ipc_schema::InterfaceGeometry;
use serde::{Deserialize, Serialize};

/// A failure of the solid solve.
#[derive(Debug, Clone, thiserror::Error)]
pub enum SolidError {
    /// Newton did not converge (or produced a NaN) in the step that would end at `time`.
    #[error(
        "Newton failed at step {step}, time {time:.6e} s: {reason} after {iterations} \
         iterations, residual {residual:.3e} (tolerance {target:.3e})"
    )]
    Newton {
        /// Number of the failed step (committed steps + 1).
        step: usize,
        /// Time at the end of the failed step (s); for a static load step, its load factor λ.
        time: f64,
        /// Newton iterations (linear solves) done before stopping.
        iterations: usize,
        /// 2-norm of the last residual (N per m width).
        residual: f64,
        /// The absolute residual it had to reach: `newton_tolerance` times the step's force
        /// scale, |M a| + |f_int| + |f_ext| (static: |f_int| + |f_ext|), N per m width.
        target: f64,
        /// Why it stopped: a residual that is not a number, or no convergence (beyond
        /// `solid.max_failed_steps` in a time step).
        reason: String,
    },
    /// The tangent could not be factorized (e.g. an unconstrained static problem).
    #[error("step {step}, time {time:.6e} s: {message}")]
    Linear {
        /// Number of the failed step (committed steps + 1).
        step: usize,
        /// Time at the end of the failed step (s); for a static load step, its load factor λ.
        time: f64,
        /// The linear solver's error message.
        message: String,
    },
    /// Wrong number of values passed through the interface API.
    #[error("{what}: expected {expected} values, got {got}")]
    Size {
        /// Which values were passed (e.g. `"interface nodal forces"`).
        what: &'static str,
        /// Number of values expected.
        expected: usize,
        /// Number of values passed.
        got: usize,
    },
}

/// The complete state at the start or end of a step: enough to restart exactly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Time (s); after a static load step, the load factor λ.
    pub time: f64,
    /// Number of committed steps (time steps or static load steps).
    pub step: usize,
    /// Nodal displacement (m), 2 per node: x, y in global axes.
    pub u: Vec<f64>,
    /// Nodal velocity (m/s), as `u`: the Newmark velocity (zero after a static step).
    pub v: Vec<f64>,
    /// Nodal acceleration (m/s²), as `u` (zero after a static step).
    pub a: Vec<f64>,
    /// External nodal force at `time` (N per m width, as `u`; needed by generalized-α and
    /// the work integral).
    pub f_ext: Vec<f64>,
    /// Work of the external forces since t = 0, trapezoidal in time (J per m width).
    pub external_work: f64,
}

/// What one step did.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    /// Linear solves done.
    pub iterations: usize,
    /// Residual 2-norm before each solve (and after the last, when that was the test passed)
    /// (N per m width).
    pub residuals: Vec<f64>,
    /// 2-norm of each Newton update (m).
    pub increments: Vec<f64>,
    /// Solves of the step that stopped short of their tolerance: 0, or 1 when Newton stopped
    /// at `newton_max_iterations` and the step kept its last iterate (`max_failed_steps` > 0).
    pub failed_solves: usize,
    /// The worst of them (the largest residual over its tolerance).
    pub worst_failed: Option<FailedSolve>,
    /// Successive steps up to this one with failed solves (0: this one had none).
    pub failed_steps_in_row: usize,
}

impl StepReport {
    /// The report of a step whose solves all reached their tolerance.
    pub(crate) fn converged(
        iterations: usize,
        residuals: Vec<f64>,
        increments: Vec<f64>,
    ) -> StepReport {
        StepReport {
            iterations,
            residuals,
            increments,
            failed_solves: 0,
            worst_failed: None,
            failed_steps_in_row: 0,
        }
    }
}

/// A solve of a step that stopped short of its tolerance (at its iteration limit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FailedSolve {
    /// Which solve: `"newton"`.
    pub solver: &'static str,
    /// Iterations (linear solves) done when it stopped.
    pub iterations: usize,
    /// The residual 2-norm reached (N per m width; the beam's mixes forces and moments).
    pub residual: f64,
    /// The absolute residual asked for (same units as `residual`).
    pub tolerance: f64,
}

impl std::fmt::Display for FailedSolve {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(
            f,
            "{} stopped after {} iterations at residual {:.3e} (tolerance {:.3e})",
            self.solver, self.iterations, self.residual, self.tolerance
        )
    }
}

/// The successive steps with failed solves, kept by step number so that a re-solve of a
/// step (a coupling iteration) counts once: the count ending at the last step recorded and
/// the one ending at the step before it.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct FailedSteps {
    step: usize,
    in_row: usize,
    before: usize,
}

impl FailedSteps {
    /// Records the outcome of step `step` (a step after a restore to an earlier state starts
    /// a new count); returns the successive steps with failures ending at it.
    pub(crate) fn record(&mut self, step: usize, failed: bool) -> usize {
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

/// Why Newton stopped at its iteration limit is an error: the reason of
/// [`SolidError::Newton`] (`field` the setting of the limit).
pub(crate) fn too_many_failed_steps(in_row: usize, limit: usize, field: &str) -> String {
    if limit == 0 {
        "no convergence".into()
    } else {
        format!("no convergence in {in_row} successive steps (more than {field} = {limit})")
    }
}

/// Kinetic energy ½ vᵀMv, strain energy ∫W dV, external work (J per m width).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Energies {
    /// Kinetic energy ½ vᵀ M v with the consistent mass (J per m width).
    pub kinetic: f64,
    /// Stored strain energy (J per m width): ∫ W dV for the continuum, the section energy
    /// for the beam.
    pub strain: f64,
    /// Work of the external forces since t = 0, trapezoidal in time (J per m width).
    pub external_work: f64,
}

impl Energies {
    /// Kinetic + strain − external work: constant for a conservative integrator.
    pub fn total(&self) -> f64 {
        self.kinetic + self.strain - self.external_work
    }
}

/// The equation Newton solves ([`Solid::newton`]).
enum Equation<'a> {
    /// A time step of generalized-α / Newmark from (u0, v0, a0) over `dt`: M a_{n+1−α_m} +
    /// f_int(u_{n+1−α_f}) = `f_alpha`.
    Dynamic {
        u0: &'a [f64],
        v0: &'a [f64],
        a0: &'a [f64],
        f_alpha: &'a [f64],
        dt: f64,
        coeff: Coefficients,
    },
    /// A static load step: f_int(u) = `f_ext`.
    Static { f_ext: &'a [f64] },
}

impl Equation<'_> {
    /// The end-of-step acceleration of the Newmark update for the displacement `u1` (a
    /// dynamic step; zero for a static one).
    fn acceleration(&self, u1: &[f64], out: &mut [f64]) {
        match *self {
            Equation::Dynamic {
                u0,
                v0,
                a0,
                dt,
                coeff,
                ..
            } => {
                let beta = coeff.beta;
                for d in 0..out.len() {
                    out[d] = (u1[d] - u0[d] - dt * v0[d]) / (beta * dt * dt)
                        - (0.5 - beta) / beta * a0[d];
                }
            }
            Equation::Static { .. } => out.iter_mut().for_each(|a| *a = 0.0),
        }
    }

    /// The mass matrix's coefficient in the Jacobian, (1 − α_m)/(β Δt²) (0 when static).
    fn mass_coefficient(&self) -> f64 {
        match *self {
            Equation::Dynamic { dt, coeff, .. } => (1.0 - coeff.alpha_m) / (coeff.beta * dt * dt),
            Equation::Static { .. } => 0.0,
        }
    }
}

/// What [`Solid::newton`] did.
struct NewtonOutcome {
    /// Linear solves done.
    iterations: usize,
    /// Residual 2-norm before each solve (and after the last).
    residuals: Vec<f64>,
    /// 2-norm of each update.
    increments: Vec<f64>,
    /// The solve stopped at its limit short of its tolerance (a dynamic step).
    failed: Option<FailedSolve>,
    /// Successive steps with failed solves, when this one failed.
    in_row: usize,
}

/// Generalized-α / Newmark coefficients (see the module documentation); shared with the beam
/// solver ([`crate::beam`]), so both solids integrate in time the same way.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Coefficients {
    pub(crate) alpha_m: f64,
    pub(crate) alpha_f: f64,
    pub(crate) beta: f64,
    pub(crate) gamma: f64,
}

impl Coefficients {
    fn new(cfg: &SolidConfig) -> Self {
        Self::of(cfg.integrator, cfg.rho_infinity)
    }

    /// The coefficients of `integrator` (`rho_infinity` is used by generalized-α only).
    pub(crate) fn of(integrator: Integrator, rho_infinity: f64) -> Self {
        match integrator {
            Integrator::Newmark => Coefficients {
                alpha_m: 0.0,
                alpha_f: 0.0,
                beta: 0.25,
                gamma: 0.5,
            },
            Integrator::GeneralizedAlpha => {
                let r = rho_infinity;
                let alpha_m = (2.0 * r - 1.0) / (r + 1.0);
                let alpha_f = r / (r + 1.0);
                Coefficients {
                    alpha_m,
                    alpha_f,
                    gamma: 0.5 - alpha_m + alpha_f,
                    beta: 0.25 * (1.0 - alpha_m + alpha_f).powi(2),
                }
            }
        }
    }
}

/// Gauss data of a loaded patch: per Gauss point, the three edge nodes, their weights
/// N_k · w · |J|, and the point's reference position.
struct EdgeQuadrature {
    nodes: [usize; 3],
    weights: [f64; 3],
    position: [f64; 2],
}

struct TractionLoad {
    x: Expr,
    y: Expr,
    points: Vec<EdgeQuadrature>,
}

/// A probe: the element holding it and the shape-function values there.
#[derive(Debug, Clone)]
pub struct ProbePoint {
    /// Probe name, the column prefix in `points.csv`.
    pub name: String,
    /// Reference position as configured (m).
    pub position: [f64; 2],
    element: usize,
    shape: [f64; 9],
}

/// Consecutive elements, one per SIMD lane of the element kernel ([`element::internal_batch`]).
struct ElementBatch {
    elements: std::ops::Range<usize>,
    /// Index of the batch's geometry and mass in `Solid::batch_data`.
    data: usize,
}

/// Geometry and mass of the elements of a batch, lane by lane.
struct BatchData {
    geometry: GeometryBatch,
    /// ρ ∫ N_a N_b dV per lane.
    mass: [[Lanes; 9]; 9],
}

impl BatchData {
    /// The bit patterns of all values (equal keys: interchangeable data).
    fn key(&self) -> Vec<u64> {
        let g = &self.geometry;
        g.grad
            .iter()
            .flatten()
            .flatten()
            .chain(g.weight.iter())
            .chain(self.mass.iter().flatten())
            .flatten()
            .map(|v| v.to_bits())
            .collect()
    }
}

/// The solid solver (see the module documentation for the call order).
pub struct Solid {
    cfg: SolidConfig,
    mesh: Mesh,
    material: Material,
    batches: Vec<ElementBatch>,
    /// The distinct batch data: on a uniform mesh all full batches share one, which then
    /// stays in the first-level cache through the assembly.
    batch_data: Vec<BatchData>,
    pattern: Pattern,
    mass: Vec<f64>,
    /// The Newton matrix on the pattern, when it is not in `envelope`.
    jacobian: Vec<f64>,
    linear: LinearSolver,
    /// The Newton matrix of a narrow-banded mesh, assembled and factorized in place.
    envelope: Option<EnvelopeSystem>,
    /// Its Cholesky failed once (not positive definite): `jacobian` and LU from then on.
    envelope_failed: bool,
    /// The right-hand side kept while the envelope solver works on it in place (for the
    /// general solver, should the envelope Cholesky fail).
    rhs_copy: Vec<f64>,
    held: Vec<bool>,
    held_entries: Vec<usize>,
    body_force: Vec<f64>,
    tractions: Vec<TractionLoad>,
    interface_nodes: Vec<usize>,
    interface_geometry: InterfaceGeometry,
    interface_forces: Vec<f64>,
    probes: Vec<ProbePoint>,
    coeff: Coefficients,
    state: State,
    trial: Option<State>,
    failed_steps: FailedSteps,
    /// Log every step's Newton history at `info` (else `debug`).
    pub verbose: bool,
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

impl Solid {
    /// Builds the solver for a configuration, which is validated here again.
    ///
    /// # Errors
    /// Invalid configuration values (as [`SolidConfig::validate`]), or a mass matrix that
    /// cannot be factorized.
    pub fn new(cfg: SolidConfig) -> Result<Solid, Box<dyn std::error::Error + Send + Sync>> {
        cfg.validate()?;
        let mesh = Mesh::new(&cfg);
        let (mu, lambda) = cfg.lame();
        let material = Material { mu, lambda };
        let geometry: Vec<ElementGeometry> = (0..mesh.elements.len())
            .map(|e| ElementGeometry::new(&mesh.element_coords(e)))
            .collect();
        let pattern = Pattern::new(mesh.n_nodes(), &mesh.elements);
        let n_elements = mesh.elements.len();
        let ndof = pattern.n;

        // Consistent mass ρ ∫ N_a N_b dV and the gravity load ρ g ∫ N_a dV.
        let mut mass = vec![0.0; pattern.nnz()];
        let mut body_force = vec![0.0; ndof];
        let mut element_mass = Vec::with_capacity(mesh.elements.len());
        for (e, conn) in mesh.elements.iter().enumerate() {
            let mut me = element::mass(&mesh.element_coords(e));
            me.iter_mut().flatten().for_each(|v| *v *= cfg.density);
            element_mass.push(me);
            let s = &pattern.scatter[e];
            for a in 0..9 {
                let mut row_sum = 0.0;
                for b in 0..9 {
                    let v = me[a][b];
                    row_sum += v;
                    for c in 0..2 {
                        mass[s[(2 * a + c) * 18 + 2 * b + c]] += v;
                    }
                }
                body_force[2 * conn[a]] += row_sum * cfg.gravity[0];
                body_force[2 * conn[a] + 1] += row_sum * cfg.gravity[1];
            }
        }

        let mut batches = Vec::new();
        let mut batch_data: Vec<BatchData> = Vec::new();
        let mut known = std::collections::HashMap::new();
        for first in (0..n_elements).step_by(LANES) {
            let elements = first..(first + LANES).min(n_elements);
            let geos: Vec<&ElementGeometry> = elements.clone().map(|e| &geometry[e]).collect();
            let mut mass = [[[0.0; LANES]; 9]; 9];
            for (x, e) in elements.clone().enumerate() {
                for a in 0..9 {
                    for b in 0..9 {
                        mass[a][b][x] = element_mass[e][a][b];
                    }
                }
            }
            let d = BatchData {
                geometry: GeometryBatch::new(&geos),
                mass,
            };
            let data = *known.entry(d.key()).or_insert_with(|| {
                batch_data.push(d);
                batch_data.len() - 1
            });
            batches.push(ElementBatch { elements, data });
        }

        // Held DOFs.
        let mut held = vec![false; ndof];
        for f in &cfg.fixed {
            let comps: &[usize] = f.components.indices();
            let nodes = match (&f.patch, f.point) {
                (Some(p), _) => Mesh::patch_index(p)
                    .map(|i| mesh.patch_nodes(i))
                    .unwrap_or_default(),
                (None, Some(pt)) => {
                    let (n, d) = mesh.nearest_node(pt);
                    if d > 1e-12 * cfg.length {
                        tracing::info!(
                            "fixed point [{}, {}] moved to node {n} at [{}, {}] ({d:.3e} m away)",
                            pt[0],
                            pt[1],
                            mesh.nodes[n][0],
                            mesh.nodes[n][1]
                        );
                    }
                    vec![n]
                }
                (None, None) => Vec::new(),
            };
            for n in nodes {
                for &c in comps {
                    held[2 * n + c] = true;
                }
            }
        }

        let tractions = cfg
            .traction
            .iter()
            .map(
                |t| -> Result<TractionLoad, Box<dyn std::error::Error + Send + Sync>> {
                    let patch = Mesh::patch_index(&t.patch).ok_or("unknown patch")?;
                    Ok(TractionLoad {
                        x: Expr::parse(&t.x)?,
                        y: Expr::parse(&t.y)?,
                        points: edge_quadrature(&mesh, patch),
                    })
                },
            )
            .collect::<Result<Vec<_>, _>>()?;

        let (interface_nodes, interface_geometry) = interface_of(&mesh, &cfg.interface);
        let probes = cfg
            .probe
            .iter()
            .map(|p| {
                let (element, xi) = mesh.locate(p.position);
                ProbePoint {
                    name: p.name.clone(),
                    position: p.position,
                    element,
                    shape: element::shape(xi[0], xi[1]),
                }
            })
            .collect();
        let coeff = Coefficients::new(&cfg);
        let n_if = interface_nodes.len();
        let envelope = EnvelopeSystem::new(&pattern, &mesh.elements, &held);
        let mut solid = Solid {
            material,
            batches,
            batch_data,
            envelope,
            envelope_failed: false,
            rhs_copy: Vec::new(),
            jacobian: vec![0.0; pattern.nnz()],
            linear: LinearSolver::new(),
            held_entries: pattern.held_entries(&held),
            held,
            body_force,
            tractions,
            interface_nodes,
            interface_geometry,
            interface_forces: vec![0.0; 2 * n_if],
            probes,
            coeff,
            state: State {
                time: 0.0,
                step: 0,
                u: vec![0.0; ndof],
                v: vec![0.0; ndof],
                a: vec![0.0; ndof],
                f_ext: vec![0.0; ndof],
                external_work: 0.0,
            },
            trial: None,
            failed_steps: FailedSteps::default(),
            verbose: false,
            mass,
            pattern,
            mesh,
            cfg,
        };
        solid.state.f_ext = solid.external_force(0.0, 1.0);
        solid.reset_acceleration()?;
        Ok(solid)
    }

    /// The configuration the solver was built with.
    pub fn config(&self) -> &SolidConfig {
        &self.cfg
    }

    /// The mesh of the reference configuration.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// The probes, in configuration order.
    pub fn probes(&self) -> &[ProbePoint] {
        &self.probes
    }

    /// Number of unknowns (2 per node).
    pub fn n_dofs(&self) -> usize {
        self.pattern.n
    }

    /// Whether each DOF is held.
    pub fn held(&self) -> &[bool] {
        &self.held
    }

    /// The committed state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Replaces the committed state's displacement and velocity (initial conditions), and
    /// recomputes the acceleration from the balance of forces.
    ///
    /// # Errors
    /// Wrong lengths, or a mass matrix that cannot be factorized.
    pub fn set_initial_conditions(
        &mut self,
        u: &[f64],
        v: &[f64],
    ) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        let n = self.n_dofs();
        for (what, x) in [("displacement", u), ("velocity", v)] {
            if x.len() != n {
                return Err(Box::new(SolidError::Size {
                    what,
                    expected: n,
                    got: x.len(),
                }));
            }
        }
        self.state.u = u.to_vec();
        self.state.v = v.to_vec();
        for (d, &h) in self.held.iter().enumerate() {
            if h {
                self.state.u[d] = 0.0;
                self.state.v[d] = 0.0;
            }
        }
        self.reset_acceleration()
    }

    /// Sets the committed acceleration to a = M⁻¹ (f_ext − f_int(u)) with the current loads
    /// (including the interface forces last set). Call after the first interface forces are
    /// known when a coupled run starts in equilibrium, so that the first step starts from it.
    ///
    /// # Errors
    /// A mass matrix that cannot be factorized.
    pub fn reset_acceleration(&mut self) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        let f_ext = self.external_force(self.state.time, 1.0);
        let mut r = f_ext.clone();
        let mut f_int = vec![0.0; self.n_dofs()];
        self.assemble(&self.state.u.clone(), &mut f_int, None);
        for (d, ri) in r.iter_mut().enumerate() {
            *ri = if self.held[d] { 0.0 } else { *ri - f_int[d] };
        }
        let mut m = self.mass.clone();
        self.pattern.apply_held(&mut m, &self.held);
        let mut solver = LinearSolver::new();
        solver.factorize(&self.pattern, &m)?;
        solver.solve(&mut r)?;
        self.state.a = r;
        self.state.f_ext = f_ext;
        Ok(())
    }

    /// The interface geometry (handshake).
    pub fn interface(&self) -> &InterfaceGeometry {
        &self.interface_geometry
    }

    /// Global node index of each interface point.
    pub fn interface_nodes(&self) -> &[usize] {
        &self.interface_nodes
    }

    /// Sets the nodal forces (N per m width, global axes, 2 per interface node) that act at
    /// the end of the next step; they are added to gravity and the prescribed tractions.
    ///
    /// # Errors
    /// [`SolidError::Size`] if `forces.len()` is not twice the number of interface nodes.
    pub fn set_interface_nodal_forces(&mut self, forces: &[f64]) -> Result<(), SolidError> {
        if forces.len() != self.interface_forces.len() {
            return Err(SolidError::Size {
                what: "interface nodal forces",
                expected: self.interface_forces.len(),
                got: forces.len(),
            });
        }
        self.interface_forces.copy_from_slice(forces);
        Ok(())
    }

    /// A copy of the complete committed state (a checkpoint).
    pub fn save_state(&self) -> State {
        self.state.clone()
    }

    /// Makes `state` the committed state and forgets the last solve.
    ///
    /// # Errors
    /// [`SolidError::Size`] if the state belongs to another mesh.
    pub fn restore_state(&mut self, state: &State) -> Result<(), SolidError> {
        let n = self.n_dofs();
        for (what, len) in [
            ("state displacement", state.u.len()),
            ("state velocity", state.v.len()),
            ("state acceleration", state.a.len()),
            ("state external force", state.f_ext.len()),
        ] {
            if len != n {
                return Err(SolidError::Size {
                    what,
                    expected: n,
                    got: len,
                });
            }
        }
        self.state = state.clone();
        self.trial = None;
        Ok(())
    }

    /// The state of the last solve (or the committed state before any).
    pub fn solved_state(&self) -> &State {
        self.trial.as_ref().unwrap_or(&self.state)
    }

    fn gather_interface(&self, x: &[f64]) -> Vec<f64> {
        let mut out = Vec::with_capacity(2 * self.interface_nodes.len());
        for &n in &self.interface_nodes {
            out.push(x[2 * n]);
            out.push(x[2 * n + 1]);
        }
        out
    }

    /// Displacement of the interface nodes after the last solve (2 per node, m).
    pub fn interface_displacement(&self) -> Vec<f64> {
        self.gather_interface(&self.solved_state().u)
    }

    /// Velocity of the interface nodes after the last solve (2 per node, m/s), the Newmark
    /// velocity of the integrator.
    pub fn interface_velocity(&self) -> Vec<f64> {
        self.gather_interface(&self.solved_state().v)
    }

    /// Commits the last solve (time += dt). Without a solve since the last commit, nothing
    /// happens. Returns whether a step was committed.
    pub fn advance(&mut self) -> bool {
        match self.trial.take() {
            Some(s) => {
                self.state = s;
                true
            }
            None => false,
        }
    }

    /// External nodal force at time `t`: load factor × (gravity + tractions) + interface
    /// forces.
    pub fn external_force(&self, t: f64, load_factor: f64) -> Vec<f64> {
        let mut f: Vec<f64> = self.body_force.iter().map(|v| v * load_factor).collect();
        for load in &self.tractions {
            for q in &load.points {
                let [x, y] = q.position;
                let (tx, ty) = (load.x.eval(x, y, t), load.y.eval(x, y, t));
                for k in 0..3 {
                    f[2 * q.nodes[k]] += load_factor * q.weights[k] * tx;
                    f[2 * q.nodes[k] + 1] += load_factor * q.weights[k] * ty;
                }
            }
        }
        for (k, &n) in self.interface_nodes.iter().enumerate() {
            f[2 * n] += self.interface_forces[2 * k];
            f[2 * n + 1] += self.interface_forces[2 * k + 1];
        }
        f
    }

    /// Internal force f_int(u) (into `f`, overwritten) and, with `jacobian = Some((c_m, c_k))`,
    /// the Newton matrix c_m M + c_k K_T(u) (overwritten, no held DOFs applied), summed
    /// element by element, into the envelope system while it is in use, else into
    /// `self.jacobian`. Returns the strain energy.
    fn assemble(&mut self, u: &[f64], f: &mut [f64], jacobian: Option<(f64, f64)>) -> f64 {
        self.assemble_into(u, f, jacobian, self.newton_in_envelope())
    }

    /// [`Solid::assemble`], the matrix into the envelope system if `envelope`, else into
    /// `self.jacobian`.
    fn assemble_into(
        &mut self,
        u: &[f64],
        f: &mut [f64],
        jacobian: Option<(f64, f64)>,
        envelope: bool,
    ) -> f64 {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU supports the features the function is compiled for.
                return unsafe { self.assemble_avx512(u, f, jacobian, envelope) };
            }
        }
        self.assemble_with(u, f, jacobian, envelope)
    }

    /// [`Solid::assemble_with`] compiled for AVX-512 (the mass term and the gathers).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx2,fma")]
    unsafe fn assemble_avx512(
        &mut self,
        u: &[f64],
        f: &mut [f64],
        jacobian: Option<(f64, f64)>,
        envelope: bool,
    ) -> f64 {
        self.assemble_with(u, f, jacobian, envelope)
    }

    #[inline(always)]
    fn assemble_with(
        &mut self,
        u: &[f64],
        f: &mut [f64],
        jacobian: Option<(f64, f64)>,
        envelope: bool,
    ) -> f64 {
        f.iter_mut().for_each(|v| *v = 0.0);
        let mut env = match (jacobian, envelope) {
            (Some(_), true) => self.envelope.as_mut(),
            _ => None,
        };
        if jacobian.is_some() {
            match env.as_mut() {
                Some(sys) => sys.clear(),
                None => self.jacobian.iter_mut().for_each(|v| *v = 0.0),
            }
        }
        let mut energy = 0.0;
        let mut ke = [[0.0; LANES]; UPPER];
        for batch in &self.batches {
            let data = &self.batch_data[batch.data];
            let elements = &self.mesh.elements[batch.elements.clone()];
            let mut ue = [[0.0; LANES]; 18];
            for (x, conn) in elements.iter().enumerate() {
                for (a, &n) in conn.iter().enumerate() {
                    ue[2 * a][x] = u[2 * n];
                    ue[2 * a + 1][x] = u[2 * n + 1];
                }
            }
            let mut fe = [[0.0; LANES]; 18];
            if jacobian.is_some() {
                ke.iter_mut().for_each(|v| *v = [0.0; LANES]);
            }
            let lane_energy = element::internal_batch(
                &data.geometry,
                self.material,
                &ue,
                &mut fe,
                jacobian.is_some().then_some(&mut ke),
            );
            for (x, conn) in elements.iter().enumerate() {
                energy += lane_energy[x];
                for (a, &n) in conn.iter().enumerate() {
                    f[2 * n] += fe[2 * a][x];
                    f[2 * n + 1] += fe[2 * a + 1][x];
                }
            }
            let Some((c_m, c_k)) = jacobian else {
                continue;
            };
            // The mass couples equal components only.
            for (t, &(p, q)) in UPPER_PQ.iter().enumerate() {
                if p % 2 == q % 2 {
                    let me = &data.mass[p / 2][q / 2];
                    for x in 0..LANES {
                        ke[t][x] = c_k * ke[t][x] + c_m * me[x];
                    }
                } else {
                    for x in 0..LANES {
                        ke[t][x] *= c_k;
                    }
                }
            }
            match env.as_mut() {
                Some(sys) => sys.add_batch(batch.elements.clone(), &ke),
                None => {
                    for (x, s) in self.pattern.scatter[batch.elements.clone()]
                        .iter()
                        .enumerate()
                    {
                        for (k, &(p, q)) in ke.iter().zip(&UPPER_PQ) {
                            self.jacobian[s[p * 18 + q]] += k[x];
                            if p != q {
                                self.jacobian[s[q * 18 + p]] += k[x];
                            }
                        }
                    }
                }
            }
        }
        energy
    }

    fn newton_in_envelope(&self) -> bool {
        self.envelope.is_some() && !self.envelope_failed
    }

    /// Applies the held DOFs to the Newton matrix just assembled at `u` (with the
    /// coefficients `jacobian`), factorizes it and solves with it for `r` in place. If the
    /// envelope Cholesky finds it not positive definite, the matrix is assembled again on the
    /// pattern (into `f`, as [`Solid::assemble`]) and factorized by the general solver (LU)
    /// from then on.
    fn factorize_and_solve(
        &mut self,
        u: &[f64],
        f: &mut [f64],
        jacobian: (f64, f64),
        r: &mut [f64],
    ) -> Result<(), FactorError> {
        if self.newton_in_envelope() {
            self.rhs_copy.clear();
            self.rhs_copy.extend_from_slice(r);
            if let Some(sys) = self.envelope.as_mut() {
                sys.apply_held();
                if sys.factorize_solve(r) {
                    return Ok(());
                }
            }
            tracing::debug!("Cholesky failed (not positive definite); switching to LU");
            self.envelope_failed = true;
            r.copy_from_slice(&self.rhs_copy);
            self.assemble_into(u, f, Some(jacobian), false);
        }
        self.pattern
            .apply_held_at(&mut self.jacobian, &self.held_entries, &self.held);
        self.linear.factorize(&self.pattern, &self.jacobian)?;
        self.linear.solve(r)
    }

    /// Solves with the last [`Solid::factorize_and_solve`], in place.
    fn solve_jacobian(&mut self, r: &mut [f64]) -> Result<(), FactorError> {
        match (&self.envelope, self.envelope_failed) {
            (Some(sys), false) => {
                sys.solve(r);
                Ok(())
            }
            _ => self.linear.solve(r),
        }
    }

    /// y = M x, element by element (a quarter of the work of the global product, since the
    /// global mass has no x–y coupling).
    fn mass_mul(&self, x: &[f64], y: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU supports the features the function is compiled for.
                return unsafe { self.mass_mul_avx512(x, y) };
            }
        }
        self.mass_mul_with(x, y);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx2,fma")]
    unsafe fn mass_mul_avx512(&self, x: &[f64], y: &mut [f64]) {
        self.mass_mul_with(x, y);
    }

    /// Batch by batch with the lanes' element masses (the sums in the same order as element
    /// by element, and added into y element by element).
    #[inline(always)]
    fn mass_mul_with(&self, x: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|v| *v = 0.0);
        for batch in &self.batches {
            let me = &self.batch_data[batch.data].mass;
            let elements = &self.mesh.elements[batch.elements.clone()];
            let mut xl = [[0.0; LANES]; 18];
            for (l, conn) in elements.iter().enumerate() {
                for (b, &nb) in conn.iter().enumerate() {
                    xl[2 * b][l] = x[2 * nb];
                    xl[2 * b + 1][l] = x[2 * nb + 1];
                }
            }
            let mut yl = [[0.0; LANES]; 18];
            for a in 0..9 {
                let (mut sx, mut sy) = ([0.0; LANES], [0.0; LANES]);
                for b in 0..9 {
                    for l in 0..LANES {
                        sx[l] += me[a][b][l] * xl[2 * b][l];
                        sy[l] += me[a][b][l] * xl[2 * b + 1][l];
                    }
                }
                yl[2 * a] = sx;
                yl[2 * a + 1] = sy;
            }
            for (l, conn) in elements.iter().enumerate() {
                for (a, &na) in conn.iter().enumerate() {
                    y[2 * na] += yl[2 * a][l];
                    y[2 * na + 1] += yl[2 * a + 1][l];
                }
            }
        }
    }

    /// Energies of a state.
    pub fn energies(&mut self, state: &State) -> Energies {
        let mut f = vec![0.0; self.n_dofs()];
        let strain = self.assemble(&state.u, &mut f, None);
        let mut mv = vec![0.0; self.n_dofs()];
        self.mass_mul(&state.v, &mut mv);
        let kinetic = 0.5 * mv.iter().zip(&state.v).map(|(a, b)| a * b).sum::<f64>();
        Energies {
            kinetic,
            strain,
            external_work: state.external_work,
        }
    }

    /// Solves one implicit time step of size `dt` from the committed state, without
    /// committing it (call [`Solid::advance`] for that). A second call re-solves the same
    /// step from the same start (a coupling iteration).
    ///
    /// # Errors
    /// [`SolidError::Newton`] on divergence or a NaN, [`SolidError::Linear`] if the Jacobian
    /// cannot be factorized. The committed state is untouched.
    pub fn solve_step(&mut self, dt: f64) -> Result<StepReport, SolidError> {
        let Coefficients { alpha_f, gamma, .. } = self.coeff;
        let s0 = &self.state;
        let t1 = s0.time + dt;
        let step = s0.step + 1;
        let n = self.n_dofs();
        let f_ext1 = self.external_force(t1, 1.0);
        let f_alpha: Vec<f64> = f_ext1
            .iter()
            .zip(&s0.f_ext)
            .map(|(a, b)| (1.0 - alpha_f) * a + alpha_f * b)
            .collect();
        let (u0, v0, a0) = (s0.u.clone(), s0.v.clone(), s0.a.clone());
        // Predictor: constant velocity. (Not constant acceleration: the undamped stiff modes of
        // a thin sheet carry large, sign-alternating accelerations; extrapolating them puts
        // centimetre errors into the guess and the membrane nonlinearity then stalls Newton.)
        let mut u1: Vec<f64> = (0..n).map(|d| u0[d] + dt * v0[d]).collect();
        for (d, &h) in self.held.iter().enumerate() {
            if h {
                u1[d] = u0[d];
            }
        }
        let eq = Equation::Dynamic {
            u0: &u0,
            v0: &v0,
            a0: &a0,
            f_alpha: &f_alpha,
            dt,
            coeff: self.coeff,
        };
        let out = self.newton(&eq, &mut u1, &u0, step, t1)?;
        let mut a1 = vec![0.0; n];
        eq.acceleration(&u1, &mut a1);
        let NewtonOutcome {
            iterations,
            residuals,
            increments,
            failed,
            in_row,
        } = out;
        let v1: Vec<f64> = (0..n)
            .map(|d| v0[d] + dt * ((1.0 - gamma) * a0[d] + gamma * a1[d]))
            .collect();
        let work: f64 = (0..n)
            .map(|d| 0.5 * (self.state.f_ext[d] + f_ext1[d]) * (u1[d] - u0[d]))
            .sum();
        self.log_newton(step, t1, &residuals, &increments);
        self.trial = Some(State {
            time: t1,
            step,
            external_work: self.state.external_work + work,
            u: u1,
            v: v1,
            a: a1,
            f_ext: f_ext1,
        });
        let failed_steps_in_row = match failed {
            Some(_) => in_row,
            None => self.failed_steps.record(step, false),
        };
        Ok(StepReport {
            iterations,
            residuals,
            increments,
            failed_solves: usize::from(failed.is_some()),
            worst_failed: failed,
            failed_steps_in_row,
        })
    }

    /// Newton–Raphson for `eq` from the guess `u` (updated in place), `u_ref` the start of
    /// the step (the size of the step's motion in the stopping test on the updates), `time`
    /// the step's end (the load factor of a static step) for the errors. It stops when the
    /// residual is below `newton_tolerance` × its scale, or when the estimated error left
    /// after an update is below `newton_tolerance` × the step's motion (the residual of a
    /// thin sheet has a round-off floor: a stiff membrane next to soft bending). At
    /// `newton_max_iterations` a dynamic step keeps its last iterate (counted against
    /// `max_failed_steps`, warned about) and a static one fails.
    ///
    /// # Errors
    /// [`SolidError::Newton`] on a NaN, at the limit of a static step or after too many
    /// failed dynamic steps; [`SolidError::Linear`] if the Jacobian cannot be factorized.
    fn newton(
        &mut self,
        eq: &Equation,
        u: &mut [f64],
        u_ref: &[f64],
        step: usize,
        time: f64,
    ) -> Result<NewtonOutcome, SolidError> {
        let n = self.n_dofs();
        let dynamic = matches!(eq, Equation::Dynamic { .. });
        let mut a1 = vec![0.0; n];
        let mut am = vec![0.0; n];
        let mut m_am = vec![0.0; n];
        let mut u_alpha = vec![0.0; n];
        let mut f_int = vec![0.0; n];
        let mut r = vec![0.0; n];
        let mut residuals = Vec::new();
        let mut increments = Vec::new();
        let tol = self.cfg.newton_tolerance;
        let max_it = self.cfg.newton_max_iterations;
        let mut iterations = 0;
        let (mut failed, mut in_row) = (None, 0);
        loop {
            let (res, scale, jac) = match *eq {
                Equation::Dynamic {
                    u0,
                    a0,
                    f_alpha,
                    coeff,
                    ..
                } => {
                    eq.acceleration(u, &mut a1);
                    let (alpha_m, alpha_f) = (coeff.alpha_m, coeff.alpha_f);
                    for d in 0..n {
                        am[d] = (1.0 - alpha_m) * a1[d] + alpha_m * a0[d];
                        u_alpha[d] = (1.0 - alpha_f) * u[d] + alpha_f * u0[d];
                    }
                    self.mass_mul(&am, &mut m_am);
                    // Jacobian J = (1 − α_m)/(β Δt²) M + (1 − α_f) K_T, assembled with
                    // f_int; with `tangent = "first_iteration"` it is kept after the first
                    // iteration unless the updates contract by less than 100x (then
                    // refreshed).
                    let refresh = match self.cfg.tangent {
                        Tangent::EveryIteration => true,
                        Tangent::FirstIteration => {
                            iterations == 0 || matches!(increments[..], [.., p, l] if l > 1e-2 * p)
                        }
                    };
                    let jac = refresh.then_some((eq.mass_coefficient(), 1.0 - alpha_f));
                    self.assemble(&u_alpha, &mut f_int, jac);
                    for d in 0..n {
                        r[d] = if self.held[d] {
                            0.0
                        } else {
                            m_am[d] + f_int[d] - f_alpha[d]
                        };
                    }
                    (norm(&r), norm(&m_am) + norm(&f_int) + norm(f_alpha), jac)
                }
                Equation::Static { f_ext } => {
                    self.assemble(u, &mut f_int, Some((0.0, 1.0)));
                    for d in 0..n {
                        r[d] = if self.held[d] {
                            0.0
                        } else {
                            f_int[d] - f_ext[d]
                        };
                    }
                    (norm(&r), norm(&f_int) + norm(f_ext), Some((0.0, 1.0)))
                }
            };
            let target = tol * scale;
            residuals.push(res);
            if self.verbose && !dynamic {
                tracing::info!(
                    step,
                    load_factor = time,
                    iteration = iterations,
                    "residual {res:.3e}"
                );
            }
            let fail = |reason: &str| SolidError::Newton {
                step,
                time,
                iterations,
                residual: res,
                target,
                reason: reason.into(),
            };
            if !res.is_finite() {
                return Err(fail("residual is not a number"));
            }
            if res <= target || scale == 0.0 {
                break;
            }
            if iterations >= max_it {
                if !dynamic {
                    return Err(fail("no convergence"));
                }
                let limit = self.cfg.max_failed_steps;
                in_row = self.failed_steps.record(step, true);
                if in_row > limit {
                    let why = too_many_failed_steps(in_row, limit, "solid.max_failed_steps");
                    return Err(fail(&why));
                }
                tracing::warn!(
                    step,
                    time,
                    solver = "newton",
                    iterations,
                    residual = res,
                    tolerance = target,
                    successive_steps = in_row,
                    "solid: Newton stopped short of its tolerance; the step keeps its last iterate"
                );
                failed = Some(FailedSolve {
                    solver: "newton",
                    iterations,
                    residual: res,
                    tolerance: target,
                });
                break;
            }
            let lin_err = |e: FactorError| SolidError::Linear {
                step,
                time,
                message: if dynamic {
                    e.to_string()
                } else {
                    format!("{e} (is the body held against rigid motion?)")
                },
            };
            let at: &[f64] = if dynamic { &u_alpha } else { u };
            match jac {
                Some(jac) => self.factorize_and_solve(at, &mut f_int, jac, &mut r),
                None => self.solve_jacobian(&mut r),
            }
            .map_err(lin_err)?;
            for d in 0..n {
                u[d] -= r[d];
            }
            iterations += 1;
            let inc = norm(&r);
            increments.push(inc);
            let moved: f64 = u
                .iter()
                .zip(u_ref)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>();
            if self.verbose && !dynamic {
                tracing::info!(
                    step,
                    load_factor = time,
                    iteration = iterations,
                    "increment {inc:.3e}"
                );
            }
            if remaining_error(&increments) <= tol * moved.sqrt() {
                break;
            }
        }
        Ok(NewtonOutcome {
            iterations,
            residuals,
            increments,
            failed,
            in_row,
        })
    }

    fn log_newton(&self, step: usize, time: f64, residuals: &[f64], increments: &[f64]) {
        let fmt = |v: &[f64]| {
            v.iter()
                .map(|r| format!("{r:.3e}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let (r, i) = (fmt(residuals), fmt(increments));
        if self.verbose {
            tracing::info!(step, time, "Newton residuals [{r}] increments [{i}]");
        } else {
            tracing::debug!(step, time, "Newton residuals [{r}] increments [{i}]");
        }
    }

    /// One static load step: solves f_int(u) = λ (gravity + tractions at t = 0) + interface
    /// forces from the committed displacement, and commits it (velocity and acceleration stay
    /// zero; `time` is set to λ).
    ///
    /// # Errors
    /// As [`Solid::solve_step`]; the committed state is untouched on failure.
    pub fn static_step(&mut self, load_factor: f64) -> Result<StepReport, SolidError> {
        let n = self.n_dofs();
        let step = self.state.step + 1;
        let f_ext = self.external_force(0.0, load_factor);
        let mut u = self.state.u.clone();
        let u_start = self.state.u.clone();
        let out = self.newton(
            &Equation::Static { f_ext: &f_ext },
            &mut u,
            &u_start,
            step,
            load_factor,
        )?;
        let (iterations, residuals, increments) = (out.iterations, out.residuals, out.increments);
        let work: f64 = (0..n)
            .map(|d| 0.5 * (self.state.f_ext[d] + f_ext[d]) * (u[d] - self.state.u[d]))
            .sum();
        self.state = State {
            time: load_factor,
            step,
            external_work: self.state.external_work + work,
            v: vec![0.0; n],
            a: vec![0.0; n],
            u,
            f_ext,
        };
        self.trial = None;
        Ok(StepReport::converged(iterations, residuals, increments))
    }

    /// Displacement and velocity of each probe in a state: `[ux, uy, vx, vy]`.
    pub fn probe_values(&self, state: &State) -> Vec<[f64; 4]> {
        self.probes
            .iter()
            .map(|p| {
                let conn = &self.mesh.elements[p.element];
                let mut out = [0.0; 4];
                for (a, &n) in conn.iter().enumerate() {
                    let w = p.shape[a];
                    out[0] += w * state.u[2 * n];
                    out[1] += w * state.u[2 * n + 1];
                    out[2] += w * state.v[2 * n];
                    out[3] += w * state.v[2 * n + 1];
                }
                out
            })
            .collect()
    }

    /// Cauchy stress [xx, yy, xy] at the nodes (averaged over the elements sharing a node).
    pub fn nodal_stress(&self, u: &[f64]) -> Vec<[f64; 3]> {
        let mut sum = vec![[0.0; 3]; self.mesh.n_nodes()];
        let mut count = vec![0u32; self.mesh.n_nodes()];
        for (e, conn) in self.mesh.elements.iter().enumerate() {
            let mut ue = [0.0; 18];
            for (a, &n) in conn.iter().enumerate() {
                ue[2 * a] = u[2 * n];
                ue[2 * a + 1] = u[2 * n + 1];
            }
            let x = self.mesh.element_coords(e);
            for j in 0..3 {
                for i in 0..3 {
                    let (xi, eta) = (i as f64 - 1.0, j as f64 - 1.0);
                    let (g, _) = element::shape_gradients(xi, eta, &x);
                    let h = element::displacement_gradient(&g, &ue);
                    let f = element::deformation_gradient(&h);
                    let (_, s) = element::strain_stress(&h, self.material);
                    let sig = element::cauchy(&f, &s);
                    let n = conn[3 * j + i];
                    for k in 0..3 {
                        sum[n][k] += sig[k];
                    }
                    count[n] += 1;
                }
            }
        }
        for (s, &c) in sum.iter_mut().zip(&count) {
            for v in s.iter_mut() {
                *v /= c.max(1) as f64;
            }
        }
        sum
    }

    /// The mass matrix values on the pattern (no held DOFs applied).
    pub fn mass_values(&self) -> &[f64] {
        &self.mass
    }

    /// The tangent stiffness K_T(u) on the pattern (no held DOFs applied).
    pub fn stiffness_values(&mut self, u: &[f64]) -> Vec<f64> {
        let mut f = vec![0.0; self.n_dofs()];
        self.assemble_into(u, &mut f, Some((0.0, 1.0)), false);
        self.jacobian.clone()
    }

    /// The pattern of the global matrices.
    pub fn pattern(&self) -> &Pattern {
        &self.pattern
    }
}

/// Estimated displacement error left after the last Newton update: |δu_k| · min(1, q) with
/// the observed contraction q = |δu_k|/|δu_{k−1}| (for quadratic convergence the true error,
/// ≈ |δu_k| q², is smaller still).
pub(crate) fn remaining_error(increments: &[f64]) -> f64 {
    match increments {
        [] => f64::INFINITY,
        [only] => *only,
        [.., prev, last] => last * (last / prev).min(1.0),
    }
}

/// Gauss points (3 per quadratic edge) of a patch with the nodal weights N_k w |J|.
fn edge_quadrature(mesh: &Mesh, patch: usize) -> Vec<EdgeQuadrature> {
    let (pts, wts) = element::GAUSS3;
    let mut out = Vec::new();
    for edge in &mesh.patches[patch] {
        let [n0, n1, nm] = edge.nodes;
        let xe = [mesh.nodes[n0], mesh.nodes[nm], mesh.nodes[n1]];
        for (s, w) in pts.iter().zip(wts) {
            // lagrange() orders the nodes at s = -1, 0, 1: end0, mid, end1.
            let (l, dl) = element::lagrange(*s);
            let mut position = [0.0; 2];
            let mut tangent = [0.0; 2];
            for k in 0..3 {
                for i in 0..2 {
                    position[i] += l[k] * xe[k][i];
                    tangent[i] += dl[k] * xe[k][i];
                }
            }
            let jac = (tangent[0].powi(2) + tangent[1].powi(2)).sqrt();
            let shape = [l[0], l[2], l[1]];
            out.push(EdgeQuadrature {
                nodes: [n0, n1, nm],
                weights: shape.map(|v| v * w * jac),
                position,
            });
        }
    }
    out
}

/// Interface nodes (each once, in patch order then counter-clockwise) and the geometry of
/// the handshake: the boundary nodes of the interface patches and their quadratic edges (end,
/// end, mid; counter-clockwise ends), with outward unit normals in the reference configuration.
fn interface_of(mesh: &Mesh, patches: &[String]) -> (Vec<usize>, InterfaceGeometry) {
    let mut nodes: Vec<usize> = Vec::new();
    let mut index = std::collections::HashMap::new();
    let mut geo = InterfaceGeometry::default();
    for name in patches {
        let Some(p) = Mesh::patch_index(name) else {
            continue;
        };
        if geo.patches.contains(name) {
            continue;
        }
        let pi = geo.patches.len() as u32;
        geo.patches.push(name.clone());
        for edge in &mesh.patches[p] {
            let mut seg = [0u32; 3];
            for (k, &n) in edge.nodes.iter().enumerate() {
                let i = *index.entry(n).or_insert_with(|| {
                    nodes.push(n);
                    nodes.len() - 1
                });
                seg[k] = i as u32;
            }
            geo.segments.push(seg.to_vec());
            geo.normals.push(edge.normal);
            geo.segment_patch.push(pi);
        }
    }
    geo.points = nodes.iter().map(|&n| mesh.nodes[n]).collect();
    (nodes, geo)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Fixed, Traction};

    /// A clamped column under an end compression of four times its Euler load: the tangent
    /// of the compressed straight state is indefinite, the envelope Cholesky finds a
    /// non-positive pivot, and the general solver (LU) takes over for the rest of the run;
    /// Newton still converges, to the straight (unstable) equilibrium.
    #[test]
    fn indefinite_tangent_falls_back_to_lu() {
        let mut cfg = SolidConfig::rectangle(1.0, 0.01, [20, 2], 905.0, 1.6e9, 0.4);
        cfg.fixed.push(Fixed {
            patch: Some("left".into()),
            point: None,
            components: crate::config::HeldComponents::Xy,
        });
        let p_euler = std::f64::consts::PI.powi(2) * cfg.bending_stiffness() / 4.0;
        cfg.traction.push(Traction {
            patch: "right".into(),
            x: format!("{}", -4.0 * p_euler / cfg.thickness),
            y: "0".into(),
        });
        let mut solid = Solid::new(cfg).unwrap();
        assert!(solid.envelope.is_some() && !solid.envelope_failed);
        let report = solid.static_step(1.0).unwrap();
        assert!(
            solid.envelope_failed && solid.linear.uses_lu(),
            "{report:?}"
        );
        let u = &solid.state().u;
        let ux_max = u.iter().step_by(2).fold(0.0f64, |m, v| m.max(v.abs()));
        let uy_max = u
            .iter()
            .skip(1)
            .step_by(2)
            .fold(0.0f64, |m, v| m.max(v.abs()));
        // Shortening P L / (E' t) with E' = E / (1 − ν²) in plane strain.
        let shortening = 4.0 * p_euler / (1.6e9 / (1.0 - 0.16) * 0.01);
        assert!(
            (ux_max / shortening - 1.0).abs() < 0.05,
            "{ux_max} {shortening}"
        );
        // Only the Poisson thickening, no buckling sideways.
        assert!(uy_max < 1e-2 * ux_max, "{uy_max}");
    }
}
