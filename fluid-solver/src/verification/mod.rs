//! `fluid-solver verify`: the verification cases, each writing its entries to
//! the report as soon as it is done; the command fails (non-zero exit, a table of the
//! failing entries) when any entry is outside its tolerance
//! ([`ipc_schema::report::Verdict`]).
//!
//! The tolerances are the fluid's acceptance criteria (the table below) unless a line says
//! otherwise; "reported" entries carry no tolerance (`pass: null`).
//!
//! | case | quantity | reference (source) | tolerance |
//! |---|---|---|---|
//! | `cavity_re<Re>` | `max_dev_u`, `max_dev_v` | 0: largest deviation from Ghia, Ghia & Shin (1982) | absolute 0.02 (lid speed 1) |
//! | | `u_at_y=<y>`, `v_at_x=<x>` | Ghia et al. Tables I, II (Re 100, 1000) | absolute 0.02 (the same criterion point by point) |
//! | | `steady_residual` | – | reported |
//! | `dam_break` | `front_at_T=<T>` (T ≤ 3) | Martin & Moyce (1952), n² = 2, at T − `time_shift` | relative 5 % |
//! | | `front_unshifted_at_T=<T>` | the same, no shift | shown beside it, not judged |
//! | | `volume_drift`, `alpha_min`, `alpha_max` | 0, 0, 1 (exact) | absolute 1e-12, 1e-6, 1e-6 (the unit test's bounds) |
//! | `still_water` | `max_speed` | 0 (exact) | absolute 1e-3 m/s |
//! | | `volume_drift` | 0 | absolute 1e-10 |
//! | | `alpha_min`, `alpha_max` | 0, 1 | absolute 1e-6 |
//! | | `buoyancy_balance`, `buoyancy_balance_error` | exact two-phase hydrostatics, 0 | absolute 1e-4 |
//! | `tank_case01`, `tank_case19` | `H_gauge1`, `H_gauge2` | the target wave height | relative 3 % |
//! | | `wavelength` | linear dispersion relation | relative 1 % |
//! | | `reflection` | 0 | absolute 0.03 |
//! | `moving_mesh_gcl` | `max_speed`, `alpha_change` | 0 (exact) | absolute 1e-10 m/s, 1e-12 |
//! | | `max_scl_error` | 0 (exact) | absolute 64 ε n² (round-off of swept volumes from O(1) coordinates relative to a cell of 1/n²: 1.5e-11 on 32 × 32) |
//! | `forced_heave` | `force_amplitude` | hydrostatic ρ g L A | shown beside it, not judged (the acceptance asks it "compared with") |
//! | | `radiated_asymmetry` | 0 | absolute 0.02 |
//! | | `volume_drift` | 0 | absolute 1e-10 (the unit test's bound) |
//!
//! The cavity runs at any Reynolds number its case file gives (`fluid-solver run`): at
//! Ghia's Re (100, 1000 in `data/ghia_1982.json`) compared, at any other Re its profiles
//! at Ghia's points are reported without reference.

pub mod cavity;
pub mod dam_break;
pub mod forced_heave;
pub mod gcl;
pub mod harmonic;
pub mod still_water;
pub mod tank_waves;
pub mod turek_hron;

use crate::config;
use crate::config::probes::ProbesConfig;
use crate::tank;
use crate::waves;
use cavity::CavityRun;
use ipc_schema::report::{Entry, Tolerance, VerifyReport};
use std::path::{Path, PathBuf};

/// Error of a verification or case run, with a message for the user.
pub type RunError = String;

/// How far α may leave [0, 1] (acceptance): `alpha_min` within this of 0 and
/// `alpha_max` of 1.
pub const ALPHA_BOUND: f64 = 1e-6;

/// The name of a case: its folder's.
fn case_name(case_file: &Path, default: &str) -> String {
    case_file
        .parent()
        .and_then(|d| d.file_name())
        .map_or(default.into(), |n| n.to_string_lossy().into_owned())
}

fn case_file(path: &Path) -> PathBuf {
    if path.is_dir() {
        path.join("case.toml")
    } else {
        path.to_path_buf()
    }
}

