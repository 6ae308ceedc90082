//! Sparse linear algebra: compressed-row matrices built from the mesh's face addressing,
//! Gauss–Seidel, and a preconditioned conjugate gradient with an aggregation algebraic
//! multigrid V-cycle (double pairwise aggregation in the spirit of Notay's AGMG,
//! piecewise-constant prolongation, Galerkin coarse operators `A_c = Pᵀ A P`,
//! symmetric Gauss–Seidel smoothing, dense LU on the coarsest level).

use crate::mesh::Mesh;

/// A square sparse matrix in compressed-row form.
#[derive(Debug, Clone)]
pub struct Csr {
    pub n: usize,
    pub row_ptr: Vec<usize>,
    /// Column of each entry (u32: less memory traffic in the bandwidth-bound kernels).
    pub col: Vec<u32>,
    pub val: Vec<f64>,
    /// Position of the diagonal entry of each row in `col`/`val`.
    pub diag_pos: Vec<usize>,
}

/// Rows per parallel task of the row-wise kernels.
const CHUNK: usize = 4096;

/// Below this size the kernels run serially (the thread hand-over costs more).
const PAR_MIN: usize = 16_384;

fn parallel(n: usize) -> bool {
    n >= PAR_MIN && rayon::current_num_threads() > 1
}

impl Csr {
    #[inline(always)]
    fn row_dot(&self, i: usize, x: &[f64]) -> f64 {
        let (s, e) = (self.row_ptr[i], self.row_ptr[i + 1]);
        let mut acc = 0.0;
        for (v, &c) in self.val[s..e].iter().zip(&self.col[s..e]) {
            acc += v * x[c as usize];
        }
        acc
    }

    /// y = A x
    pub fn mul(&self, x: &[f64], y: &mut [f64]) {
        if parallel(self.n) {
            use rayon::prelude::*;
            y[..self.n]
                .par_chunks_mut(CHUNK)
                .enumerate()
                .for_each(|(k, yc)| {
                    for (j, yi) in yc.iter_mut().enumerate() {
                        *yi = self.row_dot(k * CHUNK + j, x);
                    }
                });
        } else {
            for i in 0..self.n {
                y[i] = self.row_dot(i, x);
            }
        }
    }

    /// One forward (or backward) Gauss–Seidel sweep on A x = b. On several threads the
    /// rows are split into one contiguous block per thread, each swept by Gauss–Seidel with
    /// the other blocks' values from before the sweep (hybrid Gauss–Seidel / block Jacobi):
    /// the forward and backward sweeps stay each other's transpose, so a V-cycle with them
    /// remains a symmetric preconditioner.
    pub fn gs_sweep(&self, x: &mut [f64], b: &[f64], backward: bool) {
        let n = self.n;
        if !parallel(n) {
            self.gs_block(x, None, b, 0, n, backward);
            return;
        }
        use rayon::prelude::*;
        let nt = rayon::current_num_threads();
        let len = n.div_ceil(nt);
        let old = x[..n].to_vec();
        x[..n].par_chunks_mut(len).enumerate().for_each(|(k, xc)| {
            let start = k * len;
            self.gs_block(xc, Some(&old), b, start, start + xc.len(), backward);
        });
    }

