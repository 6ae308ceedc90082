//! The coarsest level's direct solver (sparse Cholesky).

use crate::linalg::csr::Csr;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LltRef, SymbolicCholesky, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, MatMut, Par, Side};

/// The coarsest level's direct solver: faer's sparse Cholesky factorization with a
/// fill-reducing (AMD) ordering, analysed once for the level's pattern and refactorized
/// whenever the values change. The sparse factor of a coarsest level of up to `DIRECT_MAX`
/// rows stays small, so its solve is cheap next to a cycle; a dense LU needed a far smaller
/// coarsest level, and the extra levels above it were smoothed and visited many times per
/// cycle on one thread while the others waited (measurements: docs/verification/fluid.md,
/// section "`CoarseSolver`").
pub(super) struct CoarseSolver {
    /// The level's pattern in faer's column-compressed form (the matrix is symmetric, so
    /// its rows serve as columns).
    pub(super) pattern: SymbolicSparseColMat<usize>,
    pub(super) symbolic: SymbolicCholesky<usize>,
    pub(super) factor: Vec<f64>,
    pub(super) factor_work: MemBuffer,
    /// The last factorization succeeded (the level was positive definite).
    pub(super) factored: bool,
}

impl CoarseSolver {
    pub(super) fn new(c: &Csr) -> Result<CoarseSolver, String> {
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

    pub(super) fn factorize(&mut self, c: &Csr) {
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
    pub(super) fn solve(&self, x: &mut [f64], work: &mut Option<MemBuffer>) {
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