/// The cavity entries at one Reynolds number: compared with Ghia et al. where they tabulate
/// this Re, otherwise the profiles at Ghia's points reported without reference.
pub fn cavity_entries(
    cfg: &config::CavityConfig,
    report: &mut VerifyReport,
) -> Result<(), RunError> {
    let re = cfg.reynolds;
    let reference = cavity::ghia(re);
    if reference.is_none() {
        tracing::warn!(
            "fluid.cavity.reynolds = {re}: Ghia et al. are tabulated here for Re = 100 and 1000 \
             only; the profiles at their points are reported without reference"
        );
    }
    let points = reference
        .clone()
        .or_else(cavity::ghia_points)
        .ok_or("the Ghia et al. data (fluid-solver/data/ghia_1982.json) cannot be read")?;
    let run = CavityRun {
        reynolds: re,
        cells: cfg.cells,
        dt: cfg.dt,
        t_max: cfg.t_max,
        steady_tol: cfg.steady_tol,
    };
    let t0 = std::time::Instant::now();
    let r = cavity::run(&run, &points).map_err(|e| e.to_string())?;
    tracing::info!(
        re,
        cells = cfg.cells,
        steps = r.steps,
        time = r.time,
        residual = r.residual,
        wall_s = t0.elapsed().as_secs_f64(),
        "cavity done"
    );
    let case = cavity::case_name(re);
    let push = |rep: &mut VerifyReport, e: Entry| rep.push(e).map_err(|e| e.to_string());
    // acceptance: max_dev_u and max_dev_v at most 0.02 (lid speed 1); each profile point then
    // lies within 0.02 of Ghia's value
    let tol = Tolerance::Absolute(cavity::MAX_DEVIATION);
    let compared = reference.is_some();
    if compared {
        push(
            report,
            Entry::checked(&case, "max_dev_u", r.max_dev_u, 0.0, "-", tol),
        )?;
        push(
            report,
            Entry::checked(&case, "max_dev_v", r.max_dev_v, 0.0, "-", tol),
        )?;
    }
    push(
        report,
        Entry::reported(&case, "steady_residual", r.residual, "1/s"),
    )?;
    let point = |q: String, v: f64, g: f64| {
        let e = Entry::new(&case, q, v, compared.then_some(g), "-");
        if compared { e.within(tol) } else { e }
    };
    for (y, v, g) in &r.u_at_y {
        push(report, point(format!("u_at_y={y}"), *v, *g))?;
    }
    for (x, v, g) in &r.v_at_x {
        push(report, point(format!("v_at_x={x}"), *v, *g))?;
    }
    Ok(())
}

/// The dam-break entries: the front at Martin & Moyce's times T ≤ 3.
pub fn dam_break_entries(
    cfg: &config::DamBreakConfig,
    report: &mut VerifyReport,
) -> Result<(), RunError> {
    let t0 = std::time::Instant::now();
    let r = dam_break::run(cfg).map_err(|e| e.to_string())?;
    tracing::info!(
        steps = r.steps,
        alpha_min = r.alpha_min,
        alpha_max = r.alpha_max,
        volume_drift = r.volume_drift,
        wall_s = t0.elapsed().as_secs_f64(),
        "dam break done"
    );
    let push = |rep: &mut VerifyReport, e: Entry| rep.push(e).map_err(|e| e.to_string());
    let data = dam_break::reference();
    let (shift, worst) = dam_break::best_shift(&r.history, &data, cfg.t_end);
    tracing::info!(
        time_shift = shift,
        worst_relative_deviation = worst,
        "dam break: simulated front compared at T - time_shift (experiment's time origin lags)"
    );
    let c = "dam_break";
    push(report, Entry::reported(c, "time_shift", shift, "-"))?;
    for (t, z) in data {
        if t <= cfg.t_end + 1e-9 {
            let v = dam_break::z_at(&r.history, (t - shift).max(0.0));
            let q = format!("front_at_T={t}");
            let tol = Tolerance::Relative(dam_break::FRONT_TOLERANCE);
            push(report, Entry::checked(c, q, v, z, "-", tol))?;
            // beside it, not judged: the front without the time-origin shift
            let raw = dam_break::z_at(&r.history, t);
            let q = format!("front_unshifted_at_T={t}");
            push(report, Entry::new(c, q, raw, Some(z), "-"))?;
        }
    }
    // exact conservation and boundedness, to the bounds of the unit test
    // (dam_break::tests::coarse_dam_break_is_bounded_conservative_and_runs_out)
    let drift = r.volume_drift;
    push(
        report,
        Entry::checked(
            c,
            "volume_drift",
            drift,
            0.0,
            "-",
            Tolerance::Absolute(1e-12),
        ),
    )?;
    let bound = Tolerance::Absolute(ALPHA_BOUND);
    push(
        report,
        Entry::checked(c, "alpha_min", r.alpha_min, 0.0, "-", bound),
    )?;
    push(
        report,
        Entry::checked(c, "alpha_max", r.alpha_max, 1.0, "-", bound),
    )?;
    Ok(())
}

