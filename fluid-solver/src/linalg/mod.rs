//! Sparse linear algebra: compressed-row matrices built from the mesh's face addressing,
//! Gauss–Seidel, and a preconditioned conjugate gradient with an aggregation algebraic
//! multigrid V-cycle (double pairwise aggregation in the spirit of Notay's AGMG,
//! piecewise-constant prolongation, Galerkin coarse operators `A_c = Pᵀ A P`,
//! symmetric Gauss–Seidel smoothing, a sparse Cholesky factorization on the coarsest level).

use crate::mesh::Mesh;
use crate::parallel::{PAR_MIN, parallel, team};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LltRef, SymbolicCholesky, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, MatMut, Par, Side};

/// A square sparse matrix in compressed-row form, columns sorted within each row.
#[derive(Debug, Clone)]
pub struct Csr {
    pub n: usize,
    /// u32 offsets and columns: less memory traffic in the bandwidth-bound kernels. The
    /// structure is private: the kernels read x and b unchecked at the columns and rows that
    /// [`Csr::from_rows`] validated.
    row_ptr: Vec<u32>,
    col: Vec<u32>,
    pub val: Vec<f64>,
    /// Position of the diagonal entry of each row in `col`/`val`.
    pub diag_pos: Vec<u32>,
    /// Largest |column − row|: the rows a block of rows reads from the blocks beside it.
    bandwidth: usize,
    /// Rows from which the kernels run on the team ([`PAR_MIN`]; lower on the coarse
    /// levels of a hierarchy whose fine level is parallel, [`COARSE_PAR_MIN`]).
    par_min: usize,
}

/// The same for the coarse levels of a multigrid hierarchy whose fine level runs in
/// parallel: they are visited many times per cycle and would otherwise hold the team up
/// (a team loop costs ~0.5 µs, a Gauss–Seidel sweep over 2 048 rows ~10 µs).
const COARSE_PAR_MIN: usize = 2_048;

/// A value type of the Gauss–Seidel kernels: f64, or f32 on the smoothed multigrid levels
/// ([`smoother_values`]).
trait Coef: Copy + Send + Sync {
    /// The value in double precision.
    fn f(self) -> f64;
}
impl Coef for f64 {
    #[inline(always)]
    fn f(self) -> f64 {
        self
    }
}
impl Coef for f32 {
    #[inline(always)]
    fn f(self) -> f64 {
        f64::from(self)
    }
}

/// A Gauss–Seidel sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sweep {
    Forward,
    /// Forward from x = 0 (x need not be zeroed: only the rows above are read).
    ForwardFromZero,
    Backward,
}

impl Csr {
    /// A matrix from its rows (columns sorted within each row, every diagonal present).
    pub fn from_rows(n: usize, row_ptr: Vec<u32>, col: Vec<u32>, val: Vec<f64>) -> Csr {
        assert!(
            col.len() < u32::MAX as usize,
            "{} entries: at most 2^32 - 1",
            col.len()
        );
        // the invariants the unchecked kernels rely on
        assert!(
            row_ptr.len() == n + 1 && row_ptr[0] == 0,
            "row offsets of {n} rows"
        );
        assert!(
            row_ptr.windows(2).all(|w| w[0] <= w[1]) && row_ptr[n] as usize == col.len(),
            "row offsets not increasing or not ending at the entry count"
        );
        assert_eq!(val.len(), col.len(), "one value per column entry");
        assert!(col.iter().all(|&c| (c as usize) < n), "column out of range");
        let mut diag_pos = vec![u32::MAX; n];
        let mut bandwidth = 0;
        for i in 0..n {
            let (s, e) = (row_ptr[i] as usize, row_ptr[i + 1] as usize);
            debug_assert!(
                col[s..e].windows(2).all(|w| w[0] < w[1]),
                "row {i} unsorted"
            );
            for k in s..e {
                let c = col[k] as usize;
                if c == i {
                    diag_pos[i] = k as u32;
                }
                bandwidth = bandwidth.max(c.abs_diff(i));
            }
            assert!(diag_pos[i] != u32::MAX, "row {i} has no diagonal entry");
        }
        Csr {
            n,
            row_ptr,
            col,
            val,
            diag_pos,
            bandwidth,
            par_min: PAR_MIN,
        }
    }

    /// Whether the kernels of this matrix run on the team.
    fn parallel(&self) -> bool {
        self.n >= self.par_min && team::size() > 1
    }

