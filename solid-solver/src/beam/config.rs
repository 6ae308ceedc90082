//! The `[beam]` section of a case file, read by `beam-solver` (the solid of a case with
//! `coupling.solid = "beam-solver"`), field by field.
//!
//! `beam-solver` owns a section of its own rather than reading `[solid]`, which belongs to
//! `solid-solver` (each executable validates only what it owns, and a mesh field such as
//! `solid.cells` means nothing to a beam). Where a field means the same as in `[solid]` it
//! has the same name and units: `length`, `thickness`, `origin`, `density`, `youngs_modulus`,
//! `poisson_ratio`, `plane`, `gravity`, `integrator`, `rho_infinity`, `newton_tolerance`,
//! `newton_max_iterations`, `max_failed_steps`, `vtk_interval`, `interface`, `fixed`, `probe`. So a `[solid]`
//! section of the sheet becomes a `[beam]` section by renaming it and replacing
//! `cells = [nx, ny]` with `elements = nx` (see `cases/case19-beam/case.toml`).
//!
//! ```toml
//! [beam]
//! length = 1.0                 # m
//! thickness = 0.01             # m
//! origin = [1.5, 0.2909]       # m, lower-left corner of the sheet (as solid.origin)
//! elements = 50                # 3-node elements along the sheet
//! density = 910.0              # kg/m^3
//! youngs_modulus = 0.87e9      # Pa
//! poisson_ratio = 0.3
//! gravity = [0.0, -9.81]       # m/s^2
//!
//! [[beam.fixed]]               # u_x = 0 at the middle of the sheet (paper 2.4)
//! point = [2.0, 0.2909]
//! components = "x"
//!
//! [[beam.probe]]
//! name = "C"
//! position = [2.0, 0.2959]
//! ```
//!
//! The sheet is the rectangle `origin .. origin + [length, thickness]`; the beam's
//! centreline is its mid-line y = origin[1] + thickness/2. Positions (probes, fixed points)
//! are reference positions in that rectangle; a material point at height η above the
//! centreline moves with the cross-section: x = r(s) + η n(θ(s)). The interface patches are
//! the outline's `bottom`, `right`, `top` and `left` faces, as for `[solid]`.

use ipc_schema::case::{self, CaseError, require};
use serde::{Deserialize, Serialize};
use std::path::Path;

pub use crate::config::{Integrator, Plane};

/// Names of the four faces of the sheet's outline.
pub const PATCHES: [&str; 4] = ["bottom", "right", "top", "left"];

/// A displacement constraint.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fixed {
    /// An end face, `"left"` or `"right"`: its centreline node's components and its
    /// cross-section's rotation are held (a rigid face held in x or y cannot rotate). Give
    /// either `patch` or `point`.
    #[serde(default)]
    pub patch: Option<String>,
    /// Reference position (m) in the sheet: the centreline node nearest to it along the sheet
    /// is held in `components` (the rotation stays free; the distance is logged). For the
    /// paper's drift constraint (u_x = 0 at the middle of the bottom) this holds u_x of the
    /// mid-length centreline node, which differs from the bottom point's by (t/2) sin θ.
    #[serde(default)]
    pub point: Option<[f64; 2]>,
    /// `"x"`, `"y"` or `"xy"` (default `"xy"`).
    #[serde(default)]
    pub components: crate::config::HeldComponents,
}

/// A named material point whose displacement and velocity are written to `points.csv`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Probe {
    /// Column prefix in `points.csv` (letters, digits, `_`).
    pub name: String,
    /// Reference position (m) in the sheet.
    pub position: [f64; 2],
}

