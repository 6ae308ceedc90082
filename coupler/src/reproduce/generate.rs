//! The case folders of the study, generated from Table 1 (`table1.toml`, [`super::table`])
//! and the numerics of `template.toml` (which documents what is added and from where):
//! one folder per run (`case.toml`, `analysis.toml`) and one per wave condition for its
//! companion run without ice (`case.toml`, run as `fluid-solver tank CASE --out DIR`).

use super::table::{Barriers, Run, Table1, Waves};
use serde::{Deserialize, Serialize};
use std::path::Path;
use toml::{Table, Value};

/// `[generate]` of the template: the resolution and the layout rules. Every number is
/// finite and > 0 ([`Template::parse`] checks).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Generate {
    /// Fluid cells per wavelength: `fluid.tank.dx` = λ / this.
    pub cells_per_wavelength: f64,
    /// Fluid cells per wave height in the free-surface band: `fluid.tank.dy_surface` =
    /// H / this.
    pub cells_per_height: f64,
    /// The ice mesh, cells along x and y (`solid.cells`), each ≥ 1.
    pub solid_cells: [u32; 2],
    /// Half-height of the free-surface band in wave heights: `fluid.tank.band_half_height`
    /// = this × H, or the template's value if larger.
    pub band_heights: f64,
    /// Wave ramp in periods: `waves.ramp_time` = this × T.
    pub ramp_periods: f64,
    /// Length of the absorption zone at the tank's far end, m: `waves.absorption_zone` =
    /// [tank length − this, tank length].
    pub absorption_length: f64,
    /// Relaxation of the generation zone per wave period: `waves.relaxation_time` =
    /// T / this.
    pub relaxation_per_period: f64,
    /// Wave periods analysed: `coupling.end_time` = the start of the analysis window
    /// (`wave_analysis`'s rule with the run's gauges and ice: ramp + arrival at the
    /// farthest gauge in use, of the ice's reflection upstream, + transient periods) plus
    /// this and a quarter period, up to the next 0.1 s; a companion run takes the longest
    /// of its waves' runs. Without it, the template's `coupling.end_time`.
    #[serde(default)]
    pub analysis_periods: Option<f64>,
}

/// `[mesh_study]` of the template: the fluid-mesh convergence study of the coupled case,
/// its cases at each resolution (the one equal to the template's is the study itself).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MeshStudy {
    /// Table 1 cases it runs (each case's run with barriers where it has one).
    pub cases: Vec<u32>,
    /// The resolutions; the one equal to the template's is the study's own level.
    pub levels: Vec<Resolution>,
}

/// `[wave_study]` of the template (the paper's Fig. 4): the waves of one case without ice at
/// several cells per wave height, at the study's cells per wavelength.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WaveStudy {
    /// The Table 1 case whose waves are run.
    pub case: u32,
    /// Fluid cells per wave height of each run, each ≥ 2 (the study's own value is its
    /// companion run, not run again).
    pub cells_per_height: Vec<f64>,
}

/// `[solid_study]` of the template (the paper's Fig. 5 and Table 2(a)): one case on several
/// ice meshes, at the study's fluid resolution.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SolidStudy {
    /// The Table 1 case run on each mesh.
    pub case: u32,
    /// The ice meshes, cells along x and y, each ≥ 1 (the study's own `solid_cells` is its
    /// run, not run again).
    pub cells: Vec<[u32; 2]>,
}

/// The template: `[generate]`, `[analysis]`, the studies of the resolution and the case
/// sections.
#[derive(Debug, Clone, PartialEq)]
pub struct Template {
    /// `[generate]`: resolution and layout rules.
    pub generate: Generate,
    /// `[analysis]`, written as each run's `analysis.toml`.
    pub analysis: Table,
    /// `[mesh_study]`, if the template has one.
    pub mesh_study: Option<MeshStudy>,
    /// `[wave_study]`, if the template has one.
    pub wave_study: Option<WaveStudy>,
    /// `[solid_study]`, if the template has one.
    pub solid_study: Option<SolidStudy>,
    /// Every other section: the numerics of the case.
    pub case: Table,
}

fn err(path: &Path, e: impl std::fmt::Display) -> String {
    format!("{}: {e}", path.display())
}

