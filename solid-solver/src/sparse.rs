//! The tangent's sparsity pattern (fixed for the whole run) and the direct solver that reuses
//! one symbolic factorization for every Newton iteration.
//!
//! The pattern is the node-to-node adjacency of the elements, expanded to 2x2 DOF blocks and
//! stored column-compressed (CSC, rows sorted). Each element keeps the 18x18 positions of its
//! entries in the value array, so assembly is a scatter-add with no search. Held DOFs keep
//! their entries in the pattern (so the pattern never changes) but get a zero row and column
//! and a unit diagonal.
//!
//! A narrow band (half-bandwidth up to 96, the ice sheet numbered across its thickness) is
//! factorized by the blocked envelope Cholesky of [`crate::envelope`]; the Newton matrix is
//! then assembled straight into that factor's storage ([`EnvelopeSystem`]), the pattern's
//! values being used only for the general solver (faer's supernodal Cholesky with AMD for a
//! wide band, and LU once a matrix is not positive definite).

use crate::element::{Lanes, UPPER, UPPER_PQ};
use crate::envelope::Envelope;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LltRef, SymbolicCholesky, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

/// Column-compressed pattern of the global matrix.
#[derive(Debug, Clone)]
pub struct Pattern {
    /// Order of the matrix: number of DOFs, 2 per node (x, y).
    pub n: usize,
    /// Start of each column's entries in `row_idx` (n + 1 values, the last one the count).
    pub col_ptr: Vec<usize>,
    /// Row index of each stored entry, sorted within each column.
    pub row_idx: Vec<usize>,
    /// Per element, the value index of entry (r, c) of its 18x18 matrix at `r * 18 + c`.
    pub scatter: Vec<[usize; 324]>,
    /// Value index of each diagonal entry.
    pub diag: Vec<usize>,
    /// The same structure as faer's owned symbolic matrix (checked once, here).
    sym: SymbolicSparseColMat<usize>,
}

impl Pattern {
    /// Builds the pattern of `elements` (9 nodes each) over `n_nodes` nodes, 2 DOFs per node.
    pub fn new(n_nodes: usize, elements: &[[usize; 9]]) -> Pattern {
        let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n_nodes];
        for e in elements {
            for &a in e {
                adj[a].extend_from_slice(e);
            }
        }
        for row in &mut adj {
            row.sort_unstable();
            row.dedup();
        }
        let n = 2 * n_nodes;
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0);
        for node_adj in &adj {
            for _c in 0..2 {
                for &b in node_adj {
                    row_idx.push(2 * b);
                    row_idx.push(2 * b + 1);
                }
                col_ptr.push(row_idx.len());
            }
        }
        let find = |row: usize, col: usize| -> usize {
            let (s, e) = (col_ptr[col], col_ptr[col + 1]);
            s + row_idx[s..e].partition_point(|&r| r < row)
        };
        let scatter = elements
            .iter()
            .map(|e| {
                let mut s = [0usize; 324];
                for (ra, &na) in e.iter().enumerate() {
                    for (cb, &nb) in e.iter().enumerate() {
                        for ci in 0..2 {
                            for ck in 0..2 {
                                s[(2 * ra + ci) * 18 + 2 * cb + ck] =
                                    find(2 * na + ci, 2 * nb + ck);
                            }
                        }
                    }
                }
                s
            })
            .collect();
        let diag = (0..n).map(|d| find(d, d)).collect();
        let sym = SymbolicSparseColMat::new_checked(n, n, col_ptr.clone(), None, row_idx.clone());
        Pattern {
            n,
            col_ptr,
            row_idx,
            scatter,
            diag,
            sym,
        }
    }

    /// max |row − column| over the entries.
    pub fn half_bandwidth(&self) -> usize {
        (0..self.n)
            .flat_map(|c| {
                self.row_idx[self.col_ptr[c]..self.col_ptr[c + 1]]
                    .iter()
                    .map(move |&r| r.abs_diff(c))
            })
            .max()
            .unwrap_or(0)
    }

    /// Number of stored entries: the length of a value array on this pattern.
    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    /// y = A x for values `val` on this pattern.
    pub fn mul(&self, val: &[f64], x: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|v| *v = 0.0);
        for c in 0..self.n {
            let xc = x[c];
            for k in self.col_ptr[c]..self.col_ptr[c + 1] {
                y[self.row_idx[k]] += val[k] * xc;
            }
        }
    }

    /// Value indices of the entries in the rows or columns of held DOFs.
    pub fn held_entries(&self, held: &[bool]) -> Vec<usize> {
        let mut out = Vec::new();
        for c in 0..self.n {
            for k in self.col_ptr[c]..self.col_ptr[c + 1] {
                if held[c] || held[self.row_idx[k]] {
                    out.push(k);
                }
            }
        }
        out
    }

    /// [`Pattern::apply_held`] with the entries from [`Pattern::held_entries`] (no search).
    pub fn apply_held_at(&self, val: &mut [f64], entries: &[usize], held: &[bool]) {
        for &k in entries {
            val[k] = 0.0;
        }
        for (d, &h) in held.iter().enumerate() {
            if h {
                val[self.diag[d]] = 1.0;
            }
        }
    }

    /// Zeroes the rows and columns of the held DOFs and puts 1 on their diagonal.
    pub fn apply_held(&self, val: &mut [f64], held: &[bool]) {
        for c in 0..self.n {
            for k in self.col_ptr[c]..self.col_ptr[c + 1] {
                if held[c] || held[self.row_idx[k]] {
                    val[k] = 0.0;
                }
            }
        }
        for (d, &h) in held.iter().enumerate() {
            if h {
                val[self.diag[d]] = 1.0;
            }
        }
    }

    fn symbolic(&self) -> SymbolicSparseColMatRef<'_, usize> {
        self.sym.as_ref()
    }
}

