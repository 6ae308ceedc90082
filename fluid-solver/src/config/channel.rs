//! `[fluid.channel]`: the Turek–Hron channel with the cylinder and a rigid flag, fluid alone
//! (the benchmark's CFD cases; [`crate::verification::turek_hron`]).
//!
//! ```toml
//! [fluid.channel]         # Turek & Hron (2006) channel: geometry fixed by the benchmark
//! level = 2               # mesh refinement (-), 1..=16: level 1 has 4 464 cells, level k
//!                         # k^2 times as many (mesh::cylinder_flag); default 2
//! mean_velocity = 0.2     # mean inflow velocity Ubar of the parabolic profile (m/s), > 0;
//!                         # required
//! density = 1000.0        # rho (kg/m3), > 0; default 1000
//! viscosity = 0.001       # kinematic viscosity nu (m2/s), > 0; default 0.001
//! ramp_time = 0.0         # the inflow grows as (1 - cos(pi t / ramp_time)) / 2 over this
//!                         # time (s), >= 0; default 0 (none); the unsteady cases take 2
//! dt = 0.001              # time step (s), > 0; default 0.001
//! end_time = 10.0         # simulated time (s), > dt; default 10
//! steady_tolerance = 1e-6 # optional: stop when max|dU| / (dt Ubar) < this (1/s), > 0
//! average_from = 5.0      # optional: the periodic statistics (mean, amplitude, frequency of
//!                         # drag and lift) over [average_from, end_time] (s); absent: the
//!                         # last step's drag and lift (a steady case)
//! time_scheme = "backward" # "euler" or "backward" (BDF2, also while the flag moves the
//!                         # mesh: TimeScheme::Backward); default "backward"
//! convection = "linear_upwind" # "upwind", "linear" or "linear_upwind"; default
//!                         # "linear_upwind"
//! non_orthogonal_correctors = 1 # the non-orthogonal correction of the face gradients
//!                         # (OpenFOAM's "corrected" Laplacian) and the extra pressure solves
//!                         # with it, 0..=10 (0: the correction from the pressure before each
//!                         # solve, as OpenFOAM's nNonOrthogonalCorrectors 0); default 1
//! pressure_tolerance = 1e-8 # pressure solves stop at this RMS continuity error of a cell,
//!                         # as a velocity (m/s), > 0; default 1e-8
//! reference = "CFD1"      # optional: the benchmark case whose drag and lift the run is
//!                         # checked against (CFD1, CFD2, CFD3 of data/turek_hron.json;
//!                         # FSI1, FSI3 for a coupled case, whose dt and end_time are
//!                         # [coupling]'s)
//! ```

use crate::solver::{Convection, TimeScheme};
use ipc_schema::case::{CaseError, require};
use serde::Deserialize;

/// `[fluid.channel]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ChannelConfig {
    /// Mesh refinement level (-).
    #[serde(default = "d_level")]
    pub level: usize,
    /// Mean inflow velocity Ū (m/s).
    pub mean_velocity: f64,
    /// Density ρ (kg/m³).
    #[serde(default = "d_rho")]
    pub density: f64,
    /// Kinematic viscosity ν (m²/s).
    #[serde(default = "d_nu")]
    pub viscosity: f64,
    /// Length of the inflow's cosine ramp (s); 0: none.
    #[serde(default)]
    pub ramp_time: f64,
    /// Time step (s).
    #[serde(default = "d_dt")]
    pub dt: f64,
    /// Simulated time (s).
    #[serde(default = "d_end")]
    pub end_time: f64,
    /// Steady-state tolerance on max|ΔU| / (Δt Ū) (1/s).
    pub steady_tolerance: Option<f64>,
    /// Start of the periodic statistics (s).
    pub average_from: Option<f64>,
    /// Time scheme.
    #[serde(default = "d_scheme")]
    pub time_scheme: TimeScheme,
    /// Momentum convection scheme.
    #[serde(default = "d_convection")]
    pub convection: Convection,
    /// Extra pressure solves with the non-orthogonal correction (-).
    #[serde(default = "d_nonorth")]
    pub non_orthogonal_correctors: usize,
    /// Pressure solve tolerance (m/s).
    #[serde(default = "d_ptol")]
    pub pressure_tolerance: f64,
    /// The benchmark case the run is checked against.
    pub reference: Option<Benchmark>,
}

