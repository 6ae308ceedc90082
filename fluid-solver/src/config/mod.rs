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
//! ```toml
//! [fluid.tank]            # numerical wave tank, optionally with the floating ice sheet
//! length = 12.0           # tank length (m), > 0; required
//! height = 1.5            # tank height (m), > depth; required
//! depth = 0.9             # still-water depth h (m), > 0; required
//! dx = 0.01               # cell size along x (m), > 0; required
//! dy_surface = 0.00167    # cell height in the free-surface band (m), > 0; required
//! band_half_height = 0.03 # half-height of the uniform band around y = h (m), > 0; default 0.03
//! cells_below = 40        # cells below the band, graded towards it (-), >= 1; default 40
//! cells_above = 30        # cells above the band, graded away from it (-), >= 1; default 30
//! grading = 10.0          # largest / smallest cell in the graded parts (-), >= 1; default 10
//! still_water_line = true # a mesh line at y = depth (default true; the rest state is then
//!                         # exact). With the ice the line lies inside its draft and makes a
//!                         # row as thin as the freeboard (0.00095 m for the paper's sheet),
//!                         # which sets the Courant number of the whole tank; false leaves
//!                         # it out (the ice's band rows are then dy_surface; at rest the
//!                         # cut surface cells' hydrostatic balance puts the buoyancy 1.0e-3
//!                         # above the weight on a 2.5 mm band, cases/test/beam-smoke)
//! dt = 0.0005             # fixed time step (s), > 0; default 0.0005
//! max_courant = 0.5       # optional: adaptive step for this largest Courant number (-), > 0;
//!                         # absent: the fixed step dt. In a coupled run: the fluid reports
//!                         # the window size that keeps this Courant number to the coupler,
//!                         # whose adaptive windows (coupling.time_window) follow it
//! max_interface_courant = 0.25 # optional, with max_courant: the step keeps also this Courant
//!                         # number in the free-surface cells (0.01 < alpha < 0.99), as
//!                         # interFoam's maxAlphaCo, so that max_courant may be looser for
//!                         # the air (and the water) away from the surface (-), > 0
//! end_time = 10.0         # simulated time (s), > 0; default 10
//! time_scheme = "euler"  # momentum time derivative: "euler" (default; the fluid's unit
//!                         # verification and the coupled cases run it, the verified wave
//!                         # tanks cases/verify/tank_case01 and tank_case19 run
//!                         # "trapezoidal") or
//!                         # "backward" (BDF2, with the α flux extrapolated to mid-step; checked
//!                         # on a coarse tank only; a fixed mesh only: a coupled tank refuses
//!                         # it) or "euler-cn" (Euler in convective form with
//!                         # Crank–Nicolson convection: far less spurious wave-driven surface
//!                         # current, see TimeScheme::EulerCn; checked on a coarse tank only)
//!                         # or "trapezoidal" (second order: euler-cn with α, the buoyancy
//!                         # and the ddt density time-centred, two outer iterations; no
//!                         # standing component in the tank, see TimeScheme::Trapezoidal)
//! alpha_subcycles = 1     # explicit α sub-steps per time step (-), 1..=20; default 1
//! pressure_correctors = 3 # PISO pressure correctors per step (-), 1..=10; default 3 (the
//!                         # last solves to pressure_tolerance, the others to 5 % of their
//!                         # initial residual)
//! pressure_tolerance = 1e-10 # pressure solves stop at this RMS continuity error of a cell,
//!                         # as a velocity (m/s; over the mean face area), > 0; default 1e-10
//!                         # (a tighter one leaves the waves at the gauges as they are and
//!                         # costs many more pressure iterations; measurements:
//!                         # docs/verification/fluid.md, section
//!                         # "fluid.tank.pressure_tolerance")
//! flux_correction_tolerance = 1e-8 # optional: the flux correction after a mesh motion
//!                         # (OpenFOAM's correctPhi, solved in every coupling iteration)
//!                         # stops at this RMS continuity error of a cell (m/s), > 0;
//!                         # default pressure_tolerance. OpenFOAM's cases solve pcorr 100x
//!                         # looser than p_rgh (1e-5 against 1e-7): the pressure solves of
//!                         # the step make the fluxes divergence-free again
//! max_failed_steps = 10   # successive steps in which a linear solve (pressure, flux
//!                         # correction, momentum) may stop at its iteration limit short of
//!                         # its tolerance: each is warned about and counted (the
//!                         # failed_solves column of the step history), and the run stops
//!                         # with an error in the next one; 0..=1000000, default 10
//!                         # (0: the first such step stops the run)
//! [fluid.tank.ice]        # optional: the ice sheet as a hole at its equilibrium draft
//! x0 = 5.0                # x of the leading edge (m); the sheet must lie inside the tank
//! length = 1.0            # L (m), > 0
//! thickness = 0.01        # t (m), > 0, must leave water under the sheet
//! density = 905.0         # rho_ice (kg/m3), 0 < rho_ice < rho_water; draft = rho_ice t / rho_water
//! barriers = false        # thin edge barriers rising above the ice; default false
//! barrier_thickness = 0.005 # along x (m), > 0; default 0.005
//! barrier_height = 0.02   # above the ice top (m), > 0; default 0.02
//! ```
//!
//! `[fluid.channel]` (the Turek–Hron benchmark's channel) is documented in [`channel`].
//!
//! Exactly one of the subsections is given.

