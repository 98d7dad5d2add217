//! Implicit generalized-alpha (Chung & Hulbert 1993, in the form of Arnold
//! & Brüls 2007 with an acceleration-like variable `a`), with Newton on the
//! consistent tangent:
//!
//! ```text
//! x_{n+1} = x_n + h v_n + h^2 (1/2 - beta) a_n + h^2 beta a_{n+1}
//! v_{n+1} = v_n + h (1 - gamma) a_n + h gamma a_{n+1}
//! (1 - alpha_m) a_{n+1} + alpha_m a_n = (1 - alpha_f) x''_{n+1} + alpha_f x''_n
//! M x''_{n+1} = r(x_{n+1}, v_{n+1})                   (equilibrium at t_{n+1})
//! alpha_m = (2 rho - 1)/(rho + 1), alpha_f = rho/(rho + 1),
//! gamma = 1/2 - alpha_m + alpha_f, beta = (1 - alpha_m + alpha_f)^2 / 4
//! ```
//!
//! Second order for every `rho_inf` in `[0, 1]`; `rho_inf = 1` is the
//! non-dissipative trapezoidal rule (Newmark average acceleration), smaller
//! values damp the highest frequencies. The unknown of Newton is `x''_{n+1}`;
//! the iteration matrix is `S = (1 + gamma' alpha) M + (beta' + gamma' beta_kv) K_T`
//! (minus `beta'` times the follower-load tangent) with
//! `beta' = h^2 beta (1 - alpha_f)/(1 - alpha_m)`,
//! `gamma' = h gamma (1 - alpha_f)/(1 - alpha_m)`.
//!
//! **Factorization reuse.** The symbolic analysis is done once for the run.
//! A numeric factorization of `S` is reused across iterations and steps,
//! in three ways, tried in this order in every step:
//! - *carried* (modified Newton): the factorization of an earlier step is
//!   the Newton matrix. Cheapest, and enough for a soft plate (B1). (Turned
//!   by the best-fit rotation of the plate it saved 7 % of B1's
//!   factorizations, but it changed which hard steps converge, so it is
//!   not turned.) When its first correction does not cut the residual by
//!   [`REFRESH_RATIO`], it is undone, the step starts again from the
//!   predictor, and the next [`SKIP_CARRY`] steps do not carry;
//! - *direct*: otherwise the exact iteration matrix is assembled at the
//!   predictor and factorized;
//! - *Krylov*: at an iterate whose correction failed to cut the residual
//!   by [`REFRESH_RATIO`], the exact matrix is assembled there, and the
//!   corrections are solved by conjugate gradients to
//!   [`KRYLOV_TOLERANCE`], preconditioned by the factorization in hand,
//!   turned ([`super::krylov`]), instead of factorizing again. A solve
//!   that does not converge in [`KRYLOV_MAX_ITERATIONS`], needs more than
//!   [`KRYLOV_REFACTOR`], or meets a matrix that is not positive definite
//!   factorizes the matrix after all; with follower loads (an unsymmetric
//!   matrix) it is always factorized.
//!
//! Why this rule (B3, local Cauchy): a stiff membrane turns its stiff
//! directions with every step, so that a factorization one step old, as
//! the Newton matrix, does not reduce the residual at all (turned by the
//! Kabsch rotation or not), and yet as a preconditioner leaves two to four
//! conjugate-gradient iterations per correction. Each of those costs a
//! triangular solve and a product with `S`, and a numeric factorization
//! costs about 14 triangular solves on 25 x 25 and on 50 x 50 elements.
//! Conjugate gradients in every step therefore lose on the smaller mesh,
//! where one tangent a step mostly suffices, and win on the larger one,
//! where Newton needs a second tangent in most steps; taken only for the
//! second and later tangents of a step they are never worse than
//! factorizing every tangent (`lamina bench` times the B3 rows).
//!
//! Convergence is always judged on the true residual, so reuse changes the
//! cost, never the answer. The numbers of factorizations and of
//! conjugate-gradient iterations are reported (`factorizations`,
//! `krylov_iterations` in `summary.json`).
//! **Convergence.** The relative residual `|M x'' - r|_inf / F`, with `F`
//! the largest of `|M x''|`, `|r|` and the elastic and external forces
//! falls below the tolerance (1e-8), or it is at its round-off floor and
//! below [`ROUND_OFF_RESIDUAL`]: at the floor either a correction of the
//! positions is at round-off level ([`ROUND_OFF_CORRECTION`]), or two
//! corrections in a row made with a tangent of this step (a halved one of
//! the line search counts) — which near the solution cut the residual
//! quadratically — did not cut it by
//! [`REFRESH_RATIO`] (the residual has stalled; one such correction alone
//! is often a pause of a hard iteration, and the next one goes on with
//! the same factorization to tell which). The floor of a stiff membrane's residual,
//! about `eps * (element force) / F`, rises with the mesh and as the plate
//! turns: B3 with the continuum force on 25 x 25 reaches 3e-8 by
//! t = 0.15 s, and waiting there for 1e-8 cut the step back without end.
//! **Line search.** A correction made with a tangent of this step that
//! makes the residual grow is halved, up to [`LINE_SEARCH_HALVINGS`] times
//! (each trial counts as an iteration), before Newton goes on from there
//! (B1 with the continuum force on 25 x 25: where the plate stiffens
//! suddenly near t = 0.92 s, full corrections made the residual grow at
//! every iteration and the step was cut back again and again; with the
//! line search the run goes through).
//! **Cut-back.** A step whose Newton iteration fails is redone as two half
//! steps, recursively (at most [`MAX_HALVINGS`] times).
//!
//! **`dt = auto`** ([`Controller`]). The local error of a converged step is
//! estimated on the nodal positions as
//! `e = h^2 |beta - 1/6| max_i |x''_{n+1,i} - x''_{n,i}|` \[m\]: the method
//! updates the displacement with `h^2 beta x''_{n+1}` where a third-order
//! expansion has `h^2/6` (Zienkiewicz & Xie 1991 for Newmark), so `e` is
//! `O(h^3)`. A step with `e` above `analysis.tolerance` is redone with
//! `ERROR_SAFETY h (tol / e)^(1/3)`, at least [`MIN_SHRINK`] `h`; a kept
//! step proposes the same, at most [`MAX_GROWTH`] `h`, taken when it
//! shrinks the step or grows it by [`GROW_MARGIN`] after an easy Newton
//! iteration ([`EASY_ITERATIONS`]); a Newton failure halves the step and
//! caps the next ones ([`CEILING_AFTER_FAILURE`], [`CEILING_RISE`],
//! [`CALM_STEPS`]). The steps up to the next output are made equal, so that
//! outputs land on their times.

