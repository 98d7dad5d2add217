//! The saddle-point systems of constrained problems, assembled, scaled,
//! factorized with reuse and solved in one place for statics,
//! generalized-alpha and modal analysis:
//!
//! ```text
//! [ K   G^T ] [ dx ]   [ b      ]
//! [ G   0   ] [ dl ] = [ -g / c ]
//! ```
//!
//! `K` is the problem's block over its `n` unknowns (the tangent of statics,
//! the iteration matrix and the constraints' Hessian of an implicit step,
//! `K - sigma M` of shift-invert), `G` the constraints' Jacobian (rows from
//! [`crate::solver::constraints::Constraints::linearize`]), `g` their
//! residuals and `c` the factor that turns the position equations into the
//! unknown's units (1 in statics; `h^2 beta (1 - alpha_f)/(1 - alpha_m)` of
//! the acceleration unknown of generalized-alpha, Bottasso, Bauchau &
//! Cardona 2007).
//!
//! The zero block makes the matrix indefinite, so it is factorized by sparse
//! LU with partial pivoting ([`EntryLu`]), whose symbolic analysis is kept
//! while the pattern stays. Pivoting needs comparable entries, and the
//! blocks differ in scale by many orders ([`Scaling`]). A plate alone never
//! comes here: its `K` takes the Cholesky or `L B L^T` path of
//! [`crate::solver::linear::SparseSolver`]. A model of plates with springs
//! (statics) or added forces ([`crate::model::Model::add_producer`]) and no
//! body comes with no constraint rows: their entries leave the pattern of
//! the plates' tangent.

use super::linear::{EntryLu, LinearError};

/// An entry `(row, column, value)` of a sparse matrix; repeated positions
/// are summed.
pub type Entry = (usize, usize, f64);

/// The rows of `G`, sparse (indices may repeat), one per constraint.
pub type Rows = [Vec<(usize, f64)>];

/// How the saddle-point matrix is scaled before it is factorized.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scaling {
    /// The constraint rows and columns times `s`, the largest `|K_ij|`
    /// (1 if `K` is zero); the multipliers come back as `s dl`. For Newton
    /// corrections (statics, generalized-alpha), which correct the
    /// round-off of one solve in the next iteration, and for the modal
    /// projection onto the joints' motions (`K = I`).
    Rows,
    /// Jacobi: the unknowns by `D = |diag K|^-1/2` (ANCF slopes and
    /// positions differ in scale by powers of the element size) and each
    /// row of `G D` to unit length, followed by [`REFINEMENTS`] steps of
    /// iterative refinement. For shift-invert, whose Krylov residuals stall
    /// at the solve's error without them (about 2e-9 on B1's plate, 20 x 20,
    /// hinged by a joint).
    Jacobi,
}

/// Steps of iterative refinement of a solve with [`Scaling::Jacobi`].
pub const REFINEMENTS: usize = 2;

/// A saddle-point matrix, scaled and factorized, ready for solves.
#[derive(Debug)]
pub struct Saddle {
    scaling: Scaling,
    /// Unknowns and constraints.
    n: usize,
    nc: usize,
    /// The scaled matrix (for refinement and regularization).
    entries: Vec<Entry>,
    /// The scaling of the unknowns (empty with [`Scaling::Rows`]: none).
    d: Vec<f64>,
    /// The scaling of each constraint row.
    rows: Vec<f64>,
    /// The largest `|K_ij|` over the entries given (repeated positions
    /// not summed; 1 if all are zero).
    s: f64,
    lu: EntryLu,
    /// Right side, solution, residual and product of a solve.
    work: [Vec<f64>; 4],
}

impl Saddle {
    /// An empty saddle point of the given scaling; [`Saddle::factor`]
    /// fills it.
    pub fn new(scaling: Scaling) -> Self {
        Self {
            scaling,
            n: 0,
            nc: 0,
            entries: Vec::new(),
            d: Vec::new(),
            rows: Vec::new(),
            s: 1.0,
            lu: EntryLu::default(),
            work: Default::default(),
        }
    }

