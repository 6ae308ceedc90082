//! `fsi bench coupled`: the wall time of a coupled case in developed waves (issue 19).
//!
//! 1. **Spin-up** (`<root>/runs/spinup/`): the case with adaptive time windows runs (or
//!    resumes) to `spinup_end`, writing checkpoints; once it is there it is kept and
//!    reused by later benchmarks (`--any-build` takes its states after a rebuild).
//! 2. **Timed span**: copies of the spin-up's run folder resume to `spinup_end + span`,
//!    once with the benchmarked settings (`fast`: adaptive windows, `max_dt`) and once with
//!    the case's own settings (`reference`, e.g. the paper's fixed 0.5 ms), each timed by
//!    the coupler's own clock over the span alone (`coupling_summary.json`).
//! 3. **Accuracy**: the first-harmonic amplitudes over the whole wave periods of the span,
//!    at every gauge and at every solid probe (vertical displacement), and the incident,
//!    reflected and transmitted waves by separation, of both runs: the benchmarked settings
//!    must be within 1 % of the reference.
//!
//! Only the `[coupling]` section differs between the three cases, so the checkpoint of the
//! spin-up fits both (a resume may change the coupling numerics). The spans take the
//! spin-up's own case with the case's `[coupling]` (`spun_case`): a spin-up kept from an
//! older version of the case goes on with its physics and gauges, with a warning.

use crate::supervisor::{self, RunOptions};
use ipc_schema::checkpoint::Manifest;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use wave_analysis::signal::{Table, Window, analyse};

type BoxError = Box<dyn std::error::Error>;

/// What `fsi bench coupled` runs.
#[derive(Debug, Clone)]
pub struct Options {
    /// The case folder (its `[coupling]` is the reference's settings).
    pub case: PathBuf,
    /// End of the spin-up, s: after the waves have passed the ice.
    pub spinup_end: f64,
    /// The timed span, s (≥ 2 whole wave periods).
    pub span: f64,
    /// Largest adaptive window of the benchmarked settings, s.
    pub max_dt: f64,
    /// Run the reference span as well (the accuracy comparison needs it).
    pub reference: bool,
    /// Take the reference span of an earlier benchmark when it is there, finished, from the
    /// same spin-up and with the same case (its timing is that run's).
    pub reuse_reference: bool,
    /// `results/bench/coupled.runs`.
    pub root: PathBuf,
    /// Folder of the executables (the folder of `fsi`): the coupler and the participants
    /// that the case names by bare names.
    pub exe_dir: PathBuf,
}

/// Copies every file of case folder `from` but its `case.toml` into `dest` (created).
fn copy_case_files(from: &Path, dest: &Path) -> Result<(), BoxError> {
    std::fs::create_dir_all(dest)?;
    for e in std::fs::read_dir(from)? {
        let e = e?;
        if e.file_type()?.is_file() && e.file_name() != "case.toml" {
            std::fs::copy(e.path(), dest.join(e.file_name()))?;
        }
    }
    Ok(())
}

/// Copies the case folder to `dest` with its `[coupling]` edited by `edit`.
fn variant(case: &Path, dest: &Path, edit: &dyn Fn(&mut toml::Table)) -> Result<(), BoxError> {
    copy_case_files(case, dest)?;
    let text = std::fs::read_to_string(case.join("case.toml"))?;
    let mut t: toml::Table = text.parse()?;
    let coupling = t
        .get_mut("coupling")
        .and_then(|c| c.as_table_mut())
        .ok_or("the case has no [coupling]")?;
    edit(coupling);
    let header = format!(
        "# written by `fsi bench coupled` from {} (only [coupling] edited)\n",
        case.display()
    );
    std::fs::write(dest.join("case.toml"), header + &toml::to_string(&t)?)?;
    Ok(())
}

fn adaptive(c: &mut toml::Table, end: f64, max_dt: f64) {
    let mut w = toml::Table::new();
    w.insert("type".into(), "adaptive".into());
    w.insert("max_dt".into(), max_dt.into());
    c.insert("time_window".into(), toml::Value::Table(w));
    c.insert("end_time".into(), end.into());
    c.insert("checkpoint_interval".into(), 0.5.into());
}