use super::driver::drive;
use super::dynamics::{DynamicError, DynamicOptions, DynamicStats, Observer, System};
use super::krylov::{self, Preconditioner};
use super::linear::{Factor, SparseSolver};
use super::rotation::{best_fit_rotation, NodalBlocks};
use super::saddle::{Entry, Rows, Saddle, Scaling};
use crate::model::SparseTangent;
use std::time::Instant;
use stepping::GeneralizedAlpha;
pub use stepping::{Controller, State};

mod stepping;

/// A Newton iteration that reduces the residual by less than this factor
/// triggers a fresh factorization.
pub const REFRESH_RATIO: f64 = 0.2;
/// After a step whose carried-over factorization failed, this many steps
/// start with a fresh one before carrying is tried again.
pub const SKIP_CARRY: usize = 8;
/// Halvings of a Newton correction that makes the residual grow (line
/// search) before the iteration goes on from there with a fresh tangent.
pub const LINE_SEARCH_HALVINGS: i32 = 4;
/// Relative residual to which conjugate gradients solve a Newton
/// correction (the Newton iteration itself contracts by about 1e-2 per
/// correction on a stiff membrane, so this costs it nothing).
pub const KRYLOV_TOLERANCE: f64 = 1e-3;
/// Conjugate-gradient iterations allowed for one correction; a solve that
/// needs more factorizes the iteration matrix instead...
pub const KRYLOV_MAX_ITERATIONS: usize = 12;
/// ...and one that needs more than this converges but factorizes the
/// iteration matrix for the next corrections (a numeric factorization
/// costs about 14 triangular solves on B3).
pub const KRYLOV_REFACTOR: usize = 4;
/// `dt = auto`: the factor below the step the error asks for that is
/// taken...
pub const ERROR_SAFETY: f64 = 0.9;
/// ...growing by at most this factor per step...
pub const MAX_GROWTH: f64 = 2.0;
/// ...and only when the growth is at least this factor...
pub const GROW_MARGIN: f64 = 1.25;
/// ...shrinking after a rejection by at most this factor...
pub const MIN_SHRINK: f64 = 0.25;
/// ...and only after a step whose Newton iteration took at most this many
/// corrections...
pub const EASY_ITERATIONS: usize = 6;
/// ...never above a ceiling that a Newton failure sets to this fraction of
/// the failed step (the step is limited by the convergence of Newton as
/// well as by its error: on B3, whose stiff membrane makes the iteration
/// more nonlinear as the step grows, Newton fails from about 4e-3 s on,
/// where the error would allow more)...
pub const CEILING_AFTER_FAILURE: f64 = 0.75;
/// ...which rises by this factor...
pub const CEILING_RISE: f64 = 1.25;
/// ...after this many steps kept without a failure...
pub const CALM_STEPS: usize = 10;
/// ...and a step below this fraction of the run is a failure.
pub const MIN_STEP: f64 = 1e-10;
/// Halvings of a step allowed before giving up.
pub const MAX_HALVINGS: usize = 10;
/// A Newton correction of the positions below this fraction of the plate
/// size (or of the displacement, if larger) is at round-off level...
pub const ROUND_OFF_CORRECTION: f64 = 1e-12;
/// ...and then (or when Newton has stalled) a relative residual below this
/// is accepted as converged: the residual of a stiff membrane has a floor of
/// about `eps * (element force) / (net force)` that no iteration can pass.
pub const ROUND_OFF_RESIDUAL: f64 = 1e-5;