    /// Gauss–Seidel over rows `start..end`; `xb` holds x of those rows (index from
    /// `start`), `old` (if any) the values of all other rows.
    fn gs_block(
        &self,
        xb: &mut [f64],
        old: Option<&[f64]>,
        b: &[f64],
        start: usize,
        end: usize,
        backward: bool,
    ) {
        match old {
            None => {
                // serial sweep: xb is all of x
                debug_assert!(start == 0 && end == self.n);
                if backward {
                    for i in (start..end).rev() {
                        {
                            // the reciprocal is off the loop-carried dependency chain
                            let inv = 1.0 / self.val[self.diag_pos[i]];
                            xb[i] += (b[i] - self.row_dot(i, xb)) * inv;
                        }
                    }
                } else {
                    for i in start..end {
                        {
                            // the reciprocal is off the loop-carried dependency chain
                            let inv = 1.0 / self.val[self.diag_pos[i]];
                            xb[i] += (b[i] - self.row_dot(i, xb)) * inv;
                        }
                    }
                }
            }
            Some(o) => {
                let row = |i: usize, xb: &mut [f64]| {
                    let (s, e) = (self.row_ptr[i], self.row_ptr[i + 1]);
                    let mut acc = b[i];
                    for (v, &c) in self.val[s..e].iter().zip(&self.col[s..e]) {
                        let c = c as usize;
                        let xc = if (start..end).contains(&c) {
                            xb[c - start]
                        } else {
                            o[c]
                        };
                        acc -= v * xc;
                    }
                    // acc = b − A x with the current x_i included: x_i += acc / a_ii
                    let inv = 1.0 / self.val[self.diag_pos[i]];
                    xb[i - start] += acc * inv;
                };
                if backward {
                    for i in (start..end).rev() {
                        row(i, xb);
                    }
                } else {
                    for i in start..end {
                        row(i, xb);
                    }
                }
            }
        }
    }

    /// r = b - A x, returns ‖r‖₂.
    pub fn residual(&self, x: &[f64], b: &[f64], r: &mut [f64]) -> f64 {
        if parallel(self.n) {
            use rayon::prelude::*;
            let s2: f64 = r[..self.n]
                .par_chunks_mut(CHUNK)
                .enumerate()
                .map(|(k, rc)| {
                    let mut s2 = 0.0;
                    for (j, ri) in rc.iter_mut().enumerate() {
                        let i = k * CHUNK + j;
                        let s = b[i] - self.row_dot(i, x);
                        *ri = s;
                        s2 += s * s;
                    }
                    s2
                })
                .sum();
            return s2.sqrt();
        }
        let mut s2 = 0.0;
        for i in 0..self.n {
            let s = b[i] - self.row_dot(i, x);
            r[i] = s;
            s2 += s * s;
        }
        s2.sqrt()
    }
}

/// The sparsity pattern of a cell-centred operator on a mesh, with the positions of each
/// internal face's two off-diagonal entries.
#[derive(Debug, Clone)]
pub struct MeshPattern {
    pub csr: Csr,
    /// Entry (owner row, neighbour column) of each internal face.
    pub upper_pos: Vec<usize>,
    /// Entry (neighbour row, owner column) of each internal face.
    pub lower_pos: Vec<usize>,
}

impl MeshPattern {
    pub fn new(mesh: &Mesh) -> MeshPattern {
        let n = mesh.n_cells;
        assert!(n < u32::MAX as usize, "{n} cells: at most 2^32 - 1 rows");
        let ni = mesh.n_internal();
        let mut nbrs: Vec<Vec<(usize, usize, bool)>> = vec![Vec::new(); n];
        for f in 0..ni {
            let (o, nb) = (mesh.owner[f], mesh.neighbour[f]);
            nbrs[o].push((nb, f, true));
            nbrs[nb].push((o, f, false));
        }
        let mut row_ptr = vec![0; n + 1];
        let mut col = Vec::with_capacity(n + 2 * ni);
        let mut diag_pos = vec![0; n];
        let mut upper_pos = vec![0; ni];
        let mut lower_pos = vec![0; ni];
        for i in 0..n {
            let mut list = nbrs[i].clone();
            list.push((i, usize::MAX, false));
            list.sort_by_key(|e| e.0);
            for (c, f, up) in list {
                let k = col.len();
                col.push(c as u32);
                if c == i {
                    diag_pos[i] = k;
                } else if up {
                    upper_pos[f] = k;
                } else {
                    lower_pos[f] = k;
                }
            }
            row_ptr[i + 1] = col.len();
        }
        let nnz = col.len();
        MeshPattern {
            csr: Csr {
                n,
                row_ptr,
                col,
                val: vec![0.0; nnz],
                diag_pos,
            },
            upper_pos,
            lower_pos,
        }
    }

