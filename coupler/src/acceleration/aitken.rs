//! Aitken's dynamic relaxation (paper eq. 18–19).

use super::{Acceleration, AccelerationInfo, StateError, check_lengths, dot, relax, residual};
use serde::{Deserialize, Serialize};

/// Aitken relaxation, paper eq. 18–19:
///
/// ```text
/// ωᵏ = ωᵏ⁻¹ · [1 − (rᵏ · Δrᵏ) / (Δrᵏ · Δrᵏ)],   Δrᵏ = rᵏ − rᵏ⁻¹,
/// xᵏ⁺¹ = xᵏ + ωᵏ rᵏ,
/// ```
///
/// which is the secant step of the scalar model r(x) along the last direction,
/// ωᵏ = −ωᵏ⁻¹ (rᵏ⁻¹ · Δrᵏ)/|Δrᵏ|².
///
/// Bounds: ω is kept in [`min_relaxation`, `max_relaxation`], positive. In Dirichlet–Neumann
/// coupling with added mass the interface map's eigenvalues λ are ≤ 0 and the optimal factor
/// 1/(1 − λ) lies in (0, 1]; a negative secant estimate comes from noise or from mixing
/// modes, and stepping with it amplifies the residual. A non-positive estimate restarts the
/// secant from `initial_relaxation`. (Keeping the sign, as an earlier version did, made the
/// coarse case 19 cycle through ω ≈ −0.8 every six iterations; clamping it to
/// `min_relaxation` instead stalled the iteration at ω = 1e-4; neither converged in 50.)
///
/// First coupling iteration of a time window: in the first window ω = `initial_relaxation`;
/// in later windows the last factor of the previous window, its magnitude capped at
/// `initial_relaxation` (a window's first residual is dominated by the predictor error, so a
/// factor tuned at the end of the last window may be too bold). When Δr = 0 the factor is kept.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Aitken {
    initial_relaxation: f64,
    min_relaxation: f64,
    max_relaxation: f64,
    /// Factor of the last update.
    omega: f64,
    /// Residual of the previous coupling iteration of this window, if any.
    previous_residual: Option<Vec<f64>>,
    len: Option<usize>,
}

impl Aitken {
    /// Aitken with the first factor `initial_relaxation` and |ω| bounded to
    /// [`min_relaxation`, `max_relaxation`].
    pub fn new(initial_relaxation: f64, min_relaxation: f64, max_relaxation: f64) -> Self {
        Aitken {
            initial_relaxation,
            min_relaxation,
            max_relaxation,
            omega: initial_relaxation,
            previous_residual: None,
            len: None,
        }
    }

    fn bounded(&self, omega: f64) -> f64 {
        if omega.is_nan() || omega <= 0.0 {
            self.initial_relaxation
        } else {
            omega.clamp(self.min_relaxation, self.max_relaxation)
        }
    }
}

impl Acceleration for Aitken {
    fn name(&self) -> &'static str {
        "aitken"
    }

    fn update(&mut self, x: &[f64], x_tilde: &[f64]) -> Vec<f64> {
        check_lengths(&mut self.len, x, x_tilde);
        let r = residual(x, x_tilde);
        if let Some(previous) = &self.previous_residual {
            let dr = residual(previous, &r);
            let dr2 = dot(&dr, &dr);
            if dr2 > 0.0 {
                // eq. 18 with Res = rᵏ, ΔRes = rᵏ − rᵏ⁻¹
                self.omega = self.bounded(self.omega * (1.0 - dot(&r, &dr) / dr2));
            }
        }
        let next = relax(x, &r, self.omega);
        self.previous_residual = Some(r);
        next
    }

    fn end_time_window(&mut self) {
        self.previous_residual = None;
        self.omega = self.omega.min(self.initial_relaxation);
    }

    fn info(&self) -> AccelerationInfo {
        AccelerationInfo {
            relaxation: Some(self.omega),
            ..Default::default()
        }
    }

    fn save_state(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or_default()
    }

    fn load_state(&mut self, state: &serde_json::Value) -> Result<(), StateError> {
        *self = super::restore("aitken", state)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::verify::{LinearProblem, solve_fixed_point};

    /// Scalar linear map x̃ = a x + b: after one relaxation step the secant is exact, so the
    /// second update lands on the fixed point x* = b / (1 − a) whatever ω₀ was.
    #[test]
    fn scalar_linear_map_is_solved_by_the_second_update() {
        let (a, b) = (-18.0, 2.0);
        let exact = b / (1.0 - a);
        let mut aitken = Aitken::new(0.5, 1e-4, 1.0);
        let map = |x: f64| a * x + b;
        let x1 = aitken.update(&[0.0], &[map(0.0)])[0];
        assert_eq!(aitken.info().relaxation, Some(0.5));
        let x2 = aitken.update(&[x1], &[map(x1)])[0];
        assert!((x2 - exact).abs() < 1e-14, "{x2} vs {exact}");
        // optimal factor 1/(1 − a) = 1/19
        let omega = aitken.info().relaxation.unwrap_or_default();
        assert!((omega - 1.0 / 19.0).abs() < 1e-14, "{omega}");
    }

    #[test]
    fn factor_is_bounded_and_restarted_per_window() {
        // a = 0.999: the optimal factor 1000 is cut to max_relaxation
        let mut aitken = Aitken::new(0.5, 1e-4, 1.0);
        let map = |x: f64| 0.999 * x + 1.0;
        let x1 = aitken.update(&[0.0], &[map(0.0)])[0];
        aitken.update(&[x1], &[map(x1)]);
        assert_eq!(aitken.info().relaxation, Some(1.0));
        aitken.end_time_window();
        assert_eq!(aitken.info().relaxation, Some(0.5));
        // a negative secant estimate restarts from the initial factor
        let mut aitken = Aitken::new(0.3, 1e-4, 1.0);
        let map = |x: f64| 3.0 * x + 1.0;
        let x1 = aitken.update(&[0.0], &[map(0.0)])[0];
        aitken.update(&[x1], &[map(x1)]);
        assert_eq!(aitken.info().relaxation, Some(0.3));
    }

    /// n-dimensional linear map with the spectrum of an added-mass-dominated interface
    /// (eigenvalues of A between −18 and 0.5): plain iteration diverges, Aitken converges.
    /// Iteration count pinned so a slower change fails.
    #[test]
    fn linear_problem_converges_with_pinned_iteration_count() {
        let p = LinearProblem::added_mass_like(10, 7);
        let mut aitken = Aitken::new(0.5, 1e-4, 1.0);
        let run = solve_fixed_point(&p, &mut aitken, &[0.0; 10], 1e-10, 1000);
        assert!(run.converged, "{run:?}");
        assert!(p.error(&run.x) < 1e-8);
        // 131 updates when written; IQN-ILS needs 11 on the same kind of problem
        assert!((120..=135).contains(&run.updates), "{}", run.updates);
    }
}
