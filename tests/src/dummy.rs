//! Dummy participants: a linear spring "solid" and a linear pressure "fluid" on a straight
//! interface of length L, with non-matching point sets, so the three-process pipeline
//! (transport, handshake, mapping, acceleration, supervision) runs without the real solvers.
//!
//! Model, per unit width, on the sheet's bottom y = 0, 0 ≤ x ≤ L:
//!
//! ```text
//! fluid:  p(x, t) = P sin(π x / L) sin(2π t / T) − c d_y(x)          (pressure, Pa)
//!         face force on the solid  F_j = (0, p(x_j) ℓ_j)               (ℓ_j face length)
//! solid:  nodal spring  k ℓ_i d_i = F_i                                (ℓ_i tributary length)
//!         velocity      v_i = (d_i − d_i(start of window)) / dt
//! ```
//!
//! The coupled fixed point is d_y = P sin(π x/L) sin(2π t/T) / (k + c), d_x = 0. The plain
//! Dirichlet–Neumann iteration has the contraction factor c / k, so with the defaults
//! (c / k = 2) it diverges, like the added-mass instability of the real problem, and needs
//! Aitken or IQN-ILS.

use ipc_schema::case::{self, CaseError, require};
use ipc_schema::participant::{BoxError, Participant, Window};
use ipc_schema::{InterfaceGeometry, Role};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::time::Duration;

fn d_len() -> f64 {
    1.0
}
fn d_solid_points() -> usize {
    21
}
fn d_fluid_points() -> usize {
    34
}
fn d_stiffness() -> f64 {
    100.0
}
fn d_pressure() -> f64 {
    10.0
}
fn d_restoring() -> f64 {
    200.0
}
fn d_period() -> f64 {
    1.0
}

/// `[dummy]` of a case file (read by both dummy participants).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DummyConfig {
    /// Interface length L, m (default 1); > 0.
    #[serde(default = "d_len")]
    pub length: f64,
    /// Solid interface nodes, uniformly spaced (default 21); ≥ 2.
    #[serde(default = "d_solid_points")]
    pub solid_points: usize,
    /// Fluid interface points, graded so they do not match the solid's (default 34); ≥ 2.
    #[serde(default = "d_fluid_points")]
    pub fluid_points: usize,
    /// Spring stiffness k per unit area, Pa/m (default 100); > 0.
    #[serde(default = "d_stiffness")]
    pub stiffness: f64,
    /// Pressure amplitude P, Pa (default 10).
    #[serde(default = "d_pressure")]
    pub pressure: f64,
    /// Restoring coefficient c, Pa/m (default 200); ≥ 0. c / k > 1 makes the plain
    /// Dirichlet–Neumann iteration diverge.
    #[serde(default = "d_restoring")]
    pub restoring: f64,
    /// Forcing period T, s (default 1); > 0.
    #[serde(default = "d_period")]
    pub period: f64,
    /// Wall time each solve sleeps, ms (default 0), so tests can kill a process mid-run.
    #[serde(default)]
    pub delay_ms: u64,
}

impl DummyConfig {
    /// Reads and checks `[dummy]` of `case_dir/case.toml` (or of the file `case_dir`).
    pub fn read(case_dir: &Path) -> Result<DummyConfig, CaseError> {
        let path = if case_dir.is_dir() {
            case_dir.join("case.toml")
        } else {
            case_dir.to_path_buf()
        };
        let text = case::read(&path)?;
        let c: DummyConfig = case::required_section(&text, "dummy", &path)?;
        c.validate().map_err(|e| e.in_file(&path))?;
        Ok(c)
    }

