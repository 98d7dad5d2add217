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
//! the system) and `W` has one column per constraint, each a mass solve:
//! O(N) for an equation on plate coordinates (the Kronecker form), a 12 x 12
//! block for one on bodies alone, whose column stays on the body's
//! coordinates. A linear equation's column is made once; the others' once
//! per step, at its end, where the velocity projection needs them and the
//! next position projection starts (`G(z_n)`). The position Newton keeps
//! the factorization of `G W` of the step's start unless the residual stops
//! falling by half (a quasi-Newton iteration, as SHAKE's).

use crate::model::joint::{Equation, Joint};
use crate::solver::linear::LinearError;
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

/// The mass solve the projections use: `b <- M^-1 b`; the flag says whether
/// `b` has plate entries (else only the bodies' blocks are solved).
pub type MassSolve<'a> = dyn FnMut(&mut [f64], bool) -> Result<(), LinearError> + 'a;

/// One column `M^-1 g_k^T` of `W`, dense, with where it is not zero.
#[derive(Clone, Debug, Default)]
struct Column {
    dense: Vec<f64>,
    support: Vec<usize>,
    /// Made (and, for a linear equation, good for ever).
    ready: bool,
}

/// A driven revolute's equation: `cos theta_d (u . q) - sin theta_d (u . p)`
/// at the time set ([`crate::model::joint::Joint::drive_equation`]).
#[derive(Clone, Debug)]
pub struct Driven {
    /// Its index among the equations.
    pub index: usize,
    /// The joint it drives.
    pub joint: Joint,
}

/// Tolerance of [`independent_rows`]: a row whose unit-length part not in the
/// span of the rows before it has a squared length below this is dependent.
pub const DEPENDENT_ROW: f64 = 1e-10;

/// The indices (ascending) of the rows among `rows` (sparse, indices may
/// repeat) that are linearly independent of the rows before them, taken in
/// order: a Cholesky factorization of the Gram matrix `A = G G^T` of the rows
/// scaled to unit length (dense of the size of the constraint count, not of
/// the system), which skips a row whose pivot, its squared distance from the
/// span of the rows kept before it, is below [`DEPENDENT_ROW`].
pub fn independent_rows(rows: &[Vec<(usize, f64)>]) -> Vec<usize> {
    let nc = rows.len();
    // Each row summed per index and scaled to unit length.
    let unit: Vec<Vec<(usize, f64)>> = rows
        .iter()
        .map(|row| {
            let mut r = row.clone();
            r.sort_unstable_by_key(|e| e.0);
            let mut merged: Vec<(usize, f64)> = Vec::with_capacity(r.len());
            for (i, v) in r {
                match merged.last_mut() {
                    Some(last) if last.0 == i => last.1 += v,
                    _ => merged.push((i, v)),
                }
            }
            let norm = merged.iter().map(|e| e.1 * e.1).sum::<f64>().sqrt();
            merged.iter().map(|&(i, v)| (i, if norm > 0.0 { v / norm } else { 0.0 })).collect()
        })
        .collect();
    // A = G G^T, accumulated coordinate by coordinate.
    let mut by_coordinate: std::collections::BTreeMap<usize, Vec<(usize, f64)>> = Default::default();
    for (k, row) in unit.iter().enumerate() {
        for &(i, v) in row {
            by_coordinate.entry(i).or_default().push((k, v));
        }
    }
    let mut a = Mat::<f64>::zeros(nc, nc);
    for col in by_coordinate.values() {
        for &(k, u) in col {
            for &(l, w) in col {
                a[(k, l)] += u * w;
            }
        }
    }
    independent_in_order(a, DEPENDENT_ROW)
}

/// The indices (ascending) of the rows of the Gram matrix `a` (symmetric,
/// unit diagonal) independent of the rows before them: a Cholesky
/// factorization in order that skips a row whose pivot (its squared distance
/// from the span of the rows kept before it) is at most `tolerance`.
fn independent_in_order(mut a: Mat<f64>, tolerance: f64) -> Vec<usize> {
    let nc = a.nrows();
    let mut kept = Vec::new();
    for k in 0..nc {
        let d = a[(k, k)];
        if d.is_nan() || d <= tolerance {
            continue;
        }
        kept.push(k);
        let root = d.sqrt();
        let column: Vec<f64> = (k + 1..nc).map(|q| a[(q, k)] / root).collect();
        for (x, q) in (k + 1..nc).enumerate() {
            for (y, r) in (k + 1..nc).enumerate() {
                a[(q, r)] -= column[x] * column[y];
            }
        }
    }
    kept
}

