//! Verification cases, each a function of its mesh size so that `cargo test` runs
//! small versions and `solid-solver verify` the full ones. `run_all` writes the entries of
//! `results/verify/solid.json`, each with its tolerance and verdict; `solid-solver verify`
//! fails (non-zero exit, a table of the failures) when any entry fails.
//!
//! | case | quantity | reference | tolerance |
//! |---|---|---|---|
//! | `cantilever` | `tip_deflection`, `tip_deflection_<nx>x<ny>` (3 meshes) | Euler–Bernoulli P L³/(3D), plane-strain D | relative 1 % with 4 cells through the thickness; shown beside the reference with fewer |
//! | `freefree`, `cantilever` | `f1`, `f2`, `f3` | Euler–Bernoulli (β_n L)²/(2π L²) √(D/(ρt)) | relative 1 % |
//! | `csm1` | `ux_A`, `uy_A` | Turek & Hron (2006) | relative 1 % |
//! | `csm3` | `ux_A_mean`, `ux_A_amp`, `uy_A_mean`, `uy_A_amp`, `freq` | Turek & Hron (2006) | relative 2 % |
//! | `energy` | `drift` | 0 (undamped Newmark conserves energy) | absolute 1e-3 (acceptance: below 0.1 % over 50 periods) |
//! | `large_rotation` | `tip_rotation` | inextensible elastica ([`elastica_tip_rotation`], not published) | relative 1 % |
//! | `large_rotation` | `newton_iterations_max`, `_mean` | – | reported |
//!
//! The tolerances are the solid's acceptance criteria, asserted as well by the small versions in
//! `tests/verification.rs` (and the elastica's 1 % there): 1 % against the thin-beam theory,
//! which neglects shear and rotary inertia (t/L = 0.01: the Timoshenko correction of the
//! frequencies is 0.01–0.25 %, `beam::verify`), and against the static CSM1; 2 % for the
//! dynamic CSM3, whose last-period figures depend on the time step as well.
//!
//! Turek–Hron: the flag (0.35 m x 0.02 m, right end at x = 0.6, centred on y = 0.2) is
//! attached to the rigid cylinder (centre (0.2, 0.2), radius 0.05); as in the benchmark the
//! body is the rectangle x ∈ [0.2, 0.6], y ∈ [0.19, 0.21] minus the cylinder's disc,
//! clamped along the arc (`cases/verify/csm1`, `csm3`).

use crate::config::{Analysis, Fixed, Probe, SolidConfig, Traction};
use crate::modal;
use crate::run::read_case;
use crate::solver::Solid;
use ipc_schema::report::{Entry, Tolerance, VerifyReport};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// Ice of paper case 1 (Table 1): E (Pa), ν, ρ (kg/m³).
pub const ICE: (f64, f64, f64) = (1.6e9, 0.4, 905.0);
/// The paper's ice sheet: length and thickness (m).
pub const SHEET: (f64, f64) = (1.0, 0.01);

/// Turek & Hron (2006) CSM reference values of point A (m, Hz), as the feelpp toolbox
/// README `benchmarks/modules/csm/pages/TurekHron/README.adoc` quotes them (rows
/// `Reference [TurekHron]`).
pub mod turek_hron {
    /// CSM1 (static): u_x of point A (m).
    pub const CSM1_UX: f64 = -7.187e-3;
    /// CSM1 (static): u_y of point A (m).
    pub const CSM1_UY: f64 = -66.1e-3;
    /// CSM3 (dynamic): mean of u_x of point A (m).
    pub const CSM3_UX_MEAN: f64 = -14.305e-3;
    /// CSM3 (dynamic): amplitude of u_x of point A (m).
    pub const CSM3_UX_AMP: f64 = 14.305e-3;
    /// CSM3 (dynamic): mean of u_y of point A (m).
    pub const CSM3_UY_MEAN: f64 = -63.607e-3;
    /// CSM3 (dynamic): amplitude of u_y of point A (m).
    pub const CSM3_UY_AMP: f64 = 65.16e-3;
    /// CSM3 (dynamic): frequency of the oscillation of point A (Hz).
    pub const CSM3_FREQ: f64 = 1.0995;
}