    /// Checks the values; the error names the field.
    pub fn validate(&self) -> Result<(), CaseError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        require(
            pos(self.length),
            "dummy.length",
            self.length,
            "must be > 0 (m)",
        )?;
        require(
            self.solid_points >= 2,
            "dummy.solid_points",
            self.solid_points,
            "must be >= 2",
        )?;
        require(
            self.fluid_points >= 2,
            "dummy.fluid_points",
            self.fluid_points,
            "must be >= 2",
        )?;
        require(
            pos(self.stiffness),
            "dummy.stiffness",
            self.stiffness,
            "must be > 0 (Pa/m)",
        )?;
        require(
            self.pressure.is_finite(),
            "dummy.pressure",
            self.pressure,
            "must be finite",
        )?;
        require(
            self.restoring.is_finite() && self.restoring >= 0.0,
            "dummy.restoring",
            self.restoring,
            "must be >= 0 (Pa/m)",
        )?;
        require(
            pos(self.period),
            "dummy.period",
            self.period,
            "must be > 0 (s)",
        )
    }

    /// The coupled solution d_y(x, t) (see the module documentation).
    pub fn exact_displacement(&self, x: f64, t: f64) -> f64 {
        self.pressure
            * (std::f64::consts::PI * x / self.length).sin()
            * (2.0 * std::f64::consts::PI * t / self.period).sin()
            / (self.stiffness + self.restoring)
    }

    fn line(&self, xs: Vec<f64>, normal: [f64; 2]) -> InterfaceGeometry {
        let n = xs.len();
        InterfaceGeometry {
            points: xs.iter().map(|&x| [x, 0.0]).collect(),
            segments: (0..n - 1).map(|i| vec![i as u32, i as u32 + 1]).collect(),
            normals: vec![normal; n - 1],
            segment_patch: vec![0; n - 1],
            patches: vec!["bottom".into()],
        }
    }

    /// Solid nodes: uniform; outward normal of the solid is −y.
    pub fn solid_geometry(&self) -> InterfaceGeometry {
        let n = self.solid_points;
        let xs = (0..n)
            .map(|i| self.length * i as f64 / (n - 1) as f64)
            .collect();
        self.line(xs, [0.0, -1.0])
    }

    /// Fluid points: graded x = L s^1.3 (s uniform), so none but the ends match; outward
    /// normal of the fluid is +y.
    pub fn fluid_geometry(&self) -> InterfaceGeometry {
        let n = self.fluid_points;
        let xs = (0..n)
            .map(|i| self.length * (i as f64 / (n - 1) as f64).powf(1.3))
            .collect();
        self.line(xs, [0.0, 1.0])
    }
}

/// Options common to both dummies' command lines.
#[derive(Debug, Clone, clap::Args)]
pub struct DummyArgs {
    /// Case folder holding case.toml with a [dummy] section.
    pub case: PathBuf,
    /// Run folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Announce this schema version instead of the real one (tests of the refusal).
    #[arg(long)]
    pub schema_version: Option<u32>,
    /// Fail the solve of this time window (tests of a failing participant).
    #[arg(long)]
    pub fail_at_step: Option<u64>,
    /// Return a NaN in the output of this time window (tests of a diverging run).
    #[arg(long)]
    pub nan_at_step: Option<u64>,
}

fn fail_if(args: &DummyArgs, w: &Window) -> Result<(), BoxError> {
    if args.fail_at_step == Some(w.step) {
        return Err(format!("deliberate failure at step {} (--fail-at-step)", w.step).into());
    }
    Ok(())
}

/// Tributary length of each point of a straight line through `xs`.
fn tributary(xs: &[f64]) -> Vec<f64> {
    let n = xs.len();
    (0..n)
        .map(|i| {
            let left = if i > 0 { xs[i] - xs[i - 1] } else { 0.0 };
            let right = if i + 1 < n { xs[i + 1] - xs[i] } else { 0.0 };
            0.5 * (left + right)
        })
        .collect()
}

/// The spring "solid".
pub struct SpringSolid {
    /// Its `[dummy]` section.
    pub config: DummyConfig,
    /// Its command line.
    pub args: DummyArgs,
    geometry: InterfaceGeometry,
    stiffness: Vec<f64>,
    committed: Vec<f64>,
    current: Vec<f64>,
    saved: Vec<f64>,
    time: f64,
}

impl SpringSolid {
    /// The spring solid of `config`, at rest.
    pub fn new(config: DummyConfig, args: DummyArgs) -> Self {
        let geometry = config.solid_geometry();
        let xs: Vec<f64> = geometry.points.iter().map(|p| p[0]).collect();
        let stiffness = tributary(&xs)
            .iter()
            .map(|l| config.stiffness * l)
            .collect();
        let n = 2 * xs.len();
        SpringSolid {
            config,
            args,
            geometry,
            stiffness,
            committed: vec![0.0; n],
            current: vec![0.0; n],
            saved: vec![0.0; n],
            time: 0.0,
        }
    }
}

