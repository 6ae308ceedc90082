//! How repeatable is the fluid's answer inside a coupling window? `coupled_noise DX WINDOWS`
//! builds the bench tank (case-1 waves, the ice hole) at cell size DX, runs WINDOWS windows
//! of one solve with a prescribed heave and pitch of the sheet, then solves the next window
//! several times: twice with the same interface motion (the second solve warm-started as a
//! coupling iteration is), and with the motion changed by a relative EPS (1e-6 … 1e-2). It
//! prints how far the interface forces of a repeated solve lie from the first ("noise") and
//! how far each perturbed solve moves them ("signal"): a quasi-Newton secant of a step of
//! relative size EPS is trustworthy only where the signal is far above the noise.
//! Environment: DT (window, s; default 0.0025), RADIUS (mesh-motion radius, m; 0.25).

use fluid_solver::bench::tank_config;
use fluid_solver::coupling::interface::FluidInterface;
use fluid_solver::tank::{self, ICE_PATCHES};
use fluid_solver::waves::Relaxation;
use fluid_solver::waves::WavesConfig;

fn norm(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

fn main() {
    ipc_schema::logging::init();
    let a: Vec<String> = std::env::args().collect();
    let arg = |k: usize, d: f64| a.get(k).map_or(d, |s| s.parse().expect("number"));
    let dx = arg(1, 0.02);
    let windows = arg(2, 200.0) as usize;
    let env = |k: &str, d: f64| std::env::var(k).map_or(d, |s| s.parse().expect(k));
    let dt = env("DT", 0.0025);
    let radius = env("RADIUS", 0.25);
    let cfg = tank_config(dx);
    let s = tank::solver(&cfg);
    let mut relax = Relaxation::new(&s, &WavesConfig::case1(), cfg.depth);
    let mut fp = FluidInterface::new(s, &ICE_PATCHES, radius);
    let pts = fp.interface();
    let xs: Vec<f64> = pts.points.iter().map(|p| p[0]).collect();
    let x_mid = 0.5
        * (xs.iter().copied().fold(f64::INFINITY, f64::min)
            + xs.iter().copied().fold(f64::NEG_INFINITY, f64::max));
    // heave and pitch from rest, a few mm; `scale` perturbs the motion of the last window
    let motion = |t: f64, scale: f64| {
        let w = 2.0 * std::f64::consts::PI / 0.8;
        let (c, sn) = ((w * t).cos(), (w * t).sin());
        let (h, th) = (0.002 * (1.0 - c), 0.004 * sn * sn);
        let (hv, thv) = (0.002 * w * sn, 0.008 * w * sn * c);
        let mut d = Vec::new();
        let mut v = Vec::new();
        for p in &pts.points {
            let r = p[0] - x_mid;
            d.extend([0.0, (h + th * r) * scale]);
            v.extend([0.0, (hv + thv * r) * scale]);
        }
        (d, v)
    };
    let solve = |fp: &mut FluidInterface, relax: &mut Relaxation, t: f64, scale: f64| {
        let (d, v) = motion(t + dt, scale);
        fp.set_interface_motion(&d, &v).expect("motion");
        fp.solve_step(dt).expect("solve");
        relax.apply(&mut fp.solver, t + dt, dt);
        fp.interface_forces()
    };
    for w in 0..windows {
        solve(&mut fp, &mut relax, w as f64 * dt, 1.0);
        fp.advance();
    }
    let t = windows as f64 * dt;
    let f0 = solve(&mut fp, &mut relax, t, 1.0);
    let size = norm(&f0, &vec![0.0; f0.len()]);
    let again = solve(&mut fp, &mut relax, t, 1.0);
    let again2 = solve(&mut fp, &mut relax, t, 1.0);
    println!(
        "cells {} dt {dt} t {t:.4}: |F| = {size:.4e} N/m\n\
         repeated solve: |dF|/|F| = {:.3e}, again {:.3e}",
        fp.solver.mesh.n_cells,
        norm(&again, &f0) / size,
        norm(&again2, &f0) / size
    );
    for eps in [1e-6, 1e-5, 1e-4, 1e-3, 1e-2] {
        let f = solve(&mut fp, &mut relax, t, 1.0 + eps);
        let back = solve(&mut fp, &mut relax, t, 1.0);
        println!(
            "motion x (1 + {eps:.0e}): |dF|/|F| = {:.3e} (per eps {:.3e}); back at 1: {:.3e}",
            norm(&f, &f0) / size,
            norm(&f, &f0) / size / eps,
            norm(&back, &f0) / size
        );
    }
}
