//! Interface quasi-Newton with a multi-vector update of the inverse Jacobian across time
//! windows (IQN-IMVJ, Lindner, Mehl, Scheufele & Uekermann 2015).

use super::dense::{axpy, back_substitute, dot, gram_schmidt};
use super::{Acceleration, AccelerationInfo, StateError, check_lengths, relax, residual};
use serde::{Deserialize, Serialize};

/// IQN-IMVJ.
///
/// Like [`super::IqnIls`] it collects, within a time window, the secant pairs
///
/// ```text
/// vᵢ = rⁱ − rⁱ⁻¹,   wᵢ = x̃ⁱ − x̃ⁱ⁻¹    (V, W, newest first),
/// ```
///
/// but instead of reusing the columns of a few past windows it carries an approximation
/// J of the inverse Jacobian ∂x̃/∂r from window to window, the one of least change
/// (Frobenius norm) that maps this window's V to its W:
///
/// ```text
/// J ← J + (W − J V) (VᵀV)⁻¹ Vᵀ          at the end of each window,
/// ```
///
/// and steps with the window's J, without forming it:
///
/// ```text
/// α = argmin ‖V α + rᵏ‖₂,     xᵏ⁺¹ = x̃ᵏ + W α − J (rᵏ + V α).
/// ```
///
/// The first iteration of a window (no columns yet) is the quasi-Newton step of the last
/// window's J, xᵏ⁺¹ = x̃ᵏ − J rᵏ, where IQN-ILS needs columns of past windows. With J = 0
/// (the first window, or after a change of window size) it is IQN-ILS without reuse; its
/// very first iteration relaxes by `initial_relaxation`. J's range is spanned by output
/// differences, so the weights of xᵏ⁺¹ on past outputs still sum to one.
///
/// The columns of a window are filtered as IQN-ILS's (QR2: a column whose part orthogonal
/// to the newer ones is below `filter` × its norm is left out). J is dense, n × n for an
/// interface vector of n entries (n = 1 664 for the paper's ice sheet: 22 MB); a step
/// costs one product with it, the end of a window k rank-one updates.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct IqnImvj {
    initial_relaxation: f64,
    filter: f64,
    /// (v, w) columns of the current time window, newest first.
    current: Vec<(Vec<f64>, Vec<f64>)>,
    /// The inverse Jacobian of the past windows, row-major, `None` before the first window
    /// with columns has ended (J = 0).
    jacobian: Option<Vec<f64>>,
    /// (rᵏ⁻¹, x̃ᵏ⁻¹) of the previous coupling iteration of this window.
    previous: Option<(Vec<f64>, Vec<f64>)>,
    info: AccelerationInfo,
    len: Option<usize>,
}

/// The window's residual differences V, newest first.
fn vs(columns: &[(Vec<f64>, Vec<f64>)]) -> Vec<&[f64]> {
    columns.iter().map(|(v, _)| v.as_slice()).collect()
}

/// J x for a row-major n × n J.
fn mat_vec(j: &[f64], x: &[f64]) -> Vec<f64> {
    j.chunks_exact(x.len()).map(|row| dot(row, x)).collect()
}

impl IqnImvj {
    /// IQN-IMVJ relaxing by `initial_relaxation` in the very first iteration, with QR filter
    /// threshold `filter`.
    pub fn new(initial_relaxation: f64, filter: f64) -> Self {
        IqnImvj {
            initial_relaxation,
            filter,
            current: Vec::new(),
            jacobian: None,
            previous: None,
            info: AccelerationInfo::default(),
            len: None,
        }
    }

    /// Whether an inverse Jacobian of past windows is held.
    pub fn has_jacobian(&self) -> bool {
        self.jacobian.is_some()
    }
}

