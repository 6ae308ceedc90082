//! The acceptance entries of issue 18 (`summary.json`): R and T against the linear theory,
//! R + T, the amplitudes at A-E, the overwash depth, the mesh study's change on one
//! refinement, and the paper's trends with overwash.

use super::{Analysed, POINTS, amplitude, case_name, entry_case, overwashed};
use crate::reproduce::study::{Level, Plan, Purpose};
use crate::reproduce::table::Run;
use ipc_schema::report::{Entry, Tolerance};
use std::collections::BTreeMap;

/// The acceptance entries of issue 18 (see the module doc for the names).
pub fn entries(plan: &Plan, analysed: &[Analysed]) -> Vec<Entry> {
    let mut e = Vec::new();
    for a in analysed {
        let case = entry_case(plan, &a.level, &a.run);
        let r = &a.result;
        let (th_r, th_t) = (r.theory_r, r.theory_t);
        // the acceptance's rows: ka = 0.08 (cases 1, 4, 7) and case 19, without overwash
        let checked = !overwashed(&a.run) && [1, 4, 7, 19].contains(&a.run.row.case);
        let rt = |q: &str, v: Option<f64>, th: Option<f64>| match (v, th) {
            (Some(v), Some(th)) if checked && plan.is_study(&a.level) => {
                Entry::checked(&case, q, v, th, "1", Tolerance::Absolute(0.05))
            }
            (Some(v), th) => Entry::new(&case, q, v, th.filter(|_| !overwashed(&a.run)), "1"),
            (None, _) => Entry::new(&case, q, f64::NAN, None, "1"),
        };
        e.push(rt("R_separation", r.r_separated, th_r));
        e.push(rt("T_separation", r.t_separated, th_t));
        e.push(Entry::new(
            &case,
            "R_eq23",
            r.r.unwrap_or(f64::NAN),
            None,
            "1",
        ));
        e.push(Entry::new(
            &case,
            "T_eq24",
            r.t.unwrap_or(f64::NAN),
            None,
            "1",
        ));
        if let (Some(rs), Some(ts)) = (r.r_separated, r.t_separated) {
            let sum = Entry::new(&case, "R_plus_T_separation", rs + ts, Some(1.0), "1");
            e.push(if !overwashed(&a.run) && plan.is_study(&a.level) {
                sum.within(Tolerance::Absolute(0.05))
            } else {
                sum
            });
        }
        if overwashed(&a.run) {
            e.push(Entry::reported(
                &case,
                "overwash_depth",
                r.overwash_mean_depth.unwrap_or(f64::NAN),
                "m",
            ));
        }
        if !a.run.group.cases.contains(&10) {
            for p in POINTS {
                if let Some((v, th)) = amplitude(a, p) {
                    let q = format!("amplitude_{p}");
                    let en = Entry::new(&case, &q, v, th, "m");
                    e.push(match th {
                        Some(_) if a.run.row.case == 19 && plan.is_study(&a.level) => {
                            en.within(Tolerance::Relative(0.10))
                        }
                        _ => en,
                    });
                }
            }
        }
    }
    e.extend(mesh_entries(plan, analysed));
    e.extend(trend_entries(plan, analysed));
    e
}

/// The mesh study's entries: at the study's resolution, the change that one refinement
/// makes (or, when the study runs at the finest level, the change from the next coarser
/// one): R and T by separation within 0.02, the amplitudes at A-E within 3 %.
fn mesh_entries(plan: &Plan, analysed: &[Analysed]) -> Vec<Entry> {
    let mut e = Vec::new();
    let mut levels: Vec<&Level> = plan
        .levels
        .iter()
        .filter(|l| matches!(l.purpose, Purpose::Study | Purpose::Mesh))
        .collect();
    levels.sort_by(|a, b| {
        a.resolution
            .cells_per_wavelength
            .total_cmp(&b.resolution.cells_per_wavelength)
    });
    let Some(at) = levels.iter().position(|l| plan.is_study(&l.name)) else {
        return e;
    };
    let other = if at + 1 < levels.len() {
        at + 1
    } else if at > 0 {
        at - 1
    } else {
        return e;
    };
    let cases = plan
        .levels
        .iter()
        .find(|l| l.name == levels[other].name)
        .map(|l| l.runs.clone())
        .unwrap_or_default();
    let find = |level: &str, r: &Run| {
        analysed
            .iter()
            .find(|a| a.level == level && a.run.name() == r.name())
    };
    for r in &cases {
        let (Some(a), Some(b)) = (find(&plan.study().name, r), find(&levels[other].name, r)) else {
            continue;
        };
        let case = case_name(r);
        let vs = levels[other].resolution.cells_per_wavelength;
        for (q, x, y) in [
            ("R_separation", a.result.r_separated, b.result.r_separated),
            ("T_separation", a.result.t_separated, b.result.t_separated),
        ] {
            if let (Some(x), Some(y)) = (x, y) {
                e.push(Entry::checked(
                    &case,
                    format!("mesh_change_{q}_vs_cpw{vs}"),
                    (x - y).abs(),
                    0.0,
                    "1",
                    Tolerance::Absolute(0.02),
                ));
            }
        }
        for p in POINTS {
            if let (Some((x, _)), Some((y, _))) = (amplitude(a, p), amplitude(b, p)) {
                e.push(Entry::checked(
                    &case,
                    format!("mesh_change_amplitude_{p}_vs_cpw{vs}"),
                    (x - y).abs() / x.abs().max(y.abs()),
                    0.0,
                    "1",
                    Tolerance::Absolute(0.03),
                ));
            }
        }
    }
    e
}