impl Template {
    /// Reads and checks the template file `path` ([`parse`](Self::parse)); the errors
    /// name the file.
    pub fn read(path: &Path) -> Result<Template, String> {
        let text = std::fs::read_to_string(path).map_err(|e| err(path, e))?;
        Template::parse(&text).map_err(|e| err(path, e))
    }

    /// Parses and checks a template. Errors: TOML syntax, no `[generate]` or `[analysis]`, a
    /// `[generate]` or study section with unknown or missing keys, a `[generate]` number or
    /// a mesh-study level's value not finite and > 0, wave-study cells per height below 2,
    /// a mesh with 0 cells in a direction.
    pub fn parse(text: &str) -> Result<Template, String> {
        let mut case: Table = text.parse().map_err(|e: toml::de::Error| e.to_string())?;
        let generate: Generate = case
            .remove("generate")
            .ok_or("no [generate] section")?
            .try_into()
            .map_err(|e: toml::de::Error| format!("[generate]: {e}"))?;
        let analysis = match case.remove("analysis") {
            Some(Value::Table(a)) => a,
            _ => return Err("no [analysis] section".into()),
        };
        fn sub<T: serde::de::DeserializeOwned>(
            case: &mut Table,
            name: &str,
        ) -> Result<Option<T>, String> {
            case.remove(name)
                .map(|v| {
                    v.try_into()
                        .map_err(|e: toml::de::Error| format!("[{name}]: {e}"))
                })
                .transpose()
        }
        let mesh_study: Option<MeshStudy> = sub(&mut case, "mesh_study")?;
        let wave_study: Option<WaveStudy> = sub(&mut case, "wave_study")?;
        let solid_study: Option<SolidStudy> = sub(&mut case, "solid_study")?;
        for (i, m) in wave_study
            .iter()
            .flat_map(|w| w.cells_per_height.iter().enumerate())
        {
            if !(m.is_finite() && *m >= 2.0) {
                return Err(format!(
                    "wave_study.cells_per_height[{i}] = {m}: must be a number >= 2 (cells)"
                ));
            }
        }
        for (i, c) in solid_study.iter().flat_map(|s| s.cells.iter().enumerate()) {
            if c.contains(&0) {
                return Err(format!(
                    "solid_study.cells[{i}] = {c:?}: must be at least 1 each"
                ));
            }
        }
        for (i, l) in mesh_study.iter().flat_map(|m| m.levels.iter().enumerate()) {
            for (k, v) in [
                ("cells_per_wavelength", l.cells_per_wavelength),
                ("cells_per_height", l.cells_per_height),
                ("max_dt", l.max_dt),
            ] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(format!(
                        "mesh_study.levels[{i}].{k} = {v}: must be a finite number > 0"
                    ));
                }
            }
        }
        let g = &generate;
        for (k, v) in [
            ("cells_per_wavelength", g.cells_per_wavelength),
            ("cells_per_height", g.cells_per_height),
            ("band_heights", g.band_heights),
            ("ramp_periods", g.ramp_periods),
            ("absorption_length", g.absorption_length),
            ("relaxation_per_period", g.relaxation_per_period),
            ("analysis_periods", g.analysis_periods.unwrap_or(1.0)),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("generate.{k} = {v}: must be a finite number > 0"));
            }
        }
        if g.solid_cells.contains(&0) {
            return Err(format!(
                "generate.solid_cells = {:?}: must be at least 1 each",
                g.solid_cells
            ));
        }
        Ok(Template {
            generate,
            analysis,
            mesh_study,
            wave_study,
            solid_study,
            case,
        })
    }

    /// Sets the adaptive window's bound `coupling.time_window.max_dt` (s), for a mesh study
    /// whose time step follows the mesh; an error if the template's window is not adaptive.
    pub fn set_max_dt(&mut self, max_dt: f64) -> Result<(), String> {
        if !(max_dt.is_finite() && max_dt > 0.0) {
            return Err(format!(
                "--max-dt {max_dt}: must be a finite number > 0 (s)"
            ));
        }
        let window = self
            .case
            .get_mut("coupling")
            .and_then(|c| c.get_mut("time_window"))
            .and_then(Value::as_table_mut)
            .filter(|w| w.get("type").and_then(Value::as_str) == Some("adaptive"))
            .ok_or("--max-dt: the template's coupling.time_window is not adaptive")?;
        window.insert("max_dt".into(), Value::Float(max_dt));
        Ok(())
    }
}

