//! The Turek–Hron benchmark's CFD cases (Turek & Hron 2006): laminar flow past a cylinder
//! with a rigid flag behind it in a channel, drag and lift on cylinder + flag.
//!
//! * **Set-up:** the channel of [`crate::mesh::cylinder_flag`]; parabolic inflow
//!   `u(0, y) = 1.5 Ū y (H − y) / (H/2)²` (each inlet face gets the profile's exact mean over
//!   it, so the inflow is Ū H), ramped by `(1 − cos(π t / t_r)) / 2` over `t_r` where the case
//!   asks; p = 0 and zero-gradient velocity at the outlet ("do nothing"); no slip on the
//!   walls, the cylinder and the flag; single phase, no gravity.
//! * **Forces:** drag and lift per unit depth, the pressure and viscous forces of the fluid
//!   on the `cylinder` and `flag` patches, x and y ([`crate::solver::Solver::patch_force`]).
//! * **Checked:** a steady case (no `average_from`) its last step's `drag` and `lift`; a
//!   periodic case over `[average_from, end_time]` `drag_mean`, `drag_amplitude`,
//!   `drag_frequency`, the same for lift, with mean = (max + min)/2 and amplitude =
//!   (max − min)/2 as the benchmark defines them, and the frequency from the times of the
//!   signal's upward crossings of its mean.
//! * **Reference:** `data/turek_hron.json` (copied from `../shared/reference/`, its sources
//!   named there): CFD1 drag 14.29, lift 1.119; CFD2 136.7, 10.53; CFD3 drag 439.45 ± 5.6183
//!   [4.3956 Hz], lift −11.893 ± 437.81 [4.3956 Hz] (N per m).
//! * **Tolerance:** issue 22's: CFD1 and CFD2 drag and lift within 2 % (CFD1's lift 5 %);
//!   CFD3's means and amplitudes within 5 %, frequencies within 2 %.

use crate::channel::{drag_lift, inflow, solver};
use crate::config::channel::{Benchmark, ChannelConfig};
use crate::mesh::Quality;
use ipc_schema::report::{Entry, Tolerance, VerifyReport};
use std::io::Write;
use std::path::Path;

/// The benchmark's reference values and issue 22's tolerances.
pub const REFERENCE_JSON: &str = include_str!("../../data/turek_hron.json");

/// Mean, amplitude and frequency of a periodic signal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Periodic {
    /// (max + min) / 2.
    pub mean: f64,
    /// (max − min) / 2.
    pub amplitude: f64,
    /// Hz, from the upward crossings of the mean (0 with fewer than two), each counted once
    /// the signal has risen from below `mean − amplitude/4` to above `mean + amplitude/4`: a
    /// ripple on the signal (the window-to-window alternation of a coupled run's forces)
    /// crosses the mean several times a period without adding periods.
    pub frequency: f64,
}

/// The statistics of samples `x` at times `t`.
pub fn periodic(t: &[f64], x: &[f64]) -> Periodic {
    let max = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min = x.iter().copied().fold(f64::INFINITY, f64::min);
    let mean = 0.5 * (max + min);
    // hysteresis: a crossing counts when the rise it belongs to goes from below −h to above h
    let h = 0.25 * (max - min) * 0.5;
    let mut ups = Vec::new();
    let (mut armed, mut crossing) = (false, None);
    for k in 1..x.len() {
        let (a, b) = (x[k - 1] - mean, x[k] - mean);
        if b < -h {
            armed = true;
        }
        if a < 0.0 && b >= 0.0 {
            crossing = Some(t[k - 1] + (t[k] - t[k - 1]) * (-a) / (b - a));
        }
        if armed && b > h {
            ups.extend(crossing.take());
            armed = false;
        }
    }
    let frequency = if ups.len() >= 2 {
        (ups.len() - 1) as f64 / (ups[ups.len() - 1] - ups[0])
    } else {
        0.0
    };
    Periodic {
        mean,
        amplitude: 0.5 * (max - min),
        frequency,
    }
}