    #[inline(always)]
    fn range(&self, i: usize) -> (usize, usize) {
        (self.row_ptr[i] as usize, self.row_ptr[i + 1] as usize)
    }

    /// The rows' columns and values, and the structure.
    pub fn row_ptr(&self) -> &[u32] {
        &self.row_ptr
    }

    pub fn col(&self) -> &[u32] {
        &self.col
    }

    /// Σ_k a_ik x_k over entries `s..e` of `col`/`val` (within row i).
    ///
    /// # Safety
    /// `s..e` lies in a row's range and `x.len() >= self.n` (then every column indexes x:
    /// [`Csr::from_rows`] checked them).
    #[inline(always)]
    unsafe fn dot_range(&self, s: usize, e: usize, x: &[f64]) -> f64 {
        unsafe { self.dot_range_of(&self.val, s, e, x) }
    }

    /// [`Csr::dot_range`] with the values `val` (one per entry).
    #[inline(always)]
    unsafe fn dot_range_of<T: Coef>(&self, val: &[T], s: usize, e: usize, x: &[f64]) -> f64 {
        let mut acc = 0.0;
        for k in s..e {
            // SAFETY: k < nnz (rows lie within col/val) and col[k] < n <= x.len()
            unsafe {
                let c = *self.col.get_unchecked(k) as usize;
                acc += (*val.get_unchecked(k)).f() * *x.get_unchecked(c);
            }
        }
        acc
    }

    /// Calls `f(i, (A x)_i)` for the rows `rows` in order.
    #[inline(always)]
    fn for_rows(&self, rows: std::ops::Range<usize>, x: &[f64], mut f: impl FnMut(usize, f64)) {
        assert!(rows.start <= rows.end && rows.end <= self.n && x.len() >= self.n);
        let rp = &self.row_ptr[..];
        let mut s = rp[rows.start] as usize;
        for i in rows {
            // SAFETY: i + 1 <= n indexes row_ptr (n + 1 entries); s..e is row i
            let e = unsafe { *rp.get_unchecked(i + 1) } as usize;
            let acc = unsafe { self.dot_range(s, e, x) };
            f(i, acc);
            s = e;
        }
    }

    /// Calls `f(i, r_i)` for every row with the residual `r_i = −Σ_{j > i} a_ij x_j` of a
    /// serial [`Sweep::ForwardFromZero`] sweep (see [`Csr::fwd_residual_row`]).
    #[inline(always)]
    fn for_fwd_residuals<T: Coef>(&self, val: &[T], x: &[f64], mut f: impl FnMut(usize, f64)) {
        assert!(x.len() >= self.n && self.diag_pos.len() == self.n && val.len() == self.val.len());
        let rp = &self.row_ptr[..];
        for i in 0..self.n {
            // SAFETY: i < n indexes diag_pos, i + 1 row_ptr; d + 1..e lies in row i
            let (d, e) = unsafe {
                (
                    *self.diag_pos.get_unchecked(i) as usize,
                    *rp.get_unchecked(i + 1) as usize,
                )
            };
            f(i, -unsafe { self.dot_range_of(val, d + 1, e, x) });
        }
    }

    /// The reciprocal of each diagonal entry.
    pub fn inv_diag(&self, out: &mut Vec<f64>) {
        out.clear();
        out.extend(self.diag_pos.iter().map(|&k| 1.0 / self.val[k as usize]));
    }

    /// y = A x
    pub fn mul(&self, x: &[f64], y: &mut [f64]) {
        if self.parallel() {
            team::for_blocks(&mut y[..self.n], |rows, yc| {
                let r0 = rows.start;
                self.for_rows(rows, x, |i, v| yc[i - r0] = v);
            });
        } else {
            let y = &mut y[..self.n];
            self.for_rows(0..self.n, x, |i, v| y[i] = v);
        }
    }

    /// y = A x, returns x·y.
    pub fn mul_dot(&self, x: &[f64], y: &mut [f64]) -> f64 {
        self.mul_dots(x, y, []).0
    }