/// The still-water entries (tank with the floating ice, no waves).
pub fn still_water_entries(
    cfg: &config::TankConfig,
    report: &mut VerifyReport,
) -> Result<(), RunError> {
    let t0 = std::time::Instant::now();
    let r = still_water::still_water(cfg).map_err(|e| e.to_string())?;
    tracing::info!(
        cells = r.cells,
        steps = r.steps,
        wall_s = t0.elapsed().as_secs_f64(),
        exact_buoyancy_balance = r.buoyancy_balance_exact,
        "still water done"
    );
    let c = "still_water";
    let push = |rep: &mut VerifyReport, e: Entry| rep.push(e).map_err(|e| e.to_string());
    let abs = Tolerance::Absolute;
    // acceptance: max_speed below 1e-3 m/s, volume_drift below 1e-10, alpha within
    // 1e-6 of [0, 1], buoyancy_balance within 1e-4
    push(
        report,
        Entry::checked(c, "max_speed", r.max_speed, 0.0, "m/s", abs(1e-3)),
    )?;
    push(
        report,
        Entry::checked(c, "volume_drift", r.volume_drift, 0.0, "-", abs(1e-10)),
    )?;
    let bound = abs(ALPHA_BOUND);
    push(
        report,
        Entry::checked(c, "alpha_min", r.alpha_min, 0.0, "-", bound),
    )?;
    push(
        report,
        Entry::checked(c, "alpha_max", r.alpha_max, 1.0, "-", bound),
    )?;
    if cfg.ice.is_some() {
        // reference: the exact two-phase hydrostatic value, the air's buoyancy on the
        // freeboard rho_air (t - d) / (rho_ice t), not a published number
        push(
            report,
            Entry::checked(
                c,
                "buoyancy_balance",
                r.buoyancy_balance,
                r.buoyancy_balance_exact,
                "-",
                abs(1e-4),
            ),
        )?;
        // the 1e-4 criterion applies to the error against exact hydrostatics: at
        // the draft rho_ice t / rho_water the air's buoyancy alone makes F/W - 1 = 1.05e-4
        push(
            report,
            Entry::checked(
                c,
                "buoyancy_balance_error",
                r.buoyancy_balance - r.buoyancy_balance_exact,
                0.0,
                "-",
                abs(1e-4),
            ),
        )?;
    }
    Ok(())
}

/// The space-conservation entries (closed box of water on an oscillating mesh).
pub fn gcl_entries(report: &mut VerifyReport) -> Result<(), RunError> {
    let r = gcl::run(32, 2, 40).map_err(|e| e.to_string())?;
    tracing::info!(
        steps = r.steps,
        max_scl_error = r.max_scl_error,
        "moving mesh done"
    );
    let c = "moving_mesh_gcl";
    let push = |rep: &mut VerifyReport, e: Entry| rep.push(e).map_err(|e| e.to_string());
    let abs = Tolerance::Absolute;
    // acceptance: max_speed at round-off (1e-10 m/s), alpha_change 1e-12; the space
    // conservation error at round-off, gcl::scl_round_off (the swept volumes come from
    // point coordinates of order 1 m, so their rounding relative to a cell is eps L^2 / V)
    push(
        report,
        Entry::checked(c, "max_speed", r.max_speed, 0.0, "m/s", abs(1e-10)),
    )?;
    push(
        report,
        Entry::checked(c, "alpha_change", r.alpha_change, 0.0, "-", abs(1e-12)),
    )?;
    push(
        report,
        Entry::checked(
            c,
            "max_scl_error",
            r.max_scl_error,
            0.0,
            "-",
            abs(gcl::scl_round_off(32)),
        ),
    )?;
    Ok(())
}

