//! Sparse linear solves on the tangent, with the symbolic analysis done once
//! per pattern and reused for every numeric factorization (faer).
//!
//! Symmetric tangents are factorized by sparse Cholesky (`L L^T`). When that
//! fails (an indefinite tangent: near a limit point, or an element crushed
//! past the material's compressive limit, see [`crate::model::range`]) the
//! same supernodal analysis gives a symmetric indefinite `L B L^T`
//! factorization (faer's intranodal Bunch–Kaufman pivoting, `B` with 1 x 1
//! and 2 x 2 blocks), at the cost of a Cholesky one. Every such
//! factorization is checked by one solve (`A x = A 1`, residual below
//! [`LBLT_RESIDUAL`]); sparse LU with partial pivoting is used when that
//! check fails (a pivot the in-node pivoting could not handle) and for
//! unsymmetric tangents (follower loads). On B1 with the continuum formulation, where elements are
//! crushed from t = 0.9 s on, LU is about seven times the cost of
//! `L B L^T` per factorization.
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
//! On the B3 iteration matrix `M + h^2 beta (1 - alpha_f) / (1 - alpha_m)
//! K` (25 x 25 elements) the nested dissection of the node grid needs the
//! fewest flops of the orders tried (faer's AMD of the matrix, AMD of the
//! node graph: about 9 % more), and permuting once saves about a tenth of
//! each factorization against letting faer permute; a solve costs the same
//! with any of them. Stronger supernode amalgamation than faer's default
//! changes nothing beyond the noise. faer runs sequentially here (its
//! `rayon` feature is off): on two cores its parallel factorization took
//! more wall time, and results would no longer have the same bits for any
//! number of threads.

