//! The geometrically exact beam: Reissner's plane beam (Simo–Reissner in 2D) in a total
//! Lagrangian description, 3-node elements, implicit Newmark / generalized-α dynamics with
//! Newton and the consistent tangent.
//!
//! # Kinematics and strains
//! Per node: displacement (u_x, u_y) of the centreline and rotation θ of the cross-section
//! (3 DOFs). The reference centreline is straight along x. With r' = ∂(X + u)/∂s, the
//! section's unit tangent t = (cos θ, sin θ) and normal n = (−sin θ, cos θ):
//!
//! ε = r'·t − 1 (axial), γ = r'·n (shear), κ = θ' (curvature),
//!
//! exact for any rotation (they vanish for every rigid motion). Stored energy per unit
//! length ½ (E'A ε² + k G A γ² + E'I κ²) with A = t, I = t³/12 per unit width, E' the plane
//! modulus and k the shear correction (Timoshenko). Kinetic energy ½ (ρA |u̇|² + ρI θ̇²): in
//! the plane the rotation is a scalar, so the mass matrix is constant and the integrator is
//! the continuum solid's, unchanged ([`crate::solver`]).
//!
//! # Discretization
//! Quadratic Lagrange shape functions for u_x, u_y and θ; stiffness by 2-point Gauss
//! (uniform reduced integration: no shear locking, and 2 × 3 strain samples make the 9-DOF
//! element's stiffness rank 6, so no spurious zero-energy modes), consistent mass by 3-point
//! Gauss (exact). The Newton and mass matrices are banded (half-bandwidth 8) and solved by a
//! band LU ([`super::band`]).
//!
//! # Interface
//! The sheet's outline: per centreline node a bottom point (η = −t/2) and a top point
//! (η = +t/2) placed by the section's rotation, x = r + η n(θ), and the centre of each end
//! face; faces `bottom`, `right`, `top`, `left` as quadratic segments (end, end, mid). A force
//! F at an outline point of node i is a force F on node i and a moment (η n(θ)) × F on its
//! rotation: the virtual work F·δx is kept exactly, so total force and moment are conserved.
//! The moment depends on θ; its derivative is in the Newton tangent.

use super::band::Band;
use super::config::BeamConfig;
/// Kinetic energy, strain energy, external work (J per m width): the continuum solid's type.
pub use crate::solver::Energies;
use crate::solver::{
    Coefficients, FailedSolve, FailedSteps, remaining_error, too_many_failed_steps,
};
use ipc_schema::InterfaceGeometry;
use serde::{Deserialize, Serialize};

type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// DOFs per node: u_x, u_y, θ.
pub const NDOF: usize = 3;
/// Half-bandwidth of the assembled matrices (a node couples to two neighbours each side).
const BAND: usize = 3 * NDOF - 1;

/// A failure of the beam solve.
#[derive(Debug, Clone, thiserror::Error)]
pub enum BeamError {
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
        /// 2-norm of the last residual (generalized force: N and N m per m width).
        residual: f64,
        /// The absolute residual it had to reach: `newton_tolerance` times the step's force
        /// scale (same units as `residual`).
        target: f64,
        /// Why it stopped: a residual that is not a number, or no convergence (beyond
        /// `beam.max_failed_steps` in a time step).
        reason: String,
    },
    /// The Newton matrix could not be factorized.
    #[error("step {step}, time {time:.6e} s: {message}")]
    Linear {
        /// Number of the failed step (committed steps + 1).
        step: usize,
        /// Time at the end of the failed step (s); for a static load step, its load factor λ.
        time: f64,
        /// The band LU's error message.
        message: String,
    },
    /// Wrong number of values through the interface API.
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

/// The complete state at the start or end of a step (3 values per node: u_x, u_y, θ).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Time (s); after a static load step, the load factor λ.
    pub time: f64,
    /// Number of committed steps (time steps or static load steps).
    pub step: usize,
    /// Nodal DOFs, 3 per node: centreline displacement u_x, u_y (m, global axes) and section
    /// rotation θ (rad, counter-clockwise).
    pub u: Vec<f64>,
    /// Nodal velocities, as `u`: m/s and rad/s (the Newmark velocities).
    pub v: Vec<f64>,
    /// Nodal accelerations, as `u`: m/s² and rad/s².
    pub a: Vec<f64>,
    /// External generalized force at `time`, as `u`: forces (N per m width) and moments
    /// (N m per m width).
    pub f_ext: Vec<f64>,
    /// Work of the external forces since t = 0, trapezoidal in time (J per m width).
    pub external_work: f64,
}

/// What one step did: the continuum solid's report ([`crate::StepReport`]), with the
/// beam's Newton as its `"newton"` solve.
pub use crate::solver::StepReport;

/// A material point of the sheet: element, local coordinate ξ in [−1, 1], height η above the
/// centreline.
#[derive(Debug, Clone)]
pub struct Probe {
    /// Probe name, the column prefix in `points.csv`.
    pub name: String,
    /// Reference position as configured (m); its x, clamped to the sheet, picks the element
    /// and ξ, its y sets η.
    pub position: [f64; 2],
    element: usize,
    xi: f64,
    eta: f64,
}

/// An interface point: centreline node and height η above it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutlinePoint {
    /// Index of the centreline node that carries the point.
    pub node: usize,
    /// Height above the centreline across the section (m): −t/2 on the bottom face, +t/2 on
    /// the top, 0 at the centre of an end face.
    pub eta: f64,
}

/// Quadratic Lagrange shape functions at ξ (nodes at −1, 0, 1) and their ξ-derivatives.
fn shape(xi: f64) -> ([f64; 3], [f64; 3]) {
    (
        [0.5 * xi * (xi - 1.0), 1.0 - xi * xi, 0.5 * xi * (xi + 1.0)],
        [xi - 0.5, -2.0 * xi, xi + 0.5],
    )
}

const GAUSS2: [(f64, f64); 2] = [
    (-0.577_350_269_189_625_8, 1.0),
    (0.577_350_269_189_625_8, 1.0),
];
const GAUSS3: [(f64, f64); 3] = [
    (-0.774_596_669_241_483_4, 5.0 / 9.0),
    (0.0, 8.0 / 9.0),
    (0.774_596_669_241_483_4, 5.0 / 9.0),
];