/// The method's coefficients for spectral radius `rho` at infinity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Coefficients {
    /// `alpha_m`
    pub alpha_m: f64,
    /// `alpha_f`
    pub alpha_f: f64,
    /// `gamma`
    pub gamma: f64,
    /// `beta`
    pub beta: f64,
}

impl Coefficients {
    /// Chung–Hulbert coefficients for `rho` in `[0, 1]`.
    pub fn new(rho: f64) -> Self {
        let alpha_m = (2.0 * rho - 1.0) / (rho + 1.0);
        let alpha_f = rho / (rho + 1.0);
        let gamma = 0.5 - alpha_m + alpha_f;
        let beta = 0.25 * (1.0 - alpha_m + alpha_f).powi(2);
        Self { alpha_m, alpha_f, gamma, beta }
    }
}

/// The integrator's state and work arrays.
struct Stepper<'s, 'm> {
    sys: &'s mut System<'m>,
    c: Coefficients,
    opts: &'s DynamicOptions,
    x: Vec<f64>,
    v: Vec<f64>,
    acc: Vec<f64>,
    a: Vec<f64>,
    power: f64,
    load_power: f64,
    elastic: f64,
    mass: SparseTangent,
    tangent: SparseTangent,
    iteration: SparseTangent,
    solver: SparseSolver,
    factor: Option<(Factor, f64)>,
    /// The state the factorization was made at, free and full.
    factor_x: Vec<f64>,
    factor_full: Vec<f64>,
    /// The state the iteration matrix was assembled at.
    iteration_x: Vec<f64>,
    /// Free indices of the nodal positions (the local error is measured on
    /// them, in metres).
    positions: Vec<usize>,
    /// The free coordinates' nodal vectors, which the preconditioner turns.
    blocks: NodalBlocks,
    /// Full displacement of the iterate (for the rotation).
    iterate_full: Vec<f64>,
    /// Conjugate-gradient work vectors.
    krylov: krylov::Workspace,
    /// Work arrays of the steps.
    work: Work,
    /// Full displacement and elastic force at a refresh.
    full_u: Vec<f64>,
    full_f: Vec<f64>,
    /// Steps that start with a fresh factorization before one is carried
    /// over again.
    skip_carry: usize,
    /// The constraints' multipliers at the current state (bodies and
    /// joints; empty without).
    lambda: Vec<f64>,
    /// The bodies' mass matrices as `(row, column, value)` entries of the
    /// system's (constant; part of the saddle-point matrix of
    /// [`Stepper::saddle_correction`]).
    body_mass: Vec<Entry>,
    /// The saddle point of the corrections ([`Matrix::Saddle`]), its
    /// symbolic analysis kept while its pattern stays.
    saddle: Saddle,
    /// The time of the state a step starts from [s] (the drives' clock),
    /// set by the callers of [`Stepper::attempt`].
    time: f64,
    stats: DynamicStats,
}

/// Which matrix Newton corrections are solved with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Matrix {
    /// None chosen yet in this step.
    Unset,
    /// The factorization of an earlier step (modified Newton).
    Carried,
    /// The exact iteration matrix of this step, by conjugate gradients
    /// preconditioned by an earlier factorization, turned.
    Krylov,
    /// The factorization of the exact iteration matrix of this step.
    Direct,
    /// The saddle point of the exact iteration matrix (with the stiffness
    /// and damping of the forces beside the plates') and the constraints,
    /// assembled and factorized at every iterate: a system with constraint
    /// rows or with forces added to the model
    /// ([`crate::model::Model::add_producer`]). Springs between plates with
    /// no constraint row keep the plates' factorization, which leaves their
    /// stiffness out (a modified Newton, converged on the whole residual).
    Saddle,
}