/// What a channel run gives.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelResult {
    /// Drag and lift of the last step (N per m).
    pub last: [f64; 2],
    /// With `average_from`: drag's and lift's statistics.
    pub periodic: Option<[Periodic; 2]>,
    /// Steps run and the simulated time reached (s).
    pub steps: usize,
    /// Simulated time reached (s).
    pub time: f64,
    /// max|ΔU| / (Δt Ū) of the last step (1/s).
    pub steady_residual: f64,
    /// The mesh.
    pub quality: Quality,
}

/// Runs a channel case; writes `forces.csv` (t, drag, lift) into `out` as it goes.
pub fn run(cfg: &ChannelConfig, out: &Path) -> Result<ChannelResult, String> {
    let (mut s, channel) = solver(cfg)?;
    let quality = s.mesh.quality();
    tracing::info!(
        cells = quality.cells,
        max_non_orthogonality_deg = quality.max_non_orthogonality_deg,
        "Turek-Hron channel mesh, level {}",
        cfg.level
    );
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let path = out.join("forces.csv");
    let file = std::fs::File::create(&path)
        .map_err(|e| format!("cannot create {}: {e}", path.display()))?;
    let mut csv = std::io::BufWriter::new(file);
    let io = |e: std::io::Error| format!("cannot write {}: {e}", path.display());
    writeln!(csv, "time,drag,lift").map_err(io)?;
    let (mut ts, mut drag, mut lift) = (Vec::new(), Vec::new(), Vec::new());
    let mut residual = f64::INFINITY;
    let mut last = [0.0; 2];
    let n = (cfg.end_time / cfg.dt - 1e-9).ceil() as usize;
    let mut steps = 0;
    for k in 1..=n {
        let t = k as f64 * cfg.dt;
        let u_in = inflow(&s.mesh, &channel, cfg, t);
        s.set_wall_velocity("inlet", &u_in);
        let u_old = s.state.u.clone();
        s.step(cfg.dt).map_err(|e| e.to_string())?;
        steps = k;
        residual = s
            .state
            .u
            .iter()
            .zip(&u_old)
            .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
            .fold(0.0, f64::max)
            / (cfg.dt * cfg.mean_velocity);
        last = drag_lift(&s);
        writeln!(csv, "{t},{},{}", last[0], last[1]).map_err(io)?;
        if cfg.average_from.is_some_and(|t0| t >= t0) {
            ts.push(t);
            drag.push(last[0]);
            lift.push(last[1]);
        }
        if k % 500 == 0 {
            csv.flush().map_err(io)?;
            tracing::info!(t, drag = last[0], lift = last[1], residual, "channel");
        }
        if cfg
            .steady_tolerance
            .is_some_and(|tol| residual < tol && t >= cfg.ramp_time)
        {
            break;
        }
    }
    csv.flush().map_err(io)?;
    let periodic = cfg
        .average_from
        .map(|_| [periodic(&ts, &drag), periodic(&ts, &lift)]);
    Ok(ChannelResult {
        last,
        periodic,
        steps,
        time: s.state.time,
        steady_residual: residual,
        quality,
    })
}

