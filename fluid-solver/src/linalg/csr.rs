//! Compressed-row matrices and their kernels: products, Gauss–Seidel sweeps, residuals.

use crate::parallel::blocks_if;
use crate::parallel::{PAR_MIN, team};

/// A square sparse matrix in compressed-row form, columns sorted within each row.
#[derive(Debug, Clone)]
pub struct Csr {
    /// Number of rows (and columns).
    pub n: usize,
    /// u32 offsets and columns: less memory traffic in the bandwidth-bound kernels. The
    /// structure is private: the kernels read x and b unchecked at the columns and rows that
    /// [`Csr::from_rows`] validated.
    pub(super) row_ptr: Vec<u32>,
    pub(super) col: Vec<u32>,
    /// Entry values, row by row in the order of `col`.
    pub val: Vec<f64>,
    /// Position of the diagonal entry of each row in `col`/`val`.
    pub diag_pos: Vec<u32>,
    /// Largest |column − row|: the rows a block of rows reads from the blocks beside it.
    pub(super) bandwidth: usize,
    /// Rows from which the kernels run on the team ([`PAR_MIN`]; lower on the coarse
    /// levels of a hierarchy whose fine level is parallel, [`COARSE_PAR_MIN`]).
    pub(super) par_min: usize,
}

/// The same for the coarse levels of a multigrid hierarchy whose fine level runs in
/// parallel: they are visited many times per cycle and would otherwise hold the team up
/// (a team loop costs ~0.5 µs, a Gauss–Seidel sweep over 2 048 rows ~10 µs).
pub(super) const COARSE_PAR_MIN: usize = 2_048;

/// A value type of the Gauss–Seidel kernels: f64, or f32 on the smoothed multigrid levels
/// ([`smoother_values`]).
pub(super) trait Coef: Copy + Send + Sync {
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
    /// Rows in increasing order.
    Forward,
    /// Forward from x = 0 (x need not be zeroed: only the rows above are read).
    ForwardFromZero,
    /// Rows in decreasing order.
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
    pub(super) fn parallel(&self) -> bool {
        self.n >= self.par_min && team::size() > 1
    }

    #[inline(always)]
    pub(super) fn range(&self, i: usize) -> (usize, usize) {
        (self.row_ptr[i] as usize, self.row_ptr[i + 1] as usize)
    }

    /// Start of each row's entries in [`Csr::col`] and the values (n + 1 offsets).
    pub fn row_ptr(&self) -> &[u32] {
        &self.row_ptr
    }

    /// Column index of each entry, row by row.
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
    pub(super) fn for_rows(
        &self,
        rows: std::ops::Range<usize>,
        x: &[f64],
        mut f: impl FnMut(usize, f64),
    ) {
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
    pub(super) fn for_fwd_residuals<T: Coef>(
        &self,
        val: &[T],
        x: &[f64],
        mut f: impl FnMut(usize, f64),
    ) {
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
    pub(super) fn gs_block_len(&self) -> usize {
        if self.parallel() {
            self.n.div_ceil(team::size())
        } else {
            self.n.max(1)
        }
    }

    /// One Gauss–Seidel sweep on A x = b (`inv`: [`Csr::inv_diag`]). On several threads the
    /// rows are split into one contiguous block per thread, each swept by Gauss–Seidel with
    /// the other blocks' values from before the sweep (hybrid Gauss–Seidel / block Jacobi):
    /// the forward and backward sweeps stay each other's transpose, so the smoothing of a
    /// multigrid cycle (forward before its coarse correction, backward after it) stays
    /// symmetric. `halo` is scratch space for those values.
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
    pub(super) fn gs_sweep_of<T: Coef>(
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
    pub(super) fn gs_block<T: Coef>(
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
    pub(super) fn gs_kernel<T: Coef, const SERIAL: bool>(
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
    pub(super) fn fwd_residual_row<T: Coef>(
        &self,
        val: &[T],
        i: usize,
        start: usize,
        x: &[f64],
    ) -> f64 {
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