/// A converged step.
struct Step {
    elastic: f64,
    power: f64,
    load_power: f64,
    /// The drives' power at its end [W].
    driver_power: f64,
}

/// Work arrays of a step, allocated once: the iterate `x1, v1, a1, acc1`
/// (swapped into the state when the step converges), the force, the
/// residual, `M acc1` and the last Newton correction `da`.
#[derive(Default)]
struct Work {
    x1: Vec<f64>,
    v1: Vec<f64>,
    a1: Vec<f64>,
    acc1: Vec<f64>,
    r: Vec<f64>,
    res: Vec<f64>,
    ma: Vec<f64>,
    da: Vec<f64>,
}

impl Stepper<'_, '_> {
    /// Assemble the iteration matrix at `x` for step `h` (into
    /// `self.iteration`).
    fn assemble(&mut self, x: &[f64], h: f64) {
        let m = self.sys.model;
        let c = self.c;
        let bp = h * h * c.beta * (1.0 - c.alpha_f) / (1.0 - c.alpha_m);
        let gp = h * c.gamma * (1.0 - c.alpha_f) / (1.0 - c.alpha_m);
        m.dofs.expand(x, &mut self.full_u);
        let clock = Instant::now();
        m.elastic_tangent(&self.full_u, &mut self.full_f, &mut self.tangent);
        self.stats.timings.tangent_s += clock.elapsed().as_secs_f64();
        let (cm, ck) = (1.0 + gp * self.sys.damping.mass, bp + gp * self.sys.damping.stiffness);
        for ((s, mv), kv) in self.iteration.values.iter_mut().zip(&self.mass.values).zip(&self.tangent.values) {
            *s = cm * mv + ck * kv;
        }
        if !self.symmetric() {
            m.subtract_load_tangent(&self.full_u, bp, &mut self.iteration);
        }
        self.iteration_x.clear();
        self.iteration_x.extend_from_slice(x);
    }

    /// Whether the iteration matrix is symmetric (no follower loads).
    fn symmetric(&self) -> bool {
        !self.sys.model.has_followers()
    }

    /// Factorize the assembled iteration matrix (for step `h`).
    fn factorize(&mut self, h: f64) -> Result<(), String> {
        let clock = Instant::now();
        let f = self.solver.factor(&self.iteration, self.symmetric()).map_err(|e| e.to_string())?;
        self.stats.timings.factorization_s += clock.elapsed().as_secs_f64();
        self.stats.factorizations += 1;
        self.factor = Some((f, h));
        self.factor_x.clone_from(&self.iteration_x);
        self.sys.model.dofs.expand(&self.factor_x, &mut self.factor_full);
        Ok(())
    }

    /// Assemble and factorize the iteration matrix at `x` for step `h`.
    fn refresh(&mut self, x: &[f64], h: f64) -> Result<(), String> {
        self.assemble(x, h);
        self.factorize(h)
    }

    /// The Newton correction `S^-1 res` in place, with the matrix of
    /// `mode` at iterate `x1`; may switch `mode` to [`Matrix::Direct`]
    /// (conjugate gradients that fail or grow costly factorize `S`).
    fn correction(&mut self, mode: &mut Matrix, x1: &[f64], h: f64, res: &mut [f64]) -> Result<(), String> {
        let clock = Instant::now();
        if *mode == Matrix::Krylov {
            let model = self.sys.model;
            model.dofs.expand(x1, &mut self.iterate_full);
            let rotation = best_fit_rotation(model, &self.factor_full, &self.iterate_full);
            let (f, _) = self.factor.as_ref().expect("a factorization to reuse");
            let pre = Preconditioner { factor: f, blocks: &self.blocks, rotation };
            let done =
                krylov::solve(&self.iteration, &pre, res, KRYLOV_TOLERANCE, KRYLOV_MAX_ITERATIONS, &mut self.krylov);
            self.stats.krylov_iterations += done.unwrap_or(KRYLOV_MAX_ITERATIONS);
            self.stats.timings.solve_s += clock.elapsed().as_secs_f64();
            if done.is_some_and(|k| k <= KRYLOV_REFACTOR) {
                return Ok(());
            }
            // The preconditioner has aged (a costly solve, kept) or failed
            // (solved again below): factorize for the next corrections.
            self.factorize(h)?;
            *mode = Matrix::Direct;
            if done.is_some() {
                return Ok(());
            }
        }
        let clock = Instant::now();
        let (f, _) = self.factor.as_ref().expect("factorized");
        f.solve(res).map_err(|e| e.to_string())?;
        self.stats.timings.solve_s += clock.elapsed().as_secs_f64();
        Ok(())
    }