/// The constraints of a system and the work arrays of their projections.
pub struct Constraints {
    /// All equations: bodies' orthonormality first, then the joints'.
    pub equations: Vec<Equation>,
    /// The absolute coordinates at the reference (`z = reference + x`).
    pub reference: Vec<f64>,
    /// Multipliers of the last velocity projection, as `lambda` [N, N m...].
    pub multipliers: Vec<f64>,
    /// Largest residual of a length equation (coincident points) after a
    /// projection so far \[m\].
    pub max_position_violation: f64,
    /// Largest residual of a direction equation (orthonormal axes,
    /// perpendicular or equal directions) after a projection so far.
    pub max_orientation_violation: f64,
    /// Largest `|G v|` after a velocity projection so far.
    pub max_velocity_violation: f64,
    /// Coordinates below this index are the plate's.
    n_plate: usize,
    /// The driven equations, and the time they are set for [s].
    driven: Vec<Driven>,
    time: f64,
    w: Vec<Column>,
    /// The factorization of `G W` in use.
    lu: Option<FullPivLu<f64>>,
    /// `W` was made at the state the next position projection starts from.
    w_at_start: bool,
    z: Vec<f64>,
    grad: Vec<(usize, f64)>,
}

/// Why a projection onto the constraints failed.
#[derive(Debug, thiserror::Error)]
pub enum ConstraintError {
    /// The position projection's Newton iteration did not bring the
    /// residual below [`POSITION_TOLERANCE`].
    #[error("the joints could not be satisfied: the constraint residual is {residual:.3e} after {MAX_ITERATIONS} Newton iterations (time step too large?)")]
    NotSatisfied {
        /// The largest residual left [m or 1].
        residual: f64,
    },
    /// The velocity projection gave non-finite velocities.
    #[error("the velocity projection onto the joints is not finite (redundant joints?)")]
    NotFinite,
    /// The joints named add equations dependent on those before them.
    #[error("the joints leave the system singular: {joints} adds constraints that are redundant with, or conflict with, those before it (joints are taken in file order)")]
    Redundant {
        /// The joints' names, comma-separated.
        joints: String,
    },
    /// A solve with the mass matrix failed.
    #[error(transparent)]
    Mass(#[from] LinearError),
}

impl Default for Constraints {
    /// No equations: a plate alone, whose projections do nothing.
    fn default() -> Self {
        Self::new(Vec::new(), Vec::new(), 0)
    }
}

impl Constraints {
    /// The constraints `equations` about `reference`; the first `n_plate`
    /// coordinates are the plate's.
    pub fn new(equations: Vec<Equation>, reference: Vec<f64>, n_plate: usize) -> Self {
        let n = reference.len();
        let nc = equations.len();
        Self {
            multipliers: vec![0.0; nc],
            equations,
            reference,
            max_position_violation: 0.0,
            max_orientation_violation: 0.0,
            max_velocity_violation: 0.0,
            n_plate,
            driven: Vec::new(),
            time: 0.0,
            w: vec![Column::default(); nc],
            lu: None,
            w_at_start: false,
            z: vec![0.0; n],
            grad: Vec::new(),
        }
    }

    /// With the driven equations `driven` (set for t = 0).
    pub fn with_drives(mut self, driven: Vec<Driven>) -> Self {
        self.driven = driven;
        self.set_time(0.0);
        self
    }

    /// Set the driven equations for time `t` \[s\].
    pub fn set_time(&mut self, t: f64) {
        if self.driven.is_empty() || (t == self.time && self.w.iter().all(|c| c.ready)) {
            self.time = t;
            return;
        }
        self.time = t;
        for d in &self.driven {
            if let Some(e) = d.joint.drive_equation(t) {
                self.equations[d.index] = e;
                self.w[d.index].ready = false;
            }
        }
        self.lu = None;
    }

