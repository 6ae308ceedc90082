//! Blocked envelope Cholesky for matrices whose entries lie near the diagonal (the ice sheet
//! numbered across its thickness first).
//!
//! Row i of the lower triangle has its first entry in column f_i; elimination fills row i
//! only inside columns f_i..i, so the factor L lives in the same envelope. Column j of L
//! reaches down to row e_j − 1 with e_j = max{i : f_i ≤ j} + 1 (non-decreasing in j).
//! Consecutive columns with (nearly) the same e_j form a strip: a dense column-major block
//! of rows first..e (diagonal block on top, the panel below), padded with zero rows so that
//! every kernel works on whole tiles of 8 rows.
//!
//! Factorization, strip by strip: the strip is factorized left-looking in groups of 4
//! columns (a register-tiled 8 x 4 update, then the 4 columns one by one), then its panel
//! P (rows j1..e) is pushed into the later strips it overlaps, C −= P Pᵀ. For the 100 x 4
//! Q9 ice mesh a strip is one column of elements (36 DOFs) over 54 rows: the factorization is
//! block tridiagonal, about 2.6 M multiply-adds, with no index lookups in the inner loops.
//!
//! Entries above the diagonal inside a strip's top block are work space: kernels that run
//! over whole tiles write values there that nothing reads. The diagonal of the factor holds
//! 1/L_kk (the solve multiplies). The forward substitution can run strip by strip inside
//! the factorization ([`Envelope::factorize_forward`]), while each strip is in cache.

/// Strip of consecutive columns `first..first + cols` over rows `first..first + rows`.
#[derive(Debug, Clone, Copy)]
struct Strip {
    first: usize,
    cols: usize,
    rows: usize,
    /// Leading dimension: `rows` plus 7 zero rows of padding.
    ld: usize,
    /// Offset of the strip in the value array.
    off: usize,
    /// Later strips that this strip's panel updates: `self + 1 ..= last_target`.
    last_target: usize,
}

/// Largest strip width (columns).
const MAX_COLS: usize = 64;
/// A column joins the strip while its extent e_j exceeds the strip's first one by at most
/// this many rows (zeros computed, in exchange for wider kernels).
const SLACK: usize = 8;

/// Symbolic structure and numeric storage of the factor.
#[derive(Debug, Clone)]
pub struct Envelope {
    n: usize,
    strips: Vec<Strip>,
    val: Vec<f64>,
}

impl Envelope {
    /// The envelope of the lower triangle of a CSC pattern (rows sorted per column).
    pub fn new(n: usize, col_ptr: &[usize], row_idx: &[usize]) -> Self {
        let mut first: Vec<usize> = (0..n).collect();
        for c in 0..n {
            for &r in &row_idx[col_ptr[c]..col_ptr[c + 1]] {
                if r > c {
                    first[r] = first[r].min(c);
                }
            }
        }
        let mut end: Vec<usize> = (0..n).map(|j| j + 1).collect();
        for (i, &f) in first.iter().enumerate() {
            end[f] = end[f].max(i + 1);
        }
        for j in 1..n {
            end[j] = end[j].max(end[j - 1]);
        }
        let mut strips = Vec::new();
        let mut off = 0;
        let mut j0 = 0;
        while j0 < n {
            let mut j1 = j0 + 1;
            while j1 < n && j1 - j0 < MAX_COLS && end[j1] <= end[j0] + SLACK {
                j1 += 1;
            }
            let rows = end[j1 - 1] - j0;
            let ld = rows + 7;
            strips.push(Strip {
                first: j0,
                cols: j1 - j0,
                rows,
                ld,
                off,
                last_target: 0,
            });
            off += ld * (j1 - j0);
            j0 = j1;
        }
        for b in 0..strips.len() {
            let e = strips[b].first + strips[b].rows;
            let mut t = b;
            while t + 1 < strips.len() && strips[t + 1].first < e {
                t += 1;
            }
            strips[b].last_target = t;
        }
        Envelope {
            n,
            strips,
            val: vec![0.0; off],
        }
    }

    /// Index in the value array of entry (row, col), row ≥ col, if inside the envelope.
    pub fn index(&self, row: usize, col: usize) -> Option<usize> {
        if row < col || row >= self.n {
            return None;
        }
        let b = self.strips.partition_point(|s| s.first + s.cols <= col);
        let s = self.strips.get(b)?;
        (row < s.first + s.rows).then(|| s.off + (col - s.first) * s.ld + (row - s.first))
    }

