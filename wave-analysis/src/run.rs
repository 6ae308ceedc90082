//! Analysis of one run folder: R and T (eq. 23–24), incident/reflected separation, overwash
//! depth, vibration amplitude, with CSV and PNG output.
//!
//! # What a run folder holds
//!
//! * `gauges.csv` — `time,<gauge name>...`: free-surface elevation η (m) above the
//!   still-water level at each wave gauge (see [`crate::signal`] for the CSV rules).
//! * `ice_points.csv` (optional) — `time,<point name>...`: vertical displacement (m) of ice
//!   points from their rest position.
//! * `overwash.csv` (optional) — `time,<name>`: depth of water (m) on top of the ice at its
//!   middle (0 when dry).
//! * `analysis.toml` — the `[analysis]` section below (or pass `--config FILE`).
//!
//! The incident wave energy comes from a companion run of the same tank without ice
//! (`incident = "run"`, folder `incident_run`, by default `<run>/../no-ice`, reused if its
//! analysis exists or analysed now from its `gauges.csv`), or from the target wave
//! (`incident = "target"`: E = (H/2)²/2 at every gauge).
//!
//! # The analysis window
//!
//! Whole wave periods, common to all gauges, from `ramp_time` + the arrival of the wave
//! front at the furthest gauge (and of the wave reflected by the ice at the upstream gauges)
//! at the open-water group velocity, plus `transient_periods`; up to the first arrival at
//! any gauge of waves reflected from the tank ends (wave maker side: ice → source → gauge;
//! far end: source → absorber → gauge), unless `ends_reflect = false`; and never past the
//! end of the record.

use crate::dispersion::{Plate, open_water_group_velocity, try_open_water_wavenumber};
use crate::plot::{Figure, Series, Style};
use crate::separation::separate;
use crate::signal::{Analysed, SignalError, Table, Window, analyse};
use crate::theory::PlateProblem;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn default_g() -> f64 {
    9.81
}
fn default_rho_w() -> f64 {
    1000.0
}
fn default_transient() -> f64 {
    3.0
}
fn default_true() -> bool {
    true
}
fn default_front() -> String {
    "front".into()
}
fn default_rear() -> String {
    "rear".into()
}

/// Where E_incident comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum IncidentSource {
    /// A companion run of the same tank without ice.
    Run,
    /// The target wave: E = (H/2)² / 2.
    Target,
}

/// The ice, for positions (and for the linear-theory overlay when its properties are given).
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct IceSection {
    /// x of the weather (upstream) edge of the ice (m).
    pub x: f64,
    /// Ice length L (m).
    pub length: f64,
    /// Thickness t (m); with the three below enables the linear theory overlay.
    pub thickness: Option<f64>,
    /// Young's modulus E (Pa).
    pub youngs_modulus: Option<f64>,
    /// Poisson's ratio ν (–).
    pub poisson: Option<f64>,
    /// Ice density ρ_i (kg/m³).
    pub density: Option<f64>,
}

/// `[analysis]` of `analysis.toml`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AnalysisSection {
    /// Wave period T (s).
    pub period: f64,
    /// Target wave height H (m).
    pub height: f64,
    /// Still-water depth h (m).
    pub depth: f64,
    /// Gravitational acceleration (m/s²), default 9.81.
    #[serde(default = "default_g")]
    pub g: f64,
    /// Water density (kg/m³), default 1000.
    #[serde(default = "default_rho_w")]
    pub rho_w: f64,
    /// x where the waves enter the working tank, the end of the generation zone (m).
    pub source_x: f64,
    /// x where the absorption zone starts (m).
    pub absorber_x: f64,
    /// Wave-maker ramp duration (s), default 0.
    #[serde(default)]
    pub ramp_time: f64,
    /// Periods skipped after the wave front (and the ice-reflected wave) arrive, default 3.
    #[serde(default = "default_transient")]
    pub transient_periods: f64,
    /// Stop the window before waves reflected from the tank ends arrive, default true.
    #[serde(default = "default_true")]
    pub ends_reflect: bool,
    /// Upstream gauge (E_front), default "front".
    #[serde(default = "default_front")]
    pub front_gauge: String,
    /// Downstream gauge (E_rear), default "rear".
    #[serde(default = "default_rear")]
    pub rear_gauge: String,
    /// Upstream gauges for incident/reflected separation (two or more), default none.
    #[serde(default)]
    pub separation_gauges: Vec<String>,
    /// Downstream gauges (two or more) separating the transmitted wave from what the far
    /// end sends back, for T = |transmitted|² / |incident|² with the incident wave of
    /// `separation_gauges`; default none.
    #[serde(default)]
    pub transmission_gauges: Vec<String>,
    /// E_incident from a companion run ("run", default) or the target wave ("target").
    pub incident: Option<IncidentSource>,
    /// Companion run folder, relative to the run folder; default `../no-ice`.
    pub incident_run: Option<PathBuf>,
    /// Gauge positions x (m) by name.
    pub gauges: BTreeMap<String, f64>,
    /// The ice (absent in a companion run without ice).
    pub ice: Option<IceSection>,
    /// Ice points: distance from the weather edge (m) by column name of `ice_points.csv`.
    #[serde(default)]
    pub ice_points: BTreeMap<String, f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AnalysisFile {
    analysis: AnalysisSection,
}