/// The `[beam]` section.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeamConfig {
    /// Length of the sheet (m), > 0. Required.
    pub length: f64,
    /// Thickness of the sheet (m), > 0 and at most length/5 (a beam). Required.
    pub thickness: f64,
    /// Lower-left corner of the sheet (m). Default `[0, 0]`.
    #[serde(default)]
    pub origin: [f64; 2],
    /// Number of 3-node (quadratic) elements along the sheet, in 1..=100000. Required.
    pub elements: usize,
    /// Mass density ρ (kg/m^3), > 0. Required.
    pub density: f64,
    /// Young's modulus E (Pa), > 0. Required.
    pub youngs_modulus: f64,
    /// Poisson's ratio ν, in (-1, 0.5). Required.
    pub poisson_ratio: f64,
    /// `"strain"` (default: E' = E/(1−ν²), so D = E t³/(12(1−ν²)) as the continuum solid's
    /// plane-strain sheet) or `"stress"` (E' = E).
    #[serde(default = "default_plane")]
    pub plane: Plane,
    /// Shear correction factor k of the Timoshenko shear stiffness k G t, in (0, 1].
    /// Default 5/6 (rectangular section).
    #[serde(default = "default_shear")]
    pub shear_correction: f64,
    /// Gravitational acceleration (m/s^2), a body force ρ t g per unit length. Default
    /// `[0, 0]`. Buoyancy comes from the fluid pressure on the bottom face.
    #[serde(default)]
    pub gravity: [f64; 2],
    /// `"newmark"` (default; average acceleration, no numerical damping) or
    /// `"generalized_alpha"` (Chung–Hulbert, damping set by `rho_infinity`); the same
    /// integrators as `[solid]`.
    #[serde(default = "default_integrator")]
    pub integrator: Integrator,
    /// Spectral radius at infinite frequency of generalized-α, in [0, 1]. Default 0.9.
    #[serde(default = "default_rho_inf")]
    pub rho_infinity: f64,
    /// Newton stops when the residual norm is below `newton_tolerance` times the norm of the
    /// forces in balance, or when the estimated remaining update is below `newton_tolerance`
    /// times the step's displacement change. In (0, 1); default 1e-8.
    #[serde(default = "default_newton_tol")]
    pub newton_tolerance: f64,
    /// Newton iterations per step before the step is declared diverged, >= 1. Default 25.
    #[serde(default = "default_newton_max")]
    pub newton_max_iterations: usize,
    /// Successive dynamic steps whose Newton may stop short of its tolerance before the run
    /// stops, 0..=1000000; default 0 (the first one stops it). As `solid.max_failed_steps`.
    #[serde(default)]
    pub max_failed_steps: usize,
    /// Interval between VTK outputs (s), >= 0; 0 writes only the first and last states.
    /// Default 0.
    #[serde(default)]
    pub vtk_interval: f64,
    /// Faces coupled to the fluid (their outline points form the interface). Default all
    /// four.
    #[serde(default = "default_interface")]
    pub interface: Vec<String>,
    /// Displacement constraints. Default none.
    #[serde(default)]
    pub fixed: Vec<Fixed>,
    /// Probes written to `points.csv`. Default none.
    #[serde(default)]
    pub probe: Vec<Probe>,
}

fn default_plane() -> Plane {
    Plane::Strain
}
fn default_shear() -> f64 {
    5.0 / 6.0
}
fn default_integrator() -> Integrator {
    Integrator::Newmark
}
fn default_rho_inf() -> f64 {
    0.9
}
fn default_newton_tol() -> f64 {
    1e-8
}
fn default_newton_max() -> usize {
    25
}
fn default_interface() -> Vec<String> {
    PATCHES.iter().map(|s| s.to_string()).collect()
}

fn positive(field: &str, v: f64) -> Result<(), CaseError> {
    require(
        v.is_finite() && v > 0.0,
        field,
        v,
        "must be a finite number > 0",
    )
}

/// Reads and validates the `[beam]` section of `dir/case.toml`.
///
/// # Errors
/// Missing file or section, TOML errors (with line and field), invalid values (with the file,
/// field and value).
pub fn read_case(dir: &Path) -> Result<BeamConfig, CaseError> {
    let path = dir.join("case.toml");
    let text = case::read(&path)?;
    parse(&text, &path)
}

/// Parses and validates the `[beam]` section of the case text `text` (`path` for messages).
///
/// # Errors
/// As [`read_case`].
pub fn parse(text: &str, path: &Path) -> Result<BeamConfig, CaseError> {
    let cfg: BeamConfig = case::required_section(text, "beam", path)?;
    cfg.validate().map_err(|e| e.in_file(path))?;
    Ok(cfg)
}

impl BeamConfig {
    /// A load-free, unsupported sheet with default numerics (the verification cases).
    pub fn sheet(
        length: f64,
        thickness: f64,
        elements: usize,
        density: f64,
        youngs_modulus: f64,
        poisson_ratio: f64,
    ) -> Self {
        BeamConfig {
            length,
            thickness,
            origin: [0.0, 0.0],
            elements,
            density,
            youngs_modulus,
            poisson_ratio,
            plane: Plane::Strain,
            shear_correction: default_shear(),
            gravity: [0.0, 0.0],
            integrator: Integrator::Newmark,
            rho_infinity: default_rho_inf(),
            newton_tolerance: default_newton_tol(),
            newton_max_iterations: default_newton_max(),
            max_failed_steps: 0,
            vtk_interval: 0.0,
            interface: default_interface(),
            fixed: Vec::new(),
            probe: Vec::new(),
        }
    }

