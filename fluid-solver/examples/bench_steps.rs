//! Profiling driver: `bench_steps DX WARMUP STEPS [THREADS]` times the bench tank at cell
//! size DX (m) and prints cells, µs per cell-step, pressure iterations per step and a
//! checksum of the final state (to compare runs before and after a change). Environment:
//! SCHEME (time scheme of the tank), P_TOL (pressure tolerance, m/s).

fn main() {
    ipc_schema::logging::init();
    let a: Vec<String> = std::env::args().collect();
    let dx: f64 = a.get(1).map_or(0.02, |s| s.parse().expect("DX"));
    let warmup: usize = a.get(2).map_or(2, |s| s.parse().expect("WARMUP"));
    let steps: usize = a.get(3).map_or(5, |s| s.parse().expect("STEPS"));
    let threads: usize = a.get(4).map_or(1, |s| s.parse().expect("THREADS"));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    pool.install(|| {
        use fluid_solver::bench::tank_config;
        use fluid_solver::waves::{Relaxation, WavesConfig};
        use fluid_solver::tank;
        let mut cfg = tank_config(dx);
        if let Ok(scheme) = std::env::var("SCHEME") {
            // euler (the bench's), euler-cn or backward
            cfg.time_scheme = scheme.parse().expect("SCHEME");
        }
        if let Ok(tol) = std::env::var("P_TOL") {
            // pressure tolerance as a velocity (m/s), from the start (the hydrostatic
            // initial p_rgh is solved with it too)
            cfg.pressure_tolerance = tol.parse().expect("P_TOL");
        }
        let mut s = tank::solver(&cfg);
        let mut relax = Relaxation::new(&s, &WavesConfig::case1(), cfg.depth);
        let mut its = 0;
        let mut u_its = 0;
        let mut t0 = std::time::Instant::now();
        for k in 0..warmup + steps {
            if k == warmup {
                t0 = std::time::Instant::now();
                its = 0;
                u_its = 0;
            }
            let r = s.step(cfg.dt).expect("step");
            let t = s.state.time;
            relax.apply(&mut s, t, cfg.dt);
            its += r.pressure_iterations;
            u_its += r.momentum_iterations;
        }
        let el = t0.elapsed().as_secs_f64();
        let n = s.mesh.n_cells;
        let usum: f64 = s.state.u.iter().map(|u| u[0].abs() + u[1].abs()).sum();
        let psum: f64 = s.state.p_rgh.iter().map(|p| p.abs()).sum();
        let asum: f64 = s.state.alpha.iter().sum();
        // FNV-1a over the bits of the state: equal only for bitwise equal results
        let mut hash: u64 = 0xcbf29ce484222325;
        let u = s.state.u.iter().flatten();
        for v in u
            .chain(&s.state.p_rgh)
            .chain(&s.state.alpha)
            .chain(&s.state.phi)
        {
            hash = (hash ^ v.to_bits()).wrapping_mul(0x100000001b3);
        }
        println!(
            "cells {n} threads {threads} us_per_cell_step {:.4} p_its_per_step {:.2} u_its_per_step {:.2} \
             sum|u| {usum:.12e} sum|p| {psum:.12e} sum(alpha) {asum:.12e} hash {hash:016x}",
            el * 1e6 / (n * steps) as f64,
            its as f64 / steps as f64,
            u_its as f64 / steps as f64
        );
    });
}