/// The forced-heave entries: heave amplitude 2 mm, period 1 s, 6 periods, last 2 analysed.
pub fn forced_heave_entries(
    cfg: &config::TankConfig,
    report: &mut VerifyReport,
) -> Result<(), RunError> {
    let run = forced_heave::HeaveRun {
        tank: cfg.clone(),
        amplitude: 0.002,
        period: 1.0,
        periods: cfg.end_time.round().max(2.0) as usize,
        fit_periods: 2,
        gauge_distance: 1.5,
        radius: 0.3,
    };
    let t0 = std::time::Instant::now();
    let r = forced_heave::run(&run).map_err(|e| e.to_string())?;
    tracing::info!(
        steps = r.steps,
        wave_left = r.wave_left,
        wave_right = r.wave_right,
        volume_drift = r.volume_drift,
        wall_s = t0.elapsed().as_secs_f64(),
        "forced heave done"
    );
    let c = "forced_heave";
    let push = |rep: &mut VerifyReport, e: Entry| rep.push(e).map_err(|e| e.to_string());
    // shown beside the hydrostatic restoring force, not judged: at 1 s the added mass and
    // the radiation damping make it another number (the acceptance asks it "compared with")
    push(
        report,
        Entry::new(
            c,
            "force_amplitude",
            r.force_amplitude,
            Some(r.hydrostatic),
            "N/m",
        ),
    )?;
    // acceptance: the waves radiated to both sides equal within 2 %
    push(
        report,
        Entry::checked(
            c,
            "radiated_asymmetry",
            r.radiated_asymmetry,
            0.0,
            "-",
            Tolerance::Absolute(0.02),
        ),
    )?;
    push(
        report,
        Entry::reported(c, "wave_amplitude_left", r.wave_left, "m"),
    )?;
    push(
        report,
        Entry::reported(c, "wave_amplitude_right", r.wave_right, "m"),
    )?;
    // the unit test's bound (forced_heave::tests)
    push(
        report,
        Entry::checked(
            c,
            "volume_drift",
            r.volume_drift,
            0.0,
            "-",
            Tolerance::Absolute(1e-10),
        ),
    )?;
    Ok(())
}

/// Reads `[fluid.tank]` and `[waves]` of a case file, validated together.
pub fn read_wave_case(path: &Path) -> Result<(config::TankConfig, waves::WavesConfig), RunError> {
    let sec = config::read(path).map_err(|e| e.to_string())?;
    let tank = sec
        .tank
        .ok_or_else(|| format!("{}: expected [fluid.tank]", path.display()))?;
    let text = ipc_schema::case::read(path).map_err(|e| e.to_string())?;
    let w: waves::WavesConfig =
        ipc_schema::case::required_section(&text, "waves", path).map_err(|e| e.to_string())?;
    let ice = tank.ice.as_ref().map(|i| (i.x0, i.x0 + i.length));
    w.validate(tank.length, tank.depth, ice)
        .map_err(|e| e.in_file(path).to_string())?;
    Ok((tank, w))
}

/// The text of a case file and its `[probes]` (default: none).
fn read_probes(path: &Path) -> Result<(String, ProbesConfig), RunError> {
    let text = ipc_schema::case::read(path).map_err(|e| e.to_string())?;
    let probes: ProbesConfig = ipc_schema::case::section(&text, "probes", path)
        .map_err(|e| e.to_string())?
        .unwrap_or_default();
    Ok((text, probes))
}