    /// One step of size `h` from the current state, or why it failed: the
    /// new state is left in `self.work` for [`Stepper::commit`].
    fn attempt(&mut self, h: f64) -> Result<Step, String> {
        let mut w = std::mem::take(&mut self.work);
        let n = self.x.len();
        for v in [&mut w.x1, &mut w.v1, &mut w.a1, &mut w.acc1, &mut w.r, &mut w.res, &mut w.ma, &mut w.da] {
            v.resize(n, 0.0);
        }
        let out = self.iterate(h, &mut w);
        self.work = w;
        out
    }

    /// Make the step of size `h` just converged the current state, with
    /// its energy bookkeeping.
    fn commit(&mut self, h: f64, s: &Step) {
        let w = &mut self.work;
        std::mem::swap(&mut self.x, &mut w.x1);
        std::mem::swap(&mut self.v, &mut w.v1);
        std::mem::swap(&mut self.acc, &mut w.acc1);
        std::mem::swap(&mut self.a, &mut w.a1);
        self.stats.steps += 1;
        self.stats.dissipated += 0.5 * h * (self.power + s.power);
        self.stats.external_work += 0.5 * h * (self.load_power + s.load_power);
        self.stats.driver_work += 0.5 * h * (self.stats.driver_power + s.driver_power);
        self.stats.driver_power = s.driver_power;
        self.load_power = s.load_power;
        self.elastic = s.elastic;
        self.power = s.power;
    }

    /// The local error of the step of size `h` just converged, before it is
    /// committed: `h^2 |beta - 1/6| max |x''_{n+1} - x''_n|` over the
    /// position coordinates [m] (see the module documentation).
    fn local_error(&self, h: f64) -> f64 {
        let new = &self.work.acc1;
        let jump = self.positions.iter().fold(0.0f64, |m, &i| m.max((new[i] - self.acc[i]).abs()));
        h * h * (self.c.beta - 1.0 / 6.0).abs() * jump
    }

    /// The predictor-corrector relations of the method: `a1, x1, v1` of the
    /// step of size `h` from the acceleration iterate `acc1`.
    fn predict(&self, h: f64, acc1: &[f64], a1: &mut [f64], x1: &mut [f64], v1: &mut [f64]) {
        let c = self.c;
        for i in 0..acc1.len() {
            a1[i] = (c.alpha_f * self.acc[i] + (1.0 - c.alpha_f) * acc1[i] - c.alpha_m * self.a[i]) / (1.0 - c.alpha_m);
            x1[i] = self.x[i] + h * self.v[i] + h * h * ((0.5 - c.beta) * self.a[i] + c.beta * a1[i]);
            v1[i] = self.v[i] + h * ((1.0 - c.gamma) * self.a[i] + c.gamma * a1[i]);
        }
    }

