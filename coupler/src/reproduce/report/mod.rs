//! The study's analysis and report: every finished coupled run analysed with its companion
//! run's incident wave (`wave_analysis::run`), the acceptance entries of issue 18 in
//! `ROOT/summary.json`, and `ROOT/report.md` with its figures (PNG, each with its data as
//! CSV beside it) in `ROOT/figures/`.
//!
//! Case names of the entries: `case01` ... `case09` (with edge barriers), `case10` ...
//! `case18` (without, the overwash cases), `case19` (with), `case01-no-barriers` ...
//! `case09-no-barriers`; a mesh-study level adds its name (`case01@cpw25`).

mod entries;
mod figures;

pub use entries::entries;

use super::study::{Job, Kind, Plan, Record, State};
use super::table::{Barriers, Run};
use figures::{amplitude_runs, figures, mesh_rows, wave_rows};
use ipc_schema::report::Entry;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use wave_analysis::run::{AnalysisSection, IncidentSource, RunResult};

/// One analysed coupled run.
#[derive(Debug, Clone)]
pub struct Analysed {
    /// Name of the job's level (`cpw100`).
    pub level: String,
    /// The Table 1 run.
    pub run: Run,
    /// Its run folder.
    pub dir: PathBuf,
    /// The wave analysis of the run (`wave_analysis::run`): reflection and transmission,
    /// gauges, the amplitudes at A–E.
    pub result: RunResult,
    /// E_incident came from the companion run (else from the target wave: its companion
    /// has not run).
    pub companion: bool,
    /// Wall time, s: what `fsi reproduce` spent on the job over all its starts (`study.json`),
    /// else the coupling loop's own wall time from `coupling_summary.json` (NaN if neither).
    pub wall_s: f64,
    /// Fluid cells, from the `cells=` of the run's `fluid.log` (`None` if not found).
    pub cells: Option<u64>,
    /// Time windows of the run (`coupling_summary.json`; 0 if missing).
    pub windows: u64,
    /// Mean time-window size, s (simulated time over windows; NaN if missing).
    pub mean_dt: f64,
    /// Coupling iterations per window, mean over the run (NaN if missing).
    pub mean_iterations: f64,
}

/// The name of a run in the entries: `case01`, `case01-no-barriers` (Table 1's naming).
pub fn case_name(run: &Run) -> String {
    match (run.barriers, run.group.barriers.contains(&Barriers::With)) {
        (Barriers::Without, true) => format!("case{:02}-no-barriers", run.row.case),
        _ => format!("case{:02}", run.row.case),
    }
}

/// The entry name of a run at a level: [`case_name`], with `@cpw25` at a mesh-study level.
pub fn entry_case(plan: &Plan, level: &str, run: &Run) -> String {
    if plan.is_study(level) {
        case_name(run)
    } else {
        format!("{}@{level}", case_name(run))
    }
}

fn fluid_cells(run_dir: &Path) -> Option<u64> {
    let log = std::fs::read_to_string(run_dir.join("fluid.log")).ok()?;
    let at = log.find("cells=")? + "cells=".len();
    log[at..]
        .split(|c: char| !c.is_ascii_digit())
        .next()?
        .parse()
        .ok()
}

