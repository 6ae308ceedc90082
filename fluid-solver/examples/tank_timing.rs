//! Times the benchmark tank at one cell size: `tank_timing DX [WARMUP] [STEPS] [THREADS]`.

fn main() {
    ipc_schema::logging::init();
    let a: Vec<String> = std::env::args().collect();
    let dx: f64 = a.get(1).map_or(0.01, |s| s.parse().expect("DX"));
    let warmup: usize = a.get(2).map_or(5, |s| s.parse().expect("WARMUP"));
    let steps: usize = a.get(3).map_or(20, |s| s.parse().expect("STEPS"));
    let threads: usize = a.get(4).map_or(1, |s| s.parse().expect("THREADS"));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    let t = pool
        .install(|| fluid_solver::bench::time_tank(dx, warmup, steps))
        .expect("run");
    println!(
        "dx {dx} threads {threads} cells {} steps {} us/cell-step {:.3} p-its/step {:.2}",
        t.cells, t.steps, t.us_per_cell_step, t.pressure_iterations_mean
    );
}