pub mod channel;
pub mod probes;

use crate::solver::TimeScheme;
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
    /// Wave tank.
    pub tank: Option<TankConfig>,
    /// The Turek–Hron channel, fluid alone.
    pub channel: Option<channel::ChannelConfig>,
}

/// `[fluid.tank]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TankConfig {
    /// Tank length (m).
    pub length: f64,
    /// Tank height (m).
    pub height: f64,
    /// Still-water depth h (m).
    pub depth: f64,
    /// Cell size along x (m).
    pub dx: f64,
    /// Cell height in the free-surface band (m).
    pub dy_surface: f64,
    /// Half-height of the band around y = h (m), default 0.03.
    #[serde(default = "d_band")]
    pub band_half_height: f64,
    /// Cells below the band (-), default 40.
    #[serde(default = "d_below")]
    pub cells_below: usize,
    /// Cells above the band (-), default 30.
    #[serde(default = "d_above")]
    pub cells_above: usize,
    /// Grading of the parts outside the band (-), default 10.
    #[serde(default = "d_grading")]
    pub grading: f64,
    /// Fixed time step (s), default 0.0005.
    #[serde(default = "d_tank_dt")]
    pub dt: f64,
    /// Adaptive step for this Courant number (-); `None`: fixed step.
    pub max_courant: Option<f64>,
    /// With `max_courant`: also this Courant number in the free-surface cells (-).
    pub max_interface_courant: Option<f64>,
    /// A mesh line at the still-water level (default true).
    #[serde(default = "d_true")]
    pub still_water_line: bool,
    /// Simulated time (s), default 10.
    #[serde(default = "d_end")]
    pub end_time: f64,
    /// Time scheme: "euler", "euler-cn", "trapezoidal" or "backward" (BDF2); default "euler".
    #[serde(default)]
    pub time_scheme: TimeScheme,
    /// Explicit α sub-steps per time step (-), default 1.
    #[serde(default = "d_subcycles")]
    pub alpha_subcycles: usize,
    /// PISO pressure correctors per step (-), default [`DEFAULT_TANK_CORRECTORS`].
    #[serde(default = "d_correctors")]
    pub pressure_correctors: usize,
    /// Absolute tolerance of the pressure solves as a velocity (m/s), default
    /// [`DEFAULT_TANK_PRESSURE_TOLERANCE`].
    #[serde(default = "d_p_tol")]
    pub pressure_tolerance: f64,
    /// Absolute tolerance of the flux correction after a mesh motion as a velocity (m/s);
    /// `None`: `pressure_tolerance`.
    pub flux_correction_tolerance: Option<f64>,
    /// Successive steps with failed linear solves before the run stops (-), default
    /// [`crate::solver::DEFAULT_MAX_FAILED_STEPS`] ([`crate::solver::Settings::max_failed_steps`]).
    #[serde(default = "d_max_failed")]
    pub max_failed_steps: usize,
    /// The ice sheet.
    pub ice: Option<IceConfig>,
}

/// `[fluid.tank.ice]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct IceConfig {
    /// Leading-edge x (m).
    pub x0: f64,
    /// Length L (m).
    pub length: f64,
    /// Thickness t (m).
    pub thickness: f64,
    /// Ice density (kg/m³).
    pub density: f64,
    /// Edge barriers on, default false.
    #[serde(default)]
    pub barriers: bool,
    /// Barrier thickness (m), default 0.005.
    #[serde(default = "d_bt")]
    pub barrier_thickness: f64,
    /// Barrier height above the ice top (m), default 0.02.
    #[serde(default = "d_bhh")]
    pub barrier_height: f64,
}