/// Analyses every finished coupled run of `jobs`; the errors name the run.
pub fn analyse(plan: &Plan, jobs: &[Job]) -> (Vec<Analysed>, Vec<String>) {
    let (mut out, mut errors) = (Vec::new(), Vec::new());
    for j in jobs {
        let (Kind::Coupled(run), State::Done(dir)) = (&j.kind, j.state()) else {
            continue;
        };
        let companion = j
            .companion_dir(plan)
            .filter(|d| Record::read(d).finished && d.join("gauges.csv").is_file());
        let result = (|| -> Result<RunResult, String> {
            let mut cfg = AnalysisSection::read(&j.case_dir.join("analysis.toml"))
                .map_err(|e| e.to_string())?;
            cfg.incident = Some(IncidentSource::Target);
            if let Some(c) = &companion {
                cfg.incident = Some(IncidentSource::Run);
                cfg.incident_run = Some(std::path::absolute(c).unwrap_or(c.clone()));
            }
            let out = plan.root.join("analysis").join(&j.level).join(&j.name);
            wave_analysis::run::analyse_with(&dir, cfg, &out, None).map_err(|e| e.to_string())
        })();
        let summary: serde_json::Value = std::fs::read_to_string(dir.join("coupling_summary.json"))
            .ok()
            .and_then(|s| serde_json::from_str(&s).ok())
            .unwrap_or_default();
        let num = |k: &str| summary.get(k).and_then(serde_json::Value::as_f64);
        let rec = Record::read(&j.dir);
        let wall_s = if rec.wall_s > 0.0 {
            rec.wall_s
        } else {
            // a run that `fsi reproduce` did not start: the coupling loop's own wall time
            summary
                .get("wall")
                .and_then(|w| w.as_object())
                .map(|w| w.values().filter_map(|v| v.as_f64()).sum())
                .unwrap_or(f64::NAN)
        };
        match result {
            Ok(result) => out.push(Analysed {
                level: j.level.clone(),
                run: (**run).clone(),
                dir: dir.clone(),
                result,
                companion: companion.is_some(),
                wall_s,
                cells: fluid_cells(&dir),
                windows: num("windows").unwrap_or(0.0) as u64,
                mean_dt: num("mean_window_dt").unwrap_or(f64::NAN),
                mean_iterations: num("mean_iterations").unwrap_or(f64::NAN),
            }),
            Err(e) => errors.push(format!("{}: analysis failed: {e}", j.label())),
        }
    }
    (out, errors)
}

const POINTS: [&str; 5] = ["A", "B", "C", "D", "E"];

fn amplitude(a: &Analysed, name: &str) -> Option<(f64, Option<f64>)> {
    a.result
        .points
        .iter()
        .find(|p| p.name == name)
        .map(|p| (p.amplitude, p.theory))
}

/// Whether the run's waves wash over the ice: the cases without barriers.
fn overwashed(r: &Run) -> bool {
    r.barriers == Barriers::Without
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("–".into(), |v| format!("{v:.digits$}"))
}

fn hours(s: f64) -> String {
    if !s.is_finite() {
        "–".into()
    } else if s >= 3600.0 {
        format!("{:.2} h", s / 3600.0)
    } else {
        format!("{:.1} min", s / 60.0)
    }
}

/// Why eq. 23 and the separation differ for one run, in one sentence.
fn why_they_differ(a: &Analysed) -> Option<String> {
    let r = &a.result;
    let (r23, rs, ai) = (r.r?, r.r_separated?, r.incident_amplitude_separated?);
    let front = r.gauges.iter().find(|g| g.name == "front")?;
    let ratio = front.amplitude / ai;
    let place = if ratio < 1.0 {
        "nearer a node than an antinode"
    } else {
        "nearer an antinode than a node"
    };
    Some(format!(
        "the front gauge's first harmonic is {ratio:.2} times the separated incident wave: it stands {place} of the partly standing wave, so eq. 23 reads {r23:.3} where the reflected wave carries {rs:.3} of the incident energy"
    ))
}

/// The host's processor and cores, for the report.
fn machine() -> String {
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown processor".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("{model}, {cores} cores")
}

