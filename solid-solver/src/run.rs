//! Standalone run of a case folder under prescribed loads (`solid-solver run CASE_DIR`).
//!
//! Reads `[solid]` of `CASE_DIR/case.toml`, solves (dynamic or static), and writes into the
//! output folder `points.csv`, `energy.csv`, `solid_*.vtu` + `solid.pvd` and a copy of the
//! case file. A Newton failure stops the run with the step, time and residual (with
//! `solid.max_failed_steps` = N > 0, the (N+1)-th successive step whose Newton stops short
//! of its tolerance: the ones before are kept, warned about and counted); the histories
//! up to the last good state, and a VTK file of that state, stay written.

use crate::config::{Analysis, SolidConfig};
use crate::output::Output;
use crate::solver::Solid;
use ipc_schema::case::{self, CaseError};
use std::path::{Path, PathBuf};

type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// Reads and validates the `[solid]` section of `dir/case.toml`.
///
/// # Errors
/// Missing file or section, TOML errors (with line and field), invalid values.
pub fn read_case(dir: &Path) -> Result<SolidConfig, CaseError> {
    let path = dir.join("case.toml");
    let text = case::read(&path)?;
    let cfg: SolidConfig = case::required_section(&text, "solid", &path)?;
    cfg.validate().map_err(|e| e.in_file(&path))?;
    Ok(cfg)
}

/// Summary of a finished run.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// Output folder written.
    pub out: PathBuf,
    /// Steps done: time steps (dynamic) or load steps (static).
    pub steps: usize,
    /// Newton iterations (linear solves), summed over the steps.
    pub newton_iterations: usize,
    /// Steps whose Newton stopped short of its tolerance and were kept
    /// (`solid.max_failed_steps` > 0).
    pub failed_steps: usize,
    /// Time of the final state (s); for a static run, its final load factor (1).
    pub time: f64,
}

/// Runs the case in `dir`, writing into `out`.
///
/// # Errors
/// Case errors, output I/O errors, or the solver's failure (after writing the last good
/// state).
pub fn run_case(dir: &Path, out: &Path) -> Result<RunSummary, BoxError> {
    let cfg = read_case(dir)?;
    std::fs::create_dir_all(out)?;
    std::fs::copy(dir.join("case.toml"), out.join("case.toml"))?;
    run_config(cfg, out)
}

/// Runs a validated configuration, writing into `out`.
///
/// # Errors
/// As [`run_case`].
pub fn run_config(cfg: SolidConfig, out: &Path) -> Result<RunSummary, BoxError> {
    let mut solid = Solid::new(cfg)?;
    solid.verbose = true;
    let cfg = solid.config().clone();
    let mut output = Output::create(out, &solid)?;
    let s0 = solid.save_state();
    output.history(&mut solid, &s0)?;
    output.vtk(&solid, &s0)?;
    tracing::info!(
        nodes = solid.mesh().n_nodes(),
        dofs = solid.n_dofs(),
        cells = solid.mesh().elements.len(),
        "solid mesh"
    );
    let mut newton = 0;
    let mut steps = 0;
    let mut failed_steps = 0;
    let result: Result<(), BoxError> = match cfg.analysis {
        Analysis::Static => (|| {
            for k in 1..=cfg.load_steps {
                let lambda = k as f64 / cfg.load_steps as f64;
                let rep = solid.static_step(lambda)?;
                newton += rep.iterations;
                steps += 1;
                let s = solid.save_state();
                output.history(&mut solid, &s)?;
                if cfg.vtk_interval > 0.0 || k == cfg.load_steps {
                    output.vtk(&solid, &s)?;
                }
            }
            Ok(())
        })(),
        Analysis::Dynamic => (|| {
            let dt = cfg.time_step;
            let n_steps = (cfg.end_time / dt - 1e-9).ceil().max(1.0) as usize;
            let mut next_vtk = cfg.vtk_interval;
            for k in 1..=n_steps {
                let rep = solid.solve_step(dt)?;
                solid.advance();
                newton += rep.iterations;
                failed_steps += usize::from(rep.failed_solves > 0);
                steps += 1;
                let s = solid.save_state();
                output.history(&mut solid, &s)?;
                let due = cfg.vtk_interval > 0.0 && s.time >= next_vtk - 1e-9 * dt;
                if due || k == n_steps {
                    output.vtk(&solid, &s)?;
                    while next_vtk <= s.time + 1e-9 * dt && cfg.vtk_interval > 0.0 {
                        next_vtk += cfg.vtk_interval;
                    }
                }
            }
            Ok(())
        })(),
    };
    if failed_steps > 0 {
        tracing::warn!(
            failed_steps,
            steps,
            "solid: steps whose Newton stopped short of its tolerance"
        );
    }
    if let Err(e) = result {
        let s = solid.save_state();
        tracing::error!(
            "{e}; last good state t = {:.6e} s written to {}",
            s.time,
            out.display()
        );
        output.vtk(&solid, &s)?;
        return Err(e);
    }
    Ok(RunSummary {
        out: out.to_path_buf(),
        steps,
        newton_iterations: newton,
        failed_steps,
        time: solid.state().time,
    })
}
