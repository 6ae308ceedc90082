//! The multigrid cycle ([`Amg::mg_cycle`]: pre-smoothing, a coarse correction, post-smoothing)
//! with its coarse corrections by K-cycles ([`Amg::kcycle`]) on every coarse level but the
//! last two: the level above the coarsest gets a plain cycle, the coarsest the direct solve
//! ([`Amg::coarse_solve`]).

use super::Amg;
use crate::linalg::csr::{Csr, Sweep};
use crate::parallel::blocks_if;
use crate::parallel::team;
use faer::dyn_stack::MemBuffer;

/// Work vectors of [`Amg::mg_cycle`] on one level (on the coarsest, the direct solve's).
#[derive(Default)]
pub(super) struct CycleWork {
    pub(super) bc: Vec<f64>,
    pub(super) xc: Vec<f64>,
    pub(super) halo: Vec<f64>,
    /// Scratch space of the coarsest level's triangular solves.
    pub(super) solve: Option<MemBuffer>,
}

/// Work vectors of the K-cycle on one level.
#[derive(Default)]
pub(super) struct KWork {
    pub(super) x1: Vec<f64>,
    pub(super) v1: Vec<f64>,
    pub(super) r2: Vec<f64>,
    pub(super) x2: Vec<f64>,
    pub(super) v2: Vec<f64>,
}

impl Amg {
    pub(super) fn coarse_solve(&self, b: &[f64], x: &mut [f64], w: &mut CycleWork) {
        if let Some(cs) = self.coarse.as_ref().filter(|cs| cs.factored) {
            x.copy_from_slice(b);
            cs.solve(x, &mut w.solve);
            return;
        }
        // not positive definite: a few smoothing sweeps instead
        let c = self.ops.last().expect("a coarsest level");
        let mut inv = Vec::new();
        c.inv_diag(&mut inv);
        x.iter_mut().for_each(|v| *v = 0.0);
        for s in 0..20 {
            let sweep = if s % 2 == 1 {
                Sweep::Backward
            } else {
                Sweep::Forward
            };
            c.gs_sweep(&inv, x, b, sweep, &mut w.halo);
        }
    }

    /// The operator of level `lev` (0: the fine matrix `a`).
    pub(super) fn op<'a>(&'a self, a: &'a Csr, lev: usize) -> &'a Csr {
        if lev == 0 { a } else { &self.ops[lev - 1] }
    }

    /// One multigrid cycle on level `lev`: a forward Gauss–Seidel sweep from zero, the
    /// residual restricted to level lev + 1 and solved there, the correction prolongated, a
    /// backward sweep. The solve on lev + 1 is a K-cycle ([`Amg::kcycle`]) while lev + 1 is
    /// two or more levels above the coarsest; on the level above the coarsest it is this
    /// same cycle, on the coarsest the direct solve ([`Amg::coarse_solve`]). So only the
    /// last three levels form a plain V-cycle (the whole hierarchy when it has at most
    /// three). `cw` holds the cycle work of levels lev.., `kw` the K-cycle work of levels
    /// lev + 1...
    pub(super) fn mg_cycle(
        &self,
        a: &Csr,
        lev: usize,
        b: &[f64],
        x: &mut [f64],
        cw: &mut [CycleWork],
        kw: &mut [KWork],
    ) {
        if lev == self.transfers.len() {
            self.coarse_solve(b, x, &mut cw[0]);
            return;
        }
        let (w, cw_rest) = cw.split_first_mut().expect("work of each level");
        let m = self.op(a, lev);
        let t = &self.transfers[lev];
        let nc = self.ops[lev].n;
        w.bc.resize(nc, 0.0);
        w.xc.resize(nc, 0.0);
        let v32 = &t.val32[..];
        m.gs_sweep_of(v32, &t.inv, x, b, Sweep::ForwardFromZero, &mut w.halo);
        // residual and restriction in one pass
        if m.parallel() {
            let len = m.gs_block_len();
            let xr: &[f64] = x;
            let (mp, mem) = (&t.member_ptr, &t.members);
            team::for_blocks(&mut w.bc, |r, bc| {
                for (ci, v) in r.zip(bc.iter_mut()) {
                    let rows = &mem[mp[ci] as usize..mp[ci + 1] as usize];
                    *v = rows
                        .iter()
                        .map(|&i| {
                            let i = i as usize;
                            m.fwd_residual_row(v32, i, i / len * len, xr)
                        })
                        .sum();
                }
            });
        } else {
            w.bc.iter_mut().for_each(|v| *v = 0.0);
            let agg = &t.agg[..m.n];
            m.for_fwd_residuals(v32, x, |i, r| w.bc[agg[i] as usize] += r);
        }
        // the level just above the coarsest gets a V-cycle: the direct solve below makes
        // its coarse correction exact, and the K-cycle's second cycle and CG steps there
        // bought less than they cost: a few more pressure iterations, but each cheaper
        // (measurements: docs/verification/fluid.md, section "`Amg::mg_cycle`")
        if lev + 2 < self.transfers.len() {
            // K-cycle (Notay): two coarse cycles combined by two steps of flexible CG on
            // the coarse level; unsmoothed aggregation needs it to keep the iteration count
            // independent of the number of levels
            self.kcycle(a, lev + 1, &w.bc, &mut w.xc, cw_rest, kw);
        } else {
            self.mg_cycle(a, lev + 1, &w.bc, &mut w.xc, cw_rest, kw);
        }
        if m.parallel() {
            let xc = &w.xc;
            team::for_blocks(&mut x[..m.n], |r, xb| {
                for (xi, &g) in xb.iter_mut().zip(&t.agg[r]) {
                    *xi += xc[g as usize];
                }
            });
        } else {
            for (xi, &g) in x.iter_mut().zip(&t.agg) {
                *xi += w.xc[g as usize];
            }
        }
        m.gs_sweep_of(v32, &t.inv, x, b, Sweep::Backward, &mut w.halo);
    }