    /// Zeroes the entries on and below the diagonal, and the work space above the diagonal
    /// that the kernels write (from the diagonal's tile of 8 rows on), so that it cannot
    /// drift over many factorizations. (Work space only ever feeds work space, never an
    /// entry of L; the padding rows stay zero, being only ever updated by zeros.)
    pub fn clear(&mut self) {
        for s in &self.strips {
            for c in 0..s.cols {
                let o = s.off + c * s.ld;
                self.val[o + (c & !7)..o + s.rows].fill(0.0);
            }
        }
    }

    /// Sum of the strips' dense sizes (values stored).
    pub fn len(&self) -> usize {
        self.val.len()
    }

    /// Whether no values are stored (a matrix of order 0).
    pub fn is_empty(&self) -> bool {
        self.val.is_empty()
    }

    /// The value array (lower-triangle entries at [`Envelope::index`]), for assembly.
    pub fn values_mut(&mut self) -> &mut [f64] {
        &mut self.val
    }

    /// Factorizes A = L Lᵀ in place, the lower triangle of A being in the value array.
    /// Returns false on a pivot that is not positive (or not a number): A is not positive
    /// definite and the values are garbage.
    pub fn factorize(&mut self) -> bool {
        self.factorize_dispatch(None)
    }

    /// [`Envelope::factorize`] and, strip by strip while each is in cache, the forward
    /// substitution L y = b in place; finish with [`Envelope::solve_backward`]. On false,
    /// `b` is garbage too.
    pub fn factorize_forward(&mut self, b: &mut [f64]) -> bool {
        self.factorize_dispatch(Some(b))
    }

    fn factorize_dispatch(&mut self, rhs: Option<&mut [f64]>) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU supports the features the function is compiled for.
                return unsafe { self.factorize_avx512(rhs) };
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: as above.
                return unsafe { self.factorize_avx2(rhs) };
            }
        }
        self.factorize_with::<Plain>(rhs)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx2,fma")]
    unsafe fn factorize_avx512(&mut self, rhs: Option<&mut [f64]>) -> bool {
        self.factorize_with::<Fused>(rhs)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn factorize_avx2(&mut self, rhs: Option<&mut [f64]>) -> bool {
        self.factorize_with::<Fused>(rhs)
    }

    #[inline(always)]
    fn factorize_with<M: MulAdd>(&mut self, mut rhs: Option<&mut [f64]>) -> bool {
        for b in 0..self.strips.len() {
            let s = self.strips[b];
            let (head, tail) = self.val.split_at_mut(s.off + s.cols * s.ld);
            let strip = &mut head[s.off..];
            if !factor_strip::<M>(strip, s.ld, s.rows, s.cols) {
                return false;
            }
            let e = s.first + s.rows;
            let base = s.off + s.cols * s.ld;
            for t in b + 1..=s.last_target {
                let ts = self.strips[t];
                let dst = &mut tail[ts.off - base..ts.off - base + ts.cols * ts.ld];
                let ncols = ts.cols.min(e - ts.first);
                let nrows = e - ts.first;
                push_update::<M>(
                    strip,
                    s.ld,
                    ts.first - s.first,
                    s.cols,
                    dst,
                    ts.ld,
                    nrows,
                    ncols,
                );
            }
            if let Some(x) = rhs.as_deref_mut() {
                forward_strip(&s, strip, x);
            }
        }
        true
    }

    /// Solves L Lᵀ x = b in place.
    pub fn solve(&self, b: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU supports the features the function is compiled for.
                return unsafe { self.solve_avx512(b) };
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: as above.
                return unsafe { self.solve_avx2(b) };
            }
        }
        self.solve_with::<Plain>(b);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx2,fma")]
    unsafe fn solve_avx512(&self, b: &mut [f64]) {
        self.solve_with::<Fused>(b);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn solve_avx2(&self, b: &mut [f64]) {
        self.solve_with::<Fused>(b);
    }

    /// Forward and back substitution, strip by strip (the diagonal holds 1/L_kk).
    #[inline(always)]
    fn solve_with<M: MulAdd>(&self, b: &mut [f64]) {
        for s in &self.strips {
            forward_strip(s, &self.val[s.off..s.off + s.cols * s.ld], b);
        }
        self.backward_with::<M>(b);
    }

    /// The back substitution Lᵀ x = y in place, after [`Envelope::factorize_forward`].
    pub fn solve_backward(&self, b: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU supports the features the function is compiled for.
                return unsafe { self.backward_avx512(b) };
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: as above.
                return unsafe { self.backward_avx2(b) };
            }
        }
        self.backward_with::<Plain>(b);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx2,fma")]
    unsafe fn backward_avx512(&self, b: &mut [f64]) {
        self.backward_with::<Fused>(b);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn backward_avx2(&self, b: &mut [f64]) {
        self.backward_with::<Fused>(b);
    }

    /// Strip by strip from the last, in groups of 4 columns from the strip's last: the
    /// group's 4 dot products with the rows below it at once (independent sums), then the
    /// 4 x 4 triangle. (Column by column, each dot product waited for the previous one.)
    #[inline(always)]
    fn backward_with<M: MulAdd>(&self, b: &mut [f64]) {
        for s in self.strips.iter().rev() {
            let x = &mut b[s.first..s.first + s.rows];
            let strip = &self.val[s.off..s.off + s.cols * s.ld];
            let mut end = s.cols;
            while end > 0 {
                let k0 = (end - 1) & !7;
                match end - k0 {
                    8 => backward_group::<M, 8>(strip, s.ld, s.rows, k0, x),
                    7 => backward_group::<M, 7>(strip, s.ld, s.rows, k0, x),
                    6 => backward_group::<M, 6>(strip, s.ld, s.rows, k0, x),
                    5 => backward_group::<M, 5>(strip, s.ld, s.rows, k0, x),
                    4 => backward_group::<M, 4>(strip, s.ld, s.rows, k0, x),
                    3 => backward_group::<M, 3>(strip, s.ld, s.rows, k0, x),
                    2 => backward_group::<M, 2>(strip, s.ld, s.rows, k0, x),
                    _ => backward_group::<M, 1>(strip, s.ld, s.rows, k0, x),
                }
                end = k0;
            }
        }
    }
}