fn d_true() -> bool {
    true
}
fn d_band() -> f64 {
    0.03
}
fn d_below() -> usize {
    40
}
fn d_above() -> usize {
    30
}
fn d_grading() -> f64 {
    10.0
}
fn d_tank_dt() -> f64 {
    0.0005
}
fn d_end() -> f64 {
    10.0
}
fn d_subcycles() -> usize {
    1
}
/// Default `fluid.tank.pressure_correctors`: interFoam's `nCorrectors 3` of its wave
/// tutorials, the tank's setting since it was first written.
pub const DEFAULT_TANK_CORRECTORS: usize = 3;
fn d_correctors() -> usize {
    DEFAULT_TANK_CORRECTORS
}
/// Default `fluid.tank.pressure_tolerance` (m/s).
pub const DEFAULT_TANK_PRESSURE_TOLERANCE: f64 = 1e-10;
fn d_p_tol() -> f64 {
    DEFAULT_TANK_PRESSURE_TOLERANCE
}
fn d_max_failed() -> usize {
    crate::solver::DEFAULT_MAX_FAILED_STEPS
}
fn d_bt() -> f64 {
    0.005
}
fn d_bhh() -> f64 {
    0.02
}

/// Water density used for the equilibrium draft (paper section 2.3).
pub const RHO_WATER: f64 = 1000.0;

impl TankConfig {
    /// Checks `[fluid.tank]` field by field (and its ice sheet); the error names the first
    /// key out of range. Also fails if the mesh would need more memory than is available.
    pub fn validate(&self) -> Result<(), CaseError> {
        let pos = |v: f64, f: &str| require(v.is_finite() && v > 0.0, f, v, "must be > 0");
        pos(self.length, "fluid.tank.length")?;
        pos(self.depth, "fluid.tank.depth")?;
        require(
            self.height.is_finite() && self.height > self.depth,
            "fluid.tank.height",
            self.height,
            "must exceed fluid.tank.depth",
        )?;
        pos(self.dx, "fluid.tank.dx")?;
        pos(self.dy_surface, "fluid.tank.dy_surface")?;
        pos(self.band_half_height, "fluid.tank.band_half_height")?;
        require(
            self.depth - self.band_half_height > 0.0
                && self.depth + self.band_half_height < self.height,
            "fluid.tank.band_half_height",
            self.band_half_height,
            "the band around y = depth must lie inside the tank",
        )?;
        require(
            self.cells_below >= 1,
            "fluid.tank.cells_below",
            self.cells_below,
            "must be >= 1",
        )?;
        require(
            self.cells_above >= 1,
            "fluid.tank.cells_above",
            self.cells_above,
            "must be >= 1",
        )?;
        require(
            self.grading.is_finite() && self.grading >= 1.0,
            "fluid.tank.grading",
            self.grading,
            "must be >= 1",
        )?;
        self.check_memory()?;
        pos(self.dt, "fluid.tank.dt")?;
        if let Some(co) = self.max_courant {
            pos(co, "fluid.tank.max_courant")?;
        }
        if let Some(co) = self.max_interface_courant {
            pos(co, "fluid.tank.max_interface_courant")?;
            require(
                self.max_courant.is_some(),
                "fluid.tank.max_interface_courant",
                co,
                "is allowed only with fluid.tank.max_courant (the adaptive step)",
            )?;
        }
        pos(self.end_time, "fluid.tank.end_time")?;
        require(
            (1..=20).contains(&self.alpha_subcycles),
            "fluid.tank.alpha_subcycles",
            self.alpha_subcycles,
            "must be 1..=20",
        )?;
        require(
            (1..=10).contains(&self.pressure_correctors),
            "fluid.tank.pressure_correctors",
            self.pressure_correctors,
            "must be 1..=10",
        )?;
        pos(self.pressure_tolerance, "fluid.tank.pressure_tolerance")?;
        if let Some(t) = self.flux_correction_tolerance {
            pos(t, "fluid.tank.flux_correction_tolerance")?;
        }
        require(
            self.max_failed_steps <= 1_000_000,
            "fluid.tank.max_failed_steps",
            self.max_failed_steps,
            "must be 0..=1000000",
        )?;
        if let Some(ice) = &self.ice {
            ice.validate(self)?;
        }
        Ok(())
    }
}

/// Estimated memory of one cell of a tank run, bytes: the fields and their old values, the
/// face fluxes, the CSR matrices and Krylov vectors of the pressure, momentum and α solves
/// and the mesh (an upper-end figure; measured peak RSS of coarse case 1 is below it).
pub const TANK_BYTES_PER_CELL: f64 = 2000.0;