    /// The Newton iteration of a step of size `h`, in the arrays of `w`.
    /// The unknowns are `x''_{n+1}` and, with bodies and joints, the
    /// constraints' multipliers, at index 3 with the scaling of Bottasso,
    /// Bauchau & Cardona (2007):
    ///
    /// ```text
    /// M acc1 + G(x1)^T lambda - f(x1, v1) = 0,      g(x1) / c = 0,
    /// [ S + c H  G^T ] [ d acc    ]   [ -r   ]
    /// [ G        0   ] [ d lambda ] = [ -g/c ]     c = h^2 beta (1 - alpha_f) / (1 - alpha_m)
    /// ```
    ///
    /// with `S` the iteration matrix (the plates' and the bodies' masses)
    /// and `H` the constraints' Hessian `lambda . g''` and the stiffness of
    /// the forces beside the plates' ([`crate::model::System::stiffness_entries`];
    /// their damping enters `S`). Without constraint rows the system is
    /// `S d acc = -r`. Convergence, the
    /// round-off floor and stalls follow the module documentation, on the
    /// relative force residual `|r| / F`; the line search halves a
    /// correction that makes the merit grow: `|r| / F` without constraints,
    /// `|r| + s |g| / c` with them (`s` the saddle point's
    /// [`Saddle::scale`]). The corrections are solved as the system asks:
    /// the plates' `S` with the reuse of the module documentation, or the
    /// saddle point assembled at every iterate ([`Stepper::saddle_correction`]).
    /// With the Hessians, Newton converges quadratically where the
    /// multipliers or the springs are large: a clamp joint holding MB7's
    /// stiff 2 mm panel converges in about 4 corrections a step, and the
    /// dampers' share keeps the slope coordinates that a hinge's damper acts
    /// on (tiny mass, large damping) in reach.
    fn iterate(&mut self, h: f64, w: &mut Work) -> Result<Step, String> {
        use crate::solver::constraints::POSITION_TOLERANCE;
        let c = self.c;
        let Work { x1, v1, a1, acc1, r, res, ma, da } = w;
        acc1.copy_from_slice(&self.acc);
        let mut lambda = self.lambda.clone();
        let mut dl = vec![0.0; lambda.len()];
        let bp = h * h * c.beta * (1.0 - c.alpha_f) / (1.0 - c.alpha_m);
        let t1 = self.time + h;
        self.sys.constraints.set_time(t1);
        let constrained = !self.sys.constraints.is_empty();
        let length = self.sys.model.length_scale();
        let usable = self.factor.as_ref().is_some_and(|(_, hf)| (hf - h).abs() <= 1e-12 * h);
        // The saddle point with constraints or added forces; otherwise the
        // plates' factorization, that of an earlier step unless that failed
        // lately.
        let mut mode = if constrained || !self.sys.model.producers.is_empty() {
            Matrix::Saddle
        } else if usable && self.skip_carry == 0 {
            Matrix::Carried
        } else {
            Matrix::Unset
        };
        self.skip_carry = self.skip_carry.saturating_sub(1);
        // The relative force residual and the merit at the iterate before
        // the last correction (the merit weighed with that correction's
        // saddle-point scale).
        let (mut last, mut last_merit) = (f64::INFINITY, f64::INFINITY);
        let mut tiny = false;
        // Whether the last correction was made with the exact iteration
        // matrix of this step (factorized, or by conjugate gradients).
        let mut exact = false;
        // Corrections in a row on such a matrix that did not cut the
        // residual by REFRESH_RATIO.
        let mut stalls = 0;
        // The fraction of the last correction taken (line search).
        let mut alpha = 1.0;
        let mut it = 0;
        while it <= self.opts.max_iterations {
            self.predict(h, acc1, a1, x1, v1);
            if it == 0 && mode == Matrix::Unset {
                // The exact iteration matrix at the predictor, factorized.
                self.refresh(x1, h)?;
                mode = Matrix::Direct;
            }
            let clock = Instant::now();
            let info = self.sys.force(t1, x1, v1, r);
            self.stats.timings.force_s += clock.elapsed().as_secs_f64();
            self.sys.mul_mass(acc1, ma);
            let (g, rows) = self.sys.constraints.linearize(x1);
            let (rn, scale) = residual(self.sys.force_scale, (ma, r), (&rows, &lambda), res);
            let gmax = g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            // The line search's merit: without constraints the relative force
            // residual, as convergence measures it; with them the
            // force residual and the constraint rows in one measure, as the
            // saddle point weighs them.
            let per = if constrained { 1.0 } else { scale.max(1e-300) };
            let merit_of = |s: f64| (rn + s * gmax / bp) / per;
            let merit = merit_of(self.saddle.scale());
            let rn = rn / scale.max(1e-300);
            if !rn.is_finite() || !gmax.is_finite() {
                return Err("the residual is not finite".into());
            }
            // Stalled: two Newton corrections in a row with the matrix of
            // this step, which contracts the residual quadratically down to
            // its floor, did not cut it by REFRESH_RATIO: it is at its
            // round-off floor (one alone can be a pause of a hard iteration).
            if exact && rn > REFRESH_RATIO * last {
                stalls += 1;
            } else {
                stalls = 0;
            }
            let small = rn <= ROUND_OFF_RESIDUAL;
            if (rn <= self.opts.tolerance || ((tiny || stalls >= 2) && small)) && gmax <= POSITION_TOLERANCE {
                self.stats.newton_iterations += it;
                let cons = &mut self.sys.constraints;
                cons.record(x1, v1);
                cons.multipliers.clone_from(&lambda);
                let driver_power = cons.driver_power(x1, v1);
                self.lambda = lambda;
                return Ok(Step {
                    elastic: info.elastic,
                    power: info.damping_power,
                    load_power: info.load_power,
                    driver_power,
                });
            }
            if it == self.opts.max_iterations {
                break;
            }
            if exact && merit > last_merit && alpha > 0.5f64.powi(LINE_SEARCH_HALVINGS) {
                // Newton with the matrix of this step overshot (the
                // residual grew): take half of the correction instead.
                alpha *= 0.5;
                for (ai, di) in acc1.iter_mut().zip(da.iter()) {
                    *ai -= alpha * di;
                }
                for (l, d) in lambda.iter_mut().zip(&dl) {
                    *l -= alpha * d;
                }
                it += 1;
                continue;
            }
            // After a first stall at a small residual, one more correction
            // with the same matrix tells a floor from a pause.
            let renew = mode != Matrix::Saddle && it > 0 && rn > REFRESH_RATIO * last && !(stalls == 1 && small);
            if renew && !self.renew_matrix(&mut mode, it, x1, h)? {
                // Start again from the predictor.
                acc1.copy_from_slice(&self.acc);
                (last, last_merit) = (f64::INFINITY, f64::INFINITY);
                tiny = false;
                it = 0;
                continue;
            }
            last = rn;
            for v in res.iter_mut() {
                *v = -*v;
            }
            if mode == Matrix::Saddle {
                self.saddle_correction(x1, h, &lambda, (&g, &rows), res, &mut dl)?;
            } else {
                self.correction(&mut mode, x1, h, res)?;
            }
            for ((ai, di), d) in acc1.iter_mut().zip(res.iter()).zip(da.iter_mut()) {
                *ai += di;
                *d = *di;
            }
            for (l, d) in lambda.iter_mut().zip(&dl) {
                *l += d;
            }
            last_merit = merit_of(self.saddle.scale());
            alpha = 1.0;
            // A correction at the round-off level of the positions: the
            // residual cannot fall further (stiff membranes, whose element
            // forces cancel between elements to many digits).
            let dx = bp * da.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let xs = x1.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(length);
            tiny = dx <= ROUND_OFF_CORRECTION * xs;
            exact = mode != Matrix::Carried;
            it += 1;
        }
        self.stats.newton_iterations += self.opts.max_iterations;
        let what = if constrained { " (with the joints)" } else { "" };
        Err(format!("no convergence in {} Newton iterations{what}", self.opts.max_iterations))
    }

