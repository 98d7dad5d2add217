//! The sparse shift-invert block Krylov iteration and its shifted solves.

/// Shift-invert block size for `modes` wanted of `n`: `modes + max(modes/2, 6)`,
use super::dense::symmetric_eigen;
use super::{ModalError, ModalOptions, Pairs, BLOCKS, RESHIFT_RESIDUAL};
use crate::model::SparseTangent;
use crate::solver::linear::{Factor, SparseSolver};
use crate::solver::saddle::{Saddle, Scaling};
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::{Col, Mat, Par, Side};
/// at most `n` (more than the six rigid-body modes, so that a multiple
/// eigenvalue is found with its whole eigenspace).
pub(super) fn block_size(modes: usize, n: usize) -> usize {
    (modes + (modes / 2).max(6)).min(n)
}

/// What the shift-invert iteration returns: the pairs, the shift finally
/// used, the cycles and the solves.
pub(super) struct ShiftInvertResult {
    pub(super) pairs: Pairs,
    pub(super) sigma: f64,
    pub(super) cycles: usize,
    pub(super) solves: usize,
}

/// A small deterministic generator for start vectors (xorshift64*).
pub(super) struct Rng(u64);

impl Rng {
    pub(super) fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let v = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (v >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }

    pub(super) fn fill(&mut self, v: &mut [f64]) {
        v.iter_mut().for_each(|x| *x = self.next());
    }
}

/// A symmetric sparse matrix without its exact zeros, for fast products:
/// the mass matrix `M = m (x) I3` fills only a third of the tangent's pattern
/// (no coupling between the X, Y and Z components).
pub(super) struct Symmetric {
    pub(super) col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
}

impl Symmetric {
    /// The non-zero entries of `a`.
    pub(super) fn new(a: &SparseTangent) -> Self {
        let mut col_ptr = Vec::with_capacity(a.n + 1);
        let (mut row_idx, mut values) = (Vec::new(), Vec::new());
        col_ptr.push(0);
        for c in 0..a.n {
            for p in a.col_ptr[c]..a.col_ptr[c + 1] {
                if a.values[p] != 0.0 {
                    row_idx.push(a.row_idx[p]);
                    values.push(a.values[p]);
                }
            }
            col_ptr.push(row_idx.len());
        }
        Self { col_ptr, row_idx, values }
    }

    /// The symmetric `n x n` matrix of `(row, column, value)` entries
    /// (repeated positions summed; both triangles given).
    pub(super) fn from_entries(n: usize, entries: &[(usize, usize, f64)]) -> Self {
        let mut sorted: Vec<(usize, usize, f64)> = entries.iter().map(|&(i, j, v)| (j, i, v)).collect();
        sorted.sort_unstable_by_key(|a| (a.0, a.1));
        let mut col_ptr = vec![0; n + 1];
        let (mut row_idx, mut values): (Vec<usize>, Vec<f64>) = (Vec::new(), Vec::new());
        let mut last: Option<(usize, usize)> = None;
        for (c, r, v) in sorted {
            if last == Some((c, r)) {
                *values.last_mut().expect("an entry") += v;
            } else {
                row_idx.push(r);
                values.push(v);
                col_ptr[c + 1] += 1;
                last = Some((c, r));
            }
        }
        for c in 0..n {
            col_ptr[c + 1] += col_ptr[c];
        }
        Self { col_ptr, row_idx, values }
    }

    /// The diagonal.
    pub(super) fn diagonal(&self) -> Vec<f64> {
        (0..self.col_ptr.len() - 1)
            .map(|c| {
                let (a, b) = (self.col_ptr[c], self.col_ptr[c + 1]);
                self.row_idx[a..b].iter().zip(&self.values[a..b]).filter(|(r, _)| **r == c).map(|(_, v)| v).sum()
            })
            .collect()
    }