/// Section resultants and strains at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resultants {
    /// Axial force N = E'A ε (N per m width).
    pub axial: f64,
    /// Shear force Q = kGA γ (N per m width).
    pub shear: f64,
    /// Bending moment M = E'I κ (N m per m width).
    pub moment: f64,
    /// The strains [ε, γ, κ]: axial and shear strain (dimensionless), curvature (1/m).
    pub strain: [f64; 3],
}

/// The beam solver. Call order as [`crate::Solid`]: `set_interface_nodal_forces`,
/// `solve_step` (not committed), `advance`; `save_state` / `restore_state` for checkpoints.
pub struct Beam {
    cfg: BeamConfig,
    n_nodes: usize,
    /// Element length (m) and the stiffnesses E'A, kGA, E'I and inertias ρA, ρI per width.
    le: f64,
    ea: f64,
    ga: f64,
    ei: f64,
    rho_a: f64,
    rho_i: f64,
    mass: Band,
    jac: Band,
    held: Vec<bool>,
    body_force: Vec<f64>,
    outline: Vec<OutlinePoint>,
    geometry: InterfaceGeometry,
    interface_forces: Vec<f64>,
    probes: Vec<Probe>,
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

impl Beam {
    /// Builds the solver for a configuration (validated here again).
    ///
    /// # Errors
    /// An invalid configuration, or a mass matrix that cannot be factorized.
    pub fn new(cfg: BeamConfig) -> Result<Beam, BoxError> {
        cfg.validate()?;
        let ne = cfg.elements;
        let n_nodes = 2 * ne + 1;
        let n = NDOF * n_nodes;
        let t = cfg.thickness;
        let le = cfg.length / ne as f64;
        let ep = cfg.plane_modulus();
        let mut beam = Beam {
            n_nodes,
            le,
            ea: ep * t,
            ga: cfg.shear_correction * cfg.shear_modulus() * t,
            ei: ep * t.powi(3) / 12.0,
            rho_a: cfg.density * t,
            rho_i: cfg.density * t.powi(3) / 12.0,
            mass: Band::new(n, BAND),
            jac: Band::new(n, BAND),
            held: vec![false; n],
            body_force: vec![0.0; n],
            outline: Vec::new(),
            geometry: InterfaceGeometry::default(),
            interface_forces: Vec::new(),
            probes: Vec::new(),
            coeff: Coefficients::of(cfg.integrator, cfg.rho_infinity),
            state: State {
                time: 0.0,
                step: 0,
                u: vec![0.0; n],
                v: vec![0.0; n],
                a: vec![0.0; n],
                f_ext: vec![0.0; n],
                external_work: 0.0,
            },
            trial: None,
            failed_steps: FailedSteps::default(),
            verbose: false,
            cfg,
        };
        beam.build_mass();
        // Gravity: ρA g consistently distributed, ∫ N_a ds per node.
        for e in 0..ne {
            for (xi, w) in GAUSS3 {
                let (nn, _) = shape(xi);
                for a in 0..3 {
                    let node = 2 * e + a;
                    for c in 0..2 {
                        beam.body_force[NDOF * node + c] +=
                            w * 0.5 * le * nn[a] * beam.rho_a * beam.cfg.gravity[c];
                    }
                }
            }
        }
        beam.hold_constraints();
        beam.build_outline();
        beam.interface_forces = vec![0.0; 2 * beam.outline.len()];
        let [x0, _] = beam.cfg.origin;
        let yc = beam.cfg.centreline();
        beam.probes = beam
            .cfg
            .probe
            .iter()
            .map(|p| {
                let s = (p.position[0] - x0).clamp(0.0, beam.cfg.length);
                let element = ((s / le).floor() as usize).min(ne - 1);
                let xi = (2.0 * (s - element as f64 * le) / le - 1.0).clamp(-1.0, 1.0);
                Probe {
                    name: p.name.clone(),
                    position: p.position,
                    element,
                    xi,
                    eta: p.position[1] - yc,
                }
            })
            .collect();
        beam.reset_acceleration()?;
        Ok(beam)
    }

    fn build_mass(&mut self) {
        let half = 0.5 * self.le;
        for e in 0..self.cfg.elements {
            for (xi, w) in GAUSS3 {
                let (nn, _) = shape(xi);
                for a in 0..3 {
                    for b in 0..3 {
                        let m = w * half * nn[a] * nn[b];
                        let (i, j) = (NDOF * (2 * e + a), NDOF * (2 * e + b));
                        self.mass.add(i, j, self.rho_a * m);
                        self.mass.add(i + 1, j + 1, self.rho_a * m);
                        self.mass.add(i + 2, j + 2, self.rho_i * m);
                    }
                }
            }
        }
    }

    fn hold_constraints(&mut self) {
        let h = 0.5 * self.le;
        let last = self.n_nodes - 1;
        for f in self.cfg.fixed.clone() {
            let comps: &[usize] = f.components.indices();
            match (&f.patch, f.point) {
                (Some(p), _) => {
                    let node = if p == "left" { 0 } else { last };
                    for &c in comps {
                        self.held[NDOF * node + c] = true;
                    }
                    self.held[NDOF * node + 2] = true;
                }
                (None, Some(pt)) => {
                    let s = pt[0] - self.cfg.origin[0];
                    let node = ((s / h).round().max(0.0) as usize).min(last);
                    let moved = (node as f64 * h - s).abs();
                    tracing::info!(
                        "beam: fixed point [{}, {}] held at centreline node {node} \
                         (x = {:.6}, {:.3e} m along the sheet from the point)",
                        pt[0],
                        pt[1],
                        self.cfg.origin[0] + node as f64 * h,
                        moved
                    );
                    for &c in comps {
                        self.held[NDOF * node + c] = true;
                    }
                }
                (None, None) => {}
            }
        }
    }

