//! The small dense kernels of the quasi-Newton methods: dot product, axpy, the filtered thin
//! QR of the residual differences and its back substitution.

/// a · b, with eight independent partial sums so that the compiler can vectorise it (a
/// single running sum is a chain of dependent additions).
pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for i in 0..8 {
            acc[i] += x[i] * y[i];
        }
    }
    acc.iter().sum::<f64>() + tail
}

/// y += a x
pub(super) fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// Thin QR of V = [v₀ v₁ …] by Gram–Schmidt, newest column first, with a
/// re-orthogonalisation wherever the first pass cancelled more than half the norm (CGS2, as
/// accurate as Householder for this least-squares problem). A column is filtered when what
/// is left of it after the projection, |Rⱼⱼ|, is below `filter` × ‖vⱼ‖ (preCICE's QR2); the
/// columns before it do not depend on it, so one pass gives the same selection as "drop the
/// first dependent column, refactor, repeat" at the cost of a single factorisation.
///
/// Returns the kept columns (indices into `vs`), Q by columns, and R by columns (column p
/// holds R₀ₚ … Rₚₚ).
pub(super) fn gram_schmidt(
    vs: &[&[f64]],
    filter: f64,
) -> (Vec<usize>, Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let mut q: Vec<Vec<f64>> = Vec::new();
    let mut r_cols: Vec<Vec<f64>> = Vec::new();
    let mut kept = Vec::new();
    let mut coef = Vec::new();
    for (j, v) in vs.iter().enumerate() {
        let norm = dot(v, v).sqrt();
        if norm == 0.0 {
            continue;
        }
        let mut u = v.to_vec();
        let mut rj = vec![0.0; q.len() + 1];
        let floor = filter * norm;
        for pass in 0..2 {
            // "twice is enough" (Kahan–Parlett): a second pass only after cancellation,
            // and not for a column already below the filter (a projection only shortens)
            let left = dot(&u, &u);
            if pass == 1 && (left > 0.5 * norm * norm || left < floor * floor) {
                break;
            }
            coef.clear();
            coef.extend(q.iter().map(|qi| dot(qi, &u)));
            for (qi, &c) in q.iter().zip(&coef) {
                axpy(-c, qi, &mut u);
            }
            for (acc, c) in rj.iter_mut().zip(&coef) {
                *acc += c;
            }
        }
        let rjj = dot(&u, &u).sqrt();
        if rjj.is_nan() || rjj < floor {
            continue;
        }
        u.iter_mut().for_each(|e| *e /= rjj);
        rj[q.len()] = rjj;
        q.push(u);
        r_cols.push(rj);
        kept.push(j);
    }
    (kept, q, r_cols)
}

/// Solves R a = b in place (R upper triangular by columns, as [`gram_schmidt`] returns it).
pub(super) fn back_substitute(r_cols: &[Vec<f64>], b: &mut [f64]) {
    for j in (0..b.len()).rev() {
        b[j] /= r_cols[j][j];
        let bj = b[j];
        for (i, e) in b.iter_mut().enumerate().take(j) {
            *e -= r_cols[j][i] * bj;
        }
    }
}