/// β_n L of a free–free Euler–Bernoulli beam, n = 1, 2, 3 (the roots of cos βL cosh βL = 1
/// after the rigid modes).
pub const BETA_L_FREE_FREE: [f64; 3] = [4.730_04, 7.853_20, 10.995_61];
/// β_n L of a clamped–free (cantilever) Euler–Bernoulli beam, n = 1, 2, 3 (the roots of
/// cos βL cosh βL = −1).
pub const BETA_L_CLAMPED_FREE: [f64; 3] = [1.875_10, 4.694_09, 7.854_76];

fn sheet(cells: [usize; 2]) -> SolidConfig {
    let (e, nu, rho) = ICE;
    SolidConfig::rectangle(SHEET.0, SHEET.1, cells, rho, e, nu)
}

fn clamp_left(cfg: &mut SolidConfig) {
    cfg.fixed.push(Fixed {
        patch: Some("left".into()),
        point: None,
        components: crate::config::HeldComponents::Xy,
    });
}

fn probe(cfg: &mut SolidConfig, name: &str, position: [f64; 2]) {
    cfg.probe.push(Probe {
        name: name.into(),
        position,
    });
}

/// Euler–Bernoulli frequencies (Hz) for the given β_n L.
pub fn beam_frequencies(cfg: &SolidConfig, beta_l: &[f64; 3]) -> [f64; 3] {
    let d = cfg.bending_stiffness();
    let l = cfg.length;
    beta_l.map(|b| b * b / (2.0 * PI * l * l) * (d / (cfg.density * cfg.thickness)).sqrt())
}

/// Cantilever under a small end load P (uniform shear traction −P/t on the right end): tip
/// deflection at mid-thickness and the Euler–Bernoulli value P L³/(3D).
///
/// # Errors
/// Solver failures.
pub fn cantilever_tip(cells: [usize; 2]) -> Result<(f64, f64), BoxError> {
    let mut cfg = sheet(cells);
    clamp_left(&mut cfg);
    let d = cfg.bending_stiffness();
    // Small load: tip deflection 1e-4 L, so geometric nonlinearity is below 1e-8.
    let p = 3.0 * d * 1e-4 * cfg.length.powi(2);
    cfg.traction.push(Traction {
        patch: "right".into(),
        x: "0".into(),
        y: format!("{}", -p / cfg.thickness),
    });
    let (l, t) = (cfg.length, cfg.thickness);
    probe(&mut cfg, "tip", [l, 0.5 * t]);
    let mut solid = Solid::new(cfg)?;
    solid.static_step(1.0)?;
    let tip = solid.probe_values(solid.state())[0][1];
    let reference = -p * solid.config().length.powi(3) / (3.0 * d);
    Ok((tip, reference))
}

/// First three bending frequencies (Hz) of the sheet, free–free (`clamped = false`) or
/// clamped–free, and their Euler–Bernoulli references.
///
/// # Errors
/// Eigen-solver failures, or rigid modes that are not found where expected.
pub fn sheet_frequencies(
    cells: [usize; 2],
    clamped: bool,
) -> Result<([f64; 3], [f64; 3]), BoxError> {
    let mut cfg = sheet(cells);
    if clamped {
        clamp_left(&mut cfg);
    }
    let (beta, rigid) = if clamped {
        (&BETA_L_CLAMPED_FREE, 0)
    } else {
        (&BETA_L_FREE_FREE, 3)
    };
    let reference = beam_frequencies(&cfg, beta);
    let mut solid = Solid::new(cfg)?;
    let shift = -(2.0 * PI * 0.5 * reference[0]).powi(2);
    let modes = modal::lowest_modes(&mut solid, rigid + 3, shift)?;
    let f = modal::frequencies(&modes);
    if f.iter().take(rigid).any(|&fr| fr > 1e-3 * reference[0]) {
        return Err(format!("free-free sheet: expected 3 rigid modes, got {f:?} Hz").into());
    }
    Ok(([f[rigid], f[rigid + 1], f[rigid + 2]], reference))
}

