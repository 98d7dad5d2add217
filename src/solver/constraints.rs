//! Constraint equations with Lagrange multipliers in the explicit step:
//! the RATTLE projections (Andersen 1983; Leimkuhler & Reich 2004, §7.2).
//!
//! With `M z'' = f - G^T lambda` and `g(z) = 0` (bodies' orthonormality and
//! the joints, [`crate::model::joint`]), one step of size `h` is
//!
//! ```text
//! v+  = v + h/2 M^-1 (f(z) - G(z)^T lambda)      z1 = z + h v+     g(z1) = 0
//! v1  = v+ + h/2 M^-1 (f(z1) - G(z1)^T mu)        G(z1) v1 = 0
//! ```
//!
//! The unconstrained half kick and drift are the plain Verlet step's; this
//! module then corrects `z1 -= W nu` and `v+ -= W nu / h` with
//! `W = M^-1 G(z)^T` and `nu` from Newton on `g(z1 - W nu) = 0` (matrix
//! `G(z1) W`), and after the second half kick `v1 -= W1 mu'` with
//! `W1 = M^-1 G(z1)^T`, `(G(z1) W1) mu' = G(z1) v1`. The scheme is
//! symplectic and conserves linear and angular momentum when the
//! constraints do (Leimkuhler & Skeel 1994). `lambda(t1) ~ 2 mu' / h` gives
//! the reactions.
//!
//! The matrices `G W` are dense of the size of the constraint count (not of
//! the system) and `W` has one column per constraint, each a mass solve
//! (O(N) for a plate in the Kronecker form); when every equation is linear
//! `W` and the factorization of `G W` are made once.

use crate::model::joint::Equation;
use faer::linalg::solvers::{FullPivLu, Solve};
use faer::Mat;

/// Newton on the position constraints stops below this violation (metres
/// for points; dimensionless for directions).
pub const POSITION_TOLERANCE: f64 = 1e-11;

/// Newton iterations allowed for the position constraints.
pub const MAX_ITERATIONS: usize = 25;

/// A pivot of `G M^-1 G^T` scaled to a unit diagonal below this marks
/// redundant (or conflicting) constraints.
pub const RANK_TOLERANCE: f64 = 1e-10;

/// The constraints of a system and the work arrays of their projections.
pub struct Constraints {
    /// All equations: bodies' orthonormality first, then the joints'.
    pub equations: Vec<Equation>,
    /// The absolute coordinates at the reference (`z = reference + x`).
    pub reference: Vec<f64>,
    /// Multipliers of the last velocity projection, as `lambda` [N, N m...].
    pub multipliers: Vec<f64>,
    /// Largest residual of a length equation (coincident points) after a
    /// projection so far [m].
    pub max_position_violation: f64,
    /// Largest residual of a direction equation (orthonormal axes,
    /// perpendicular or equal directions) after a projection so far.
    pub max_orientation_violation: f64,
    /// Largest `|G v|` after a velocity projection so far.
    pub max_velocity_violation: f64,
    linear: bool,
    /// `W = M^-1 G^T` (columns) and the factorization of `G W`, kept when
    /// every equation is linear.
    cached: Option<(Vec<Vec<f64>>, FullPivLu<f64>)>,
    z: Vec<f64>,
    grad: Vec<(usize, f64)>,
}

/// Why a projection failed.
pub type ConstraintError = String;

impl Constraints {
    /// The constraints `equations` about `reference`.
    pub fn new(equations: Vec<Equation>, reference: Vec<f64>) -> Self {
        let linear = equations.iter().all(Equation::is_linear);
        let n = reference.len();
        Self {
            multipliers: vec![0.0; equations.len()],
            equations,
            reference,
            max_position_violation: 0.0,
            max_orientation_violation: 0.0,
            max_velocity_violation: 0.0,
            linear,
            cached: None,
            z: vec![0.0; n],
            grad: Vec::new(),
        }
    }

    /// Number of equations.
    pub fn len(&self) -> usize {
        self.equations.len()
    }

    /// `true` if there are none.
    pub fn is_empty(&self) -> bool {
        self.equations.is_empty()
    }

    fn set_z(&mut self, x: &[f64]) {
        for ((z, r), xi) in self.z.iter_mut().zip(&self.reference).zip(x) {
            *z = r + xi;
        }
    }

    /// The residuals `g(reference + x)`.
    pub fn residual(&mut self, x: &[f64]) -> Vec<f64> {
        self.set_z(x);
        self.equations.iter().map(|e| e.value(&self.z)).collect()
    }

    /// Row `k` of `G` at the current `z`, dense into `row` (zeroed first).
    fn row(&mut self, k: usize, row: &mut [f64]) {
        row.fill(0.0);
        self.grad.clear();
        self.equations[k].gradient(&self.z, &mut self.grad);
        for &(i, g) in &self.grad {
            row[i] += g;
        }
    }