/// Runs a wave tank case with the gauges and point probes of its `[probes]` (a companion run
/// without ice of a coupled case, `fluid-solver tank`): `gauges.csv` (`time,<gauge>...`, as
/// `wave-analysis` reads it), `fluid_points.csv` (with points) and `fluid_steps.csv` in
/// `out_dir`; a checkpoint `fluid_restart.bin` every simulated second, from which a run of
/// the same case file goes on when it is there.
pub fn tank_with_probes(path: &Path, out_dir: &Path) -> Result<(), RunError> {
    let (tank, w) = read_wave_case(path)?;
    let (text, probes) = read_probes(path)?;
    let in_file = |e: ipc_schema::case::CaseError| e.in_file(path).to_string();
    ipc_schema::case::require(
        !probes.gauges.is_empty(),
        "probes.gauges",
        "none".to_string(),
        "a tank run of its own needs at least one gauge",
    )
    .map_err(in_file)?;
    probes.validate(tank.length, tank.height).map_err(in_file)?;
    std::fs::create_dir_all(out_dir).map_err(|e| format!("{}: {e}", out_dir.display()))?;
    let restart = out_dir.join("fluid_restart.bin");
    let checkpoints = tank::run::Checkpoints {
        path: &restart,
        fingerprint: crate::io::restart::fingerprint(text.as_bytes()),
        every: 1.0,
        resume: restart.exists(),
    };
    let (g, pts, st) = (
        out_dir.join("gauges.csv"),
        out_dir.join("fluid_points.csv"),
        out_dir.join("fluid_steps.csv"),
    );
    let outputs = tank::run::Outputs {
        gauges: Some(&g),
        points: Some(&pts),
        steps: Some(&st),
    };
    tank::run::run(
        &tank,
        &w,
        &probes.gauges,
        &probes.points,
        outputs,
        Some(&checkpoints),
    )
    .map_err(|e| e.to_string())?;
    Ok(())
}

/// The wave-tank entries of one case: gauge heights, wavelength, reflection.
/// Its gauges, point probes and step history go to `fluid_<name>_{gauges,points,steps}.csv`
/// in `out_dir` ([`tank::run::STEPS_HEADER`]). Its restart file `fluid_<name>_restart.bin`
/// in `out_dir` is written every simulated second; with `resume`, the run goes on from it
/// (if it was written for the same case file).
pub fn tank_entries(
    name: &str,
    path: &Path,
    out_dir: &Path,
    resume: bool,
) -> Result<Vec<Entry>, RunError> {
    let (tank, w) = read_wave_case(path)?;
    let wave = waves::StokesWave::new(
        w.height,
        w.period,
        tank.depth,
        w.theory == waves::WaveTheory::Stokes2,
        0.0,
    );
    let gauges = tank_waves::verification_gauges(&w, wave.wavelength());
    // point probes of the case's [probes] (e.g. the mean current under the troughs); the
    // verification places its own gauges
    let (text, probes) = read_probes(path)?;
    let in_file = |e: ipc_schema::case::CaseError| e.in_file(path).to_string();
    ipc_schema::case::require(
        probes.gauges.is_empty(),
        "probes.gauges",
        format!("{} gauges", probes.gauges.len()),
        "must be absent: the tank verification places its own gauges",
    )
    .map_err(in_file)?;
    probes.validate(tank.length, tank.height).map_err(in_file)?;
    let csv = out_dir.join(format!("fluid_{name}_gauges.csv"));
    let points_csv = out_dir.join(format!("fluid_{name}_points.csv"));
    let steps_csv = out_dir.join(format!("fluid_{name}_steps.csv"));
    let restart = out_dir.join(format!("fluid_{name}_restart.bin"));
    let checkpoints = tank::run::Checkpoints {
        path: &restart,
        fingerprint: crate::io::restart::fingerprint(text.as_bytes()),
        every: 1.0,
        resume,
    };
    let t0 = std::time::Instant::now();
    let outputs = tank::run::Outputs {
        gauges: Some(&csv),
        points: Some(&points_csv),
        steps: Some(&steps_csv),
    };
    let rec = tank::run::run(
        &tank,
        &w,
        &gauges,
        &probes.points,
        outputs,
        Some(&checkpoints),
    )
    .map_err(|e| e.to_string())?;
    let t_fit = tank.end_time - 4.0 * w.period;
    let c = tank_waves::analyse(&rec, wave.omega, wave.k, t_fit);
    // the same figures over successive 2-period windows: a wavelength that drifts with time
    // (a mean current spinning up) or a reflection that grows shows here
    let mut t_win = w.ramp_time.unwrap_or(2.0 * w.period);
    while t_win + 2.0 * w.period <= tank.end_time + 1e-9 {
        let cw =
            tank_waves::analyse_window(&rec, wave.omega, wave.k, t_win, t_win + 2.0 * w.period);
        tracing::info!(
            case = name,
            from = t_win,
            to = t_win + 2.0 * w.period,
            h_gauge1 = cw.h_gauge1,
            h_gauge2 = cw.h_gauge2,
            wavelength = cw.wavelength,
            reflection_amplitude = cw.reflection_amplitude,
            "wave tank window"
        );
        t_win += 2.0 * w.period;
    }
    tracing::info!(
        case = name, wall_s = t0.elapsed().as_secs_f64(), gauges = %csv.display(),
        analysed_from = t_fit, "wave tank done"
    );
    // acceptance: gauge heights within 3 % of the target, wavelength within 1 % of the
    // dispersion relation, reflection below 0.03
    let rel = Tolerance::Relative;
    Ok(vec![
        Entry::checked(name, "H_gauge1", c.h_gauge1, w.height, "m", rel(0.03)),
        Entry::checked(name, "H_gauge2", c.h_gauge2, w.height, "m", rel(0.03)),
        Entry::checked(
            name,
            "wavelength",
            c.wavelength,
            c.wavelength_theory,
            "m",
            rel(0.01),
        ),
        Entry::checked(
            name,
            "reflection",
            c.reflection_amplitude,
            0.0,
            "-",
            Tolerance::Absolute(0.03),
        ),
    ])
}