/// `git describe --always --dirty` of the working directory.
pub fn commit() -> String {
    std::process::Command::new("git")
        .args(["describe", "--always", "--dirty"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}

/// Writes `summary.json` and `report.md` (with `figures/`) under the plan's root; compares
/// with the published study `published` (its `summary.json`) where given. Returns the
/// entries.
pub fn write(
    plan: &Plan,
    jobs: &[Job],
    analysed: &[Analysed],
    errors: &[String],
    published: Option<&Path>,
) -> Result<Vec<Entry>, String> {
    let root = &plan.root;
    let entries = entries(plan, analysed);
    let summary = root.join("summary.json");
    ipc_schema::report::write_json(&summary, &entries)
        .map_err(|e| format!("{}: {e}", summary.display()))?;
    // the figures of this report only (a figure whose runs are gone is not left behind)
    let _ = std::fs::remove_dir_all(root.join("figures"));
    let figs = figures(plan, analysed, &root.join("figures"));
    let mut md = String::new();
    let states: Vec<State> = jobs.iter().map(Job::state).collect();
    let done = states
        .iter()
        .filter(|s| matches!(s, State::Done(_)))
        .count();
    let total_wall: f64 = jobs
        .iter()
        .map(|j| Record::read(&j.dir).wall_s)
        .sum::<f64>();
    let _ = writeln!(
        md,
        "# Huang et al. (2019), reproduced\n\n\
         Generated by `fsi reproduce` at commit `{}` on {}. {done} of {} runs finished \
         ({} analysed); wall time spent by `fsi reproduce` so far: {}. The study's resolution: \
         {} cells per wavelength, {} cells per wave height, windows up to {} s (adaptive). \
         Tank: the paper's, {} m x {} m, the ice sheet {} m long at x = {} m; generation zone \
         one wavelength, absorption zone 3 m.\n",
        commit(),
        machine(),
        jobs.len(),
        analysed.len(),
        hours(total_wall),
        plan.levels[0].resolution.cells_per_wavelength,
        plan.levels[0].resolution.cells_per_height,
        plan.levels[0].resolution.max_dt,
        plan.table.tank_length,
        plan.table.tank_height,
        plan.table.ice_length,
        plan.table.ice_x0,
    );
    let failed: Vec<&Entry> = entries.iter().filter(|e| e.failed()).collect();
    let checked = entries.iter().filter(|e| e.pass.is_some()).count();
    let _ = writeln!(
        md,
        "**Acceptance:** {} of {checked} checked entries pass{}.\n",
        checked - failed.len(),
        if failed.is_empty() {
            String::new()
        } else {
            format!(
                "; failing: {}",
                failed
                    .iter()
                    .map(|e| format!("{} {}", e.case, e.quantity))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }
    );
    for e in errors {
        let _ = writeln!(md, "- analysis error: {e}");
    }
    // the runs
    let _ = writeln!(
        md,
        "## The runs\n\n| level | run | state | fluid cells | windows | mean window (ms) | mean coupling iterations | wall |\n|---|---|---|---|---|---|---|---|"
    );
    for (j, st) in jobs.iter().zip(&states) {
        let a = analysed
            .iter()
            .find(|a| a.level == j.level && a.run.name() == j.name);
        let state = match st {
            State::Done(_) => "finished",
            State::Partial(_) => "stopped (goes on)",
            State::Stale(_) => "finished, case changed since",
            State::New => "not started",
        };
        let wall = match a {
            Some(a) => a.wall_s,
            None => Record::read(&j.dir).wall_s,
        };
        let _ = writeln!(
            md,
            "| {} | {} | {state} | {} | {} | {} | {} | {} |",
            j.level,
            j.name,
            a.and_then(|a| a.cells)
                .map_or("–".into(), |c| c.to_string()),
            a.map_or("–".into(), |a| a.windows.to_string()),
            a.map_or("–".into(), |a| format!("{:.2}", 1e3 * a.mean_dt)),
            a.map_or("–".into(), |a| format!("{:.2}", a.mean_iterations)),
            hours(wall)
        );
    }
    // R and T
    let _ = writeln!(
        md,
        "\n## Reflection and transmission (energy ratios)\n\n\
         R and T by separation: the incident and reflected waves fitted to the first harmonics \
         at four gauges in front of the ice, the transmitted wave at two behind it; eq. 23-24: \
         the energies at the front and rear gauges over E_incident of the companion run without \
         ice at the same gauge (marked * where the companion has not run and the target wave \
         stands in); the last column: the companion's wave height at the front and rear gauges \
         over the target's, which shows how much the tank's numerics damp the wave on its way.\n\n\
         | case | level | λ/L | H (m) | R sep. | T sep. | R + T | R eq. 23 | T eq. 24 | R theory | T theory | incident / target, front / rear |\n|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for a in analysed {
        let r = &a.result;
        let star = if a.companion { "" } else { "*" };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {}{star} | {}{star} | {} | {} | {} |",
            case_name(&a.run),
            a.level,
            opt(r.lambda_over_l, 3),
            a.run.row.height,
            opt(r.r_separated, 3),
            opt(r.t_separated, 3),
            opt(r.r_separated.zip(r.t_separated).map(|(x, y)| x + y), 3),
            opt(r.r, 3),
            opt(r.t, 3),
            opt(r.theory_r, 3),
            opt(r.theory_t, 3),
            match (r.e_incident_front, r.e_incident_rear) {
                (Some(f), Some(b)) if a.companion => {
                    let of = |e: f64| (2.0 * e).sqrt() / (a.run.row.height / 2.0);
                    format!("{:.3} / {:.3}", of(f), of(b))
                }
                _ => "–".into(),
            },
        );
    }
    let _ = writeln!(md, "\nWhy eq. 23 and the separation differ:\n");
    for a in analysed {
        if let Some(s) = why_they_differ(a) {
            let _ = writeln!(md, "- {} ({}): {s}.", case_name(&a.run), a.level);
        }
    }
    // amplitudes
    let _ = writeln!(
        md,
        "\n## Vibration amplitudes at A-E (first harmonic, mm; theory in brackets)\n\n| case | level | A | B | C | D | E |\n|---|---|---|---|---|---|---|"
    );
    for a in analysed.iter().filter(|a| !a.result.points.is_empty()) {
        let cells: Vec<String> = POINTS
            .iter()
            .map(|p| match amplitude(a, p) {
                Some((v, Some(t))) => format!("{:.3} ({:.3})", 1e3 * v, 1e3 * t),
                Some((v, None)) => format!("{:.3}", 1e3 * v),
                None => "–".into(),
            })
            .collect();
        let _ = writeln!(
            md,
            "| {} | {} | {} |",
            case_name(&a.run),
            a.level,
            cells.join(" | ")
        );
    }
    // overwash
    let ow: Vec<&Analysed> = analysed.iter().filter(|a| overwashed(&a.run)).collect();
    if !ow.is_empty() {
        let _ = writeln!(
            md,
            "\n## Overwash depth at mid-ice\n\n| case | level | H (m) | λ/L | mean depth (mm) | max depth (mm) |\n|---|---|---|---|---|---|"
        );
        for a in ow {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} |",
                case_name(&a.run),
                a.level,
                a.run.row.height,
                opt(a.result.lambda_over_l, 3),
                opt(a.result.overwash_mean_depth.map(|d| 1e3 * d), 3),
                opt(a.result.overwash_max_depth.map(|d| 1e3 * d), 3),
            );
        }
    }
    // the mesh study
    let mesh = mesh_rows(plan, analysed);
    if !mesh.is_empty() {
        let _ = writeln!(
            md,
            "\n## The fluid-mesh study\n\nEach case at each resolution (cells per wavelength along x; cells per wave height in the free-surface band and the window bound refined with it). The acceptance: at the study's resolution, one refinement changes R and T by less than 0.02 and the amplitudes at A-E by less than 3 % (the `mesh_change_*` entries). The window bound refines with the mesh, so each level's change holds a time part as well: the coupled answers are first order in the window, about 1 % per millisecond of window at D, E and behind the sheet on the coarse case 1 (docs/verification/coupled.md), so the study's 1 ms windows leave about 1 % there against the paper's 0.5 ms.\n\n| case | cells per λ | cells per H | max window (ms) | fluid cells | R sep. | T sep. | R + T | A | C | E (mm) | wall |\n|---|---|---|---|---|---|---|---|---|---|---|---|"
        );
        for (case, rows) in &mesh {
            for (l, a) in rows {
                let r = &a.result;
                let amp = |p: &str| opt(amplitude(a, p).map(|x| 1e3 * x.0), 3);
                let _ = writeln!(
                    md,
                    "| {case} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                    l.resolution.cells_per_wavelength,
                    l.resolution.cells_per_height,
                    1e3 * l.resolution.max_dt,
                    a.cells.map_or("–".into(), |c| c.to_string()),
                    opt(r.r_separated, 3),
                    opt(r.t_separated, 3),
                    opt(r.r_separated.zip(r.t_separated).map(|(x, y)| x + y), 3),
                    amp("A"),
                    amp("C"),
                    amp("E"),
                    hours(a.wall_s)
                );
            }
        }
    }
    // Table 2(a): the ice meshes
    let ice = amplitude_runs(plan, analysed, true);
    if ice.len() >= 2 {
        let finest = ice[ice.len() - 1].1;
        let _ = writeln!(
            md,
            "\n## Table 2(a): the ice mesh\n\nThe amplitude at A-E on each ice mesh: its deviation from the finest mesh's, and (in brackets) from the linear theory.\n\n| ice mesh | A | B | C | D | E |\n|---|---|---|---|---|---|"
        );
        for (label, a) in &ice {
            let cells: Vec<String> = POINTS
                .iter()
                .map(|p| match (amplitude(a, p), amplitude(finest, p)) {
                    (Some((v, th)), Some((f, _))) => format!(
                        "{:+.1} % ({})",
                        100.0 * (v - f) / f,
                        th.map_or("–".into(), |t| format!("{:+.1} %", 100.0 * (v - t) / t))
                    ),
                    _ => "–".into(),
                })
                .collect();
            let _ = writeln!(md, "| {label} | {} |", cells.join(" | "));
        }
    }
    // Fig. 4's waves
    if let Some((rows, w)) = wave_rows(plan) {
        let _ = writeln!(
            md,
            "\n## The wave without ice by cells per wave height (Fig. 4)\n\nThe waves of case 19 (T = {} s, H = {} m, h = {} m) in the tank without ice: the first-harmonic amplitude over the target H/2 at the front and rear gauges, over the last 6 periods of the run.\n\n| M (cells per H) | front / target | rear / target |\n|---|---|---|",
            w.period, w.height, w.depth
        );
        for (m, r) in &rows {
            let _ = writeln!(md, "| {m} | {:.3} | {:.3} |", r.ratio.0, r.ratio.1);
        }
    }
    // figures
    let _ = writeln!(md, "\n## Figures\n");
    for (path, caption) in &figs {
        let _ = writeln!(
            md,
            "![{caption}]({path})\n\n*{caption}* (data: `{}`)\n",
            path.replace(".png", ".csv")
        );
    }
    // entries
    let _ = writeln!(
        md,
        "## The entries of summary.json\n\n```\n{}```",
        ipc_schema::report::listing(&entries)
    );
    if let Some(p) = published {
        let _ = writeln!(md, "\n{}", compare(&entries, p));
    }
    let path = root.join("report.md");
    std::fs::write(&path, md).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(entries)
}