    /// `G(z) y` at the current `z`.
    fn mul_g(&mut self, y: &[f64]) -> Vec<f64> {
        (0..self.len())
            .map(|k| {
                self.grad.clear();
                self.equations[k].gradient(&self.z, &mut self.grad);
                self.grad.iter().map(|&(i, g)| g * y[i]).sum()
            })
            .collect()
    }

    /// `W = M^-1 G(z)^T` at the current `z`, by columns.
    fn columns(
        &mut self,
        solve_mass: &mut dyn FnMut(&mut [f64]) -> Result<(), String>,
    ) -> Result<Vec<Vec<f64>>, String> {
        let n = self.z.len();
        let mut w = Vec::with_capacity(self.len());
        for k in 0..self.len() {
            let mut c = vec![0.0; n];
            self.row(k, &mut c);
            solve_mass(&mut c)?;
            w.push(c);
        }
        Ok(w)
    }

    /// `G(z) W` at the current `z`, factorized.
    fn factor(&mut self, w: &[Vec<f64>]) -> FullPivLu<f64> {
        let nc = self.len();
        let mut a = Mat::<f64>::zeros(nc, nc);
        for (j, col) in w.iter().enumerate() {
            let gw = self.mul_g(col);
            for (i, v) in gw.into_iter().enumerate() {
                a[(i, j)] = v;
            }
        }
        a.full_piv_lu()
    }

    /// Which equations make `G M^-1 G^T` at `x` singular: for each
    /// equation that adds nothing to the rank of those before it, its
    /// index. Empty if the constraints are independent. The matrix is
    /// first scaled to a unit diagonal (`A_ij / sqrt(A_ii A_jj)`), so that
    /// the test does not depend on how light a coordinate is (an ANCF twist
    /// has a mass some 1e-8 of a position's).
    pub fn dependent(
        &mut self,
        x: &[f64],
        solve_mass: &mut dyn FnMut(&mut [f64]) -> Result<(), String>,
    ) -> Result<Vec<usize>, String> {
        self.set_z(x);
        let w = self.columns(solve_mass)?;
        let nc = self.len();
        let mut a = Mat::<f64>::zeros(nc, nc);
        for (j, col) in w.iter().enumerate() {
            for (i, v) in self.mul_g(col).into_iter().enumerate() {
                a[(i, j)] = v;
            }
        }
        let scale: Vec<f64> = (0..nc).map(|i| a[(i, i)].abs().sqrt()).collect();
        let mut kept: Vec<usize> = Vec::new();
        let mut out = Vec::new();
        for k in 0..nc {
            if scale[k] <= 0.0 || scale[k].is_nan() {
                out.push(k);
                continue;
            }
            let mut trial = kept.clone();
            trial.push(k);
            let m = trial.len();
            let sub = Mat::<f64>::from_fn(m, m, |ii, jj| {
                let (i, j) = (trial[ii], trial[jj]);
                a[(i, j)] / (scale[i] * scale[j])
            });
            let lu = sub.full_piv_lu();
            let u = lu.U();
            let smallest = (0..m).map(|i| u[(i, i)].abs()).fold(f64::INFINITY, f64::min);
            if smallest <= RANK_TOLERANCE {
                out.push(k);
            } else {
                kept.push(k);
            }
        }
        Ok(out)
    }

    /// Project the drifted positions `x` (and the half-step velocities
    /// `v`, step `h`) onto `g = 0`, with the directions `M^-1 G^T` at the
    /// step's start `x0`.
    pub fn project_positions(
        &mut self,
        x0: &[f64],
        x: &mut [f64],
        v: &mut [f64],
        h: f64,
        solve_mass: &mut dyn FnMut(&mut [f64]) -> Result<(), String>,
    ) -> Result<(), ConstraintError> {
        if self.is_empty() {
            return Ok(());
        }
        let (w, mut lu) = match self.cached.take() {
            Some(c) => c,
            None => {
                self.set_z(x0);
                let w = self.columns(solve_mass)?;
                self.set_z(x);
                let lu = self.factor(&w);
                (w, lu)
            }
        };
        let mut worst = f64::INFINITY;
        for it in 0..=MAX_ITERATIONS {
            let g = self.residual(x);
            worst = g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            if !worst.is_finite() {
                break;
            }
            if worst <= POSITION_TOLERANCE {
                for (e, gi) in self.equations.iter().zip(&g) {
                    let slot =
                        if e.length { &mut self.max_position_violation } else { &mut self.max_orientation_violation };
                    *slot = slot.max(gi.abs());
                }
                if self.linear {
                    self.cached = Some((w, lu));
                }
                return Ok(());
            }
            if it == MAX_ITERATIONS {
                break;
            }
            if it > 0 && !self.linear {
                lu = self.factor(&w);
            }
            let mut rhs = Mat::<f64>::from_fn(g.len(), 1, |i, _| g[i]);
            lu.solve_in_place(rhs.as_mut());
            for (k, col) in w.iter().enumerate() {
                let nu = rhs[(k, 0)];
                if nu == 0.0 {
                    continue;
                }
                for ((xi, vi), c) in x.iter_mut().zip(v.iter_mut()).zip(col) {
                    *xi -= nu * c;
                    *vi -= nu * c / h;
                }
            }
        }
        Err(format!(
            "the joints could not be satisfied: the constraint residual is {worst:.3e} after {MAX_ITERATIONS} Newton iterations (time step too large?)"
        ))
    }