/// Errors of the run analysis.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// An analysis configuration (or the case beside it) that cannot be read or is invalid.
    #[error("{}: {message}", path.display())]
    Config {
        /// The file at fault (`analysis.toml`, `--config FILE` or the `case.toml` beside it).
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Reading or analysing a time series failed.
    #[error(transparent)]
    Signal(#[from] SignalError),
    /// Any other failure (no companion run, bad wavenumber, output not writable …).
    #[error("{0}")]
    Other(String),
}

impl AnalysisSection {
    /// Reads the `[analysis]` section of a TOML file, with what the case gives
    /// ([`crate::from_case`]) when a `case.toml` lies beside it or in `case/` beside it.
    pub fn read(path: &Path) -> Result<AnalysisSection, RunError> {
        let cfg = |message: String| RunError::Config {
            path: path.to_path_buf(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| cfg(format!("cannot read: {e}")))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let beside = [dir.join("case.toml"), dir.join("case").join("case.toml")];
        let Some(case_path) = beside.iter().find(|p| p.is_file()) else {
            // on its own: read as written, so that errors name the line too
            let file: AnalysisFile = toml::from_str(&text).map_err(|e| cfg(e.to_string()))?;
            file.analysis.validate().map_err(cfg)?;
            return Ok(file.analysis);
        };
        let doc: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| cfg(e.to_string()))?;
        let case = |message: String| RunError::Config {
            path: case_path.clone(),
            message,
        };
        let case_text =
            std::fs::read_to_string(case_path).map_err(|e| case(format!("cannot read: {e}")))?;
        let case_doc: toml::Table = case_text
            .parse()
            .map_err(|e: toml::de::Error| case(e.to_string()))?;
        AnalysisSection::with_case(doc, &case_doc).map_err(cfg)
    }

    /// The analysis of a file's table `doc` (holding `[analysis]`) with what the case
    /// `case` gives ([`crate::from_case`]), checked. The errors name the field.
    pub fn with_case(mut doc: toml::Table, case: &toml::Table) -> Result<AnalysisSection, String> {
        if let Some(toml::Value::Table(a)) = doc.get_mut("analysis") {
            for d in crate::from_case::derived(case) {
                crate::from_case::merge(a, &d)?;
            }
        }
        // (errors of the merged table name the field, not its line)
        let file: AnalysisFile = toml::Value::Table(doc)
            .try_into()
            .map_err(|e: toml::de::Error| e.to_string())?;
        file.analysis.validate()?;
        Ok(file.analysis)
    }

    /// Checks values; the message names the dotted field, the value and what is allowed.
    pub fn validate(&self) -> Result<(), String> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!(
                    "invalid value analysis.{name} = {v}: must be a finite number > 0"
                ))
            }
        };
        pos("period", self.period)?;
        pos("height", self.height)?;
        pos("depth", self.depth)?;
        pos("g", self.g)?;
        pos("rho_w", self.rho_w)?;
        if !(self.ramp_time.is_finite() && self.ramp_time >= 0.0) {
            return Err(format!(
                "invalid value analysis.ramp_time = {}: must be a finite number >= 0",
                self.ramp_time
            ));
        }
        if !(self.transient_periods.is_finite() && self.transient_periods >= 0.0) {
            return Err(format!(
                "invalid value analysis.transient_periods = {}: must be a finite number >= 0",
                self.transient_periods
            ));
        }
        if self.absorber_x.partial_cmp(&self.source_x) != Some(std::cmp::Ordering::Greater) {
            return Err(format!(
                "invalid value analysis.absorber_x = {}: must be greater than analysis.source_x = {}",
                self.absorber_x, self.source_x
            ));
        }
        for (name, &x) in &self.gauges {
            if !(x.is_finite() && x > self.source_x && x < self.absorber_x) {
                return Err(format!(
                    "invalid value analysis.gauges.{name} = {x}: must lie between source_x = {} and absorber_x = {}",
                    self.source_x, self.absorber_x
                ));
            }
        }
        for g in [&self.front_gauge, &self.rear_gauge]
            .into_iter()
            .chain(&self.separation_gauges)
            .chain(&self.transmission_gauges)
        {
            if !self.gauges.contains_key(g) {
                return Err(format!(
                    "analysis: gauge `{g}` has no position in analysis.gauges (known: {})",
                    self.gauges.keys().cloned().collect::<Vec<_>>().join(", ")
                ));
            }
        }
        if self.separation_gauges.len() == 1 {
            return Err(
                "invalid value analysis.separation_gauges: needs two or more gauges (or none)"
                    .into(),
            );
        }
        if !self.transmission_gauges.is_empty()
            && (self.transmission_gauges.len() < 2 || self.separation_gauges.is_empty())
        {
            return Err(format!(
                "invalid value analysis.transmission_gauges = {:?}: needs two or more gauges, and separation_gauges for the incident wave",
                self.transmission_gauges
            ));
        }
        if let Some(ice) = &self.ice {
            for g in &self.transmission_gauges {
                let x = self.gauges[g];
                if x <= ice.x + ice.length {
                    return Err(format!(
                        "invalid value analysis.transmission_gauges: gauge `{g}` at x = {x} m is not behind the ice (which ends at {} m)",
                        ice.x + ice.length
                    ));
                }
            }
        }
        if let Some(ice) = &self.ice {
            pos("ice.length", ice.length)?;
            if !ice.x.is_finite() {
                return Err(format!(
                    "invalid value analysis.ice.x = {}: must be finite",
                    ice.x
                ));
            }
            for (name, &s) in &self.ice_points {
                if !(s.is_finite() && (0.0..=ice.length).contains(&s)) {
                    return Err(format!(
                        "invalid value analysis.ice_points.{name} = {s}: must lie on the ice, 0 to {} m from the weather edge",
                        ice.length
                    ));
                }
            }
        }
        Ok(())
    }

    fn omega(&self) -> f64 {
        2.0 * std::f64::consts::PI / self.period
    }

    /// The plate problem, when every ice property is given.
    pub fn plate_problem(&self) -> Option<PlateProblem> {
        let ice = self.ice.as_ref()?;
        Some(PlateProblem {
            plate: Plate {
                youngs_modulus: ice.youngs_modulus?,
                poisson: ice.poisson?,
                density: ice.density?,
                thickness: ice.thickness?,
            },
            length: ice.length,
            depth: self.depth,
            period: self.period,
            rho_w: self.rho_w,
            g: self.g,
        })
    }

    /// The start of the analysis window, s: the ramp, the arrival of the wave (and of its
    /// reflection by the ice) at the farthest gauge in use, and the transient periods
    /// ([`window`](Self::window) with a record long enough).
    pub fn window_start(&self) -> Result<f64, RunError> {
        Ok(self.bounds()?.0)
    }

    /// (start, group velocity, arrival, end by the first tank-end reflection).
    fn bounds(&self) -> Result<(f64, f64, f64, f64), RunError> {
        let cg = open_water_group_velocity(self.omega(), self.depth, self.g);
        if !cg.is_finite() {
            return Err(RunError::Other("cannot compute the group velocity".into()));
        }
        let used: Vec<f64> = [&self.front_gauge, &self.rear_gauge]
            .into_iter()
            .chain(&self.separation_gauges)
            .chain(&self.transmission_gauges)
            .filter_map(|g| self.gauges.get(g).copied())
            .collect();
        let src = self.source_x;
        let mut arrive: f64 = 0.0;
        let mut end = f64::INFINITY;
        for &x in &used {
            let mut path = x - src;
            if let Some(ice) = &self.ice
                && x < ice.x
            {
                // Upstream: wait for the wave reflected by the ice too.
                path = path.max(2.0 * (ice.x - src) - (x - src));
            }
            arrive = arrive.max(path / cg);
            if self.ends_reflect {
                let far = (self.absorber_x - src) + (self.absorber_x - x);
                end = end.min(far / cg);
                if let Some(ice) = &self.ice {
                    end = end.min((2.0 * (ice.x - src) + (x - src)) / cg);
                }
            }
        }
        let start = self.ramp_time + arrive + self.transient_periods * self.period;
        Ok((start, cg, arrive, end))
    }

    /// The common analysis window for the gauges in use (see the module doc).
    pub fn window(&self, record_end: f64) -> Result<Window, RunError> {
        let (start, cg, arrive, end_by_reflection) = self.bounds()?;
        let end = end_by_reflection.min(record_end);
        let reason = format!(
            "group velocity {cg:.4} m/s; start = ramp {:.3} s + front/ice-reflection arrival {arrive:.3} s + {} transient periods; end = min(record end {record_end:.3} s, first tank-end reflection {})",
            self.ramp_time,
            self.transient_periods,
            if end_by_reflection.is_finite() {
                format!("{end_by_reflection:.3} s")
            } else {
                "not considered (ends_reflect = false)".into()
            }
        );
        Ok(Window::whole_periods(start, end, self.period, reason)?)
    }
}