    /// [`Csr::mul_dot`] and, in the same pass, the dot product `u·v` of each pair `(u, v)`
    /// of `pairs` (summed in the order [`Csr::mul_dot`] sums, so each is bitwise the
    /// separate dot product over the same pieces).
    pub fn mul_dots<const K: usize>(
        &self,
        x: &[f64],
        y: &mut [f64],
        pairs: [(&[f64], &[f64]); K],
    ) -> (f64, [f64; K]) {
        let n = self.n;
        assert!(pairs.iter().all(|(u, v)| u.len() >= n && v.len() >= n));
        let rows_sums = |rows: std::ops::Range<usize>, yc: &mut [f64]| {
            let r0 = rows.start;
            let xc = &x[rows.clone()];
            let mut s = 0.0;
            let mut d = [0.0; K];
            self.for_rows(rows, x, |i, v| {
                yc[i - r0] = v;
                s += xc[i - r0] * v;
                for (dk, (u, w)) in d.iter_mut().zip(&pairs) {
                    *dk += u[i] * w[i];
                }
            });
            (s, d)
        };
        let add = |a: (f64, [f64; K]), b: (f64, [f64; K])| {
            (a.0 + b.0, std::array::from_fn(|k| a.1[k] + b.1[k]))
        };
        blocks_if(self.parallel(), &mut y[..n], rows_sums, add)
    }

    /// Rows per block of [`Csr::gs_sweep`] (all rows when it runs serially).
    fn gs_block_len(&self) -> usize {
        if self.parallel() {
            self.n.div_ceil(team::size())
        } else {
            self.n.max(1)
        }
    }

    /// One Gauss–Seidel sweep on A x = b (`inv`: [`Csr::inv_diag`]). On several threads the
    /// rows are split into one contiguous block per thread, each swept by Gauss–Seidel with
    /// the other blocks' values from before the sweep (hybrid Gauss–Seidel / block Jacobi):
    /// the forward and backward sweeps stay each other's transpose, so a V-cycle with them
    /// remains a symmetric preconditioner. `halo` is scratch space for those values.
    pub fn gs_sweep(
        &self,
        inv: &[f64],
        x: &mut [f64],
        b: &[f64],
        sweep: Sweep,
        halo: &mut Vec<f64>,
    ) {
        self.gs_sweep_of(&self.val, inv, x, b, sweep, halo);
    }

    /// [`Csr::gs_sweep`] with the values `val` (one per entry).
    fn gs_sweep_of<T: Coef>(
        &self,
        val: &[T],
        inv: &[f64],
        x: &mut [f64],
        b: &[f64],
        sweep: Sweep,
        halo: &mut Vec<f64>,
    ) {
        let n = self.n;
        if !self.parallel() {
            self.gs_block(val, inv, x, halo, b, 0, n, sweep);
            return;
        }
        let len = self.gs_block_len();
        if sweep != Sweep::ForwardFromZero {
            // the values the blocks read from each other: the rows within the bandwidth of
            // each block boundary
            halo.resize(n, 0.0);
            let bw = self.bandwidth;
            let mut s = len;
            while s < n {
                let r = s.saturating_sub(bw)..(s + bw).min(n);
                halo[r.clone()].copy_from_slice(&x[r]);
                s += len;
            }
        }
        let old = &halo[..];
        // the team's thread blocks are those of gs_block_len
        team::for_thread_blocks(&mut x[..n], |rows, xc| {
            self.gs_block(val, inv, xc, old, b, rows.start, rows.end, sweep);
        });
    }

    /// Gauss–Seidel over rows `start..end`; `xb` holds x of those rows (index from
    /// `start`), `old` the values of all other rows (unused when the block is all rows).
    #[allow(clippy::too_many_arguments)]
    fn gs_block<T: Coef>(
        &self,
        val: &[T],
        inv: &[f64],
        xb: &mut [f64],
        old: &[f64],
        b: &[f64],
        start: usize,
        end: usize,
        sweep: Sweep,
    ) {
        if start == 0 && end == self.n {
            self.gs_kernel::<T, true>(val, inv, xb, old, b, start, end, sweep);
        } else {
            self.gs_kernel::<T, false>(val, inv, xb, old, b, start, end, sweep);
        }
    }