/// How far `entries` lie from the published study's (`docs/reproduction/summary.json`).
pub fn compare(entries: &[Entry], published: &Path) -> String {
    let Ok(old) = ipc_schema::report::read_entries(published) else {
        return format!(
            "No published study at {} to compare with.",
            published.display()
        );
    };
    let mut s = format!(
        "## Against the published study ({})\n\n| case | quantity | now | published | difference |\n|---|---|---|---|---|\n",
        published.display()
    );
    let mut n = 0;
    for e in entries {
        if let Some(o) = old
            .iter()
            .find(|o| o.case == e.case && o.quantity == e.quantity)
            && let (Some(v), Some(w)) = (e.value, o.value)
        {
            n += 1;
            let _ = writeln!(
                s,
                "| {} | {} | {v:.4} | {w:.4} | {:+.4} |",
                e.case,
                e.quantity,
                v - w
            );
        }
    }
    if n == 0 {
        s.push_str("(no entry in common)\n");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reproduce::generate::Template;
    use crate::reproduce::study::Purpose;
    use crate::reproduce::table::Table1;

    fn repo(p: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(p)
    }

    /// A made-up analysis of `run`: R and T by separation, amplitudes at A-E scaled by
    /// `scale` from the theory's.
    fn analysed(level: &str, run: &Run, r: f64, t: f64, scale: f64, overwash: f64) -> Analysed {
        let points: Vec<serde_json::Value> = POINTS
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let th = 0.002 * (i + 1) as f64;
                serde_json::json!({"name": p, "s": 0.1 + 0.2 * i as f64, "amplitude": scale * th,
                    "half_peak_to_peak": scale * th, "theory": th})
            })
            .collect();
        let result = serde_json::json!({
            "run": "x", "period": run.row.period, "height": run.row.height,
            "depth": run.group.depth, "wavelength": run.wavelength,
            "lambda_over_l": run.wavelength, "window_t0": 10.0, "window_t1": 18.0,
            "window_periods": 8, "window_reason": "", "incident_source": "companion",
            "gauges": [{"name": "front", "x": 3.5, "energy": 1e-5, "amplitude": 0.008,
                "half_peak_to_peak": 0.008}],
            "e_incident_front": 1e-5, "e_incident_rear": 1e-5, "r": 0.6, "t": t,
            "r_separated": r, "t_separated": t, "incident_amplitude_separated": 0.0125,
            "overwash_mean_depth": overwash, "overwash_max_depth": 2.0 * overwash,
            "points": points, "theory_r": 0.434, "theory_t": 0.566, "warnings": []
        });
        Analysed {
            level: level.into(),
            run: run.clone(),
            dir: PathBuf::from("x"),
            result: serde_json::from_value(result).unwrap(),
            companion: true,
            wall_s: 100.0,
            cells: Some(1000),
            windows: 10,
            mean_dt: 0.001,
            mean_iterations: 3.0,
        }
    }

    #[test]
    fn entries_check_the_acceptance_and_the_mesh_change() {
        let t = Table1::read(&repo("cases/huang2019/table1.toml")).unwrap();
        let tpl = Template::read(&repo("cases/huang2019/template.toml")).unwrap();
        let root_tmp = tempfile::tempdir().expect("a temporary folder");
        let root = root_tmp.path().to_path_buf();
        let plan = Plan::new(&root, t.clone(), &tpl, Some(&[1, 19])).unwrap();
        let runs = t.runs(Some(&[1, 19])).unwrap();
        let study = plan.study().name.clone();
        let coarser = plan
            .levels
            .iter()
            .filter(|l| {
                l.resolution.cells_per_wavelength < plan.study().resolution.cells_per_wavelength
            })
            .max_by(|a, b| {
                a.resolution
                    .cells_per_wavelength
                    .total_cmp(&b.resolution.cells_per_wavelength)
            })
            .unwrap()
            .name
            .clone();
        let mut a = vec![
            // case 1 with barriers: within 0.05 of the theory, R + T = 0.97
            analysed(&study, &runs[0], 0.45, 0.52, 1.0, 0.0),
            // without: overwash
            analysed(&study, &runs[1], 0.40, 0.40, 1.0, 0.003),
            // case 19: amplitudes 12 % low: fails the 10 %
            analysed(&study, &runs[2], 0.43, 0.55, 0.88, 0.0),
            // the coarser mesh: R 0.03 lower (fails the 0.02), amplitudes 1 % off
            analysed(&coarser, &runs[0], 0.42, 0.53, 0.99, 0.0),
        ];
        let e = entries(&plan, &a);
        let find = |c: &str, q: &str| {
            e.iter()
                .find(|x| x.case == c && x.quantity == q)
                .unwrap_or_else(|| panic!("no {c} {q}"))
        };
        assert_eq!(find("case01", "R_separation").pass, Some(true));
        assert_eq!(find("case01", "R_plus_T_separation").pass, Some(true));
        assert_eq!(
            find("case01-no-barriers", "overwash_depth").value,
            Some(0.003)
        );
        assert_eq!(find("case01-no-barriers", "R_separation").pass, None);
        assert_eq!(find("case19", "amplitude_A").pass, Some(false));
        assert_eq!(
            find(&format!("case01@{coarser}"), "R_separation").pass,
            None
        );
        let vs = coarser.trim_start_matches("cpw");
        let m = find("case01", &format!("mesh_change_R_separation_vs_cpw{vs}"));
        assert!((m.value.unwrap() - 0.03).abs() < 1e-12 && m.pass == Some(false));
        let m = find("case01", &format!("mesh_change_amplitude_C_vs_cpw{vs}"));
        assert!((m.value.unwrap() - 0.01).abs() < 1e-12 && m.pass == Some(true));
        // a report with its tables and figures (and their data)
        let solid = plan
            .levels
            .iter()
            .find(|l| matches!(l.purpose, Purpose::Solid { .. }))
            .unwrap()
            .name
            .clone();
        a.push(analysed(&solid, &runs[2], 0.43, 0.55, 0.90, 0.0));
        let jobs = plan.jobs().unwrap();
        write(&plan, &jobs, &a, &[], None).unwrap();
        let md = std::fs::read_to_string(root.join("report.md")).unwrap();
        assert!(md.contains("| case01-no-barriers |"), "{md}");
        assert!(md.contains("## The fluid-mesh study"), "{md}");
        assert!(md.contains("## Table 2(a): the ice mesh"), "{md}");
        assert!(md.contains("figures/fig7_rt_vs_lambda.png"), "{md}");
        for f in [
            "fig5_amplitudes_by_ice_mesh",
            "mesh_study_case01",
            "fig9_rt_vs_height_T0.8",
        ] {
            assert!(
                root.join("figures").join(format!("{f}.csv")).is_file(),
                "{f}"
            );
        }
        let back = ipc_schema::report::read_entries(&root.join("summary.json")).unwrap();
        assert_eq!(back.len(), entries(&plan, &a).len());
    }
}