/// Results of one gauge.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct GaugeResult {
    /// Gauge name (column of `gauges.csv`).
    pub name: String,
    /// Gauge position x (m), from `analysis.gauges`.
    pub x: f64,
    /// Wave energy over the window, eq. 21–22 (m²).
    pub energy: f64,
    /// First-harmonic amplitude (m).
    pub amplitude: f64,
    /// Half the peak-to-peak in the window (m).
    pub half_peak_to_peak: f64,
}

/// Results of one ice point.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PointResult {
    /// Ice-point name (column of `ice_points.csv`, or `<name>_uy` of `points.csv`).
    pub name: String,
    /// Distance from the weather edge (m).
    pub s: f64,
    /// First-harmonic vibration amplitude (m): the one plotted (Fig. 5) and compared.
    pub amplitude: f64,
    /// Half the steady peak-to-peak displacement (m).
    pub half_peak_to_peak: f64,
    /// Linear thin-plate theory |W| (H/2) at this point (m), when the ice is fully given.
    pub theory: Option<f64>,
}

/// Everything `analyse` finds for one run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunResult {
    /// The run folder analysed.
    pub run: PathBuf,
    /// Wave period T (s).
    pub period: f64,
    /// Target wave height H (m).
    pub height: f64,
    /// Still-water depth h (m).
    pub depth: f64,
    /// Open-water wavelength λ (m).
    pub wavelength: f64,
    /// λ / L when there is ice.
    pub lambda_over_l: Option<f64>,
    /// Start of the analysis window (s).
    pub window_t0: f64,
    /// End of the analysis window (s).
    pub window_t1: f64,
    /// Whole wave periods in the analysis window.
    pub window_periods: usize,
    /// How the window was placed (group velocity, arrivals, end).
    pub window_reason: String,
    /// Results of the gauges in use (front, rear, separation, transmission), sorted by name.
    pub gauges: Vec<GaugeResult>,
    /// Where E_incident came from.
    pub incident_source: String,
    /// Incident wave energy E_incident at the front gauge (m²): from the companion run or
    /// (H/2)²/2; `None` for a run without ice with `incident = "run"`.
    pub e_incident_front: Option<f64>,
    /// Incident wave energy E_incident at the rear gauge (m²), as for the front gauge.
    pub e_incident_rear: Option<f64>,
    /// R = |E_front − E_incident| / E_incident (eq. 23).
    pub r: Option<f64>,
    /// T = E_rear / E_incident (eq. 24).
    pub t: Option<f64>,
    /// R = |Z|²/|I|² from incident/reflected separation.
    pub r_separated: Option<f64>,
    /// T = |I_behind|²/|I|²: the wave travelling on behind the ice (separated at
    /// `transmission_gauges`) over the incident wave (separated at `separation_gauges`).
    #[serde(default)]
    pub t_separated: Option<f64>,
    /// Incident amplitude |I| from the separation (m).
    pub incident_amplitude_separated: Option<f64>,
    /// Mean overwash depth at the middle of the ice over the window (m).
    pub overwash_mean_depth: Option<f64>,
    /// Maximum overwash depth in the window (m).
    pub overwash_max_depth: Option<f64>,
    /// Results of the ice points.
    pub points: Vec<PointResult>,
    /// Linear theory R, T when the ice is fully given.
    pub theory_r: Option<f64>,
    /// Linear theory T when the ice is fully given.
    pub theory_t: Option<f64>,
    /// Warnings of the analysis (gauge spacing of the separation, ice points without a
    /// position, a failed linear theory).
    pub warnings: Vec<String>,
}

