//! The `[fluid]` section of a case file, documented field by field.
//!
//! ```toml
//! [fluid.cavity]          # lid-driven cavity (verification)
//! reynolds = 100.0        # Re = U L / nu (-), > 0; required
//! cells = 128             # cells per side (-), 4..=2048; default 128
//! dt = 0.005              # time step (s, lid speed 1 and side 1), > 0; default 0.005
//! t_max = 200.0           # longest simulated time (s), > 0; default 200
//! steady_tol = 1e-6       # steady when max|dU|/dt < steady_tol (1/s), > 0; default 1e-6
//! ```
//!
//! ```toml
//! [fluid.dam_break]       # Martin & Moyce water column (verification)
//! width = 0.05715         # column width a (m), > 0; default 0.05715 (2.25 in)
//! height_ratio = 2.0      # column height / width (-), > 0; default 2
//! cells_per_width = 20    # cells across the column width (-), >= 4; default 20
//! box_length = 8.0        # tank length / a (-), > 1; default 8
//! box_height = 4.0        # tank height / a (-), > height_ratio; default 4
//! max_courant = 0.25      # largest Courant number of the adaptive step (-), > 0; default 0.25
//! t_end = 3.0             # end time in T = t sqrt(2g/a) (-), > 0; default 3
//! ```
//!
//! Exactly one of the subsections is given.

use ipc_schema::case::{CaseError, require};
use serde::Deserialize;

/// `[fluid]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FluidSection {
    /// Lid-driven cavity.
    pub cavity: Option<CavityConfig>,
    /// Dam break.
    pub dam_break: Option<DamBreakConfig>,
}

/// `[fluid.cavity]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CavityConfig {
    /// Reynolds number U L / ν (-).
    pub reynolds: f64,
    /// Cells per side (-), default 128.
    #[serde(default = "d_cells")]
    pub cells: usize,
    /// Time step (s), default 0.005.
    #[serde(default = "d_dt")]
    pub dt: f64,
    /// Longest simulated time (s), default 200.
    #[serde(default = "d_tmax")]
    pub t_max: f64,
    /// Steady-state tolerance on max|ΔU|/dt (1/s), default 1e-6.
    #[serde(default = "d_steady")]
    pub steady_tol: f64,
}

fn d_cells() -> usize {
    128
}
fn d_dt() -> f64 {
    0.005
}
fn d_tmax() -> f64 {
    200.0
}
fn d_steady() -> f64 {
    1e-6
}

/// `[fluid.dam_break]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DamBreakConfig {
    /// Column width a (m), default 0.05715.
    #[serde(default = "d_width")]
    pub width: f64,
    /// Column height over width (-), default 2.
    #[serde(default = "d_ratio")]
    pub height_ratio: f64,
    /// Cells across the column width (-), default 20.
    #[serde(default = "d_cpw")]
    pub cells_per_width: usize,
    /// Tank length over a (-), default 8.
    #[serde(default = "d_blen")]
    pub box_length: f64,
    /// Tank height over a (-), default 4.
    #[serde(default = "d_bh")]
    pub box_height: f64,
    /// Largest Courant number of the adaptive time step (-), default 0.25.
    #[serde(default = "d_co")]
    pub max_courant: f64,
    /// End time T = t sqrt(2 g / a) (-), default 3.
    #[serde(default = "d_tend")]
    pub t_end: f64,
}

fn d_width() -> f64 {
    0.05715
}
fn d_ratio() -> f64 {
    2.0
}
fn d_cpw() -> usize {
    20
}
fn d_blen() -> f64 {
    8.0
}
fn d_bh() -> f64 {
    4.0
}
fn d_co() -> f64 {
    0.25
}
fn d_tend() -> f64 {
    3.0
}

impl Default for DamBreakConfig {
    fn default() -> Self {
        DamBreakConfig {
            width: d_width(),
            height_ratio: d_ratio(),
            cells_per_width: d_cpw(),
            box_length: d_blen(),
            box_height: d_bh(),
            max_courant: d_co(),
            t_end: d_tend(),
        }
    }
}

