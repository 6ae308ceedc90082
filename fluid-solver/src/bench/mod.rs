//! `fluid-solver bench`: cost per cell and time step of the paper-resolution tank with the
//! ice hole (12 m × 1.5 m, h = 0.9 m, waves of case 1, dx = 0.01 m, 15 cells per wave
//! height in the free-surface band, dt = 0.0005 s), and its growth with the mesh size.

use crate::config::{IceConfig, TankConfig};
use crate::solver::SolveError;
use crate::tank;
use crate::waves::{Relaxation, WavesConfig};
use serde::{Deserialize, Serialize};

/// One timed run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Timing {
    /// Cells of the mesh.
    pub cells: usize,
    /// Timed steps (after the warm-up).
    pub steps: usize,
    /// Wall time per cell and step (µs).
    pub us_per_cell_step: f64,
    /// Pressure CG iterations per timed step, all correctors summed.
    pub pressure_iterations_mean: f64,
}

/// The case-1 tank with the ice at cell size `dx` (the band height scales with it).
pub fn tank_config(dx: f64) -> TankConfig {
    let scale = dx / 0.01;
    TankConfig {
        length: 12.0,
        height: 1.5,
        depth: 0.9,
        dx,
        dy_surface: 0.025 / 15.0 * scale,
        band_half_height: 0.03,
        cells_below: (30.0 / scale).round().max(4.0) as usize,
        cells_above: (20.0 / scale).round().max(4.0) as usize,
        grading: 10.0,
        dt: 0.0005,
        max_courant: None,
        max_interface_courant: None,
        still_water_line: true,
        end_time: 1.0,
        time_scheme: crate::solver::TimeScheme::Euler,
        alpha_subcycles: 1,
        pressure_correctors: crate::config::DEFAULT_TANK_CORRECTORS,
        pressure_tolerance: crate::config::DEFAULT_TANK_PRESSURE_TOLERANCE,
        flux_correction_tolerance: None,
        max_failed_steps: crate::solver::DEFAULT_MAX_FAILED_STEPS,
        ice: Some(IceConfig::paper(5.0)),
    }
}

/// CPU time of this process so far (s; user + system from /proc/self/stat, Linux), or
/// None where it is not available.
pub fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // fields after the parenthesised command name; utime and stime are fields 14 and 15
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    // USER_HZ is 100 on every Linux configuration in use
    Some(ticks / 100.0)
}

/// Times `steps` steps after `warmup` steps.
pub fn time_tank(dx: f64, warmup: usize, steps: usize) -> Result<Timing, SolveError> {
    let cfg = tank_config(dx);
    let mut s = tank::solver(&cfg);
    let mut relax = Relaxation::new(&s, &WavesConfig::case1(), cfg.depth);
    let mut its = 0;
    let mut t0 = std::time::Instant::now();
    let mut cpu0 = process_cpu_seconds();
    for k in 0..warmup + steps {
        if k == warmup {
            t0 = std::time::Instant::now();
            cpu0 = process_cpu_seconds();
            its = 0;
        }
        let r = s.step(cfg.dt)?;
        let t = s.state.time;
        relax.apply(&mut s, t, cfg.dt);
        its += r.pressure_iterations;
    }
    let el = t0.elapsed().as_secs_f64();
    let cells = s.mesh.n_cells;
    if let (Some(a), Some(b)) = (cpu0, process_cpu_seconds()) {
        // on a shared machine the wall time exceeds the CPU time this process got
        tracing::info!(
            cells,
            wall_s = el,
            cpu_s = b - a,
            cpu_us_per_cell_step = (b - a) * 1e6 / (cells * steps) as f64,
            threads = rayon::current_num_threads(),
            "bench: timed steps"
        );
    }
    Ok(Timing {
        cells,
        steps,
        us_per_cell_step: el * 1e6 / (cells * steps) as f64,
        pressure_iterations_mean: its as f64 / steps as f64,
    })
}

/// One point of the size scaling.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ScalingPoint {
    /// Cells of the mesh.
    pub cells: usize,
    /// Wall time per cell and step on all cores (µs).
    pub us_per_cell_step: f64,
}