    /// `y = A x`, as `y_c = sum_r A_rc x_r` (column `c` is row `c`).
    pub(super) fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        for (c, yc) in y.iter_mut().enumerate() {
            let (a, b) = (self.col_ptr[c], self.col_ptr[c + 1]);
            *yc = self.row_idx[a..b].iter().zip(&self.values[a..b]).map(|(r, v)| v * x[*r]).sum();
        }
    }
}

/// `sqrt(x^T M x)`, with `mx` as work space.
pub(super) fn m_norm(m: &Symmetric, x: &[f64], mx: &mut [f64]) -> f64 {
    m.mul_vec(x, mx);
    x.iter().zip(mx.iter()).map(|(a, b)| a * b).sum::<f64>().max(0.0).sqrt()
}

/// A block of `M`-orthonormal vectors `V` with their `M`-images `M V` and
/// operator images `A V`, `A = (K - sigma M)^-1 M`.
pub(super) struct Basis {
    v: Mat<f64>,
    mv: Mat<f64>,
    w: Mat<f64>,
}

impl Basis {
    pub(super) fn new(n: usize, k: usize) -> Self {
        Self { v: Mat::zeros(n, k), mv: Mat::zeros(n, k), w: Mat::zeros(n, k) }
    }

    /// `M`-orthonormalize column `j` of `v` against columns `0..j` (two
    /// classical Gram–Schmidt passes with the stored `M V`: `c = (M V)^T v_j`,
    /// `v_j -= V c`) and store `M v_j` (the only product with `M`); `false` if
    /// `v_j` is numerically dependent on the earlier columns.
    pub(super) fn orthonormalize(&mut self, j: usize, m: &Symmetric) -> bool {
        let mut removed = 0.0;
        for _ in 0..2 {
            let coef: Col<f64> = self.mv.subcols(0, j).transpose() * self.v.col(j);
            let proj: Col<f64> = self.v.subcols(0, j) * &coef;
            for (x, p) in self.v.col_as_slice_mut(j).iter_mut().zip(proj.iter()) {
                *x -= p;
            }
            removed += coef.iter().map(|c| c * c).sum::<f64>();
        }
        let (vj, mvj) = (self.v.col_as_slice(j).to_vec(), self.mv.col_as_slice_mut(j));
        m.mul_vec(&vj, mvj);
        let left = vj.iter().zip(mvj.iter()).map(|(a, b)| a * b).sum::<f64>();
        // ||v_j||_M^2 before = removed + left (Pythagoras, V M-orthonormal).
        if !(left.is_finite() && left > 0.0 && left > 1e-20 * (removed + left)) {
            return false;
        }
        let norm = left.sqrt();
        self.v.col_as_slice_mut(j).iter_mut().for_each(|x| *x /= norm);
        self.mv.col_as_slice_mut(j).iter_mut().for_each(|x| *x /= norm);
        true
    }

    /// `w_j = A_sigma^-1 (M v_j)` for the columns `start..start + count`.
    pub(super) fn images(&mut self, op: &mut dyn ShiftedSolve, start: usize, count: usize) -> Result<(), ModalError> {
        let mut rhs = self.mv.subcols(start, count).to_owned();
        op.solve(&mut rhs)?;
        self.w.subcols_mut(start, count).copy_from(&rhs);
        Ok(())
    }

    /// Fill column `j` of `v` with a random vector in the operator's range:
    /// random entries, mapped by `A_sigma^-1 M` when the range is the joints'
    /// motions (so that the basis stays in it); the solves spent.
    pub(super) fn random(
        &mut self,
        j: usize,
        rng: &mut Rng,
        m: &Symmetric,
        op: &mut dyn ShiftedSolve,
    ) -> Result<usize, ModalError> {
        rng.fill(self.v.col_as_slice_mut(j));
        if !op.constrained() {
            return Ok(0);
        }
        let n = self.v.nrows();
        let mut mv = Mat::<f64>::zeros(n, 1);
        m.mul_vec(self.v.col_as_slice(j), mv.col_as_slice_mut(0));
        op.solve(&mut mv)?;
        self.v.col_mut(j).copy_from(mv.col(0));
        Ok(1)
    }