use crate::model::SparseTangent;
use faer::dyn_stack::StackReq;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::solvers::Solve;
use faer::perm::PermRef;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, IntranodeLbltRef, LltRef, SymbolicCholesky, SymmetricOrdering,
};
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
        let symbolic = &pattern.symbolic;
        let scratch = StackReq::any_of(&[
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.factorize_numeric_intranode_lblt_scratch::<f64>(Par::Seq, Default::default()),
        ]);
        let stack = MemBuffer::try_new(scratch).map_err(|e| LinearError::Factorization(format!("{e:?}")))?;
        Ok(Self { pattern: Arc::new(pattern), values: Vec::new(), stack })
    }

    /// Gather the lower triangle of `P a P^T` into `values`.
    fn gather(&mut self, a: &SparseTangent) {
        self.values.clear();
        self.values.extend(self.pattern.source.iter().map(|&k| a.values[k]));
    }

    /// The numeric factorization of `a` (same pattern), an error if `a` is
    /// not numerically positive definite.
    fn factor(&mut self, a: &SparseTangent) -> Result<Cholesky, LltError> {
        self.gather(a);
        let p = &self.pattern;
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

    /// The symmetric indefinite factorization `P a P^T = L B L^T` (same
    /// pattern, pivoting within supernodes).
    fn factor_indefinite(&mut self, a: &SparseTangent) -> Lblt {
        self.gather(a);
        let p = &self.pattern;
        let n = a.n;
        let lower = SparseColMatRef::new(p.lower.as_ref(), &self.values);
        let (mut l, mut subdiag) = (vec![0.0; p.symbolic.len_val()], vec![0.0; n]);
        let (mut forward, mut inverse) = (vec![0usize; n], vec![0usize; n]);
        p.symbolic.factorize_numeric_intranode_lblt(
            &mut l,
            &mut subdiag,
            &mut forward,
            &mut inverse,
            lower,
            Side::Lower,
            Par::Seq,
            MemStack::new(&mut self.stack),
            Default::default(),
        );
        Lblt { pattern: Arc::clone(p), l, subdiag, forward, inverse }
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

    /// Factorize `a`: when `symmetric`, Cholesky, or `L B L^T` if that
    /// fails; else sparse LU. The symbolic analyses are kept for the next
    /// call with the same pattern.
    pub fn factor(&mut self, a: &SparseTangent, symmetric: bool) -> Result<Factor, LinearError> {
        self.factorizations += 1;
        if symmetric {
            if self.llt.is_none() {
                self.llt = Some(CholeskyWork::new(a)?);
            }
            let work = self.llt.as_mut().expect("set above");
            match work.factor(a) {
                Ok(f) => return Ok(Factor::Llt(f)),
                Err(_) => {
                    let f = Factor::Lblt(work.factor_indefinite(a));
                    if solves_accurately(a, &f) {
                        return Ok(f);
                    }
                }
            }
        }
        self.factor_lu(a)
    }

    /// Factorize `a` by sparse LU (any square matrix).
    fn factor_lu(&mut self, a: &SparseTangent) -> Result<Factor, LinearError> {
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
    /// `symmetric` selects Cholesky first; a symmetric solve that is not
    /// finite is retried with LU.
    pub fn solve(&mut self, a: &SparseTangent, symmetric: bool, rhs: &mut [f64]) -> Result<(), LinearError> {
        let b = rhs.to_vec();
        let f = self.factor(a, symmetric)?;
        if f.solve(rhs).is_ok() {
            return Ok(());
        }
        if !matches!(f, Factor::Lu(_)) {
            rhs.copy_from_slice(&b);
            return self.factor_lu(a)?.solve(rhs);
        }
        Err(LinearError::NotFinite)
    }
}

/// A solve of `A x = A 1` with `f` leaves a residual below
/// [`LBLT_RESIDUAL`] of `|A 1|` (max norms): the check that the pivoting
/// within supernodes of `L B L^T` was enough.
fn solves_accurately(a: &SparseTangent, f: &Factor) -> bool {
    let ones = vec![1.0; a.n];
    let mut b = vec![0.0; a.n];
    a.mul_vec(&ones, &mut b);
    let mut x = b.clone();
    if f.solve(&mut x).is_err() {
        return false;
    }
    let mut ax = vec![0.0; a.n];
    a.mul_vec(&x, &mut ax);
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let r = ax.iter().zip(&b).fold(0.0f64, |m, (p, q)| m.max((p - q).abs()));
    r <= LBLT_RESIDUAL * scale
}

/// Largest residual of the check solve of an `L B L^T` factorization,
/// relative; above it sparse LU is used instead.
pub const LBLT_RESIDUAL: f64 = 1e-8;

/// A sparse Cholesky factorization `P A P^T = L L^T` (see the module docs).
pub struct Cholesky {
    pattern: Arc<CholeskyPattern>,
    l: Vec<f64>,
}

impl Cholesky {
    /// Solve `A X = B` in place (`rhs` holds `B` on entry, `X` on exit).
    pub fn solve_in_place(&self, rhs: MatMut<'_, f64>) {
        self.pattern.solve_permuted(rhs, |x, stack| {
            LltRef::new(&self.pattern.symbolic, &self.l).solve_in_place_with_conj(Conj::No, x, Par::Seq, stack)
        });
    }
}

/// A sparse symmetric indefinite factorization `P A P^T = L B L^T` (see the
/// module docs), on the Cholesky analysis of the pattern.
pub struct Lblt {
    pattern: Arc<CholeskyPattern>,
    l: Vec<f64>,
    subdiag: Vec<f64>,
    forward: Vec<usize>,
    inverse: Vec<usize>,
}

impl Lblt {
    /// Solve `A X = B` in place (`rhs` holds `B` on entry, `X` on exit).
    pub fn solve_in_place(&self, rhs: MatMut<'_, f64>) {
        let p = &self.pattern;
        let perm = PermRef::new_checked(&self.forward, &self.inverse, self.forward.len());
        p.solve_permuted(rhs, |x, stack| {
            IntranodeLbltRef::new(&p.symbolic, &self.l, &self.subdiag, perm).solve_in_place_with_conj(
                Conj::No,
                x,
                Par::Seq,
                stack,
            )
        });
    }
}

impl CholeskyPattern {
    /// `rhs <- P^T S(P rhs)`, with `S` the solve of the permuted system.
    fn solve_permuted(&self, mut rhs: MatMut<'_, f64>, solve: impl FnOnce(MatMut<'_, f64>, &mut MemStack)) {
        let mut x = Mat::from_fn(rhs.nrows(), rhs.ncols(), |i, j| rhs[(self.perm[i], j)]);
        let mut stack = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(rhs.ncols(), Par::Seq));
        solve(x.as_mut(), MemStack::new(&mut stack));
        for j in 0..rhs.ncols() {
            for (k, &i) in self.perm.iter().enumerate() {
                rhs[(i, j)] = x[(k, j)];
            }
        }
    }
}