fn analyse_gauges(
    cfg: &AnalysisSection,
    table: &Table,
    window: &Window,
) -> Result<BTreeMap<String, (GaugeResult, Analysed)>, RunError> {
    let mut out = BTreeMap::new();
    let mut names: Vec<&String> = vec![&cfg.front_gauge, &cfg.rear_gauge];
    names.extend(&cfg.separation_gauges);
    names.extend(&cfg.transmission_gauges);
    for name in names {
        if out.contains_key(name) {
            continue;
        }
        let col = table.column(name)?;
        let a = analyse(&table.time, col, window)?;
        let g = GaugeResult {
            name: name.clone(),
            x: cfg.gauges.get(name).copied().unwrap_or(f64::NAN),
            energy: a.energy,
            amplitude: a.first_harmonic.norm(),
            half_peak_to_peak: a.half_peak_to_peak,
        };
        out.insert(name.clone(), (g, a));
    }
    Ok(out)
}

/// `--config`, else `RUN/analysis.toml`, else `RUN/case/analysis.toml` (the copy of the case
/// folder that `fsi run` keeps in every run folder).
pub fn config_path(run: &Path, config: Option<&Path>) -> PathBuf {
    if let Some(c) = config {
        return c.to_path_buf();
    }
    let own = run.join("analysis.toml");
    let of_case = run.join("case").join("analysis.toml");
    if !own.exists() && of_case.exists() {
        of_case
    } else {
        own
    }
}

/// Vertical displacement histories of the ice points: `ice_points.csv`, or else the
/// `<name>_uy` columns of the solid's `points.csv` for the names of `analysis.ice_points`.
fn ice_point_table(run: &Path, cfg: &AnalysisSection) -> Result<Option<Table>, RunError> {
    let own = run.join("ice_points.csv");
    if own.exists() {
        return Ok(Some(Table::read(&own)?));
    }
    let solid = run.join("points.csv");
    if !solid.exists() || cfg.ice_points.is_empty() {
        return Ok(None);
    }
    let all = Table::read(&solid)?;
    let mut names = Vec::new();
    let mut columns = Vec::new();
    for name in cfg.ice_points.keys() {
        match all.column(&format!("{name}_uy")) {
            Ok(c) => {
                names.push(name.clone());
                columns.push(c.to_vec());
            }
            Err(_) => {
                return Err(RunError::Other(format!(
                    "{}: no column `{name}_uy` for the ice point `{name}` of analysis.ice_points \
                     (add a [[solid.probe]] named `{name}`)",
                    solid.display()
                )));
            }
        }
    }
    Ok(Some(Table {
        path: solid,
        time: all.time,
        names,
        columns,
    }))
}

/// Energies (front, rear) of the companion run without ice over a window of the same
/// length, after its own transient.
fn companion_energies(
    run: &Path,
    cfg: &AnalysisSection,
    periods: usize,
) -> Result<(f64, f64, String), RunError> {
    let dir = run.join(
        cfg.incident_run
            .clone()
            .unwrap_or_else(|| PathBuf::from("../no-ice")),
    );
    let gauges = dir.join("gauges.csv");
    if !gauges.exists() {
        return Err(RunError::Other(format!(
            "no companion run without ice at {} (needed for E_incident; run the same case without ice there, or set analysis.incident = \"target\" or pass --incident target)",
            dir.display()
        )));
    }
    let table = Table::read(&gauges)?;
    let mut c = cfg.clone();
    c.ice = None;
    let record_end = table.time.last().copied().unwrap_or(0.0);
    let w = c.window(record_end)?;
    let w = Window {
        periods: w.periods.min(periods),
        ..w
    };
    let front = analyse(&table.time, table.column(&cfg.front_gauge)?, &w)?.energy;
    let rear = analyse(&table.time, table.column(&cfg.rear_gauge)?, &w)?.energy;
    Ok((front, rear, format!("companion run {}", dir.display())))
}

/// Analyses one run folder and writes `<out>/summary.json`, `gauges.csv`, `points.csv` and
/// the plots. `incident` overrides the configuration's `incident`.
pub fn analyse_run(
    run: &Path,
    config: Option<&Path>,
    out: &Path,
    incident: Option<IncidentSource>,
) -> Result<RunResult, RunError> {
    let cfg = AnalysisSection::read(&config_path(run, config))?;
    analyse_with(run, cfg, out, incident)
}

