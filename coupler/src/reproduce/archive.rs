//! The study's archive: what the report needs of every finished run, kept in the
//! repository (`docs/reproduction/runs/`, [`DEFAULT_DIR`]).
//!
//! A checkout's `results/` is not committed and does not outlive the checkout, while the
//! study takes many sessions. So every finished job is also written, reduced, to the
//! archive, under the same relative path as in `results/reproduce/`; a job that has
//! nothing in `results/` but a finished copy of the same case in the archive counts as done
//! ([`super::study::Plan::jobs`]), and the report analyses that copy.
//!
//! A coupled run keeps its `case/` folder, `coupling_summary.json`, the head of
//! `fluid.log` (its cell count) and its histories `gauges.csv`, `points.csv`,
//! `overwash.csv`, a companion its `case.toml`, `study.json`, the head of `fluid.log` and
//! `gauges.csv`. The histories keep their rows at least a period / [`SAMPLES_PER_PERIOD`]
//! apart (the rows themselves, not interpolated): the analysis resamples them by cubic
//! interpolation, which changes a first harmonic by less than 1e-5 from 20 samples a period
//! ([`wave_analysis::signal::interpolate`]). No checkpoint is kept: an archived run is
//! finished or not there.

use super::study::{Job, Kind, Plan, State};
use std::path::{Path, PathBuf};

/// Where `fsi reproduce` keeps the archive, relative to the repository's root.
pub const DEFAULT_DIR: &str = "docs/reproduction/runs";

/// Rows of an archived history per wave period (at least).
pub const SAMPLES_PER_PERIOD: f64 = 50.0;

/// The histories an archived run keeps (those it has).
const HISTORIES: &[&str] = &["gauges.csv", "points.csv", "overwash.csv"];

/// The head of `fluid.log` that is kept, bytes.
const LOG_HEAD: usize = 16 * 1024;

/// The rows of a CSV history at least `spacing` apart in its first column (time), with
/// its header, its first row and its last.
pub fn thin(text: &str, spacing: f64) -> String {
    let mut lines = text.lines();
    let mut out = String::with_capacity(text.len() / 4);
    if let Some(h) = lines.next() {
        out.push_str(h);
        out.push('\n');
    }
    let rows: Vec<&str> = lines.filter(|l| !l.trim().is_empty()).collect();
    let time = |l: &str| {
        l.split(',')
            .next()
            .and_then(|t| t.trim().parse::<f64>().ok())
    };
    let mut next = f64::NEG_INFINITY;
    for (i, l) in rows.iter().enumerate() {
        let keep = match time(l) {
            Some(t) if t >= next => {
                next = t + spacing * (1.0 - 1e-9);
                true
            }
            Some(_) => i + 1 == rows.len(),
            None => true,
        };
        if keep {
            out.push_str(l);
            out.push('\n');
        }
    }
    out
}

fn err(p: &Path) -> impl Fn(std::io::Error) -> String + '_ {
    move |e| format!("{}: {e}", p.display())
}

fn copy(from: &Path, to: &Path) -> Result<(), String> {
    std::fs::copy(from, to).map(|_| ()).map_err(err(from))
}

/// Copies the head of `fluid.log` and the thinned histories of `from` into `to`.
fn reduced_outputs(from: &Path, to: &Path, spacing: f64) -> Result<(), String> {
    let log = from.join("fluid.log");
    if let Ok(bytes) = std::fs::read(&log) {
        let mut head = &bytes[..bytes.len().min(LOG_HEAD)];
        if head.len() < bytes.len() {
            // whole lines only
            let end = head.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
            head = &head[..end];
        }
        let p = to.join("fluid.log");
        std::fs::write(&p, head).map_err(err(&p))?;
    }
    for name in HISTORIES {
        let p = from.join(name);
        let Ok(text) = std::fs::read_to_string(&p) else {
            continue;
        };
        let q = to.join(name);
        std::fs::write(&q, thin(&text, spacing)).map_err(err(&q))?;
    }
    Ok(())
}

/// The wave period of a job's case (`waves.period`), s.
fn period(j: &Job) -> Result<f64, String> {
    j.case
        .get("waves")
        .and_then(|w| w.get("period"))
        .and_then(toml::Value::as_float)
        .filter(|t| t.is_finite() && *t > 0.0)
        .ok_or_else(|| format!("{}: the case has no waves.period", j.label()))
}