    /// The sweep of [`Csr::gs_block`]. The term of the row swept just before (i − 1
    /// forward, i + 1 backward) is taken out of the row sum and applied last,
    /// `x_i = (x_i + (b_i − Σ' a_ij x_j)/a_ii) − (a_i,i∓1/a_ii) x_i∓1`: the loop-carried
    /// dependency is then one multiply-subtract instead of the whole row sum.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn gs_kernel<T: Coef, const SERIAL: bool>(
        &self,
        val: &[T],
        inv: &[f64],
        xb: &mut [f64],
        old: &[f64],
        b: &[f64],
        start: usize,
        end: usize,
        sweep: Sweep,
    ) {
        let zero = sweep == Sweep::ForwardFromZero;
        assert!(end <= self.n && start <= end && xb.len() == end - start);
        assert!(inv.len() >= self.n && b.len() >= self.n);
        assert!(SERIAL || zero || old.len() >= self.n);
        assert!(val.len() == self.val.len());
        let (col, rp, dp) = (&self.col[..], &self.row_ptr[..], &self.diag_pos[..]);
        // SAFETY (all unchecked reads below): i in start..end < n indexes rp (n + 1
        // entries), dp, inv and b; k within row i's range indexes col and val; a column c
        // is < n, so c - start indexes xb when c lies in start..end (always when SERIAL,
        // the block being all rows, and for the rows of `inner`, whose columns are within
        // the bandwidth) and c indexes old otherwise; the diagonal position d of row i
        // satisfies s <= d < e.
        let x_at = |c: usize, xb: &[f64]| -> f64 {
            unsafe {
                if SERIAL || (start..end).contains(&c) {
                    *xb.get_unchecked(c - start)
                } else {
                    *old.get_unchecked(c)
                }
            }
        };
        // acc + Σ a_ik x_k over entries k0..k1 of a row, in order: unchecked for a row all of
        // whose columns are in the block
        let sum = |mut acc: f64, k0: usize, k1: usize, xb: &[f64], inside: bool| -> f64 {
            if inside {
                for k in k0..k1 {
                    unsafe {
                        let c = *col.get_unchecked(k) as usize;
                        acc += (*val.get_unchecked(k)).f() * *xb.get_unchecked(c - start);
                    }
                }
            } else {
                for k in k0..k1 {
                    acc += unsafe { *val.get_unchecked(k) }.f()
                        * x_at(unsafe { *col.get_unchecked(k) } as usize, xb);
                }
            }
            acc
        };
        // the rows whose columns all lie in start..end
        let bw = self.bandwidth;
        let inner = if SERIAL {
            start..end
        } else {
            (start + bw)..end.saturating_sub(bw)
        };
        match sweep {
            Sweep::Forward | Sweep::ForwardFromZero => {
                let mut prev = 0.0;
                for i in start..end {
                    let (s, d, e, w, bi) = unsafe {
                        (
                            *rp.get_unchecked(i) as usize,
                            *dp.get_unchecked(i) as usize,
                            *rp.get_unchecked(i + 1) as usize,
                            *inv.get_unchecked(i),
                            *b.get_unchecked(i),
                        )
                    };
                    let chained = i > start
                        && d > s
                        && unsafe { *col.get_unchecked(d - 1) } as usize + 1 == i;
                    let lower_end = if chained { d - 1 } else { d };
                    let inside = inner.contains(&i);
                    let mut acc = 0.0;
                    if zero {
                        // from x = 0: only the rows of this block swept before are non-zero
                        if inside {
                            acc = sum(0.0, s, lower_end, xb, true);
                        } else {
                            for k in s..lower_end {
                                unsafe {
                                    let c = *col.get_unchecked(k) as usize;
                                    if c >= start {
                                        acc += (*val.get_unchecked(k)).f()
                                            * *xb.get_unchecked(c - start);
                                    }
                                }
                            }
                        }
                    } else {
                        acc = sum(0.0, s, lower_end, xb, inside);
                        acc = sum(acc, d, e, xb, inside);
                    }
                    let base = if zero {
                        0.0
                    } else {
                        unsafe { *xb.get_unchecked(i - start) }
                    };
                    let mut xi = base + (bi - acc) * w;
                    if chained {
                        xi -= unsafe { *val.get_unchecked(d - 1) }.f() * w * prev;
                    }
                    unsafe { *xb.get_unchecked_mut(i - start) = xi };
                    prev = xi;
                }
            }
            Sweep::Backward => {
                let mut prev = 0.0;
                for i in (start..end).rev() {
                    let (s, d, e, w, bi) = unsafe {
                        (
                            *rp.get_unchecked(i) as usize,
                            *dp.get_unchecked(i) as usize,
                            *rp.get_unchecked(i + 1) as usize,
                            *inv.get_unchecked(i),
                            *b.get_unchecked(i),
                        )
                    };
                    let chained = i + 1 < end
                        && d + 1 < e
                        && unsafe { *col.get_unchecked(d + 1) } as usize == i + 1;
                    let upper_start = if chained { d + 2 } else { d + 1 };
                    let inside = inner.contains(&i);
                    let acc = sum(0.0, s, d + 1, xb, inside);
                    let acc = sum(acc, upper_start, e, xb, inside);
                    let mut xi = unsafe { *xb.get_unchecked(i - start) } + (bi - acc) * w;
                    if chained {
                        xi -= unsafe { *val.get_unchecked(d + 1) }.f() * w * prev;
                    }
                    unsafe { *xb.get_unchecked_mut(i - start) = xi };
                    prev = xi;
                }
            }
        }
    }

    /// The residual `b − A x` of rows `start..end` right after a [`Sweep::ForwardFromZero`]
    /// sweep whose blocks were `len` rows long: the sweep solved each row with the columns
    /// of its own block up to the diagonal, so only the columns above the diagonal and
    /// those before the row's block remain, `r_i = −Σ_{j > i or j < block start} a_ij x_j`
    /// (equal to the full residual up to round-off).
    #[inline(always)]
    /// `start` is the first row of row i's block.
    fn fwd_residual_row<T: Coef>(&self, val: &[T], i: usize, start: usize, x: &[f64]) -> f64 {
        assert!(i < self.n && x.len() >= self.n && val.len() == self.val.len());
        let (s, e) = self.range(i);
        let d = self.diag_pos[i] as usize;
        // SAFETY: i < n, so its range and diagonal position index col/val; columns < n <= x.len()
        unsafe {
            let mut acc = self.dot_range_of(val, d + 1, e, x);
            let mut k = s;
            while k < d && (*self.col.get_unchecked(k) as usize) < start {
                acc += (*val.get_unchecked(k)).f()
                    * *x.get_unchecked(*self.col.get_unchecked(k) as usize);
                k += 1;
            }
            -acc
        }
    }

    /// r = b - A x, returns ‖r‖₂.
    pub fn residual(&self, x: &[f64], b: &[f64], r: &mut [f64]) -> f64 {
        if self.parallel() {
            let s2: f64 = team::blocks_reduce(
                &mut r[..self.n],
                |rows, rc| {
                    let r0 = rows.start;
                    let bc = &b[rows.clone()];
                    let mut s2 = 0.0;
                    self.for_rows(rows, x, |i, v| {
                        let s = bc[i - r0] - v;
                        rc[i - r0] = s;
                        s2 += s * s;
                    });
                    s2
                },
                |a, b| a + b,
            );
            return s2.sqrt();
        }
        let (r, b) = (&mut r[..self.n], &b[..self.n]);
        let mut s2 = 0.0;
        self.for_rows(0..self.n, x, |i, v| {
            let s = b[i] - v;
            r[i] = s;
            s2 += s * s;
        });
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
    /// The coefficient of each entry: `2 f` upper of face f, `2 f + 1` lower of face f,
    /// `u32::MAX` the diagonal (filled per row in parallel by [`MeshPattern::fill`]).
    source: Vec<u32>,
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
        let mut row_ptr = vec![0u32; n + 1];
        let mut col = Vec::with_capacity(n + 2 * ni);
        let mut upper_pos = vec![0; ni];
        let mut lower_pos = vec![0; ni];
        for i in 0..n {
            let mut list = nbrs[i].clone();
            list.push((i, usize::MAX, false));
            list.sort_by_key(|e| e.0);
            for (c, f, up) in list {
                let k = col.len();
                col.push(c as u32);
                if c != i {
                    if up {
                        upper_pos[f] = k;
                    } else {
                        lower_pos[f] = k;
                    }
                }
            }
            row_ptr[i + 1] = col.len() as u32;
        }
        let nnz = col.len();
        assert!(
            2 * ni < u32::MAX as usize,
            "{ni} internal faces: at most 2^31 - 1"
        );
        let mut source = vec![u32::MAX; nnz];
        for f in 0..ni {
            source[upper_pos[f]] = 2 * f as u32;
            source[lower_pos[f]] = 2 * f as u32 + 1;
        }
        MeshPattern {
            csr: Csr::from_rows(n, row_ptr, col, vec![0.0; nnz]),
            upper_pos,
            lower_pos,
            source,
        }
    }

    /// Fills the values from face-addressed coefficients (`upper[f]` in the owner's row,
    /// `lower[f]` in the neighbour's row).
    pub fn fill(&mut self, diag: &[f64], upper: &[f64], lower: &[f64]) {
        let csr = &mut self.csr;
        assert!(diag.len() == csr.n && upper.len() == self.upper_pos.len());
        assert!(lower.len() == upper.len());
        let (rp, src) = (&csr.row_ptr, &self.source);
        let fill_rows = |r0: usize, vals: &mut [f64]| {
            let k0 = rp[r0] as usize;
            let mut i = r0;
            for (j, v) in vals.iter_mut().enumerate() {
                let k = k0 + j;
                while rp[i + 1] as usize <= k {
                    i += 1;
                }
                let s = src[k];
                *v = if s == u32::MAX {
                    diag[i]
                } else if s & 1 == 0 {
                    upper[(s >> 1) as usize]
                } else {
                    lower[(s >> 1) as usize]
                };
            }
        };
        if parallel(csr.n) {
            // one block of whole rows per thread
            let n = csr.n;
            let vals = team::SharedMut::new(&mut csr.val);
            let size = team::size();
            team::run(&|t| {
                let rows = team::block(n, size, t);
                // SAFETY: the rows' entries rp[start]..rp[end] of the threads are disjoint
                let v = unsafe { vals.range(rp[rows.start] as usize..rp[rows.end] as usize) };
                fill_rows(rows.start, v);
            });
        } else {
            for (i, &d) in diag.iter().enumerate() {
                csr.val[csr.diag_pos[i] as usize] = d;
            }
            for f in 0..upper.len() {
                csr.val[self.upper_pos[f]] = upper[f];
                csr.val[self.lower_pos[f]] = lower[f];
            }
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
        converged: res <= target,
    }
}

