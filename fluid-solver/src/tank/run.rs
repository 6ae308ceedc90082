//! Wave tank runs: relaxation-zone waves, wave gauges as CSV, and the tank verification
//! (wave height at two gauges, wavelength, reflection from the absorption zone).

use crate::config::TankConfig;
use crate::io::probes::{self, Column, PointProbe};
use crate::solver::{SolveError, Solver};
use crate::tank;
use crate::waves::{Relaxation, WavesConfig};
use serde::Deserialize;
use std::io::Write;
use std::path::Path;

/// A wave gauge: elevation from α integrated over the column at `x`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Gauge {
    /// Name (CSV column).
    pub name: String,
    /// Position along the tank (m).
    pub x: f64,
}

/// A point probe: U, the total pressure p and α of the cell that holds (x, y).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Point {
    /// Name (CSV columns `<name>_ux`, `<name>_uy`, `<name>_p`, `<name>_alpha`).
    pub name: String,
    /// Position along the tank (m).
    pub x: f64,
    /// Height above the tank bottom (m).
    pub y: f64,
}

/// `[probes]` of the case file.
///
/// ```toml
/// [probes]
/// gauges = [{ name = "gauge1", x = 3.0 }, { name = "gauge2", x = 8.0 }]
/// points = [{ name = "p1", x = 3.0, y = 0.85 }]   # U (m/s), total p (Pa) and α
/// ```
#[derive(Debug, Clone, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct ProbesConfig {
    /// Wave gauges; default none.
    #[serde(default)]
    pub gauges: Vec<Gauge>,
    /// Point probes of U and p; default none.
    #[serde(default)]
    pub points: Vec<Point>,
}

impl ProbesConfig {
    /// Every gauge and point inside a tank of `length` × `height` (m).
    pub fn validate(&self, length: f64, height: f64) -> Result<(), ipc_schema::case::CaseError> {
        use ipc_schema::case::require;
        let inside = format!("must lie inside the tank (0, {length})");
        for (k, g) in self.gauges.iter().enumerate() {
            let f = format!("probes.gauges[{k}].x");
            require(
                g.x.is_finite() && g.x > 0.0 && g.x < length,
                &f,
                g.x,
                &inside,
            )?;
        }
        for (k, p) in self.points.iter().enumerate() {
            let f = format!("probes.points[{k}].x");
            require(
                p.x.is_finite() && p.x > 0.0 && p.x < length,
                &f,
                p.x,
                &inside,
            )?;
            let f = format!("probes.points[{k}].y");
            let h = format!("must lie inside the tank (0, {height}) above the bottom");
            require(p.y.is_finite() && p.y > 0.0 && p.y < height, &f, p.y, &h)?;
        }
        Ok(())
    }
}

/// Point probes located on a mesh, and their CSV header.
pub struct Points(Vec<PointProbe>);

impl Points {
    /// Locates every point (validated to lie in the tank, so a cell holds it).
    pub fn new(s: &Solver, points: &[Point]) -> Points {
        let (xr, yr) = (probes::cell_ranges(s, 0), probes::cell_ranges(s, 1));
        Points(
            points
                .iter()
                .filter_map(|p| PointProbe::with_ranges(&xr, &yr, p.x, p.y))
                .collect(),
        )
    }

    /// `time,<name>_ux,<name>_uy,<name>_p,<name>_alpha,...`
    pub fn header(points: &[Point]) -> String {
        let mut h = String::from("time");
        for p in points {
            h.push_str(&format!(",{0}_ux,{0}_uy,{0}_p,{0}_alpha", p.name));
        }
        h
    }

    /// One CSV row at the solver's time.
    pub fn row(&self, s: &Solver) -> String {
        let p = s.pressure();
        let mut r = format!("{:.9e}", s.state.time);
        for pr in &self.0 {
            let [u, v, p, a] = pr.sample(s, &p);
            r.push_str(&format!(",{u:.9e},{v:.9e},{p:.9e},{a:.9e}"));
        }
        r
    }
}

/// Gauge time series.
#[derive(Debug, Clone, PartialEq)]
pub struct GaugeRecord {
    pub names: Vec<String>,
    pub x: Vec<f64>,
    pub time: Vec<f64>,
    /// `eta[k][g]` at time k, gauge g (m above the still-water level).
    pub eta: Vec<Vec<f64>>,
}

impl GaugeRecord {
    fn write_header(&self, w: &mut impl Write) -> std::io::Result<()> {
        writeln!(w, "time,{}", self.names.join(","))
    }

    fn write_row(&self, w: &mut impl Write, k: usize) -> std::io::Result<()> {
        let row: Vec<String> = self.eta[k].iter().map(|e| format!("{e:.9e}")).collect();
        writeln!(w, "{:.9e},{}", self.time[k], row.join(","))
    }

