//! Profiling driver of the fluid's side of a coupled run, without the other processes:
//! `coupled_steps DX WINDOWS ITERATIONS [THREADS]` builds the bench tank (case-1 waves, the
//! ice hole) at cell size DX (m), then runs WINDOWS coupling windows of ITERATIONS fluid
//! solves each, as the participant does (restore the start of the window, move the mesh to
//! the interface displacement, solve, relax the wave zones), with a prescribed heave and
//! pitch of the sheet. It prints the milliseconds per solve against a standalone step on the
//! same mesh (`perf record` splits the solve into its parts).
//! Environment: DT (window, s; default 0.0005), RADIUS (mesh-motion radius, m; default 0.25).

use fluid_solver::bench::{process_cpu_seconds, tank_config};
use fluid_solver::coupling::interface::FluidInterface;
use fluid_solver::tank::{self, ICE_PATCHES};
use fluid_solver::waves::Relaxation;
use fluid_solver::waves::WavesConfig;
use std::time::Instant;

fn main() {
    ipc_schema::logging::init();
    let a: Vec<String> = std::env::args().collect();
    let arg = |k: usize, d: f64| a.get(k).map_or(d, |s| s.parse().expect("number"));
    let dx = arg(1, 0.02);
    let windows = arg(2, 10.0) as usize;
    let iterations = arg(3, 4.0) as usize;
    let threads = arg(4, 1.0) as usize;
    let env = |k: &str, d: f64| std::env::var(k).map_or(d, |s| s.parse().expect(k));
    let dt = env("DT", 0.0005);
    let radius = env("RADIUS", 0.25);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    pool.install(|| {
        let cfg = tank_config(dx);
        // standalone steps on the same mesh
        let mut s = tank::solver(&cfg);
        let mut relax = Relaxation::new(&s, &WavesConfig::case1(), cfg.depth);
        let n_std = windows.max(4);
        let mut t_std = 0.0;
        let mut cpu_std = 0.0;
        let mut its_std = 0;
        let cpu = || process_cpu_seconds().unwrap_or(0.0);
        for k in 0..n_std + 2 {
            let t0 = Instant::now();
            let c0 = cpu();
            let r = s.step(dt).expect("step");
            let t = s.state.time;
            relax.apply(&mut s, t, dt);
            if k >= 2 {
                t_std += t0.elapsed().as_secs_f64();
                cpu_std += cpu() - c0;
                its_std += r.pressure_iterations;
            }
        }
        let cells = s.mesh.n_cells;
        // the coupled fluid
        let s = tank::solver(&cfg);
        let mut relax = Relaxation::new(&s, &WavesConfig::case1(), cfg.depth);
        let mut fp = FluidInterface::new(s, &ICE_PATCHES, radius);
        let pts = fp.interface();
        let x_mid = 0.5
            * (pts
                .points
                .iter()
                .map(|p| p[0])
                .fold(f64::INFINITY, f64::min)
                + pts
                    .points
                    .iter()
                    .map(|p| p[0])
                    .fold(f64::NEG_INFINITY, f64::max));
        let motion = |t: f64, scale: f64| {
            // heave and pitch from rest, a few mm, changing from iteration to iteration
            let w = 2.0 * std::f64::consts::PI / 0.8;
            let (c, sn) = ((w * t).cos(), (w * t).sin());
            let (h, th) = (0.002 * (1.0 - c) * scale, 0.004 * sn * sn * scale);
            let (hv, thv) = (0.002 * w * sn * scale, 0.008 * w * sn * c * scale);
            let mut d = Vec::new();
            let mut v = Vec::new();
            for p in &pts.points {
                let r = p[0] - x_mid;
                d.extend([0.0, h + th * r]);
                v.extend([0.0, hv + thv * r]);
            }
            (d, v)
        };
        let (mut t_solve, mut cpu_solve, mut its) = (0.0, 0.0, 0);
        for w in 0..windows + 1 {
            let t = w as f64 * dt;
            for k in 0..iterations {
                let (d, v) = motion(t + dt, 1.0 + 1e-3 * k as f64);
                let t0 = Instant::now();
                let c0 = cpu();
                fp.set_interface_motion(&d, &v).expect("motion");
                let r = fp.solve_step(dt).expect("solve");
                relax.apply(&mut fp.solver, t + dt, dt);
                let el = t0.elapsed().as_secs_f64();
                if w > 0 {
                    t_solve += el;
                    cpu_solve += cpu() - c0;
                    its += r.pressure_iterations;
                }
            }
            fp.advance();
        }
        let n = (windows * iterations) as f64;
        println!(
            "cells {cells} threads {threads} dt {dt} radius {radius}\n\
             standalone step {:.2} ms ({:.3} us/cell, {:.2} p its), CPU {:.2} ms\n\
             coupled solve   {:.2} ms ({:.3} us/cell, {:.2} p its), CPU {:.2} ms",
            t_std * 1e3 / n_std as f64,
            t_std * 1e6 / (n_std * cells) as f64,
            its_std as f64 / n_std as f64,
            cpu_std * 1e3 / n_std as f64,
            t_solve * 1e3 / n,
            t_solve * 1e6 / (n * cells as f64),
            its as f64 / n,
            cpu_solve * 1e3 / n,
        );
    });
}
