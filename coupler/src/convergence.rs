//! Convergence measure of the coupling iterations: relative residual of the interface
//! displacement.

use ipc_schema::case::{CaseError, require};

/// Default absolute floor of the reference norm, m (2-norm over the interface vector).
pub const DEFAULT_ABSOLUTE_FLOOR: f64 = 1e-9;

/// Relative residual measure
///
/// ```text
/// ε = ‖x̃ − x‖₂ / max(‖x̃‖₂, floor),     converged ⇔ ε ≤ tolerance,
/// ```
///
/// on the displacement part of the coupling variable (see [`displacement_part`]). The floor
/// (an absolute length in m, in the same 2-norm) keeps a sheet at rest, ‖x̃‖ ≈ 0, from
/// demanding a residual of round-off size: there the test becomes ‖x̃ − x‖ ≤ tolerance × floor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelativeResidual {
    /// Relative tolerance, in (0, 1).
    pub tolerance: f64,
    /// Absolute floor of the reference norm, m, ≥ 0.
    pub absolute_floor: f64,
}

/// The outcome of one convergence test, for the convergence history.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConvergenceCheck {
    /// ‖x̃ − x‖₂ of the displacement part, m.
    pub residual_norm: f64,
    /// max(‖x̃‖₂, floor), m.
    pub reference_norm: f64,
    /// residual_norm / reference_norm.
    pub relative: f64,
    /// relative ≤ tolerance (false for a non-finite residual).
    pub converged: bool,
}

impl RelativeResidual {
    /// Measure with `tolerance` and the [`DEFAULT_ABSOLUTE_FLOOR`].
    pub fn new(tolerance: f64) -> Self {
        RelativeResidual {
            tolerance,
            absolute_floor: DEFAULT_ABSOLUTE_FLOOR,
        }
    }

    /// Checks the values; `prefix` is the dotted section of the keys (`coupling`), giving
    /// `coupling.tolerance` and `coupling.absolute_floor`.
    pub fn validate(&self, prefix: &str) -> Result<(), CaseError> {
        require(
            self.tolerance.is_finite() && self.tolerance > 0.0 && self.tolerance < 1.0,
            &format!("{prefix}.tolerance"),
            self.tolerance,
            "must be in (0, 1)",
        )?;
        require(
            self.absolute_floor.is_finite() && self.absolute_floor >= 0.0,
            &format!("{prefix}.absolute_floor"),
            self.absolute_floor,
            "must be a length >= 0 (m)",
        )
    }

    /// Tests `x_tilde` (output of the coupling iteration) against `x` (its input); pass the
    /// displacement parts.
    ///
    /// # Panics
    /// If the lengths differ.
    pub fn check(&self, x: &[f64], x_tilde: &[f64]) -> ConvergenceCheck {
        assert_eq!(x.len(), x_tilde.len(), "convergence: lengths differ");
        let residual_norm = x_tilde
            .iter()
            .zip(x)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        let reference_norm = x_tilde
            .iter()
            .map(|a| a * a)
            .sum::<f64>()
            .sqrt()
            .max(self.absolute_floor);
        let relative = if reference_norm > 0.0 {
            residual_norm / reference_norm
        } else if residual_norm == 0.0 {
            0.0
        } else {
            f64::INFINITY
        };
        ConvergenceCheck {
            residual_norm,
            reference_norm,
            relative,
            converged: relative <= self.tolerance,
        }
    }
}

/// The displacement part of the stacked coupling vector `[d…, v…]`: its first half.
pub fn displacement_part(x: &[f64]) -> &[f64] {
    &x[..x.len() / 2]
}

/// The velocity part of the stacked coupling vector `[d…, v…]`: its second half.
///
/// Why test it too: the solid's output velocity is an affine function of its displacement
/// (its time integrator), but the first iterate of a window (the predictor's) is not, and a
/// relaxation step only damps that inconsistency by (1 − ω) (IQN-ILS removes it from its
/// first quasi-Newton update on; see the acceleration tests). With the "none" predictor and
/// Newmark it starts at 2 vₙ. A displacement-only test can therefore accept a window whose
/// fluid wall velocity still differs from the solid's; testing this part with the same
/// measure rules that out.
pub fn velocity_part(x: &[f64]) -> &[f64] {
    &x[x.len() / 2..]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_measure_and_floor() {
        let m = RelativeResidual::new(1e-3);
        let c = m.check(&[3.0, 4.0], &[3.0, 4.004]);
        assert!((c.residual_norm - 0.004).abs() < 1e-12);
        assert!((c.relative - 0.004 / (3.0f64.powi(2) + 4.004f64.powi(2)).sqrt()).abs() < 1e-15);
        assert!(c.converged);
        assert!(!m.check(&[3.0, 4.0], &[3.0, 4.01]).converged);
        // a zero interface: the floor decides
        let c = m.check(&[0.0, 0.0], &[0.0, 1e-13]);
        assert_eq!(c.reference_norm, DEFAULT_ABSOLUTE_FLOOR);
        assert!(c.converged);
        assert!(!m.check(&[0.0, 0.0], &[0.0, 1e-11]).converged);
        let exact = RelativeResidual {
            tolerance: 1e-3,
            absolute_floor: 0.0,
        };
        assert!(exact.check(&[0.0], &[0.0]).converged);
        assert!(!exact.check(&[0.0], &[1e-100]).converged);
        assert!(!m.check(&[0.0], &[f64::NAN]).converged);
    }

    #[test]
    fn displacement_is_the_first_half() {
        assert_eq!(displacement_part(&[1.0, 2.0, 3.0, 4.0]), &[1.0, 2.0]);
        assert_eq!(velocity_part(&[1.0, 2.0, 3.0, 4.0]), &[3.0, 4.0]);
    }

    #[test]
    fn validate_names_the_field() {
        let e = RelativeResidual::new(0.0).validate("coupling").unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid value coupling.tolerance = 0: must be in (0, 1)"
        );
        let e = RelativeResidual {
            tolerance: 1e-4,
            absolute_floor: -1.0,
        }
        .validate("coupling")
        .unwrap_err();
        assert!(e.to_string().contains("coupling.absolute_floor = -1"));
    }
}