    /// `(index, g_t, g'' extra)` of the driven equations at the current `z`
    /// and velocities `v` (see [`crate::model::joint::Joint::drive_rates`]).
    fn drive_rates(&self, v: &[f64]) -> Vec<(usize, f64, f64)> {
        self.driven
            .iter()
            .filter_map(|d| d.joint.drive_rates(&self.z, v, self.time).map(|(gt, extra)| (d.index, gt, extra)))
            .collect()
    }

    /// The power the drives put in, `sum lambda_d g_t,d` \[W\], at `(x, v)`
    /// with the multipliers in [`Constraints::multipliers`].
    pub fn driver_power(&mut self, x: &[f64], v: &[f64]) -> f64 {
        if self.driven.is_empty() {
            return 0.0;
        }
        self.set_z(x);
        self.drive_rates(v).iter().map(|&(k, gt, _)| self.multipliers[k] * gt).sum()
    }

    /// The drive torque about its axis on side a of each driven joint
    /// `(joint name, torque)` at `x` [N m].
    pub fn drive_torques(&mut self, x: &[f64]) -> Vec<(String, f64)> {
        self.set_z(x);
        self.driven
            .iter()
            .filter_map(|d| {
                d.joint
                    .drive_torque(&self.z, self.multipliers[d.index], self.time)
                    .map(|m| (d.joint.spec.name.clone(), m))
            })
            .collect()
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

    /// Make the columns of `W = M^-1 G(z)^T` at the current `z` that need it
    /// (all at first; then those of nonlinear equations).
    fn update_columns(&mut self, solve: &mut MassSolve) -> Result<(), ConstraintError> {
        let n = self.z.len();
        for k in 0..self.len() {
            if self.w[k].ready && self.equations[k].is_linear() {
                continue;
            }
            self.grad.clear();
            self.equations[k].gradient(&self.z, &mut self.grad);
            let col = &mut self.w[k];
            col.dense.resize(n, 0.0);
            for &i in &col.support {
                col.dense[i] = 0.0;
            }
            col.support.clear();
            for &(i, g) in &self.grad {
                col.dense[i] += g;
            }
            let plate = self.grad.iter().any(|&(i, _)| i < self.n_plate);
            solve(&mut col.dense, plate)?;
            if plate {
                col.support.extend((0..n).filter(|&i| col.dense[i] != 0.0));
            } else {
                // A body's block stays a body's block.
                let mut blocks: Vec<usize> = self.grad.iter().map(|&(i, _)| (i - self.n_plate) / 12).collect();
                blocks.sort_unstable();
                blocks.dedup();
                for b in blocks {
                    col.support.extend(self.n_plate + 12 * b..self.n_plate + 12 * (b + 1));
                }
            }
            col.ready = true;
        }
        self.lu = None;
        Ok(())
    }

    /// `G(z) W` at the current `z`, dense.
    fn schur(&mut self) -> Mat<f64> {
        let nc = self.len();
        let mut a = Mat::<f64>::zeros(nc, nc);
        for i in 0..nc {
            self.grad.clear();
            self.equations[i].gradient(&self.z, &mut self.grad);
            for j in 0..nc {
                let col = &self.w[j].dense;
                a[(i, j)] = self.grad.iter().map(|&(k, g)| g * col[k]).sum();
            }
        }
        a
    }

    /// Factorize `G(z) W` at the current `z` unless a factorization is in use.
    fn ensure_lu(&mut self) {
        if self.lu.is_none() {
            self.lu = Some(self.schur().full_piv_lu());
        }
    }

    /// `(G W)^-1 rhs` with the factorization in use.
    fn solve_schur(&self, rhs: &[f64]) -> Vec<f64> {
        let mut m = Mat::<f64>::from_fn(rhs.len(), 1, |i, _| rhs[i]);
        self.lu.as_ref().expect("factorized").solve_in_place(m.as_mut());
        (0..rhs.len()).map(|i| m[(i, 0)]).collect()
    }

    /// `y -= sum_k c_k W_k` (and `y2 -= s sum_k c_k W_k`).
    fn subtract(&self, coef: &[f64], y: &mut [f64], mut y2: Option<(&mut [f64], f64)>) {
        for (col, &c) in self.w.iter().zip(coef) {
            if c == 0.0 {
                continue;
            }
            for &i in &col.support {
                let d = c * col.dense[i];
                y[i] -= d;
                if let Some((y2, s)) = y2.as_mut() {
                    y2[i] -= *s * d;
                }
            }
        }
    }

    /// Which equations make `G M^-1 G^T` at `x` singular: for each
    /// equation that adds nothing to the rank of those before it, its
    /// index. Empty if the constraints are independent. The matrix is
    /// first scaled to a unit diagonal (`A_ij / sqrt(A_ii A_jj)`), so that
    /// the test does not depend on how light a coordinate is (an ANCF twist
    /// has a mass some 1e-8 of a position's), then factorized in order
    /// (`independent_in_order`, tolerance [`RANK_TOLERANCE`]), as
    /// [`independent_rows`] does with `G G^T`.
    pub fn dependent(&mut self, x: &[f64], solve: &mut MassSolve) -> Result<Vec<usize>, ConstraintError> {
        self.set_z(x);
        self.update_columns(solve)?;
        let a = self.schur();
        let nc = self.len();
        let scale: Vec<f64> = (0..nc).map(|i| a[(i, i)].abs().sqrt()).collect();
        let usable = |i: usize| scale[i] > 0.0 && scale[i].is_finite();
        // Scaled to a unit diagonal; a row without a usable scale gets a
        // zero diagonal, and so counts as dependent.
        let unit = Mat::<f64>::from_fn(nc, nc, |i, j| {
            if usable(i) && usable(j) {
                0.5 * (a[(i, j)] + a[(j, i)]) / (scale[i] * scale[j])
            } else {
                0.0
            }
        });
        let kept = independent_in_order(unit, RANK_TOLERANCE);
        Ok((0..nc).filter(|k| kept.binary_search(k).is_err()).collect())
    }

    /// Forget the directions kept for the next position projection (a
    /// rolled-back step: they belong to the rejected state); the next
    /// projection makes them at its start, as after a resume.
    pub fn forget_start(&mut self) {
        self.w_at_start = false;
    }

    /// Project the positions `x` drifted from `x0` at `t0` (and the
    /// half-step velocities `v`, step `h`) onto `g(., t1) = 0`, with the
    /// directions `M^-1 G^T` at the step's start. The directions and the
    /// factorization of `G W` there are those the velocity projection at the
    /// end of the previous step left; a run resumed from a checkpoint has
    /// neither and makes them here the same way, so that it takes the same
    /// iterates as the run that wrote the checkpoint.
    #[allow(clippy::too_many_arguments)]
    pub fn project_positions(
        &mut self,
        x0: &[f64],
        x: &mut [f64],
        v: &mut [f64],
        h: f64,
        (t0, t1): (f64, f64),
        solve: &mut MassSolve,
    ) -> Result<(), ConstraintError> {
        if self.is_empty() {
            return Ok(());
        }
        if !self.w_at_start {
            self.set_time(t0);
            self.set_z(x0);
            self.update_columns(solve)?;
            self.ensure_lu();
        }
        self.set_time(t1);
        self.w_at_start = false;
        let mut worst = f64::INFINITY;
        let mut last = f64::INFINITY;
        for it in 0..=MAX_ITERATIONS {
            let g = self.residual(x);
            worst = g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            if !worst.is_finite() {
                break;
            }
            if worst <= POSITION_TOLERANCE {
                self.note_violations(&g);
                return Ok(());
            }
            if it == MAX_ITERATIONS {
                break;
            }
            // A stale factorization that no longer halves the residual is
            // redone here (z is at x).
            if worst > 0.5 * last {
                self.lu = None;
            }
            last = worst;
            self.ensure_lu();
            let nu = self.solve_schur(&g);
            self.subtract(&nu, x, Some((v, 1.0 / h)));
        }
        Err(ConstraintError::NotSatisfied { residual: worst })
    }

    /// Project the velocities `v` at `x` onto `G v = 0`; the multipliers
    /// become `2 mu' / h` (the reactions at the step's end).
    pub fn project_velocities(
        &mut self,
        x: &[f64],
        v: &mut [f64],
        h: f64,
        solve: &mut MassSolve,
    ) -> Result<(), ConstraintError> {
        if self.is_empty() {
            return Ok(());
        }
        self.set_z(x);
        let all_linear = self.driven.is_empty() && self.equations.iter().all(Equation::is_linear);
        if !(all_linear && self.lu.is_some() && self.w.iter().all(|c| c.ready)) {
            self.update_columns(solve)?;
            self.ensure_lu();
        }
        let mut gv = self.mul_g(v);
        for (k, gt, _) in self.drive_rates(v) {
            gv[k] += gt;
        }
        let mu = self.solve_schur(&gv);
        self.subtract(&mu, v, None);
        for (m, u) in self.multipliers.iter_mut().zip(&mu) {
            *m = 2.0 * u / h;
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err(ConstraintError::NotFinite);
        }
        let left = self.velocity_residual(v);
        self.max_velocity_violation = self.max_velocity_violation.max(left);
        self.w_at_start = true;
        Ok(())
    }

    /// `true` if some equations are driven (depend on time).
    pub fn has_drives(&self) -> bool {
        !self.driven.is_empty()
    }

    /// `v` at `x` projected onto `G v + g_t = 0` with the equations at
    /// the current time and each driven equation's `g_t` taken at the rate
    /// `rate(joint)` [rad/s] ([`Joint::drive_rate_term`]): the velocities of
    /// least kinetic energy that turn the drives at those rates. The
    /// multipliers, the recorded violations and the time stay as they were.
    pub fn velocities_at_rates(
        &mut self,
        x: &[f64],
        v: &mut [f64],
        rate: &dyn Fn(&Joint) -> f64,
        solve: &mut MassSolve,
    ) -> Result<(), ConstraintError> {
        if self.is_empty() {
            return Ok(());
        }
        self.set_z(x);
        self.update_columns(solve)?;
        self.ensure_lu();
        let mut gv = self.mul_g(v);
        for d in &self.driven {
            if let Some(gt) = d.joint.drive_rate_term(&self.z, self.time, rate(&d.joint)) {
                gv[d.index] += gt;
            }
        }
        let mu = self.solve_schur(&gv);
        self.subtract(&mu, v, None);
        if v.iter().all(|x| x.is_finite()) {
            Ok(())
        } else {
            Err(ConstraintError::NotFinite)
        }
    }

    /// The multipliers at `(x, v)` with unconstrained accelerations `a`
    /// (`M^-1 f`): `G M^-1 G^T lambda = G a + gamma`, `gamma = z'^T g''(z) z'`
    /// ([`Equation::curvature`]), so that `G z'' + gamma = 0`.
    pub fn acceleration_multipliers(
        &mut self,
        x: &[f64],
        v: &[f64],
        a: &[f64],
        solve: &mut MassSolve,
    ) -> Result<(), ConstraintError> {
        if self.is_empty() {
            return Ok(());
        }
        self.set_z(x);
        self.update_columns(solve)?;
        self.ensure_lu();
        let ga = self.mul_g(a);
        let mut rhs: Vec<f64> = (0..ga.len()).map(|k| ga[k] + self.equations[k].curvature(&self.z, v)).collect();
        for (k, _, extra) in self.drive_rates(v) {
            rhs[k] += extra;
        }
        self.multipliers = self.solve_schur(&rhs);
        self.w_at_start = true;
        Ok(())
    }

    /// Append `scale lambda . g''` (the equations' Hessians at the `z` of the
    /// last [`Constraints::linearize`], weighted by their multipliers
    /// `lambda`) to `out` as `(row, column, value)` entries, both triangles.
    pub fn hessian_entries(&self, lambda: &[f64], scale: f64, out: &mut Vec<(usize, usize, f64)>) {
        for (e, l) in self.equations.iter().zip(lambda) {
            e.hessian_entries(&self.z, scale * l, out);
        }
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
        let g = self.residual(x);
        self.note_violations(&g);
        let gv = self.velocity_residual(v);
        self.max_velocity_violation = self.max_velocity_violation.max(gv);
    }

    /// Keep the largest residuals `g`, lengths and directions apart.
    fn note_violations(&mut self, g: &[f64]) {
        for (e, gi) in self.equations.iter().zip(g) {
            let slot = if e.length { &mut self.max_position_violation } else { &mut self.max_orientation_violation };
            *slot = slot.max(gi.abs());
        }
    }

    /// `max |G v + g_t|` at the current `z`.
    fn velocity_residual(&mut self, v: &[f64]) -> f64 {
        let mut gv = self.mul_g(v);
        for (k, gt, _) in self.drive_rates(v) {
            gv[k] += gt;
        }
        gv.iter().fold(0.0f64, |m, x| m.max(x.abs()))
    }
}
