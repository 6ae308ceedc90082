//! Wave tank runs: relaxation-zone waves, the wave gauges and point probes as CSV, and
//! checkpoints to go on from.

use crate::config::TankConfig;
use crate::config::probes::{Gauge, Point};
use crate::io::probes::{self, Column, GaugeRecord, Points};
use crate::solver::{SolveError, Solver};
use crate::tank;
use crate::waves::{Relaxation, WavesConfig};
use serde::Deserialize;
use std::io::Write;
use std::path::Path;

/// Precomputed gauge columns.
struct Columns(Vec<Column>);

impl Columns {
    fn new(s: &Solver, xs: &[f64]) -> Columns {
        let ranges = probes::cell_ranges(s, 0);
        Columns(
            xs.iter()
                .map(|&x| Column::with_ranges(s, &ranges, x, None))
                .collect(),
        )
    }

    fn eta(&self, s: &Solver, depth: f64) -> Vec<f64> {
        self.0.iter().map(|col| col.water(s) - depth).collect()
    }
}

/// Checkpoints of a tank run: a restart file ([`crate::io::restart`]) written every `every`
/// simulated seconds and at the end, and read at the start if `resume` is set and the file
/// exists.
pub struct Checkpoints<'a> {
    /// The restart file.
    pub path: &'a Path,
    /// Of the case the run belongs to ([`crate::io::restart::fingerprint`] of its file).
    pub fingerprint: u64,
    /// Simulated time between checkpoints (s).
    pub every: f64,
    /// Start from the restart file if it exists.
    pub resume: bool,
}

/// What a tank run keeps besides the solver state, so that it can go on from a checkpoint.
#[derive(serde::Serialize, Deserialize)]
struct Progress {
    time: Vec<f64>,
    eta: Vec<Vec<f64>>,
    /// Point-probe CSV rows so far.
    point_rows: Vec<String>,
    /// Step-history CSV rows so far ([`STEPS_HEADER`]).
    step_rows: Vec<String>,
    dt: f64,
    steps: usize,
    p_its: usize,
    u_its: usize,
    /// Steps with failed linear solves so far.
    failed_steps: usize,
}

/// The files a tank run writes as it goes, row by row (each optional).
#[derive(Debug, Clone, Copy, Default)]
pub struct Outputs<'a> {
    /// The gauges: `time,<gauge names>`, free-surface elevation (m).
    pub gauges: Option<&'a Path>,
    /// The point probes: [`Points::header`] (written only with points).
    pub points: Option<&'a Path>,
    /// The step history: [`STEPS_HEADER`].
    pub steps: Option<&'a Path>,
}

/// Header of the step history of a tank run: per step its end time and length, Courant
/// number, α range, pressure iterations (all correctors), momentum sweeps (both
/// components), flux-correction iterations (0: the mesh did not move), and the linear
/// solves that stopped short of their tolerance ([`crate::solver::StepReport::failed_solves`]).
pub const STEPS_HEADER: &str = "time,dt,courant,alpha_min,alpha_max,pressure_iterations,\
                                momentum_iterations,flux_correction_iterations,failed_solves";

fn step_row(time: f64, r: &crate::solver::StepReport) -> String {
    format!(
        "{time:.9e},{:.9e},{:.6e},{:.9e},{:.9e},{},{},{},{}",
        r.dt,
        r.courant,
        r.alpha_min,
        r.alpha_max,
        r.pressure_iterations,
        r.momentum_iterations,
        r.flux_correction_iterations,
        r.failed_solves
    )
}

/// Runs the tank with waves until `cfg.end_time`, recording the gauges every step and
/// writing them, the point probes and the step history to `out` as they come; with
/// `checkpoints`, from the last one and writing new ones. A run stopped by failed linear
/// solves ([`SolveError::FailedSolves`]) keeps its files up to the step before.
pub fn run(
    cfg: &TankConfig,
    waves: &WavesConfig,
    gauges: &[Gauge],
    points: &[Point],
    out: Outputs,
    checkpoints: Option<&Checkpoints>,
) -> Result<GaugeRecord, SolveError> {
    run_solver(
        tank::solver(cfg),
        cfg,
        waves,
        gauges,
        points,
        out,
        checkpoints,
    )
}