/// Back substitution of the columns k0..k0 + W of a factorized strip (`rows` rows, leading
/// dimension `ld`, 1/L_kk on the diagonal), x holding the final values below them.
#[inline(always)]
fn backward_group<M: MulAdd, const W: usize>(
    strip: &[f64],
    ld: usize,
    rows: usize,
    k0: usize,
    x: &mut [f64],
) {
    let below = k0 + W;
    let cols: [&[f64]; W] = std::array::from_fn(|q| &strip[(k0 + q) * ld..(k0 + q) * ld + rows]);
    let mut acc = [[0.0f64; 8]; W];
    let xs = &x[below..rows];
    let chunks = xs.chunks_exact(8);
    let tail = chunks.remainder();
    let n8 = xs.len() - tail.len();
    // From the bottom up: the chunk holding the values just computed comes last.
    for (i, xc) in chunks.enumerate().rev() {
        let xv: [f64; 8] = xc.try_into().unwrap_or([0.0; 8]);
        let o = below + 8 * i;
        for q in 0..W {
            let lc: [f64; 8] = cols[q][o..o + 8].try_into().unwrap_or([0.0; 8]);
            for r in 0..8 {
                acc[q][r] = M::mul_add(lc[r], xv[r], acc[q][r]);
            }
        }
    }
    let mut t = [0.0f64; W];
    for q in 0..W {
        let a = &acc[q];
        let mut v = ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]));
        for (j, xv) in tail.iter().enumerate() {
            v = M::mul_add(cols[q][below + n8 + j], *xv, v);
        }
        t[q] = v;
    }
    for q in (0..W).rev() {
        let mut v = x[k0 + q] - t[q];
        // The value just computed last (one multiply-add on the chain per column).
        for p in (q + 1..W).rev() {
            v = M::mul_add(-cols[q][k0 + p], x[k0 + p], v);
        }
        x[k0 + q] = v * cols[q][k0 + q];
    }
}

/// Forward substitution over one factorized strip (the diagonal holds 1/L_kk).
#[inline(always)]
fn forward_strip(s: &Strip, strip: &[f64], b: &mut [f64]) {
    let x = &mut b[s.first..s.first + s.rows];
    for k in 0..s.cols {
        let col = &strip[k * s.ld..k * s.ld + s.rows];
        let yk = x[k] * col[k];
        x[k] = yk;
        for (xi, li) in x[k + 1..].iter_mut().zip(&col[k + 1..]) {
            *xi -= li * yk;
        }
    }
}

/// a·b + c, fused where the caller is compiled for FMA.
trait MulAdd {
    fn mul_add(a: f64, b: f64, c: f64) -> f64;
}

struct Fused;
impl MulAdd for Fused {
    #[inline(always)]
    fn mul_add(a: f64, b: f64, c: f64) -> f64 {
        a.mul_add(b, c)
    }
}