    /// The start block, columns `0..b`: random, `M`-orthonormal, with their
    /// images; the solves spent.
    fn start(
        &mut self,
        b: usize,
        rng: &mut Rng,
        m: &Symmetric,
        op: &mut dyn ShiftedSolve,
    ) -> Result<usize, ModalError> {
        let mut solves = 0;
        for j in 0..b {
            let mut tries = 0;
            loop {
                solves += self.random(j, rng, m, op)?;
                if self.orthonormalize(j, m) {
                    break;
                }
                tries += 1;
                if tries > 10 {
                    return Err(ModalError::Numerical("could not build an M-orthonormal start block".to_string()));
                }
            }
        }
        self.images(op, 0, b)?;
        Ok(solves + b)
    }

    /// Grow the block Krylov basis from its first block (of `b` columns) up
    /// to `kmax` columns: each new block is the `M`-orthonormalized image of
    /// the previous one. Returns the columns filled and the solves spent.
    fn grow(
        &mut self,
        b: usize,
        kmax: usize,
        rng: &mut Rng,
        m: &Symmetric,
        op: &mut dyn ShiftedSolve,
    ) -> Result<(usize, usize), ModalError> {
        let (mut filled, mut solves) = (b, 0);
        while filled < kmax {
            let blk = b.min(kmax - filled);
            let src = filled - b;
            let mut added = 0;
            for t in 0..blk {
                let col = filled + added;
                let image = self.w.col(src + t).to_owned();
                self.v.col_mut(col).copy_from(&image);
                let mut tries = 0;
                while !self.orthonormalize(col, m) {
                    // A dependent image (an invariant subspace was found):
                    // replace it by a fresh random direction.
                    tries += 1;
                    if tries > 10 {
                        break;
                    }
                    solves += self.random(col, rng, m, op)?;
                }
                if tries <= 10 {
                    added += 1;
                }
            }
            if added == 0 {
                break;
            }
            self.images(op, filled, added)?;
            solves += added;
            filled += added;
        }
        Ok((filled, solves))
    }
}

/// The linear solve of the shift-invert iteration, `y <- A_sigma^-1 y`: with
/// `A_sigma = K - sigma M` on a plate without joints ([`Shifted`]), and the
/// constrained inverse (the `x` block of the inverse of the saddle-point
/// matrix) with them ([`Constrained`]).
pub(super) trait ShiftedSolve {
    /// Factorize for the shift `sigma` [rad^2/s^2].
    fn factor(&mut self, sigma: f64) -> Result<(), ModalError>;
    /// `rhs <- A_sigma^-1 rhs`, column by column, with the last factorization.
    fn solve(&mut self, rhs: &mut Mat<f64>) -> Result<(), ModalError>;
    /// `true` if the operator's range is a subspace (the motions the joints
    /// allow), into which start vectors must be mapped.
    fn constrained(&self) -> bool;
}

/// `K - sigma M` of one sparsity pattern, by the sparse symmetric solver.
pub(super) struct Shifted<'a> {
    k: &'a SparseTangent,
    m: &'a SparseTangent,
    solver: SparseSolver,
    factor: Option<Factor>,
}

impl<'a> Shifted<'a> {
    /// The shifted solve of `K - sigma M` for `k` and `m` of one pattern.
    pub(super) fn new(k: &'a SparseTangent, m: &'a SparseTangent) -> Self {
        Self { k, m, solver: SparseSolver::new(), factor: None }
    }
}

impl ShiftedSolve for Shifted<'_> {
    fn factor(&mut self, sigma: f64) -> Result<(), ModalError> {
        let mut shifted = self.k.clone();
        for (a, mv) in shifted.values.iter_mut().zip(&self.m.values) {
            *a -= sigma * mv;
        }
        self.factor = Some(self.solver.factor(&shifted, true)?);
        Ok(())
    }

    fn solve(&mut self, rhs: &mut Mat<f64>) -> Result<(), ModalError> {
        Ok(self.factor.as_ref().expect("factorized before solving").solve_columns(rhs.as_mut())?)
    }

    fn constrained(&self) -> bool {
        false
    }
}