/// [`run`] with the tank's solver `s` ([`tank::solver`] of `cfg`, its settings changed in
/// tests).
fn run_solver(
    mut s: Solver,
    cfg: &TankConfig,
    waves: &WavesConfig,
    gauges: &[Gauge],
    points: &[Point],
    out: Outputs,
    checkpoints: Option<&Checkpoints>,
) -> Result<GaugeRecord, SolveError> {
    let mut relax = Relaxation::new(&s, waves, cfg.depth);
    let xs: Vec<f64> = gauges.iter().map(|g| g.x).collect();
    let cols = Columns::new(&s, &xs);
    let probes = Points::new(&s, points);
    let mut rec = GaugeRecord {
        names: gauges.iter().map(|g| g.name.clone()).collect(),
        x: xs,
        time: vec![0.0],
        eta: vec![cols.eta(&s, cfg.depth)],
    };
    let mut point_rows = if points.is_empty() {
        Vec::new()
    } else {
        vec![probes.row(&s)]
    };
    let mut step_rows = Vec::new();
    let mut dt = cfg.dt;
    let mut steps = 0;
    let mut p_its = 0usize;
    let mut u_its = 0usize;
    let mut failed_steps = 0usize;
    let fail = |time: f64, cause: String| SolveError::Diverged {
        step: 0,
        time,
        cause,
    };
    if let Some(c) = checkpoints.filter(|c| c.resume && c.path.exists()) {
        let (state, p): (_, Progress) = crate::io::restart::read(c.path, &s, c.fingerprint)
            .map_err(|e| fail(0.0, format!("cannot resume: {e}")))?;
        s.restore_state(&state);
        (rec.time, rec.eta) = (p.time, p.eta);
        (point_rows, step_rows) = (p.point_rows, p.step_rows);
        (dt, steps, p_its, u_its) = (p.dt, p.steps, p.p_its, p.u_its);
        failed_steps = p.failed_steps;
        tracing::info!(time = s.state.time, steps, file = %c.path.display(), "wave tank resumed");
    }
    let save = |s: &Solver, rec: &GaugeRecord, rows: [&[String]; 2], p: [usize; 4], dt| {
        let Some(c) = checkpoints else { return Ok(()) };
        let progress = Progress {
            time: rec.time.clone(),
            eta: rec.eta.clone(),
            point_rows: rows[0].to_vec(),
            step_rows: rows[1].to_vec(),
            dt,
            steps: p[0],
            p_its: p[1],
            u_its: p[2],
            failed_steps: p[3],
        };
        crate::io::restart::write(c.path, s, c.fingerprint, &progress)
            .map_err(|e| fail(s.state.time, e.to_string()))
    };
    let io = |e: std::io::Error| fail(0.0, format!("cannot write the gauge file: {e}"));
    let io_steps = |e: std::io::Error| fail(0.0, format!("cannot write the step history: {e}"));
    // the files start with the records so far (all of them after a resume)
    let mut file = match out.gauges {
        Some(p) => {
            if let Some(d) = p.parent() {
                std::fs::create_dir_all(d).map_err(io)?;
            }
            let mut f = std::io::BufWriter::new(std::fs::File::create(p).map_err(io)?);
            rec.write_header(&mut f).map_err(io)?;
            for k in 0..rec.time.len() {
                rec.write_row(&mut f, k).map_err(io)?;
            }
            Some(f)
        }
        None => None,
    };
    let mut pfile = match out.points {
        Some(p) if !points.is_empty() => {
            let mut f = std::io::BufWriter::new(std::fs::File::create(p).map_err(io)?);
            writeln!(f, "{}", Points::header(points)).map_err(io)?;
            for r in &point_rows {
                writeln!(f, "{r}").map_err(io)?;
            }
            Some(f)
        }
        _ => None,
    };
    let mut sfile = match out.steps {
        Some(p) => {
            let mut f = std::io::BufWriter::new(std::fs::File::create(p).map_err(io_steps)?);
            writeln!(f, "{STEPS_HEADER}").map_err(io_steps)?;
            for r in &step_rows {
                writeln!(f, "{r}").map_err(io_steps)?;
            }
            Some(f)
        }
        None => None,
    };
    let dx_min = cfg.dy_surface.min(cfg.dx);
    let t0 = std::time::Instant::now();
    let every = checkpoints.map_or(f64::INFINITY, |c| c.every);
    let mut next_checkpoint = (s.state.time / every).floor() * every + every;
    while s.state.time < cfg.end_time - 1e-9 {
        if let Some(co) = cfg.max_courant {
            // the wave's own velocity bounds the first steps
            let vmax = std::f64::consts::PI * waves.height / waves.period;
            dt = s.adaptive_dt(dt, co, cfg.max_interface_courant, co * dx_min / vmax);
        }
        dt = dt.min(cfg.end_time - s.state.time);
        let r = s.step(dt);
        let r = match r {
            Ok(r) => r,
            Err(e) => {
                // best effort: the solver's error is the one to report
                for f in [file.as_mut(), pfile.as_mut(), sfile.as_mut()]
                    .into_iter()
                    .flatten()
                {
                    if let Err(fe) = f.flush() {
                        tracing::warn!("cannot flush a wave tank output: {fe}");
                    }
                }
                return Err(e);
            }
        };
        p_its += r.pressure_iterations;
        u_its += r.momentum_iterations;
        failed_steps += usize::from(r.failed_solves > 0);
        step_rows.push(step_row(s.state.time, &r));
        if let Some(f) = sfile.as_mut() {
            writeln!(f, "{}", step_rows[step_rows.len() - 1]).map_err(io_steps)?;
        }
        let t_now = s.state.time;
        relax.apply(&mut s, t_now, dt);
        steps += 1;
        rec.time.push(s.state.time);
        rec.eta.push(cols.eta(&s, cfg.depth));
        if let Some(f) = file.as_mut() {
            rec.write_row(f, rec.time.len() - 1).map_err(io)?;
        }
        if !points.is_empty() {
            point_rows.push(probes.row(&s));
            if let Some(f) = pfile.as_mut() {
                writeln!(f, "{}", point_rows[point_rows.len() - 1]).map_err(io)?;
            }
        }
        if s.state.time >= next_checkpoint - 1e-9 {
            save(
                &s,
                &rec,
                [&point_rows, &step_rows],
                [steps, p_its, u_its, failed_steps],
                dt,
            )?;
            next_checkpoint += every;
        }
        if steps % 250 == 0 {
            tracing::info!(
                time = s.state.time,
                dt,
                courant = r.courant,
                p_iters_mean = p_its as f64 / steps as f64,
                u_sweeps_mean = u_its as f64 / steps as f64,
                failed_steps,
                wall_s = t0.elapsed().as_secs_f64(),
                "wave tank"
            );
        }
    }
    if let Some(mut f) = file {
        f.flush().map_err(io)?;
    }
    if let Some(mut f) = pfile {
        f.flush().map_err(io)?;
    }
    if let Some(mut f) = sfile {
        f.flush().map_err(io_steps)?;
    }
    if failed_steps > 0 {
        tracing::warn!(
            failed_steps,
            steps,
            "wave tank: steps with linear solves short of their tolerance"
        );
    }
    // the end state too: a resumed finished run goes straight to its analysis
    save(
        &s,
        &rec,
        [&point_rows, &step_rows],
        [steps, p_its, u_its, failed_steps],
        dt,
    )?;
    Ok(rec)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3 m tank with case-1-like waves, coarse, fixed steps, BDF2.
    fn small_tank() -> (TankConfig, WavesConfig, Vec<Gauge>, Vec<Point>) {
        let cfg = TankConfig {
            length: 3.0,
            height: 0.5,
            depth: 0.3,
            dx: 0.05,
            dy_surface: 0.005,
            band_half_height: 0.02,
            cells_below: 6,
            cells_above: 5,
            grading: 4.0,
            dt: 0.01,
            max_courant: None,
            max_interface_courant: None,
            still_water_line: true,
            end_time: 0.4,
            time_scheme: crate::solver::TimeScheme::Backward,
            alpha_subcycles: 1,
            pressure_correctors: crate::config::DEFAULT_TANK_CORRECTORS,
            pressure_tolerance: 1e-13,
            flux_correction_tolerance: None,
            max_failed_steps: crate::solver::DEFAULT_MAX_FAILED_STEPS,
            ice: None,
        };
        let waves = WavesConfig {
            height: 0.01,
            ramp_time: Some(0.8),
            generation_zone: [0.0, 0.8],
            absorption_zone: [2.0, 3.0],
            ..WavesConfig::case1()
        };
        let gauges = vec![Gauge {
            name: "g".into(),
            x: 0.85,
        }];
        let points = vec![Point {
            name: "p".into(),
            x: 1.2,
            y: 0.2,
        }];
        (cfg, waves, gauges, points)
    }

    #[test]
    fn a_run_resumed_from_its_checkpoint_ends_as_the_straight_run() {
        let dir_tmp = tempfile::tempdir().expect("a temporary folder");
        let dir = dir_tmp.path().to_path_buf();
        std::fs::create_dir_all(&dir).unwrap();
        let (mut cfg, waves, gauges, points) = small_tank();
        let (csv, pcsv, scsv) = (dir.join("g.csv"), dir.join("p.csv"), dir.join("s.csv"));
        let out = Outputs {
            gauges: Some(&csv),
            points: Some(&pcsv),
            steps: Some(&scsv),
        };
        let run = |cfg: &TankConfig, ck: Option<&Checkpoints>| {
            run(cfg, &waves, &gauges, &points, out, ck).unwrap()
        };
        let straight = run(&cfg, None);
        let straight_csv = std::fs::read_to_string(&csv).unwrap();
        let straight_points = std::fs::read_to_string(&pcsv).unwrap();
        let straight_steps = std::fs::read_to_string(&scsv).unwrap();
        assert!(straight_steps.starts_with("time,dt,courant,"));
        assert!(
            straight_steps
                .lines()
                .skip(1)
                .all(|l| l.ends_with(",0") && l.split(',').count() == 9),
            "no failed solves: {straight_steps}"
        );
        // stopped at 0.25 s (checkpoints every 0.1 s and at the end), then resumed to 0.4 s:
        // the same steps but for round-off in the times (0.25 is reached exactly)
        let path = dir.join("r.bin");
        let mut ck = Checkpoints {
            path: &path,
            fingerprint: 7,
            every: 0.1,
            resume: false,
        };
        cfg.end_time = 0.25;
        run(&cfg, Some(&ck));
        cfg.end_time = 0.4;
        ck.resume = true;
        let resumed = run(&cfg, Some(&ck));
        assert_eq!(resumed.time.len(), straight.time.len());
        let big = straight.eta.iter().fold(0.0f64, |m, e| m.max(e[0].abs()));
        assert!(big > 5e-5, "the waves reach the gauge: {big}");
        for k in 0..resumed.time.len() {
            let (a, b) = (resumed.eta[k][0], straight.eta[k][0]);
            assert!((resumed.time[k] - straight.time[k]).abs() < 1e-12);
            assert!((a - b).abs() <= 1e-9 * big, "step {k}: {a} {b}");
        }
        let lines = |s: &str| s.lines().count();
        assert_eq!(
            lines(&std::fs::read_to_string(&csv).unwrap()),
            lines(&straight_csv)
        );
        assert_eq!(
            lines(&std::fs::read_to_string(&pcsv).unwrap()),
            lines(&straight_points)
        );
        assert_eq!(
            lines(&std::fs::read_to_string(&scsv).unwrap()),
            lines(&straight_steps)
        );
        assert_eq!(lines(&straight_steps), straight.time.len());
        // a restart file of another case is refused by name
        ck.fingerprint = 8;
        let no_files = Outputs::default();
        let e = super::run(&cfg, &waves, &gauges, &points, no_files, Some(&ck)).unwrap_err();
        assert!(
            e.to_string()
                .contains("case fingerprint = 7, this run has 8"),
            "{e}"
        );
    }

    /// Pressure solves of one iteration on a stirred tank stop short of their tolerance:
    /// every step's are counted in the step history, and the run stops with an error naming
    /// the limit in the step after `max_failed_steps`, its files kept up to the step before.
    #[test]
    fn failed_solves_are_written_and_stop_the_run_past_the_limit() {
        let dir_tmp = tempfile::tempdir().expect("a temporary folder");
        let dir = dir_tmp.path().to_path_buf();
        std::fs::create_dir_all(&dir).unwrap();
        let (mut cfg, waves, gauges, points) = small_tank();
        // 150 x 19 cells: the pressure's AMG has two levels (one would solve exactly)
        cfg.dx = 0.02;
        cfg.max_failed_steps = 3;
        let mut s = tank::solver(&cfg);
        s.settings.p_max_iterations = 1;
        let xs = s.mesh.cell_centres.clone();
        for (u, x) in s.state.u.iter_mut().zip(&xs) {
            *u = [0.02 * (3.0 * x[0]).sin(), 0.01 * (5.0 * x[1]).cos()];
        }
        let scsv = dir.join("s.csv");
        let out = Outputs {
            steps: Some(&scsv),
            ..Outputs::default()
        };
        let e = run_solver(s, &cfg, &waves, &gauges, &points, out, None).unwrap_err();
        let SolveError::FailedSolves {
            step,
            steps,
            limit,
            worst,
            ..
        } = &e
        else {
            panic!("{e}");
        };
        assert_eq!((*step, *steps, *limit), (4, 4, 3), "{e}");
        assert_eq!(worst.solver, "pressure", "{e}");
        assert!(worst.residual > worst.tolerance, "{e}");
        let text = e.to_string();
        assert!(
            text.starts_with("step 4, time ")
                && text.contains("in 4 successive steps, more than the 3 allowed")
                && text.contains("fluid.tank.max_failed_steps")
                && text.contains("pressure solve stopped after 1 iterations"),
            "{text}"
        );
        let steps_csv = std::fs::read_to_string(&scsv).unwrap();
        let rows: Vec<&str> = steps_csv.lines().skip(1).collect();
        assert_eq!(rows.len(), 3, "{steps_csv}");
        for r in rows {
            let failed: usize = r.rsplit(',').next().unwrap().parse().unwrap();
            assert!(failed >= 1, "{r}");
        }
    }
}