/// The Newton matrix of a narrow-banded mesh, assembled straight into the storage of its
/// envelope factor (no compressed-column copy) and factorized in place.
///
/// Protocol per matrix: [`EnvelopeSystem::clear`], add the element matrices through
/// [`EnvelopeSystem::add_batch`], [`EnvelopeSystem::apply_held`], then
/// [`EnvelopeSystem::factorize`] (the values become the factor) and any number of
/// [`EnvelopeSystem::solve`].
pub struct EnvelopeSystem {
    env: Envelope,
    /// Per element, the envelope index of each packed upper-triangle entry
    /// ([`crate::element::UPPER_PQ`]) of its 18x18 matrix.
    scatter: Vec<[u32; UPPER]>,
    /// Envelope indices of the entries in held rows and columns, and of held diagonals.
    held_entries: Vec<usize>,
    held_diagonal: Vec<usize>,
}

impl EnvelopeSystem {
    /// For `elements` (9 nodes, 2 DOFs each) on `pattern`; `None` when the band is too wide
    /// for the envelope factorization (or its storage too large for 32-bit indices).
    pub fn new(pattern: &Pattern, elements: &[[usize; 9]], held: &[bool]) -> Option<Self> {
        if pattern.half_bandwidth() > ENVELOPE_MAX_HALF_BANDWIDTH {
            return None;
        }
        let env = Envelope::new(pattern.n, &pattern.col_ptr, &pattern.row_idx);
        if env.len() > u32::MAX as usize {
            return None;
        }
        let mut scatter = Vec::with_capacity(elements.len());
        for conn in elements {
            let dof = |p: usize| 2 * conn[p / 2] + p % 2;
            let mut s = [0u32; UPPER];
            for (t, &(p, q)) in UPPER_PQ.iter().enumerate() {
                let (a, b) = (dof(p), dof(q));
                s[t] = env.index(a.max(b), a.min(b))? as u32;
            }
            scatter.push(s);
        }
        let mut held_entries = Vec::new();
        let mut held_diagonal = Vec::new();
        for c in 0..pattern.n {
            for &r in &pattern.row_idx[pattern.col_ptr[c]..pattern.col_ptr[c + 1]] {
                if r >= c && (held[c] || held[r]) {
                    held_entries.push(env.index(r, c)?);
                }
            }
            if held[c] {
                held_diagonal.push(env.index(c, c)?);
            }
        }
        Some(EnvelopeSystem {
            env,
            scatter,
            held_entries,
            held_diagonal,
        })
    }

    /// Zeroes the matrix.
    pub fn clear(&mut self) {
        self.env.clear();
    }

    /// Adds the packed upper triangles of the consecutive `elements`, lane `x` of `ke`
    /// being element `elements.start + x`, element by element.
    #[inline]
    pub fn add_batch(&mut self, elements: std::ops::Range<usize>, ke: &[Lanes; UPPER]) {
        let val = self.env.values_mut();
        for (x, s) in self.scatter[elements].iter().enumerate() {
            for (k, &pos) in ke.iter().zip(s) {
                // SAFETY: every scatter index is an index of the envelope (from
                // `Envelope::index` in `new`), whose value array never changes length.
                unsafe { *val.get_unchecked_mut(pos as usize) += k[x] };
            }
        }
    }

    /// Zero rows and columns with a unit diagonal for the held DOFs.
    pub fn apply_held(&mut self) {
        let v = self.env.values_mut();
        for &k in &self.held_entries {
            v[k] = 0.0;
        }
        for &k in &self.held_diagonal {
            v[k] = 1.0;
        }
    }