/// The constrained eigenproblem's shifted solve,
///
/// ```text
/// [ K - sigma M   G^T ] [ x  ]   [ y ]
/// [ G             0   ] [ nu ] = [ 0 ]
/// ```
///
/// by [`Saddle`] with [`Scaling::Jacobi`]: `x` is the constrained inverse
/// applied to `y`, with `G x = 0`.
pub(super) struct Constrained<'a> {
    n: usize,
    k: &'a [(usize, usize, f64)],
    m: &'a [(usize, usize, f64)],
    rows: &'a [Vec<(usize, f64)>],
    saddle: Saddle,
}

impl<'a> Constrained<'a> {
    pub(super) fn new(
        n: usize,
        k: &'a [(usize, usize, f64)],
        m: &'a [(usize, usize, f64)],
        rows: &'a [Vec<(usize, f64)>],
    ) -> Self {
        Self { n, k, m, rows, saddle: Saddle::new(Scaling::Jacobi) }
    }
}

impl ShiftedSolve for Constrained<'_> {
    fn factor(&mut self, sigma: f64) -> Result<(), ModalError> {
        let mut entries: Vec<(usize, usize, f64)> = Vec::with_capacity(self.k.len() + self.m.len());
        entries.extend(self.k.iter().copied());
        entries.extend(self.m.iter().map(|&(i, j, v)| (i, j, -sigma * v)));
        self.saddle.factor(self.n, entries, self.rows).map_err(|e| {
            ModalError::Numerical(format!(
                "shift-invert: the saddle-point matrix of K - sigma M and the joints: {e}; \
                 if the shift is an eigenvalue, choose another"
            ))
        })
    }

    fn solve(&mut self, rhs: &mut Mat<f64>) -> Result<(), ModalError> {
        Ok(self.saddle.solve_columns(rhs)?)
    }

    fn constrained(&self) -> bool {
        true
    }
}

