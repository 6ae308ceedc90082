//! Interface quasi-Newton with an inverse Jacobian from a least-squares model (IQN-ILS,
//! Degroote, Bathe & Vierendeels 2009).

use super::dense::{axpy, back_substitute, dot, gram_schmidt};
use super::{Acceleration, AccelerationInfo, StateError, check_lengths, relax, residual};
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, VecDeque};

/// Filters from which the least squares are solved from the Gram matrix VᵀV (cached across
/// iterations) instead of a QR of V: with every kept column at least `filter` × its norm
/// out of the span of the columns before it, the squared |Rⱼⱼ| from the Gram matrix has a
/// relative error below ε_mach / filter² ≤ 1e-6, so the filter selects the same columns.
const GRAM_MIN_FILTER: f64 = 1e-5;

/// One secant pair with an id (for the Gram cache).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Column {
    id: u64,
    /// Residual difference.
    v: Vec<f64>,
    /// Output difference.
    w: Vec<f64>,
}

/// IQN-ILS.
///
/// From the coupling iterations of the current time window (and of the last `reuse` windows)
/// it keeps the columns
///
/// ```text
/// vᵢ = rⁱ − rⁱ⁻¹   (residual differences,  V = [v…]),
/// wᵢ = x̃ⁱ − x̃ⁱ⁻¹   (output differences,    W = [w…]),
/// ```
///
/// newest first, and takes the step
///
/// ```text
/// α = argmin ‖V α + rᵏ‖₂   (by a thin QR of V),      xᵏ⁺¹ = x̃ᵏ + W α.
/// ```
///
/// The weights of xᵏ⁺¹ on past outputs sum to one. Without any column (first iteration of the
/// first window, or of every window when `reuse = 0`) it relaxes: xᵏ⁺¹ = xᵏ + ω₀ rᵏ with
/// ω₀ = `initial_relaxation`.
///
/// QR filter: columns are orthogonalised newest first; a column whose diagonal entry of R is
/// below `filter` × its own norm (|Rⱼⱼ| < ε ‖vⱼ‖, preCICE's "QR2" criterion) is left out of
/// this update (it stays stored). Older, near-dependent information is thus dropped in
/// favour of newer. For filters ≥ 1e-5 the factorisation comes from the cached Gram matrix
/// VᵀV (O(m k) per iteration), below from Gram–Schmidt on V (O(m k²)). At most as many columns as the interface vector has entries are used.
///
/// The converged coupling iteration of a window adds no column (no update is asked for it);
/// adding its pair was tried on the multi-window model problem and cost iterations
/// (9.75 instead of 8.8 per window).
///
/// For a linear map x̃ = A x + b in n dimensions the residual of the next iterate is
/// A (rᵏ + V α): once V spans ℝⁿ (n columns, after n + 1 evaluations) the (n + 1)-th update
/// is the fixed point.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct IqnIls {
    initial_relaxation: f64,
    reuse: usize,
    filter: f64,
    /// (v, w) columns of the current time window, newest first.
    current: Vec<Column>,
    /// Columns of past time windows, newest window first.
    past: VecDeque<Vec<Column>>,
    #[serde(default)]
    next_id: u64,
    /// vᵢ · vⱼ of stored columns by (smaller, larger) id; an optimisation only (not saved,
    /// filled on demand).
    #[serde(skip)]
    gram: HashMap<(u64, u64), f64>,
    /// (rᵏ⁻¹, x̃ᵏ⁻¹) of the previous coupling iteration of this window.
    previous: Option<(Vec<f64>, Vec<f64>)>,
    info: AccelerationInfo,
    len: Option<usize>,
}

impl IqnIls {
    /// IQN-ILS relaxing by `initial_relaxation` when it has no columns, reusing the columns
    /// of the last `reuse` time windows, with QR filter threshold `filter`.
    pub fn new(initial_relaxation: f64, reuse: usize, filter: f64) -> Self {
        IqnIls {
            initial_relaxation,
            reuse,
            filter,
            current: Vec::new(),
            past: VecDeque::new(),
            next_id: 0,
            gram: HashMap::new(),
            previous: None,
            info: AccelerationInfo::default(),
            len: None,
        }
    }

    /// Number of stored columns (current window plus reused windows) before filtering.
    pub fn stored_columns(&self) -> usize {
        self.current.len() + self.past.iter().map(Vec::len).sum::<usize>()
    }

