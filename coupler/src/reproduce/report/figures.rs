//! The report's figures (PNG, with their data as CSV beside each): the analogues of the
//! paper's Figs. 4, 5, 7, 8 and 9 and the fluid-mesh study's.

use super::{Analysed, case_name, overwashed};
use crate::reproduce::study::{Level, Plan, Purpose, Record};
use crate::reproduce::table::{Barriers, Waves};
use std::collections::BTreeMap;
use std::path::Path;
use wave_analysis::plot::{Figure, Series, Style};
use wave_analysis::run::RunResult;

/// Figures of the study level: Fig. 7 (R, T vs λ/L, with barriers), Fig. 8 (overwash depth
/// vs H), Fig. 9 (R, T with and without barriers vs H, one per λ/L), Fig. 5 (amplitudes
/// along the ice, case 19, each mesh level) and the mesh study of R and T.
pub(super) fn figures(plan: &Plan, analysed: &[Analysed], dir: &Path) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut save = |name: &str, caption: &str, f: Figure| {
        let png = dir.join(format!("{name}.png"));
        match f.save(&png) {
            Ok(()) => out.push((format!("figures/{name}.png"), caption.to_string())),
            Err(e) => eprintln!("[reproduce] {e}"),
        }
    };
    let study: Vec<&Analysed> = analysed
        .iter()
        .filter(|a| plan.is_study(&a.level))
        .collect();
    let ll = |a: &Analysed| a.result.lambda_over_l.unwrap_or(f64::NAN);
    let theory = |case: u32| {
        plan.study()
            .runs
            .iter()
            .find(|r| r.row.case == case)
            .map(|r| wave_analysis::theory::PlateProblem {
                plate: wave_analysis::dispersion::Plate {
                    youngs_modulus: r.group.youngs_modulus,
                    poisson: r.group.poisson_ratio,
                    density: r.group.density,
                    thickness: r.group.thickness,
                },
                length: plan.table.ice_length,
                depth: r.group.depth,
                period: r.row.period,
                rho_w: 1000.0,
                g: 9.81,
            })
    };
    // Fig. 7
    let with: Vec<&&Analysed> = study
        .iter()
        .filter(|a| !overwashed(&a.run) && a.run.group.cases.contains(&1))
        .collect();
    if !with.is_empty() {
        let pts = |f: &dyn Fn(&RunResult) -> Option<f64>| {
            with.iter()
                .filter_map(|a| Some((ll(a), f(&a.result)?)))
                .collect::<Vec<_>>()
        };
        let mut f = Figure::new(
            "Fig. 7: reflection and transmission, cases 1-9 with edge barriers",
            "λ / L (–)",
            "R, T (energy ratios, –)",
        )
        .with(Series::new(
            "R, separation",
            pts(&|r| r.r_separated),
            Style::Points,
        ))
        .with(Series::new(
            "T, separation",
            pts(&|r| r.t_separated),
            Style::Points,
        ))
        .with(Series::new("R, eq. 23", pts(&|r| r.r), Style::Points))
        .with(Series::new("T, eq. 24", pts(&|r| r.t), Style::Points));
        if let Some(p) = theory(1) {
            let (r, t) = wave_analysis::run::theory_curves(&p, 0.8, 1.8, 40);
            f = f
                .with(Series::new("R, linear theory", r, Style::Dashed))
                .with(Series::new("T, linear theory", t, Style::Dashed));
        }
        f.y_range = Some((0.0, 1.1));
        save(
            "fig7_rt_vs_lambda",
            "Fig. 7 analogue: R and T against λ/L for cases 1-9 with edge barriers; dashed: linear thin-plate theory",
            f,
        );
    }
    // Fig. 8
    let ow: Vec<&&Analysed> = study
        .iter()
        .filter(|a| a.run.group.cases.contains(&10))
        .collect();
    if !ow.is_empty() {
        let mut by: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
        for a in &ow {
            if let Some(d) = a.result.overwash_mean_depth {
                by.entry(format!("λ/L = {:.2}", ll(a)))
                    .or_default()
                    .push((a.run.row.height, d));
            }
        }
        let mut f = Figure::new(
            "Fig. 8: mean overwash depth at mid-ice, cases 10-18",
            "wave height H (m)",
            "mean overwash depth (m)",
        );
        for (k, mut v) in by {
            v.sort_by(|a, b| a.0.total_cmp(&b.0));
            f = f.with(Series::new(k, v, Style::LinePoints));
        }
        save(
            "fig8_overwash_depth",
            "Fig. 8 analogue: mean overwash depth at the middle of the ice against H, one series per wavelength",
            f,
        );
    }
    // Fig. 9: one panel per period
    let mut periods: Vec<f64> = study
        .iter()
        .filter(|a| a.run.group.cases.contains(&1))
        .map(|a| a.run.row.period)
        .collect();
    periods.sort_by(f64::total_cmp);
    periods.dedup();
    for p in periods {
        let runs: Vec<&&Analysed> = study
            .iter()
            .filter(|a| a.run.group.cases.contains(&1) && a.run.row.period == p)
            .collect();
        let series = |b: Barriers, f: &dyn Fn(&RunResult) -> Option<f64>| {
            let mut v: Vec<(f64, f64)> = runs
                .iter()
                .filter(|a| a.run.barriers == b)
                .filter_map(|a| Some((a.run.row.height, f(&a.result)?)))
                .collect();
            v.sort_by(|a, b| a.0.total_cmp(&b.0));
            v
        };
        let l = runs.first().map(|a| ll(a)).unwrap_or(f64::NAN);
        let mut f = Figure::new(
            format!("Fig. 9: R and T with and without overwash, λ/L = {l:.2}"),
            "wave height H (m)",
            "R, T (separation, –)",
        )
        .with(Series::new(
            "R, with barriers",
            series(Barriers::With, &|r| r.r_separated),
            Style::LinePoints,
        ))
        .with(Series::new(
            "T, with barriers",
            series(Barriers::With, &|r| r.t_separated),
            Style::LinePoints,
        ))
        .with(Series::new(
            "R, without (overwash)",
            series(Barriers::Without, &|r| r.r_separated),
            Style::LinePoints,
        ))
        .with(Series::new(
            "T, without (overwash)",
            series(Barriers::Without, &|r| r.t_separated),
            Style::LinePoints,
        ));
        if let Some(a) = runs.first() {
            let hs: Vec<f64> = runs.iter().map(|a| a.run.row.height).collect();
            let (lo, hi) = (
                hs.iter().copied().fold(f64::INFINITY, f64::min),
                hs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            );
            f = theory_lines(f, &a.result, (lo, hi));
        }
        f.y_range = Some((0.0, 1.1));
        save(
            &format!("fig9_rt_vs_height_T{p}"),
            &format!(
                "Fig. 9 analogue, λ/L = {l:.2} (T = {p} s): R and T by separation with and without edge barriers against H; dashed: linear theory"
            ),
            f,
        );
    }
    // Fig. 5: amplitudes along the ice on each ice mesh; and the same on each fluid mesh
    for (name, caption, by_ice) in [
        (
            "fig5_amplitudes_by_ice_mesh",
            "Fig. 5 analogue: vibration amplitude at A-E on each ice mesh (at the study's fluid mesh); dashed: linear theory",
            true,
        ),
        (
            "mesh_study_amplitudes",
            "The fluid-mesh study: vibration amplitude at A-E on each fluid mesh; dashed: linear theory",
            false,
        ),
    ] {
        let runs = amplitude_runs(plan, analysed, by_ice);
        if runs.len() < 2 {
            continue;
        }
        let title = caption.split(':').next().unwrap_or(name);
        let mut f = Figure::new(
            title,
            "distance from the weather edge (m)",
            "vibration amplitude (m)",
        );
        for (label, a) in &runs {
            let pts = a.result.points.iter().map(|p| (p.s, p.amplitude)).collect();
            f = f.with(Series::new(label.clone(), pts, Style::LinePoints));
        }
        let th = runs[0]
            .1
            .result
            .points
            .iter()
            .filter_map(|p| Some((p.s, p.theory?)))
            .collect();
        f = f.with(Series::new("linear thin-plate theory", th, Style::Dashed));
        save(name, caption, f);
    }
    // the fluid-mesh study of R and T
    for (case, rows) in mesh_rows(plan, analysed) {
        let pts = |f: &dyn Fn(&RunResult) -> Option<f64>| {
            rows.iter()
                .filter_map(|(l, a)| Some((l.resolution.cells_per_wavelength, f(&a.result)?)))
                .collect::<Vec<_>>()
        };
        let mut f = Figure::new(
            format!("Fluid-mesh study, {case}"),
            "cells per wavelength (cells per wave height and window bound refined with it)",
            "R, T (separation, –)",
        )
        .with(Series::new("R", pts(&|r| r.r_separated), Style::LinePoints))
        .with(Series::new("T", pts(&|r| r.t_separated), Style::LinePoints))
        .with(Series::new(
            "R + T",
            pts(&|r| Some(r.r_separated? + r.t_separated?)),
            Style::LinePoints,
        ));
        let xs: Vec<f64> = rows
            .iter()
            .map(|(l, _)| l.resolution.cells_per_wavelength)
            .collect();
        let (lo, hi) = (xs[0], xs[xs.len() - 1]);
        f = theory_lines(f, &rows[0].1.result, (lo, hi));
        f.y_range = Some((0.0, 1.1));
        save(
            &format!("mesh_study_{case}"),
            &format!(
                "The fluid-mesh study of {case}: R, T and R + T by separation against the resolution; dashed: linear theory"
            ),
            f,
        );
    }
    // Fig. 4: the waves without ice at M cells per wave height
    if let Some((rows, _)) = wave_rows(plan) {
        let mut f = Figure::new(
            "Fig. 4: the wave without ice at the front gauge, last 3 periods",
            "time t (s)",
            "free-surface elevation η (m)",
        );
        for (m, w) in &rows {
            f = f.with(Series::new(
                format!("M = {m}"),
                w.trace.clone(),
                Style::Line,
            ));
        }
        if let Some((_, w)) = rows.first() {
            f = f.with(Series::new("target H/2", w.target.clone(), Style::Dashed));
        }
        save(
            "fig4_waves_by_cells_per_height",
            "Fig. 4 analogue: the wave without ice at the front gauge for M cells per wave height, with the target wave (dashed)",
            f,
        );
    }
    out
}