impl Acceleration for IqnImvj {
    fn name(&self) -> &'static str {
        "iqn-imvj"
    }

    fn update(&mut self, x: &[f64], x_tilde: &[f64]) -> Vec<f64> {
        check_lengths(&mut self.len, x, x_tilde);
        let r = residual(x, x_tilde);
        if let Some((r_prev, xt_prev)) = self.previous.take() {
            let v = residual(&r_prev, &r);
            if v.iter().any(|&e| e != 0.0) {
                self.current.insert(0, (v, residual(&xt_prev, x_tilde)));
            }
        }
        let (kept, q, r_cols) = gram_schmidt(&vs(&self.current), self.filter);
        let k = kept.len();
        self.info = AccelerationInfo {
            relaxation: None,
            columns: Some(k),
            filtered: Some(self.current.len() - k),
        };
        // α = −R⁻¹ Qᵀ r; the residual left by the window's columns, r + V α
        let mut alpha: Vec<f64> = q.iter().map(|qi| -dot(qi, &r)).collect();
        back_substitute(&r_cols, &mut alpha);
        let usable = alpha.iter().all(|a| a.is_finite()) && (k > 0 || self.jacobian.is_some());
        let next = if !usable {
            None
        } else {
            let mut next = x_tilde.to_vec();
            let mut left = r.clone();
            for (&a, &j) in alpha.iter().zip(&kept) {
                axpy(a, &self.current[j].1, &mut next);
                axpy(a, &self.current[j].0, &mut left);
            }
            if let Some(jac) = &self.jacobian {
                let jl = mat_vec(jac, &left);
                axpy(-1.0, &jl, &mut next);
            }
            next.iter().all(|e| e.is_finite()).then_some(next)
        };
        let next = next.unwrap_or_else(|| {
            self.info.relaxation = Some(self.initial_relaxation);
            self.info.columns = Some(0);
            relax(x, &r, self.initial_relaxation)
        });
        self.previous = Some((r, x_tilde.to_vec()));
        next
    }

    fn end_time_window(&mut self) {
        self.previous = None;
        let columns = std::mem::take(&mut self.current);
        let (kept, q, r_cols) = gram_schmidt(&vs(&columns), self.filter);
        let Some(n) = self.len else { return };
        if kept.is_empty() {
            return;
        }
        // J += B Qᵀ with B = (W − J V) R⁻¹ (n × k), from the kept columns
        let k = kept.len();
        let mut b: Vec<Vec<f64>> = kept
            .iter()
            .map(|&j| {
                let (v, w) = &columns[j];
                let mut c = w.clone();
                if let Some(jac) = &self.jacobian {
                    axpy(-1.0, &mat_vec(jac, v), &mut c);
                }
                c
            })
            .collect();
        // B R = W − J V: column p of B is ((W − JV)ₚ − Σ_{i<p} Bᵢ Rᵢₚ) / Rₚₚ
        for (p, rp) in r_cols.iter().enumerate().take(k) {
            let (done, rest) = b.split_at_mut(p);
            let bp = &mut rest[0];
            for (i, bi) in done.iter().enumerate() {
                axpy(-rp[i], bi, bp);
            }
            bp.iter_mut().for_each(|e| *e /= rp[p]);
        }
        if b.iter().flatten().any(|e| !e.is_finite()) {
            return;
        }
        let jac = self.jacobian.get_or_insert_with(|| vec![0.0; n * n]);
        for (i, row) in jac.chunks_exact_mut(n).enumerate() {
            for (bp, qp) in b.iter().zip(&q) {
                axpy(bp[i], qp, row);
            }
        }
    }

    /// The inverse Jacobian was learnt at another window size (the velocity part of the
    /// interface vector scales with 1/Δt): it is forgotten across a change larger than
    /// [`super::KEEP_ACROSS_RATIO`].
    fn window_size_changed(&mut self, ratio: f64) {
        if !super::keeps_across(ratio) {
            self.jacobian = None;
        }
    }

    fn info(&self) -> AccelerationInfo {
        self.info
    }

    fn save_state(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or_default()
    }

    fn load_state(&mut self, state: &serde_json::Value) -> Result<(), StateError> {
        *self = super::restore("iqn-imvj", state)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::verify::{LinearProblem, solve_fixed_point};

    /// On one linear map, the windows after the first start from a Jacobian that already
    /// knows the directions met before: on a fixed map the second window needs far fewer
    /// evaluations than the first.
    #[test]
    fn the_jacobian_carries_over_windows() {
        let p = LinearProblem::added_mass_like(12, 5);
        let mut a = IqnImvj::new(0.05, 1e-8);
        let first = solve_fixed_point(&p, &mut a, &vec![0.0; p.dim()], 1e-10, 200);
        assert!(first.converged, "{first:?}");
        a.end_time_window();
        assert!(a.has_jacobian());
        let second = solve_fixed_point(&p, &mut a, &vec![0.0; p.dim()], 1e-10, 200);
        assert!(second.converged && p.error(&second.x) < 1e-8, "{second:?}");
        assert!(
            second.evaluations * 2 <= first.evaluations,
            "{} then {}",
            first.evaluations,
            second.evaluations
        );
    }

    #[test]
    fn a_large_change_of_window_size_forgets_the_jacobian() {
        let p = LinearProblem::added_mass_like(6, 3);
        let mut a = IqnImvj::new(0.1, 1e-8);
        let run = solve_fixed_point(&p, &mut a, &vec![0.0; p.dim()], 1e-10, 200);
        assert!(run.converged);
        a.end_time_window();
        assert!(a.has_jacobian());
        a.window_size_changed(1.2);
        assert!(a.has_jacobian());
        a.window_size_changed(0.5);
        assert!(!a.has_jacobian());
    }
}