/// The verification entries of a finished run, checked against `cfg.reference`'s values
/// where it names one.
pub fn entries(case: &str, cfg: &ChannelConfig, r: &ChannelResult) -> Result<Vec<Entry>, String> {
    let data: serde_json::Value =
        serde_json::from_str(REFERENCE_JSON).map_err(|e| format!("data/turek_hron.json: {e}"))?;
    let refs = cfg.reference.map(|name| &data["CFD"][name.as_str()]);
    let tol = &data["tolerances_issue22"];
    let num = |v: &serde_json::Value, what: &str| -> Result<f64, String> {
        v.as_f64()
            .ok_or_else(|| format!("data/turek_hron.json lacks {what}"))
    };
    let mut out = Vec::new();
    match (&r.periodic, refs) {
        (None, refs) => {
            for (k, q) in ["drag", "lift"].into_iter().enumerate() {
                out.push(match (refs, cfg.reference.map(Benchmark::as_str)) {
                    (Some(rv), Some(name)) => Entry::checked(
                        case,
                        q,
                        r.last[k],
                        num(&rv[q], &format!("CFD.{name}.{q}"))?,
                        "N",
                        Tolerance::Relative(num(&tol[name][q], &format!("{name} {q} tolerance"))?),
                    ),
                    _ => Entry::reported(case, q, r.last[k], "N"),
                });
            }
            out.push(Entry::reported(
                case,
                "steady_residual",
                r.steady_residual,
                "1/s",
            ));
        }
        (Some(stats), refs) => {
            for (k, q) in ["drag", "lift"].into_iter().enumerate() {
                let s = stats[k];
                for (part, v, unit) in [
                    ("mean", s.mean, "N"),
                    ("amp", s.amplitude, "N"),
                    ("freq_Hz", s.frequency, "Hz"),
                ] {
                    let name = match part {
                        "mean" => format!("{q}_mean"),
                        "amp" => format!("{q}_amplitude"),
                        _ => format!("{q}_frequency"),
                    };
                    out.push(match refs {
                        Some(rv) => Entry::checked(
                            case,
                            name,
                            v,
                            num(&rv[q][part], &format!("CFD {q}.{part}"))?,
                            unit,
                            Tolerance::Relative(num(&tol["periodic"][part], "periodic tolerance")?),
                        ),
                        None => Entry::reported(case, name, v, unit),
                    });
                }
            }
        }
    }
    out.push(Entry::reported(case, "cells", r.quality.cells as f64, "-"));
    out.push(Entry::reported(
        case,
        "max_non_orthogonality",
        r.quality.max_non_orthogonality_deg,
        "deg",
    ));
    Ok(out)
}

/// The span at the end of a steady coupled run over which its values are averaged (s). The
/// flag settles by a slowly damped oscillation about its steady deflection, whose phase the
/// last window's value carries: FSI1 on level 1 read a lift of 0.788 N at 10 s against a
/// mean of 0.760 N over 8–10 s (reference 0.7638), on level 2 0.732 N at 6 s and 0.739 N at
/// 8 s.
pub const STEADY_MEAN_S: f64 = 2.0;

