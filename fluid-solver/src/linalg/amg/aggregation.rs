//! Coarsening: pairwise aggregation, the Galerkin coarse pattern and the restriction of
//! the values, and the single-precision smoother values of a level.

use crate::linalg::csr::Csr;
use crate::parallel::blocks_if;
use crate::parallel::team;

/// Transfer from one level to the next coarser one.
pub(super) struct Transfer {
    /// Coarse aggregate of each fine row.
    pub(super) agg: Vec<u32>,
    /// The fine rows of each aggregate: `members[member_ptr[c]..member_ptr[c + 1]]`.
    pub(super) member_ptr: Vec<u32>,
    pub(super) members: Vec<u32>,
    /// Coarse entry receiving each fine entry.
    pub(super) map: Vec<u32>,
    /// The fine entries adding to each coarse entry ([`reverse_map`]), for the parallel
    /// restriction.
    pub(super) rmap_ptr: Vec<u32>,
    pub(super) rmap: Vec<u32>,
    /// The fine level's values rounded to single precision, and the reciprocals of their
    /// diagonal: the smoother and the residual it restricts work with these
    /// ([`smoother_values`]).
    pub(super) val32: Vec<f32>,
    pub(super) inv: Vec<f64>,
}

/// The values of `fine` in single precision (`val32`) and the reciprocals of their diagonal
/// (`inv`), for the smoothing of a multigrid level. The cycle is then exactly that of the
/// rounded matrix (in double-precision arithmetic): symmetric, since a_ij and a_ji round
/// alike, and a preconditioner as good, while the smoother, the level's most frequent pass,
/// reads 12 bytes per entry instead of 16: less traffic to the cache that the two cores
/// (and the host's other guests) share, which is what holds the sweeps back on 2 threads
/// (measurements: docs/verification/fluid.md, section "`smoother_values`").
/// The coarse operators are restricted from the double-precision values.
pub(super) fn smoother_values(fine: &Csr, val32: &mut Vec<f32>, inv: &mut Vec<f64>) {
    val32.resize(fine.val.len(), 0.0);
    let src = &fine.val[..];
    blocks_if(
        fine.parallel(),
        val32,
        |r, out| {
            for (o, &v) in out.iter_mut().zip(&src[r]) {
                *o = v as f32;
            }
        },
        |(), ()| (),
    );
    inv.clear();
    inv.extend(
        fine.diag_pos
            .iter()
            .map(|&k| 1.0 / f64::from(val32[k as usize])),
    );
}

/// Pairwise matching by the strongest negative connection.
pub(super) fn pairwise(a: &Csr) -> (Vec<usize>, usize) {
    let n = a.n;
    let mut agg = vec![usize::MAX; n];
    let mut nc = 0;
    for i in 0..n {
        if agg[i] != usize::MAX {
            continue;
        }
        let mut best = usize::MAX;
        let mut best_v = 0.0;
        let dii = a.val[a.diag_pos[i] as usize].abs();
        let (s, e) = a.range(i);
        for k in s..e {
            let j = a.col[k] as usize;
            if j != i && agg[j] == usize::MAX {
                let v = -a.val[k];
                if v > best_v && v > 1e-8 * dii {
                    best_v = v;
                    best = j;
                }
            }
        }
        agg[i] = nc;
        if best != usize::MAX {
            agg[best] = nc;
        }
        nc += 1;
    }
    (agg, nc)
}

/// Coarse pattern and fine→coarse entry map for aggregates `agg`.
pub(super) fn galerkin_pattern(a: &Csr, agg: &[usize], nc: usize) -> (Csr, Vec<u32>) {
    let mut rows: Vec<Vec<usize>> = vec![Vec::new(); nc];
    for i in 0..a.n {
        let ci = agg[i];
        let (s, e) = a.range(i);
        for k in s..e {
            rows[ci].push(agg[a.col[k] as usize]);
        }
    }
    let mut row_ptr = vec![0u32; nc + 1];
    let mut col = Vec::new();
    for (ci, r) in rows.iter_mut().enumerate() {
        r.push(ci);
        r.sort_unstable();
        r.dedup();
        col.extend(r.iter().map(|&c| c as u32));
        row_ptr[ci + 1] = col.len() as u32;
    }
    let mut map = vec![0; a.val.len()];
    for i in 0..a.n {
        let ci = agg[i];
        let (s, e) = (row_ptr[ci] as usize, row_ptr[ci + 1] as usize);
        let (fs, fe) = a.range(i);
        for k in fs..fe {
            let cj = agg[a.col[k] as usize] as u32;
            let pos = col[s..e].binary_search(&cj).unwrap_or(0);
            map[k] = (s + pos) as u32;
        }
    }
    let nnz = col.len();
    (Csr::from_rows(nc, row_ptr, col, vec![0.0; nnz]), map)
}

pub(super) fn restrict_values(fine: &Csr, map: &[u32], coarse: &mut Csr) {
    coarse.val.iter_mut().for_each(|v| *v = 0.0);
    for (&v, &m) in fine.val.iter().zip(map) {
        coarse.val[m as usize] += v;
    }
}

/// The fine entries of each coarse entry in increasing order (`rmap[rmap_ptr[c]..
/// rmap_ptr[c + 1]]`), for [`restrict_gather`].
pub(super) fn reverse_map(map: &[u32], coarse_nnz: usize) -> (Vec<u32>, Vec<u32>) {
    let mut ptr = vec![0u32; coarse_nnz + 1];
    for &m in map {
        ptr[m as usize + 1] += 1;
    }
    for c in 0..coarse_nnz {
        ptr[c + 1] += ptr[c];
    }
    let mut next = ptr.clone();
    let mut rmap = vec![0u32; map.len()];
    for (k, &m) in map.iter().enumerate() {
        rmap[next[m as usize] as usize] = k as u32;
        next[m as usize] += 1;
    }
    (ptr, rmap)
}

/// [`restrict_values`] as a gather over the coarse entries, in parallel: the same sums in
/// the same order.
pub(super) fn restrict_gather(fine: &Csr, rptr: &[u32], rmap: &[u32], coarse: &mut Csr) {
    let fv = &fine.val[..];
    let sum = |c: usize| -> f64 {
        let mut acc = 0.0;
        for &k in &rmap[rptr[c] as usize..rptr[c + 1] as usize] {
            acc += fv[k as usize];
        }
        acc
    };
    team::for_blocks(&mut coarse.val, |r, vc| {
        for (i, v) in r.zip(vc.iter_mut()) {
            *v = sum(i);
        }
    });
}