/// [`analyse_run`] with a configuration already read (and perhaps changed, e.g. the
/// companion run's folder set by a driver).
pub fn analyse_with(
    run: &Path,
    cfg: AnalysisSection,
    out: &Path,
    incident: Option<IncidentSource>,
) -> Result<RunResult, RunError> {
    cfg.validate().map_err(RunError::Other)?;
    let table = Table::read(&run.join("gauges.csv"))?;
    let record_end = table.time.last().copied().unwrap_or(0.0);
    let window = cfg.window(record_end)?;
    tracing::info!(t0 = window.t0, t1 = window.t1(), periods = window.periods, reason = %window.reason, "analysis window");
    let gauges = analyse_gauges(&cfg, &table, &window)?;
    let mut warnings = Vec::new();
    let k = try_open_water_wavenumber(cfg.omega(), cfg.depth, cfg.g)
        .map_err(|e| RunError::Other(e.to_string()))?;
    let wavelength = 2.0 * std::f64::consts::PI / k;

    let source = incident.or(cfg.incident).unwrap_or(IncidentSource::Run);
    let has_ice = cfg.ice.is_some();
    let target_energy = 0.5 * (cfg.height / 2.0).powi(2);
    let (e_front, e_rear, incident_source) = match source {
        IncidentSource::Target => (
            Some(target_energy),
            Some(target_energy),
            format!("target wave, E = (H/2)^2/2 = {target_energy:.6e} m^2"),
        ),
        // A run without ice is itself the incident wave: no companion needed.
        IncidentSource::Run if !has_ice => (None, None, "not needed: run without ice".into()),
        IncidentSource::Run => {
            let (f, r, what) = companion_energies(run, &cfg, window.periods)?;
            (Some(f), Some(r), what)
        }
    };
    let front = gauges.get(&cfg.front_gauge).map(|g| g.0.energy);
    let rear = gauges.get(&cfg.rear_gauge).map(|g| g.0.energy);
    let r = front
        .zip(e_front)
        .filter(|_| has_ice)
        .map(|(e, ei)| (e - ei).abs() / ei);
    let t = rear.zip(e_rear).filter(|_| has_ice).map(|(e, ei)| e / ei);

    // validate() and analyse_gauges() guarantee both lookups; `get` keeps it panic-free.
    // Phases relative to the common window start, so the gauges are comparable.
    let at = |names: &[String]| -> (Vec<f64>, Vec<num_complex::Complex64>) {
        names
            .iter()
            .filter_map(|g| Some((*cfg.gauges.get(g)?, gauges.get(g)?.1.first_harmonic)))
            .unzip()
    };
    // the waves separated at `names`; its spacing warnings (or its failure) logged and kept
    let mut separated = |names: &[String]| {
        let (pos, coef) = at(names);
        match separate(&pos, &coef, k) {
            Ok(s) => {
                for w in &s.warnings {
                    tracing::warn!("{w}");
                }
                warnings.extend(s.warnings.clone());
                Some(s)
            }
            Err(e) => {
                tracing::warn!("{e}");
                warnings.push(e);
                None
            }
        }
    };
    let (mut r_sep, mut inc_amp, mut t_sep) = (None, None, None);
    if cfg.separation_gauges.len() >= 2
        && let Some(s) = separated(&cfg.separation_gauges)
    {
        r_sep = Some(s.reflection_energy);
        inc_amp = Some(s.incident.norm());
    }
    if let (Some(a_i), true) = (inc_amp, cfg.transmission_gauges.len() >= 2 && has_ice)
        && let Some(s) = separated(&cfg.transmission_gauges)
    {
        t_sep = Some((s.incident.norm() / a_i).powi(2));
    }

    let (mut ow_mean, mut ow_max) = (None, None);
    let ow_path = run.join("overwash.csv");
    if ow_path.exists() {
        let ow = Table::read(&ow_path)?;
        if let Some(col) = ow.columns.first() {
            let a = analyse(&ow.time, col, &window)?;
            ow_mean = Some(a.mean.max(0.0));
            let samples =
                crate::signal::resample(&ow.time, col, &window, crate::signal::PER_PERIOD)?;
            ow_max = Some(samples.iter().copied().fold(0.0, f64::max));
        }
    }

    let problem = cfg.plate_problem();
    let solution = match &problem {
        Some(p) => match p.solve_converged(1e-6, 256) {
            Ok(c) => Some(c.solution),
            Err(e) => {
                warnings.push(format!("linear theory failed: {e}"));
                None
            }
        },
        None => None,
    };
    let mut points = Vec::new();
    if let Some(pts) = ice_point_table(run, &cfg)? {
        for (name, col) in pts.names.iter().zip(&pts.columns) {
            let a = analyse(&pts.time, col, &window)?;
            let s = cfg.ice_points.get(name).copied();
            if s.is_none() {
                warnings.push(format!(
                    "ice point `{name}` has no position in analysis.ice_points: not plotted along the ice"
                ));
            }
            points.push(PointResult {
                name: name.clone(),
                s: s.unwrap_or(f64::NAN),
                amplitude: a.first_harmonic.norm(),
                half_peak_to_peak: a.half_peak_to_peak,
                theory: match (&solution, s) {
                    (Some(sol), Some(s)) => Some(sol.displacement(s).norm() * cfg.height / 2.0),
                    _ => None,
                },
            });
        }
    }

    let result = RunResult {
        run: run.to_path_buf(),
        period: cfg.period,
        height: cfg.height,
        depth: cfg.depth,
        wavelength,
        lambda_over_l: cfg.ice.as_ref().map(|i| wavelength / i.length),
        window_t0: window.t0,
        window_t1: window.t1(),
        window_periods: window.periods,
        window_reason: window.reason.clone(),
        gauges: gauges.values().map(|g| g.0.clone()).collect(),
        incident_source,
        e_incident_front: e_front,
        e_incident_rear: e_rear,
        r,
        t,
        r_separated: r_sep,
        t_separated: t_sep,
        incident_amplitude_separated: inc_amp,
        overwash_mean_depth: ow_mean,
        overwash_max_depth: ow_max,
        points,
        theory_r: solution.as_ref().map(|s| s.r),
        theory_t: solution.as_ref().map(|s| s.t),
        warnings,
    };
    write_run_outputs(&cfg, &table, &window, &result, solution.as_ref(), out)?;
    Ok(result)
}