/// Runs every verification case under `cases` (folders `cavity`, ...), the two wave tanks
/// side by side on their share of the threads; with `resume` the tanks go on from their
/// restart files ([`tank_entries`]).
pub fn run_all(
    out: &Path,
    quick: bool,
    cases: &Path,
    only: Option<&str>,
    resume: bool,
) -> Result<(), RunError> {
    let want = |name: &str| only.is_none_or(|o| o.split(',').any(|x| x == name));
    // with --only, the entries of the other cases already in the file stay
    let report = match only {
        Some(_) => VerifyReport::update(out, |case| want(case)),
        None => VerifyReport::create(out),
    }
    .map_err(|e| format!("cannot write {}: {e}", out.display()))?;
    let failures: Vec<String> = Vec::new();
    // the two tank cases are the long ones (tens of minutes each): they run side by side, each
    // on its share of the threads, while the other cases run here
    let tanks: Vec<&str> = ["tank_case01", "tank_case19"]
        .into_iter()
        .filter(|&n| !quick && want(n))
        .collect();
    let threads = (rayon::current_num_threads() / tanks.len().max(1)).max(1);
    let dir = out.parent().unwrap_or(Path::new("."));
    let shared = std::sync::Mutex::new((report, failures));
    let lock = || shared.lock().unwrap_or_else(|e| e.into_inner());
    std::thread::scope(|scope| -> Result<(), RunError> {
        for name in &tanks {
            let path = case_file(&cases.join(name));
            let lock = &lock;
            scope.spawn(move || {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build();
                let r = match pool {
                    Ok(p) => p.install(|| tank_entries(name, &path, dir, resume)),
                    Err(e) => Err(format!("cannot start {threads} threads: {e}")),
                };
                let mut g = lock();
                let (report, failures) = &mut *g;
                let r = r.and_then(|entries| {
                    entries
                        .into_iter()
                        .try_for_each(|e| report.push(e).map_err(|e| e.to_string()))
                });
                if let Err(e) = r {
                    tracing::error!("{name}: {e}");
                    failures.push(format!("{name}: {e}"));
                }
            });
        }
        let mut g = lock();
        let (report, failures) = &mut *g;
        let mut others = || other_cases(quick, cases, &want, report, failures);
        if tanks.is_empty() {
            others()
        } else {
            match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
                Ok(p) => p.install(&mut others),
                Err(e) => Err(format!("cannot start {threads} threads: {e}")),
            }
        }
    })?;
    let (report, failures) = shared.into_inner().unwrap_or_else(|e| e.into_inner());
    // the verdict of every entry written, those of the cases that ran to the end and of any
    // that stopped half-way
    let verdict = report.finish();
    eprint!("{verdict}");
    match (failures.is_empty(), verdict.into_result()) {
        (true, result) => result,
        (false, Ok(())) => Err(failures.join("; ")),
        (false, Err(e)) => Err(format!("{}; {e}", failures.join("; "))),
    }
}