/// Folder of the case files: `cases/` at the workspace root.
pub fn default_cases_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../cases")
}

/// Static Turek–Hron CSM1 from a configuration (the case file's, possibly with another
/// mesh): displacement (u_x, u_y) of point A (the first probe).
///
/// # Errors
/// Solver failures.
pub fn csm1(cfg: SolidConfig) -> Result<(f64, f64), BoxError> {
    let steps = cfg.load_steps;
    let mut solid = Solid::new(cfg)?;
    for k in 1..=steps {
        let rep = solid.static_step(k as f64 / steps as f64)?;
        tracing::debug!(step = k, iterations = rep.iterations, "csm1 load step");
    }
    let a = solid.probe_values(solid.state())[0];
    Ok((a[0], a[1]))
}

/// CSM3 results at point A: mean and amplitude of u_x, u_y and the frequency, over the last
/// full period (between the last two minima of u_y).
#[derive(Debug, Clone, Copy)]
pub struct Oscillation {
    /// Mean of u_x over the period, (max + min)/2 (m).
    pub ux_mean: f64,
    /// Amplitude of u_x over the period, (max − min)/2 (m).
    pub ux_amp: f64,
    /// Mean of u_y over the period, (max + min)/2 (m).
    pub uy_mean: f64,
    /// Amplitude of u_y over the period, (max − min)/2 (m).
    pub uy_amp: f64,
    /// Frequency 1/(t₁ − t₀) from the last two minima of u_y (Hz).
    pub freq: f64,
}

/// Mean, amplitude and frequency of the last full period of a sampled oscillation `y(t)` of
/// `x(t)` and `y(t)`; the minima of `y` are located by a parabola through three samples.
pub fn last_period(t: &[f64], x: &[f64], y: &[f64]) -> Option<Oscillation> {
    let mut minima = Vec::new();
    for k in 1..y.len().saturating_sub(1) {
        if y[k] < y[k - 1] && y[k] <= y[k + 1] {
            let (a, b, c) = (y[k - 1], y[k], y[k + 1]);
            let den = a - 2.0 * b + c;
            let off = if den > 0.0 { 0.5 * (a - c) / den } else { 0.0 };
            minima.push((k, t[k] + off * (t[k + 1] - t[k - 1]) * 0.5));
        }
    }
    let n = minima.len();
    if n < 2 {
        return None;
    }
    let (k0, t0) = minima[n - 2];
    let (k1, t1) = minima[n - 1];
    let range = |v: &[f64]| {
        let s = &v[k0..=k1];
        let hi = s.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let lo = s.iter().cloned().fold(f64::INFINITY, f64::min);
        (0.5 * (hi + lo), 0.5 * (hi - lo))
    };
    let (ux_mean, ux_amp) = range(x);
    let (uy_mean, uy_amp) = range(y);
    Some(Oscillation {
        ux_mean,
        ux_amp,
        uy_mean,
        uy_amp,
        freq: 1.0 / (t1 - t0),
    })
}

/// Dynamic Turek–Hron CSM3 from a configuration: runs to `end_time` and analyses point A.
///
/// # Errors
/// Solver failures, or fewer than two periods in the run.
pub fn csm3(cfg: SolidConfig) -> Result<Oscillation, BoxError> {
    let dt = cfg.time_step;
    let n = (cfg.end_time / dt).round() as usize;
    let mut solid = Solid::new(cfg)?;
    let (mut t, mut x, mut y) = (vec![0.0], vec![0.0], vec![0.0]);
    for _ in 0..n {
        solid.solve_step(dt)?;
        solid.advance();
        let a = solid.probe_values(solid.state())[0];
        t.push(solid.state().time);
        x.push(a[0]);
        y.push(a[1]);
    }
    last_period(&t, &x, &y).ok_or_else(|| "csm3: fewer than two periods of u_y".into())
}