fn write_run_outputs(
    cfg: &AnalysisSection,
    table: &Table,
    window: &Window,
    result: &RunResult,
    solution: Option<&crate::theory::PlateSolution>,
    out: &Path,
) -> Result<(), RunError> {
    let io = |e: std::io::Error| RunError::Other(format!("cannot write to {}: {e}", out.display()));
    ipc_schema::report::write_json(&out.join("summary.json"), result).map_err(io)?;
    let rows: Vec<Vec<f64>> = result
        .gauges
        .iter()
        .map(|g| vec![g.x, g.energy, g.amplitude, g.half_peak_to_peak])
        .collect();
    let mut text =
        String::from("gauge,x_m,energy_m2,first_harmonic_amplitude_m,half_peak_to_peak_m\n");
    for (g, r) in result.gauges.iter().zip(&rows) {
        text.push_str(&format!("{},{},{},{},{}\n", g.name, r[0], r[1], r[2], r[3]));
    }
    std::fs::create_dir_all(out).map_err(io)?;
    std::fs::write(out.join("gauges.csv"), text).map_err(io)?;
    if !result.points.is_empty() {
        let mut text = String::from(
            "# vibration amplitude of the ice points over the analysis window: first harmonic \
             (the one compared), half the peak-to-peak, linear thin-plate theory |W| H/2\n\
             point,x_from_weather_edge_m,first_harmonic_amplitude_m,half_peak_to_peak_m,theory_m\n",
        );
        for p in &result.points {
            let th = p.theory.map_or(String::new(), |v| format!("{v:.6e}"));
            text.push_str(&format!(
                "{},{},{:.6e},{:.6e},{th}\n",
                p.name, p.s, p.amplitude, p.half_peak_to_peak
            ));
        }
        std::fs::write(out.join("amplitudes.csv"), text).map_err(io)?;
    }
    let mut plot_errors = Vec::new();
    // Fig. 4 kind: elevation vs time with the target (amplitude H/2 at the wave period, its
    // phase aligned with the gauge's first harmonic over the window).
    for g in &result.gauges {
        let Ok(col) = table.column(&g.name) else {
            continue;
        };
        let a = analyse(&table.time, col, window)?;
        let phase = a.first_harmonic.arg();
        let omega = cfg.omega();
        let sim: Vec<(f64, f64)> = table
            .time
            .iter()
            .copied()
            .zip(col.iter().copied())
            .collect();
        let target: Vec<(f64, f64)> = table
            .time
            .iter()
            .filter(|&&t| t >= window.t0 && t <= window.t1())
            .map(|&t| {
                (
                    t,
                    cfg.height / 2.0 * (omega * (t - window.t0) + phase).cos(),
                )
            })
            .collect();
        let f = Figure::new(
            format!("Wave gauge {} (x = {} m)", g.name, g.x),
            "time t (s)",
            "free-surface elevation η (m)",
        )
        .with(Series::new("simulation", sim, Style::Line))
        .with(Series::new("target H/2 (in window)", target, Style::Dashed))
        .with(Series::new(
            "analysis window",
            vec![
                (window.t0, -g.half_peak_to_peak * 1.1),
                (window.t0, g.half_peak_to_peak * 1.1),
            ],
            Style::Line,
        ))
        .with(Series::new(
            "",
            vec![
                (window.t1(), -g.half_peak_to_peak * 1.1),
                (window.t1(), g.half_peak_to_peak * 1.1),
            ],
            Style::Line,
        ));
        if let Err(e) = f.save(&out.join(format!("gauge_{}.png", g.name))) {
            plot_errors.push(e);
        }
    }
    if !result.points.is_empty() {
        let mut pts: Vec<&PointResult> = result.points.iter().filter(|p| p.s.is_finite()).collect();
        pts.sort_by(|a, b| a.s.total_cmp(&b.s));
        let mut f = Figure::new(
            "Vibration amplitude along the ice (first harmonic)",
            "distance from weather edge x (m)",
            "vibration amplitude (m)",
        )
        .with(Series::new(
            "simulation, first harmonic",
            pts.iter().map(|p| (p.s, p.amplitude)).collect(),
            Style::LinePoints,
        ))
        .with(Series::new(
            "simulation, half peak-to-peak",
            pts.iter().map(|p| (p.s, p.half_peak_to_peak)).collect(),
            Style::Points,
        ));
        if let (Some(sol), Some(ice)) = (solution, &cfg.ice) {
            f = f.with(Series::new(
                "linear thin-plate theory",
                (0..=200)
                    .map(|i| {
                        let s = ice.length * i as f64 / 200.0;
                        (s, sol.displacement(s).norm() * cfg.height / 2.0)
                    })
                    .collect(),
                Style::Dashed,
            ));
        }
        f.y_range = None;
        if let Err(e) = f.save(&out.join("vibration_amplitude.png")) {
            plot_errors.push(e);
        }
    }
    for e in plot_errors {
        tracing::warn!("{e}");
    }
    Ok(())
}