impl FluidSection {
    pub fn validate(&self) -> Result<(), CaseError> {
        let n = self.cavity.is_some() as usize + self.dam_break.is_some() as usize;
        require(
            n == 1,
            "fluid",
            format!("{n} case subsections"),
            "exactly one of [fluid.cavity], [fluid.dam_break] must be given",
        )?;
        if let Some(c) = &self.cavity {
            c.validate()?;
        }
        if let Some(d) = &self.dam_break {
            d.validate()?;
        }
        Ok(())
    }
}

impl CavityConfig {
    pub fn validate(&self) -> Result<(), CaseError> {
        let r = self.reynolds;
        require(
            r.is_finite() && r > 0.0,
            "fluid.cavity.reynolds",
            r,
            "must be > 0",
        )?;
        let n = self.cells;
        require(
            (4..=2048).contains(&n),
            "fluid.cavity.cells",
            n,
            "must be in 4..=2048",
        )?;
        require(
            self.dt.is_finite() && self.dt > 0.0,
            "fluid.cavity.dt",
            self.dt,
            "must be > 0",
        )?;
        require(
            self.t_max.is_finite() && self.t_max > 0.0,
            "fluid.cavity.t_max",
            self.t_max,
            "must be > 0",
        )?;
        require(
            self.steady_tol.is_finite() && self.steady_tol > 0.0,
            "fluid.cavity.steady_tol",
            self.steady_tol,
            "must be > 0",
        )
    }
}

impl DamBreakConfig {
    pub fn validate(&self) -> Result<(), CaseError> {
        let pos = |v: f64, f: &str| require(v.is_finite() && v > 0.0, f, v, "must be > 0");
        pos(self.width, "fluid.dam_break.width")?;
        pos(self.height_ratio, "fluid.dam_break.height_ratio")?;
        pos(self.max_courant, "fluid.dam_break.max_courant")?;
        pos(self.t_end, "fluid.dam_break.t_end")?;
        require(
            (4..=400).contains(&self.cells_per_width),
            "fluid.dam_break.cells_per_width",
            self.cells_per_width,
            "must be in 4..=400",
        )?;
        require(
            self.box_length.is_finite() && self.box_length > 1.0,
            "fluid.dam_break.box_length",
            self.box_length,
            "must be > 1 (the column must fit)",
        )?;
        require(
            self.box_height.is_finite() && self.box_height > self.height_ratio,
            "fluid.dam_break.box_height",
            self.box_height,
            "must exceed fluid.dam_break.height_ratio",
        )
    }
}

/// Reads and validates `[fluid]` of the case file at `path`.
pub fn read(path: &std::path::Path) -> Result<FluidSection, CaseError> {
    let text = ipc_schema::case::read(path)?;
    let s: FluidSection = ipc_schema::case::required_section(&text, "fluid", path)?;
    s.validate().map_err(|e| e.in_file(path))?;
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn parse(text: &str) -> Result<FluidSection, CaseError> {
        let p = Path::new("case.toml");
        let s: FluidSection = ipc_schema::case::required_section(text, "fluid", p)?;
        s.validate().map_err(|e| e.in_file(p))?;
        Ok(s)
    }

    #[test]
    fn cavity_defaults() {
        let s = parse("[fluid.cavity]\nreynolds = 1000.0\n").unwrap();
        let c = s.cavity.unwrap();
        assert_eq!(c.cells, 128);
        assert_eq!(c.reynolds, 1000.0);
    }

    #[test]
    fn bad_values_are_named() {
        let e = parse("[fluid.cavity]\nreynolds = -5.0\n")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "case.toml: invalid value fluid.cavity.reynolds = -5: must be > 0"
        );
        let e = parse("[fluid.cavity]\nreynolds = 5.0\ncels = 3\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("cels"), "{e}");
        let e = parse("[fluid.dam_break]\nmax_courant = 0.0\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("fluid.dam_break.max_courant = 0: must be > 0"),
            "{e}"
        );
        let e = parse("[fluid]\n").unwrap_err().to_string();
        assert!(e.contains("exactly one"), "{e}");
    }
}