/// The contents of `results/bench/fluid.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchReport {
    /// Cells of the paper-resolution tank (dx = 0.01 m).
    pub cells: usize,
    /// Timed steps of each run of it.
    pub steps: usize,
    /// Threads of the all-cores runs (the machine's available parallelism).
    pub threads: usize,
    /// Wall time per cell and step on 1 thread (µs).
    pub us_per_cell_step_1thread: f64,
    /// Wall time per cell and step on `threads` threads (µs).
    pub us_per_cell_step_all: f64,
    /// Pressure CG iterations per step of the all-cores run.
    pub pressure_iterations_mean: f64,
    /// Cost per cell and step against the mesh size, on all cores.
    pub scaling: Vec<ScalingPoint>,
    /// The same tank layout (still water) timed with interFoam in the same run (`--interfoam`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub interfoam: Option<PeerComparison>,
    /// With `--rounds N` > 1: the paper-resolution tank and the peer timed N times in turn
    /// (ours on 1 thread, on all cores, the peer on 1 and 2 ranks); the figures above are
    /// then the medians of the rounds, so that a drift of the host's speed during the run
    /// weighs less on them.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub rounds: Vec<Round>,
}

/// One round of `--rounds`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Round {
    /// Our wall time per cell and step on 1 thread (µs).
    pub us_per_cell_step_1thread: f64,
    /// Our wall time per cell and step on all cores (µs).
    pub us_per_cell_step_all: f64,
    /// interFoam's CPU time per cell and step on 1 rank (µs).
    pub interfoam_us_per_cell_step_1rank: f64,
    /// interFoam's CPU time of the master rank per cell and step on 2 ranks (µs).
    pub interfoam_us_per_cell_step_2ranks: f64,
    /// Ours on 1 thread over interFoam on 1 rank.
    pub ratio_1thread: f64,
    /// Ours on all cores over interFoam on 2 ranks.
    pub ratio_all: f64,
}

impl Round {
    fn new(one: f64, all: f64, peer: &PeerComparison) -> Round {
        Round {
            us_per_cell_step_1thread: one,
            us_per_cell_step_all: all,
            interfoam_us_per_cell_step_1rank: peer.timing.us_per_cell_step_1rank,
            interfoam_us_per_cell_step_2ranks: peer.timing.us_per_cell_step_2ranks,
            ratio_1thread: peer.ratio_1thread,
            ratio_all: peer.ratio_all,
        }
    }
}