/// Figures over several analysed runs: R and T vs λ/L with the linear theory (Figs. 7, 9)
/// and the mean overwash depth vs wave height (Fig. 8).
pub fn summary_plots(
    results: &[RunResult],
    configs: &[AnalysisSection],
    out: &Path,
) -> Result<(), String> {
    let rt: Vec<&RunResult> = results
        .iter()
        .filter(|r| r.lambda_over_l.is_some())
        .collect();
    if !rt.is_empty() {
        let pts = |f: &dyn Fn(&RunResult) -> Option<f64>| -> Vec<(f64, f64)> {
            rt.iter()
                .filter_map(|r| Some((r.lambda_over_l?, f(r)?)))
                .collect()
        };
        let mut fig = Figure::new("Reflection and transmission", "λ / L (–)", "R, T (–)")
            .with(Series::new("R (eq. 23)", pts(&|r| r.r), Style::Points))
            .with(Series::new("T (eq. 24)", pts(&|r| r.t), Style::Points))
            .with(Series::new(
                "R (separation)",
                pts(&|r| r.r_separated),
                Style::Points,
            ));
        // Theory curves for the ice and depth of the first run that has them.
        if let Some(p) = configs.iter().find_map(|c| c.plate_problem()) {
            let (r, t) = theory_curves(&p, 0.5, 2.5, 60);
            fig = fig
                .with(Series::new("R linear theory", r, Style::Dashed))
                .with(Series::new("T linear theory", t, Style::Dashed));
        }
        fig.y_range = Some((0.0, 1.05));
        fig.save(&out.join("rt_vs_lambda.png"))?;
    }
    let ow: Vec<(f64, f64)> = results
        .iter()
        .filter_map(|r| Some((r.height, r.overwash_mean_depth?)))
        .collect();
    if !ow.is_empty() {
        Figure::new(
            "Mean overwash depth at the middle of the ice",
            "wave height H (m)",
            "mean overwash depth (m)",
        )
        .with(Series::new("simulation", ow, Style::LinePoints))
        .save(&out.join("overwash_vs_height.png"))?;
    }
    Ok(())
}

/// Points (x, y) of a curve.
pub type Curve = Vec<(f64, f64)>;