/// The table `path` of `t` (created as needed).
fn section<'a>(t: &'a mut Table, path: &[&str]) -> &'a mut Table {
    path.iter().fold(t, |t, k| {
        t.entry(k.to_string())
            .or_insert_with(|| Value::Table(Table::new()))
            .as_table_mut()
            .expect("the template's sections are tables")
    })
}

fn f(x: f64) -> Value {
    // rounded to 1e-9: the figures stay readable and equal across runs
    Value::Float((x * 1e9).round() / 1e9)
}

fn gauge(name: &str, x: f64) -> Value {
    let mut g = Table::new();
    g.insert("name".into(), Value::String(name.into()));
    g.insert("x".into(), f(x));
    Value::Table(g)
}

/// The fluid's sections of a wave condition: `[fluid.tank]` without the ice, `[waves]`,
/// `[probes]`.
fn fluid(t: &Table1, tpl: &Template, w: &Waves, case: &mut Table) {
    let g = &tpl.generate;
    let lambda = w.wavelength();
    let tank = section(case, &["fluid", "tank"]);
    tank.insert("length".into(), f(t.tank_length));
    tank.insert("height".into(), f(t.tank_height));
    tank.insert("depth".into(), f(w.depth));
    tank.insert("dx".into(), f(lambda / g.cells_per_wavelength));
    tank.insert("dy_surface".into(), f(w.height / g.cells_per_height));
    let band = tank
        .get("band_half_height")
        .and_then(Value::as_float)
        .unwrap_or(0.0)
        .max(g.band_heights * w.height);
    tank.insert("band_half_height".into(), f(band));
    let waves = section(case, &["waves"]);
    waves.insert("period".into(), f(w.period));
    waves.insert("height".into(), f(w.height));
    waves.insert("ramp_time".into(), f(g.ramp_periods * w.period));
    waves.insert(
        "generation_zone".into(),
        Value::Array(vec![f(0.0), f(lambda)]),
    );
    waves.insert(
        "absorption_zone".into(),
        Value::Array(vec![
            f(t.tank_length - g.absorption_length),
            f(t.tank_length),
        ]),
    );
    waves.insert(
        "relaxation_time".into(),
        f(w.period / g.relaxation_per_period),
    );
    let (x0, end) = (t.ice_x0, t.ice_x0 + t.ice_length);
    let mut gauges: Vec<Value> = [("front", 1.15), ("g2", 0.8), ("g3", 0.4), ("g4", 0.0)]
        .iter()
        .map(|(n, k)| gauge(n, x0 - 0.35 - k * lambda))
        .collect();
    gauges.push(gauge("rear", end + 1.0));
    gauges.push(gauge("rear2", end + 1.0 + 0.35 * lambda));
    section(case, &["probes"]).insert("gauges".into(), Value::Array(gauges));
}

