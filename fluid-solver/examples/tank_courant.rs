//! Where the Courant number of a tank with a fixed ice sheet comes from, and which step it
//! allows: `tank_courant CASE_DIR END_TIME MAX_COURANT [THREADS]` runs the fluid of a coupled
//! case (`[fluid.tank]`, `[waves]`) standalone with the sheet held still, with the step
//! adapted to MAX_COURANT, and prints every 0.5 s the step and the largest Courant number in
//! the water (α > 0.99), at the interface (0.01 ≤ α ≤ 0.99) and in the air (α < 0.01), with
//! the place of the largest one. It tells how large the coupled windows of adaptive time
//! windows could be in developed waves, without the cost of a coupled run.

// Cell loops index several arrays by the same cell number, as in the library.
#![allow(clippy::needless_range_loop)]

use fluid_solver::coupling::participant::read_case;
use fluid_solver::tank;
use fluid_solver::waves::Relaxation;
use std::path::Path;

fn main() {
    ipc_schema::logging::init();
    let a: Vec<String> = std::env::args().collect();
    let case = a.get(1).map_or("cases/case01-paper", String::as_str);
    let end: f64 = a.get(2).map_or(10.0, |s| s.parse().expect("END_TIME"));
    let max_co: f64 = a.get(3).map_or(0.25, |s| s.parse().expect("MAX_COURANT"));
    let threads: usize = a.get(4).map_or(2, |s| s.parse().expect("THREADS"));
    let c = match read_case(Path::new(case)) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    pool.install(|| {
        let mut s = tank::solver(&c.tank);
        let mut relax = c
            .waves
            .as_ref()
            .map(|w| Relaxation::new(&s, w, c.tank.depth));
        let mut dt = c.tank.dt;
        let mut next_report = 0.5;
        let (mut steps, mut t0) = (0usize, std::time::Instant::now());
        println!(
            "time_s dt_s steps courant co_water co_interface co_air where_x where_y where_alpha wall_s"
        );
        while s.state.time < end {
            dt = s.adaptive_dt(dt, max_co, None, 0.02).min(end - s.state.time);
            let r = s.step(dt).expect("step");
            let t = s.state.time;
            if let Some(z) = &mut relax {
                z.apply(&mut s, t, dt);
            }
            steps += 1;
            if t >= next_report - 1e-12 {
                next_report += 0.5;
                // per-cell Courant number of the next step: Σ outflow |φ − φ_mesh| dt / (2V)
                let m = &s.mesh;
                let mut out = vec![0.0; m.n_cells];
                let mp = s.mesh_flux();
                for f in 0..m.n_faces() {
                    let q = (s.state.phi[f] - mp.get(f).copied().unwrap_or(0.0)).abs();
                    out[m.owner[f]] += q;
                    if f < m.n_internal() {
                        out[m.neighbour[f]] += q;
                    }
                }
                let (mut w, mut i, mut air) = (0.0f64, 0.0f64, 0.0f64);
                let mut worst = (0.0, 0usize);
                for c in 0..m.n_cells {
                    let co = 0.5 * out[c] * dt / m.volumes[c];
                    let al = s.state.alpha[c];
                    if al > 0.99 {
                        w = w.max(co);
                    } else if al >= 0.01 {
                        i = i.max(co);
                    } else {
                        air = air.max(co);
                    }
                    if co > worst.0 {
                        worst = (co, c);
                    }
                }
                let x = m.cell_centres[worst.1];
                println!(
                    "{t:.3} {dt:.4e} {steps} {:.3} {w:.3} {i:.3} {air:.3} {:.3} {:.4} {:.3} {:.1}",
                    r.courant,
                    x[0],
                    x[1],
                    s.state.alpha[worst.1],
                    t0.elapsed().as_secs_f64()
                );
                steps = 0;
                t0 = std::time::Instant::now();
            }
        }
    });
}
