//! The `[solid]` section of a case file, field by field.
//!
//! ```toml
//! [solid]
//! length = 1.0                 # m
//! thickness = 0.01             # m
//! cells = [100, 4]             # n_x, n_y
//! density = 905.0              # kg/m^3
//! youngs_modulus = 1.6e9       # Pa
//! poisson_ratio = 0.4
//! gravity = [0.0, -9.81]       # m/s^2
//!
//! [[solid.fixed]]              # u_x = 0 at the middle of the bottom face (paper 2.4)
//! point = [0.5, 0.0]
//! components = "x"
//!
//! [[solid.traction]]           # dead load per reference area, expressions in x, y, t
//! patch = "top"
//! y = "-100*sin(2*pi*t)"
//!
//! [[solid.probe]]
//! name = "tip"
//! position = [1.0, 0.005]
//! ```
//!
//! Every field is SI. Positions are in the reference (undeformed) configuration. The body is
//! the rectangle `origin .. origin + [length, thickness]`, meshed with `cells[0] x cells[1]`
//! 9-node quadrilaterals; its boundary patches are `bottom` (y = min), `right` (x = max),
//! `top` (y = max) and `left` (x = min).

use crate::expr::Expr;
use ipc_schema::case::{CaseError, require};
use serde::{Deserialize, Serialize};

/// Largest `solid.max_failed_steps` and `beam.max_failed_steps` (a million steps: longer
/// than any run; a larger value is a mistake, not a wish for no limit).
pub const MAX_FAILED_STEPS_LIMIT: usize = 1_000_000;

/// Names of the four boundary patches of the meshed rectangle.
pub const PATCHES: [&str; 4] = ["bottom", "right", "top", "left"];

/// Plane-strain or plane-stress kinematics of the 2D model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Plane {
    /// ε_zz = 0: a sheet that is long in the third direction (the ice sheet across the tank).
    Strain,
    /// σ_zz = 0: a thin membrane in its own plane.
    Stress,
}

/// What the standalone `run` solves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Analysis {
    /// Implicit dynamics from `0` to `end_time` with steps of `time_step`.
    Dynamic,
    /// Static equilibrium under the loads at t = 0, reached by a load ramp in `load_steps`.
    Static,
}

/// Time integrator of the implicit dynamics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Newmark average acceleration (γ = 1/2, β = 1/4): second order, unconditionally stable,
    /// no numerical damping.
    Newmark,
    /// Chung–Hulbert generalized-α; numerical damping set by `rho_infinity`.
    GeneralizedAlpha,
}

/// When the Newton Jacobian of a time step is rebuilt.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Tangent {
    /// Full Newton–Raphson: consistent tangent assembled and factorized every iteration
    /// (quadratic convergence).
    EveryIteration,
    /// Modified Newton within a step: the consistent tangent of the first iteration is kept
    /// while the updates contract by 100x or more per iteration, else rebuilt. Saves one
    /// tangent assembly and factorization per step when a step moves little (small Δt).
    FirstIteration,
}

/// A disc cut out of the rectangle's left end (centre in m, radius in m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Circle {
    /// Centre (m).
    pub centre: [f64; 2],
    /// Radius (m), > 0.
    pub radius: f64,
}

/// A displacement constraint u_i = 0 on a whole patch or at one point.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fixed {
    /// Patch whose nodes are held (`bottom`, `right`, `top`, `left`). Give either `patch` or
    /// `point`.
    #[serde(default)]
    pub patch: Option<String>,
    /// Reference position (m) of a single held point; it must lie in the body and is moved to
    /// the nearest mesh node (the distance is logged).
    #[serde(default)]
    pub point: Option<[f64; 2]>,
    /// Held displacement components: `"x"`, `"y"` or `"xy"` (default `"xy"`).
    #[serde(default)]
    pub components: HeldComponents,
}

/// `components` of a held patch or point (`solid.fixed`, `beam.fixed`): which displacement
/// components are held. An unknown choice is refused as the case file is read.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum HeldComponents {
    /// `"x"`: u_x alone.
    #[serde(rename = "x")]
    X,
    /// `"y"`: u_y alone.
    #[serde(rename = "y")]
    Y,
    /// `"xy"`: both.
    #[default]
    #[serde(rename = "xy")]
    Xy,
}

