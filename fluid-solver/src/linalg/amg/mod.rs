//! Aggregation algebraic multigrid (double pairwise aggregation in the spirit of Notay's
//! AGMG, piecewise-constant prolongation, Galerkin coarse operators `A_c = Pᵀ A P`, symmetric
//! Gauss–Seidel smoothing, a sparse Cholesky factorization on the coarsest level).

mod aggregation;
mod coarse;
mod cycle;

use crate::linalg::csr::{COARSE_PAR_MIN, Csr};
use crate::parallel::PAR_MIN;
use aggregation::{
    Transfer, galerkin_pattern, pairwise, restrict_gather, restrict_values, reverse_map,
    smoother_values,
};
use coarse::CoarseSolver;
use cycle::{CycleWork, KWork};

/// Aggregation AMG hierarchy; the aggregates are fixed at construction, the values can be
/// refreshed with [`Amg::update`] when only the coefficients change. The finest level is
/// the caller's matrix (passed to each solve, not copied).
pub struct Amg {
    n: usize,
    /// Transfer from level l to l + 1.
    transfers: Vec<Transfer>,
    /// Operators of levels 1..; the last is the coarsest (a copy of the fine matrix when
    /// there are no transfers).
    ops: Vec<Csr>,
    /// None if the coarsest level's pattern could not be analysed (not expected; its solve
    /// then falls back to smoothing sweeps).
    coarse: Option<CoarseSolver>,
    /// One per level, the coarsest included.
    cycle_work: Vec<CycleWork>,
    kwork: Vec<KWork>,
    /// Work vectors of [`pcg_amg`]: r, z, p, q.
    pub(super) pcg: [Vec<f64>; 4],
}

/// The hierarchy is coarsened until a level has at most this many rows; that level is
/// solved directly ([`CoarseSolver`]). The same as [`COARSE_PAR_MIN`], so that a hierarchy
/// whose fine level runs on the team has no level on which the team waits for one thread
/// but the direct solve.
pub(super) const DIRECT_MAX: usize = COARSE_PAR_MIN;

impl Amg {
    /// The hierarchy of `a`, aggregated from its values.
    pub fn new(a: &Csr) -> Amg {
        Amg::build(a, None)
    }

    /// The hierarchy of `a` on the aggregates of another hierarchy ([`Amg::aggregates`]),
    /// its values refreshed from `a` as [`Amg::update`] does: a hierarchy built for an
    /// earlier matrix of the same pattern and updated since comes back the same, bitwise
    /// (a restarted run's). `None` if the aggregates do not fit `a`.
    pub fn with_aggregates(a: &Csr, aggregates: &[Vec<u32>]) -> Option<Amg> {
        let mut n = a.n;
        for agg in aggregates {
            if agg.len() != n {
                return None;
            }
            n = agg.iter().max().map_or(0, |&g| g as usize + 1);
            let mut seen = vec![false; n];
            agg.iter().for_each(|&g| seen[g as usize] = true);
            if seen.contains(&false) {
                return None;
            }
        }
        let mut amg = Amg::build(a, Some(aggregates));
        amg.update(a);
        Some(amg)
    }

    /// The aggregate of each row on every level but the coarsest, finest first.
    pub fn aggregates(&self) -> Vec<Vec<u32>> {
        self.transfers.iter().map(|t| t.agg.clone()).collect()
    }