/// The newest run folder under `dir`.
fn newest(dir: &Path) -> Option<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .ok()?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_dir())
        .collect();
    v.sort();
    v.pop()
}

/// Copies a run folder (without its VTK files).
fn copy_run(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)? {
        let e = e?;
        let target = to.join(e.file_name());
        let name = e.file_name().to_string_lossy().to_string();
        if e.file_type()?.is_dir() {
            copy_run(&e.path(), &target)?;
        } else if !name.ends_with(".vtu") {
            std::fs::copy(e.path(), target)?;
        }
    }
    Ok(())
}

/// Runs `case` under supervision (`resume`: in that folder).
fn supervise(o: &Options, case: &Path, resume: Option<PathBuf>) -> Result<PathBuf, BoxError> {
    Ok(supervisor::run(&RunOptions {
        case_dir: case.to_path_buf(),
        results: o.root.join("runs"),
        exe_dir: o.exe_dir.clone(),
        any_build: resume.is_some(),
        resume,
    })?)
}

/// The spin-up's run folder at `spinup_end`, run or resumed as needed.
fn spinup(o: &Options) -> Result<(PathBuf, Manifest), BoxError> {
    let case = o.root.join("cases").join("spinup");
    let (end, max_dt) = (o.spinup_end, o.max_dt);
    variant(&o.case, &case, &|c| adaptive(c, end, max_dt))?;
    let existing = newest(&o.root.join("runs").join("spinup"));
    let ready = |dir: &Path| {
        Manifest::read(&dir.join("checkpoints"))
            .ok()
            .filter(|m| m.time >= end - 1e-9)
    };
    let dir = match existing {
        Some(d) if ready(&d).is_some() => d,
        Some(d) if Manifest::read(&d.join("checkpoints")).is_ok() => {
            tracing::info!("resuming the spin-up in {}", d.display());
            supervise(o, &case, Some(d))?
        }
        _ => {
            tracing::info!("spin-up of {} to {end} s", o.case.display());
            supervise(o, &case, None)?
        }
    };
    let m = ready(&dir)
        .ok_or_else(|| format!("the spin-up in {} did not reach {end} s", dir.display()))?;
    Ok((dir, m))
}

/// The case the timed spans start from: the spin-up's own (the physics and gauges its
/// checkpoint belongs to) with the `[coupling]` of `o.case` (the reference's settings), in
/// `<root>/cases/base`. A spin-up kept from an older version of the case is warned about: its
/// checkpoint cannot go on with other physics, so the spans keep the spin-up's.
fn spun_case(o: &Options, spin: &Path) -> Result<PathBuf, BoxError> {
    let from = spin.join("case");
    let spun = std::fs::read_to_string(from.join("case.toml"))?;
    let now = std::fs::read_to_string(o.case.join("case.toml"))?;
    let mut t: toml::Table = spun.parse()?;
    let coupling = now
        .parse::<toml::Table>()?
        .get("coupling")
        .cloned()
        .ok_or("the case has no [coupling]")?;
    t.insert("coupling".into(), coupling);
    let text = toml::to_string(&t)?;
    use ipc_schema::checkpoint::case_fingerprint;
    if case_fingerprint(&text) != case_fingerprint(&now) {
        tracing::warn!(
            spinup = %spin.display(),
            case = %o.case.display(),
            "the kept spin-up ran an older version of the case (other sections than \
             [coupling] differ): the timed spans go on with the spin-up's physics and gauges; \
             delete the spin-up's folder to benchmark the case as it is now"
        );
    }
    let dest = o.root.join("cases").join("base");
    copy_case_files(&from, &dest)?;
    let header = format!(
        "# written by `fsi bench coupled`: the spin-up's case ({}) with the [coupling] of {}\n",
        from.display(),
        o.case.display()
    );
    std::fs::write(dest.join("case.toml"), header + &text)?;
    Ok(dest)
}