/// A numeric factorization, kept for repeated solves.
pub enum Factor {
    /// Sparse Cholesky.
    Llt(Cholesky),
    /// Sparse symmetric indefinite `L B L^T`.
    Lblt(Lblt),
    /// Sparse LU with partial pivoting.
    Lu(Box<Lu<usize, f64>>),
}

impl std::fmt::Debug for Factor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Llt(_) => "Factor::Llt",
            Self::Lblt(_) => "Factor::Lblt",
            Self::Lu(_) => "Factor::Lu",
        })
    }
}

impl Factor {
    /// Solve `A x = b` in place.
    pub fn solve(&self, rhs: &mut [f64]) -> Result<(), LinearError> {
        self.solve_columns(faer::ColMut::from_slice_mut(rhs).as_mat_mut())
    }

    /// Solve `A X = B` in place for the columns of `rhs`; an error if the
    /// solution is not finite.
    pub fn solve_columns(&self, mut rhs: MatMut<'_, f64>) -> Result<(), LinearError> {
        match self {
            Self::Llt(f) => f.solve_in_place(rhs.as_mut()),
            Self::Lblt(f) => f.solve_in_place(rhs.as_mut()),
            Self::Lu(f) => f.solve_in_place(rhs.as_mut()),
        }
        if (0..rhs.ncols()).all(|j| (0..rhs.nrows()).all(|i| rhs[(i, j)].is_finite())) {
            Ok(())
        } else {
            Err(LinearError::NotFinite)
        }
    }
}

/// Sparse LU (partial pivoting) of a sequence of matrices given as entries
/// (the saddle-point systems of [`super::saddle`]), keeping what a
/// factorization of the same pattern of positions can reuse: the symbolic
/// analysis (fill-reducing ordering and elimination structure), the numeric
/// factor's storage and the work space.
/// The Newton corrections of a constrained step factorize matrices of one
/// pattern over and over; allocating those afresh each time cost more than
/// the arithmetic on MB7 (page faults were a quarter of the run). The
/// numbers are those of a fresh factorization.
#[derive(Default)]
pub struct EntryLu {
    /// The pattern analysed: column pointers and row indices.
    pattern: Option<(Vec<usize>, Vec<usize>)>,
    symbolic: Option<faer::sparse::linalg::lu::SymbolicLu<usize>>,
    numeric: Option<faer::sparse::linalg::lu::NumericLu<usize, f64>>,
    /// Work space for the factorization and the solves.
    work: Option<MemBuffer>,
    /// `true` once `numeric` holds the factor of the last matrix.
    factored: bool,
}

impl std::fmt::Debug for EntryLu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.factored { "EntryLu(factored)" } else { "EntryLu" })
    }
}