    /// Checks every value; the error names the dotted field, the value and what is allowed.
    pub fn validate(&self) -> Result<(), CaseError> {
        positive("beam.length", self.length)?;
        positive("beam.thickness", self.thickness)?;
        require(
            self.thickness <= 0.2 * self.length,
            "beam.thickness",
            self.thickness,
            &format!(
                "must be at most length / 5 = {} for a beam model",
                0.2 * self.length
            ),
        )?;
        for (i, o) in self.origin.iter().enumerate() {
            require(
                o.is_finite(),
                &format!("beam.origin[{i}]"),
                o,
                "must be finite",
            )?;
        }
        require(
            (1..=100_000).contains(&self.elements),
            "beam.elements",
            self.elements,
            "must be at least 1 (and at most 100000)",
        )?;
        positive("beam.density", self.density)?;
        positive("beam.youngs_modulus", self.youngs_modulus)?;
        let nu = self.poisson_ratio;
        require(
            nu.is_finite() && nu > -1.0 && nu < 0.5,
            "beam.poisson_ratio",
            nu,
            "must lie in (-1, 0.5)",
        )?;
        let k = self.shear_correction;
        require(
            k.is_finite() && k > 0.0 && k <= 1.0,
            "beam.shear_correction",
            k,
            "must lie in (0, 1]",
        )?;
        for (i, g) in self.gravity.iter().enumerate() {
            require(
                g.is_finite(),
                &format!("beam.gravity[{i}]"),
                g,
                "must be finite",
            )?;
        }
        let r = self.rho_infinity;
        require(
            r.is_finite() && (0.0..=1.0).contains(&r),
            "beam.rho_infinity",
            r,
            "must lie in [0, 1]",
        )?;
        let tol = self.newton_tolerance;
        require(
            tol.is_finite() && tol > 0.0 && tol < 1.0,
            "beam.newton_tolerance",
            tol,
            "must lie in (0, 1)",
        )?;
        require(
            self.newton_max_iterations >= 1,
            "beam.newton_max_iterations",
            self.newton_max_iterations,
            "must be >= 1",
        )?;
        require(
            self.max_failed_steps <= crate::config::MAX_FAILED_STEPS_LIMIT,
            "beam.max_failed_steps",
            self.max_failed_steps,
            "must be 0..=1000000",
        )?;
        require(
            self.vtk_interval.is_finite() && self.vtk_interval >= 0.0,
            "beam.vtk_interval",
            self.vtk_interval,
            "must be a finite number >= 0",
        )?;
        require(
            !self.interface.is_empty(),
            "beam.interface",
            "[]",
            "must name at least one face",
        )?;
        for (i, p) in self.interface.iter().enumerate() {
            let field = format!("beam.interface[{i}]");
            require(
                PATCHES.contains(&p.as_str()),
                &field,
                format!("\"{p}\""),
                "must be one of \"bottom\", \"right\", \"top\", \"left\"",
            )?;
            require(
                !self.interface[..i].contains(p),
                &field,
                format!("\"{p}\""),
                "is listed twice",
            )?;
        }
        for (i, f) in self.fixed.iter().enumerate() {
            let field = format!("beam.fixed[{i}]");
            match (&f.patch, &f.point) {
                (Some(p), None) => require(
                    p == "left" || p == "right",
                    &format!("{field}.patch"),
                    format!("\"{p}\""),
                    "must be \"left\" or \"right\" (an end face; a beam cannot hold a whole \
                     top or bottom face)",
                )?,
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
                        "give `patch` (\"left\" or \"right\") or `point` ([x, y] in m)",
                    ));
                }
            }
        }
        for (i, p) in self.probe.iter().enumerate() {
            let field = format!("beam.probe[{i}]");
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
                |k| format!("beam.probe[{k}].name"),
            )?;
            self.inside(&format!("{field}.position"), p.position)?;
        }
        Ok(())
    }

    fn inside(&self, field: &str, p: [f64; 2]) -> Result<(), CaseError> {
        let tol = 1e-9 * self.length;
        let [x0, y0] = self.origin;
        let ok = p.iter().all(|c| c.is_finite())
            && p[0] >= x0 - tol
            && p[0] <= x0 + self.length + tol
            && p[1] >= y0 - tol
            && p[1] <= y0 + self.thickness + tol;
        require(
            ok,
            field,
            format!("[{}, {}]", p[0], p[1]),
            &format!(
                "lies outside the sheet x in [{}, {}], y in [{}, {}]",
                x0,
                x0 + self.length,
                y0,
                y0 + self.thickness
            ),
        )
    }

    /// E' of the bending and axial stiffness: E/(1−ν²) in plane strain, E in plane stress.
    pub fn plane_modulus(&self) -> f64 {
        match self.plane {
            Plane::Strain => self.youngs_modulus / (1.0 - self.poisson_ratio.powi(2)),
            Plane::Stress => self.youngs_modulus,
        }
    }

    /// Shear modulus G = E/(2(1+ν)) (N/m^2).
    pub fn shear_modulus(&self) -> f64 {
        self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))
    }

    /// Bending stiffness per unit width D = E' t³/12 (N m).
    pub fn bending_stiffness(&self) -> f64 {
        self.plane_modulus() * self.thickness.powi(3) / 12.0
    }

    /// y of the centreline (m).
    pub fn centreline(&self) -> f64 {
        self.origin[1] + 0.5 * self.thickness
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "[coupling]\nsolid = 'beam-solver'\n[beam]\nlength = 1.0\n\
                        thickness = 0.01\nelements = 20\ndensity = 905.0\n\
                        youngs_modulus = 1.6e9\npoisson_ratio = 0.4\n";

    fn p() -> &'static Path {
        Path::new("cases/x/case.toml")
    }

    #[test]
    fn reads_a_good_section() {
        let c = parse(GOOD, p()).unwrap();
        assert_eq!(c.elements, 20);
        assert_eq!(c.shear_correction, 5.0 / 6.0);
        assert_eq!(c.interface.len(), 4);
        let d = 1.6e9 * 1e-6 / (12.0 * (1.0 - 0.16));
        assert!((c.bending_stiffness() / d - 1.0).abs() < 1e-14);
    }

    #[test]
    fn bad_value_names_file_field_and_value() {
        let text = GOOD.replace("thickness = 0.01", "thickness = -0.01");
        assert_eq!(
            parse(&text, p()).unwrap_err().to_string(),
            "cases/x/case.toml: invalid value beam.thickness = -0.01: must be a finite number > 0"
        );
        let text = GOOD.replace("elements = 20", "elements = 0");
        assert_eq!(
            parse(&text, p()).unwrap_err().to_string(),
            "cases/x/case.toml: invalid value beam.elements = 0: must be at least 1 (and at \
             most 100000)"
        );
        let text = format!("{GOOD}[[beam.probe]]\nname = 'A'\nposition = [0.5, 0.02]\n");
        assert_eq!(
            parse(&text, p()).unwrap_err().to_string(),
            "cases/x/case.toml: invalid value beam.probe[0].position = [0.5, 0.02]: lies \
             outside the sheet x in [0, 1], y in [0, 0.01]"
        );
        let text = format!("{GOOD}[[beam.fixed]]\npatch = 'top'\n");
        assert_eq!(
            parse(&text, p()).unwrap_err().to_string(),
            "cases/x/case.toml: invalid value beam.fixed[0].patch = \"top\": must be \"left\" \
             or \"right\" (an end face; a beam cannot hold a whole top or bottom face)"
        );
        let text = GOOD.replace("poisson_ratio = 0.4", "poisson_ratio = 0.5");
        assert_eq!(
            parse(&text, p()).unwrap_err().to_string(),
            "cases/x/case.toml: invalid value beam.poisson_ratio = 0.5: must lie in (-1, 0.5)"
        );
    }

    #[test]
    fn unknown_and_missing_fields_refused() {
        let text = GOOD.replace("elements = 20", "elements = 20\ncells = [20, 2]");
        let msg = parse(&text, p()).unwrap_err().to_string();
        assert!(msg.starts_with("cases/x/case.toml: "), "{msg}");
        assert!(msg.contains("unknown field `cells`"), "{msg}");
        assert!(msg.contains("line 7"), "{msg}");
        let text = GOOD.replace("elements = 20\n", "");
        let msg = parse(&text, p()).unwrap_err().to_string();
        assert!(msg.contains("missing field `elements`"), "{msg}");
        let msg = parse("[solid]\nlength = 1.0\n", p())
            .unwrap_err()
            .to_string();
        assert_eq!(msg, "cases/x/case.toml: missing section [beam]");
    }
}