impl HeldComponents {
    /// The held components' indices (0: x, 1: y).
    pub fn indices(self) -> &'static [usize] {
        match self {
            HeldComponents::X => &[0],
            HeldComponents::Y => &[1],
            HeldComponents::Xy => &[0, 1],
        }
    }
}

/// A prescribed traction (force per reference area, N/m^2, global axes, dead load) on a patch.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Traction {
    /// Patch that carries the traction.
    pub patch: String,
    /// x component (N/m^2) as an expression of the reference position `x`, `y` (m) and time
    /// `t` (s); operators `+ - * / ^`, functions `sin cos tan exp ln sqrt abs tanh`, constant
    /// `pi`. Default `"0"`.
    #[serde(default = "zero_expr")]
    pub x: String,
    /// y component (N/m^2), as `x`. Default `"0"`.
    #[serde(default = "zero_expr")]
    pub y: String,
}

fn zero_expr() -> String {
    "0".into()
}

/// A named point whose displacement and velocity are written to `points.csv` every step.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Probe {
    /// Column prefix in `points.csv` (letters, digits, `_`).
    pub name: String,
    /// Reference position (m); must lie in the body (interpolated with the element's shape
    /// functions).
    pub position: [f64; 2],
}

/// The `[solid]` section.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolidConfig {
    /// Length of the reference rectangle along x (m), > 0. Required.
    pub length: f64,
    /// Thickness of the reference rectangle along y (m), > 0. Required.
    pub thickness: f64,
    /// Lower-left corner of the reference rectangle (m). Default `[0, 0]`.
    #[serde(default)]
    pub origin: [f64; 2],
    /// A disc removed from the rectangle's left end, e.g. the Turek–Hron cylinder: the body is
    /// the rectangle minus the disc and its left edge (patch `left`) is the disc's arc. The
    /// disc must span the whole thickness and contain the rectangle's left edge. Default none
    /// (a straight left end).
    #[serde(default)]
    pub cut_circle: Option<Circle>,
    /// Cells along x and along y, each >= 1. Required. (The paper's ice mesh is `[100, 4]`.)
    pub cells: [usize; 2],
    /// Grading per direction: ratio of the last to the first cell size (> 0; 1 is uniform).
    /// Default `[1, 1]`.
    #[serde(default = "unit_grading")]
    pub grading: [f64; 2],
    /// Mass density ρ in the reference configuration (kg/m^3), > 0. Required.
    pub density: f64,
    /// Young's modulus E (Pa), > 0. Required.
    pub youngs_modulus: f64,
    /// Poisson's ratio ν, in (-1, 0.5). Required.
    pub poisson_ratio: f64,
    /// `"strain"` (default) or `"stress"`.
    #[serde(default = "default_plane")]
    pub plane: Plane,
    /// Gravitational acceleration applied as a body force ρ g (m/s^2). Default `[0, 0]`.
    /// Buoyancy is not added here: it comes from the fluid pressure on the bottom patch.
    #[serde(default)]
    pub gravity: [f64; 2],
    /// `"dynamic"` (default) or `"static"` (standalone `run` only; in coupled mode the solver
    /// is always dynamic).
    #[serde(default = "default_analysis")]
    pub analysis: Analysis,
    /// `"newmark"` (default, no numerical damping) or `"generalized_alpha"`.
    #[serde(default = "default_integrator")]
    pub integrator: Integrator,
    /// Spectral radius at infinite frequency of generalized-α, in [0, 1]: 1 = no numerical
    /// damping, 0 = annihilates the highest frequencies in one step. Default 0.9.
    #[serde(default = "default_rho_inf")]
    pub rho_infinity: f64,
    /// Time step of a standalone dynamic run (s), > 0. Default 0.001. In coupled mode the
    /// coupler sets the step.
    #[serde(default = "default_dt")]
    pub time_step: f64,
    /// End time of a standalone dynamic run (s), > 0. Default 1.
    #[serde(default = "default_end_time")]
    pub end_time: f64,
    /// Number of load increments of a static run, >= 1. Default 10.
    #[serde(default = "default_load_steps")]
    pub load_steps: usize,
    /// Newton stops when the residual norm is below `newton_tolerance` times the norm of the
    /// forces in balance (internal + inertial + external), or when the displacement error
    /// left after an update (estimated from the update and the observed contraction rate) is
    /// below `newton_tolerance` times the displacement change of the step. Default 1e-8, in
    /// (0, 1).
    #[serde(default = "default_newton_tol")]
    pub newton_tolerance: f64,
    /// `"every_iteration"` (default, full Newton) or `"first_iteration"` (dynamic steps keep
    /// the first iteration's factorized Jacobian while it converges fast; see [`Tangent`]).
    #[serde(default = "default_tangent")]
    pub tangent: Tangent,
    /// Newton iterations per step before the step is declared diverged, >= 1. Default 25.
    #[serde(default = "default_newton_max")]
    pub newton_max_iterations: usize,
    /// Successive dynamic steps whose Newton may stop at `newton_max_iterations` short of its
    /// tolerance before the run stops, 0..=1000000. Default 0: the first such step stops the
    /// run (an iterate out of equilibrium is not kept). With N > 0 such a step keeps its last
    /// iterate, is warned about (step, time, iterations, residual, tolerance) and counted
    /// in its [`crate::StepReport`]; the run stops in the (N+1)-th successive one. A
    /// re-solve of the same step (a coupling iteration) counts once. Static load steps and a
    /// factorization that fails stop the run at once.
    #[serde(default)]
    pub max_failed_steps: usize,
    /// Interval between VTK outputs (s); 0 writes only the initial and final states.
    /// Default 0. In a static run every load step is written when > 0.
    #[serde(default)]
    pub vtk_interval: f64,
    /// Patches coupled to the fluid (their nodes form the interface). Default all four.
    #[serde(default = "default_interface")]
    pub interface: Vec<String>,
    /// Displacement constraints. Default none.
    #[serde(default)]
    pub fixed: Vec<Fixed>,
    /// Prescribed tractions. Default none.
    #[serde(default)]
    pub traction: Vec<Traction>,
    /// Probes written to `points.csv`. Default none.
    #[serde(default)]
    pub probe: Vec<Probe>,
}

