//! Benchmark: wall time of one implicit time step of the paper's ice mesh (100 x 4 cells,
//! 1 m x 0.01 m, ice of case 1), Newton to convergence, from a deformed, moving state.
//!
//! The sheet carries gravity and a bottom pressure that balances its weight plus a travelling
//! linear-wave pressure ρ_w g a sin(k(x − c t)) (a = 1 cm, λ = 1 m, deep-water c = √(g/k));
//! u_x is held at the middle of the bottom face as in the paper; Δt = 0.0005 s (the paper's).
//! `warmup` steps bring the sheet into a bent, moving state; the next `steps` are timed one
//! by one.

use crate::config::{Fixed, Traction};
use crate::solver::Solid;
use crate::verify::{ICE, SHEET};
use serde::Serialize;
use std::time::Instant;

/// What `solid-solver bench` writes.
#[derive(Debug, Clone, Serialize)]
pub struct BenchResult {
    /// Description of the benchmarked case.
    pub case: String,
    /// Mesh: cells along x and through the thickness.
    pub cells: [usize; 2],
    /// Number of unknowns (2 per node).
    pub dofs: usize,
    /// Time step Δt (s).
    pub time_step: f64,
    /// Number of timed steps (after the warm-up steps).
    pub timed_steps: usize,
    /// Median wall time per step (ms; the upper middle sample for an even count).
    pub step_ms_median: f64,
    /// Shortest wall time of a step (ms).
    pub step_ms_min: f64,
    /// Longest wall time of a step (ms).
    pub step_ms_max: f64,
    /// CPU time of the thread per step (ms): the step's own cost, whatever else runs on the
    /// machine (wall time includes waiting for a core).
    pub step_cpu_ms_median: f64,
    /// Smallest thread CPU time of a step (ms).
    pub step_cpu_ms_min: f64,
    /// Largest thread CPU time of a step (ms).
    pub step_cpu_ms_max: f64,
    /// Mean Newton iterations (linear solves) per timed step.
    pub newton_iterations: f64,
    /// Most Newton iterations of a timed step.
    pub newton_iterations_max: usize,
    /// Largest |u_y| of the sheet at the start of the timed steps (m): the deformed state.
    pub start_max_uy: f64,
}

/// Runs the benchmark.
///
/// # Errors
/// Solver failures.
pub fn run(
    warmup: usize,
    steps: usize,
    tangent: crate::config::Tangent,
) -> Result<BenchResult, Box<dyn std::error::Error + Send + Sync>> {
    let (e, nu, rho) = ICE;
    let cells = [100, 4];
    let mut cfg = crate::SolidConfig::rectangle(SHEET.0, SHEET.1, cells, rho, e, nu);
    let g = 9.81;
    cfg.gravity = [0.0, -g];
    cfg.time_step = 5e-4;
    cfg.tangent = tangent;
    cfg.fixed.push(Fixed {
        patch: None,
        point: Some([0.5 * SHEET.0, 0.0]),
        components: crate::config::HeldComponents::X,
    });
    let k = 2.0 * std::f64::consts::PI;
    let c = (g / k).sqrt();
    cfg.traction.push(Traction {
        patch: "bottom".into(),
        x: "0".into(),
        y: format!(
            "{} + {}*sin({k}*(x - {c}*t))",
            rho * g * SHEET.1,
            1000.0 * g * 0.01
        ),
    });
    let dt = cfg.time_step;
    let mut solid = Solid::new(cfg)?;
    for _ in 0..warmup {
        solid.solve_step(dt)?;
        solid.advance();
    }
    let start_max_uy = solid
        .state()
        .u
        .iter()
        .skip(1)
        .step_by(2)
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let mut ms = Vec::with_capacity(steps);
    let mut cpu = Vec::with_capacity(steps);
    let mut its = Vec::with_capacity(steps);
    for _ in 0..steps {
        let (t0, c0) = (Instant::now(), thread_cpu_seconds());
        let rep = solid.solve_step(dt)?;
        solid.advance();
        ms.push(t0.elapsed().as_secs_f64() * 1e3);
        cpu.push((thread_cpu_seconds() - c0) * 1e3);
        its.push(rep.iterations);
    }
    let (median, min, max) = stats(&ms);
    let (cpu_median, cpu_min, cpu_max) = stats(&cpu);
    Ok(BenchResult {
        case: "ice sheet 1 m x 0.01 m, wave pressure".into(),
        cells,
        dofs: solid.n_dofs(),
        time_step: dt,
        timed_steps: steps,
        step_ms_median: median,
        step_ms_min: min,
        step_ms_max: max,
        step_cpu_ms_median: cpu_median,
        step_cpu_ms_min: cpu_min,
        step_cpu_ms_max: cpu_max,
        newton_iterations: its.iter().sum::<usize>() as f64 / its.len().max(1) as f64,
        newton_iterations_max: its.iter().copied().max().unwrap_or(0),
        start_max_uy,
    })
}

/// (median, min, max); NaN for no samples.
fn stats(v: &[f64]) -> (f64, f64, f64) {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    match (s.first(), s.last()) {
        (Some(&lo), Some(&hi)) => (s[s.len() / 2], lo, hi),
        _ => (f64::NAN, f64::NAN, f64::NAN),
    }
}

/// CPU time consumed by the calling thread (s).
fn thread_cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant of the platform.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return f64::NAN;
    }
    ts.tv_sec as f64 + 1e-9 * ts.tv_nsec as f64
}
