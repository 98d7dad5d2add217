//! The dense method: every eigenpair of the pencil, or of its restriction
//! to the joints' null space, by a dense symmetric eigensolver.

use super::{ModalError, Pairs};
use crate::model::SparseTangent;
use faer::linalg::triangular_solve::{solve_lower_triangular_in_place, solve_upper_triangular_in_place};
use faer::{Mat, MatRef, Par, Side};
/// The dense method of [`solve_system`]: the `modes` eigenpairs nearest
/// `sigma` of `(k, m)` (dense, symmetric) on the null space of the rows `rows`.
pub(super) fn dense_on_null_space(
    k: &Mat<f64>,
    m: &Mat<f64>,
    rows: &[Vec<(usize, f64)>],
    sigma: f64,
    modes: usize,
) -> Result<Pairs, ModalError> {
    let n = k.nrows();
    let nc = rows.len();
    let basis = if nc == 0 {
        Mat::<f64>::identity(n, n)
    } else {
        let mut gt = Mat::<f64>::zeros(n, nc);
        for (c, row) in rows.iter().enumerate() {
            for &(i, g) in row {
                gt[(i, c)] += g;
            }
        }
        let qr = gt.col_piv_qr();
        let r = qr.R();
        let big = (0..nc.min(n)).map(|i| r[(i, i)].abs()).fold(0.0f64, f64::max);
        let rank = (0..nc.min(n)).filter(|&i| r[(i, i)].abs() > 1e-10 * big).count();
        let q = qr.compute_Q();
        q.as_ref().subcols(rank, n - rank).to_owned()
    };
    let nr = basis.ncols();
    if nr == 0 {
        return Err(ModalError::Numerical("the joints leave no motion: every coordinate is held".to_string()));
    }
    if modes == 0 || modes > nr {
        return Err(ModalError::Modes { modes, n: nr });
    }
    let kr = basis.transpose() * k * &basis;
    let mr = basis.transpose() * m * &basis;
    let kr = Mat::<f64>::from_fn(nr, nr, |i, j| 0.5 * (kr[(i, j)] + kr[(j, i)]));
    let mr = Mat::<f64>::from_fn(nr, nr, |i, j| 0.5 * (mr[(i, j)] + mr[(j, i)]));
    let pairs = dense_pencil(kr, mr, sigma, modes)?;
    Ok(pairs
        .into_iter()
        .map(|(lambda, y)| {
            let yc = Mat::<f64>::from_fn(nr, 1, |i, _| y[i]);
            let phi = &basis * &yc;
            (lambda, (0..n).map(|i| phi[(i, 0)]).collect())
        })
        .collect())
}

/// Eigenvalues (ascending) and orthonormal eigenvectors of the symmetric
/// matrix `a` (its lower triangle is read): Householder tridiagonalization and
/// the implicit QR algorithm.
///
/// faer's default switches to divide and conquer above 128 rows; in faer 0.24.4
/// that path returned wrong eigenpairs on the M1 matrix `C` (10 x 10 elements,
/// n = 1200: residuals `1e-5 ||C||`, a double eigenvalue split by 3e-4), where
/// the QR algorithm is accurate to `1e-15 ||C||`. The QR path is forced here
/// (about twice as slow).
pub(super) fn symmetric_eigen(a: MatRef<'_, f64>) -> Result<(Vec<f64>, Mat<f64>), ModalError> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::evd::{self, ComputeEigenvectors, SelfAdjointEvdParams};
    let n = a.nrows();
    let mut params: SelfAdjointEvdParams = faer::auto!(f64);
    params.recursion_threshold = usize::MAX;
    let mut u = Mat::zeros(n, n);
    let mut s = faer::diag::Diag::<f64>::zeros(n);
    let mut mem =
        MemBuffer::new(evd::self_adjoint_evd_scratch::<f64>(n, ComputeEigenvectors::Yes, Par::Seq, params.into()));
    evd::self_adjoint_evd(a, s.as_mut(), Some(u.as_mut()), Par::Seq, MemStack::new(&mut mem), params.into())
        .map_err(|e| ModalError::Numerical(format!("the symmetric eigendecomposition failed ({e:?})")))?;
    let sv = s.column_vector();
    Ok(((0..n).map(|i| sv[i]).collect(), u))
}