    /// Project the velocities `v` at `x` onto `G v = 0`; the multipliers
    /// become `2 mu' / h` (the reactions at the step's end).
    pub fn project_velocities(
        &mut self,
        x: &[f64],
        v: &mut [f64],
        h: f64,
        solve_mass: &mut dyn FnMut(&mut [f64]) -> Result<(), String>,
    ) -> Result<(), ConstraintError> {
        if self.is_empty() {
            return Ok(());
        }
        self.set_z(x);
        let (w, lu) = match self.cached.take() {
            Some(c) => c,
            None => {
                let w = self.columns(solve_mass)?;
                let lu = self.factor(&w);
                (w, lu)
            }
        };
        let gv = self.mul_g(v);
        let mut rhs = Mat::<f64>::from_fn(gv.len(), 1, |i, _| gv[i]);
        lu.solve_in_place(rhs.as_mut());
        for (k, col) in w.iter().enumerate() {
            let mu = rhs[(k, 0)];
            self.multipliers[k] = 2.0 * mu / h;
            for (vi, c) in v.iter_mut().zip(col) {
                *vi -= mu * c;
            }
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err("the velocity projection onto the joints is not finite (redundant joints?)".into());
        }
        let left = self.mul_g(v).iter().fold(0.0f64, |m, x| m.max(x.abs()));
        self.max_velocity_violation = self.max_velocity_violation.max(left);
        if self.linear {
            self.cached = Some((w, lu));
        }
        Ok(())
    }

    /// The multipliers at `(x, v)` with unconstrained accelerations `a`
    /// (`M^-1 f`): `G M^-1 G^T lambda = G a + gamma`, `gamma = z'^T H z'`
    /// (the equations' constant Hessians), so that `G z'' + gamma = 0`.
    pub fn acceleration_multipliers(
        &mut self,
        x: &[f64],
        v: &[f64],
        a: &[f64],
        solve_mass: &mut dyn FnMut(&mut [f64]) -> Result<(), String>,
    ) -> Result<(), ConstraintError> {
        if self.is_empty() {
            return Ok(());
        }
        self.set_z(x);
        let w = self.columns(solve_mass)?;
        let lu = self.factor(&w);
        let ga = self.mul_g(a);
        let mut rhs = Mat::<f64>::from_fn(ga.len(), 1, |k, _| {
            ga[k] + self.equations[k].bilinear.iter().map(|&(i, j, h)| 2.0 * h * v[i] * v[j]).sum::<f64>()
        });
        lu.solve_in_place(rhs.as_mut());
        for (k, m) in self.multipliers.iter_mut().enumerate() {
            *m = rhs[(k, 0)];
        }
        Ok(())
    }

    /// The residuals `g` and the rows of `G` (sparse, indices may repeat)
    /// at `reference + x`.
    pub fn linearize(&mut self, x: &[f64]) -> (Vec<f64>, Vec<Vec<(usize, f64)>>) {
        self.set_z(x);
        let g = self.equations.iter().map(|e| e.value(&self.z)).collect();
        let rows = self
            .equations
            .iter()
            .map(|e| {
                let mut r = Vec::new();
                e.gradient(&self.z, &mut r);
                r
            })
            .collect();
        (g, rows)
    }

    /// Keep the largest residuals `g` of a converged implicit step and its
    /// `|G v|` (the implicit step holds the positions; velocities follow
    /// to the order of the method).
    pub fn record(&mut self, x: &[f64], v: &[f64]) {
        self.set_z(x);
        for k in 0..self.len() {
            let e = &self.equations[k];
            let g = e.value(&self.z).abs();
            let slot = if e.length { &mut self.max_position_violation } else { &mut self.max_orientation_violation };
            *slot = slot.max(g);
        }
        let gv = self.mul_g(v).iter().fold(0.0f64, |m, x| m.max(x.abs()));
        self.max_velocity_violation = self.max_velocity_violation.max(gv);
    }

    /// `|G v|` largest, at `x` (for the initial projection's report).
    pub fn velocity_violation(&mut self, x: &[f64], v: &[f64]) -> f64 {
        self.set_z(x);
        self.mul_g(v).iter().fold(0.0f64, |m, x| m.max(x.abs()))
    }
}