/// `case.toml` and `analysis.toml` of a run.
pub fn run_case(t: &Table1, tpl: &Template, run: &Run) -> Result<(String, String), String> {
    let mut case = tpl.case.clone();
    fluid(t, tpl, &run.waves(), &mut case);
    let gr = &run.group;
    let ice = section(&mut case, &["fluid", "tank", "ice"]);
    ice.insert("x0".into(), f(t.ice_x0));
    ice.insert("length".into(), f(t.ice_length));
    ice.insert("thickness".into(), f(gr.thickness));
    ice.insert("density".into(), f(gr.density));
    ice.insert(
        "barriers".into(),
        Value::Boolean(run.barriers == Barriers::With),
    );
    // the sheet floats at its equilibrium draft (fluid-solver's RHO_WATER)
    let bottom = gr.depth - gr.density * gr.thickness / 1000.0;
    let solid = section(&mut case, &["solid"]);
    solid.insert("length".into(), f(t.ice_length));
    solid.insert("thickness".into(), f(gr.thickness));
    solid.insert("origin".into(), Value::Array(vec![f(t.ice_x0), f(bottom)]));
    let [nx, ny] = tpl.generate.solid_cells;
    solid.insert(
        "cells".into(),
        Value::Array(vec![Value::Integer(nx.into()), Value::Integer(ny.into())]),
    );
    solid.insert("density".into(), f(gr.density));
    solid.insert("youngs_modulus".into(), f(gr.youngs_modulus));
    solid.insert("poisson_ratio".into(), f(gr.poisson_ratio));
    let mut fixed = Table::new();
    fixed.insert(
        "point".into(),
        Value::Array(vec![f(t.ice_x0 + 0.5 * t.ice_length), f(bottom)]),
    );
    fixed.insert("components".into(), Value::String("x".into()));
    solid.insert("fixed".into(), Value::Array(vec![Value::Table(fixed)]));
    let probes = ["A", "B", "C", "D", "E"]
        .iter()
        .zip([0.1, 0.3, 0.5, 0.7, 0.9])
        .map(|(name, s)| {
            let mut p = Table::new();
            p.insert("name".into(), Value::String(name.to_string()));
            p.insert(
                "position".into(),
                Value::Array(vec![
                    f(t.ice_x0 + s * t.ice_length),
                    f(bottom + 0.5 * gr.thickness),
                ]),
            );
            Value::Table(p)
        })
        .collect();
    solid.insert("probe".into(), Value::Array(probes));
    let header = format!(
        "# {}: Huang et al. (2019) Table 1, case {} ({} edge barriers), T = {} s, H = {} m, h = {} m,\n\
         # lambda = {:.4} m. Generated by `fsi reproduce` from cases/huang2019/table1.toml and\n\
         # template.toml: change those, not this file.\n",
        run.name(),
        run.row.case,
        run.barriers.label(),
        run.row.period,
        run.row.height,
        gr.depth,
        run.wavelength
    );
    let mut analysis = Table::new();
    analysis.insert("analysis".into(), Value::Table(tpl.analysis.clone()));
    if let Some(n) = tpl.generate.analysis_periods {
        let a = wave_analysis::run::AnalysisSection::with_case(analysis.clone(), &case)
            .map_err(|e| format!("{}: the analysis: {e}", run.name()))?;
        let start = a.window_start().map_err(|e| e.to_string())?;
        let end = ((start + (n + 0.25) * run.row.period) * 10.0).ceil() / 10.0;
        section(&mut case, &["coupling"]).insert("end_time".into(), f(end));
    }
    let case_text = header + &toml::to_string(&case).map_err(|e| e.to_string())?;
    let analysis_text = format!(
        "# The analysis of {} (wave-analysis/README.md); the waves, gauges and ice come from\n\
         # case.toml. Generated by `fsi reproduce` from cases/huang2019/template.toml.\n{}",
        run.name(),
        toml::to_string(&analysis).map_err(|e| e.to_string())?
    );
    Ok((case_text, analysis_text))
}

/// `case.toml` of the companion run without ice of a wave condition: the fluid's tank on
/// its own adaptive step, as long as the coupled runs.
pub fn companion_case(t: &Table1, tpl: &Template, w: &Waves) -> Result<String, String> {
    let mut case = Table::new();
    for k in ["fluid", "waves"] {
        if let Some(v) = tpl.case.get(k) {
            case.insert(k.into(), v.clone());
        }
    }
    if let Some(Value::Table(fl)) = case.get_mut("fluid") {
        fl.remove("participant");
    }
    let tank = section(&mut case, &["fluid", "tank"]);
    tank.remove("ice");
    let coupling = tpl.case.get("coupling").and_then(Value::as_table);
    for (k, to) in [("dt", "dt"), ("end_time", "end_time")] {
        if let Some(v) = coupling.and_then(|c| c.get(k)) {
            tank.insert(to.into(), v.clone());
        }
    }
    if tpl.generate.analysis_periods.is_some() {
        // as long as the longest of the runs with these waves
        let mut end = None::<f64>;
        for r in t.runs(None)?.iter().filter(|r| r.waves() == *w) {
            let (text, _) = run_case(t, tpl, r)?;
            let case: Table = text.parse().map_err(|e: toml::de::Error| e.to_string())?;
            let e = case["coupling"]["end_time"].as_float().unwrap_or(0.0);
            end = Some(end.map_or(e, |x| x.max(e)));
        }
        let end = end.ok_or_else(|| format!("{}: no run of Table 1 has these waves", w.name()))?;
        tank.insert("end_time".into(), f(end));
    }
    fluid(t, tpl, w, &mut case);
    let header = format!(
        "# {}: the tank of Huang et al. (2019) without ice, T = {} s, H = {} m, h = {} m: the\n\
         # incident wave at every gauge of the runs with these waves. Generated by `fsi\n\
         # reproduce` from cases/huang2019/table1.toml and template.toml.\n",
        w.name(),
        w.period,
        w.height,
        w.depth
    );
    Ok(header + &toml::to_string(&case).map_err(|e| e.to_string())?)
}

