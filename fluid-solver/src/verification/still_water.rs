//! Still water in the tank with the floating ice sheet: the water must stay at rest, keep
//! its volume, and carry the ice (buoyancy balance).
//!
//! * **Checked:** the largest speed, the water volume, the bounds of α and the vertical
//!   fluid force on the ice over its weight, minus one (`buoyancy_balance`), over the case's
//!   end time (`cases/verify/still_water`: the case-1 tank, 10 s).
//! * **Reference:** exact: rest, no drift, α in [0, 1], and the two-phase hydrostatic
//!   balance, whose air column on the freeboard adds ρ_air (t − d)/(ρ_ice t) ≈ 1.05e-4 to
//!   F/W − 1 (`buoyancy_balance_exact`; no published number).
//! * **Tolerance:** the acceptance: absolute 1e-3 m/s on the speed, 1e-10 on the volume drift,
//!   1e-6 on α, 1e-4 on the buoyancy balance against the exact value (acceptance: two-phase
//!   solvers get the balance wrong surprisingly often); with the consistent face buoyancy
//!   of the p_rgh formulation they are met at round-off.

use crate::config::TankConfig;
use crate::solver::SolveError;
use crate::tank::{ice_vertical_force, solver};

/// Still-water results.
#[derive(Debug, Clone, PartialEq)]
pub struct StillWaterResult {
    /// Largest |U| of any cell at the end of any step (m/s; spurious currents).
    pub max_speed: f64,
    /// Relative change of the water volume Σ α V over the run.
    pub volume_drift: f64,
    /// Smallest cell α of any step.
    pub alpha_min: f64,
    /// Largest cell α of any step.
    pub alpha_max: f64,
    /// Vertical fluid force on the ice patches over ρ_ice g L t, minus one.
    pub buoyancy_balance: f64,
    /// The same from the exact hydrostatic two-phase state: the air column adds
    /// ρ_air (t − d) / (ρ_ice t).
    pub buoyancy_balance_exact: f64,
    /// Steps taken.
    pub steps: usize,
    /// Cells of the mesh.
    pub cells: usize,
}

/// Runs still water for `cfg.end_time` (no waves).
pub fn still_water(cfg: &TankConfig) -> Result<StillWaterResult, SolveError> {
    let mut s = solver(cfg);
    let v0 = s.water_volume();
    let (mut amin, mut amax, mut umax) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
    let mut steps = 0;
    while s.state.time < cfg.end_time - 1e-9 {
        let dt = cfg.dt.min(cfg.end_time - s.state.time);
        let r = s.step(dt)?;
        steps += 1;
        amin = amin.min(r.alpha_min);
        amax = amax.max(r.alpha_max);
        let speed = s
            .state
            .u
            .iter()
            .map(|u| u[0].hypot(u[1]))
            .fold(0.0, f64::max);
        umax = umax.max(speed);
        if steps % 200 == 0 {
            tracing::info!(
                time = s.state.time,
                max_speed = umax,
                p_iters = r.pressure_iterations,
                "still water"
            );
        }
    }
    let (bb, exact) = match &cfg.ice {
        Some(ice) => {
            let w = ice.density * 9.81 * ice.length * ice.thickness;
            let rho_air = s.settings.phases.rho_air;
            (
                ice_vertical_force(&s) / w - 1.0,
                rho_air * (ice.thickness - ice.draft()) / (ice.density * ice.thickness),
            )
        }
        None => (f64::NAN, f64::NAN),
    };
    Ok(StillWaterResult {
        max_speed: umax,
        volume_drift: (s.water_volume() - v0) / v0,
        alpha_min: amin,
        alpha_max: amax,
        buoyancy_balance: bb,
        buoyancy_balance_exact: exact,
        steps,
        cells: s.mesh.n_cells,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::IceConfig;

    fn small() -> TankConfig {
        TankConfig {
            length: 2.0,
            height: 0.5,
            depth: 0.3,
            dx: 0.04,
            dy_surface: 0.004,
            band_half_height: 0.02,
            cells_below: 8,
            cells_above: 6,
            grading: 4.0,
            dt: 0.01,
            max_courant: None,
            max_interface_courant: None,
            still_water_line: true,
            end_time: 0.5,
            time_scheme: crate::solver::TimeScheme::Backward,
            alpha_subcycles: 1,
            pressure_correctors: crate::config::DEFAULT_TANK_CORRECTORS,
            pressure_tolerance: 1e-13,
            flux_correction_tolerance: None,
            max_failed_steps: crate::solver::DEFAULT_MAX_FAILED_STEPS,
            ice: Some(IceConfig {
                length: 0.8,
                ..IceConfig::paper(0.6)
            }),
        }
    }

    #[test]
    fn still_water_with_floating_ice_stays_still() {
        let r = still_water(&small()).unwrap();
        assert!(r.max_speed < 1e-9, "{r:?}");
        assert!(r.volume_drift.abs() < 1e-12, "{r:?}");
        assert!(r.alpha_min >= -1e-9 && r.alpha_max <= 1.0 + 1e-9, "{r:?}");
        assert!(
            (r.buoyancy_balance - r.buoyancy_balance_exact).abs() < 1e-8,
            "{r:?}"
        );
    }
}