/// Undamped free vibration of the clamped sheet (Newmark average acceleration), released from
/// the static shape under a tip load: largest relative deviation max_t |E(t) − E(0)|/E(0) of
/// the total energy (kinetic + strain) over `periods` periods of the first mode, with
/// `steps_per_period` steps per period.
///
/// # Errors
/// Solver failures.
pub fn energy_drift(
    cells: [usize; 2],
    periods: f64,
    steps_per_period: usize,
) -> Result<f64, BoxError> {
    let mut cfg = sheet(cells);
    clamp_left(&mut cfg);
    let d = cfg.bending_stiffness();
    // Tip deflection about 1% of the length.
    let p = 3.0 * d * 1e-2 / cfg.length.powi(2);
    let mut loaded = cfg.clone();
    loaded.traction.push(Traction {
        patch: "right".into(),
        x: "0".into(),
        y: format!("{}", -p / cfg.thickness),
    });
    let mut pre = Solid::new(loaded)?;
    pre.static_step(1.0)?;
    let u0 = pre.state().u.clone();
    let f1 = beam_frequencies(&cfg, &BETA_L_CLAMPED_FREE)[0];
    let mut solid = Solid::new(cfg)?;
    solid.set_initial_conditions(&u0, &vec![0.0; u0.len()])?;
    let e0 = solid.energies(&solid.state().clone()).total();
    let dt = 1.0 / (f1 * steps_per_period as f64);
    let n = (periods * steps_per_period as f64).round() as usize;
    let mut max_dev: f64 = 0.0;
    for _ in 0..n {
        solid.solve_step(dt)?;
        solid.advance();
        let e = solid.energies(&solid.state().clone()).total();
        max_dev = max_dev.max((e - e0).abs());
    }
    Ok(max_dev / e0.abs())
}

/// Cantilever sheet under a dead transverse end load P with P L²/D = `load`, ramped in
/// `steps` static load steps: tip rotation (degrees, of the end section) and the Newton
/// iterations of each load step.
///
/// # Errors
/// Solver failures.
pub fn large_rotation(
    cells: [usize; 2],
    load: f64,
    steps: usize,
) -> Result<(f64, Vec<usize>), BoxError> {
    let mut cfg = sheet(cells);
    clamp_left(&mut cfg);
    let p = load * cfg.bending_stiffness() / cfg.length.powi(2);
    cfg.traction.push(Traction {
        patch: "right".into(),
        x: "0".into(),
        y: format!("{}", -p / cfg.thickness),
    });
    let (l, t) = (cfg.length, cfg.thickness);
    probe(&mut cfg, "bottom", [l, 0.0]);
    probe(&mut cfg, "top", [l, t]);
    let mut solid = Solid::new(cfg)?;
    let mut its = Vec::with_capacity(steps);
    for k in 1..=steps {
        let rep = solid.static_step(k as f64 / steps as f64)?;
        its.push(rep.iterations);
    }
    let v = solid.probe_values(solid.state());
    // End section from bottom to top corner, reference (0, t).
    let (dx, dy) = (v[1][0] - v[0][0], t + v[1][1] - v[0][1]);
    Ok((dx.atan2(dy).to_degrees(), its))
}

/// Tip rotation (degrees) of the inextensible elastica under a dead end load with
/// P L²/D = `load`: θ'' = −k cos θ on s ∈ [0, 1], θ(0) = 0, θ'(1) = 0, by shooting on θ'(0)
/// with RK4. An independent check of [`large_rotation`] (not a published value).
pub fn elastica_tip_rotation(load: f64) -> f64 {
    let end_slope = |c: f64| {
        let n = 2000;
        let h = 1.0 / n as f64;
        let (mut th, mut w) = (0.0f64, c);
        let f = |th: f64| -load * th.cos();
        for _ in 0..n {
            let (k1t, k1w) = (w, f(th));
            let (k2t, k2w) = (w + 0.5 * h * k1w, f(th + 0.5 * h * k1t));
            let (k3t, k3w) = (w + 0.5 * h * k2w, f(th + 0.5 * h * k2t));
            let (k4t, k4w) = (w + h * k3w, f(th + h * k3t));
            th += h / 6.0 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t);
            w += h / 6.0 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w);
        }
        (th, w)
    };
    // θ'(0) = M(0)/D = k x_tip / L > 0 lies in (0, k]; bisection on θ'(1) = 0.
    let (mut lo, mut hi) = (0.0, load);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if end_slope(mid).1 > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    end_slope(0.5 * (lo + hi)).0.to_degrees()
}