impl Participant for SpringSolid {
    fn role(&self) -> Role {
        Role::Solid
    }
    fn name(&self) -> String {
        "dummy-solid".into()
    }
    fn interface(&self) -> InterfaceGeometry {
        self.geometry.clone()
    }
    fn write_checkpoint(&mut self, _: &Window) -> Result<(), BoxError> {
        self.saved.clone_from(&self.committed);
        Ok(())
    }
    fn restore_checkpoint(&mut self, _: &Window) -> Result<(), BoxError> {
        self.committed.clone_from(&self.saved);
        Ok(())
    }
    fn solve(&mut self, w: &Window, force: &[f64], out: &mut [f64]) -> Result<(), BoxError> {
        fail_if(&self.args, w)?;
        std::thread::sleep(Duration::from_millis(self.config.delay_ms));
        let n = force.len();
        for i in 0..n {
            let d = force[i] / self.stiffness[i / 2];
            self.current[i] = d;
            out[i] = d;
            out[n + i] = (d - self.committed[i]) / w.dt;
        }
        Ok(())
    }
    fn advance(&mut self, w: &Window) -> Result<(), BoxError> {
        self.committed.clone_from(&self.current);
        self.time = w.time + w.dt;
        Ok(())
    }
    fn save_state(&mut self, _: &Window) -> Result<Vec<u8>, BoxError> {
        Ok(serde_json::to_vec(&(&self.committed, self.time))?)
    }
    fn load_state(&mut self, _: &Window, state: &[u8]) -> Result<(), BoxError> {
        (self.committed, self.time) = serde_json::from_slice(state)?;
        Ok(())
    }
    /// Writes `dummy_solid.csv`: x, d_x, d_y, exact d_y at the final time.
    fn finalize(&mut self) -> Result<(), BoxError> {
        let mut text = String::from("x,d_x,d_y,d_y_exact\n");
        for (i, p) in self.geometry.points.iter().enumerate() {
            text += &format!(
                "{},{:e},{:e},{:e}\n",
                p[0],
                self.committed[2 * i],
                self.committed[2 * i + 1],
                self.config.exact_displacement(p[0], self.time)
            );
        }
        std::fs::create_dir_all(&self.args.out)?;
        std::fs::write(self.args.out.join("dummy_solid.csv"), text)?;
        Ok(())
    }
}

/// The pressure "fluid".
pub struct PressureFluid {
    /// Its `[dummy]` section.
    pub config: DummyConfig,
    /// Its command line.
    pub args: DummyArgs,
    geometry: InterfaceGeometry,
}

impl PressureFluid {
    /// The pressure fluid of `config`.
    pub fn new(config: DummyConfig, args: DummyArgs) -> Self {
        let geometry = config.fluid_geometry();
        PressureFluid {
            config,
            args,
            geometry,
        }
    }
}

impl Participant for PressureFluid {
    fn role(&self) -> Role {
        Role::Fluid
    }
    fn name(&self) -> String {
        "dummy-fluid".into()
    }
    fn interface(&self) -> InterfaceGeometry {
        self.geometry.clone()
    }
    /// Stateless: its pressure is a function of time.
    fn save_state(&mut self, _: &Window) -> Result<Vec<u8>, BoxError> {
        Ok(Vec::new())
    }
    fn load_state(&mut self, _: &Window, _: &[u8]) -> Result<(), BoxError> {
        Ok(())
    }
    fn solve(&mut self, w: &Window, motion: &[f64], out: &mut [f64]) -> Result<(), BoxError> {
        fail_if(&self.args, w)?;
        std::thread::sleep(Duration::from_millis(self.config.delay_ms));
        let c = &self.config;
        let t = w.time + w.dt;
        let phase = (2.0 * std::f64::consts::PI * t / c.period).sin();
        for (j, seg) in self.geometry.segments.iter().enumerate() {
            let (a, b) = (seg[0] as usize, seg[1] as usize);
            let (xa, xb) = (self.geometry.points[a][0], self.geometry.points[b][0]);
            let xc = 0.5 * (xa + xb);
            let dy = 0.5 * (motion[2 * a + 1] + motion[2 * b + 1]);
            let p = c.pressure * (std::f64::consts::PI * xc / c.length).sin() * phase
                - c.restoring * dy;
            out[2 * j] = 0.0;
            out[2 * j + 1] = p * (xb - xa);
        }
        if self.args.nan_at_step == Some(w.step) {
            out[1] = f64::NAN;
        }
        Ok(())
    }
}

/// Runs one dummy participant to the end; the exit code of its executable.
pub fn main_of(
    make: impl FnOnce(DummyConfig, DummyArgs) -> Box<dyn Participant>,
    args: DummyArgs,
) -> std::process::ExitCode {
    ipc_schema::logging::init();
    let result = (|| -> Result<(), String> {
        let config = DummyConfig::read(&args.case).map_err(|e| e.to_string())?;
        let link = ipc_schema::Link::from_env().map_err(|e| e.to_string())?;
        let mut options = ipc_schema::participant::DriverOptions::default();
        if let Some(v) = args.schema_version {
            options.schema_version = v;
        }
        let mut p = make(config, args);
        ipc_schema::participant::run_with(p.as_mut(), &link, &options).map_err(|e| e.to_string())
    })();
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
