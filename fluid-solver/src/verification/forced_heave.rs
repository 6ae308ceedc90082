//! Forced heave: the ice sheet moved rigidly, `y = A (1 − cos ωt)`, in still water. The vertical
//! force amplitude is compared with the hydrostatic restoring force ρ g L A, and the waves
//! radiated to both sides (gauges at equal distances from the sheet) must be equal.
//!
//! * **Checked:** `radiated_asymmetry` |a_left − a_right| / mean of the first-harmonic wave
//!   amplitudes at equal distances left and right of the sheet; the water volume.
//! * **Reference:** symmetry (exact: 0) and conservation (0). The force amplitude is shown
//!   beside the hydrostatic ρ_w g L A without a verdict: at the verification's 1 s period
//!   added mass and radiation damping change it (no closed form here).
//! * **Tolerance:** absolute 0.02 on the asymmetry (acceptance: equal within 2 %),
//!   1e-10 on the volume drift (the unit test's bound).

use super::harmonic::harmonic_amplitude;
use crate::config::TankConfig;
use crate::coupling::interface::FluidInterface;
use crate::io::probes;
use crate::solver::SolveError;
use crate::tank;

/// Forced-heave settings.
#[derive(Debug, Clone, PartialEq)]
pub struct HeaveRun {
    /// The tank; without an ice sheet, a 1 m long, 0.01 m thick sheet (ρ 905 kg/m³) at
    /// 0.4 of the tank length is used.
    pub tank: TankConfig,
    /// Heave amplitude A (m).
    pub amplitude: f64,
    /// Period (s).
    pub period: f64,
    /// Number of periods simulated; the last `fit_periods` are analysed.
    pub periods: usize,
    /// Number of final periods analysed (at most `periods`).
    pub fit_periods: usize,
    /// Gauge distance from each end of the sheet (m).
    pub gauge_distance: f64,
    /// Mesh-motion radius (m).
    pub radius: f64,
}

/// Results.
#[derive(Debug, Clone, PartialEq)]
pub struct HeaveResult {
    /// First-harmonic amplitude of the vertical fluid force on the ice (N per m width).
    pub force_amplitude: f64,
    /// ρ_w g L A, the open-water hydrostatic force amplitude (N per m width).
    pub hydrostatic: f64,
    /// First-harmonic amplitude of the elevation at the gauge before the sheet (m).
    pub wave_left: f64,
    /// First-harmonic amplitude of the elevation at the gauge after the sheet (m).
    pub wave_right: f64,
    /// |a_left − a_right| / mean.
    pub radiated_asymmetry: f64,
    /// Relative change of the water volume Σ α V over the run.
    pub volume_drift: f64,
    /// Steps taken.
    pub steps: usize,
}

/// Heaves the ice sheet rigidly, `y = A (1 − cos ωt)` (starting at rest), for `periods`
/// periods at the tank's `dt` and fits the force and the radiated waves over the last
/// `fit_periods`. Fails if a step fails.
pub fn run(cfg: &HeaveRun) -> Result<HeaveResult, SolveError> {
    let ice = cfg
        .tank
        .ice
        .clone()
        .unwrap_or_else(|| crate::config::IceConfig::paper(0.4 * cfg.tank.length));
    let mut tcfg = cfg.tank.clone();
    tcfg.ice = Some(ice.clone());
    let s = tank::solver(&tcfg);
    let v0 = s.water_volume();
    let mut p = FluidInterface::new(s, &tank::ICE_PATCHES, cfg.radius);
    let n = p.n_points();
    let omega = 2.0 * std::f64::consts::PI / cfg.period;
    let dt = tcfg.dt;
    let steps = (cfg.periods as f64 * cfg.period / dt).round() as usize;
    let t_fit = (cfg.periods - cfg.fit_periods) as f64 * cfg.period;
    let xl = ice.x0 - cfg.gauge_distance;
    let xr = ice.x0 + ice.length + cfg.gauge_distance;
    let (mut force, mut gl, mut gr) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..steps {
        let t = (k + 1) as f64 * dt;
        // y = A (1 − cos ωt): starts at rest, so the start excites little sloshing
        let y = cfg.amplitude * (1.0 - (omega * t).cos());
        let vy = cfg.amplitude * omega * (omega * t).sin();
        let d: Vec<f64> = (0..n).flat_map(|_| [0.0, y]).collect();
        let v: Vec<f64> = (0..n).flat_map(|_| [0.0, vy]).collect();
        p.set_interface_motion(&d, &v)
            .map_err(|e| SolveError::Diverged {
                step: k + 1,
                time: t,
                cause: e.to_string(),
            })?;
        p.solve_step(dt).map_err(|e| match e {
            crate::coupling::interface::ApiError::Solve(s) => s,
            other => SolveError::Diverged {
                step: k + 1,
                time: t,
                cause: other.to_string(),
            },
        })?;
        p.advance();
        if t >= t_fit - 1e-12 {
            force.push((t, tank::ice_vertical_force(&p.solver)));
            gl.push((t, probes::gauge_elevation(&p.solver, xl, tcfg.depth)));
            gr.push((t, probes::gauge_elevation(&p.solver, xr, tcfg.depth)));
        }
        if (k + 1) % 200 == 0 {
            tracing::info!(time = t, "forced heave");
        }
    }
    let fa = harmonic_amplitude(&force, omega);
    let (al, ar) = (
        harmonic_amplitude(&gl, omega),
        harmonic_amplitude(&gr, omega),
    );
    Ok(HeaveResult {
        force_amplitude: fa,
        hydrostatic: 1000.0 * 9.81 * ice.length * cfg.amplitude,
        wave_left: al,
        wave_right: ar,
        radiated_asymmetry: (al - ar).abs() / (0.5 * (al + ar)),
        volume_drift: (p.solver.water_volume() - v0) / v0,
        steps,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_heave_is_symmetric_and_near_hydrostatic() {
        let tank = TankConfig {
            length: 4.0,
            height: 0.5,
            depth: 0.3,
            dx: 0.05,
            dy_surface: 0.004,
            band_half_height: 0.02,
            cells_below: 8,
            cells_above: 6,
            grading: 4.0,
            dt: 0.05,
            max_courant: None,
            max_interface_courant: None,
            still_water_line: true,
            end_time: 1.0,
            time_scheme: crate::solver::TimeScheme::Backward,
            alpha_subcycles: 1,
            pressure_correctors: crate::config::DEFAULT_TANK_CORRECTORS,
            pressure_tolerance: 1e-13,
            flux_correction_tolerance: None,
            max_failed_steps: crate::solver::DEFAULT_MAX_FAILED_STEPS,
            ice: Some(crate::config::IceConfig::paper(1.5)),
        };
        let r = run(&HeaveRun {
            tank,
            amplitude: 0.001,
            // far slower than the tank's first sloshing mode (about 4.7 s): quasi-static
            period: 20.0,
            periods: 1,
            fit_periods: 1,
            gauge_distance: 0.5,
            radius: 0.15,
        })
        .unwrap();
        assert!(r.volume_drift.abs() < 1e-10, "{r:?}");
        assert!(r.radiated_asymmetry < 0.05, "{r:?}");
        // quasi-static in a closed tank: the displaced water raises the whole free surface by
        // A L / (L_tank - L), so F = rho g L A L_tank / (L_tank - L) = 4/3 of the open-water value
        let ratio = r.force_amplitude / r.hydrostatic;
        assert!((ratio / (4.0 / 3.0) - 1.0).abs() < 0.08, "{ratio} {r:?}");
    }
}
