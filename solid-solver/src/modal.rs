//! Lowest natural frequencies of the linearized solid, K φ = ω² M φ at the reference state,
//! by shifted subspace iteration (Bathe):
//!
//! Z = (K − σM)⁻¹ M X, then Rayleigh–Ritz on span(Z): (Zᵀ(K − σM)Z) q = μ (ZᵀMZ) q,
//! ω² = μ + σ, X ← Z Q; repeated until the wanted eigenvalues stop changing. A negative shift
//! σ keeps K − σM positive definite for an unsupported (free–free) body, whose three rigid
//! modes then come out with ω ≈ 0.

use crate::solver::Solid;
use crate::sparse::LinearSolver;
use nalgebra::DMatrix;

type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// The `n` lowest eigenpairs: (ω² in rad²/s², mode shape over all DOFs), ascending.
///
/// # Errors
/// A factorization failure, or no convergence in 200 iterations.
pub fn lowest_modes(
    solid: &mut Solid,
    n: usize,
    shift: f64,
) -> Result<Vec<(f64, Vec<f64>)>, BoxError> {
    let ndof = solid.n_dofs();
    let u0 = vec![0.0; ndof];
    let k = solid.stiffness_values(&u0);
    let m = solid.mass_values().to_vec();
    let pattern = solid.pattern().clone();
    let held = solid.held().to_vec();
    let mut a: Vec<f64> = k.iter().zip(&m).map(|(k, m)| k - shift * m).collect();
    pattern.apply_held(&mut a, &held);
    let mut m_free = m.clone();
    pattern.apply_held(&mut m_free, &held);
    for (d, &h) in held.iter().enumerate() {
        if h {
            m_free[pattern.diag[d]] = 0.0;
        }
    }
    let mut solver = LinearSolver::new();
    solver.factorize(&pattern, &a)?;

    let p = (2 * n).max(n + 8).min(ndof);
    // Deterministic start vectors: smooth and rough patterns over the DOFs.
    let mut x: Vec<Vec<f64>> = (0..p)
        .map(|j| {
            (0..ndof)
                .map(|d| {
                    if held[d] {
                        0.0
                    } else {
                        ((d as f64 + 1.0) * (j as f64 + 1.0) * 0.618_034).sin()
                            + if j == 0 { 1.0 } else { 0.0 }
                    }
                })
                .collect()
        })
        .collect();
    let mut previous = vec![f64::INFINITY; n];
    let mut my = vec![0.0; ndof];
    for _iteration in 0..200 {
        // Z = A⁻¹ M X; Y = M X is kept for the projected stiffness Zᵀ A Z = Zᵀ Y.
        let mut z = Vec::with_capacity(p);
        let mut y = Vec::with_capacity(p);
        for xj in &x {
            pattern.mul(&m_free, xj, &mut my);
            let mut zj = my.clone();
            solver.solve(&mut zj)?;
            y.push(my.clone());
            z.push(zj);
        }
        let mut kr = DMatrix::<f64>::zeros(p, p);
        let mut mr = DMatrix::<f64>::zeros(p, p);
        for i in 0..p {
            pattern.mul(&m_free, &z[i], &mut my);
            for j in 0..p {
                kr[(i, j)] = dot(&z[i], &y[j]);
                mr[(i, j)] = dot(&my, &z[j]);
            }
        }
        let kr = 0.5 * (&kr + kr.transpose());
        let mr = 0.5 * (&mr + mr.transpose());
        let chol = mr
            .cholesky()
            .ok_or("subspace iteration: projected mass matrix is not positive definite")?;
        let l = chol.l();
        let linv = l
            .clone()
            .try_inverse()
            .ok_or("subspace iteration: singular Cholesky factor")?;
        let c = &linv * &kr * linv.transpose();
        let c = 0.5 * (&c + c.transpose());
        let eig = c.symmetric_eigen();
        let mut order: Vec<usize> = (0..p).collect();
        order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
        let q = linv.transpose() * &eig.eigenvectors;
        let new_x: Vec<Vec<f64>> = order
            .iter()
            .map(|&c| {
                let mut v = vec![0.0; ndof];
                for (j, zj) in z.iter().enumerate() {
                    let w = q[(j, c)];
                    for (vi, zi) in v.iter_mut().zip(zj) {
                        *vi += w * zi;
                    }
                }
                v
            })
            .collect();
        let lambdas: Vec<f64> = order
            .iter()
            .take(n)
            .map(|&i| eig.eigenvalues[i] + shift)
            .collect();
        x = new_x;
        let scale = lambdas.iter().fold(shift.abs(), |s, l| s.max(l.abs()));
        let converged = lambdas
            .iter()
            .zip(&previous)
            .all(|(l, p)| (l - p).abs() <= 1e-11 * scale);
        previous = lambdas;
        if converged {
            return Ok(previous.into_iter().zip(x).collect());
        }
    }
    Err("subspace iteration did not converge in 200 iterations".into())
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Frequencies in Hz of eigenvalues ω² (negative round-off clipped to 0).
pub fn frequencies(modes: &[(f64, Vec<f64>)]) -> Vec<f64> {
    modes
        .iter()
        .map(|(l, _)| l.max(0.0).sqrt() / (2.0 * std::f64::consts::PI))
        .collect()
}