struct Plain;
impl MulAdd for Plain {
    #[inline(always)]
    fn mul_add(a: f64, b: f64, c: f64) -> f64 {
        a * b + c
    }
}

/// dst[q·ldd + r] −= Σ_k src[k·lda + arow + r] · src[k·lda + brow + q] for r < R, q < W:
/// an R x W tile of C −= A Bᵀ, accumulated in registers (R = 16: 8 independent chains of
/// fused multiply-adds for W = 4, enough to hide their latency).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn tile<M: MulAdd, const R: usize, const W: usize>(
    src: &[f64],
    lda: usize,
    arow: usize,
    brow: usize,
    k: usize,
    dst: &mut [f64],
    ldd: usize,
    drow: usize,
) {
    // All reads and writes in bounds, checked once here rather than per load.
    assert!(k == 0 || (k - 1) * lda + (arow + R).max(brow + W) <= src.len());
    assert!((W - 1) * ldd + drow + R <= dst.len());
    let mut acc = [[0.0f64; R]; W];
    for kk in 0..k {
        let o = kk * lda;
        // SAFETY: o + arow + R − 1 and o + brow + W − 1 are below the bound asserted above.
        // (Whole-array reads: vector loads for `a`, where element-wise reads of the same
        // values were compiled into a gather.)
        let (a, b): ([f64; R], [f64; W]) = unsafe {
            let p = src.as_ptr();
            (
                p.add(o + arow).cast::<[f64; R]>().read_unaligned(),
                p.add(o + brow).cast::<[f64; W]>().read_unaligned(),
            )
        };
        for q in 0..W {
            for r in 0..R {
                acc[q][r] = M::mul_add(a[r], b[q], acc[q][r]);
            }
        }
    }
    for q in 0..W {
        let d = &mut dst[q * ldd + drow..q * ldd + drow + R];
        for r in 0..R {
            d[r] -= acc[q][r];
        }
    }
}

/// Columns `w` wide of C −= A Bᵀ over the rows `0..nrows` rounded up to a multiple of 8, in
/// tiles of 16 rows and, for an odd number of 8-row tiles, one of 8.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn update_cols<M: MulAdd>(
    w: usize,
    src: &[f64],
    lda: usize,
    arow0: usize,
    brow: usize,
    k: usize,
    dst: &mut [f64],
    ldd: usize,
    drow0: usize,
    nrows: usize,
) {
    let end = nrows.next_multiple_of(8);
    let mut r = 0;
    while r < end {
        let (a, d) = (arow0 + r, drow0 + r);
        if r + 16 <= end {
            match w {
                4 => tile::<M, 16, 4>(src, lda, a, brow, k, dst, ldd, d),
                3 => tile::<M, 16, 3>(src, lda, a, brow, k, dst, ldd, d),
                2 => tile::<M, 16, 2>(src, lda, a, brow, k, dst, ldd, d),
                _ => tile::<M, 16, 1>(src, lda, a, brow, k, dst, ldd, d),
            }
            r += 16;
        } else {
            match w {
                4 => tile::<M, 8, 4>(src, lda, a, brow, k, dst, ldd, d),
                3 => tile::<M, 8, 3>(src, lda, a, brow, k, dst, ldd, d),
                2 => tile::<M, 8, 2>(src, lda, a, brow, k, dst, ldd, d),
                _ => tile::<M, 8, 1>(src, lda, a, brow, k, dst, ldd, d),
            }
            r += 8;
        }
    }
}

/// Cholesky of a strip: the top `cols` x `cols` block becomes L_11 (with 1/L_kk in place of
/// its diagonal), the rows below become the panel L_21 = A_21 L_11⁻ᵀ. Left-looking in groups
/// of 4 columns.
#[inline(always)]
fn factor_strip<M: MulAdd>(strip: &mut [f64], ld: usize, rows: usize, cols: usize) -> bool {
    let mut c = 0;
    while c < cols {
        let w = (cols - c).min(4);
        if c > 0 {
            // Columns c..c+w −= L[:, 0..c] L[c..c+w, 0..c]ᵀ from row c down (the tiles
            // end at most 7 rows below the strip, in its zero padding).
            let r0 = c;
            let (src, dst) = strip.split_at_mut(c * ld);
            update_cols::<M>(w, src, ld, r0, c, c, dst, ld, r0, rows - r0);
        }
        for q in 0..w {
            let col = c + q;
            for p in 0..q {
                let cp = c + p;
                let l = strip[cp * ld + col];
                let (left, right) = strip.split_at_mut(col * ld);
                let src = &left[cp * ld + col..cp * ld + rows];
                for (x, s) in right[col..rows].iter_mut().zip(src) {
                    *x = M::mul_add(-l, *s, *x);
                }
            }
            let d = strip[col * ld + col];
            // Also false for a NaN.
            if d.is_nan() || d <= 0.0 {
                return false;
            }
            let inv = 1.0 / d.sqrt();
            for x in &mut strip[col * ld + col + 1..col * ld + rows] {
                *x *= inv;
            }
            // Nothing in the factorization reads a diagonal entry of L once it is computed:
            // keep its reciprocal for the solve (a multiplication, not a division, on the
            // solve's chain of dependent operations).
            strip[col * ld + col] = inv;
        }
        c += w;
    }
    true
}