    /// Approximate solution of `A_lev x = b` by two cycles on level `lev`, accelerated by
    /// two steps of flexible conjugate gradients (Notay's K-cycle). `cw` holds the cycle work
    /// ([`Amg::mg_cycle`]) of levels lev.., `kw` the K-cycle work of levels lev...
    pub(super) fn kcycle(
        &self,
        a: &Csr,
        lev: usize,
        b: &[f64],
        x: &mut [f64],
        cw: &mut [CycleWork],
        kw: &mut [KWork],
    ) {
        let n = b.len();
        let (k, krest) = kw.split_first_mut().expect("work of each level");
        let m = self.op(a, lev);
        for v in [&mut k.x1, &mut k.v1, &mut k.r2, &mut k.x2, &mut k.v2] {
            v.resize(n, 0.0);
        }
        let par = m.parallel();
        // x = t x1 (+ c x2)
        let combine = |x: &mut [f64], t: f64, x1: &[f64], c_x2: Option<(f64, &[f64])>| {
            blocks_if(
                par,
                x,
                |r, xb| match c_x2 {
                    None => xb.iter_mut().zip(&x1[r]).for_each(|(x, x1)| *x = t * x1),
                    Some((c, x2)) => xb
                        .iter_mut()
                        .zip(&x1[r.clone()])
                        .zip(&x2[r])
                        .for_each(|((x, x1), x2)| *x = t * x1 + c * x2),
                },
                |(), ()| (),
            )
        };
        self.mg_cycle(a, lev, b, &mut k.x1, cw, krest);
        let (rho1, [alpha1, bb]) = m.mul_dots(&k.x1, &mut k.v1, [(&k.x1, b), (b, b)]);
        if rho1 <= 0.0 || !rho1.is_finite() {
            x.copy_from_slice(&k.x1);
            return;
        }
        let t = alpha1 / rho1;
        let v1 = &k.v1;
        let res2 = blocks_if(
            par,
            &mut k.r2,
            |r, r2b| {
                let mut res2 = 0.0;
                for ((r2, b), v) in r2b.iter_mut().zip(&b[r.clone()]).zip(&v1[r]) {
                    *r2 = b - t * v;
                    res2 += *r2 * *r2;
                }
                res2
            },
            |a, b| a + b,
        )
        .sqrt();
        let res1 = bb.sqrt();
        // the first cycle already reduced the residual enough (Notay's t = 0.25)
        if res2 <= 0.25 * res1 {
            combine(x, t, &k.x1, None);
            return;
        }
        self.mg_cycle(a, lev, &k.r2, &mut k.x2, cw, krest);
        let (beta, [gamma, alpha2]) =
            m.mul_dots(&k.x2, &mut k.v2, [(&k.x2, &k.v1), (&k.x2, &k.r2)]);
        let rho2 = beta - gamma * gamma / rho1;
        if rho2 <= 0.0 || !rho2.is_finite() {
            combine(x, t, &k.x1, None);
            return;
        }
        let c1 = t - gamma * alpha2 / (rho1 * rho2);
        let c2 = alpha2 / rho2;
        combine(x, c1, &k.x1, Some((c2, &k.x2)));
    }
}