/// Writes the folders of `runs` and their companions under `out`: `out/<run>/` and
/// `out/companions/<waves>/`. Returns the folders written.
pub fn write_study(
    out: &Path,
    t: &Table1,
    tpl: &Template,
    runs: &[Run],
) -> Result<Vec<std::path::PathBuf>, String> {
    let mut written = Vec::new();
    let write = |dir: &Path, name: &str, text: &str| -> Result<(), String> {
        std::fs::create_dir_all(dir).map_err(|e| err(dir, e))?;
        let p = dir.join(name);
        std::fs::write(&p, text).map_err(|e| err(&p, e))
    };
    for r in runs {
        let dir = out.join(r.name());
        let (case, analysis) = run_case(t, tpl, r)?;
        write(&dir, "case.toml", &case)?;
        write(&dir, "analysis.toml", &analysis)?;
        written.push(dir);
    }
    for w in Table1::companions(runs) {
        let dir = out.join("companions").join(w.name());
        write(&dir, "case.toml", &companion_case(t, tpl, &w)?)?;
        written.push(dir);
    }
    Ok(written)
}

/// A resolution of the fluid mesh and time window.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Resolution {
    /// Fluid cells per wavelength ([`Generate::cells_per_wavelength`]).
    pub cells_per_wavelength: f64,
    /// Fluid cells per wave height ([`Generate::cells_per_height`]).
    pub cells_per_height: f64,
    /// The adaptive window's bound (s).
    pub max_dt: f64,
}

impl Resolution {
    /// `cpw50`: the folder name of a mesh-study level.
    pub fn label(&self) -> String {
        format!("cpw{}", self.cells_per_wavelength)
    }

    /// The resolution a template gives (its `[generate]` and the adaptive window's bound);
    /// an error if `coupling.time_window.max_dt` is missing.
    pub fn of(tpl: &Template) -> Result<Resolution, String> {
        let max_dt = tpl
            .case
            .get("coupling")
            .and_then(|c| c.get("time_window"))
            .and_then(|w| w.get("max_dt"))
            .and_then(Value::as_float)
            .ok_or("template: coupling.time_window.max_dt is missing (an adaptive window)")?;
        Ok(Resolution {
            cells_per_wavelength: tpl.generate.cells_per_wavelength,
            cells_per_height: tpl.generate.cells_per_height,
            max_dt,
        })
    }