    /// Fills the values from face-addressed coefficients (`upper[f]` in the owner's row,
    /// `lower[f]` in the neighbour's row).
    pub fn fill(&mut self, diag: &[f64], upper: &[f64], lower: &[f64]) {
        let csr = &mut self.csr;
        for (i, &d) in diag.iter().enumerate() {
            csr.val[csr.diag_pos[i]] = d;
        }
        for f in 0..upper.len() {
            csr.val[self.upper_pos[f]] = upper[f];
            csr.val[self.lower_pos[f]] = lower[f];
        }
    }
}

/// Result of an iterative solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveStats {
    pub iterations: usize,
    pub initial_residual: f64,
    pub final_residual: f64,
    pub converged: bool,
}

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
    while res > target && it < max_iter {
        a.gs_sweep(x, b, it % 2 == 1);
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
        converged: res <= target,
    }
}

struct Level {
    a: Csr,
    /// Coarse aggregate of each fine row.
    agg: Vec<usize>,
    /// Coarse entry receiving each fine entry of `a`.
    map: Vec<usize>,
}

/// Aggregation AMG hierarchy; the aggregates are fixed at construction, the values can be
/// refreshed with [`Amg::update`] when only the coefficients change.
pub struct Amg {
    levels: Vec<Level>,
    coarse: Csr,
    coarse_lu: Option<nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>>,
    work: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)>,
}