    /// Samples (t, η) of gauge `g` with t0 ≤ t < t1.
    pub fn window(&self, g: usize, t0: f64, t1: f64) -> Vec<(f64, f64)> {
        self.time
            .iter()
            .zip(&self.eta)
            .filter(|(t, _)| **t >= t0 && **t < t1)
            .map(|(t, e)| (*t, e[g]))
            .collect()
    }
}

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
    pub path: &'a Path,
    /// Of the case the run belongs to ([`crate::io::restart::fingerprint`] of its file).
    pub fingerprint: u64,
    /// Simulated time between checkpoints (s).
    pub every: f64,
    pub resume: bool,
}

/// What a tank run keeps besides the solver state, so that it can go on from a checkpoint.
#[derive(serde::Serialize, Deserialize)]
struct Progress {
    time: Vec<f64>,
    eta: Vec<Vec<f64>>,
    /// Point-probe CSV rows so far.
    point_rows: Vec<String>,
    dt: f64,
    steps: usize,
    p_its: usize,
    u_its: usize,
}

/// Runs the tank with waves until `cfg.end_time`, recording the gauges every step and
/// writing them to `csv` (header `time,<gauge names>`) as they come, and the point probes
/// to `points_csv` (header [`Points::header`]); with `checkpoints`, from the last one and
/// writing new ones.
pub fn run(
    cfg: &TankConfig,
    waves: &WavesConfig,
    gauges: &[Gauge],
    csv: Option<&Path>,
    points: &[Point],
    points_csv: Option<&Path>,
    checkpoints: Option<&Checkpoints>,
) -> Result<GaugeRecord, SolveError> {
    let mut s = tank::solver(cfg);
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
    let mut dt = cfg.dt;
    let mut steps = 0;
    let mut p_its = 0usize;
    let mut u_its = 0usize;
    let fail = |time: f64, cause: String| SolveError::Diverged {
        step: 0,
        time,
        cause,
    };
    if let Some(c) = checkpoints.filter(|c| c.resume && c.path.exists()) {
        let (state, p): (_, Progress) = crate::io::restart::read(c.path, &s, c.fingerprint)
            .map_err(|e| fail(0.0, format!("cannot resume: {e}")))?;
        s.restore_state(&state);
        (rec.time, rec.eta, point_rows) = (p.time, p.eta, p.point_rows);
        (dt, steps, p_its, u_its) = (p.dt, p.steps, p.p_its, p.u_its);
        tracing::info!(time = s.state.time, steps, file = %c.path.display(), "wave tank resumed");
    }
    let save = |s: &Solver, rec: &GaugeRecord, point_rows: &[String], p: [usize; 3], dt| {
        let Some(c) = checkpoints else { return Ok(()) };
        let progress = Progress {
            time: rec.time.clone(),
            eta: rec.eta.clone(),
            point_rows: point_rows.to_vec(),
            dt,
            steps: p[0],
            p_its: p[1],
            u_its: p[2],
        };
        crate::io::restart::write(c.path, s, c.fingerprint, &progress)
            .map_err(|e| fail(s.state.time, e.to_string()))
    };
    let io = |e: std::io::Error| fail(0.0, format!("cannot write the gauge file: {e}"));
    // the files start with the records so far (all of them after a resume)
    let mut file = match csv {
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
    let mut pfile = match points_csv {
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
    let dx_min = cfg.dy_surface.min(cfg.dx);
    let t0 = std::time::Instant::now();
    let every = checkpoints.map_or(f64::INFINITY, |c| c.every);
    let mut next_checkpoint = (s.state.time / every).floor() * every + every;
    while s.state.time < cfg.end_time - 1e-9 {
        if let Some(co) = cfg.max_courant {
            // the wave's own velocity bounds the first steps
            let vmax = std::f64::consts::PI * waves.height / waves.period;
            dt = s.adaptive_dt(dt, co, co * dx_min / vmax);
        }
        dt = dt.min(cfg.end_time - s.state.time);
        let r = s.step(dt);
        let r = match r {
            Ok(r) => r,
            Err(e) => {
                if let Some(f) = file.as_mut() {
                    let _ = f.flush();
                }
                if let Some(f) = pfile.as_mut() {
                    let _ = f.flush();
                }
                return Err(e);
            }
        };
        p_its += r.pressure_iterations;
        u_its += r.momentum_iterations;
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
            save(&s, &rec, &point_rows, [steps, p_its, u_its], dt)?;
            next_checkpoint += every;
        }
        if steps % 250 == 0 {
            tracing::info!(
                time = s.state.time,
                dt,
                courant = r.courant,
                p_iters_mean = p_its as f64 / steps as f64,
                u_sweeps_mean = u_its as f64 / steps as f64,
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
    // the end state too: a resumed finished run goes straight to its analysis
    save(&s, &rec, &point_rows, [steps, p_its, u_its], dt)?;
    Ok(rec)
}

/// First-harmonic complex amplitude Z = a + i b of `η ≈ a cos ωt + b sin ωt + c`: least
/// squares with each sample weighted by its share of the time, (t₊ − t₋)/2, so that the
/// fit is that of the signal over the window and not of where the samples crowd. The
/// adaptive step clusters them by wave phase (1.3–2.8 ms within a period on the
/// paper-resolution case-1 tank), and with equal weights the wave's harmonics then leak
/// into the first: H there read 0.45 % high (1.0339 against 1.0293 of the target).
pub fn complex_amplitude(samples: &[(f64, f64)], omega: f64) -> (f64, f64) {
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut r = nalgebra::Vector3::<f64>::zeros();
    let n = samples.len();
    for (k, &(t, y)) in samples.iter().enumerate() {
        let (before, after) = (
            samples[k.saturating_sub(1)].0,
            samples[(k + 1).min(n - 1)].0,
        );
        let w = 0.5 * (after - before);
        let v = nalgebra::Vector3::new((omega * t).cos(), (omega * t).sin(), 1.0);
        m += w * v * v.transpose();
        r += w * v * y;
    }
    match m.lu().solve(&r) {
        Some(x) => (x[0], x[1]),
        None => (f64::NAN, f64::NAN),
    }
}

/// Tank verification figures.
#[derive(Debug, Clone, PartialEq)]
pub struct TankCheck {
    pub h_gauge1: f64,
    pub h_gauge2: f64,
    pub wavelength: f64,
    pub wavelength_theory: f64,
    pub reflection: f64,
}

/// Analyses the record: gauges 0 and 1 are gauge1 and gauge2, gauges 2.. an array with
/// spacing below λ/2 between them (for the phase slope and the incident/reflected split,
/// least squares on Z(x) = a_I e^{ikx} + a_R e^{−ikx}).
pub fn analyse(rec: &GaugeRecord, omega: f64, k_theory: f64, t0: f64) -> TankCheck {
    analyse_window(rec, omega, k_theory, t0, f64::INFINITY)
}

/// [`analyse`] on the samples with t0 ≤ t < t1.
pub fn analyse_window(rec: &GaugeRecord, omega: f64, k_theory: f64, t0: f64, t1: f64) -> TankCheck {
    let z: Vec<(f64, f64)> = (0..rec.names.len())
        .map(|g| complex_amplitude(&rec.window(g, t0, t1), omega))
        .collect();
    let h = |g: usize| 2.0 * z[g].0.hypot(z[g].1);
    // phase slope over the array: η ~ cos(kx − ωt) → Z = A e^{ikx}, arg Z grows with k x
    let arr: Vec<usize> = (2..rec.names.len()).collect();
    let mut ph: Vec<(f64, f64)> = Vec::new();
    let mut last = 0.0;
    for (j, &g) in arr.iter().enumerate() {
        let mut p = z[g].1.atan2(z[g].0);
        if j > 0 {
            while p - last > std::f64::consts::PI {
                p -= 2.0 * std::f64::consts::PI;
            }
            while p - last < -std::f64::consts::PI {
                p += 2.0 * std::f64::consts::PI;
            }
        }
        last = p;
        ph.push((rec.x[g], p));
    }
    let n = ph.len() as f64;
    let (sx, sy) = ph.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (mx, my) = (sx / n, sy / n);
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for p in &ph {
        sxy += (p.0 - mx) * (p.1 - my);
        sxx += (p.0 - mx) * (p.0 - mx);
    }
    let k_meas = sxy / sxx;
    // incident / reflected split with the theoretical k
    let mut a = nalgebra::DMatrix::<f64>::zeros(2 * arr.len(), 4);
    let mut b = nalgebra::DVector::<f64>::zeros(2 * arr.len());
    for (j, &g) in arr.iter().enumerate() {
        let (c, s) = ((k_theory * rec.x[g]).cos(), (k_theory * rec.x[g]).sin());
        // (aI_re + i aI_im)(c + i s) + (aR_re + i aR_im)(c − i s)
        a[(2 * j, 0)] = c;
        a[(2 * j, 1)] = -s;
        a[(2 * j, 2)] = c;
        a[(2 * j, 3)] = s;
        a[(2 * j + 1, 0)] = s;
        a[(2 * j + 1, 1)] = c;
        a[(2 * j + 1, 2)] = -s;
        a[(2 * j + 1, 3)] = c;
        b[2 * j] = z[g].0;
        b[2 * j + 1] = z[g].1;
    }
    let ata = a.transpose() * &a;
    let atb = a.transpose() * &b;
    let sol = ata.lu().solve(&atb);
    let reflection = sol
        .map(|x| x[2].hypot(x[3]) / x[0].hypot(x[1]))
        .unwrap_or(f64::NAN);
    TankCheck {
        h_gauge1: h(0),
        h_gauge2: h(1),
        wavelength: 2.0 * std::f64::consts::PI / k_meas,
        wavelength_theory: 2.0 * std::f64::consts::PI / k_theory,
        reflection,
    }
}

/// Gauges of the verification: gauge1 1 m after the generation zone, gauge2 1 m before the
/// absorption zone, and an array λ/8 apart from gauge1 to gauge2 (phase slope over several
/// wavelengths, and the incident/reflected separation: at λ/4 a right-going component of
/// wavenumber 3k would read as a reflected one, e^{3ikx_j} = e^{−ikx_j}).
pub fn verification_gauges(waves: &WavesConfig, wavelength: f64) -> Vec<Gauge> {
    let g1 = waves.generation_zone[1] + 1.0;
    let g2 = waves.absorption_zone[0] - 1.0;
    let mut g = vec![
        Gauge {
            name: "gauge1".into(),
            x: g1,
        },
        Gauge {
            name: "gauge2".into(),
            x: g2,
        },
    ];
    let n = ((g2 - g1) / (0.125 * wavelength)).floor() as usize;
    for j in 0..=n {
        g.push(Gauge {
            name: format!("array{j}"),
            x: g1 + j as f64 * 0.125 * wavelength,
        });
    }
    g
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
            end_time: 0.4,
            time_scheme: "backward".into(),
            alpha_subcycles: 1,
            pressure_tolerance: 1e-13,
            ice: None,
        };
        let waves = WavesConfig {
            height: 0.01,
            ramp_time: Some(0.8),
            generation_zone: [0.0, 0.8],
            absorption_zone: [2.0, 3.0],
            ..crate::bench::waves_config()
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
        let dir = std::env::temp_dir().join(format!("fsi-tank-resume-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (mut cfg, waves, gauges, points) = small_tank();
        let (csv, pcsv) = (dir.join("g.csv"), dir.join("p.csv"));
        let run = |cfg: &TankConfig, ck: Option<&Checkpoints>| {
            run(cfg, &waves, &gauges, Some(&csv), &points, Some(&pcsv), ck).unwrap()
        };
        let straight = run(&cfg, None);
        let straight_csv = std::fs::read_to_string(&csv).unwrap();
        let straight_points = std::fs::read_to_string(&pcsv).unwrap();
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
        // a restart file of another case is refused by name
        ck.fingerprint = 8;
        let e = super::run(&cfg, &waves, &gauges, None, &points, None, Some(&ck)).unwrap_err();
        assert!(
            e.to_string()
                .contains("case fingerprint = 7, this run has 8"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn first_harmonic_ignores_where_the_samples_crowd() {
        // a wave with a 10 % second harmonic, sampled three times as densely near its crests
        // as near its troughs (as the adaptive step does)
        let w = 2.0 * std::f64::consts::PI / 0.8;
        let eta = |t: f64| 0.0125 * (w * t).cos() + 0.00125 * (2.0 * w * t).cos();
        let (mut t, mut samples) = (0.0, Vec::new());
        while t < 3.2 {
            samples.push((t, eta(t)));
            t += 0.001 * (2.0 - (w * t).cos());
        }
        let (a, b) = complex_amplitude(&samples, w);
        assert!((a.hypot(b) / 0.0125 - 1.0).abs() < 1e-4, "{a} {b}");
    }

    #[test]
    fn analysis_recovers_incident_and_reflected_waves() {
        let (k, w) = (2.0 * std::f64::consts::PI, 7.85);
        let xs: Vec<f64> = [3.0, 8.0]
            .into_iter()
            .chain((0..8).map(|j| 8.0 - (7 - j) as f64 / 8.0))
            .collect();
        let mut rec = GaugeRecord {
            names: (0..xs.len()).map(|j| format!("g{j}")).collect(),
            x: xs.clone(),
            time: Vec::new(),
            eta: Vec::new(),
        };
        for n in 0..2000 {
            let t = n as f64 * 0.002;
            rec.time.push(t);
            rec.eta.push(
                xs.iter()
                    .map(|&x| {
                        0.0125 * (k * x - w * t).cos() + 0.0005 * (-k * x - w * t + 0.3).cos()
                    })
                    .collect(),
            );
        }
        let c = analyse(&rec, w, k, 0.0);
        assert!((c.reflection - 0.04).abs() < 1e-6, "{c:?}");
        assert!((c.wavelength - 1.0).abs() < 0.02, "{c:?}");
        assert!((c.h_gauge1 / 0.025 - 1.0).abs() < 0.05, "{c:?}");
    }
}