/// `f` with the linear theory's R and T of `r` as dashed lines over x in `lo..hi`.
fn theory_lines(f: Figure, r: &RunResult, (lo, hi): (f64, f64)) -> Figure {
    let (Some(rt), Some(tt)) = (r.theory_r, r.theory_t) else {
        return f;
    };
    f.with(Series::new(
        "R, linear theory",
        vec![(lo, rt), (hi, rt)],
        Style::Dashed,
    ))
    .with(Series::new(
        "T, linear theory",
        vec![(lo, tt), (hi, tt)],
        Style::Dashed,
    ))
}

/// Case 19's runs (or the solid study's case) for the amplitude figures: on each ice mesh
/// at the study's fluid mesh (`by_ice`), or on each fluid mesh of the mesh study; labelled.
pub(super) fn amplitude_runs<'a>(
    plan: &Plan,
    analysed: &'a [Analysed],
    by_ice: bool,
) -> Vec<(String, &'a Analysed)> {
    let case = if by_ice {
        plan.study().template.solid_study.as_ref().map(|s| s.case)
    } else {
        Some(19)
    };
    let mut out: Vec<(f64, String, &Analysed)> = Vec::new();
    for a in analysed.iter().filter(|a| Some(a.run.row.case) == case) {
        let Some(l) = plan.level(&a.level) else {
            continue;
        };
        match (by_ice, l.purpose) {
            (true, Purpose::Study | Purpose::Solid { .. }) => {
                let [nx, ny] = l.template.generate.solid_cells;
                out.push((
                    (nx * ny) as f64,
                    format!("{} ice cells ({nx} x {ny})", nx * ny),
                    a,
                ));
            }
            (false, Purpose::Study | Purpose::Mesh) => {
                let c = l.resolution.cells_per_wavelength;
                out.push((c, format!("{c} cells per λ"), a));
            }
            _ => {}
        }
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out.into_iter().map(|(_, l, a)| (l, a)).collect()
}

/// The mesh study's runs by case, each at its fluid levels from the coarsest.
pub(super) type MeshRows<'p, 'a> = Vec<(String, Vec<(&'p Level, &'a Analysed)>)>;
pub(super) fn mesh_rows<'a, 'p>(plan: &'p Plan, analysed: &'a [Analysed]) -> MeshRows<'p, 'a> {
    let mut by: BTreeMap<String, Vec<(&Level, &Analysed)>> = BTreeMap::new();
    for a in analysed {
        let Some(l) = plan.level(&a.level) else {
            continue;
        };
        if matches!(l.purpose, Purpose::Study | Purpose::Mesh) && plan.in_mesh_study(&a.run) {
            by.entry(case_name(&a.run)).or_default().push((l, a));
        }
    }
    by.into_iter()
        .filter(|(_, v)| v.len() >= 2)
        .map(|(k, mut v)| {
            v.sort_by(|a, b| {
                a.0.resolution
                    .cells_per_wavelength
                    .total_cmp(&b.0.resolution.cells_per_wavelength)
            });
            (k, v)
        })
        .collect()
}

/// One companion run's wave at the front and rear gauges (Fig. 4).
pub(super) struct WaveRow {
    /// First-harmonic amplitude over the target's (front, rear).
    pub(super) ratio: (f64, f64),
    /// η at the front gauge over the last 3 periods.
    trace: Vec<(f64, f64)>,
    /// The target wave over the same periods, in phase with the trace.
    target: Vec<(f64, f64)>,
}

/// The wave study's companions (M cells per wave height, the study's own among them) that
/// have run, by M; and the case's waves.
pub(super) fn wave_rows(plan: &Plan) -> Option<(Vec<(f64, WaveRow)>, Waves)> {
    let ws = plan.study().template.wave_study.as_ref()?;
    let run = plan.table.runs(Some(&[ws.case])).ok()?.into_iter().next()?;
    let waves = run.waves();
    let mut rows = Vec::new();
    for &m in &ws.cells_per_height {
        let level = plan
            .levels
            .iter()
            .find(|l| {
                l.purpose
                    == Purpose::Waves {
                        cells_per_height: m,
                    }
            })
            .map(|l| l.name.clone())
            .unwrap_or_else(|| plan.study().name.clone());
        let dir = plan.companion_dir(&level, &waves)?;
        if !Record::read(&dir).finished {
            continue;
        }
        if let Some(row) = wave_row(&dir, &waves) {
            rows.push((m, row));
        }
    }
    (!rows.is_empty()).then_some((rows, waves))
}

fn wave_row(dir: &Path, w: &Waves) -> Option<WaveRow> {
    use wave_analysis::signal::{Table, Window, analyse};
    let t = Table::read(&dir.join("gauges.csv")).ok()?;
    let end = *t.time.last()?;
    // the last 6 periods of the record: long after the front has passed every gauge
    let win =
        Window::whole_periods(end - 6.0 * w.period, end, w.period, "last 6 periods".into()).ok()?;
    let amp = |g: &str| {
        Some(
            analyse(&t.time, t.column(g).ok()?, &win)
                .ok()?
                .first_harmonic
                .norm(),
        )
    };
    let front = t.column("front").ok()?;
    let a = analyse(&t.time, front, &win).ok()?;
    let omega = 2.0 * std::f64::consts::PI / w.period;
    let t0 = end - 3.0 * w.period;
    let trace: Vec<(f64, f64)> = t
        .time
        .iter()
        .zip(front)
        .filter(|(t, _)| **t >= t0)
        .map(|(t, v)| (*t, *v))
        .collect();
    let target = trace
        .iter()
        .map(|(t, _)| {
            let phase = omega * (t - win.t0) + a.first_harmonic.arg();
            (*t, w.height / 2.0 * phase.cos())
        })
        .collect();
    Some(WaveRow {
        ratio: (
            amp("front")? / (w.height / 2.0),
            amp("rear")? / (w.height / 2.0),
        ),
        trace,
        target,
    })
}