/// Writes the reduced copy of a job that is done in `results/` to the archive, unless the
/// archive has it already (the same run folder, finished with the same case). Returns the
/// archived folder when it wrote one. A job not done is left alone.
pub fn store(plan: &Plan, j: &Job, archive: &Path) -> Result<Option<PathBuf>, String> {
    let State::Done(src) = j.state() else {
        return Ok(None);
    };
    let Some(dest_job) = plan.archived(archive, &j.dir) else {
        // already the archive's
        return Ok(None);
    };
    let mut held = j.clone();
    held.dir = dest_job.clone();
    let spacing = period(j)? / SAMPLES_PER_PERIOD;
    let dest = match &j.kind {
        Kind::Coupled(_) => {
            let id = src.file_name().ok_or("a run folder without a name")?;
            if held.state() == State::Done(dest_job.join(id)) {
                return Ok(None);
            }
            // one run per job: an older (stale) run goes
            let _ = std::fs::remove_dir_all(&dest_job);
            let dest = dest_job.join(id);
            let case = src.join("case");
            crate::supervisor::copy_dir(&case, &dest.join("case")).map_err(err(&case))?;
            copy(
                &src.join("coupling_summary.json"),
                &dest.join("coupling_summary.json"),
            )?;
            reduced_outputs(&src, &dest, spacing)?;
            dest
        }
        Kind::Companion(_) => {
            if matches!(held.state(), State::Done(_)) {
                return Ok(None);
            }
            let _ = std::fs::remove_dir_all(&dest_job);
            std::fs::create_dir_all(&dest_job).map_err(err(&dest_job))?;
            copy(&src.join("case.toml"), &dest_job.join("case.toml"))?;
            reduced_outputs(&src, &dest_job, spacing)?;
            dest_job.clone()
        }
    };
    // the wall time and the finished flag (with a companion's case): last, so that a copy
    // cut short is not taken for a finished run
    copy(&j.dir.join("study.json"), &dest_job.join("study.json"))?;
    Ok(Some(dest))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reproduce::generate::Template;
    use crate::reproduce::study::Record;
    use crate::reproduce::table::Table1;
    use wave_analysis::signal::{PER_PERIOD, Spectrum, Window, resample};

    #[test]
    fn thinning_keeps_rows_a_spacing_apart_with_the_first_and_the_last() {
        let text = "time,a\n0,0\n0.4,1\n1.0,2\n1.2,3\n2.05,4\n2.1,5\n";
        assert_eq!(thin(text, 1.0), "time,a\n0,0\n1.0,2\n2.05,4\n2.1,5\n");
    }

    /// A wave record of ~1 ms steps thinned to 50 rows a period keeps its first harmonic
    /// within 1e-5 as the analysis reads it (cubic resampling, FFT over whole periods;
    /// 4.3e-6 here, the cubic's error at 16 ms spacing).
    #[test]
    fn a_thinned_history_keeps_its_first_harmonic() {
        let (period, amp) = (0.8, 0.0125);
        let mut text = String::from("time,front\n");
        let mut t = 0.0;
        let mut k = 0;
        while t <= 6.0 {
            // uneven steps, as adaptive windows make
            let eta = amp * (std::f64::consts::TAU * t / period + 0.3).cos()
                + 0.1 * amp * (2.0 * std::f64::consts::TAU * t / period).sin();
            text.push_str(&format!("{t:.9e},{eta:.9e}\n"));
            t += if k % 3 == 0 { 0.0013 } else { 0.0009 };
            k += 1;
        }
        let first = |text: &str| {
            let rows: Vec<Vec<f64>> = text
                .lines()
                .skip(1)
                .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
                .collect();
            let (time, eta): (Vec<f64>, Vec<f64>) = rows.iter().map(|r| (r[0], r[1])).unzip();
            let w = Window::whole_periods(2.0, 2.0 + 4.0 * period, period, String::new()).unwrap();
            let s = resample(&time, &eta, &w, PER_PERIOD).unwrap();
            Spectrum::of(&s, 4.0 * period).amplitudes()[4]
        };
        let thinned = thin(&text, period / SAMPLES_PER_PERIOD);
        assert!(thinned.lines().count() < text.lines().count() / 10);
        let (a, b) = (first(&text), first(&thinned));
        assert!((a - amp).abs() < 1e-6 * amp, "{a}");
        assert!((a - b).abs() < 1e-5 * amp, "{a} {b}");
    }

    fn repo(p: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(p)
    }

    /// A finished coupled run and its companion, archived, are done for a study whose
    /// results folder is empty, with the archive's folders; with another case they are not.
    #[test]
    fn an_archived_run_is_done_in_a_fresh_checkout() {
        let tmp_tmp = tempfile::tempdir().expect("a temporary folder");
        let tmp = tmp_tmp.path().to_path_buf();
        let (root, archive) = (tmp.join("results"), tmp.join("archive"));
        let plan = || {
            let t = Table1::read(&repo("cases/huang2019/table1.toml")).unwrap();
            let tpl = Template::read(&repo("cases/huang2019/template.toml")).unwrap();
            Plan::new(&root, t, &tpl, Some(&[19]))
                .unwrap()
                .with_archive(&archive)
        };
        let p = plan();
        let jobs = p.jobs().unwrap();
        let pick = |coupled: bool| {
            jobs.iter()
                .find(|j| p.is_study(&j.level) && matches!(j.kind, Kind::Coupled(_)) == coupled)
                .unwrap()
                .clone()
        };
        let (run, companion) = (pick(true), pick(false));
        // a finished coupled run (with a checkpoint and a long log) and companion
        let dir = run.dir.join("20261224-000000-1-0");
        for d in [dir.join("case"), dir.join("checkpoints").join("0000000001")] {
            std::fs::create_dir_all(d).unwrap();
        }
        std::fs::write(
            dir.join("case/case.toml"),
            toml::to_string(&run.case).unwrap(),
        )
        .unwrap();
        std::fs::write(dir.join("case/analysis.toml"), "[analysis]\n").unwrap();
        std::fs::write(dir.join("coupling_summary.json"), "{}").unwrap();
        std::fs::write(dir.join("fluid.log"), "cells=102650\n".repeat(5000)).unwrap();
        let history: String = std::iter::once("time,front\n".to_string())
            .chain((0..20_000).map(|k| format!("{},0\n", k as f64 * 1e-3)))
            .collect();
        std::fs::write(dir.join("gauges.csv"), &history).unwrap();
        std::fs::create_dir_all(&companion.dir).unwrap();
        std::fs::write(
            companion.dir.join("case.toml"),
            toml::to_string(&companion.case).unwrap(),
        )
        .unwrap();
        std::fs::write(companion.dir.join("gauges.csv"), &history).unwrap();
        for (j, case) in [(&run, None), (&companion, Some(companion.case.clone()))] {
            let rec = Record {
                wall_s: 100.0,
                finished: true,
                case,
            };
            rec.write(&j.dir).unwrap();
            assert!(matches!(j.state(), State::Done(_)), "{}", j.label());
            let to = store(&p, j, &archive).unwrap().expect("archived");
            assert!(to.starts_with(&archive), "{}", to.display());
            // a second store finds it there
            assert_eq!(store(&p, j, &archive).unwrap(), None);
        }
        let held = archive.join(dir.strip_prefix(&root).unwrap());
        assert!(!held.join("checkpoints").exists());
        let g = std::fs::read_to_string(held.join("gauges.csv")).unwrap();
        // 20 s at 50 rows a period of case 19
        assert!(g.lines().count() < 2_000, "{}", g.lines().count());
        assert!(std::fs::metadata(held.join("fluid.log")).unwrap().len() <= LOG_HEAD as u64);
        // a fresh checkout: nothing under results/
        std::fs::remove_dir_all(&root).unwrap();
        let p = plan();
        let jobs = p.jobs().unwrap();
        let find = |name: &str| jobs.iter().find(|j| j.label() == name).unwrap();
        assert_eq!(find(&run.label()).state(), State::Done(held.clone()));
        let c = find(&companion.label());
        assert!(matches!(c.state(), State::Done(_)) && c.dir.starts_with(&archive));
        let Kind::Coupled(r) = &run.kind else {
            unreachable!()
        };
        assert!(
            p.companion_dir(&run.level, &r.waves())
                .unwrap()
                .starts_with(&archive)
        );
        assert_eq!(Record::read(&find(&run.label()).dir).wall_s, 100.0);
        // with another case (the template changed) the archived run is stale, so the job
        // stays in results/ and runs again
        let mut changed = find(&run.label()).clone();
        changed.case["coupling"]["end_time"] = toml::Value::Float(21.0);
        assert_eq!(changed.state(), State::Stale(held));
    }
}