    /// Assemble the matrix of the block `k` (its entries over `n` unknowns,
    /// taken) bordered by the constraint rows `rows`, scale it and
    /// factorize it.
    pub fn factor(&mut self, n: usize, mut k: Vec<Entry>, rows: &Rows) -> Result<(), LinearError> {
        let largest = k.iter().fold(0.0f64, |m, e| m.max(e.2.abs()));
        self.s = if largest > 0.0 { largest } else { 1.0 };
        self.n = n;
        self.nc = rows.len();
        match self.scaling {
            Scaling::Rows => {
                self.d.clear();
                self.rows.clear();
                self.rows.resize(rows.len(), self.s);
                border(n, rows.iter().map(|row| (self.s, row)), |_| 1.0, &mut k);
            }
            Scaling::Jacobi => {
                let mut diag = vec![0.0; n];
                for &(i, j, v) in &k {
                    if i == j {
                        diag[i] += v;
                    }
                }
                self.d = diag.iter().map(|a| if a.abs() > 0.0 { 1.0 / a.abs().sqrt() } else { 1.0 }).collect();
                for e in &mut k {
                    e.2 *= self.d[e.0] * self.d[e.1];
                }
                let d = &self.d;
                self.rows = rows
                    .iter()
                    .map(|row| {
                        let norm = row.iter().map(|&(i, g)| (g * d[i]).powi(2)).sum::<f64>().sqrt();
                        if norm > 0.0 {
                            1.0 / norm
                        } else {
                            1.0
                        }
                    })
                    .collect();
                border(n, self.rows.iter().copied().zip(rows), |i| d[i], &mut k);
            }
        }
        self.entries = k;
        self.lu.factor(n + self.nc, &self.entries)
    }

    /// Add `eps s` to the diagonal of the `K` block of the last
    /// [`Saddle::factor`] and factorize again (each call adds once more): a
    /// mechanism that may turn freely at equilibrium (a pendulum's spin
    /// about its arm) leaves the matrix singular, and a tiny diagonal makes
    /// it regular. It changes the Newton steps, not the solution a Newton
    /// iteration converges to (its residual is exact).
    pub fn regularize(&mut self, eps: f64) -> Result<(), LinearError> {
        if self.entries.is_empty() {
            return Err(LinearError::Factorization("no saddle point assembled to regularize".into()));
        }
        let shift = eps * self.s;
        self.entries.extend((0..self.n).map(|i| (i, i, shift)));
        self.lu.factor(self.n + self.nc, &self.entries)
    }

    /// The largest `|K_ij|` of the last factorization (over the entries
    /// given; 1 if all are zero): the weight of the constraint residuals
    /// against the force residual.
    pub fn scale(&self) -> f64 {
        self.s
    }

    /// Solve with the last factorization: `b` (`n` values) holds the
    /// right side of the unknowns and receives `dx`; the constraint rows'
    /// right side is `-g / c`, or zero if `g` is `None`; `dl` (one value a
    /// constraint) receives the multipliers.
    pub fn solve(&mut self, b: &mut [f64], g: Option<&[f64]>, c: f64, dl: &mut [f64]) -> Result<(), LinearError> {
        let (n, size) = (self.n, self.n + self.nc);
        debug_assert!(b.len() == n && dl.len() == self.nc && g.is_none_or(|g| g.len() == self.nc));
        let [rhs, x, r, ax] = &mut self.work;
        for v in [&mut *rhs, &mut *x, &mut *r, &mut *ax] {
            v.clear();
            v.resize(size, 0.0);
        }
        match self.scaling {
            Scaling::Rows => rhs[..n].copy_from_slice(b),
            Scaling::Jacobi => rhs[..n].iter_mut().zip(&self.d).zip(&*b).for_each(|((o, d), bi)| *o = d * bi),
        }
        if let Some(g) = g {
            for ((o, gk), rk) in rhs[n..].iter_mut().zip(g).zip(&self.rows) {
                *o = -rk * gk / c;
            }
        }
        x.copy_from_slice(rhs);
        self.lu.solve(x)?;
        let refinements = if self.scaling == Scaling::Jacobi { REFINEMENTS } else { 0 };
        for _ in 0..refinements {
            ax.fill(0.0);
            for &(i, j, a) in &self.entries {
                ax[i] += a * x[j];
            }
            for ((ri, bi), ai) in r.iter_mut().zip(&*rhs).zip(&*ax) {
                *ri = bi - ai;
            }
            self.lu.solve(r)?;
            x.iter_mut().zip(&*r).for_each(|(xi, ri)| *xi += ri);
        }
        match self.scaling {
            Scaling::Rows => b.copy_from_slice(&x[..n]),
            Scaling::Jacobi => b.iter_mut().zip(&self.d).zip(&x[..n]).for_each(|((o, d), xi)| *o = d * xi),
        }
        for ((o, rk), xk) in dl.iter_mut().zip(&self.rows).zip(&x[n..]) {
            *o = rk * xk;
        }
        Ok(())
    }