/// Sizes used by [`run_all`].
#[derive(Debug, Clone, Copy)]
pub struct Sizes {
    /// Meshes (cells along x, through the thickness) of the cantilever tip deflection; the
    /// middle one also gives `tip_deflection`.
    pub cantilever: [[usize; 2]; 3],
    /// Mesh of the free–free and clamped–free frequencies.
    pub modes: [usize; 2],
    /// Mesh of CSM1 and CSM3 (`None`: the case files' meshes).
    pub csm: Option<[usize; 2]>,
    /// End time of CSM3 (s; `None`: the case file's).
    pub csm3_end_time: Option<f64>,
    /// Mesh of the energy-drift run.
    pub energy: [usize; 2],
    /// Time steps per period of the first bending mode in the energy-drift run.
    pub energy_steps_per_period: usize,
    /// Mesh of the large-rotation cantilever.
    pub large_rotation: [usize; 2],
}

impl Sizes {
    /// Full verification (release build): the paper's 100 x 4 mesh, CSM meshes of the case
    /// files.
    pub fn full() -> Self {
        Sizes {
            cantilever: [[50, 4], [100, 4], [200, 4]],
            modes: [100, 4],
            csm: None,
            csm3_end_time: None,
            energy: [50, 4],
            energy_steps_per_period: 100,
            large_rotation: [100, 4],
        }
    }

    /// A quick pass: coarser meshes, CSM3 to 5 s.
    pub fn quick() -> Self {
        Sizes {
            cantilever: [[25, 2], [50, 4], [100, 4]],
            modes: [50, 2],
            csm: Some([30, 2]),
            csm3_end_time: Some(5.0),
            energy: [20, 2],
            energy_steps_per_period: 50,
            large_rotation: [50, 2],
        }
    }
}

fn rel(v: f64, r: f64) -> f64 {
    (v - r).abs() / r.abs()
}

/// Relative tolerance of the cantilever, the frequencies, CSM1 and the large rotation.
pub const TOLERANCE: f64 = 0.01;
/// Relative tolerance of CSM3.
pub const CSM3_TOLERANCE: f64 = 0.02;
/// Largest relative energy drift over 50 periods.
pub const ENERGY_DRIFT: f64 = 1e-3;

