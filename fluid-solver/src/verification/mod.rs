//! `fluid-solver verify`: the verification cases of issue 3, each writing its entries to
//! the report as soon as it is done.

pub mod cavity;
pub mod dam_break;
pub mod forced_heave;
pub mod gcl;
pub mod harmonic;
pub mod still_water;
pub mod tank_waves;

use crate::config;
use crate::config::probes::ProbesConfig;
use crate::tank;
use crate::waves;
use cavity::CavityRun;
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
    push(
        report,
        Entry::new("dam_break", "time_shift", shift, None, "-"),
    )?;
    for (t, z) in data {
        if t <= cfg.t_end + 1e-9 {
            let v = dam_break::z_at(&r.history, (t - shift).max(0.0));
            push(
                report,
                Entry::new("dam_break", format!("front_at_T={t}"), v, Some(z), "-"),
            )?;
            let raw = dam_break::z_at(&r.history, t);
            let q = format!("front_unshifted_at_T={t}");
            push(report, Entry::new("dam_break", q, raw, Some(z), "-"))?;
        }
    }
    push(
        report,
        Entry::new("dam_break", "volume_drift", r.volume_drift, None, "-"),
    )?;
    push(
        report,
        Entry::new("dam_break", "alpha_min", r.alpha_min, None, "-"),
    )?;
    push(
        report,
        Entry::new("dam_break", "alpha_max", r.alpha_max, None, "-"),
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
    push(report, Entry::new(c, "max_speed", r.max_speed, None, "m/s"))?;
    push(
        report,
        Entry::new(c, "volume_drift", r.volume_drift, None, "-"),
    )?;
    push(report, Entry::new(c, "alpha_min", r.alpha_min, None, "-"))?;
    push(report, Entry::new(c, "alpha_max", r.alpha_max, None, "-"))?;
    if cfg.ice.is_some() {
        // reference: the exact two-phase hydrostatic value, the air's buoyancy on the
        // freeboard rho_air (t - d) / (rho_ice t), not a published number
        push(
            report,
            Entry::new(
                c,
                "buoyancy_balance",
                r.buoyancy_balance,
                Some(r.buoyancy_balance_exact),
                "-",
            ),
        )?;
        // the 1e-4 criterion applies to the error against exact hydrostatics: at
        // the draft rho_ice t / rho_water the air's buoyancy alone makes F/W - 1 = 1.05e-4
        push(
            report,
            Entry::new(
                c,
                "buoyancy_balance_error",
                r.buoyancy_balance - r.buoyancy_balance_exact,
                Some(0.0),
                "-",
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
    push(report, Entry::new(c, "max_speed", r.max_speed, None, "m/s"))?;
    push(
        report,
        Entry::new(c, "alpha_change", r.alpha_change, None, "-"),
    )?;
    push(
        report,
        Entry::new(c, "max_scl_error", r.max_scl_error, None, "-"),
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
    push(
        report,
        Entry::new(c, "radiated_asymmetry", r.radiated_asymmetry, None, "-"),
    )?;
    push(
        report,
        Entry::new(c, "wave_amplitude_left", r.wave_left, None, "m"),
    )?;
    push(
        report,
        Entry::new(c, "wave_amplitude_right", r.wave_right, None, "m"),
    )?;
    push(
        report,
        Entry::new(c, "volume_drift", r.volume_drift, None, "-"),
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
    w.validate(tank.length, ice)
        .map_err(|e| e.in_file(path).to_string())?;
    Ok((tank, w))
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
    let wave = waves::StokesWave::new(w.height, w.period, tank.depth, w.theory == "stokes2", 0.0);
    let gauges = tank_waves::verification_gauges(&w, wave.wavelength());
    // point probes of the case's [probes] (e.g. the mean current under the troughs); the
    // verification places its own gauges
    let text = ipc_schema::case::read(path).map_err(|e| e.to_string())?;
    let probes: ProbesConfig = ipc_schema::case::section(&text, "probes", path)
        .map_err(|e| e.to_string())?
        .unwrap_or_default();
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
            reflection = cw.reflection,
            "wave tank window"
        );
        t_win += 2.0 * w.period;
    }
    tracing::info!(
        case = name, wall_s = t0.elapsed().as_secs_f64(), gauges = %csv.display(),
        analysed_from = t_fit, "wave tank done"
    );
    Ok(vec![
        Entry::new(name, "H_gauge1", c.h_gauge1, Some(w.height), "m"),
        Entry::new(name, "H_gauge2", c.h_gauge2, Some(w.height), "m"),
        Entry::new(
            name,
            "wavelength",
            c.wavelength,
            Some(c.wavelength_theory),
            "m",
        ),
        Entry::new(name, "reflection", c.reflection, None, "-"),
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
    let (_, failures) = shared.into_inner().unwrap_or_else(|e| e.into_inner());
    if failures.is_empty() {
        Ok(())
    } else {
        Err(failures.join("; "))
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

/// Runs one case folder and prints its entries.
pub fn run_case(case: &Path) -> Result<(), RunError> {
    let path = case_file(case);
    let sec = config::read(&path).map_err(|e| e.to_string())?;
    let out = std::env::temp_dir().join(format!("fluid-run-{}.json", std::process::id()));
    let mut report = VerifyReport::create(&out).map_err(|e| e.to_string())?;
    if let Some(c) = &sec.cavity {
        cavity_entries(c, &mut report)?;
    }
    if let Some(d) = &sec.dam_break {
        dam_break_entries(d, &mut report)?;
    }
    if let Some(t) = &sec.tank {
        still_water_entries(t, &mut report)?;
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
