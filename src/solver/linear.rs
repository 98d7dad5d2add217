//! Sparse linear solves on the tangent, with the symbolic analysis done once
//! per pattern and reused for every numeric factorization (faer).
//!
//! Symmetric tangents are factorized by sparse Cholesky (`L L^T`); when that
//! fails (an indefinite tangent, near a limit point) or when the tangent is
//! not symmetric (follower loads), sparse LU with partial pivoting is used.
//!
//! **The Cholesky path.** The elimination order is the tangent's own
//! [`SparseTangent::fill_order`], a nested dissection of the node grid, and
//! the matrix is permuted by it once per pattern: the symbolic analysis is
//! done on the permuted pattern with no ordering of faer's, and every
//! numeric factorization gathers the lower triangle of `P A P^T` through a
//! precomputed index map instead of letting faer permute (and count, and
//! sort) the whole matrix again, about a tenth of its time. faer picks its
//! supernodal factorization for the tangent of any real mesh (dense
//! `12 x 12` node blocks); simplicial Cholesky is eight times slower.
//!
//! Measured on the B3 iteration matrix `M + h^2 beta (1 - alpha_f) /
//! (1 - alpha_m) K` (25 x 25 elements, 7956 coordinates, h = 1 ms,
//! rho = 0.9, at the reference and at a rotated and bent state: the same
//! times), CPU time per numeric factorization, median, one run:
//!
//! | variant | factorization | flops |
//! |---|---:|---:|
//! | `SymbolicLlt` / `Llt`: AMD, faer permutes per factorization (former) | 24.7 ms | 454 M |
//! | AMD, permuted once | 22.1 ms | 454 M |
//! | AMD of the node graph, permuted once | 21.5 ms | 440 M |
//! | nested dissection of the node grid, permuted once (this) | 21.0 ms | 415 M |
//! | simplicial (AMD) | 195 ms | |
//!
//! A solve takes 1.2 to 1.3 ms with any of them. Stronger supernode
//! amalgamation than faer's default changed nothing beyond the noise
//! (about 2 %). faer runs sequentially here (its `rayon` feature is off):
//! with it, `Par::rayon(2)` took 29 to 30 ms of wall time per factorization
//! against 20 to 21 ms sequentially on the same (shared, two-core)
//! machine, and results would no longer have the same bits for any number
//! of threads.

use crate::model::SparseTangent;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, LltRef, SymbolicCholesky, SymmetricOrdering};
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::linalg::LltError;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat, SymbolicSparseColMatRef};
use faer::{Conj, Mat, MatMut, Par, Side};
use std::sync::Arc;

/// Why a linear solve failed.
#[derive(Debug, thiserror::Error)]
pub enum LinearError {
    /// The factorization failed (singular matrix or out of memory).
    #[error("the tangent matrix could not be factorized ({0}); is the model restrained against rigid motion?")]
    Factorization(String),
    /// The solution is not finite.
    #[error(
        "the linear solve produced non-finite values (singular tangent); is the model restrained against rigid motion?"
    )]
    NotFinite,
}

/// The Cholesky analysis of one pattern: the symbolic factorization of
/// `P A P^T` (no further ordering) and where its lower triangle comes from.
#[derive(Debug)]
struct CholeskyPattern {
    symbolic: SymbolicCholesky<usize>,
    /// Pattern of the lower triangle of `P A P^T`.
    lower: SymbolicSparseColMat<usize>,
    /// For every entry of `lower`, its position in the values of `A`.
    source: Vec<usize>,
    /// `perm[k]`: the coordinate eliminated `k`-th.
    perm: Vec<usize>,
}