fn unit_grading() -> [f64; 2] {
    [1.0, 1.0]
}
fn default_plane() -> Plane {
    Plane::Strain
}
fn default_analysis() -> Analysis {
    Analysis::Dynamic
}
fn default_integrator() -> Integrator {
    Integrator::Newmark
}
fn default_rho_inf() -> f64 {
    0.9
}
fn default_dt() -> f64 {
    1e-3
}
fn default_end_time() -> f64 {
    1.0
}
fn default_load_steps() -> usize {
    10
}
fn default_newton_tol() -> f64 {
    1e-8
}
fn default_tangent() -> Tangent {
    Tangent::EveryIteration
}
fn default_newton_max() -> usize {
    25
}
fn default_interface() -> Vec<String> {
    PATCHES.iter().map(|s| s.to_string()).collect()
}

/// Estimated memory of one cell of the solid, bytes: the element's share of the assembled
/// Jacobian and of its sparse factorization (fill-in of a 2D mesh of quadratic elements),
/// the state vectors and the element data.
pub const SOLID_BYTES_PER_CELL: f64 = 20_000.0;

fn positive(field: &str, v: f64) -> Result<(), CaseError> {
    require(
        v.is_finite() && v > 0.0,
        field,
        v,
        "must be a finite number > 0",
    )
}

fn known_patch(field: &str, name: &str) -> Result<(), CaseError> {
    require(
        PATCHES.contains(&name),
        field,
        format!("\"{name}\""),
        "must be one of \"bottom\", \"right\", \"top\", \"left\"",
    )
}

impl SolidConfig {
    /// A uniform-mesh, load-free configuration with default numerics; the starting point of
    /// the verification cases built in code.
    pub fn rectangle(
        length: f64,
        thickness: f64,
        cells: [usize; 2],
        density: f64,
        youngs_modulus: f64,
        poisson_ratio: f64,
    ) -> Self {
        SolidConfig {
            length,
            thickness,
            origin: [0.0, 0.0],
            cut_circle: None,
            cells,
            grading: unit_grading(),
            density,
            youngs_modulus,
            poisson_ratio,
            plane: Plane::Strain,
            gravity: [0.0, 0.0],
            analysis: Analysis::Dynamic,
            integrator: Integrator::Newmark,
            rho_infinity: default_rho_inf(),
            time_step: default_dt(),
            end_time: default_end_time(),
            load_steps: default_load_steps(),
            newton_tolerance: default_newton_tol(),
            tangent: default_tangent(),
            newton_max_iterations: default_newton_max(),
            max_failed_steps: 0,
            vtk_interval: 0.0,
            interface: default_interface(),
            fixed: Vec::new(),
            traction: Vec::new(),
            probe: Vec::new(),
        }
    }