/// Every verification case but the two wave tanks, one after the other.
fn other_cases(
    quick: bool,
    cases: &Path,
    want: &dyn Fn(&str) -> bool,
    report: &mut VerifyReport,
    failures: &mut Vec<String>,
) -> Result<(), RunError> {
    let cavity = || -> Result<config::CavityConfig, RunError> {
        let path = case_file(&cases.join("cavity"));
        let sec = config::read(&path).map_err(|e| e.to_string())?;
        sec.cavity
            .ok_or_else(|| format!("{}: expected a [fluid.cavity] section", path.display()))
    };
    for re in [100.0, 1000.0] {
        if (quick && re > 100.0) || !want(&format!("cavity_re{re}")) {
            continue;
        }
        let c = config::CavityConfig {
            reynolds: re,
            ..cavity()?
        };
        if let Err(e) = cavity_entries(&c, report) {
            tracing::error!("{re}: {e}");
            failures.push(format!("{re}: {e}"));
        }
    }
    let path = case_file(&cases.join("dam_break"));
    if want("dam_break") {
        match config::read(&path).map_err(|e| e.to_string())?.dam_break {
            Some(d) => {
                if let Err(e) = dam_break_entries(&d, report) {
                    tracing::error!("dam_break: {e}");
                    failures.push(format!("dam_break: {e}"));
                }
            }
            None => return Err(format!("{}: expected [fluid.dam_break]", path.display())),
        }
    }
    if !quick && want("still_water") {
        let path = case_file(&cases.join("still_water"));
        match config::read(&path).map_err(|e| e.to_string())?.tank {
            Some(t) => {
                if let Err(e) = still_water_entries(&t, report) {
                    tracing::error!("still_water: {e}");
                    failures.push(format!("still_water: {e}"));
                }
            }
            None => return Err(format!("{}: expected [fluid.tank]", path.display())),
        }
    }
    if want("moving_mesh_gcl")
        && let Err(e) = gcl_entries(report)
    {
        failures.push(format!("moving_mesh_gcl: {e}"));
    }
    if !quick && want("forced_heave") {
        let path = case_file(&cases.join("forced_heave"));
        match config::read(&path).map_err(|e| e.to_string())?.tank {
            Some(t) => {
                if let Err(e) = forced_heave_entries(&t, report) {
                    tracing::error!("forced_heave: {e}");
                    failures.push(format!("forced_heave: {e}"));
                }
            }
            None => return Err(format!("{}: expected [fluid.tank]", path.display())),
        }
    }
    Ok(())
}