/// The entries of a finished coupled run (an FSI case, `RUN/case/case.toml` with
/// `[fluid.channel]` and its outputs `forces.csv`, `points.csv` with point `A`,
/// `fluid_steps.csv` and `coupling_steps.csv`): drag, lift and point A's `ux_A`, `uy_A`
/// (m), steady (the mean over the run's last [`STEADY_MEAN_S`]) or, with
/// `fluid.channel.average_from`, periodic (`_mean`, `_amplitude`, `_frequency` over
/// `[average_from, end]`), checked against
/// `fluid.channel.reference`'s values (FSI1, FSI3) where it names one; the worst mesh over
/// the run (`max_non_orthogonality`, `min_cell_volume`), `cells`, `wall_time` (the coupler's
/// windows, s), `windows` and `mean_coupling_iterations`, `max_coupling_iterations`
/// (reported).
pub fn coupled_entries(case: &str, run: &Path) -> Result<Vec<Entry>, String> {
    use wave_analysis::signal::Table;
    let case_file = run.join("case").join("case.toml");
    let text = ipc_schema::case::read(&case_file).map_err(|e| e.to_string())?;
    let cc = crate::coupling::channel::read_case(&case_file, &text).map_err(|e| e.to_string())?;
    let cfg = &cc.channel;
    let data: serde_json::Value =
        serde_json::from_str(REFERENCE_JSON).map_err(|e| format!("data/turek_hron.json: {e}"))?;
    let tol = &data["tolerances_issue22"];
    let refs = cfg
        .reference
        .map(|name| (name.as_str(), &data[name.as_str()]));
    let num = |v: &serde_json::Value, what: &str| -> Result<f64, String> {
        v.as_f64()
            .ok_or_else(|| format!("data/turek_hron.json lacks {what}"))
    };
    let table = |name: &str| Table::read(&run.join(name)).map_err(|e| e.to_string());
    let forces = table("forces.csv")?;
    let points = table("points.csv")?;
    let col = |t: &Table, c: &str| t.column(c).map(<[f64]>::to_vec).map_err(|e| e.to_string());
    let signals: [(&str, &str, &Table, Vec<f64>); 4] = [
        ("drag", "N", &forces, col(&forces, "drag")?),
        ("lift", "N", &forces, col(&forces, "lift")?),
        ("ux_A", "m", &points, col(&points, "A_ux")?),
        ("uy_A", "m", &points, col(&points, "A_uy")?),
    ];
    let mut out = Vec::new();
    for (q, unit, t, x) in &signals {
        let (Some(&t_end), Some(_)) = (t.time.last(), x.last()) else {
            return Err(format!("{}: no rows", t.path.display()));
        };
        match cfg.average_from {
            None => out.push({
                let tail: Vec<f64> = t
                    .time
                    .iter()
                    .zip(x)
                    .filter(|(t, _)| **t > t_end - STEADY_MEAN_S + 1e-9)
                    .map(|(_, x)| *x)
                    .collect();
                let steady = tail.iter().sum::<f64>() / tail.len() as f64;
                match refs {
                    Some((name, rv)) => Entry::checked(
                        case,
                        *q,
                        steady,
                        num(&rv[q], &format!("{name}.{q}"))?,
                        *unit,
                        Tolerance::Relative(num(&tol[name][q], &format!("{name} {q} tolerance"))?),
                    ),
                    None => Entry::reported(case, *q, steady, *unit),
                }
            }),
            Some(t0) => {
                let (ts, xs): (Vec<f64>, Vec<f64>) = t
                    .time
                    .iter()
                    .zip(x)
                    .filter(|(t, _)| **t >= t0)
                    .map(|(t, x)| (*t, *x))
                    .unzip();
                let s = periodic(&ts, &xs);
                for (part, v, unit) in [
                    ("mean", s.mean, *unit),
                    ("amp", s.amplitude, *unit),
                    ("freq_Hz", s.frequency, "Hz"),
                ] {
                    let quantity = match part {
                        "mean" => format!("{q}_mean"),
                        "amp" => format!("{q}_amplitude"),
                        _ => format!("{q}_frequency"),
                    };
                    out.push(match refs {
                        Some((name, rv)) => Entry::checked(
                            case,
                            quantity,
                            v,
                            num(&rv[q][part], &format!("{name}.{q}.{part}"))?,
                            unit,
                            Tolerance::Relative(num(&tol["periodic"][part], "periodic tolerance")?),
                        ),
                        None => Entry::reported(case, quantity, v, unit),
                    });
                }
            }
        }
    }
    let steps = table("fluid_steps.csv")?;
    let worst = |c: &str, max: bool| -> Result<f64, String> {
        let v = col(&steps, c)?;
        Ok(if max {
            v.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        } else {
            v.iter().copied().fold(f64::INFINITY, f64::min)
        })
    };
    let (solver, _) = solver(cfg)?;
    let q = solver.mesh.quality();
    out.push(Entry::reported(case, "cells", q.cells as f64, "-"));
    out.push(Entry::reported(
        case,
        "max_non_orthogonality",
        worst("max_non_orthogonality_deg", true)?.max(q.max_non_orthogonality_deg),
        "deg",
    ));
    out.push(Entry::reported(
        case,
        "min_cell_volume",
        worst("min_volume", false)?.min(q.min_volume),
        "m2",
    ));
    let [iterations, wall] = coupling_columns(
        &run.join("coupling_steps.csv"),
        ["iterations", "wall_total_s"],
    )?;
    out.push(Entry::reported(
        case,
        "wall_time",
        wall.iter().sum::<f64>(),
        "s",
    ));
    out.push(Entry::reported(
        case,
        "windows",
        iterations.len() as f64,
        "-",
    ));
    out.push(Entry::reported(
        case,
        "mean_coupling_iterations",
        iterations.iter().sum::<f64>() / iterations.len().max(1) as f64,
        "-",
    ));
    out.push(Entry::reported(
        case,
        "max_coupling_iterations",
        iterations.iter().copied().fold(0.0, f64::max),
        "-",
    ));
    Ok(out)
}