    /// The outline's points and segments for the faces of `cfg.interface`.
    fn build_outline(&mut self) {
        let t = self.cfg.thickness;
        let last = self.n_nodes - 1;
        let ne = self.cfg.elements;
        let mut index = std::collections::HashMap::new();
        let mut outline: Vec<OutlinePoint> = Vec::new();
        let mut id = |node: usize, side: i32| -> u32 {
            *index.entry((node, side)).or_insert_with(|| {
                outline.push(OutlinePoint {
                    node,
                    eta: 0.5 * t * side as f64,
                });
                outline.len() as u32 - 1
            })
        };
        let mut g = InterfaceGeometry::default();
        for name in &self.cfg.interface {
            let pi = g.patches.len() as u32;
            g.patches.push(name.clone());
            let mut push = |seg: Vec<u32>, normal: [f64; 2]| {
                g.segments.push(seg);
                g.normals.push(normal);
                g.segment_patch.push(pi);
            };
            // Counter-clockwise ends (end, end, mid), as the continuum solid's outline.
            match name.as_str() {
                "bottom" => {
                    for e in 0..ne {
                        let s = vec![id(2 * e, -1), id(2 * e + 2, -1), id(2 * e + 1, -1)];
                        push(s, [0.0, -1.0]);
                    }
                }
                "right" => push(vec![id(last, -1), id(last, 1), id(last, 0)], [1.0, 0.0]),
                "top" => {
                    for e in (0..ne).rev() {
                        let s = vec![id(2 * e + 2, 1), id(2 * e, 1), id(2 * e + 1, 1)];
                        push(s, [0.0, 1.0]);
                    }
                }
                _ => push(vec![id(0, 1), id(0, -1), id(0, 0)], [-1.0, 0.0]),
            }
        }
        g.points = outline
            .iter()
            .map(|p| {
                let x = self.node_reference(p.node);
                [x[0], x[1] + p.eta]
            })
            .collect();
        self.outline = outline;
        self.geometry = g;
    }

    /// Reference position of centreline node `i` (m).
    pub fn node_reference(&self, i: usize) -> [f64; 2] {
        [
            self.cfg.origin[0] + 0.5 * self.le * i as f64,
            self.cfg.centreline(),
        ]
    }

    /// The configuration the beam was built with.
    pub fn config(&self) -> &BeamConfig {
        &self.cfg
    }
    /// Number of centreline nodes, 2 × elements + 1.
    pub fn n_nodes(&self) -> usize {
        self.n_nodes
    }
    /// Number of unknowns, [`NDOF`] per node (u_x, u_y, θ).
    pub fn n_dofs(&self) -> usize {
        NDOF * self.n_nodes
    }
    /// Whether each DOF is held by a `fixed` constraint.
    pub fn held(&self) -> &[bool] {
        &self.held
    }
    /// The probes, in configuration order.
    pub fn probes(&self) -> &[Probe] {
        &self.probes
    }
    /// The committed state.
    pub fn state(&self) -> &State {
        &self.state
    }
    /// The interface geometry (handshake): the outline's points, segments, normals, faces.
    pub fn interface(&self) -> &InterfaceGeometry {
        &self.geometry
    }
    /// Node and height of each interface point.
    pub fn outline(&self) -> &[OutlinePoint] {
        &self.outline
    }
    /// The consistent mass matrix (before the held DOFs are applied).
    pub fn mass(&self) -> &Band {
        &self.mass
    }

    /// Sets the nodal forces (N per m width, global axes, 2 per interface point) that act at
    /// the end of the next step, in addition to gravity.
    ///
    /// # Errors
    /// [`BeamError::Size`] for a wrong length.
    pub fn set_interface_nodal_forces(&mut self, forces: &[f64]) -> Result<(), BeamError> {
        if forces.len() != self.interface_forces.len() {
            return Err(BeamError::Size {
                what: "interface nodal forces",
                expected: self.interface_forces.len(),
                got: forces.len(),
            });
        }
        self.interface_forces.copy_from_slice(forces);
        Ok(())
    }

    /// External generalized force at configuration `u`: λ × gravity + the interface forces
    /// reduced to node forces and moments (the moments depend on the rotations). With `dm`,
    /// also ∂(moment at node)/∂θ per node (the only configuration dependence).
    pub fn external_force(
        &self,
        u: &[f64],
        lambda: f64,
        mut dm: Option<&mut Vec<f64>>,
    ) -> Vec<f64> {
        let mut f: Vec<f64> = self.body_force.iter().map(|v| v * lambda).collect();
        if let Some(d) = dm.as_deref_mut() {
            d.clear();
            d.resize(self.n_nodes, 0.0);
        }
        for (k, p) in self.outline.iter().enumerate() {
            let (fx, fy) = (
                self.interface_forces[2 * k],
                self.interface_forces[2 * k + 1],
            );
            let th = u[NDOF * p.node + 2];
            let (s, c) = th.sin_cos();
            f[NDOF * p.node] += fx;
            f[NDOF * p.node + 1] += fy;
            // (η n) × F with n = (−sin θ, cos θ)
            f[NDOF * p.node + 2] += p.eta * (-s * fy - c * fx);
            if let Some(d) = dm.as_deref_mut() {
                d[p.node] += p.eta * (-c * fy + s * fx);
            }
        }
        f
    }

    /// Internal force vector f_int(u) and strain energy; with `jac = Some((c_m, c_k))` also
    /// assembles c_m M + c_k K_T(u) into the Newton matrix.
    fn assemble(&mut self, u: &[f64], f_int: &mut [f64], jac: Option<(f64, f64)>) -> f64 {
        f_int.iter_mut().for_each(|v| *v = 0.0);
        if jac.is_some() {
            self.jac.clear();
        }
        let mut energy = 0.0;
        for e in 0..self.cfg.elements {
            let base = NDOF * 2 * e;
            let mut ue = [0.0; 9];
            ue.copy_from_slice(&u[base..base + 9]);
            let mut fe = [0.0; 9];
            let mut ke = [[0.0; 9]; 9];
            energy += self.element(&ue, &mut fe, jac.map(|_| &mut ke));
            for i in 0..9 {
                f_int[base + i] += fe[i];
            }
            if let Some((_, ck)) = jac {
                for i in 0..9 {
                    for j in 0..9 {
                        self.jac.add(base + i, base + j, ck * ke[i][j]);
                    }
                }
            }
        }
        if let Some((cm, _)) = jac {
            let n = self.n_dofs();
            for i in 0..n {
                for j in i.saturating_sub(BAND)..(i + BAND + 1).min(n) {
                    let m = self.mass.get(i, j);
                    if m != 0.0 {
                        self.jac.add(i, j, cm * m);
                    }
                }
            }
        }
        energy
    }