/// The shift-invert block Krylov iteration (module docs); the `modes`
/// eigenpairs nearest `sigma` (re-placed once when it is the default), the
/// shift used, the cycles and the solves spent.
///
/// `op` is the shifted solve, `m` the mass matrix (of `n` rows) and `dim` the
/// dimension of the space the modes live in (`n`, or `n` less the
/// constraints).
pub(super) fn shift_invert(
    op: &mut dyn ShiftedSolve,
    m: &Symmetric,
    dim: usize,
    sigma: f64,
    opts: &ModalOptions,
) -> Result<ShiftInvertResult, ModalError> {
    let n = m.col_ptr.len() - 1;
    let nev = opts.modes;
    let b = block_size(nev, dim);
    let kmax = (BLOCKS * b).min(dim);
    let mut sigma = sigma;
    op.factor(sigma)?;
    // The default shift may be re-placed once, closer to the wanted spectrum.
    let mut may_reshift = opts.shift.is_none();
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut solves = 0;
    let mut basis = Basis::new(n, kmax);
    solves += basis.start(b, &mut rng, m, op)?;
    let mut last_residual = f64::INFINITY;
    let mut last_converged = 0;
    let mut mx = vec![0.0; n];
    for cycle in 1..=opts.max_cycles {
        let (filled, spent) = basis.grow(b, kmax, &mut rng, m, op)?;
        solves += spent;
        let v = basis.v.subcols(0, filled);
        let mv = basis.mv.subcols(0, filled);
        let w = basis.w.subcols(0, filled);
        // Rayleigh–Ritz: T = V^T M A V = (M V)^T W, symmetrized.
        let mut t: Mat<f64> = mv.transpose() * w;
        for j in 0..filled {
            for i in j + 1..filled {
                let s = 0.5 * (t[(i, j)] + t[(j, i)]);
                t[(i, j)] = s;
                t[(j, i)] = s;
            }
        }
        let (s, u) = symmetric_eigen(t.as_ref())?;
        let mut order: Vec<usize> = (0..filled).collect();
        order.sort_by(|&a, &c| s[c].abs().total_cmp(&s[a].abs()));
        order.truncate(b);
        let theta: Vec<f64> = order.iter().map(|&i| s[i]).collect();
        let mut y = Mat::zeros(filled, b);
        for (j, &i) in order.iter().enumerate() {
            y.col_mut(j).copy_from(u.col(i));
        }
        let x: Mat<f64> = v * &y;
        let ax: Mat<f64> = w * &y;
        // Residuals of the wanted pairs: ||A x - theta x||_M / |theta|.
        let mut r = vec![0.0; n];
        let mut worst = 0.0f64;
        let mut converged = 0;
        for j in 0..nev {
            for ((ri, a), xi) in r.iter_mut().zip(ax.col_as_slice(j)).zip(x.col_as_slice(j)) {
                *ri = a - theta[j] * xi;
            }
            let res = m_norm(m, &r, &mut mx) / theta[j].abs();
            worst = worst.max(res);
            if res <= opts.tolerance {
                converged += 1;
            }
        }
        if opts.verbose {
            eprintln!(
                "  modal cycle {cycle}: basis {filled}, {converged} of {nev} converged, largest residual {worst:.3e}"
            );
        }
        if converged == nev || filled == dim {
            let pairs = (0..nev).map(|j| (sigma + 1.0 / theta[j], x.col_as_slice(j).to_vec())).collect();
            return Ok(ShiftInvertResult { pairs, sigma, cycles: cycle, solves });
        }
        last_residual = worst;
        last_converged = converged;
        let mut mxb: Mat<f64> = mv * &y;
        let (mut x, mut ax) = (x, ax);
        // Restart from the Ritz vectors, re-M-orthonormalized by Cholesky QR
        // (X <- X R^-1, and the same for M X and A X, keeps the images exact).
        let g: Mat<f64> = x.transpose() * &mxb;
        if let Ok(llt) = g.llt(Side::Lower) {
            let l = llt.L();
            for a in [&mut x, &mut mxb, &mut ax] {
                let mut at = a.transpose().to_owned();
                solve_lower_triangular_in_place(l, at.as_mut(), Par::Seq);
                *a = at.transpose().to_owned();
            }
        }
        basis.v.subcols_mut(0, b).copy_from(&x);
        basis.mv.subcols_mut(0, b).copy_from(&mxb);
        basis.w.subcols_mut(0, b).copy_from(&ax);
        // The images are accurate to about eps max|theta| = eps / |sigma - lambda_nearest|,
        // so relative to the farthest wanted theta the residual cannot fall below
        // about eps |lambda_w - sigma| / |sigma|: far too high when the default shift
        // (1e-9 of the eigenvalue scale) lies very close to zero compared with the
        // wanted eigenvalues. Once they are known roughly, the default shift moves
        // once to -1e-3 max |lambda_wanted| (that floor becomes about 1e3 eps).
        if may_reshift && worst <= RESHIFT_RESIDUAL {
            may_reshift = false;
            let farthest = theta[..nev].iter().map(|t| (sigma + 1.0 / t).abs()).fold(0.0f64, f64::max);
            if sigma.abs() < 1e-4 * farthest {
                sigma = -1e-3 * farthest;
                op.factor(sigma)?;
                if opts.verbose {
                    eprintln!("  modal: shift moved to {sigma:.6e} (1e-3 of the farthest wanted eigenvalue)");
                }
                basis.images(op, 0, b)?;
                solves += b;
            }
        }
    }
    Err(ModalError::NoConvergence {
        cycles: opts.max_cycles,
        converged: last_converged,
        modes: nev,
        residual: last_residual,
    })
}