/// The span's figures of one timed run.
struct Timed {
    dir: PathBuf,
    json: Value,
}

/// Whether `dir` holds a finished span: its summary written and its last window ending at
/// `end` (the `time` column of `coupling_steps.csv` is a window's end).
fn finished(dir: &Path, end: f64) -> bool {
    let Ok(text) = std::fs::read_to_string(dir.join("coupling_steps.csv")) else {
        return false;
    };
    let mut lines = text.lines();
    let time = lines
        .next()
        .and_then(|h| h.split(',').position(|c| c == "time"));
    let last_end = time.and_then(|i| lines.last()?.split(',').nth(i)?.parse::<f64>().ok());
    dir.join("coupling_summary.json").is_file()
        && last_end.is_some_and(|t| (t - end).abs() < 1e-9 * end.max(1.0))
}

fn timed(
    o: &Options,
    name: &str,
    spin: &(PathBuf, Manifest),
    base: &Path,
    edit: &dyn Fn(&mut toml::Table),
    reuse: bool,
) -> Result<Timed, BoxError> {
    let case = o.root.join("cases").join(name);
    let before = std::fs::read_to_string(case.join("case.toml")).ok();
    variant(base, &case, edit)?;
    let same_case = before == std::fs::read_to_string(case.join("case.toml")).ok();
    let id = spin.0.file_name().ok_or("run folder")?;
    let dir = o.root.join("runs").join(name).join(id);
    let t1 = o.spinup_end + o.span;
    let wall_outer = if reuse && same_case && finished(&dir, t1) {
        tracing::info!("taking the finished {name} span in {}", dir.display());
        f64::NAN
    } else {
        let _ = std::fs::remove_dir_all(&dir);
        copy_run(&spin.0, &dir)?;
        let started = std::time::Instant::now();
        supervise(o, &case, Some(dir.clone()))?;
        started.elapsed().as_secs_f64()
    };
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("coupling_summary.json"))?)?;
    let t0 = spin.1.time;
    let (mut windows, mut its, mut max_it, mut not_conv, mut max_res) =
        (0u64, 0.0, 0.0f64, 0u64, 0.0f64);
    let text = std::fs::read_to_string(dir.join("coupling_steps.csv"))?;
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| {
        head.iter()
            .position(|h| *h == name)
            .ok_or_else(|| format!("coupling_steps.csv has no column {name}"))
    };
    let (c_step, c_it, c_conv, c_res) = (
        col("step")?,
        col("iterations")?,
        col("converged")?,
        col("relative_residual")?,
    );
    for line in lines {
        let f: Vec<f64> = line
            .split(',')
            .map(|v| v.parse().unwrap_or(f64::NAN))
            .collect();
        if f.len() == head.len() && f[c_step] as u64 >= spin.1.step {
            windows += 1;
            its += f[c_it];
            max_it = max_it.max(f[c_it]);
            if f[c_conv] < 0.5 {
                not_conv += 1;
            }
            max_res = max_res.max(f[c_res]);
        }
    }
    let wall = &summary["wall"];
    let part = |k: &str| wall[k].as_f64().unwrap_or(0.0);
    let total = ["fluid", "solid", "numerics", "transport", "other"]
        .iter()
        .map(|k| part(k))
        .sum::<f64>();
    let simulated = t1 - t0;
    let per_s = total / simulated;
    Ok(Timed {
        dir: dir.clone(),
        json: json!({
            "run_dir": dir.display().to_string(),
            "simulated_s": simulated,
            "wall_s": total,
            "wall_s_with_start_up": wall_outer,
            "wall_s_per_simulated_s": per_s,
            "projected_wall_h_20s": per_s * 20.0 / 3600.0,
            "windows": windows,
            "mean_window_dt_s": simulated / windows.max(1) as f64,
            "mean_coupling_iterations": its / windows.max(1) as f64,
            "max_coupling_iterations": max_it,
            "non_converged_windows": not_conv,
            "max_relative_residual": max_res,
            "fluid_share": part("fluid") / total,
            "solid_share": part("solid") / total,
            "coupler_share": 1.0 - (part("fluid") + part("solid")) / total,
        }),
    })
}