/// The paper's trends with overwash, as entries that hold (1) or not (0): R + T < 1 and
/// falling with H at each wavelength (cases 1-9 without barriers); the overwash depth
/// rising with H (each wavelength) and with the wavelength (each steepness) in 10-18.
fn trend_entries(plan: &Plan, analysed: &[Analysed]) -> Vec<Entry> {
    let mut e = Vec::new();
    let study: Vec<&Analysed> = analysed
        .iter()
        .filter(|a| plan.is_study(&a.level))
        .collect();
    let by_period = |filter: &dyn Fn(&Analysed) -> bool| {
        let mut m: BTreeMap<String, Vec<&Analysed>> = BTreeMap::new();
        for a in study.iter().filter(|a| filter(a)) {
            m.entry(format!("{}", a.run.row.period))
                .or_default()
                .push(a);
        }
        for v in m.values_mut() {
            v.sort_by(|a, b| a.run.row.height.total_cmp(&b.run.row.height));
        }
        m
    };
    let flag = |b: bool| if b { 1.0 } else { 0.0 };
    let no_barriers = by_period(&|a| overwashed(&a.run) && a.run.group.cases.contains(&1));
    for (period, runs) in &no_barriers {
        let sums: Vec<f64> = runs
            .iter()
            .filter_map(|a| Some(a.result.r_separated? + a.result.t_separated?))
            .collect();
        if sums.len() == runs.len() && sums.len() >= 2 {
            let case = format!("cases1-9-no-barriers-T{period}");
            e.push(Entry::checked(
                &case,
                "R_plus_T_below_1",
                flag(sums.iter().all(|s| *s < 1.0)),
                1.0,
                "1",
                Tolerance::Absolute(0.0),
            ));
            e.push(Entry::checked(
                &case,
                "R_plus_T_falls_with_H",
                flag(sums.windows(2).all(|w| w[1] < w[0])),
                1.0,
                "1",
                Tolerance::Absolute(0.0),
            ));
        }
    }
    let overwash = by_period(&|a| a.run.group.cases.contains(&10));
    for (period, runs) in &overwash {
        let d: Vec<f64> = runs
            .iter()
            .filter_map(|a| a.result.overwash_mean_depth)
            .collect();
        if d.len() == runs.len() && d.len() >= 2 {
            e.push(Entry::checked(
                format!("cases10-18-T{period}"),
                "overwash_depth_rises_with_H",
                flag(d.windows(2).all(|w| w[1] > w[0])),
                1.0,
                "1",
                Tolerance::Absolute(0.0),
            ));
        }
    }
    // with the wavelength: the i-th height of each period (rows in the order of steepness)
    let periods: Vec<&Vec<&Analysed>> = overwash.values().collect();
    if periods.len() >= 2 && periods.iter().all(|p| p.len() == periods[0].len()) {
        for i in 0..periods[0].len() {
            let d: Vec<f64> = periods
                .iter()
                .filter_map(|p| p[i].result.overwash_mean_depth)
                .collect();
            if d.len() == periods.len() {
                e.push(Entry::checked(
                    format!("cases10-18-steepness{}", i + 1),
                    "overwash_depth_rises_with_wavelength",
                    flag(d.windows(2).all(|w| w[1] > w[0])),
                    1.0,
                    "1",
                    Tolerance::Absolute(0.0),
                ));
            }
        }
    }
    e
}