    /// Checks every value; the error names the dotted field, the value and what is allowed.
    pub fn validate(&self) -> Result<(), CaseError> {
        positive("solid.length", self.length)?;
        positive("solid.thickness", self.thickness)?;
        for (i, o) in self.origin.iter().enumerate() {
            require(
                o.is_finite(),
                &format!("solid.origin[{i}]"),
                o,
                "must be finite",
            )?;
        }
        if let Some(c) = &self.cut_circle {
            positive("solid.cut_circle.radius", c.radius)?;
            for (i, v) in c.centre.iter().enumerate() {
                require(
                    v.is_finite(),
                    &format!("solid.cut_circle.centre[{i}]"),
                    v,
                    "must be finite",
                )?;
            }
            let [x0, y0] = self.origin;
            let dy = (y0 - c.centre[1])
                .abs()
                .max((y0 + self.thickness - c.centre[1]).abs());
            let value = format!(
                "{{ centre = [{}, {}], radius = {} }}",
                c.centre[0], c.centre[1], c.radius
            );
            require(
                dy < c.radius,
                "solid.cut_circle",
                &value,
                "the disc must span the whole thickness of the rectangle",
            )?;
            let inner = c.centre[0] - (c.radius * c.radius - dy * dy).sqrt();
            require(
                x0 >= inner - 1e-12 * c.radius,
                "solid.cut_circle",
                &value,
                "the disc must contain the rectangle's left edge",
            )?;
            require(
                c.centre[0] + c.radius < x0 + self.length,
                "solid.cut_circle",
                &value,
                "the disc must end left of the rectangle's right end",
            )?;
        }
        for (i, &n) in self.cells.iter().enumerate() {
            require(
                (1..=100_000).contains(&n),
                &format!("solid.cells[{i}]"),
                n,
                "must be at least 1 (and at most 100000)",
            )?;
        }
        ipc_schema::case::require_memory(
            "solid.cells",
            format!("[{}, {}]", self.cells[0], self.cells[1]),
            "the solid's mesh",
            self.cells[0] as f64 * self.cells[1] as f64,
            SOLID_BYTES_PER_CELL,
        )?;
        let total = self.cells[0].saturating_mul(self.cells[1]);
        require(
            total <= 250_000,
            "solid.cells",
            format!("[{}, {}]", self.cells[0], self.cells[1]),
            "at most 250000 cells in all (a direct solver on a 2D sheet)",
        )?;
        for (i, &g) in self.grading.iter().enumerate() {
            positive(&format!("solid.grading[{i}]"), g)?;
        }
        positive("solid.density", self.density)?;
        positive("solid.youngs_modulus", self.youngs_modulus)?;
        let nu = self.poisson_ratio;
        require(
            nu.is_finite() && nu > -1.0 && nu < 0.5,
            "solid.poisson_ratio",
            nu,
            "must lie in (-1, 0.5)",
        )?;
        for (i, g) in self.gravity.iter().enumerate() {
            require(
                g.is_finite(),
                &format!("solid.gravity[{i}]"),
                g,
                "must be finite",
            )?;
        }
        let r = self.rho_infinity;
        require(
            r.is_finite() && (0.0..=1.0).contains(&r),
            "solid.rho_infinity",
            r,
            "must lie in [0, 1]",
        )?;
        positive("solid.time_step", self.time_step)?;
        positive("solid.end_time", self.end_time)?;
        require(
            self.load_steps >= 1,
            "solid.load_steps",
            self.load_steps,
            "must be >= 1",
        )?;
        let tol = self.newton_tolerance;
        require(
            tol.is_finite() && tol > 0.0 && tol < 1.0,
            "solid.newton_tolerance",
            tol,
            "must lie in (0, 1)",
        )?;
        require(
            self.newton_max_iterations >= 1,
            "solid.newton_max_iterations",
            self.newton_max_iterations,
            "must be >= 1",
        )?;
        require(
            self.max_failed_steps <= MAX_FAILED_STEPS_LIMIT,
            "solid.max_failed_steps",
            self.max_failed_steps,
            "must be 0..=1000000",
        )?;
        require(
            self.vtk_interval.is_finite() && self.vtk_interval >= 0.0,
            "solid.vtk_interval",
            self.vtk_interval,
            "must be a finite number >= 0",
        )?;
        for (i, p) in self.interface.iter().enumerate() {
            known_patch(&format!("solid.interface[{i}]"), p)?;
        }
        for (i, f) in self.fixed.iter().enumerate() {
            let field = format!("solid.fixed[{i}]");
            match (&f.patch, &f.point) {
                (Some(p), None) => known_patch(&format!("{field}.patch"), p)?,
                (None, Some(pt)) => self.inside(&format!("{field}.point"), *pt)?,
                (Some(_), Some(_)) => {
                    return Err(CaseError::invalid(
                        field,
                        "both patch and point",
                        "give either `patch` or `point`, not both",
                    ));
                }
                (None, None) => {
                    return Err(CaseError::invalid(
                        field,
                        "neither patch nor point",
                        "give `patch` (a patch name) or `point` ([x, y] in m)",
                    ));
                }
            }
        }
        for (i, t) in self.traction.iter().enumerate() {
            let field = format!("solid.traction[{i}]");
            known_patch(&format!("{field}.patch"), &t.patch)?;
            for (c, text) in [("x", &t.x), ("y", &t.y)] {
                Expr::parse(text).map_err(|e| {
                    CaseError::invalid(format!("{field}.{c}"), format!("\"{text}\""), e)
                })?;
            }
        }
        for (i, p) in self.probe.iter().enumerate() {
            let field = format!("solid.probe[{i}]");
            require(
                !p.name.is_empty()
                    && p.name
                        .chars()
                        .all(|c| c.is_ascii_alphanumeric() || c == '_'),
                &format!("{field}.name"),
                format!("\"{}\"", p.name),
                "must be non-empty letters, digits or '_'",
            )?;
            ipc_schema::case::require_unique(
                self.probe[..=i].iter().map(|q| q.name.as_str()),
                |k| format!("solid.probe[{k}].name"),
            )?;
            self.inside(&format!("{field}.position"), p.position)?;
        }
        Ok(())
    }