    fn build(a: &Csr, given: Option<&[Vec<u32>]>) -> Amg {
        let mut transfers = Vec::new();
        let mut ops: Vec<Csr> = Vec::new();
        while transfers.len() < 30 {
            let cur = ops.last().unwrap_or(a);
            let (agg, nc2) = match given {
                Some(levels) => {
                    let Some(g) = levels.get(transfers.len()) else {
                        break;
                    };
                    let nc = g.iter().max().map_or(0, |&c| c as usize + 1);
                    (g.iter().map(|&c| c as usize).collect::<Vec<usize>>(), nc)
                }
                None => {
                    if cur.n <= DIRECT_MAX {
                        break;
                    }
                    let (agg1, nc1) = pairwise(cur);
                    let (mut c1, m1) = galerkin_pattern(cur, &agg1, nc1);
                    restrict_values(cur, &m1, &mut c1);
                    let (agg2, nc2) = pairwise(&c1);
                    let agg: Vec<usize> = agg1.iter().map(|&g| agg2[g]).collect();
                    if nc2 as f64 > 0.9 * cur.n as f64 {
                        break;
                    }
                    (agg, nc2)
                }
            };
            let (mut coarse, map) = galerkin_pattern(cur, &agg, nc2);
            restrict_values(cur, &map, &mut coarse);
            let (mut val32, mut inv) = (Vec::new(), Vec::new());
            smoother_values(cur, &mut val32, &mut inv);
            let mut member_ptr = vec![0u32; nc2 + 1];
            for &g in &agg {
                member_ptr[g + 1] += 1;
            }
            for c in 0..nc2 {
                member_ptr[c + 1] += member_ptr[c];
            }
            let mut fill = member_ptr.clone();
            let mut members = vec![0u32; agg.len()];
            for (i, &g) in agg.iter().enumerate() {
                members[fill[g] as usize] = i as u32;
                fill[g] += 1;
            }
            let (rmap_ptr, rmap) = reverse_map(&map, coarse.val.len());
            transfers.push(Transfer {
                rmap_ptr,
                rmap,
                member_ptr,
                members,
                agg: agg.iter().map(|&g| g as u32).collect(),
                map,
                val32,
                inv,
            });
            ops.push(coarse);
        }
        if ops.is_empty() {
            ops.push(a.clone());
        } else if a.n >= PAR_MIN {
            for op in &mut ops {
                op.par_min = COARSE_PAR_MIN;
            }
        }
        let nl = transfers.len();
        let mut amg = Amg {
            n: a.n,
            transfers,
            ops,
            coarse: None,
            cycle_work: (0..=nl).map(|_| CycleWork::default()).collect(),
            kwork: (0..=nl).map(|_| KWork::default()).collect(),
            pcg: Default::default(),
        };
        let coarsest = amg.ops.last().expect("a coarsest level");
        amg.coarse = CoarseSolver::new(coarsest)
            .inspect_err(|e| tracing::warn!("AMG: no direct solver on the coarsest level: {e}"))
            .ok();
        amg.factor_coarse();
        amg
    }

    /// Number of levels including the coarsest.
    pub fn n_levels(&self) -> usize {
        self.transfers.len() + 1
    }

    /// Refreshes all coarse values from a fine matrix of the same pattern.
    pub fn update(&mut self, a: &Csr) {
        assert_eq!(a.n, self.n, "AMG hierarchy of another matrix");
        if self.transfers.is_empty() {
            self.ops[0].val.copy_from_slice(&a.val);
        }
        for k in 0..self.transfers.len() {
            let (head, tail) = self.ops.split_at_mut(k);
            let fine = head.last().unwrap_or(a);
            let t = &mut self.transfers[k];
            smoother_values(fine, &mut t.val32, &mut t.inv);
            if fine.parallel() {
                restrict_gather(fine, &t.rmap_ptr, &t.rmap, &mut tail[0]);
            } else {
                restrict_values(fine, &t.map, &mut tail[0]);
            }
        }
        self.factor_coarse();
    }

    fn factor_coarse(&mut self) {
        let c = self.ops.last().expect("a coarsest level");
        if let Some(cs) = &mut self.coarse {
            cs.factorize(c);
        }
    }

    /// z = M⁻¹ r for the fine matrix `a` the hierarchy was built or updated from: one cycle
    /// from a zero initial guess.
    pub fn apply(&mut self, a: &Csr, r: &[f64], z: &mut [f64]) {
        let mut cw = std::mem::take(&mut self.cycle_work);
        let mut kw = std::mem::take(&mut self.kwork);
        self.mg_cycle(a, 0, r, z, &mut cw, &mut kw[1..]);
        self.cycle_work = cw;
        self.kwork = kw;
    }
}