/// Transfer from one level to the next coarser one.
struct Transfer {
    /// Coarse aggregate of each fine row.
    agg: Vec<u32>,
    /// The fine rows of each aggregate: `members[member_ptr[c]..member_ptr[c + 1]]`.
    member_ptr: Vec<u32>,
    members: Vec<u32>,
    /// Coarse entry receiving each fine entry.
    map: Vec<u32>,
    /// The fine entries adding to each coarse entry ([`reverse_map`]), for the parallel
    /// restriction.
    rmap_ptr: Vec<u32>,
    rmap: Vec<u32>,
    /// The fine level's values rounded to single precision, and the reciprocals of their
    /// diagonal: the smoother and the residual it restricts work with these
    /// ([`smoother_values`]).
    val32: Vec<f32>,
    inv: Vec<f64>,
}

/// The values of `fine` in single precision (`val32`) and the reciprocals of their diagonal
/// (`inv`), for the smoothing of a multigrid level. The cycle is then exactly that of the
/// rounded matrix (in double-precision arithmetic): symmetric, since a_ij and a_ji round
/// alike, and a preconditioner as good (bench tank: the same iteration counts), while the
/// smoother, the level's most frequent pass, reads 12 bytes per entry instead of 16: less
/// traffic to the cache that the two cores (and the host's other guests) share, which is
/// what holds the sweeps back on 2 threads. A few per cent per cell-step, at the edge of
/// the host's noise (alternating rounds on 2 threads: 0.682 -> 0.656 µs, 16 rounds).
/// The coarse operators are restricted from the double-precision values.
fn smoother_values(fine: &Csr, val32: &mut Vec<f32>, inv: &mut Vec<f64>) {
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

/// Work vectors of the V-cycle on one level (on the coarsest, the direct solve's).
#[derive(Default)]
struct VWork {
    bc: Vec<f64>,
    xc: Vec<f64>,
    halo: Vec<f64>,
    /// Scratch space of the coarsest level's triangular solves.
    solve: Option<MemBuffer>,
}

/// The coarsest level's direct solver: faer's sparse Cholesky factorization with a
/// fill-reducing (AMD) ordering, analysed once for the level's pattern and refactorized
/// whenever the values change. On the benchmark tank the coarsest level (1 611 rows, 9 999
/// entries) has a factor of 16 568 entries, so a solve is ~70 000 flops, reached twice per
/// cycle. Before, with a dense LU below 200 rows, that level was smoothed 8 times per cycle
/// and two more levels (420 and 119 rows, the LU) visited 16 times each, all on one thread
/// while the others waited: 0.924 -> 0.857 µs per cell-step on 2 threads, the same
/// iteration counts.
struct CoarseSolver {
    /// The level's pattern in faer's column-compressed form (the matrix is symmetric, so
    /// its rows serve as columns).
    pattern: SymbolicSparseColMat<usize>,
    symbolic: SymbolicCholesky<usize>,
    factor: Vec<f64>,
    factor_work: MemBuffer,
    /// The last factorization succeeded (the level was positive definite).
    factored: bool,
}

impl CoarseSolver {
    fn new(c: &Csr) -> Result<CoarseSolver, String> {
        let col_ptr = c.row_ptr.iter().map(|&v| v as usize).collect();
        let row_idx = c.col.iter().map(|&v| v as usize).collect();
        let pattern = SymbolicSparseColMat::new_checked(c.n, c.n, col_ptr, None, row_idx);
        let symbolic = factorize_symbolic_cholesky(
            pattern.as_ref(),
            Side::Lower,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams::default(),
        )
        .map_err(|e| format!("{e:?}"))?;
        let factor_work = MemBuffer::try_new(
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
        )
        .map_err(|e| format!("{e:?}"))?;
        Ok(CoarseSolver {
            factor: vec![0.0; symbolic.len_val()],
            pattern,
            symbolic,
            factor_work,
            factored: false,
        })
    }

    fn factorize(&mut self, c: &Csr) {
        let mat = SparseColMatRef::new(self.pattern.as_ref(), &c.val);
        self.factored = self
            .symbolic
            .factorize_numeric_llt::<f64>(
                &mut self.factor,
                mat,
                Side::Lower,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut self.factor_work),
                Default::default(),
            )
            .is_ok();
    }

    /// x = A⁻¹ x, with scratch space `work` (allocated on first use).
    fn solve(&self, x: &mut [f64], work: &mut Option<MemBuffer>) {
        let work = work.get_or_insert_with(|| {
            MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(1, Par::Seq))
        });
        let n = x.len();
        LltRef::new(&self.symbolic, &self.factor).solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(x, n, 1),
            Par::Seq,
            MemStack::new(work),
        );
    }
}