    /// Strains and resultants at local coordinate ξ of element `e` for the DOFs `u`.
    pub fn resultants(&self, u: &[f64], e: usize, xi: f64) -> Resultants {
        let base = NDOF * 2 * e;
        let (nn, dn) = shape(xi);
        let jinv = 2.0 / self.le;
        let (mut rx, mut ry, mut th, mut kappa) = (1.0, 0.0, 0.0, 0.0);
        for a in 0..3 {
            let d = dn[a] * jinv;
            rx += d * u[base + 3 * a];
            ry += d * u[base + 3 * a + 1];
            th += nn[a] * u[base + 3 * a + 2];
            kappa += d * u[base + 3 * a + 2];
        }
        let (s, c) = th.sin_cos();
        let eps = rx * c + ry * s - 1.0;
        let gam = -rx * s + ry * c;
        Resultants {
            axial: self.ea * eps,
            shear: self.ga * gam,
            moment: self.ei * kappa,
            strain: [eps, gam, kappa],
        }
    }

    /// One element: internal force, strain energy and (optionally) the tangent stiffness.
    fn element(&self, ue: &[f64; 9], fe: &mut [f64; 9], mut ke: Option<&mut [[f64; 9]; 9]>) -> f64 {
        let jac = 0.5 * self.le;
        let jinv = 1.0 / jac;
        let mut energy = 0.0;
        for (xi, w) in GAUSS2 {
            let (nn, dn0) = shape(xi);
            let dn = dn0.map(|d| d * jinv);
            let (mut rx, mut ry, mut th, mut kappa) = (1.0, 0.0, 0.0, 0.0);
            for a in 0..3 {
                rx += dn[a] * ue[3 * a];
                ry += dn[a] * ue[3 * a + 1];
                th += nn[a] * ue[3 * a + 2];
                kappa += dn[a] * ue[3 * a + 2];
            }
            let (s, c) = th.sin_cos();
            let eps = rx * c + ry * s - 1.0;
            let gam = -rx * s + ry * c;
            let (nf, q, m) = (self.ea * eps, self.ga * gam, self.ei * kappa);
            let wj = w * jac;
            energy +=
                0.5 * wj * (self.ea * eps * eps + self.ga * gam * gam + self.ei * kappa * kappa);
            // B: rows δε, δγ, δκ; columns (u_x, u_y, θ) of the three nodes.
            let mut b = [[0.0; 9]; 3];
            for a in 0..3 {
                b[0][3 * a] = c * dn[a];
                b[0][3 * a + 1] = s * dn[a];
                b[0][3 * a + 2] = gam * nn[a];
                b[1][3 * a] = -s * dn[a];
                b[1][3 * a + 1] = c * dn[a];
                b[1][3 * a + 2] = -(1.0 + eps) * nn[a];
                b[2][3 * a + 2] = dn[a];
            }
            let stress = [nf, q, m];
            for i in 0..9 {
                fe[i] += wj * (0..3).map(|k| b[k][i] * stress[k]).sum::<f64>();
            }
            if let Some(ke) = ke.as_deref_mut() {
                let cdiag = [self.ea, self.ga, self.ei];
                for i in 0..9 {
                    for j in 0..9 {
                        ke[i][j] += wj * (0..3).map(|k| b[k][i] * cdiag[k] * b[k][j]).sum::<f64>();
                    }
                }
                // Geometric part: N ∂²ε + Q ∂²γ.
                let gx = -nf * s - q * c;
                let gy = nf * c - q * s;
                let gt = -nf * (1.0 + eps) - q * gam;
                for a in 0..3 {
                    for bb in 0..3 {
                        ke[3 * a][3 * bb + 2] += wj * gx * dn[a] * nn[bb];
                        ke[3 * a + 1][3 * bb + 2] += wj * gy * dn[a] * nn[bb];
                        ke[3 * a + 2][3 * bb] += wj * gx * nn[a] * dn[bb];
                        ke[3 * a + 2][3 * bb + 1] += wj * gy * nn[a] * dn[bb];
                        ke[3 * a + 2][3 * bb + 2] += wj * gt * nn[a] * nn[bb];
                    }
                }
            }
        }
        energy
    }

    /// The tangent stiffness K_T(u) as a band matrix (before the held DOFs are applied).
    pub fn stiffness(&mut self, u: &[f64]) -> Band {
        let mut f = vec![0.0; self.n_dofs()];
        self.assemble(u, &mut f, Some((0.0, 1.0)));
        self.jac.clone()
    }

    /// Internal force f_int(u).
    pub fn internal_force(&mut self, u: &[f64]) -> Vec<f64> {
        let mut f = vec![0.0; self.n_dofs()];
        self.assemble(u, &mut f, None);
        f
    }

    /// a = M⁻¹ (f_ext − f_int) at the committed state with the current loads (call after the
    /// first interface forces are known, so that a sheet floating at rest starts at rest).
    ///
    /// # Errors
    /// A mass matrix that cannot be factorized.
    pub fn reset_acceleration(&mut self) -> Result<(), BoxError> {
        let u = self.state.u.clone();
        let f_ext = self.external_force(&u, 1.0, None);
        let f_int = self.internal_force(&u);
        let mut r: Vec<f64> = (0..self.n_dofs())
            .map(|d| {
                if self.held[d] {
                    0.0
                } else {
                    f_ext[d] - f_int[d]
                }
            })
            .collect();
        let mut m = self.mass.clone();
        for d in 0..self.n_dofs() {
            if self.held[d] {
                m.hold(d);
            }
        }
        m.factorize()
            .map_err(|e| format!("beam mass matrix: {e}"))?;
        m.solve(&mut r);
        self.state.a = r;
        self.state.f_ext = f_ext;
        Ok(())
    }

    /// A copy of the committed state (a checkpoint).
    pub fn save_state(&self) -> State {
        self.state.clone()
    }

