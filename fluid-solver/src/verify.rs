//! `fluid-solver verify`: the verification cases of issue 3, each writing its entries to
//! the report as soon as it is done.

use crate::cavity::{self, CavityRun};
use crate::config;
use ipc_schema::report::{Entry, VerifyReport};
use std::path::{Path, PathBuf};

/// Error of a verification or case run, with a message for the user.
pub type RunError = String;

fn case_file(path: &Path) -> PathBuf {
    if path.is_dir() {
        path.join("case.toml")
    } else {
        path.to_path_buf()
    }
}

/// The cavity entries at one Reynolds number.
pub fn cavity_entries(
    cfg: &config::CavityConfig,
    report: &mut VerifyReport,
) -> Result<(), RunError> {
    let re = cfg.reynolds;
    let reference = cavity::ghia(re).ok_or_else(|| {
        format!("fluid.cavity.reynolds = {re}: Ghia et al. tabulate only Re = 100 and 1000 here")
    })?;
    let run = CavityRun {
        reynolds: re,
        cells: cfg.cells,
        dt: cfg.dt,
        t_max: cfg.t_max,
        steady_tol: cfg.steady_tol,
    };
    let t0 = std::time::Instant::now();
    let r = cavity::run(&run, &reference).map_err(|e| e.to_string())?;
    tracing::info!(
        re,
        cells = cfg.cells,
        steps = r.steps,
        time = r.time,
        residual = r.residual,
        wall_s = t0.elapsed().as_secs_f64(),
        "cavity done"
    );
    let case = format!("cavity_re{}", re.round() as i64);
    let push = |rep: &mut VerifyReport, e: Entry| rep.push(e).map_err(|e| e.to_string());
    push(
        report,
        Entry::new(&case, "max_dev_u", r.max_dev_u, Some(0.02), "-"),
    )?;
    push(
        report,
        Entry::new(&case, "max_dev_v", r.max_dev_v, Some(0.02), "-"),
    )?;
    push(
        report,
        Entry::new(&case, "steady_residual", r.residual, None, "1/s"),
    )?;
    for (y, v, g) in &r.u_at_y {
        push(
            report,
            Entry::new(&case, format!("u_at_y={y}"), *v, Some(*g), "-"),
        )?;
    }
    for (x, v, g) in &r.v_at_x {
        push(
            report,
            Entry::new(&case, format!("v_at_x={x}"), *v, Some(*g), "-"),
        )?;
    }
    Ok(())
}

/// Runs every verification case under `cases` (folders `cavity`, ...).
pub fn run_all(out: &Path, quick: bool, cases: &Path) -> Result<(), RunError> {
    let mut report =
        VerifyReport::create(out).map_err(|e| format!("cannot write {}: {e}", out.display()))?;
    let mut failures = Vec::new();
    let path = case_file(&cases.join("cavity"));
    let sec = config::read(&path).map_err(|e| e.to_string())?;
    let Some(cav) = sec.cavity else {
        return Err(format!(
            "{}: expected a [fluid.cavity] section",
            path.display()
        ));
    };
    for re in [100.0, 1000.0] {
        if quick && re > 100.0 {
            continue;
        }
        let c = config::CavityConfig {
            reynolds: re,
            ..cav.clone()
        };
        if let Err(e) = cavity_entries(&c, &mut report) {
            tracing::error!("{re}: {e}");
            failures.push(format!("{re}: {e}"));
        }
    }
    if failures.is_empty() {
        Ok(())
    } else {
        Err(failures.join("; "))
    }
}

/// Runs one case folder and prints its entries.
pub fn run_case(case: &Path) -> Result<(), RunError> {
    let path = case_file(case);
    let sec = config::read(&path).map_err(|e| e.to_string())?;
    let out = std::env::temp_dir().join(format!("fluid-run-{}.json", std::process::id()));
    let mut report = VerifyReport::create(&out).map_err(|e| e.to_string())?;
    if let Some(c) = &sec.cavity {
        cavity_entries(c, &mut report)?;
    }
    for e in report.entries() {
        println!(
            "{} {} = {:?} (reference {:?}) {}",
            e.case, e.quantity, e.value, e.reference, e.unit
        );
    }
    let _ = std::fs::remove_file(&out);
    Ok(())
}