    /// Refuses a reference position outside the rectangle (with a tolerance of 1e-9 of its
    /// size).
    fn inside(&self, field: &str, p: [f64; 2]) -> Result<(), CaseError> {
        let tol = 1e-9 * self.length.max(self.thickness);
        let [x0, y0] = self.origin;
        let ok = p.iter().all(|c| c.is_finite())
            && p[0] >= self.left_end(p[1]) - tol
            && p[0] <= x0 + self.length + tol
            && p[1] >= y0 - tol
            && p[1] <= y0 + self.thickness + tol;
        require(
            ok,
            field,
            format!("[{}, {}]", p[0], p[1]),
            &format!(
                "lies outside the body x in [{}, {}], y in [{}, {}]{}",
                x0,
                x0 + self.length,
                y0,
                y0 + self.thickness,
                if self.cut_circle.is_some() {
                    " minus the cut_circle"
                } else {
                    ""
                }
            ),
        )
    }

    /// x of the body's left end at height y: the rectangle's, or the arc of `cut_circle`.
    pub fn left_end(&self, y: f64) -> f64 {
        match &self.cut_circle {
            None => self.origin[0],
            Some(c) => {
                let dy = y - c.centre[1];
                c.centre[0] + (c.radius * c.radius - dy * dy).max(0.0).sqrt()
            }
        }
    }

    /// Lamé constants (G, Λ) of paper eqs. 16–17, G = E/(2(1+ν)), Λ = νE/((1+ν)(1−2ν)); in
    /// plane stress Λ is replaced by 2ΛG/(Λ+2G), which enforces σ_zz = 0.
    pub fn lame(&self) -> (f64, f64) {
        let (e, nu) = (self.youngs_modulus, self.poisson_ratio);
        let g = e / (2.0 * (1.0 + nu));
        let l = nu * e / ((1.0 + nu) * (1.0 - 2.0 * nu));
        match self.plane {
            Plane::Strain => (g, l),
            Plane::Stress => (g, 2.0 * l * g / (l + 2.0 * g)),
        }
    }

    /// Bending stiffness per unit width, D = E t³/(12(1−ν²)) in plane strain, E t³/12 in plane
    /// stress (N m).
    pub fn bending_stiffness(&self) -> f64 {
        let t3 = self.thickness.powi(3);
        match self.plane {
            Plane::Strain => self.youngs_modulus * t3 / (12.0 * (1.0 - self.poisson_ratio.powi(2))),
            Plane::Stress => self.youngs_modulus * t3 / 12.0,
        }
    }
}