    /// Quasi-Newton step, or `None` when no usable column is left after filtering.
    fn quasi_newton(&mut self, r: &[f64], x_tilde: &[f64]) -> Option<Vec<f64>> {
        let use_gram = self.filter >= GRAM_MIN_FILTER;
        self.step(r, x_tilde, use_gram)
    }

    /// [`IqnIls::quasi_newton`] through the Gram matrix or through Gram–Schmidt.
    fn step(&mut self, r: &[f64], x_tilde: &[f64], use_gram: bool) -> Option<Vec<f64>> {
        let m = r.len();
        let IqnIls {
            current,
            past,
            gram,
            filter,
            ..
        } = self;
        let columns: Vec<&Column> = current
            .iter()
            .chain(past.iter().flatten())
            .take(m)
            .collect();
        let (kept, r_cols, minus_qt_r) = if use_gram {
            factor_gram(&columns, gram, *filter, r)
        } else {
            factor_gram_schmidt(&columns, *filter, r)
        };
        let k = kept.len();
        self.info.filtered = Some(columns.len() - k);
        self.info.columns = Some(k);
        if k == 0 {
            return None;
        }
        // α = −R⁻¹ Qᵀ r by back substitution.
        let mut alpha = minus_qt_r;
        back_substitute(&r_cols, &mut alpha);
        if alpha.iter().any(|a| !a.is_finite()) {
            return None;
        }
        let mut next = x_tilde.to_vec();
        for (&a, &j) in alpha.iter().zip(&kept) {
            axpy(a, &columns[j].w, &mut next);
        }
        Some(next)
    }
}

/// What a factorisation of the filtered V returns: the kept columns (indices into the
/// candidates), R by columns (column p holds R₀ₚ … Rₚₚ) and −Qᵀr.
type Factor = (Vec<usize>, Vec<Vec<f64>>, Vec<f64>);

/// Thin QR of V by Gram–Schmidt ([`gram_schmidt`]), and −Qᵀr.
fn factor_gram_schmidt(columns: &[&Column], filter: f64, r: &[f64]) -> Factor {
    let vs: Vec<&[f64]> = columns.iter().map(|c| c.v.as_slice()).collect();
    let (kept, q, r_cols) = gram_schmidt(&vs, filter);
    let minus_qt_r = q.iter().map(|qi| -dot(qi, r)).collect();
    (kept, r_cols, minus_qt_r)
}

/// The same factorisation from the Gram matrix G = VᵀV = RᵀR (Cholesky in the columns'
/// order, a column filtered when Rⱼⱼ² = Gⱼⱼ − Σᵢ Rᵢⱼ² < filter² Gⱼⱼ), and Qᵀr = R⁻ᵀ Vᵀr.
/// Only the new column's products are computed per iteration (the rest is cached), so the
/// cost is O(m k) instead of O(m k²). Used for filters ≥ [`GRAM_MIN_FILTER`].
fn factor_gram(
    columns: &[&Column],
    gram: &mut HashMap<(u64, u64), f64>,
    filter: f64,
    r: &[f64],
) -> Factor {
    let mut g = |a: &Column, b: &Column| -> f64 {
        let key = (a.id.min(b.id), a.id.max(b.id));
        *gram.entry(key).or_insert_with(|| dot(&a.v, &b.v))
    };
    let mut r_cols: Vec<Vec<f64>> = Vec::new();
    let mut kept: Vec<usize> = Vec::new();
    for (j, c) in columns.iter().enumerate() {
        let gjj = g(c, c);
        if gjj == 0.0 {
            continue;
        }
        let mut rj: Vec<f64> = Vec::with_capacity(kept.len() + 1);
        for (p, &i) in kept.iter().enumerate() {
            let rp = &r_cols[p];
            let mut x = g(columns[i], c);
            for l in 0..p {
                x -= rp[l] * rj[l];
            }
            rj.push(x / rp[p]);
        }
        let rjj2 = gjj - rj.iter().map(|x| x * x).sum::<f64>();
        if rjj2.is_nan() || rjj2 < filter * filter * gjj {
            continue;
        }
        rj.push(rjj2.sqrt());
        r_cols.push(rj);
        kept.push(j);
    }
    // Rᵀ y = Vᵀ r (forward substitution), y = Qᵀ r
    let mut y: Vec<f64> = kept.iter().map(|&i| dot(&columns[i].v, r)).collect();
    for p in 0..y.len() {
        let rp = &r_cols[p];
        let mut x = y[p];
        for l in 0..p {
            x -= rp[l] * y[l];
        }
        y[p] = x / rp[p];
    }
    y.iter_mut().for_each(|e| *e = -*e);
    (kept, r_cols, y)
}