impl TankConfig {
    /// Cells of the block mesh along x and along y (estimated as the mesher counts them,
    /// without the few extra rows of an ice sheet's barriers), in f64 so that nothing
    /// overflows.
    pub fn estimated_cells(&self) -> [f64; 2] {
        [
            self.length / self.dx,
            self.cells_below as f64
                + self.cells_above as f64
                + 2.0 * self.band_half_height / self.dy_surface,
        ]
    }

    /// Refuses a mesh beyond the machine's memory before it is built, naming the setting
    /// that makes it that large (`fluid.tank.dx` for 1e-6, say).
    fn check_memory(&self) -> Result<(), CaseError> {
        let [nx, ny] = self.estimated_cells();
        let band = 2.0 * self.band_half_height / self.dy_surface;
        let (field, value) = if nx >= ny {
            ("fluid.tank.dx", self.dx.to_string())
        } else if band >= self.cells_below as f64 && band >= self.cells_above as f64 {
            ("fluid.tank.dy_surface", self.dy_surface.to_string())
        } else if self.cells_below >= self.cells_above {
            ("fluid.tank.cells_below", self.cells_below.to_string())
        } else {
            ("fluid.tank.cells_above", self.cells_above.to_string())
        };
        ipc_schema::case::require_memory(
            field,
            value,
            &format!("the tank mesh ({nx:.3e} x {ny:.3e} cells)"),
            nx * ny,
            TANK_BYTES_PER_CELL,
        )
    }
}

impl IceConfig {
    /// The paper's ice sheet (Huang et al. 2019, Table 1 case 1): 1 m long, 0.01 m thick,
    /// 905 kg/m³, its left end at `x0`, without edge barriers (their size the defaults).
    pub fn paper(x0: f64) -> IceConfig {
        IceConfig {
            x0,
            length: 1.0,
            thickness: 0.01,
            density: 905.0,
            barriers: false,
            barrier_thickness: d_bt(),
            barrier_height: d_bhh(),
        }
    }

    /// Equilibrium draft ρ_ice t / ρ_water (m).
    pub fn draft(&self) -> f64 {
        self.density * self.thickness / RHO_WATER
    }

    /// Checks `[fluid.tank.ice]` against its tank: the sheet must float (0 < ρ_ice < ρ_water),
    /// lie inside the tank, clear the bottom at its equilibrium draft and lie inside the
    /// free-surface band; the error names the first key out of range.
    pub fn validate(&self, tank: &TankConfig) -> Result<(), CaseError> {
        let pos = |v: f64, f: &str| require(v.is_finite() && v > 0.0, f, v, "must be > 0");
        pos(self.length, "fluid.tank.ice.length")?;
        pos(self.thickness, "fluid.tank.ice.thickness")?;
        require(
            self.density.is_finite() && self.density > 0.0 && self.density < RHO_WATER,
            "fluid.tank.ice.density",
            self.density,
            "must be in (0, 1000) kg/m3 for the sheet to float",
        )?;
        require(
            self.x0.is_finite() && self.x0 > 0.0 && self.x0 + self.length < tank.length,
            "fluid.tank.ice.x0",
            self.x0,
            &format!(
                "the sheet [x0, x0 + length] must lie inside the tank (0, {})",
                tank.length
            ),
        )?;
        let bottom = tank.depth - self.draft();
        require(
            bottom > 0.0,
            "fluid.tank.ice.thickness",
            self.thickness,
            "the sheet touches the tank bottom at its equilibrium draft",
        )?;
        require(
            bottom > tank.depth - tank.band_half_height
                && bottom + self.thickness < tank.depth + tank.band_half_height,
            "fluid.tank.ice.thickness",
            self.thickness,
            "the sheet must lie inside the free-surface band (raise fluid.tank.band_half_height)",
        )?;
        if self.barriers {
            pos(self.barrier_thickness, "fluid.tank.ice.barrier_thickness")?;
            pos(self.barrier_height, "fluid.tank.ice.barrier_height")?;
            require(
                2.0 * self.barrier_thickness < self.length,
                "fluid.tank.ice.barrier_thickness",
                self.barrier_thickness,
                "two barriers must fit on the sheet",
            )?;
            require(
                bottom + self.thickness + self.barrier_height < tank.height,
                "fluid.tank.ice.barrier_height",
                self.barrier_height,
                "the barriers must end below the tank top",
            )?;
        }
        Ok(())
    }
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
    /// Checks that exactly one case subsection is given, then validates it.
    pub fn validate(&self) -> Result<(), CaseError> {
        let n = self.cavity.is_some() as usize
            + self.dam_break.is_some() as usize
            + self.tank.is_some() as usize
            + self.channel.is_some() as usize;
        require(
            n == 1,
            "fluid",
            format!("{n} case subsections"),
            "exactly one of [fluid.cavity], [fluid.dam_break], [fluid.tank], [fluid.channel] \
             must be given",
        )?;
        if let Some(c) = &self.channel {
            c.validate()?;
        }
        if let Some(c) = &self.cavity {
            c.validate()?;
        }
        if let Some(d) = &self.dam_break {
            d.validate()?;
        }
        if let Some(t) = &self.tank {
            t.validate()?;
        }
        Ok(())
    }
}

