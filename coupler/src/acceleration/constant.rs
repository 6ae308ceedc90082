//! Constant under-relaxation: xᵏ⁺¹ = xᵏ + ω (x̃ᵏ − xᵏ).

use super::{Acceleration, AccelerationInfo, StateError, check_lengths, relax, residual};
use serde::{Deserialize, Serialize};

/// Constant under-relaxation with factor ω; ω = 1 is the plain Dirichlet–Neumann iteration.
/// It converges for a linear map x̃ = A x + b when every eigenvalue λ of A satisfies
/// |1 − ω (1 − λ)| < 1.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ConstantRelaxation {
    relaxation: f64,
    len: Option<usize>,
}

impl ConstantRelaxation {
    /// Relaxation with factor `relaxation` (expected in (0, 1]).
    pub fn new(relaxation: f64) -> Self {
        ConstantRelaxation {
            relaxation,
            len: None,
        }
    }
}

impl Acceleration for ConstantRelaxation {
    fn name(&self) -> &'static str {
        "constant"
    }

    fn update(&mut self, x: &[f64], x_tilde: &[f64]) -> Vec<f64> {
        check_lengths(&mut self.len, x, x_tilde);
        relax(x, &residual(x, x_tilde), self.relaxation)
    }

    fn end_time_window(&mut self) {}

    fn info(&self) -> AccelerationInfo {
        AccelerationInfo {
            relaxation: Some(self.relaxation),
            ..Default::default()
        }
    }

    fn save_state(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or_default()
    }

    fn load_state(&mut self, state: &serde_json::Value) -> Result<(), StateError> {
        *self = super::restore("constant", state)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_step_is_the_weighted_mean() {
        let mut c = ConstantRelaxation::new(0.25);
        let next = c.update(&[1.0, 2.0], &[5.0, -2.0]);
        assert_eq!(next, vec![2.0, 1.0]);
        assert_eq!(c.info().relaxation, Some(0.25));
    }
}