pub(super) fn to_dense(a: &SparseTangent) -> Mat<f64> {
    to_dense_entries(a.n, &a.entries().collect::<Vec<_>>())
}

/// The dense `n x n` matrix of `(row, column, value)` entries (repeated
/// positions summed).
pub(super) fn to_dense_entries(n: usize, entries: &[(usize, usize, f64)]) -> Mat<f64> {
    let mut d = Mat::zeros(n, n);
    for &(i, j, v) in entries {
        d[(i, j)] += v;
    }
    d
}

/// The dense method on the Jacobi-scaled pencil `S K S`, `S M S`
/// (`S = diag(M)^-1/2`): `S M S = L L^T`, `C = L^-1 S K S L^-T = Y diag(lambda) Y^T`,
/// `phi = S L^-T Y`; the `modes` eigenvalues nearest `sigma`.
///
/// The scaling changes no eigenvalue but matters: the slope and twist
/// coordinates make `M` ill-conditioned (entries scale with powers of the element
/// size), and without it `L^-1` amplifies the round-off of `C` far beyond
/// `eps lambda_max` (measured on M1, 10 x 10: frequency errors of 3e-4 instead of 1e-13).
pub(super) fn dense(k: &SparseTangent, m: &SparseTangent, sigma: f64, modes: usize) -> Result<Pairs, ModalError> {
    dense_pencil(to_dense(k), to_dense(m), sigma, modes)
}

/// [`dense`] on dense matrices `k` (symmetric) and `m` (symmetric positive
/// definite).
pub(super) fn dense_pencil(k: Mat<f64>, m: Mat<f64>, sigma: f64, modes: usize) -> Result<Pairs, ModalError> {
    let n = k.nrows();
    let scale: Vec<f64> = (0..n).map(|c| if m[(c, c)] > 0.0 { 1.0 / m[(c, c)].sqrt() } else { 1.0 }).collect();
    let scaled = |mut d: Mat<f64>| {
        for j in 0..n {
            for i in 0..n {
                d[(i, j)] *= scale[i] * scale[j];
            }
        }
        d
    };
    let llt = scaled(m)
        .llt(Side::Lower)
        .map_err(|e| ModalError::Numerical(format!("the mass matrix is not positive definite ({e:?})")))?;
    let l = llt.L();
    // X = L^-1 K, then C = L^-1 X^T = L^-1 K L^-T (K symmetric).
    let mut x = scaled(k);
    solve_lower_triangular_in_place(l, x.as_mut(), Par::Seq);
    let mut c = x.transpose().to_owned();
    drop(x);
    solve_lower_triangular_in_place(l, c.as_mut(), Par::Seq);
    for j in 0..n {
        for i in j + 1..n {
            let v = 0.5 * (c[(i, j)] + c[(j, i)]);
            c[(i, j)] = v;
            c[(j, i)] = v;
        }
    }
    let (lambda, u) = symmetric_eigen(c.as_ref())?;
    drop(c);
    let mut idx: Vec<usize> = (0..n).collect();
    idx.sort_by(|&a, &b| (lambda[a] - sigma).abs().total_cmp(&(lambda[b] - sigma).abs()));
    idx.truncate(modes);
    let mut y = Mat::zeros(n, modes);
    for (j, &i) in idx.iter().enumerate() {
        y.col_mut(j).copy_from(u.col(i));
    }
    solve_upper_triangular_in_place(l.transpose(), y.as_mut(), Par::Seq);
    Ok(idx
        .iter()
        .enumerate()
        .map(|(j, &i)| (lambda[i], y.col_as_slice(j).iter().zip(&scale).map(|(v, s)| v * s).collect()))
        .collect())
}