/// Pairwise matching by the strongest negative connection.
fn pairwise(a: &Csr) -> (Vec<usize>, usize) {
    let n = a.n;
    let mut agg = vec![usize::MAX; n];
    let mut nc = 0;
    for i in 0..n {
        if agg[i] != usize::MAX {
            continue;
        }
        let mut best = usize::MAX;
        let mut best_v = 0.0;
        let dii = a.val[a.diag_pos[i]].abs();
        for k in a.row_ptr[i]..a.row_ptr[i + 1] {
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
fn galerkin_pattern(a: &Csr, agg: &[usize], nc: usize) -> (Csr, Vec<usize>) {
    let mut rows: Vec<Vec<usize>> = vec![Vec::new(); nc];
    for i in 0..a.n {
        let ci = agg[i];
        for k in a.row_ptr[i]..a.row_ptr[i + 1] {
            rows[ci].push(agg[a.col[k] as usize]);
        }
    }
    let mut row_ptr = vec![0; nc + 1];
    let mut col = Vec::new();
    let mut diag_pos = vec![0; nc];
    for (ci, r) in rows.iter_mut().enumerate() {
        r.push(ci);
        r.sort_unstable();
        r.dedup();
        for &c in r.iter() {
            if c == ci {
                diag_pos[ci] = col.len();
            }
            col.push(c as u32);
        }
        row_ptr[ci + 1] = col.len();
    }
    let mut map = vec![0; a.val.len()];
    for i in 0..a.n {
        let ci = agg[i];
        let (s, e) = (row_ptr[ci], row_ptr[ci + 1]);
        for k in a.row_ptr[i]..a.row_ptr[i + 1] {
            let cj = agg[a.col[k] as usize] as u32;
            let pos = col[s..e].binary_search(&cj).unwrap_or(0);
            map[k] = s + pos;
        }
    }
    let nnz = col.len();
    (
        Csr {
            n: nc,
            row_ptr,
            col,
            val: vec![0.0; nnz],
            diag_pos,
        },
        map,
    )
}

fn restrict_values(fine: &Csr, map: &[usize], coarse: &mut Csr) {
    coarse.val.iter_mut().for_each(|v| *v = 0.0);
    for (k, &m) in map.iter().enumerate() {
        coarse.val[m] += fine.val[k];
    }
}

const COARSEST: usize = 200;

impl Amg {
    pub fn new(a: &Csr) -> Amg {
        let mut levels = Vec::new();
        let mut cur = a.clone();
        while cur.n > COARSEST && levels.len() < 30 {
            let (agg1, nc1) = pairwise(&cur);
            let (mut c1, m1) = galerkin_pattern(&cur, &agg1, nc1);
            restrict_values(&cur, &m1, &mut c1);
            let (agg2, nc2) = pairwise(&c1);
            let agg: Vec<usize> = agg1.iter().map(|&g| agg2[g]).collect();
            if nc2 as f64 > 0.9 * cur.n as f64 {
                break;
            }
            let (mut coarse, map) = galerkin_pattern(&cur, &agg, nc2);
            restrict_values(&cur, &map, &mut coarse);
            levels.push(Level { a: cur, agg, map });
            cur = coarse;
        }
        let work = levels
            .iter()
            .map(|l| (vec![0.0; l.a.n], vec![0.0; l.a.n], vec![0.0; l.a.n]))
            .collect();
        let mut amg = Amg {
            levels,
            coarse: cur,
            coarse_lu: None,
            work,
        };
        amg.factor_coarse();
        amg
    }

    /// Number of levels including the coarsest.
    pub fn n_levels(&self) -> usize {
        self.levels.len() + 1
    }

    /// Refreshes all coarse values from a fine matrix of the same pattern.
    pub fn update(&mut self, a: &Csr) {
        if let Some(l0) = self.levels.first_mut() {
            l0.a.val.copy_from_slice(&a.val);
        } else {
            self.coarse.val.copy_from_slice(&a.val);
        }
        for k in 0..self.levels.len() {
            let (head, tail) = self.levels.split_at_mut(k + 1);
            let fine = &head[k];
            let target = match tail.first_mut() {
                Some(l) => &mut l.a,
                None => &mut self.coarse,
            };
            restrict_values(&fine.a, &fine.map, target);
        }
        self.factor_coarse();
    }

    fn factor_coarse(&mut self) {
        let c = &self.coarse;
        let mut m = nalgebra::DMatrix::<f64>::zeros(c.n, c.n);
        for i in 0..c.n {
            for k in c.row_ptr[i]..c.row_ptr[i + 1] {
                m[(i, c.col[k] as usize)] = c.val[k];
            }
        }
        self.coarse_lu = Some(m.lu());
    }

    fn coarse_solve(&self, b: &[f64], x: &mut [f64]) {
        let rhs = nalgebra::DVector::from_column_slice(b);
        match self.coarse_lu.as_ref().and_then(|lu| lu.solve(&rhs)) {
            Some(sol) => x.copy_from_slice(sol.as_slice()),
            None => {
                // singular coarse operator: a few smoothing sweeps instead
                x.iter_mut().for_each(|v| *v = 0.0);
                for s in 0..20 {
                    self.coarse.gs_sweep(x, b, s % 2 == 1);
                }
            }
        }
    }

    /// z = M⁻¹ r: one V-cycle from a zero initial guess.
    pub fn apply(&mut self, r: &[f64], z: &mut [f64]) {
        self.vcycle(0, r, z);
    }

    fn vcycle(&mut self, lev: usize, b: &[f64], x: &mut [f64]) {
        if lev == self.levels.len() {
            self.coarse_solve(b, x);
            return;
        }
        let (mut res, mut bc, mut xc) = std::mem::take(&mut self.work[lev]);
        let nc = if lev + 1 < self.levels.len() {
            self.levels[lev + 1].a.n
        } else {
            self.coarse.n
        };
        bc.resize(nc, 0.0);
        xc.resize(nc, 0.0);
        {
            let l = &self.levels[lev];
            x.iter_mut().for_each(|v| *v = 0.0);
            l.a.gs_sweep(x, b, false);
            bc.iter_mut().for_each(|v| *v = 0.0);
            if parallel(l.a.n) {
                l.a.residual(x, b, &mut res);
                for (i, &g) in l.agg.iter().enumerate() {
                    bc[g] += res[i];
                }
            } else {
                // residual and restriction in one pass
                for (i, &g) in l.agg.iter().enumerate() {
                    bc[g] += b[i] - l.a.row_dot(i, x);
                }
            }
        }
        if lev + 1 < self.levels.len() {
            // K-cycle (Notay): two coarse cycles combined by two steps of flexible CG on
            // the coarse level; unsmoothed aggregation needs it to keep the iteration count
            // independent of the number of levels
            self.kcycle(lev + 1, &bc, &mut xc);
        } else {
            self.vcycle(lev + 1, &bc, &mut xc);
        }
        {
            let l = &self.levels[lev];
            for (i, &g) in l.agg.iter().enumerate() {
                x[i] += xc[g];
            }
            l.a.gs_sweep(x, b, true);
        }
        self.work[lev] = (res, bc, xc);
    }
}

impl Amg {
    /// Approximate solution of `A_lev x = b` by two cycles on level `lev`, accelerated by
    /// two steps of flexible conjugate gradients (Notay's K-cycle).
    fn kcycle(&mut self, lev: usize, b: &[f64], x: &mut [f64]) {
        let n = b.len();
        let mut x1 = vec![0.0; n];
        self.vcycle(lev, b, &mut x1);
        let mut v1 = vec![0.0; n];
        self.levels[lev].a.mul(&x1, &mut v1);
        let rho1 = dot(&x1, &v1);
        let alpha1 = dot(&x1, b);
        if rho1 <= 0.0 || !rho1.is_finite() {
            x.copy_from_slice(&x1);
            return;
        }
        let t = alpha1 / rho1;
        let r2: Vec<f64> = b.iter().zip(&v1).map(|(b, v)| b - t * v).collect();
        let res2 = dot(&r2, &r2).sqrt();
        let res1 = dot(b, b).sqrt();
        // the first cycle already reduced the residual enough (Notay's t = 0.25)
        if res2 <= 0.25 * res1 {
            for i in 0..n {
                x[i] = t * x1[i];
            }
            return;
        }
        let mut x2 = vec![0.0; n];
        self.vcycle(lev, &r2, &mut x2);
        let mut v2 = vec![0.0; n];
        self.levels[lev].a.mul(&x2, &mut v2);
        let gamma = dot(&x2, &v1);
        let beta = dot(&x2, &v2);
        let alpha2 = dot(&x2, &r2);
        let rho2 = beta - gamma * gamma / rho1;
        if rho2 <= 0.0 || !rho2.is_finite() {
            for i in 0..n {
                x[i] = t * x1[i];
            }
            return;
        }
        let c1 = t - gamma * alpha2 / (rho1 * rho2);
        let c2 = alpha2 / rho2;
        for i in 0..n {
            x[i] = c1 * x1[i] + c2 * x2[i];
        }
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(a, b)| a * b).sum()
}

fn pdot(a: &[f64], b: &[f64]) -> f64 {
    use rayon::prelude::*;
    a.par_chunks(CHUNK)
        .zip(b.par_chunks(CHUNK))
        .map(|(a, b)| dot(a, b))
        .sum()
}

/// Flexible conjugate gradient preconditioned by one AMG K-cycle, until
/// ‖r‖ ≤ max(rel ‖r₀‖, abs).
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
    let mut r = vec![0.0; n];
    let r0 = a.residual(x, b, &mut r);
    let target = (rel * r0).max(abs);
    let mut res = r0;
    let mut z = vec![0.0; n];
    let mut p = vec![0.0; n];
    let mut q = vec![0.0; n];
    let mut rz_old = 0.0;
    let mut r_prev = vec![0.0; n];
    let mut it = 0;
    let par = parallel(n);
    while res > target && it < max_iter {
        amg.apply(&r, &mut z);
        let rz = if par { pdot(&r, &z) } else { dot(&r, &z) };
        if it == 0 {
            p.copy_from_slice(&z);
        } else {
            // flexible (Polak–Ribière) β: the K-cycle preconditioner varies slightly
            let zr_prev = if par {
                pdot(&r_prev, &z)
            } else {
                dot(&r_prev, &z)
            };
            let beta = (rz - zr_prev) / rz_old;
            if par {
                use rayon::prelude::*;
                p.par_iter_mut()
                    .zip(z.par_iter())
                    .with_min_len(CHUNK)
                    .for_each(|(p, z)| *p = z + beta * *p);
            } else {
                for i in 0..n {
                    p[i] = z[i] + beta * p[i];
                }
            }
        }
        rz_old = rz;
        a.mul(&p, &mut q);
        let pq = if par { pdot(&p, &q) } else { dot(&p, &q) };
        if pq.abs() < 1e-300 {
            break;
        }
        let alpha = rz / pq;
        r_prev.copy_from_slice(&r);
        let s2 = if par {
            use rayon::prelude::*;
            x[..n]
                .par_chunks_mut(CHUNK)
                .zip(r.par_chunks_mut(CHUNK))
                .zip(p.par_chunks(CHUNK).zip(q.par_chunks(CHUNK)))
                .map(|((xc, rc), (pc, qc))| {
                    let mut s2 = 0.0;
                    for i in 0..xc.len() {
                        xc[i] += alpha * pc[i];
                        rc[i] -= alpha * qc[i];
                        s2 += rc[i] * rc[i];
                    }
                    s2
                })
                .sum()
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
    SolveStats {
        iterations: it,
        initial_residual: r0,
        final_residual: res,
        converged: res <= target,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::blockmesh;

    /// 5-point Laplacian (Dirichlet-like diagonal shift at the walls) on a cavity mesh.
    fn poisson(n: usize) -> (MeshPattern, Vec<f64>) {
        let m = blockmesh::cavity(1.0, n);
        let mut pat = MeshPattern::new(&m);
        let ni = m.n_internal();
        let mut diag = vec![0.0; m.n_cells];
        let mut up = vec![0.0; ni];
        for f in 0..ni {
            let c = m.delta_coeff[f] * m.face_mag[f];
            up[f] = -c;
            diag[m.owner[f]] += c;
            diag[m.neighbour[f]] += c;
        }
        for f in ni..m.n_faces() {
            diag[m.owner[f]] += m.delta_coeff[f] * m.face_mag[f];
        }
        pat.fill(&diag, &up, &up);
        let b: Vec<f64> = m
            .cell_centres
            .iter()
            .map(|c| (c[0] * 7.0).sin() + c[1])
            .collect();
        (pat, b)
    }

    #[test]
    fn amg_pcg_converges_fast_and_mesh_independently() {
        let mut its = Vec::new();
        for n in [32, 128] {
            let (pat, b) = poisson(n);
            let mut amg = Amg::new(&pat.csr);
            let mut x = vec![0.0; b.len()];
            let s = pcg_amg(&pat.csr, &mut amg, &mut x, &b, 1e-10, 0.0, 200);
            assert!(s.converged, "{s:?}");
            let mut r = vec![0.0; b.len()];
            let res = pat.csr.residual(&x, &b, &mut r);
            assert!(res <= 1e-10 * s.initial_residual * 1.01);
            its.push(s.iterations);
        }
        assert!(its[1] <= 40, "{its:?}");
        assert!(its[1] <= 2 * its[0] + 4, "{its:?}");
    }

    #[test]
    fn gauss_seidel_solves_diagonally_dominant() {
        let (mut pat, b) = poisson(16);
        for i in 0..pat.csr.n {
            let k = pat.csr.diag_pos[i];
            pat.csr.val[k] *= 2.0;
        }
        let mut x = vec![0.0; b.len()];
        let s = gauss_seidel(&pat.csr, &mut x, &b, 1e-10, 0.0, 500);
        assert!(s.converged, "{s:?}");
    }
}