/// Runs every case and writes the entries to `out` as they come.
///
/// # Errors
/// A case that cannot be read or run (entries so far stay in the file).
pub fn run_all(out: &Path, cases: &Path, sizes: Sizes) -> Result<VerifyReport, BoxError> {
    let mut report = VerifyReport::create(out)?;
    let push = |r: &mut VerifyReport,
                case: &str,
                q: &str,
                v: f64,
                reference: Option<f64>,
                unit: &str,
                tolerance: Option<Tolerance>| {
        if let Some(rv) = reference {
            tracing::info!(
                "{case} {q}: {v:.6e} vs {rv:.6e} {unit} ({:.3}%)",
                100.0 * rel(v, rv)
            );
        }
        let e = Entry::new(case, q, v, reference, unit);
        r.push(match tolerance {
            Some(t) => e.within(t),
            None => e,
        })
    };
    let tol = Some(Tolerance::Relative(TOLERANCE));

    // 1. Cantilever tip deflection on three meshes; `tip_deflection` is the paper's 100 x 4
    // mesh (or the middle one).
    for (k, cells) in sizes.cantilever.iter().enumerate() {
        let (v, r) = cantilever_tip(*cells)?;
        let name = format!("tip_deflection_{}x{}", cells[0], cells[1]);
        // acceptance: within 1 % at 4 cells through the thickness
        let t = if cells[1] >= 4 { tol } else { None };
        push(&mut report, "cantilever", &name, v, Some(r), "m", t)?;
        if k == 1 {
            push(
                &mut report,
                "cantilever",
                "tip_deflection",
                v,
                Some(r),
                "m",
                t,
            )?;
        }
    }

    // 2. Frequencies.
    for (case, clamped) in [("freefree", false), ("cantilever", true)] {
        let (f, r) = sheet_frequencies(sizes.modes, clamped)?;
        for i in 0..3 {
            push(
                &mut report,
                case,
                &format!("f{}", i + 1),
                f[i],
                Some(r[i]),
                "Hz",
                tol,
            )?;
        }
    }

    // 3. Turek–Hron CSM1 and CSM3 from their case folders.
    let mut c1 = read_case(&cases.join("verify/csm1"))?;
    if let Some(c) = sizes.csm {
        c1.cells = c;
    }
    c1.analysis = Analysis::Static;
    let (ux, uy) = csm1(c1)?;
    push(
        &mut report,
        "csm1",
        "ux_A",
        ux,
        Some(turek_hron::CSM1_UX),
        "m",
        tol,
    )?;
    push(
        &mut report,
        "csm1",
        "uy_A",
        uy,
        Some(turek_hron::CSM1_UY),
        "m",
        tol,
    )?;
    let mut c3 = read_case(&cases.join("verify/csm3"))?;
    if let Some(c) = sizes.csm {
        c3.cells = c;
    }
    if let Some(t) = sizes.csm3_end_time {
        c3.end_time = t;
    }
    let o = csm3(c3)?;
    use turek_hron as th;
    let tol3 = Some(Tolerance::Relative(CSM3_TOLERANCE));
    push(
        &mut report,
        "csm3",
        "ux_A_mean",
        o.ux_mean,
        Some(th::CSM3_UX_MEAN),
        "m",
        tol3,
    )?;
    push(
        &mut report,
        "csm3",
        "ux_A_amp",
        o.ux_amp,
        Some(th::CSM3_UX_AMP),
        "m",
        tol3,
    )?;
    push(
        &mut report,
        "csm3",
        "uy_A_mean",
        o.uy_mean,
        Some(th::CSM3_UY_MEAN),
        "m",
        tol3,
    )?;
    push(
        &mut report,
        "csm3",
        "uy_A_amp",
        o.uy_amp,
        Some(th::CSM3_UY_AMP),
        "m",
        tol3,
    )?;
    push(
        &mut report,
        "csm3",
        "freq",
        o.freq,
        Some(th::CSM3_FREQ),
        "Hz",
        tol3,
    )?;

    // 4. Energy drift over 50 periods.
    let drift = energy_drift(sizes.energy, 50.0, sizes.energy_steps_per_period)?;
    let drift_tol = Some(Tolerance::Absolute(ENERGY_DRIFT));
    push(
        &mut report,
        "energy",
        "drift",
        drift,
        Some(0.0),
        "1",
        drift_tol,
    )?;

    // 5. Large rotation.
    let load = 5.0;
    let (rot, its) = large_rotation(sizes.large_rotation, load, 10)?;
    let elastica = elastica_tip_rotation(load);
    tracing::info!(
        "large_rotation: tip rotation {rot:.3} deg (inextensible elastica {elastica:.3} deg), \
         Newton iterations per load step {its:?}"
    );
    push(
        &mut report,
        "large_rotation",
        "tip_rotation",
        rot.abs(),
        Some(elastica.abs()),
        "deg",
        tol,
    )?;
    let max = its.iter().copied().max().unwrap_or(0);
    let mean = its.iter().sum::<usize>() as f64 / its.len().max(1) as f64;
    push(
        &mut report,
        "large_rotation",
        "newton_iterations_max",
        max as f64,
        None,
        "1",
        None,
    )?;
    push(
        &mut report,
        "large_rotation",
        "newton_iterations_mean",
        mean,
        None,
        "1",
        None,
    )?;
    Ok(report)
}