    /// The Newton correction at the iterate `x1` of a step on the saddle
    /// point ([`Matrix::Saddle`], [`Stepper::iterate`]): the iteration
    /// matrix, the bodies' masses, `c H` and the stiffness and damping of
    /// the forces beside the plates' ([`crate::model::System::stiffness_entries`]),
    /// assembled at `x1` with the multipliers `lambda` and solved by
    /// [`Saddle`] ([`Scaling::Rows`]). `b` holds the negated residual and
    /// receives `d acc`; `dl` receives the multipliers' correction.
    fn saddle_correction(
        &mut self,
        x1: &[f64],
        h: f64,
        lambda: &[f64],
        (g, rows): (&[f64], &Rows),
        b: &mut [f64],
        dl: &mut [f64],
    ) -> Result<(), String> {
        let c = self.c;
        let bp = h * h * c.beta * (1.0 - c.alpha_f) / (1.0 - c.alpha_m);
        let gp = h * c.gamma * (1.0 - c.alpha_f) / (1.0 - c.alpha_m);
        let n = x1.len();
        self.assemble(x1, h);
        let clock = Instant::now();
        let t = &self.iteration;
        let mut entries: Vec<Entry> = Vec::with_capacity(t.values.len() + self.body_mass.len() + 16 * n);
        entries.extend(t.entries());
        // (Mass-proportional damping acts on the plates alone.)
        entries.extend(self.body_mass.iter().copied());
        self.sys.constraints.hessian_entries(lambda, bp, &mut entries);
        let system = &self.sys.system;
        let stiffness = system.stiffness_entries(self.time + h, 1.0, x1);
        entries.extend(stiffness.into_iter().map(|(i, j, k)| (i, j, bp * k)));
        entries.extend(system.damping_entries(x1).into_iter().map(|(i, j, k)| (i, j, gp * k)));
        let saddle = &mut self.saddle;
        saddle
            .factor(n, entries, rows)
            .and_then(|()| saddle.solve(b, Some(g), bp, dl))
            .map_err(|e| format!("the step's saddle-point system: {e}"))?;
        self.stats.factorizations += 1;
        self.stats.timings.solve_s += clock.elapsed().as_secs_f64();
        Ok(())
    }

    /// The plates' iteration matrix for the next correction, after one at
    /// iterate `it` that did not cut the residual by [`REFRESH_RATIO`]:
    /// `false` if the step must start again from the predictor (the carried
    /// factorization did not help: the exact matrix there is factorized,
    /// and none is carried for the next [`SKIP_CARRY`] steps); else the
    /// matrix at this iterate `x1`, by conjugate gradients unless a
    /// correction by conjugate gradients fell short already (a hard
    /// iteration gets exact corrections).
    fn renew_matrix(&mut self, mode: &mut Matrix, it: usize, x1: &[f64], h: f64) -> Result<bool, String> {
        if *mode == Matrix::Carried && it == 1 {
            self.stats.newton_iterations += 1;
            self.skip_carry = SKIP_CARRY;
            *mode = Matrix::Unset;
            return Ok(false);
        }
        *mode = if *mode == Matrix::Krylov {
            self.refresh(x1, h)?;
            Matrix::Direct
        } else {
            self.fresh_matrix(x1, h)?
        };
        Ok(true)
    }

