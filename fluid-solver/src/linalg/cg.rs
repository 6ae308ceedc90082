//! The AMG-preconditioned flexible conjugate gradient, and the dot products it runs on the team.

use super::SolveStats;
use super::amg::Amg;
use super::csr::Csr;
use crate::parallel::{blocks_if, parallel, team};

pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(a, b)| a * b).sum()
}

pub(super) fn pdot(a: &[f64], b: &[f64]) -> f64 {
    team::map_reduce(a.len(), |r| dot(&a[r.clone()], &b[r]), |x, y| x + y)
}

/// (r·z, q·z) in one pass.
pub(super) fn dot2(r: &[f64], q: &[f64], z: &[f64], par: bool) -> (f64, f64) {
    let kernel = |r: &[f64], q: &[f64], z: &[f64]| {
        let (mut a, mut b) = (0.0, 0.0);
        for i in 0..z.len() {
            a += r[i] * z[i];
            b += q[i] * z[i];
        }
        (a, b)
    };
    if par {
        team::map_reduce(
            z.len(),
            |i| kernel(&r[i.clone()], &q[i.clone()], &z[i]),
            |a, b| (a.0 + b.0, a.1 + b.1),
        )
    } else {
        kernel(r, q, z)
    }
}

/// Flexible conjugate gradient preconditioned by one AMG cycle an iteration ([`Amg::apply`];
/// the K-cycles of its coarse corrections make the preconditioner nonlinear, hence the
/// flexible, Polak–Ribière β), until ‖r‖ ≤ max(rel ‖r₀‖, abs).
pub fn pcg_amg(
    a: &Csr,
    amg: &mut Amg,
    x: &mut [f64],
    b: &[f64],
    rel: f64,
    abs: f64,
    max_iter: usize,
) -> SolveStats {
    let n = a.n;
    // every entry of the work vectors is written before it is read
    let [mut r, mut z, mut p, mut q] = std::mem::take(&mut amg.pcg);
    for v in [&mut r, &mut z, &mut p, &mut q] {
        v.resize(n, 0.0);
    }
    let r0 = a.residual(x, b, &mut r);
    let target = (rel * r0).max(abs);
    let mut res = r0;
    let mut rz_old = 0.0;
    let mut alpha = 0.0;
    let mut it = 0;
    let par = parallel(n);
    while res > target && it < max_iter {
        amg.apply(a, &r, &mut z);
        let rz;
        if it == 0 {
            rz = if par { pdot(&r, &z) } else { dot(&r, &z) };
            // p = z (z is all rewritten by the next cycle)
            std::mem::swap(&mut p, &mut z);
        } else {
            // flexible (Polak–Ribière) β = (r − r_prev)·z / (r_prev·z_prev), with
            // r − r_prev = −α q (q = A p of the last step)
            let (rz_new, qz) = dot2(&r, &q, &z, par);
            rz = rz_new;
            let beta = -alpha * qz / rz_old;
            blocks_if(
                par,
                &mut p,
                |r, pb| {
                    for (p, z) in pb.iter_mut().zip(&z[r]) {
                        *p = z + beta * *p;
                    }
                },
                |(), ()| (),
            );
        }
        rz_old = rz;
        let pq = a.mul_dot(&p, &mut q);
        if pq.abs() < 1e-300 {
            break;
        }
        alpha = rz / pq;
        let s2 = if par {
            let rs = team::SharedMut::new(&mut r);
            team::blocks_reduce(
                &mut x[..n],
                |rows, xc| {
                    // SAFETY: each thread writes only its own block of r
                    let rc = unsafe { rs.range(rows.clone()) };
                    let (pc, qc) = (&p[rows.clone()], &q[rows]);
                    let mut s2 = 0.0;
                    for i in 0..xc.len() {
                        xc[i] += alpha * pc[i];
                        rc[i] -= alpha * qc[i];
                        s2 += rc[i] * rc[i];
                    }
                    s2
                },
                |a, b| a + b,
            )
        } else {
            let mut s2 = 0.0;
            for i in 0..n {
                x[i] += alpha * p[i];
                r[i] -= alpha * q[i];
                s2 += r[i] * r[i];
            }
            s2
        };
        res = s2.sqrt();
        it += 1;
    }
    amg.pcg = [r, z, p, q];
    SolveStats {
        iterations: it,
        initial_residual: r0,
        final_residual: res,
        tolerance: target,
        converged: res <= target,
    }
}