/// First-harmonic amplitudes over the whole periods of [t0, t1]: every gauge (m), every
/// solid probe's vertical displacement (m), and incident, reflected (separation over the
/// gauges before the ice) and transmitted (the last gauge) waves.
fn amplitudes(
    dir: &Path,
    case: &toml::Table,
    t0: f64,
    t1: f64,
) -> Result<Vec<(String, f64)>, BoxError> {
    let num =
        |v: Option<&toml::Value>| v.and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)));
    let period = num(case.get("waves").and_then(|w| w.get("period"))).ok_or("waves.period")?;
    let depth = num(case
        .get("fluid")
        .and_then(|f| f.get("tank"))
        .and_then(|t| t.get("depth")))
    .ok_or("fluid.tank.depth")?;
    let ice_x = num(case
        .get("fluid")
        .and_then(|f| f.get("tank"))
        .and_then(|t| t.get("ice"))
        .and_then(|i| i.get("x0")))
    .ok_or("fluid.tank.ice.x0")?;
    let window = Window::whole_periods(t0, t1, period, "the timed span".into())?;
    let mut out = Vec::new();
    let gauges = Table::read(&dir.join("gauges.csv"))?;
    let time = &gauges.time;
    let mut upstream = (Vec::new(), Vec::new());
    let mut last = None;
    let list = case
        .get("probes")
        .and_then(|p| p.get("gauges"))
        .and_then(|g| g.as_array())
        .cloned()
        .unwrap_or_default();
    for g in &list {
        let name = g
            .get("name")
            .and_then(|n| n.as_str())
            .ok_or("probes.gauges[].name")?;
        let x = num(g.get("x")).ok_or("probes.gauges[].x")?;
        let a = analyse(time, gauges.column(name)?, &window)?;
        out.push((format!("gauge_{name}"), a.first_harmonic.norm()));
        if x < ice_x {
            upstream.0.push(x);
            upstream.1.push(a.first_harmonic);
        } else {
            last = Some(a.first_harmonic.norm());
        }
    }
    let omega = 2.0 * std::f64::consts::PI / period;
    let k = wave_analysis::dispersion::open_water_wavenumber(omega, depth, 9.81);
    if upstream.0.len() >= 2 {
        let s = wave_analysis::separation::separate(&upstream.0, &upstream.1, k)?;
        out.push(("incident".into(), s.incident.norm()));
        out.push(("reflected".into(), s.reflected.norm()));
        if let Some(t) = last {
            out.push(("transmitted".into(), t));
        }
    }
    let points = Table::read(&dir.join("points.csv"))?;
    let pt = &points.time;
    for name in points.names.iter().filter(|n| n.ends_with("_uy")) {
        let a = analyse(pt, points.column(name)?, &window)?;
        out.push((
            format!("probe_{}", name.trim_end_matches("_uy")),
            a.first_harmonic.norm(),
        ));
    }
    Ok(out)
}