impl CholeskyPattern {
    fn new(a: &SparseTangent) -> Result<Self, LinearError> {
        let n = a.n;
        let perm = a.fill_order().to_vec();
        let mut inv = vec![0; n];
        for (k, &i) in perm.iter().enumerate() {
            inv[i] = k;
        }
        let (col_ptr, row_idx, _) = permuted_triangle(a, &inv, Side::Upper);
        let upper = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        let symbolic =
            factorize_symbolic_cholesky(upper.as_ref(), Side::Upper, SymmetricOrdering::Identity, Default::default())
                .map_err(|e| LinearError::Factorization(format!("{e:?}")))?;
        let (col_ptr, row_idx, source) = permuted_triangle(a, &inv, Side::Lower);
        let lower = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        Ok(Self { symbolic, lower, source, perm })
    }
}

/// One triangle of `P A P^T` (`inv[i]`: the new index of coordinate `i`),
/// rows sorted, with the position in `A` of every entry.
fn permuted_triangle(a: &SparseTangent, inv: &[usize], side: Side) -> (Vec<usize>, Vec<usize>, Vec<usize>) {
    let mut cols: Vec<Vec<(usize, usize)>> = vec![Vec::new(); a.n];
    for j in 0..a.n {
        let nj = inv[j];
        for p in a.col_ptr[j]..a.col_ptr[j + 1] {
            let ni = inv[a.row_idx[p]];
            if (side == Side::Lower && ni >= nj) || (side == Side::Upper && ni <= nj) {
                cols[nj].push((ni, p));
            }
        }
    }
    let nnz = cols.iter().map(Vec::len).sum();
    let (mut col_ptr, mut row_idx, mut source) =
        (Vec::with_capacity(a.n + 1), Vec::with_capacity(nnz), Vec::with_capacity(nnz));
    col_ptr.push(0);
    for col in &mut cols {
        col.sort_unstable();
        for &(i, p) in col.iter() {
            row_idx.push(i);
            source.push(p);
        }
        col_ptr.push(row_idx.len());
    }
    (col_ptr, row_idx, source)
}

/// The Cholesky state of a solver: the pattern's analysis, the gathered
/// values and the factorization's work space, kept between factorizations.
struct CholeskyWork {
    pattern: Arc<CholeskyPattern>,
    values: Vec<f64>,
    stack: MemBuffer,
}

impl CholeskyWork {
    fn new(a: &SparseTangent) -> Result<Self, LinearError> {
        let pattern = CholeskyPattern::new(a)?;
        let stack =
            MemBuffer::try_new(pattern.symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()))
                .map_err(|e| LinearError::Factorization(format!("{e:?}")))?;
        Ok(Self { pattern: Arc::new(pattern), values: Vec::new(), stack })
    }

    /// The numeric factorization of `a` (same pattern), an error if `a` is
    /// not numerically positive definite.
    fn factor(&mut self, a: &SparseTangent) -> Result<Cholesky, LltError> {
        let p = &self.pattern;
        self.values.clear();
        self.values.extend(p.source.iter().map(|&k| a.values[k]));
        let lower = SparseColMatRef::new(p.lower.as_ref(), &self.values);
        let mut l = vec![0.0; p.symbolic.len_val()];
        p.symbolic.factorize_numeric_llt(
            &mut l,
            lower,
            Side::Lower,
            Default::default(),
            Par::Seq,
            MemStack::new(&mut self.stack),
            Default::default(),
        )?;
        Ok(Cholesky { pattern: Arc::clone(p), l })
    }
}

/// A reusable sparse solver for one tangent pattern.
#[derive(Default)]
pub struct SparseSolver {
    llt: Option<CholeskyWork>,
    lu: Option<SymbolicLu<usize>>,
    /// Numeric factorizations done so far.
    pub factorizations: usize,
}

impl std::fmt::Debug for SparseSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SparseSolver").field("factorizations", &self.factorizations).finish()
    }
}