    /// [`Saddle::solve`] for each column of `cols` (`n` rows), with the
    /// constraint rows' right side zero; the multipliers are dropped.
    pub fn solve_columns(&mut self, cols: &mut faer::Mat<f64>) -> Result<(), LinearError> {
        let mut col = vec![0.0; self.n];
        let mut nu = vec![0.0; self.nc];
        for j in 0..cols.ncols() {
            for (i, c) in col.iter_mut().enumerate() {
                *c = cols[(i, j)];
            }
            self.solve(&mut col, None, 1.0, &mut nu)?;
            for (i, c) in col.iter().enumerate() {
                cols[(i, j)] = *c;
            }
        }
        Ok(())
    }
}

/// Append the border of the saddle point to `out`: row `k` of `G`, times
/// its scale and the unknowns' scaling `d(i)`, as row and column `n + k`.
fn border<'r>(
    n: usize,
    rows: impl Iterator<Item = (f64, &'r Vec<(usize, f64)>)>,
    d: impl Fn(usize) -> f64,
    out: &mut Vec<Entry>,
) {
    for (k, (s, row)) in rows.enumerate() {
        for &(i, gi) in row {
            let v = s * gi * d(i);
            out.push((n + k, i, v));
            out.push((i, n + k, v));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `K` = diag(1, 1e6, 4) with one constraint `x0 - 1e-3 x1 = 0`
    /// (columns of very different scale): the solve must satisfy the
    /// equations of the unscaled system to round-off, with either scaling,
    /// and give the multiplier of the closed form.
    #[test]
    fn both_scalings_solve_the_unscaled_system() {
        let k = vec![(0, 0, 1.0), (1, 1, 1e6), (2, 2, 4.0)];
        let rows = vec![vec![(0, 1.0), (1, -1e-3)]];
        let b0 = [1.0, 2.0, 3.0];
        let g = [0.5];
        for scaling in [Scaling::Rows, Scaling::Jacobi] {
            let mut s = Saddle::new(scaling);
            s.factor(3, k.clone(), &rows).unwrap();
            let (mut b, mut dl) = (b0, [0.0]);
            s.solve(&mut b, Some(&g), 2.0, &mut dl).unwrap();
            // K x + G^T l = b, G x = -g / c.
            let res = [b[0] + dl[0] - b0[0], 1e6 * b[1] - 1e-3 * dl[0] - b0[1], 4.0 * b[2] - b0[2]];
            assert!(res.iter().all(|r| r.abs() < 1e-9), "{scaling:?}: {res:?}");
            assert!((b[0] - 1e-3 * b[1] + 0.25).abs() < 1e-15, "{scaling:?}");
            // Closed form: x0 = b0_0 - l, x1 = (b0_1 + 1e-3 l) / 1e6 and
            // x0 - 1e-3 x1 = -0.25 give (1 + 1e-12) l = b0_0 - 1e-9 b0_1 + 0.25.
            let l = (b0[0] - 1e-9 * b0[1] + 0.25) / (1.0 + 1e-12);
            assert!((dl[0] - l).abs() < 1e-12 * l.abs(), "{scaling:?}: {} vs {l}", dl[0]);
        }
    }

    /// A mechanism (a zero pivot in `K` that no constraint holds) is
    /// singular until regularized; then the solve holds the constraint.
    #[test]
    fn regularization_makes_a_free_direction_regular() {
        let k = vec![(0, 0, 2.0), (1, 1, 0.0)];
        let rows = vec![vec![(0, 1.0)]];
        let mut s = Saddle::new(Scaling::Rows);
        let singular = s.factor(2, k, &rows).and_then(|()| s.solve(&mut [1.0, 1.0], None, 1.0, &mut [0.0]));
        assert!(singular.is_err());
        s.regularize(1e-10).unwrap();
        let (mut b, mut dl) = ([1.0, 0.0], [0.0]);
        s.solve(&mut b, None, 1.0, &mut dl).unwrap();
        assert!(b[0].abs() < 1e-15 && (dl[0] - 1.0).abs() < 1e-12, "{b:?} {dl:?}");
    }
}