    /// Cholesky in place; false if the matrix is not positive definite (the values are then
    /// garbage: assemble again before any other use).
    pub fn factorize(&mut self) -> bool {
        self.env.factorize()
    }

    /// Solves A x = b in place with the factor.
    pub fn solve(&self, b: &mut [f64]) {
        self.env.solve(b);
    }

    /// [`EnvelopeSystem::factorize`] and [`EnvelopeSystem::solve`] of A x = b in place, with
    /// the forward substitution done strip by strip during the factorization (one pass over
    /// the factor fewer). On false, `b` is garbage too.
    pub fn factorize_solve(&mut self, b: &mut [f64]) -> bool {
        if !self.env.factorize_forward(b) {
            return false;
        }
        self.env.solve_backward(b);
        true
    }
}

/// The linear system could not be factorized.
#[derive(Debug, Clone, thiserror::Error)]
#[error("sparse factorization failed: {0}")]
pub struct FactorError(pub String);

/// Cholesky with the symbolic analysis, the factor's storage and the work space kept from one
/// factorization to the next (no allocation per Newton iteration).
enum Cholesky {
    /// A narrow band (the mesh numbers nodes across the short direction first): the
    /// blocked envelope factorization in the pattern's own order, with the envelope index
    /// of each lower-triangle entry of the pattern (`usize::MAX` above the diagonal).
    Envelope { env: Envelope, map: Vec<usize> },
    /// Anything else: faer's supernodal Cholesky after an AMD ordering.
    Faer(Box<FaerCholesky>),
}

/// Half-bandwidths up to this are factorized by [`Envelope`].
const ENVELOPE_MAX_HALF_BANDWIDTH: usize = 96;

impl Cholesky {
    fn new(pattern: &Pattern) -> Result<Self, FactorError> {
        if pattern.half_bandwidth() > ENVELOPE_MAX_HALF_BANDWIDTH {
            return Ok(Cholesky::Faer(Box::new(FaerCholesky::new(pattern)?)));
        }
        let env = Envelope::new(pattern.n, &pattern.col_ptr, &pattern.row_idx);
        let mut map = vec![usize::MAX; pattern.nnz()];
        for c in 0..pattern.n {
            for k in pattern.col_ptr[c]..pattern.col_ptr[c + 1] {
                if let Some(i) = env.index(pattern.row_idx[k], c) {
                    map[k] = i;
                }
            }
        }
        Ok(Cholesky::Envelope { env, map })
    }

    fn factorize(&mut self, pattern: &Pattern, val: &[f64]) -> bool {
        match self {
            Cholesky::Envelope { env, map } => {
                let dst = env.values_mut();
                dst.fill(0.0);
                for (&i, &v) in map.iter().zip(val) {
                    if i != usize::MAX {
                        dst[i] = v;
                    }
                }
                env.factorize()
            }
            Cholesky::Faer(c) => c.factorize(pattern, val),
        }
    }

    fn solve(&mut self, b: &mut [f64]) {
        match self {
            Cholesky::Envelope { env, .. } => env.solve(b),
            Cholesky::Faer(c) => c.solve(b),
        }
    }
}

/// faer's supernodal Cholesky with the symbolic analysis, the factor's storage and the work
/// space kept.
struct FaerCholesky {
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
    work: MemBuffer,
    solve_work: MemBuffer,
}

impl FaerCholesky {
    fn new(pattern: &Pattern) -> Result<Self, FactorError> {
        let sym = pattern.symbolic();
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
            ..Default::default()
        };
        let symbolic =
            factorize_symbolic_cholesky(sym, Side::Lower, SymmetricOrdering::Amd, params)
                .map_err(|e| FactorError(format!("{e:?}")))?;
        let values = vec![0.0; symbolic.len_val()];
        let work = MemBuffer::try_new(
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
        )
        .map_err(|e| FactorError(format!("{e:?}")))?;
        let solve_work = MemBuffer::try_new(symbolic.solve_in_place_scratch::<f64>(1, Par::Seq))
            .map_err(|e| FactorError(format!("{e:?}")))?;
        Ok(FaerCholesky {
            symbolic,
            values,
            work,
            solve_work,
        })
    }

    fn factorize(&mut self, pattern: &Pattern, val: &[f64]) -> bool {
        let mat = SparseColMatRef::new(pattern.symbolic(), val);
        self.symbolic
            .factorize_numeric_llt::<f64>(
                &mut self.values,
                mat,
                Side::Lower,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut self.work),
                Default::default(),
            )
            .is_ok()
    }

    fn solve(&mut self, b: &mut [f64]) {
        let n = b.len();
        let rhs = MatMut::from_column_major_slice_mut(b, n, 1);
        LltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(
            Conj::No,
            rhs,
            Par::Seq,
            MemStack::new(&mut self.solve_work),
        );
    }
}