/// The median (the mean of the middle two of an even count); NaN for none.
pub fn median(v: impl IntoIterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = v.into_iter().collect();
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// `rounds` rounds of ours against interFoam; the first reuses the figures `report` has.
/// Sets the report's figures and its peer comparison to the medians of the rounds.
pub fn rounds_with_interfoam(
    report: &mut BenchReport,
    opt: &BenchOptions,
    work: &std::path::Path,
    rounds: usize,
    mut after_round: impl FnMut(&BenchReport) -> Result<(), String>,
) -> Result<(), String> {
    let threads = report.threads;
    let mut peers = Vec::new();
    for k in 0..rounds.max(1) {
        let (one, all) = if k == 0 {
            (report.us_per_cell_step_1thread, report.us_per_cell_step_all)
        } else {
            let one = in_pool(1, || time_tank(0.01, opt.warmup, opt.steps))?;
            let all = in_pool(threads, || time_tank(0.01, opt.warmup, opt.steps))?;
            (one.us_per_cell_step, all.us_per_cell_step)
        };
        let peer = compare_with_interfoam(one, all, opt, work)?;
        tracing::info!(
            round = k + 1,
            us_1thread = one,
            us_all = all,
            us_1rank = peer.timing.us_per_cell_step_1rank,
            us_2ranks = peer.timing.us_per_cell_step_2ranks,
            ratio_1thread = peer.ratio_1thread,
            ratio_all = peer.ratio_all,
            "bench: interFoam on the same tank layout, still water (target ratio <= 0.5)"
        );
        if rounds == 1 {
            report.interfoam = Some(peer);
        } else {
            report.rounds.push(Round::new(one, all, &peer));
            peers.push(peer);
            let r = &report.rounds;
            report.us_per_cell_step_1thread = median(r.iter().map(|r| r.us_per_cell_step_1thread));
            report.us_per_cell_step_all = median(r.iter().map(|r| r.us_per_cell_step_all));
            let mut peer = peers.last().expect("a round").clone();
            let t = &mut peer.timing;
            t.us_per_cell_step_1rank = median(r.iter().map(|r| r.interfoam_us_per_cell_step_1rank));
            t.us_per_cell_step_2ranks =
                median(r.iter().map(|r| r.interfoam_us_per_cell_step_2ranks));
            t.wall_us_per_cell_step_1rank =
                median(peers.iter().map(|p| p.timing.wall_us_per_cell_step_1rank));
            t.wall_us_per_cell_step_2ranks =
                median(peers.iter().map(|p| p.timing.wall_us_per_cell_step_2ranks));
            peer.ratio_1thread = median(r.iter().map(|r| r.ratio_1thread));
            peer.ratio_all = median(r.iter().map(|r| r.ratio_all));
            report.interfoam = Some(peer);
        }
        after_round(report)?;
    }
    Ok(())
}

/// What `bench/interfoam/run.sh` measured (its JSON, field by field).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PeerTiming {
    /// The peer solver and its version.
    pub solver: String,
    /// Cells of the peer's mesh.
    pub cells: usize,
    /// Timed steps.
    pub steps: usize,
    /// CPU time of the (master) rank per cell and step (µs).
    pub us_per_cell_step_1rank: f64,
    /// The same on 2 ranks (µs).
    pub us_per_cell_step_2ranks: f64,
    /// Wall time per cell and step (µs; OpenFOAM's ClockTime has whole seconds).
    pub wall_us_per_cell_step_1rank: f64,
    /// The same on 2 ranks (µs).
    pub wall_us_per_cell_step_2ranks: f64,
    /// p_rgh iterations per timed step on 1 rank, all correctors (from the peer's log).
    pub pressure_iterations_mean: f64,
}

/// Our cost over the peer's, serially and with all cores (the target: at most 0.5).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PeerComparison {
    /// What the peer measured.
    pub timing: PeerTiming,
    /// Our wall time on 1 thread over the peer's CPU time on 1 rank.
    pub ratio_1thread: f64,
    /// Our wall time on all cores over the peer's CPU time on 2 ranks.
    pub ratio_all: f64,
}

/// Times the peer tank with interFoam (`fluid-solver/bench/interfoam/run.sh`, which writes
/// the case into `work`) over the same warm-up and timed steps, and compares.
pub fn compare_with_interfoam(
    us_1thread: f64,
    us_all: f64,
    opt: &BenchOptions,
    work: &std::path::Path,
) -> Result<PeerComparison, String> {
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("bench/interfoam/run.sh");
    let out = work.with_extension("json");
    let status = std::process::Command::new("bash")
        .arg(&script)
        .arg(work)
        .arg(opt.warmup.to_string())
        .arg(opt.steps.to_string())
        .arg(&out)
        .status()
        .map_err(|e| format!("cannot start {}: {e}", script.display()))?;
    if !status.success() {
        return Err(format!(
            "{} failed ({status}); its logs are in {}",
            script.display(),
            work.display()
        ));
    }
    let text =
        std::fs::read_to_string(&out).map_err(|e| format!("cannot read {}: {e}", out.display()))?;
    let timing: PeerTiming = serde_json::from_str(&text)
        .map_err(|e| format!("{}: not the peer's timing: {e}", out.display()))?;
    Ok(PeerComparison {
        ratio_1thread: us_1thread / timing.us_per_cell_step_1rank,
        ratio_all: us_all / timing.us_per_cell_step_2ranks,
        timing,
    })
}