    /// Makes `state` the committed state and forgets the last solve.
    ///
    /// # Errors
    /// [`BeamError::Size`] if the state belongs to another beam.
    pub fn restore_state(&mut self, state: &State) -> Result<(), BeamError> {
        let n = self.n_dofs();
        for (what, len) in [
            ("state displacement", state.u.len()),
            ("state velocity", state.v.len()),
            ("state acceleration", state.a.len()),
            ("state external force", state.f_ext.len()),
        ] {
            if len != n {
                return Err(BeamError::Size {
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

    /// Replaces the committed displacement and velocity and recomputes the acceleration.
    ///
    /// # Errors
    /// Wrong lengths, or a mass matrix that cannot be factorized.
    pub fn set_initial_conditions(&mut self, u: &[f64], v: &[f64]) -> Result<(), BoxError> {
        let n = self.n_dofs();
        if u.len() != n || v.len() != n {
            return Err(Box::new(BeamError::Size {
                what: "initial conditions",
                expected: n,
                got: u.len().min(v.len()),
            }));
        }
        self.state.u = u.to_vec();
        self.state.v = v.to_vec();
        for d in 0..n {
            if self.held[d] {
                self.state.u[d] = 0.0;
                self.state.v[d] = 0.0;
            }
        }
        self.reset_acceleration()
    }

    /// The state of the last solve (or the committed state before any).
    pub fn solved_state(&self) -> &State {
        self.trial.as_ref().unwrap_or(&self.state)
    }

    /// Commits the last solve. Returns whether there was one.
    pub fn advance(&mut self) -> bool {
        match self.trial.take() {
            Some(s) => {
                self.state = s;
                true
            }
            None => false,
        }
    }

    /// Displacement of the interface points in `state` (2 per point, m):
    /// u_i + η (n(θ_i) − n(0)).
    pub fn outline_displacement(&self, state: &State) -> Vec<f64> {
        let mut out = Vec::with_capacity(2 * self.outline.len());
        for p in &self.outline {
            let d = &state.u[NDOF * p.node..NDOF * p.node + 3];
            let (s, c) = d[2].sin_cos();
            out.push(d[0] - p.eta * s);
            out.push(d[1] + p.eta * (c - 1.0));
        }
        out
    }

    /// Velocity of the interface points in `state` (2 per point, m/s): the Newmark velocities
    /// of the node, v_i + η θ̇_i (−cos θ_i, −sin θ_i), the time derivative of the displacement
    /// above.
    pub fn outline_velocity(&self, state: &State) -> Vec<f64> {
        let mut out = Vec::with_capacity(2 * self.outline.len());
        for p in &self.outline {
            let k = NDOF * p.node;
            let (s, c) = state.u[k + 2].sin_cos();
            let w = state.v[k + 2];
            out.push(state.v[k] - p.eta * w * c);
            out.push(state.v[k + 1] - p.eta * w * s);
        }
        out
    }

    /// Interface displacement after the last solve.
    pub fn interface_displacement(&self) -> Vec<f64> {
        self.outline_displacement(self.solved_state())
    }

    /// Interface velocity after the last solve.
    pub fn interface_velocity(&self) -> Vec<f64> {
        self.outline_velocity(self.solved_state())
    }

    /// [u_x, u_y, v_x, v_y] of every probe in `state`.
    pub fn probe_values(&self, state: &State) -> Vec<[f64; 4]> {
        self.probes
            .iter()
            .map(|p| {
                let (nn, _) = shape(p.xi);
                let mut q = [0.0; 6];
                for a in 0..3 {
                    let k = NDOF * (2 * p.element + a);
                    for c in 0..3 {
                        q[c] += nn[a] * state.u[k + c];
                        q[3 + c] += nn[a] * state.v[k + c];
                    }
                }
                let (s, c) = q[2].sin_cos();
                [
                    q[0] - p.eta * s,
                    q[1] + p.eta * (c - 1.0),
                    q[3] - p.eta * q[5] * c,
                    q[4] - p.eta * q[5] * s,
                ]
            })
            .collect()
    }

    /// Energies of a state.
    pub fn energies(&mut self, state: &State) -> Energies {
        let mut f = vec![0.0; self.n_dofs()];
        let strain = self.assemble(&state.u, &mut f, None);
        let mut mv = vec![0.0; self.n_dofs()];
        self.mass.mul(&state.v, &mut mv);
        let kinetic = 0.5 * mv.iter().zip(&state.v).map(|(a, b)| a * b).sum::<f64>();
        Energies {
            kinetic,
            strain,
            external_work: state.external_work,
        }
    }

    fn factorize_solve(&mut self, r: &mut [f64], step: usize, time: f64) -> Result<(), BeamError> {
        for d in 0..self.n_dofs() {
            if self.held[d] {
                self.jac.hold(d);
            }
        }
        self.jac.factorize().map_err(|message| BeamError::Linear {
            step,
            time,
            message,
        })?;
        self.jac.solve(r);
        Ok(())
    }

    /// Solves one implicit step of size `dt` from the committed state, without committing it
    /// (generalized-α: M a_{n+1−α_m} + f_int(u_{n+1−α_f}) = f_ext,{n+1−α_f}, Newmark updates;
    /// see [`crate::solver`]). A second call re-solves the same step (a coupling iteration).
    ///
    /// # Errors
    /// [`BeamError::Newton`] on divergence or a NaN, [`BeamError::Linear`] if the Newton
    /// matrix is singular. The committed state is untouched.
    pub fn solve_step(&mut self, dt: f64) -> Result<StepReport, BeamError> {
        let Coefficients {
            alpha_m,
            alpha_f,
            beta,
            gamma,
        } = self.coeff;
        let n = self.n_dofs();
        let (t1, step) = (self.state.time + dt, self.state.step + 1);
        let (u0, v0, a0) = (
            self.state.u.clone(),
            self.state.v.clone(),
            self.state.a.clone(),
        );
        let f_ext0 = self.state.f_ext.clone();
        // Predictor: constant velocity (as the continuum solid).
        let mut u1: Vec<f64> = (0..n)
            .map(|d| {
                if self.held[d] {
                    u0[d]
                } else {
                    u0[d] + dt * v0[d]
                }
            })
            .collect();
        let accel = |u1: &[f64], out: &mut [f64]| {
            for d in 0..n {
                out[d] =
                    (u1[d] - u0[d] - dt * v0[d]) / (beta * dt * dt) - (0.5 - beta) / beta * a0[d];
            }
        };
        let c_mass = (1.0 - alpha_m) / (beta * dt * dt);
        let (mut a1, mut am, mut m_am) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let (mut u_alpha, mut f_int, mut r) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let mut dm = Vec::new();
        let mut f_ext1;
        let (mut residuals, mut increments) = (Vec::new(), Vec::new());
        let tol = self.cfg.newton_tolerance;
        let mut iterations = 0;
        let (mut failed, mut in_row) = (None, 0);
        loop {
            accel(&u1, &mut a1);
            for d in 0..n {
                am[d] = (1.0 - alpha_m) * a1[d] + alpha_m * a0[d];
                u_alpha[d] = (1.0 - alpha_f) * u1[d] + alpha_f * u0[d];
            }
            self.mass.mul(&am, &mut m_am);
            f_ext1 = self.external_force(&u1, 1.0, Some(&mut dm));
            let f_alpha: Vec<f64> = (0..n)
                .map(|d| (1.0 - alpha_f) * f_ext1[d] + alpha_f * f_ext0[d])
                .collect();
            self.assemble(&u_alpha, &mut f_int, Some((c_mass, 1.0 - alpha_f)));
            for d in 0..n {
                r[d] = if self.held[d] {
                    0.0
                } else {
                    m_am[d] + f_int[d] - f_alpha[d]
                };
            }
            let res = norm(&r);
            let scale = norm(&m_am) + norm(&f_int) + norm(&f_alpha);
            let target = tol * scale;
            residuals.push(res);
            let fail = |reason: &str, iterations: usize| BeamError::Newton {
                step,
                time: t1,
                iterations,
                residual: res,
                target,
                reason: reason.into(),
            };
            if !res.is_finite() {
                return Err(fail("residual is not a number", iterations));
            }
            if res <= target || scale == 0.0 {
                break;
            }
            if iterations >= self.cfg.newton_max_iterations {
                let limit = self.cfg.max_failed_steps;
                in_row = self.failed_steps.record(step, true);
                if in_row > limit {
                    let why = too_many_failed_steps(in_row, limit, "beam.max_failed_steps");
                    return Err(fail(&why, iterations));
                }
                tracing::warn!(
                    step,
                    time = t1,
                    solver = "newton",
                    iterations,
                    residual = res,
                    tolerance = target,
                    successive_steps = in_row,
                    "beam: Newton stopped short of its tolerance; the step keeps its last iterate"
                );
                failed = Some(FailedSolve {
                    solver: "newton",
                    iterations,
                    residual: res,
                    tolerance: target,
                });
                break;
            }
            // The follower moments of the interface forces: −(1 − α_f) ∂f_ext/∂θ.
            for (node, d) in dm.iter().enumerate() {
                let k = NDOF * node + 2;
                self.jac.add(k, k, -(1.0 - alpha_f) * d);
            }
            self.factorize_solve(&mut r, step, t1)?;
            for d in 0..n {
                u1[d] -= r[d];
            }
            iterations += 1;
            increments.push(norm(&r));
            let moved = u1
                .iter()
                .zip(&u0)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt();
            if remaining_error(&increments) <= tol * moved {
                accel(&u1, &mut a1);
                f_ext1 = self.external_force(&u1, 1.0, None);
                break;
            }
        }
        let v1: Vec<f64> = (0..n)
            .map(|d| v0[d] + dt * ((1.0 - gamma) * a0[d] + gamma * a1[d]))
            .collect();
        let work: f64 = (0..n)
            .map(|d| 0.5 * (f_ext0[d] + f_ext1[d]) * (u1[d] - u0[d]))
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

    /// One static load step: f_int(u) = λ gravity + interface forces × λ from the committed
    /// displacement, committed on success (time = λ).
    ///
    /// # Errors
    /// As [`Beam::solve_step`].
    pub fn static_step(&mut self, lambda: f64) -> Result<StepReport, BeamError> {
        let n = self.n_dofs();
        let step = self.state.step + 1;
        let saved = self.interface_forces.clone();
        self.interface_forces.iter_mut().for_each(|f| *f *= lambda);
        let result = self
            .static_solve(lambda, step)
            .map(|(u, report)| (self.external_force(&u, lambda, None), u, report));
        self.interface_forces = saved;
        let (f_ext, u, report) = result?;
        self.state = State {
            time: lambda,
            step,
            u,
            v: vec![0.0; n],
            a: vec![0.0; n],
            f_ext,
            external_work: self.state.external_work,
        };
        self.trial = None;
        Ok(report)
    }

    fn static_solve(
        &mut self,
        lambda: f64,
        step: usize,
    ) -> Result<(Vec<f64>, StepReport), BeamError> {
        let n = self.n_dofs();
        let mut u = self.state.u.clone();
        let mut f_int = vec![0.0; n];
        let mut r = vec![0.0; n];
        let mut dm = Vec::new();
        let (mut residuals, mut increments) = (Vec::new(), Vec::new());
        let tol = self.cfg.newton_tolerance;
        let mut iterations = 0;
        loop {
            let f_ext = self.external_force(&u, lambda, Some(&mut dm));
            self.assemble(&u, &mut f_int, Some((0.0, 1.0)));
            for d in 0..n {
                r[d] = if self.held[d] {
                    0.0
                } else {
                    f_int[d] - f_ext[d]
                };
            }
            let res = norm(&r);
            let target = tol * (norm(&f_int) + norm(&f_ext));
            residuals.push(res);
            if !res.is_finite() || iterations >= self.cfg.newton_max_iterations {
                return Err(BeamError::Newton {
                    step,
                    time: lambda,
                    iterations,
                    residual: res,
                    target,
                    reason: if res.is_finite() {
                        "no convergence".into()
                    } else {
                        "residual is not a number".into()
                    },
                });
            }
            if res <= target {
                break;
            }
            for (node, d) in dm.iter().enumerate() {
                let k = NDOF * node + 2;
                self.jac.add(k, k, -d);
            }
            self.factorize_solve(&mut r, step, lambda)?;
            for d in 0..n {
                u[d] -= r[d];
            }
            iterations += 1;
            increments.push(norm(&r));
            let moved = u
                .iter()
                .zip(&self.state.u)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt();
            if remaining_error(&increments) <= tol * moved {
                break;
            }
        }
        Ok((u, StepReport::converged(iterations, residuals, increments)))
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
}

#[cfg(test)]
mod tests {
    use super::*;

    fn beam(elements: usize) -> Beam {
        let mut cfg = BeamConfig::sheet(1.0, 0.01, elements, 905.0, 1.6e9, 0.4);
        cfg.origin = [1.5, 0.29];
        Beam::new(cfg).unwrap()
    }

    /// A deformed state: bending, stretching and large rotations.
    fn deformed(b: &Beam) -> Vec<f64> {
        let mut u = vec![0.0; b.n_dofs()];
        for i in 0..b.n_nodes() {
            let s = i as f64 / (b.n_nodes() - 1) as f64;
            u[NDOF * i] = 0.01 * (3.0 * s).sin() - 0.2 * s * s;
            u[NDOF * i + 1] = 0.3 * s * s + 0.01 * (5.0 * s).cos();
            u[NDOF * i + 2] = 0.9 * s + 0.05 * (7.0 * s).sin();
        }
        u
    }

    /// Rigid rotation by φ about c with angular velocity ω: the outline points move exactly as
    /// the rigid body (rotation of ±t/2 along the normal), and nothing is strained.
    #[test]
    fn outline_follows_the_section_rotation() {
        let mut b = beam(6);
        let (phi, omega, c) = (1.1f64, 0.7, [1.8, 0.2]);
        let (s, co) = phi.sin_cos();
        let rot = |p: [f64; 2]| {
            let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
            [c[0] + co * dx - s * dy, c[1] + s * dx + co * dy]
        };
        let mut state = b.save_state();
        for i in 0..b.n_nodes() {
            let x = b.node_reference(i);
            let y = rot(x);
            state.u[NDOF * i] = y[0] - x[0];
            state.u[NDOF * i + 1] = y[1] - x[1];
            state.u[NDOF * i + 2] = phi;
            state.v[NDOF * i] = -omega * (y[1] - c[1]);
            state.v[NDOF * i + 1] = omega * (y[0] - c[0]);
            state.v[NDOF * i + 2] = omega;
        }
        let d = b.outline_displacement(&state);
        let v = b.outline_velocity(&state);
        for (k, p) in b.interface().points.iter().enumerate() {
            let y = rot(*p);
            assert!((p[0] + d[2 * k] - y[0]).abs() < 1e-14, "{k}");
            assert!((p[1] + d[2 * k + 1] - y[1]).abs() < 1e-14, "{k}");
            assert!((v[2 * k] + omega * (y[1] - c[1])).abs() < 1e-14, "{k}");
            assert!((v[2 * k + 1] - omega * (y[0] - c[0])).abs() < 1e-14, "{k}");
        }
        let f = b.internal_force(&state.u);
        assert!(f.iter().all(|v| v.abs() < 1e-6), "{f:?}");
        assert!(b.energies(&state).strain < 1e-12);
    }

    /// The outline: 2 points per node plus the end centres, valid, counter-clockwise, with
    /// the reference rectangle's corners.
    #[test]
    fn outline_geometry() {
        let b = beam(4);
        let g = b.interface();
        g.validate().unwrap();
        assert_eq!(g.points.len(), 2 * 9 + 2);
        assert_eq!(g.segments.len(), 4 + 1 + 4 + 1);
        assert_eq!(g.patches, ["bottom", "right", "top", "left"]);
        let xs = g.points.iter().map(|p| p[0]);
        let ys = g.points.iter().map(|p| p[1]);
        assert_eq!(xs.clone().fold(f64::INFINITY, f64::min), 1.5);
        assert_eq!(xs.fold(f64::NEG_INFINITY, f64::max), 2.5);
        assert_eq!(ys.clone().fold(f64::INFINITY, f64::min), 0.29);
        assert!((ys.fold(f64::NEG_INFINITY, f64::max) - 0.30).abs() < 1e-15);
        // signed area of the polygon of segment ends: + t L (counter-clockwise)
        let area: f64 = g
            .segments
            .iter()
            .map(|s| {
                let (a, c) = (g.points[s[0] as usize], g.points[s[1] as usize]);
                0.5 * (a[0] * c[1] - c[0] * a[1])
            })
            .sum();
        assert!((area - 0.01).abs() < 1e-12, "{area}");
    }

    /// Forces on the outline points of a rotated sheet reduce to node forces and moments with
    /// the same total force and the same total moment about any point.
    #[test]
    fn force_reduction_conserves_force_and_moment() {
        let mut b = beam(5);
        let u = deformed(&b);
        let state = State {
            u: u.clone(),
            ..b.save_state()
        };
        let np = b.outline().len();
        let f: Vec<f64> = (0..2 * np)
            .map(|k| ((k * 13 + 5) as f64 * 0.71).sin())
            .collect();
        b.set_interface_nodal_forces(&f).unwrap();
        let g = b.external_force(&u, 0.0, None);
        let d = b.outline_displacement(&state);
        let o = [0.3, -1.2];
        let (mut fp, mut mp) = ([0.0; 2], 0.0);
        for (k, p) in b.interface().points.iter().enumerate() {
            let x = [p[0] + d[2 * k] - o[0], p[1] + d[2 * k + 1] - o[1]];
            fp[0] += f[2 * k];
            fp[1] += f[2 * k + 1];
            mp += x[0] * f[2 * k + 1] - x[1] * f[2 * k];
        }
        let (mut fnod, mut mn) = ([0.0; 2], 0.0);
        for i in 0..b.n_nodes() {
            let r = b.node_reference(i);
            let x = [r[0] + u[NDOF * i] - o[0], r[1] + u[NDOF * i + 1] - o[1]];
            let (fx, fy, m) = (g[NDOF * i], g[NDOF * i + 1], g[NDOF * i + 2]);
            fnod[0] += fx;
            fnod[1] += fy;
            mn += x[0] * fy - x[1] * fx + m;
        }
        assert!((fp[0] - fnod[0]).abs() < 1e-13 && (fp[1] - fnod[1]).abs() < 1e-13);
        assert!((mp - mn).abs() < 1e-12, "{mp} {mn}");
    }

    /// The Newton tangent (internal and load parts) is the derivative of the residual, checked
    /// by central differences at a strongly deformed state.
    #[test]
    fn tangent_is_consistent() {
        let mut b = beam(3);
        let u = deformed(&b);
        let np = b.outline().len();
        let f: Vec<f64> = (0..2 * np)
            .map(|k| 1e3 * ((k * 7 + 1) as f64).cos())
            .collect();
        b.set_interface_nodal_forces(&f).unwrap();
        let k = b.stiffness(&u);
        let mut dm = Vec::new();
        b.external_force(&u, 1.0, Some(&mut dm));
        let n = b.n_dofs();
        let r = |b: &mut Beam, u: &[f64]| -> Vec<f64> {
            let fi = b.internal_force(u);
            let fe = b.external_force(u, 1.0, None);
            fi.iter().zip(&fe).map(|(a, c)| a - c).collect()
        };
        let scale = (0..n).map(|i| k.get(i, i).abs()).fold(0.0, f64::max);
        for j in 0..n {
            let h = if j % 3 == 2 { 1e-6 } else { 1e-7 };
            let (mut up, mut um) = (u.clone(), u.clone());
            up[j] += h;
            um[j] -= h;
            let (rp, rm) = (r(&mut b, &up), r(&mut b, &um));
            for i in 0..n {
                let fd = (rp[i] - rm[i]) / (2.0 * h);
                let mut an = k.get(i, j);
                if i == j && i % 3 == 2 {
                    an -= dm[i / 3];
                }
                assert!(
                    (fd - an).abs() < 1e-6 * scale,
                    "K[{i}][{j}]: {an} vs finite difference {fd}"
                );
            }
        }
    }

    /// Undamped free vibration (Newmark average acceleration) of the clamped sheet released
    /// from a bent shape: the total energy stays put, and a checkpoint restores the step
    /// exactly.
    #[test]
    fn newmark_conserves_energy_and_restores() {
        let mut cfg = BeamConfig::sheet(1.0, 0.01, 8, 905.0, 1.6e9, 0.4);
        cfg.fixed.push(super::super::config::Fixed {
            patch: Some("left".into()),
            point: None,
            components: crate::config::HeldComponents::Xy,
        });
        // Released from the static shape under a tip load (tip deflection 5 % of L).
        let mut b = Beam::new(cfg).unwrap();
        let tip = b
            .outline()
            .iter()
            .position(|p| p.node == b.n_nodes() - 1 && p.eta == 0.0)
            .unwrap();
        let mut f = vec![0.0; 2 * b.outline().len()];
        f[2 * tip + 1] = 3.0 * 0.05 * b.config().bending_stiffness();
        b.set_interface_nodal_forces(&f).unwrap();
        b.static_step(1.0).unwrap();
        let u0 = b.state().u.clone();
        b.set_interface_nodal_forces(&vec![0.0; f.len()]).unwrap();
        b.set_initial_conditions(&u0, &vec![0.0; u0.len()]).unwrap();
        let e0 = b.energies(&b.save_state()).total();
        let mut dev: f64 = 0.0;
        for _ in 0..200 {
            b.solve_step(2e-3).unwrap();
            b.advance();
            dev = dev.max((b.energies(&b.save_state()).total() - e0).abs());
        }
        eprintln!("energy deviation {:.3e} of {e0:.6e}", dev / e0);
        // Average acceleration conserves energy exactly only for a linear system; the
        // continuum solid asks for 0.1 % over 50 periods.
        assert!(dev < 1e-4 * e0, "{dev} of {e0}");
        let start = b.save_state();
        b.solve_step(2e-3).unwrap();
        let first = b.interface_displacement();
        b.restore_state(&start).unwrap();
        b.solve_step(2e-3).unwrap();
        assert_eq!(first, b.interface_displacement());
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

    /// Newton limited to one iteration under a tip load that bends the clamped sheet far
    /// (a nonlinear response): each step keeps its last iterate and reports the failed
    /// solve, warned with step, time, solver, iterations and residual; a re-solve of a
    /// step counts once; the step after `max_failed_steps` such steps in a row fails.
    #[test]
    fn newton_stopped_short_is_counted_warned_and_stops_past_the_limit() {
        let mut cfg = BeamConfig::sheet(1.0, 0.01, 8, 905.0, 1.6e9, 0.4);
        cfg.fixed.push(super::super::config::Fixed {
            patch: Some("left".into()),
            point: None,
            components: crate::config::HeldComponents::Xy,
        });
        cfg.newton_max_iterations = 1;
        cfg.max_failed_steps = 2;
        let mut b = Beam::new(cfg).unwrap();
        let tip = b
            .outline()
            .iter()
            .position(|p| p.node == b.n_nodes() - 1 && p.eta == 0.0)
            .unwrap();
        let mut f = vec![0.0; 2 * b.outline().len()];
        // static tip deflection 3 L by linear theory
        f[2 * tip + 1] = -9.0 * b.config().bending_stiffness();
        b.set_interface_nodal_forces(&f).unwrap();
        let dt = 0.05;
        let (r, log) = capture_warnings(|| b.solve_step(dt).unwrap());
        assert_eq!((r.failed_solves, r.failed_steps_in_row), (1, 1), "{r:?}");
        let worst = r.worst_failed.unwrap();
        assert_eq!((worst.solver, worst.iterations), ("newton", 1));
        assert!(worst.residual > worst.tolerance, "{worst:?}");
        for want in [
            "WARN",
            "step=1",
            "time=0.05",
            "solver=\"newton\"",
            "iterations=1",
            "residual=",
            "tolerance=",
            "successive_steps=1",
        ] {
            assert!(log.contains(want), "{want} in {log}");
        }
        assert!(b.advance());
        let start = b.save_state();
        assert_eq!(b.solve_step(dt).unwrap().failed_steps_in_row, 2);
        b.restore_state(&start).unwrap();
        assert_eq!(b.solve_step(dt).unwrap().failed_steps_in_row, 2);
        assert!(b.advance());
        let e = b.solve_step(dt).unwrap_err();
        let BeamError::Newton {
            step,
            iterations,
            ref reason,
            ..
        } = e
        else {
            panic!("{e}");
        };
        assert_eq!((step, iterations), (3, 1), "{e}");
        assert_eq!(
            reason,
            "no convergence in 3 successive steps (more than beam.max_failed_steps = 2)"
        );
        assert!(
            e.to_string().starts_with("Newton failed at step 3, "),
            "{e}"
        );
    }
}