/// Runs the benchmark; the JSON of `results/bench/coupled.json`.
pub fn run(o: &Options) -> Result<Value, BoxError> {
    let spin = spinup(o)?;
    let base = spun_case(o, &spin.0)?;
    let case_text = std::fs::read_to_string(base.join("case.toml"))?;
    let case: toml::Table = case_text.parse()?;
    let cells = std::fs::read_to_string(spin.0.join("fluid.log"))
        .ok()
        .and_then(|l| {
            l.split("cells=")
                .nth(1)
                .and_then(|r| r.split_whitespace().next()?.parse::<u64>().ok())
        });
    let (end, max_dt) = (o.spinup_end + o.span, o.max_dt);
    let fast = timed(
        o,
        "fast",
        &spin,
        &base,
        &|c| adaptive(c, end, max_dt),
        false,
    )?;
    let mut out = json!({
        "case": o.case.display().to_string(),
        "cells": cells,
        "spinup_end_s": spin.1.time,
        "settings": format!(
            "adaptive windows, max_dt = {max_dt} s, the Courant limits (fluid.tank) and the \
             acceleration and predictor (coupling) of the case"
        ),
        "max_dt_s": max_dt,
    });
    if let (Value::Object(m), Value::Object(f)) = (&mut out, &fast.json) {
        m.extend(f.clone());
    }
    if o.reference {
        let reference = timed(
            o,
            "reference",
            &spin,
            &base,
            &|c| {
                c.insert("end_time".into(), end.into());
                c.insert("checkpoint_interval".into(), 0.5.into());
            },
            o.reuse_reference,
        )?;
        let (t0, t1) = (spin.1.time, end);
        let a = amplitudes(&fast.dir, &case, t0, t1)?;
        let b = amplitudes(&reference.dir, &case, t0, t1)?;
        let mut worst: f64 = 0.0;
        let mut rows = serde_json::Map::new();
        for ((name, x), (_, y)) in a.iter().zip(&b) {
            let rel = (x - y).abs() / y.abs().max(1e-300);
            worst = worst.max(rel);
            rows.insert(
                name.clone(),
                json!({"value": x, "reference": y, "relative_difference": rel}),
            );
        }
        if let Value::Object(m) = &mut out {
            m.insert("reference".into(), reference.json);
            m.insert("first_harmonics".into(), Value::Object(rows));
            m.insert("max_relative_difference".into(), worst.into());
            m.insert("within_1_percent".into(), (worst <= 0.01).into());
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A span is finished when its summary is written and its last window ends at the end
    /// time (the `time` column holds the window's end, not its start).
    #[test]
    fn a_span_is_finished_when_its_last_window_ends_at_the_end() {
        let dir_tmp = tempfile::tempdir().expect("a temporary folder");
        let dir = dir_tmp.path().to_path_buf();
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("coupling_steps.csv"),
            "step,time,dt,iterations\n0,10.5,0.5,3\n1,11,0.5,3\n2,12,1,4\n",
        )
        .unwrap();
        assert!(!finished(&dir, 12.0), "no summary yet");
        std::fs::write(dir.join("coupling_summary.json"), "{}").unwrap();
        assert!(finished(&dir, 12.0));
        assert!(!finished(&dir, 13.0));
    }

    /// The spans' case is the spin-up's physics with the case's [coupling], its other files
    /// copied along.
    #[test]
    fn the_spans_take_the_spin_ups_physics_and_the_cases_coupling() {
        let root_tmp = tempfile::tempdir().expect("a temporary folder");
        let root = root_tmp.path().to_path_buf();
        let (case, spin) = (root.join("case"), root.join("spin"));
        std::fs::create_dir_all(&case).unwrap();
        std::fs::create_dir_all(spin.join("case")).unwrap();
        std::fs::write(
            case.join("case.toml"),
            "[coupling]\ndt = 0.0005\n[fluid.tank]\nlength = 12.0\ndx = 0.01\n",
        )
        .unwrap();
        std::fs::write(
            spin.join("case").join("case.toml"),
            "[coupling]\ndt = 0.002\nend_time = 10.0\n[fluid.tank]\nlength = 12.0\ndx = 0.02\n",
        )
        .unwrap();
        std::fs::write(spin.join("case").join("analysis.toml"), "x = 1\n").unwrap();
        let o = Options {
            case: case.clone(),
            spinup_end: 10.0,
            span: 2.0,
            max_dt: 1e-3,
            reference: false,
            reuse_reference: false,
            root: root.join("runs"),
            exe_dir: root.clone(),
        };
        let base = spun_case(&o, &spin).unwrap();
        let t: toml::Table = std::fs::read_to_string(base.join("case.toml"))
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(t["fluid"]["tank"]["dx"].as_float(), Some(0.02));
        assert_eq!(t["coupling"]["dt"].as_float(), Some(0.0005));
        assert!(t["coupling"].get("end_time").is_none());
        assert!(base.join("analysis.toml").is_file());
    }
}