    /// Assemble the exact iteration matrix at the iterate `x1` of a step
    /// whose last correction fell short: to be solved by conjugate
    /// gradients preconditioned by the factorization in hand if the matrix
    /// is symmetric, else factorized.
    fn fresh_matrix(&mut self, x1: &[f64], h: f64) -> Result<Matrix, String> {
        self.assemble(x1, h);
        if self.factor.is_some() && self.symmetric() {
            Ok(Matrix::Krylov)
        } else {
            self.factorize(h)?;
            Ok(Matrix::Direct)
        }
    }
}

/// The Newton residual `res = M acc1 - r + G^T lambda` from `(ma, r)` and
/// the constraint rows and multipliers, with its largest entry and the force
/// scale `F`: the largest of `force_scale` (the elastic and external forces,
/// not only net quantities that vanish as a damped run settles), `|M acc1|`
/// and `|r|`.
fn residual(
    force_scale: f64,
    (ma, r): (&[f64], &[f64]),
    (rows, lambda): (&Rows, &[f64]),
    res: &mut [f64],
) -> (f64, f64) {
    for ((o, m), f) in res.iter_mut().zip(ma).zip(r) {
        *o = m - f;
    }
    for (row, l) in rows.iter().zip(lambda) {
        for &(i, gi) in row {
            res[i] += gi * l;
        }
    }
    let mut scale = force_scale;
    let mut rn = 0.0f64;
    for ((m, f), o) in ma.iter().zip(r).zip(res.iter()) {
        scale = scale.max(m.abs()).max(f.abs());
        rn = rn.max(o.abs());
    }
    (rn, scale)
}

/// Integrate with generalized-alpha to `opts.t_end`, from `(x, v)` at `t = 0`
/// (`resume = None`) or from a state saved at an output step (`x` and `v`
/// then receive it; the run takes the steps and gives the bits of the run
/// that saved it, [`drive`]).
pub fn integrate(
    sys: &mut System,
    x: &mut [f64],
    v: &mut [f64],
    opts: &DynamicOptions,
    obs: &mut dyn Observer<State>,
    resume: Option<State>,
) -> Result<DynamicStats, DynamicError> {
    drive(GeneralizedAlpha::new(sys, x, v, opts)?, opts, obs, resume)
}

impl<'s, 'm> Stepper<'s, 'm> {
    /// The stepper of a run with `opts` from `(x, v)`, whose nominal step
    /// is `h`: the matrices' patterns and the work arrays, no factorization
    /// yet.
    fn new(sys: &'s mut System<'m>, opts: &'s DynamicOptions, x: &[f64], v: &[f64], h: f64) -> Self {
        let tangent = sys.model.new_tangent();
        let iteration = tangent.clone();
        let mass = sys.model.mass_matrix();
        let nf = sys.model.n_free();
        let body_mass = sys.model.multibody.mass_entries(nf);
        Stepper {
            c: Coefficients::new(opts.rho_inf),
            opts,
            x: x.to_vec(),
            v: v.to_vec(),
            a: Vec::new(),
            acc: Vec::new(),
            power: 0.0,
            load_power: 0.0,
            elastic: 0.0,
            mass,
            tangent,
            iteration,
            solver: SparseSolver::new(),
            factor: None,
            factor_x: Vec::new(),
            factor_full: vec![0.0; sys.model.n_coords()],
            iteration_x: Vec::new(),
            blocks: NodalBlocks::new(&sys.model.dofs),
            positions: (sys.model.dofs.free.iter().enumerate())
                .filter(|(_, &i)| i % crate::mesh::COORDS_PER_NODE < 3)
                .map(|(k, _)| k)
                .collect(),
            iterate_full: vec![0.0; sys.model.n_coords()],
            krylov: krylov::Workspace::default(),
            work: Work::default(),
            full_u: vec![0.0; sys.model.n_coords()],
            full_f: vec![0.0; sys.model.n_coords()],
            skip_carry: 0,
            lambda: vec![0.0; sys.constraints.len()],
            body_mass,
            saddle: Saddle::new(Scaling::Rows),
            time: 0.0,
            stats: DynamicStats { dt: h, ..Default::default() },
            sys,
        }
    }
}
