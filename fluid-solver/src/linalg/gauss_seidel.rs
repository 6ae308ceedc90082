//! Gauss–Seidel iterations as a solver (the momentum predictor).

use super::SolveStats;
use super::csr::{Csr, Sweep};

/// Gauss–Seidel iterations (alternating sweep direction) until ‖r‖ ≤ max(rel ‖r₀‖, abs).
pub fn gauss_seidel(
    a: &Csr,
    x: &mut [f64],
    b: &[f64],
    rel: f64,
    abs: f64,
    max_iter: usize,
) -> SolveStats {
    let mut r = vec![0.0; a.n];
    let r0 = a.residual(x, b, &mut r);
    let target = (rel * r0).max(abs);
    let mut res = r0;
    let mut it = 0;
    let mut inv = Vec::new();
    let mut halo = Vec::new();
    if res > target && max_iter > 0 {
        a.inv_diag(&mut inv);
    }
    while res > target && it < max_iter {
        let sweep = if it % 2 == 1 {
            Sweep::Backward
        } else {
            Sweep::Forward
        };
        a.gs_sweep(&inv, x, b, sweep, &mut halo);
        it += 1;
        if it % 2 == 0 || it == max_iter {
            res = a.residual(x, b, &mut r);
        }
    }
    if it % 2 == 1 {
        res = a.residual(x, b, &mut r);
    }
    SolveStats {
        iterations: it,
        initial_residual: r0,
        final_residual: res,
        tolerance: target,
        converged: res <= target,
    }
}