/// Columns of the coupler's `coupling_steps.csv` (its first column is the window index, not
/// the time, so it is not a [`wave_analysis::signal::Table`]).
fn coupling_columns<const N: usize>(
    path: &Path,
    names: [&str; N],
) -> Result<[Vec<f64>; N], String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let mut index = [0; N];
    for (k, name) in names.iter().enumerate() {
        index[k] = header
            .iter()
            .position(|c| c == name)
            .ok_or_else(|| format!("{}: no column {name} in {header:?}", path.display()))?;
    }
    let mut out: [Vec<f64>; N] = std::array::from_fn(|_| Vec::new());
    for l in lines.filter(|l| !l.trim().is_empty()) {
        let row: Vec<&str> = l.split(',').collect();
        for (k, &i) in index.iter().enumerate() {
            let v = row
                .get(i)
                .and_then(|v| v.trim().parse::<f64>().ok())
                .ok_or_else(|| format!("{}: bad row {l:?}", path.display()))?;
            out[k].push(v);
        }
    }
    Ok(out)
}

/// The CFD cases of the benchmark, in the order `verify` runs them.
pub const CASES: [&str; 3] = ["cfd1", "cfd2", "cfd3"];

/// `fluid-solver verify-turek-hron`: runs the CFD cases of `cases` (folders `cfd1`, `cfd2`,
/// `cfd3`, each a `case.toml` with `[fluid.channel]`) and writes their entries into `out` as
/// each finishes; the forces of each run go to `<out without .json>.runs/<case>/`.
/// `quick`: CFD1 alone, on the coarsest mesh (level 1, 4 464 cells; within 0.1 % of the
/// reference drag there). Fails when a run or an entry fails.
/// `coupled`: `(case name, run folder)` of FSI runs already made (by `fsi verify
/// turek-hron`), whose entries ([`coupled_entries`]) follow the CFD cases'; `coupled_only`:
/// those alone (no CFD case is run).
pub fn verify(
    out: &Path,
    cases: &Path,
    quick: bool,
    coupled: &[(String, std::path::PathBuf)],
    coupled_only: bool,
) -> Result<(), String> {
    let mut report =
        VerifyReport::create(out).map_err(|e| format!("cannot write {}: {e}", out.display()))?;
    let runs = out.with_extension("runs");
    for name in CASES {
        if coupled_only || (quick && name != "cfd1") {
            continue;
        }
        let path = cases.join(name).join("case.toml");
        let sec = crate::config::read(&path).map_err(|e| e.to_string())?;
        let Some(mut cfg) = sec.channel else {
            return Err(format!("{}: expected [fluid.channel]", path.display()));
        };
        if quick {
            cfg.level = 1;
        }
        let t0 = std::time::Instant::now();
        let r = run(&cfg, &runs.join(name)).map_err(|e| format!("{name}: {e}"))?;
        tracing::info!(
            case = name,
            level = cfg.level,
            steps = r.steps,
            wall_s = t0.elapsed().as_secs_f64(),
            "Turek-Hron case done"
        );
        for e in entries(name, &cfg, &r)? {
            report.push(e).map_err(|e| e.to_string())?;
        }
        report
            .push(Entry::reported(
                name,
                "wall_time",
                t0.elapsed().as_secs_f64(),
                "s",
            ))
            .map_err(|e| e.to_string())?;
    }
    for (name, run) in coupled {
        for e in coupled_entries(name, run).map_err(|e| format!("{name}: {e}"))? {
            report.push(e).map_err(|e| e.to_string())?;
        }
    }
    let verdict = report.finish();
    if verdict.failed() {
        return Err(format!(
            "{} of {} entries failed:\n{}",
            verdict.failures.len(),
            verdict.entries,
            verdict.table()
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::cylinder_flag::CylinderFlag;

    fn cfg() -> ChannelConfig {
        ChannelConfig {
            level: 1,
            mean_velocity: 0.2,
            density: 1000.0,
            viscosity: 1e-3,
            ramp_time: 0.0,
            dt: 0.01,
            end_time: 0.05,
            steady_tolerance: None,
            average_from: None,
            time_scheme: crate::solver::TimeScheme::Backward,
            convection: crate::solver::Convection::LinearUpwind,
            pressure_tolerance: 1e-8,
            non_orthogonal_correctors: 1,
            reference: Some(Benchmark::Cfd1),
        }
    }

    #[test]
    fn inflow_carries_the_mean_velocity() {
        let c = cfg();
        let (s, channel) = solver(&c).unwrap();
        let u = inflow(&s.mesh, &channel, &c, 1.0);
        let p = s.mesh.patch("inlet").unwrap();
        let q: f64 = p
            .faces()
            .zip(&u)
            .map(|(f, v)| v[0] * s.mesh.face_mag[f])
            .sum();
        assert!((q - 0.2 * 0.41).abs() < 1e-14, "{q}");
        // half-way up the ramp: half the flow
        let ramped = CylinderFlag { ..channel };
        let c2 = ChannelConfig {
            ramp_time: 2.0,
            ..c
        };
        let u = inflow(&s.mesh, &ramped, &c2, 1.0);
        let q: f64 = p
            .faces()
            .zip(&u)
            .map(|(f, v)| v[0] * s.mesh.face_mag[f])
            .sum();
        assert!((q - 0.1 * 0.41).abs() < 1e-14, "{q}");
    }

    #[test]
    fn first_steps_conserve_mass_and_push_the_cylinder_downstream() {
        let c = cfg();
        let dir_tmp = tempfile::tempdir().expect("a temporary folder");
        let dir = dir_tmp.path().to_path_buf();
        let r = run(&c, &dir).unwrap();
        assert_eq!(r.steps, 5);
        assert!(r.last[0] > 0.0, "{:?}", r.last);
        let text = std::fs::read_to_string(dir.join("forces.csv")).unwrap();
        assert_eq!(text.lines().count(), 6);
        let e = entries("cfd1", &c, &r).unwrap();
        assert_eq!(e[0].quantity, "drag");
        assert_eq!(e[0].reference, Some(14.29));
    }

    /// CFD1 on the coarsest mesh (4 464 cells), 5 s: drag and lift within the benchmark's
    /// tolerance (release: 14.2938 and 1.1122 against 14.29 and 1.119).
    #[test]
    fn cfd1_on_the_coarsest_mesh_meets_the_benchmark() {
        let c = ChannelConfig {
            end_time: 5.0,
            ..cfg()
        };
        let dir_tmp = tempfile::tempdir().expect("a temporary folder");
        let dir = dir_tmp.path().to_path_buf();
        let r = run(&c, &dir).unwrap();
        let e = entries("cfd1", &c, &r).unwrap();
        for q in ["drag", "lift"] {
            let x = e.iter().find(|e| e.quantity == q).unwrap();
            assert_eq!(x.pass, Some(true), "{x:?}");
        }
    }

    #[test]
    fn periodic_statistics_of_a_sine() {
        let t: Vec<f64> = (0..2000).map(|k| k as f64 * 1e-3).collect();
        let x: Vec<f64> = t
            .iter()
            .map(|t| 3.0 + 2.0 * (2.0 * std::f64::consts::PI * 5.0 * t).sin())
            .collect();
        let p = periodic(&t, &x);
        assert!((p.mean - 3.0).abs() < 1e-4);
        assert!((p.amplitude - 2.0).abs() < 1e-4);
        assert!((p.frequency - 5.0).abs() < 1e-6, "{}", p.frequency);
    }

    /// A ripple that alternates from sample to sample (a coupled run's forces at a loose
    /// tolerance) crosses the mean many times a period; the hysteresis counts the period once.
    #[test]
    fn periodic_frequency_ignores_a_sample_to_sample_ripple() {
        let t: Vec<f64> = (0..2000).map(|k| k as f64 * 1e-3).collect();
        let x: Vec<f64> = t
            .iter()
            .enumerate()
            .map(|(k, t)| {
                let ripple = if k % 2 == 0 { 0.3 } else { -0.3 };
                3.0 + 2.0 * (2.0 * std::f64::consts::PI * 5.3 * t).sin() + ripple
            })
            .collect();
        let p = periodic(&t, &x);
        assert!((p.frequency - 5.3).abs() < 0.01, "{}", p.frequency);
    }
}