fn d_level() -> usize {
    2
}
fn d_rho() -> f64 {
    1000.0
}
fn d_nu() -> f64 {
    1e-3
}
fn d_dt() -> f64 {
    1e-3
}
fn d_end() -> f64 {
    10.0
}
fn d_scheme() -> TimeScheme {
    TimeScheme::Backward
}
fn d_convection() -> Convection {
    Convection::LinearUpwind
}
fn d_nonorth() -> usize {
    1
}
fn d_ptol() -> f64 {
    1e-8
}

/// The benchmark cases of Turek and Hron a channel run may be checked against, as the case
/// file names them (`"CFD1"` ...).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum Benchmark {
    /// Steady flow, Re 20 (fluid alone).
    #[serde(rename = "CFD1")]
    Cfd1,
    /// Steady flow, Re 100 (fluid alone).
    #[serde(rename = "CFD2")]
    Cfd2,
    /// Periodic flow, Re 200 (fluid alone).
    #[serde(rename = "CFD3")]
    Cfd3,
    /// Steady FSI, Re 20 (coupled).
    #[serde(rename = "FSI1")]
    Fsi1,
    /// Periodic FSI, Re 200, a flag as light as the fluid (coupled).
    #[serde(rename = "FSI3")]
    Fsi3,
}

impl Benchmark {
    /// The case's name in the case file and in `data/turek_hron.json`.
    pub fn as_str(self) -> &'static str {
        match self {
            Benchmark::Cfd1 => "CFD1",
            Benchmark::Cfd2 => "CFD2",
            Benchmark::Cfd3 => "CFD3",
            Benchmark::Fsi1 => "FSI1",
            Benchmark::Fsi3 => "FSI3",
        }
    }
}

impl ChannelConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), CaseError> {
        let pos = |v: f64, f: &str| require(v.is_finite() && v > 0.0, f, v, "must be > 0");
        require(
            (1..=16).contains(&self.level),
            "fluid.channel.level",
            self.level,
            "must be 1..=16",
        )?;
        pos(self.mean_velocity, "fluid.channel.mean_velocity")?;
        pos(self.density, "fluid.channel.density")?;
        pos(self.viscosity, "fluid.channel.viscosity")?;
        require(
            self.ramp_time.is_finite() && self.ramp_time >= 0.0,
            "fluid.channel.ramp_time",
            self.ramp_time,
            "must be >= 0",
        )?;
        pos(self.dt, "fluid.channel.dt")?;
        require(
            self.end_time.is_finite() && self.end_time > self.dt,
            "fluid.channel.end_time",
            self.end_time,
            "must exceed fluid.channel.dt",
        )?;
        if let Some(t) = self.steady_tolerance {
            pos(t, "fluid.channel.steady_tolerance")?;
        }
        if let Some(t) = self.average_from {
            require(
                t.is_finite() && t >= 0.0 && t < self.end_time,
                "fluid.channel.average_from",
                t,
                "must lie in [0, end_time)",
            )?;
        }
        require(
            matches!(self.time_scheme, TimeScheme::Euler | TimeScheme::Backward),
            "fluid.channel.time_scheme",
            self.time_scheme.as_str(),
            "must be \"euler\" or \"backward\" (single phase)",
        )?;
        require(
            self.non_orthogonal_correctors <= 10,
            "fluid.channel.non_orthogonal_correctors",
            self.non_orthogonal_correctors,
            "must be 0..=10",
        )?;
        pos(self.pressure_tolerance, "fluid.channel.pressure_tolerance")?;
        Ok(())
    }
}