enum Factor {
    Llt,
    Lu(Box<Lu<usize, f64>>),
}

/// Sparse direct solver of a symmetric system on a fixed pattern.
///
/// Tries Cholesky (LLᵀ, half the work of LU) and falls back to LU for the rest of the run
/// the first time the matrix is not positive definite (a compressed, buckling sheet in a
/// static ramp). The symbolic analysis (fill-reducing ordering, elimination tree) is done once
/// per kind and reused for every numeric factorization.
pub struct LinearSolver {
    llt: Option<Cholesky>,
    lu: Option<SymbolicLu<usize>>,
    factor: Option<Factor>,
    use_lu: bool,
}

impl LinearSolver {
    /// A solver with nothing factorized yet; it tries Cholesky first, and does its symbolic
    /// analysis at the first [`LinearSolver::factorize`].
    pub fn new() -> Self {
        LinearSolver {
            llt: None,
            lu: None,
            factor: None,
            use_lu: false,
        }
    }

    /// Factorizes the matrix with values `val` on `pattern`.
    pub fn factorize(&mut self, pattern: &Pattern, val: &[f64]) -> Result<(), FactorError> {
        let err = |e: &dyn std::fmt::Debug| FactorError(format!("{e:?}"));
        let sym = pattern.symbolic();
        let mat = SparseColMatRef::new(sym, val);
        if !self.use_lu {
            if self.llt.is_none() {
                self.llt = Some(Cholesky::new(pattern)?);
            }
            if let Some(c) = &mut self.llt {
                if c.factorize(pattern, val) {
                    self.factor = Some(Factor::Llt);
                    return Ok(());
                }
                tracing::debug!("Cholesky failed (not positive definite); switching to LU");
                self.use_lu = true;
                self.factor = None;
            }
        }
        if self.lu.is_none() {
            self.lu = Some(SymbolicLu::try_new(sym).map_err(|e| err(&e))?);
        }
        let Some(s) = &self.lu else {
            return Err(FactorError("no symbolic LU".into()));
        };
        let f = Lu::try_new_with_symbolic(s.clone(), mat).map_err(|e| err(&e))?;
        self.factor = Some(Factor::Lu(Box::new(f)));
        Ok(())
    }

    /// Solves A x = b in place with the last factorization.
    pub fn solve(&mut self, b: &mut [f64]) -> Result<(), FactorError> {
        match (&self.factor, &mut self.llt) {
            (Some(Factor::Llt), Some(c)) => c.solve(b),
            (Some(Factor::Lu(f)), _) => {
                let n = b.len();
                f.solve_in_place(MatMut::from_column_major_slice_mut(b, n, 1));
            }
            _ => return Err(FactorError("solve before factorize".into())),
        }
        Ok(())
    }

    /// Whether the solver has fallen back to LU.
    pub fn uses_lu(&self) -> bool {
        self.use_lu
    }
}

impl Default for LinearSolver {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_laplacian_on_the_pattern_with_held_dofs() {
        let elements = vec![[0, 1, 2, 3, 4, 5, 6, 7, 8]];
        let p = Pattern::new(9, &elements);
        assert_eq!(p.nnz(), 18 * 18);
        let mut val = vec![0.0; p.nnz()];
        // A = 4 I - (neighbours in the DOF chain), symmetric positive definite.
        for c in 0..p.n {
            for k in p.col_ptr[c]..p.col_ptr[c + 1] {
                let r = p.row_idx[k];
                val[k] = if r == c {
                    4.0
                } else if r.abs_diff(c) == 1 {
                    -1.0
                } else {
                    0.0
                };
            }
        }
        let mut held = vec![false; 18];
        held[0] = true;
        p.apply_held(&mut val, &held);
        let x: Vec<f64> = (0..18)
            .map(|i| if i == 0 { 0.0 } else { i as f64 })
            .collect();
        let mut b = vec![0.0; 18];
        p.mul(&val, &x, &mut b);
        let mut s = LinearSolver::new();
        s.factorize(&p, &val).unwrap();
        s.solve(&mut b).unwrap();
        for (u, v) in b.iter().zip(&x) {
            assert!((u - v).abs() < 1e-12);
        }
        assert!(!s.uses_lu());
        // An indefinite matrix goes to LU.
        for v in val.iter_mut() {
            *v = -*v;
        }
        p.mul(&val, &x, &mut b);
        s.factorize(&p, &val).unwrap();
        s.solve(&mut b).unwrap();
        assert!(s.uses_lu());
        for (u, v) in b.iter().zip(&x) {
            assert!((u - v).abs() < 1e-12);
        }
    }
}