impl CavityConfig {
    /// Checks `[fluid.cavity]`; the error names the first key out of range.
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
    /// Checks `[fluid.dam_break]`; the error names the first key out of range.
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
    fn time_scheme_is_one_of_four_names() {
        let tank = "[fluid.tank]\nlength = 4.0\nheight = 0.5\ndepth = 0.3\ndx = 0.05\n\
                    dy_surface = 0.004\n";
        for t in TimeScheme::ALL {
            let s = parse(&format!("{tank}time_scheme = \"{}\"\n", t.as_str())).unwrap();
            assert_eq!(s.tank.unwrap().time_scheme, t);
        }
        assert_eq!(
            parse(tank).unwrap().tank.unwrap().time_scheme,
            TimeScheme::Euler
        );
        let e = parse(&format!("{tank}time_scheme = \"eulr\"\n"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("eulr") && e.contains("euler-cn") && e.contains("line 7"),
            "{e}"
        );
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
        let tank = "[fluid.tank]\nlength = 12.0\nheight = 1.5\ndepth = 0.9\ndx = 0.01\n\
                    dy_surface = 0.002\n";
        parse(tank).unwrap();
        let e = parse(&tank.replace("depth = 0.9", "depth = -0.9"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("fluid.tank.depth = -0.9: must be > 0"), "{e}");
        let ice = "[fluid.tank.ice]\nx0 = 11.5\nlength = 1.0\nthickness = 0.01\ndensity = 905.0\n";
        let e = parse(&format!("{tank}{ice}")).unwrap_err().to_string();
        assert!(e.contains("fluid.tank.ice.x0 = 11.5: the sheet"), "{e}");
        let e = parse(&format!(
            "{tank}{}",
            ice.replace("11.5", "5.0").replace("0.01\n", "2.0\n")
        ))
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("fluid.tank.ice.thickness = 2: the sheet touches"),
            "{e}"
        );
        let e = parse(&format!("{tank}max_courant = 0.0\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("fluid.tank.max_courant = 0: must be > 0"), "{e}");
        let e = parse(&format!("{tank}pressure_tolerance = -1e-9\n"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("fluid.tank.pressure_tolerance = -0.000000001: must be > 0"),
            "{e}"
        );
        let e = parse(&format!("{tank}max_failed_steps = 2000000\n"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("fluid.tank.max_failed_steps = 2000000: must be 0..=1000000"),
            "{e}"
        );
        let e = parse(&format!("{tank}max_failed_steps = -1\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("max_failed_steps"), "{e}");
        let e = parse(&format!("{tank}alpha_subcycles = 0\n"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("fluid.tank.alpha_subcycles = 0: must be 1..=20"),
            "{e}"
        );
        let e = parse(&format!("{tank}pressure_correctors = 0\n"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("fluid.tank.pressure_correctors = 0: must be 1..=10"),
            "{e}"
        );
        let e = parse("[fluid]\n").unwrap_err().to_string();
        assert!(e.contains("exactly one"), "{e}");
    }

    /// Class "huge meshes": refused up front with the estimate, before any allocation.
    #[test]
    fn a_tank_beyond_the_memory_is_refused_before_meshing() {
        let tank = "[fluid.tank]\nlength = 12.0\nheight = 1.5\ndepth = 0.9\ndx = 1e-6\n\
                    dy_surface = 0.002\n";
        let e = parse(tank).unwrap_err().to_string();
        assert!(
            e.starts_with(
                "case.toml: invalid value fluid.tank.dx = 0.000001: the tank mesh (1.200e7 x \
                 1.000e2 cells) would have about 1.200e9 cells"
            ),
            "{e}"
        );
        assert!(e.contains("of memory available"), "{e}");
        let e = parse(&tank.replace("dx = 1e-6", "dx = 0.01\ncells_below = 100000000000"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("fluid.tank.cells_below = 100000000000"), "{e}");
        parse(&tank.replace("dx = 1e-6", "dx = 0.01")).unwrap();
    }
}
