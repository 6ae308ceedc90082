//! The time order of the two-phase step on a moving mesh: `heave_order SCHEME DT [DT ...]`
//! heaves the case-1 ice sheet rigidly (y = A (1 − cos ωt), A = 2 mm, period 1 s, 4 periods,
//! the last 2 analysed) in still water of a coarse case-1 tank (dx 0.04 m, 10 cells in the
//! free-surface band) at each step DT with the time scheme SCHEME, and prints the force
//! amplitude and the waves radiated 1.5 m to each side. Differences between successive
//! halvings of DT shrink by 2 for a first-order step and by 4 for a second-order one.
//!
//! Measured 2026-12-24 (force amplitude, N per m, at DT = 8, 4, 2, 1 ms):
//!
//! * `euler`: 19.922, 19.161, 18.766, 18.565 (differences 0.761, 0.395, 0.201: first order;
//!   extrapolated 18.36, so +1.1 % at 1 ms);
//! * an attempt at BDF2 for the two-phase step on the moving mesh (not in the tree: the coarse
//!   coupled case 19 blew up with it at t = 5 s; here `backward` runs Euler on a moving mesh,
//!   as `Solver::step` says), with the mid-step extrapolated α flux made divergence-free
//!   again with the walls' given fluxes: 19.182, 18.776, 18.572, 18.460 (differences 0.406,
//!   0.204, 0.112: still first order, with half Euler's error). Some other part of the
//!   two-phase step on a moving mesh is first order in time.
//!
//! The radiated waves (3.39e-3 m) change by less than 0.2 % over the same steps, and the
//! water volume is kept to 1e-13.

use fluid_solver::config::{IceConfig, TankConfig};
use fluid_solver::verification::forced_heave::{HeaveRun, run};

fn main() {
    ipc_schema::logging::init();
    let a: Vec<String> = std::env::args().collect();
    let scheme = a.get(1).map_or("euler", String::as_str);
    let dts: Vec<f64> = a[2..].iter().map(|s| s.parse().expect("DT")).collect();
    for dt in dts {
        let tank = TankConfig {
            length: 12.0,
            height: 1.5,
            depth: 0.9,
            dx: 0.04,
            dy_surface: 0.004,
            band_half_height: 0.02,
            cells_below: 20,
            cells_above: 12,
            grading: 8.0,
            dt,
            max_courant: None,
            max_interface_courant: None,
            still_water_line: true,
            end_time: 4.0,
            time_scheme: scheme.parse().expect("a time scheme"),
            alpha_subcycles: 1,
            pressure_correctors: fluid_solver::config::DEFAULT_TANK_CORRECTORS,
            pressure_tolerance: 1e-12,
            flux_correction_tolerance: None,
            max_failed_steps: 10,
            ice: Some(IceConfig::paper(5.5)),
        };
        let t0 = std::time::Instant::now();
        let r = run(&HeaveRun {
            tank,
            amplitude: 0.002,
            period: 1.0,
            periods: 4,
            fit_periods: 2,
            gauge_distance: 1.5,
            radius: 0.3,
        })
        .expect("the heave runs");
        println!(
            "{scheme} dt {dt:e} force {:.8e} left {:.8e} right {:.8e} volume_drift {:.2e} wall {:.1} s",
            r.force_amplitude,
            r.wave_left,
            r.wave_right,
            r.volume_drift,
            t0.elapsed().as_secs_f64()
        );
    }
}