/// R and T of the linear theory against λ/L for the plate and depth of `p`, λ/L from
/// `lo` to `hi` (open-water λ; the period is found from λ).
pub fn theory_curves(p: &PlateProblem, lo: f64, hi: f64, n: usize) -> (Curve, Curve) {
    let mut r = Vec::new();
    let mut t = Vec::new();
    for i in 0..=n {
        let ratio = lo + (hi - lo) * i as f64 / n as f64;
        let lambda = ratio * p.length;
        let k = 2.0 * std::f64::consts::PI / lambda;
        let omega = (p.g * k * (k * p.depth).tanh()).sqrt();
        let q = PlateProblem {
            period: 2.0 * std::f64::consts::PI / omega,
            ..*p
        };
        if let Ok(c) = q.solve_converged(1e-5, 128) {
            r.push((ratio, c.solution.r));
            t.push((ratio, c.solution.t));
        }
    }
    (r, t)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use std::f64::consts::PI;

    const CONFIG: &str = r#"
[analysis]
period = 0.8
height = 0.025
depth = 0.9
source_x = 0.0
absorber_x = 40.0
ramp_time = 1.0
front_gauge = "front"
rear_gauge = "rear"
separation_gauges = ["front", "g2", "g3"]
transmission_gauges = ["rear", "rear2"]
incident = "run"
gauges = { front = 3.0, g2 = 3.23, g3 = 3.55, rear = 9.0, rear2 = 9.3 }
ice = { x = 5.0, length = 1.0, thickness = 0.01, youngs_modulus = 1.6e9, poisson = 0.4, density = 905.0 }
ice_points = { A = 0.1, C = 0.5, E = 0.9 }
"#;

    /// Writes a synthetic run: incident wave a_i, reflected a_r upstream of the ice,
    /// transmitted a_t downstream, switched on as each front passes; ice points oscillating.
    pub(crate) fn write_run(dir: &Path, a_r: f64, a_t: f64, with_ice: bool) {
        std::fs::create_dir_all(dir).unwrap();
        let (period, depth, a_i) = (0.8, 0.9, 0.0125);
        let omega = 2.0 * PI / period;
        let k = crate::dispersion::open_water_wavenumber(omega, depth, 9.81);
        let cg = open_water_group_velocity(omega, depth, 9.81);
        let on = |t: f64, dist: f64| if t > 1.0 + dist / cg { 1.0 } else { 0.0 };
        let gauges = [
            ("front", 3.0),
            ("g2", 3.23),
            ("g3", 3.55),
            ("rear", 9.0),
            ("rear2", 9.3),
        ];
        let mut s = String::from("time,front,g2,g3,rear,rear2\n");
        let mut p = String::from("time,A,C,E\n");
        let mut o = String::from("time,depth_mid\n");
        for n in 0..4000 {
            let t = n as f64 * 0.01;
            let mut row = vec![format!("{t}")];
            for (_, x) in gauges {
                let mut eta = if x < 5.0 || !with_ice {
                    a_i * on(t, x) * (k * x - omega * t).cos()
                } else {
                    a_t * on(t, x) * (k * x - omega * t + 0.7).cos()
                };
                if with_ice && x < 5.0 {
                    eta += a_r * on(t, 10.0 - x) * (k * x + omega * t + 0.3).cos();
                }
                row.push(format!("{eta}"));
            }
            s.push_str(&(row.join(",") + "\n"));
            p.push_str(&format!(
                "{t},{},{},{}\n",
                0.008 * (omega * t).sin(),
                0.002 * (omega * t).cos(),
                0.007 * (omega * t + 1.0).sin()
            ));
            o.push_str(&format!("{t},{}\n", (0.004 * (omega * t).sin()).max(0.0)));
        }
        std::fs::write(dir.join("gauges.csv"), s).unwrap();
        if with_ice {
            std::fs::write(dir.join("ice_points.csv"), p).unwrap();
            std::fs::write(dir.join("overwash.csv"), o).unwrap();
            std::fs::write(dir.join("analysis.toml"), CONFIG).unwrap();
        }
    }

    #[test]
    fn synthetic_run_gives_known_r_t_overwash_and_amplitudes() {
        let root_tmp = tempfile::tempdir().expect("a temporary folder");
        let root = root_tmp.path().to_path_buf();
        let run = root.join("ice");
        write_run(&run, 0.0075, 0.01, true);
        write_run(&root.join("no-ice"), 0.0, 0.0, false);
        let out = run.join("analysis");
        let r = analyse_run(&run, None, &out, None).unwrap();
        // Transmitted energy ratio (0.01/0.0125)² = 0.64 exactly.
        assert!((r.t.unwrap() - 0.64).abs() < 1e-4, "{r:?}");
        // Separation: (0.0075/0.0125)² = 0.36, and behind the ice 0.64 again.
        assert!((r.r_separated.unwrap() - 0.36).abs() < 0.36 * 0.02, "{r:?}");
        assert!((r.t_separated.unwrap() - 0.64).abs() < 0.64 * 0.02, "{r:?}");
        assert!((r.incident_amplitude_separated.unwrap() - 0.0125).abs() < 1.25e-4);
        // Eq. 23 at a single gauge depends on where it stands in the partial standing wave:
        // E_front = (a_i² + a_r² + 2 a_i a_r cos θ)/2, θ the local phase; check that formula.
        let (k, x, ai, ar) = (2.0 * PI / r.wavelength, 3.0, 0.0125, 0.0075);
        let e_front = 0.5 * (ai * ai + ar * ar + 2.0 * ai * ar * (2.0 * k * x + 0.3).cos());
        let e_inc = 0.5 * ai * ai;
        let expect = (e_front - e_inc).abs() / e_inc;
        assert!(
            (r.r.unwrap() - expect).abs() < 1e-3 * expect,
            "{} {expect}",
            r.r.unwrap()
        );
        let a = r.points.iter().find(|p| p.name == "A").unwrap();
        assert!((a.amplitude - 0.008).abs() < 1e-5 && (a.half_peak_to_peak - 0.008).abs() < 1e-5);
        assert!(a.theory.unwrap() > 0.0);
        // Mean of max(0, 0.004 sin) over whole periods: 0.004/π.
        assert!(
            (r.overwash_mean_depth.unwrap() - 0.004 / PI).abs() < 1e-5,
            "{r:?}"
        );
        assert!((r.overwash_max_depth.unwrap() - 0.004).abs() < 1e-6);
        assert!(r.window_reason.contains("group velocity"));
        for f in [
            "summary.json",
            "gauges.csv",
            "gauge_front.png",
            "gauge_front.csv",
            "vibration_amplitude.png",
            "vibration_amplitude.csv",
        ] {
            assert!(out.join(f).exists(), "{f}");
        }
        // With the target as E_incident, T = E_rear / ((H/2)²/2) is the same here.
        let r2 = analyse_run(&run, None, &out, Some(IncidentSource::Target)).unwrap();
        assert!((r2.t.unwrap() - 0.64).abs() < 1e-4);
        std::fs::remove_dir_all(root).unwrap();
    }

    #[test]
    fn config_errors_name_the_field() {
        let bad = CONFIG.replace("period = 0.8", "period = -1.0");
        let f: AnalysisFile = toml::from_str(&bad).unwrap();
        assert_eq!(
            f.analysis.validate().unwrap_err(),
            "invalid value analysis.period = -1: must be a finite number > 0"
        );
        let bad = CONFIG.replace("g3 = 3.55,", "");
        let f: AnalysisFile = toml::from_str(&bad).unwrap();
        assert!(
            f.analysis
                .validate()
                .unwrap_err()
                .starts_with("analysis: gauge `g3` has no position")
        );
        let bad = CONFIG.replace("ramp_time", "ramp_tme");
        let e = toml::from_str::<AnalysisFile>(&bad)
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown field `ramp_tme`"), "{e}");
    }

    #[test]
    fn run_without_ice_needs_no_companion() {
        let root_tmp = tempfile::tempdir().expect("a temporary folder");
        let root = root_tmp.path().to_path_buf();
        let run = root.join("no-ice");
        write_run(&run, 0.0, 0.0, false);
        let cfg = CONFIG
            .lines()
            .filter(|l| !l.starts_with("ice"))
            .collect::<Vec<_>>()
            .join("\n");
        std::fs::write(run.join("analysis.toml"), cfg).unwrap();
        let r = analyse_run(&run, None, &run.join("analysis"), None).unwrap();
        assert!(r.r.is_none() && r.t.is_none());
        // The separation sees a pure incident wave of amplitude H/2.
        assert!(r.r_separated.unwrap() < 1e-6, "{r:?}");
        assert!((r.incident_amplitude_separated.unwrap() - 0.0125).abs() < 1e-5);
        let front = r.gauges.iter().find(|g| g.name == "front").unwrap();
        assert!((front.energy - 0.5 * 0.0125f64.powi(2)).abs() < 1e-4 * front.energy);
        std::fs::remove_dir_all(root).unwrap();
    }

    #[test]
    fn missing_companion_run_is_explained() {
        let root_tmp = tempfile::tempdir().expect("a temporary folder");
        let root = root_tmp.path().to_path_buf();
        let run = root.join("ice");
        write_run(&run, 0.0075, 0.01, true);
        let e = analyse_run(&run, None, &run.join("a"), None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("no companion run without ice"), "{e}");
        std::fs::remove_dir_all(root).unwrap();
    }
}