/// Runs one case folder and prints its entries, then the verdict; an entry that fails
/// makes it an error. A coupled case (`[coupling]` with `[fluid.tank.ice]`) is refused: it
/// runs with `./fsi run CASE`. A tank with `[waves]` runs the wave-tank verification
/// ([`tank_entries`], gauges in `results/fluid/<case>/`), one without the still-water check.
pub fn run_case(case: &Path) -> Result<(), RunError> {
    let path = case_file(case);
    let text = ipc_schema::case::read(&path).map_err(|e| e.to_string())?;
    let has = |name: &str| -> Result<bool, RunError> {
        ipc_schema::case::section::<serde::de::IgnoredAny>(&text, name, &path)
            .map(|s| s.is_some())
            .map_err(|e| e.to_string())
    };
    // before the [fluid] section is read: a coupled case's has fields of its own
    let fluid: Option<serde_json::Value> =
        ipc_schema::case::section(&text, "fluid", &path).map_err(|e| e.to_string())?;
    let ice = fluid.is_some_and(|f| f["tank"]["ice"].is_object());
    if has("coupling")? && ice {
        return Err(format!(
            "{} is a coupled case ([coupling] with [fluid.tank.ice]): `fluid-solver run` runs \
             the standalone cases only (cavity, dam break, a tank in still water or waves). Run \
             it coupled with `./fsi run {}`",
            path.display(),
            case.display()
        ));
    }
    let sec = config::read(&path).map_err(|e| e.to_string())?;
    let out = std::env::temp_dir().join(format!("fluid-run-{}.json", std::process::id()));
    let mut report = VerifyReport::create(&out).map_err(|e| e.to_string())?;
    if let Some(c) = &sec.cavity {
        cavity_entries(c, &mut report)?;
    }
    if let Some(d) = &sec.dam_break {
        dam_break_entries(d, &mut report)?;
    }
    if let Some(c) = &sec.channel {
        let name = case_name(&path, "channel");
        let dir = Path::new("results").join("fluid").join(&name);
        eprintln!(
            "fluid-solver: {}: Turek-Hron channel (level {}); forces.csv in {}",
            path.display(),
            c.level,
            dir.display()
        );
        let t0 = std::time::Instant::now();
        let r = turek_hron::run(c, &dir)?;
        tracing::info!(
            steps = r.steps,
            time = r.time,
            wall_s = t0.elapsed().as_secs_f64(),
            "channel done"
        );
        for e in turek_hron::entries(&name, c, &r)? {
            report.push(e).map_err(|e| e.to_string())?;
        }
    }
    if sec.tank.is_some() {
        if has("waves")? {
            let name = case_name(&path, "tank");
            let dir = Path::new("results").join("fluid").join(&name);
            std::fs::create_dir_all(&dir)
                .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
            eprintln!(
                "fluid-solver: {}: wave tank with [waves]; gauges in {}",
                path.display(),
                dir.display()
            );
            for e in tank_entries(&name, &path, &dir, false)? {
                report.push(e).map_err(|e| e.to_string())?;
            }
        } else if let Some(t) = &sec.tank {
            eprintln!(
                "fluid-solver: {}: tank without [waves]: the still-water check ({} s)",
                path.display(),
                t.end_time
            );
            still_water_entries(t, &mut report)?;
        }
    }
    for e in report.entries() {
        let verdict = match e.pass {
            Some(true) => "pass".to_string(),
            Some(false) => "FAIL".to_string(),
            None => "reported".to_string(),
        };
        let tolerance = e
            .tolerance
            .map_or(String::new(), |t| format!(" within {t}"));
        println!(
            "{} {} = {:?} (reference {:?}{tolerance}) {}: {verdict}",
            e.case, e.quantity, e.value, e.reference, e.unit
        );
    }
    let verdict = report.finish();
    let _ = std::fs::remove_file(&out);
    println!(
        "{} entries: {} pass, {} fail, {} reported only",
        verdict.entries,
        verdict.passed,
        verdict.failures.len(),
        verdict.reported
    );
    if verdict.failed() {
        eprint!("failed entries:\n{}", verdict.table());
        return Err(format!(
            "{} of {} entries failed",
            verdict.failures.len(),
            verdict.entries
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const TANK: &str = "[fluid.tank]\nlength = 4.0\nheight = 0.5\ndepth = 0.3\ndx = 0.05\n\
        dy_surface = 0.004\nend_time = 0.01\n\n[waves]\ntheory = \"stokes1\"\nheight = 0.017\n\
        period = 0.7\ngeneration_zone = [0.0, 1.0]\nabsorption_zone = [3.0, 4.0]\n";

    /// A companion tank run writes its gauges as wave-analysis reads them, and refuses a
    /// case without gauges by naming the field.
    #[test]
    fn a_tank_with_probes_writes_its_gauges_and_needs_some() {
        let dir_tmp = tempfile::tempdir().expect("a temporary folder");
        let dir = dir_tmp.path().to_path_buf();
        std::fs::create_dir_all(&dir).unwrap();
        let case = dir.join("case.toml");
        std::fs::write(&case, TANK).unwrap();
        let e = tank_with_probes(&case, &dir.join("out")).unwrap_err();
        assert!(
            e.contains("probes.gauges") && e.contains("at least one gauge"),
            "{e}"
        );
        let with = format!("{TANK}\n[probes]\ngauges = [{{ name = \"mid\", x = 2.0 }}]\n");
        std::fs::write(&case, with).unwrap();
        tank_with_probes(&case, &dir.join("out")).unwrap();
        let g = std::fs::read_to_string(dir.join("out").join("gauges.csv")).unwrap();
        assert!(g.starts_with("time,mid\n"), "{}", &g[..g.len().min(80)]);
        assert!(dir.join("out").join("fluid_restart.bin").exists());
    }
}