/// The later strip `dst` (leading dimension `ldd`, its first row being row `shift` of the
/// source strip) −= P Pᵀ over its first `ncols` columns and `nrows` rows, P being the
/// source's rows from `shift` on, over its `k` columns.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn push_update<M: MulAdd>(
    src: &[f64],
    lda: usize,
    shift: usize,
    k: usize,
    dst: &mut [f64],
    ldd: usize,
    nrows: usize,
    ncols: usize,
) {
    let mut c = 0;
    while c < ncols {
        let w = (ncols - c).min(4);
        // Row tiles from the diagonal (c) down, ending at most 7 rows below the source's
        // rows (zero padding: adds nothing).
        let r0 = c;
        update_cols::<M>(
            w,
            src,
            lda,
            shift + r0,
            shift + c,
            k,
            &mut dst[c * ldd..],
            ldd,
            r0,
            nrows - r0,
        );
        c += w;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A symmetric positive definite matrix with a ragged envelope, as a dense array and CSC.
    fn sample(n: usize) -> (Vec<Vec<f64>>, Vec<usize>, Vec<usize>) {
        let mut a = vec![vec![0.0; n]; n];
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
        };
        for i in 0..n {
            let width = 1 + (i * 7) % 23;
            for j in i.saturating_sub(width)..i {
                let v = rnd();
                a[i][j] = v;
                a[j][i] = v;
            }
        }
        for i in 0..n {
            let s: f64 = a[i].iter().map(|v| v.abs()).sum();
            a[i][i] = s + 1.0;
        }
        let (mut cp, mut ri) = (vec![0], Vec::new());
        for c in 0..n {
            for r in 0..n {
                if a[r][c] != 0.0 {
                    ri.push(r);
                }
            }
            cp.push(ri.len());
        }
        (a, cp, ri)
    }

    #[test]
    fn solves_a_ragged_envelope_and_rejects_an_indefinite_matrix() {
        for n in [1, 5, 37, 200] {
            let (a, cp, ri) = sample(n);
            let mut env = Envelope::new(n, &cp, &ri);
            for c in 0..n {
                for &r in &ri[cp[c]..cp[c + 1]] {
                    if r >= c {
                        let k = env.index(r, c).expect("entry inside the envelope");
                        env.values_mut()[k] = a[r][c];
                    }
                }
            }
            assert!(env.factorize());
            let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
            let mut b: Vec<f64> = (0..n)
                .map(|i| (0..n).map(|j| a[i][j] * x[j]).sum())
                .collect();
            let mut b2 = b.clone();
            env.solve(&mut b);
            for (u, v) in b.iter().zip(&x) {
                assert!((u - v).abs() < 1e-12 * n as f64, "n = {n}: {u} vs {v}");
            }
            // Factorizing again with the forward substitution on the way: the same solution.
            env.clear();
            for c in 0..n {
                for &r in &ri[cp[c]..cp[c + 1]] {
                    if r >= c {
                        let k = env.index(r, c).expect("entry inside the envelope");
                        env.values_mut()[k] = a[r][c];
                    }
                }
            }
            assert!(env.factorize_forward(&mut b2));
            env.solve_backward(&mut b2);
            assert_eq!(b, b2);
            // −A is negative definite.
            for v in env.values_mut() {
                *v = 0.0;
            }
            for c in 0..n {
                for &r in &ri[cp[c]..cp[c + 1]] {
                    if r >= c {
                        let k = env.index(r, c).expect("entry inside the envelope");
                        env.values_mut()[k] = -a[r][c];
                    }
                }
            }
            assert!(!env.factorize());
        }
    }
}