/// Benchmark options.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchOptions {
    /// Warm-up steps (not timed).
    pub warmup: usize,
    /// Timed steps of the paper-resolution tank.
    pub steps: usize,
    /// Timed steps of each scaling size.
    pub scaling_steps: usize,
    /// Cell sizes of the scaling runs (m).
    pub scaling_dx: Vec<f64>,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions {
            warmup: 20,
            steps: 200,
            scaling_steps: 40,
            // about 20 k, 60 k, 180 k and 500 k cells
            scaling_dx: vec![0.0227, 0.0131, 0.0076, 0.00455],
        }
    }
}

/// Least-squares slope of log(cost per cell-step) against log(cells), plus one: the
/// exponent of the growth of the cost per step with the mesh size N.
pub fn growth_exponent(points: &[ScalingPoint]) -> f64 {
    let n = points.len() as f64;
    if points.len() < 2 {
        return f64::NAN;
    }
    let xs: Vec<f64> = points.iter().map(|p| (p.cells as f64).ln()).collect();
    let ys: Vec<f64> = points.iter().map(|p| p.us_per_cell_step.ln()).collect();
    let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx) * (x - mx)).sum();
    1.0 + sxy / sxx
}

fn in_pool<T: Send>(
    threads: usize,
    f: impl FnOnce() -> Result<T, SolveError> + Send,
) -> Result<T, String> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| format!("cannot start a pool of {threads} threads: {e}"))?;
    pool.install(f).map_err(|e| e.to_string())
}

/// Runs the benchmark: the paper-resolution tank on one thread and on all cores, then the
/// size scaling on all cores.
pub fn run(opt: &BenchOptions) -> Result<BenchReport, String> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let one = in_pool(1, || time_tank(0.01, opt.warmup, opt.steps))?;
    tracing::info!(
        cells = one.cells,
        us_per_cell_step = one.us_per_cell_step,
        pressure_iterations_mean = one.pressure_iterations_mean,
        "bench: 1 thread"
    );
    let all = in_pool(threads, || time_tank(0.01, opt.warmup, opt.steps))?;
    tracing::info!(
        threads,
        us_per_cell_step = all.us_per_cell_step,
        pressure_iterations_mean = all.pressure_iterations_mean,
        "bench: all threads"
    );
    let mut scaling = Vec::new();
    for &dx in &opt.scaling_dx {
        let t = in_pool(threads, || {
            time_tank(dx, opt.warmup.min(10), opt.scaling_steps)
        })?;
        tracing::info!(
            dx,
            cells = t.cells,
            us_per_cell_step = t.us_per_cell_step,
            pressure_iterations_mean = t.pressure_iterations_mean,
            "bench: scaling"
        );
        scaling.push(ScalingPoint {
            cells: t.cells,
            us_per_cell_step: t.us_per_cell_step,
        });
    }
    tracing::info!(
        exponent = growth_exponent(&scaling),
        "bench: cost per step grows as N^exponent (target <= 1.15)"
    );
    Ok(BenchReport {
        cells: all.cells,
        steps: all.steps,
        threads,
        us_per_cell_step_1thread: one.us_per_cell_step,
        us_per_cell_step_all: all.us_per_cell_step,
        pressure_iterations_mean: all.pressure_iterations_mean,
        scaling,
        interfoam: None,
        rounds: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_even_and_no_values() {
        assert_eq!(median([3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median([4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median([]).is_nan());
    }

    #[test]
    fn growth_exponent_of_a_power_law() {
        let p: Vec<ScalingPoint> = [1e4, 1e5, 1e6]
            .iter()
            .map(|&n: &f64| ScalingPoint {
                cells: n as usize,
                us_per_cell_step: 2.0 * n.powf(0.1),
            })
            .collect();
        assert!((growth_exponent(&p) - 1.1).abs() < 1e-9);
    }

    #[test]
    fn small_tank_times_a_few_steps() {
        let t = time_tank(0.1, 1, 2).unwrap();
        assert!(t.cells > 100 && t.steps == 2 && t.us_per_cell_step > 0.0);
        assert!(t.pressure_iterations_mean > 0.0);
    }
}