impl EntryLu {
    /// Factorize the `n x n` matrix of `entries` (repeated positions summed)
    /// with partial pivoting.
    pub fn factor(&mut self, n: usize, entries: &[(usize, usize, f64)]) -> Result<(), LinearError> {
        use faer::sparse::linalg::lu::{factorize_symbolic_lu, NumericLu};
        use faer::sparse::{SparseColMat, Triplet};
        let err = |e: &dyn std::fmt::Debug| LinearError::Factorization(format!("{e:?}"));
        self.factored = false;
        let triplets: Vec<Triplet<usize, usize, f64>> =
            entries.iter().map(|&(i, j, v)| Triplet::new(i, j, v)).collect();
        let a = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets).map_err(|e| err(&e))?;
        let same = self
            .pattern
            .as_ref()
            .is_some_and(|(cp, ri)| cp.as_slice() == a.symbolic().col_ptr() && ri.as_slice() == a.symbolic().row_idx());
        if !same || self.symbolic.is_none() {
            let symbolic = factorize_symbolic_lu(a.symbolic(), Default::default()).map_err(|e| err(&e))?;
            let need = StackReq::any_of(&[
                symbolic.factorize_numeric_lu_scratch::<f64>(Par::Seq, Default::default()),
                symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
            ]);
            self.work = Some(MemBuffer::try_new(need).map_err(|e| err(&e))?);
            self.symbolic = Some(symbolic);
            self.pattern = Some((a.symbolic().col_ptr().to_vec(), a.symbolic().row_idx().to_vec()));
        }
        let (symbolic, work) = (self.symbolic.as_ref().expect("analysed"), self.work.as_mut().expect("work"));
        let numeric = self.numeric.get_or_insert_with(NumericLu::new);
        symbolic
            .factorize_numeric_lu(numeric, a.as_ref(), Par::Seq, MemStack::new(work), Default::default())
            .map_err(|e| err(&e))?;
        self.factored = true;
        Ok(())
    }

    /// Solve `A x = b` in place with the last factorization; an error if the
    /// solution is not finite.
    pub fn solve(&mut self, rhs: &mut [f64]) -> Result<(), LinearError> {
        use faer::sparse::linalg::lu::LuRef;
        let (Some(symbolic), Some(numeric), Some(work), true) =
            (self.symbolic.as_ref(), self.numeric.as_ref(), self.work.as_mut(), self.factored)
        else {
            return Err(LinearError::Factorization("no factorization to solve with".into()));
        };
        let lu = LuRef::new_unchecked(symbolic, numeric);
        lu.solve_in_place_with_conj(
            Conj::No,
            faer::ColMut::from_slice_mut(rhs).as_mat_mut(),
            Par::Seq,
            MemStack::new(work),
        );
        if rhs.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(LinearError::NotFinite)
        }
    }

    /// [`EntryLu::solve`] for each column of `rhs`.
    pub fn solve_columns(&mut self, mut rhs: MatMut<'_, f64>) -> Result<(), LinearError> {
        for j in 0..rhs.ncols() {
            let mut col: Vec<f64> = (0..rhs.nrows()).map(|i| rhs[(i, j)]).collect();
            self.solve(&mut col)?;
            for (i, v) in col.into_iter().enumerate() {
                rhs[(i, j)] = v;
            }
        }
        Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formulation::{FormulationKind, Material};
    use crate::mesh::{Mesh, Placement};
    use crate::model::Model;

    /// `K - sigma M` of a free 3 x 2 plate with `sigma` between its
    /// eigenvalues: symmetric, indefinite (the rigid modes and the lowest
    /// elastic ones are below `sigma`), nonsingular.
    fn shifted() -> SparseTangent {
        let m = Material { youngs_modulus: 2.0e7, poisson_ratio: 0.3, density: 1000.0, thickness: 0.01 };
        let mesh = Mesh::new(0.3, 0.2, 3, 2, Placement::identity());
        let f = FormulationKind::LocalCauchy.build(mesh.element(), &m, 5, (mesh.placement.e1, mesh.placement.e2));
        let model = Model::new(mesh, m, f, vec![], &[]);
        let mut a = crate::solver::modal::stiffness_about(&model, &vec![0.0; model.n_coords()], 0.0);
        let mass = model.mass_matrix();
        assert_eq!((&a.col_ptr, &a.row_idx), (&mass.col_ptr, &mass.row_idx));
        let sigma = (2.0 * std::f64::consts::PI * 40.0f64).powi(2);
        for (k, mk) in a.values.iter_mut().zip(&mass.values) {
            *k -= sigma * mk;
        }
        a
    }

    /// `|A y - b| / |b|` (max norms).
    fn residual(a: &SparseTangent, y: &[f64], b: &[f64]) -> f64 {
        let mut ay = vec![0.0; a.n];
        a.mul_vec(y, &mut ay);
        let big = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        ay.iter().zip(b).fold(0.0f64, |m, (p, q)| m.max((p - q).abs())) / big
    }

    #[test]
    fn an_indefinite_symmetric_matrix_is_solved_by_lblt() {
        let a = shifted();
        let x: Vec<f64> = (0..a.n).map(|i| ((i * 37) % 11) as f64 - 5.0).collect();
        let mut b = vec![0.0; a.n];
        a.mul_vec(&x, &mut b);
        let mut solver = SparseSolver::new();
        let f = solver.factor(&a, true).expect("factorized");
        assert!(matches!(f, Factor::Lblt(_)), "{f:?}: Cholesky should fail on an indefinite matrix");
        let mut y = b.clone();
        f.solve(&mut y).expect("finite");
        let r = residual(&a, &y, &b);
        assert!(r < 1e-13, "L B L^T solve leaves a residual of {r:e}");
        // LU of the same matrix: a residual as small.
        let mut z = b.clone();
        solver.factor(&a, false).expect("LU").solve(&mut z).expect("finite");
        let r = residual(&a, &z, &b);
        assert!(r < 1e-13, "LU solve leaves a residual of {r:e}");
    }
}