    /// The template at this resolution; an error if its window is not adaptive or
    /// `max_dt` is not a finite number > 0 ([`Template::set_max_dt`]).
    pub fn apply(&self, tpl: &Template) -> Result<Template, String> {
        let mut t = tpl.clone();
        t.generate.cells_per_wavelength = self.cells_per_wavelength;
        t.generate.cells_per_height = self.cells_per_height;
        t.set_max_dt(self.max_dt)?;
        Ok(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn repo(p: &str) -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(p)
    }

    fn at<'a>(t: &'a Table, path: &str) -> &'a Value {
        let mut v = None;
        let mut cur = t;
        for k in path.split('.') {
            let x = cur.get(k).unwrap_or_else(|| panic!("{path}: no {k}"));
            v = Some(x);
            if let Value::Table(t) = x {
                cur = t;
            }
        }
        v.unwrap()
    }

    fn num(v: &Value) -> f64 {
        v.as_float().or(v.as_integer().map(|i| i as f64)).unwrap()
    }

    /// Case 1 with barriers comes out as the hand-written paper case (cases/case01-paper)
    /// in every physical quantity and size: the generator and that case agree.
    #[test]
    fn case_1_is_the_hand_written_paper_case() {
        let t = Table1::read(&repo("cases/huang2019/table1.toml")).unwrap();
        let tpl = Template::read(&repo("cases/huang2019/template.toml")).unwrap();
        let run = &t.runs(Some(&[1])).unwrap()[0];
        let (case, analysis) = run_case(&t, &tpl, run).unwrap();
        let made: Table = case.parse().unwrap();
        let hand: Table = std::fs::read_to_string(repo("cases/case01-paper/case.toml"))
            .unwrap()
            .parse()
            .unwrap();
        for k in [
            "fluid.tank.length",
            "fluid.tank.height",
            "fluid.tank.depth",
            "fluid.tank.band_half_height",
            "fluid.tank.cells_below",
            "fluid.tank.cells_above",
            "fluid.tank.ice.x0",
            "fluid.tank.ice.thickness",
            "fluid.tank.ice.density",
            "fluid.tank.ice.barrier_height",
            "waves.period",
            "waves.height",
            "waves.ramp_time",
            "waves.relaxation_time",
            "solid.length",
            "solid.thickness",
            "solid.density",
            "solid.youngs_modulus",
            "solid.poisson_ratio",
        ] {
            assert_eq!(num(at(&made, k)), num(at(&hand, k)), "{k}");
        }
        // dx: the dispersion relation's lambda (0.9992 m) over 100 against 0.01 m
        let dx = num(at(&made, "fluid.tank.dx"));
        assert!((dx - 0.01).abs() < 1e-5, "dx {dx}");
        let dy = num(at(&made, "fluid.tank.dy_surface"));
        assert!((dy - 0.0016667).abs() < 1e-7, "dy {dy}");
        assert_eq!(at(&made, "fluid.tank.ice.barriers"), &Value::Boolean(true));
        for k in ["solid.origin", "solid.cells", "waves.absorption_zone"] {
            let (a, b) = (
                at(&made, k).as_array().unwrap(),
                at(&hand, k).as_array().unwrap(),
            );
            for (x, y) in a.iter().zip(b) {
                assert!((num(x) - num(y)).abs() < 1e-9, "{k}: {a:?} against {b:?}");
            }
        }
        let gauges = |t: &Table| -> Vec<(String, f64)> {
            at(t, "probes.gauges")
                .as_array()
                .unwrap()
                .iter()
                .map(|g| (g["name"].as_str().unwrap().to_string(), num(&g["x"])))
                .collect()
        };
        for ((n1, x1), (n2, x2)) in gauges(&made).iter().zip(gauges(&hand)) {
            assert_eq!(n1, &n2);
            assert!((x1 - x2).abs() < 2e-3, "gauge {n1}: {x1} against {x2}");
        }
        let a: Table = analysis.parse().unwrap();
        assert_eq!(at(&a, "analysis.transient_periods").as_integer(), Some(2));
        // the companion: the same tank and waves without ice, on the tank's own step
        let c: Table = companion_case(&t, &tpl, &run.waves())
            .unwrap()
            .parse()
            .unwrap();
        assert!(at(&c, "fluid.tank").get("ice").is_none());
        assert!(c.get("solid").is_none() && c.get("coupling").is_none());
        // the run lasts until the analysis has its 8 periods after the ice's reflection has
        // reached the farthest front gauge (20.0 s for case 1), and its companion as long
        let end = num(at(&made, "coupling.end_time"));
        let w = wave_analysis::run::AnalysisSection::with_case(a.clone(), &made)
            .unwrap()
            .window(end)
            .unwrap();
        assert_eq!(w.periods, 8, "{}", w.reason);
        assert!(end - w.t1() < 0.25 * 0.8 + 0.1 + 1e-9, "{end} {}", w.t1());
        assert_eq!(end, 20.0);
        assert_eq!(num(at(&c, "fluid.tank.end_time")), end);
        assert_eq!(gauges(&c), gauges(&made));
    }

    #[test]
    fn the_whole_study_is_written() {
        let t = Table1::read(&repo("cases/huang2019/table1.toml")).unwrap();
        let tpl = Template::read(&repo("cases/huang2019/template.toml")).unwrap();
        let dir_tmp = tempfile::tempdir().expect("a temporary folder");
        let dir = dir_tmp.path().to_path_buf();
        let runs = t.runs(None).unwrap();
        let written = write_study(&dir, &t, &tpl, &runs).unwrap();
        assert_eq!(written.len(), 28 + 19);
        assert!(dir.join("case10-without-barriers/case.toml").is_file());
        assert!(
            dir.join("companions/waves-T0.7-H0.017-h0.3/case.toml")
                .is_file()
        );
    }
}