impl Acceleration for IqnIls {
    fn name(&self) -> &'static str {
        "iqn-ils"
    }

    fn update(&mut self, x: &[f64], x_tilde: &[f64]) -> Vec<f64> {
        check_lengths(&mut self.len, x, x_tilde);
        let r = residual(x, x_tilde);
        if let Some((r_prev, xt_prev)) = self.previous.take() {
            let v = residual(&r_prev, &r);
            // a repeated evaluation carries no secant information
            if v.iter().any(|&e| e != 0.0) {
                let w = residual(&xt_prev, x_tilde);
                self.current.insert(
                    0,
                    Column {
                        id: self.next_id,
                        v,
                        w,
                    },
                );
                self.next_id += 1;
            }
        }
        self.info = AccelerationInfo {
            relaxation: None,
            columns: Some(0),
            filtered: Some(0),
        };
        let next = match self.quasi_newton(&r, x_tilde) {
            Some(next) => next,
            None => {
                self.info.relaxation = Some(self.initial_relaxation);
                self.info.columns = Some(0);
                relax(x, &r, self.initial_relaxation)
            }
        };
        self.previous = Some((r, x_tilde.to_vec()));
        next
    }

    fn end_time_window(&mut self) {
        self.previous = None;
        let window = std::mem::take(&mut self.current);
        if self.reuse > 0 && !window.is_empty() {
            self.past.push_front(window);
        }
        self.past.truncate(self.reuse);
        let live: std::collections::HashSet<u64> =
            self.past.iter().flatten().map(|c| c.id).collect();
        self.gram
            .retain(|(a, b), _| live.contains(a) && live.contains(b));
    }

    /// The reused columns were taken at another window size: the velocity part of the
    /// interface vector scales with 1/Δt and the fluid's response to a displacement with the
    /// window too. Reusing them across a halving of the window made the coarse smoke case
    /// (`cases/test/ice-smoke`) diverge (relative residual 0.93 after 50 iterations), so
    /// across a change larger than [`super::KEEP_ACROSS_RATIO`] they are dropped and the
    /// window after it starts from the initial relaxation; smaller changes (the adaptive
    /// windows' usual steps) keep them.
    fn window_size_changed(&mut self, ratio: f64) {
        if !super::keeps_across(ratio) {
            self.past.clear();
            self.gram.clear();
        }
    }

    fn info(&self) -> AccelerationInfo {
        self.info
    }

    fn save_state(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or_default()
    }

    fn load_state(&mut self, state: &serde_json::Value) -> Result<(), StateError> {
        *self = super::restore("iqn-ils", state)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::verify::{LinearProblem, solve_fixed_point};

    /// Reused columns survive the adaptive windows' usual steps (x 1.2, x 0.9) and are
    /// dropped across larger changes (a halving).
    #[test]
    fn small_changes_of_window_size_keep_the_reused_columns() {
        let p = LinearProblem::added_mass_like(6, 3);
        let mut iqn = IqnIls::new(0.1, 4, 1e-8);
        let run = solve_fixed_point(&p, &mut iqn, &vec![0.0; p.dim()], 1e-10, 100);
        assert!(run.converged);
        iqn.end_time_window();
        let stored = iqn.stored_columns();
        assert!(stored > 0);
        for ratio in [1.2, 0.9, 1.0 / 1.25] {
            iqn.window_size_changed(ratio);
            assert_eq!(iqn.stored_columns(), stored, "ratio {ratio}");
        }
        iqn.window_size_changed(0.5);
        assert_eq!(iqn.stored_columns(), 0);
    }

    /// For an n-dimensional linear map the (n + 1)-th update is the fixed point; the run
    /// confirms it with one more evaluation. Pinned exactly: n + 1 updates, n columns used.
    #[test]
    fn linear_map_is_solved_in_n_plus_one_updates() {
        for (n, seed) in [(1, 1), (4, 2), (10, 3), (25, 4)] {
            let p = LinearProblem::added_mass_like(n, seed);
            let mut iqn = IqnIls::new(0.1, 0, 1e-12);
            let run = solve_fixed_point(&p, &mut iqn, &vec![0.0; n], 1e-10, 100);
            assert!(run.converged, "n = {n}: {run:?}");
            assert_eq!(run.updates, n + 1, "n = {n}");
            assert!(p.error(&run.x) < 1e-9, "n = {n}: {}", p.error(&run.x));
            assert_eq!(run.max_columns, n, "n = {n}");
        }
    }

    /// With reuse, a second time window on the same linear map starts with a complete
    /// secant model: its first update already lands on the fixed point.
    #[test]
    fn reuse_of_past_windows_solves_the_next_window_at_once() {
        let n = 6;
        let p = LinearProblem::added_mass_like(n, 5);
        let mut iqn = IqnIls::new(0.1, 2, 1e-12);
        let first = solve_fixed_point(&p, &mut iqn, &vec![0.0; n], 1e-10, 100);
        assert_eq!(first.updates, n + 1);
        iqn.end_time_window();
        let q = p.shifted(0.3);
        let start = vec![0.1; n];
        let second = solve_fixed_point(&q, &mut iqn, &start, 1e-10, 100);
        assert!(second.converged && q.error(&second.x) < 1e-9, "{second:?}");
        assert_eq!(second.updates, 1, "{second:?}");
        // without reuse the second window starts from scratch
        let mut fresh = IqnIls::new(0.1, 0, 1e-12);
        solve_fixed_point(&p, &mut fresh, &vec![0.0; n], 1e-10, 100);
        fresh.end_time_window();
        let again = solve_fixed_point(&q, &mut fresh, &start, 1e-10, 100);
        assert_eq!(again.updates, n + 1);
    }

    #[test]
    fn filter_drops_dependent_columns() {
        let mut iqn = IqnIls::new(0.5, 0, 1e-8);
        // duplicate secant pairs: same v twice (dependent), one kept
        let col = |id, v: [f64; 3], w: [f64; 3]| Column {
            id,
            v: v.to_vec(),
            w: w.to_vec(),
        };
        iqn.current = vec![
            col(0, [1.0, 0.0, 0.0], [0.5, 0.0, 0.0]),
            col(1, [2.0, 0.0, 1e-12], [1.0, 0.0, 0.0]),
            col(2, [0.0, 1.0, 0.0], [0.0, 0.5, 0.0]),
        ];
        iqn.next_id = 3;
        iqn.previous = None;
        iqn.len = Some(3);
        let next = iqn.update(&[0.0; 3], &[1.0, 1.0, 0.0]);
        let info = iqn.info();
        assert_eq!(info.columns, Some(2));
        assert_eq!(info.filtered, Some(1));
        // V α = −r with α = (−1, −1) on the kept columns, x = x̃ + W α
        assert!((next[0] - 0.5).abs() < 1e-15 && (next[1] - 0.5).abs() < 1e-15);
        assert_eq!(iqn.stored_columns(), 3);
    }

    /// The Gram-matrix factorisation (filters ≥ 1e-5) selects the same columns and takes the
    /// same step as Gram–Schmidt, over windows with reuse on a linear map.
    #[test]
    fn gram_and_gram_schmidt_agree() {
        let n = 40;
        let p = LinearProblem::added_mass_like(n, 7);
        for filter in [1e-5, 1e-3, 1e-2, 1e-1] {
            let mut a = IqnIls::new(0.1, 3, filter);
            let mut x = vec![0.0; n];
            let mut filtered = 0;
            for window in 0..4 {
                let q = p.shifted(0.1 * window as f64);
                for _ in 0..12 {
                    let x_tilde = q.apply(&x);
                    // the same state through the other factorisation
                    let mut b = a.clone();
                    let r = residual(&x, &x_tilde);
                    let ga = a.step(&r, &x_tilde, true);
                    let gb = b.step(&r, &x_tilde, false);
                    assert_eq!(a.info().columns, b.info().columns, "filter {filter}");
                    filtered += a.info().filtered.unwrap_or(0);
                    if let (Some(ga), Some(gb)) = (&ga, &gb) {
                        let scale = ga.iter().map(|e| e.abs()).fold(1.0, f64::max);
                        for (u, v) in ga.iter().zip(gb) {
                            assert!((u - v).abs() < 1e-8 * scale, "filter {filter}: {u} {v}");
                        }
                    }
                    x = a.update(&x, &x_tilde);
                }
                a.end_time_window();
            }
            assert!(
                filter < 1e-2 || filtered > 0,
                "filter {filter}: nothing filtered"
            );
        }
    }

    #[test]
    fn first_iteration_relaxes_and_reports() {
        let mut iqn = IqnIls::new(0.25, 8, 1e-8);
        let next = iqn.update(&[0.0, 0.0], &[4.0, 8.0]);
        assert_eq!(next, vec![1.0, 2.0]);
        assert_eq!(iqn.info().relaxation, Some(0.25));
        assert_eq!(iqn.info().columns, Some(0));
    }
}