impl SparseSolver {
    /// A solver with no analysis yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Factorize `a`: Cholesky first when `symmetric`, sparse LU when that
    /// fails or the matrix is not symmetric. The symbolic analyses are kept
    /// for the next call with the same pattern.
    pub fn factor(&mut self, a: &SparseTangent, symmetric: bool) -> Result<Factor, LinearError> {
        self.factorizations += 1;
        if symmetric {
            if self.llt.is_none() {
                self.llt = Some(CholeskyWork::new(a)?);
            }
            if let Ok(f) = self.llt.as_mut().expect("set above").factor(a) {
                return Ok(Factor::Llt(f));
            }
        }
        let sym = SymbolicSparseColMatRef::new_checked(a.n, a.n, &a.col_ptr, None, &a.row_idx);
        let mat = SparseColMatRef::new(sym, &a.values);
        if self.lu.is_none() {
            self.lu = Some(SymbolicLu::try_new(sym).map_err(|e| LinearError::Factorization(format!("{e:?}")))?);
        }
        let symbolic = self.lu.clone().expect("set above");
        let f = Lu::try_new_with_symbolic(symbolic, mat).map_err(|e| LinearError::Factorization(format!("{e:?}")))?;
        Ok(Factor::Lu(Box::new(f)))
    }

    /// Solve `A x = b` in place (`rhs` holds `b` on entry, `x` on exit).
    /// `symmetric` selects Cholesky first; a Cholesky solve that is not
    /// finite is retried with LU.
    pub fn solve(&mut self, a: &SparseTangent, symmetric: bool, rhs: &mut [f64]) -> Result<(), LinearError> {
        let b = rhs.to_vec();
        let f = self.factor(a, symmetric)?;
        if f.solve(rhs).is_ok() {
            return Ok(());
        }
        if matches!(f, Factor::Llt(_)) {
            rhs.copy_from_slice(&b);
            return self.factor(a, false)?.solve(rhs);
        }
        Err(LinearError::NotFinite)
    }
}

/// A sparse Cholesky factorization `P A P^T = L L^T` (see the module docs).
pub struct Cholesky {
    pattern: Arc<CholeskyPattern>,
    l: Vec<f64>,
}

impl Cholesky {
    /// Solve `A X = B` in place (`rhs` holds `B` on entry, `X` on exit).
    pub fn solve_in_place(&self, mut rhs: MatMut<'_, f64>) {
        let p = &self.pattern;
        let mut x = Mat::from_fn(rhs.nrows(), rhs.ncols(), |i, j| rhs[(p.perm[i], j)]);
        let mut stack = MemBuffer::new(p.symbolic.solve_in_place_scratch::<f64>(rhs.ncols(), Par::Seq));
        LltRef::new(&p.symbolic, &self.l).solve_in_place_with_conj(
            Conj::No,
            x.as_mut(),
            Par::Seq,
            MemStack::new(&mut stack),
        );
        for j in 0..rhs.ncols() {
            for (k, &i) in p.perm.iter().enumerate() {
                rhs[(i, j)] = x[(k, j)];
            }
        }
    }
}

/// A numeric factorization, kept for repeated solves.
pub enum Factor {
    /// Sparse Cholesky.
    Llt(Cholesky),
    /// Sparse LU with partial pivoting.
    Lu(Box<Lu<usize, f64>>),
}

impl std::fmt::Debug for Factor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Llt(_) => "Factor::Llt",
            Self::Lu(_) => "Factor::Lu",
        })
    }
}

impl Factor {
    /// Solve `A x = b` in place.
    pub fn solve(&self, rhs: &mut [f64]) -> Result<(), LinearError> {
        let m = faer::ColMut::from_slice_mut(rhs).as_mat_mut();
        match self {
            Self::Llt(f) => f.solve_in_place(m),
            Self::Lu(f) => f.solve_in_place(m),
        }
        if rhs.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(LinearError::NotFinite)
        }
    }
}

/// Cholesky of a matrix that must be symmetric positive definite (the mass
/// matrix): an error, not a fallback, if it is not.
pub fn cholesky(a: &SparseTangent) -> Result<Factor, LinearError> {
    let f = CholeskyWork::new(a)?
        .factor(a)
        .map_err(|e| LinearError::Factorization(format!("not positive definite ({e:?})")))?;
    Ok(Factor::Llt(f))
}