/// Work vectors of the K-cycle on one level.
#[derive(Default)]
struct KWork {
    x1: Vec<f64>,
    v1: Vec<f64>,
    r2: Vec<f64>,
    x2: Vec<f64>,
    v2: Vec<f64>,
}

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
    vwork: Vec<VWork>,
    kwork: Vec<KWork>,
    /// Work vectors of [`pcg_amg`]: r, z, p, q.
    pcg: [Vec<f64>; 4],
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
fn galerkin_pattern(a: &Csr, agg: &[usize], nc: usize) -> (Csr, Vec<u32>) {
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

fn restrict_values(fine: &Csr, map: &[u32], coarse: &mut Csr) {
    coarse.val.iter_mut().for_each(|v| *v = 0.0);
    for (&v, &m) in fine.val.iter().zip(map) {
        coarse.val[m as usize] += v;
    }
}

/// The fine entries of each coarse entry in increasing order (`rmap[rmap_ptr[c]..
/// rmap_ptr[c + 1]]`), for [`restrict_gather`].
fn reverse_map(map: &[u32], coarse_nnz: usize) -> (Vec<u32>, Vec<u32>) {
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
fn restrict_gather(fine: &Csr, rptr: &[u32], rmap: &[u32], coarse: &mut Csr) {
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

/// The hierarchy is coarsened until a level has at most this many rows; that level is
/// solved directly ([`CoarseSolver`]). The same as [`COARSE_PAR_MIN`], so that a hierarchy
/// whose fine level runs on the team has no level on which the team waits for one thread
/// but the direct solve.
const DIRECT_MAX: usize = COARSE_PAR_MIN;

impl Amg {
    pub fn new(a: &Csr) -> Amg {
        let mut transfers = Vec::new();
        let mut ops: Vec<Csr> = Vec::new();
        while transfers.len() < 30 {
            let cur = ops.last().unwrap_or(a);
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
            vwork: (0..=nl).map(|_| VWork::default()).collect(),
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

    fn coarse_solve(&self, b: &[f64], x: &mut [f64], w: &mut VWork) {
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
    fn op<'a>(&'a self, a: &'a Csr, lev: usize) -> &'a Csr {
        if lev == 0 { a } else { &self.ops[lev - 1] }
    }

    /// z = M⁻¹ r for the fine matrix `a` the hierarchy was built or updated from: one cycle
    /// from a zero initial guess.
    pub fn apply(&mut self, a: &Csr, r: &[f64], z: &mut [f64]) {
        let mut vw = std::mem::take(&mut self.vwork);
        let mut kw = std::mem::take(&mut self.kwork);
        self.vcycle(a, 0, r, z, &mut vw, &mut kw[1..]);
        self.vwork = vw;
        self.kwork = kw;
    }

    /// One cycle on level `lev`; `vw` holds the V-cycle work of levels lev.., `kw` the
    /// K-cycle work of levels lev + 1...
    fn vcycle(
        &self,
        a: &Csr,
        lev: usize,
        b: &[f64],
        x: &mut [f64],
        vw: &mut [VWork],
        kw: &mut [KWork],
    ) {
        if lev == self.transfers.len() {
            self.coarse_solve(b, x, &mut vw[0]);
            return;
        }
        let (w, vrest) = vw.split_first_mut().expect("work of each level");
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
        // bought less than they cost (bench tank, 102 600 cells: 9.1 -> 9.8 pressure
        // iterations a step but 0.776 -> 0.737 us per cell-step on 2 threads, 1.110 -> 1.007
        // on 1; fewer iterations lost on the larger meshes)
        if lev + 2 < self.transfers.len() {
            // K-cycle (Notay): two coarse cycles combined by two steps of flexible CG on
            // the coarse level; unsmoothed aggregation needs it to keep the iteration count
            // independent of the number of levels
            self.kcycle(a, lev + 1, &w.bc, &mut w.xc, vrest, kw);
        } else {
            self.vcycle(a, lev + 1, &w.bc, &mut w.xc, vrest, kw);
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
    /// two steps of flexible conjugate gradients (Notay's K-cycle). `vw` holds the V-cycle
    /// work of levels lev.., `kw` the K-cycle work of levels lev...
    fn kcycle(
        &self,
        a: &Csr,
        lev: usize,
        b: &[f64],
        x: &mut [f64],
        vw: &mut [VWork],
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
        self.vcycle(a, lev, b, &mut k.x1, vw, krest);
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
        self.vcycle(a, lev, &k.r2, &mut k.x2, vw, krest);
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

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(a, b)| a * b).sum()
}

/// `f(0..n, out)` on this thread, or with `par` [`team::blocks_reduce`] of it over the
/// team's pieces (the same on one thread).
fn blocks_if<T: Send, R: Send>(
    par: bool,
    out: &mut [T],
    f: impl Fn(std::ops::Range<usize>, &mut [T]) -> R + Sync,
    reduce: impl Fn(R, R) -> R,
) -> R {
    if par {
        team::blocks_reduce(out, f, reduce)
    } else {
        f(0..out.len(), out)
    }
}

fn pdot(a: &[f64], b: &[f64]) -> f64 {
    team::map_reduce(a.len(), |r| dot(&a[r.clone()], &b[r]), |x, y| x + y)
}

/// (r·z, q·z) in one pass.
fn dot2(r: &[f64], q: &[f64], z: &[f64], par: bool) -> (f64, f64) {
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
        converged: res <= target,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::blockmesh;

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
        // 4 096 and 65 536 cells: 2 and 4 levels
        for n in [64, 256] {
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
    fn a_matrix_of_coarsest_size_is_solved_directly() {
        let (pat, b) = poisson(32);
        assert!(pat.csr.n <= DIRECT_MAX);
        let mut amg = Amg::new(&pat.csr);
        assert_eq!(amg.n_levels(), 1);
        let mut x = vec![0.0; b.len()];
        let s = pcg_amg(&pat.csr, &mut amg, &mut x, &b, 1e-12, 0.0, 200);
        assert!(s.converged && s.iterations == 1, "{s:?}");
    }

    #[test]
    fn gauss_seidel_solves_diagonally_dominant() {
        let (mut pat, b) = poisson(16);
        for i in 0..pat.csr.n {
            let k = pat.csr.diag_pos[i] as usize;
            pat.csr.val[k] *= 2.0;
        }
        let mut x = vec![0.0; b.len()];
        let s = gauss_seidel(&pat.csr, &mut x, &b, 1e-10, 0.0, 500);
        assert!(s.converged, "{s:?}");
    }
}
