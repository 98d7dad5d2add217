//! Static equilibrium `F_el(Q) = lambda F_ext(Q)` by Newton–Raphson with
//! load stepping (FORMULATION.md §5).
//!
//! The load factor runs to 1 in `load_steps` equal increments, each
//! reported. An increment whose Newton iteration does not converge (too many
//! iterations, a non-finite or exploding residual, a failed factorization) is
//! retried from the last converged state with half the increment, up to
//! `max_cutbacks` halvings; after a success the increment grows back. When
//! even the smallest increment fails the solve stops with an error that says
//! where: never a silently wrong answer.
//!
//! Prescribed support offsets are applied with the load factor too, so that
//! a cut-back shrinks them as well.
//!
//! Convergence of an iteration needs both tolerances:
//! - residual: `|r| <= residual_tolerance * F`, with `r` the free residual
//!   and `F` the largest of `|lambda F_ext|` and `|F_el|` over all
//!   coordinates (which includes the support reactions), so the test is
//!   independent of units and of whether a load or a prescribed motion
//!   drives the model;
//! - increment: the last Newton correction `|du|_inf <= increment_tolerance
//!   * |u|_inf` (met trivially when no correction was needed).

use super::linear::SparseSolver;
use crate::model::Model;

/// Options of the static solver.
#[derive(Clone, Debug)]
pub struct StaticOptions {
    /// Equal load increments, each reported.
    pub load_steps: usize,
    /// Newton iterations allowed per increment.
    pub max_iterations: usize,
    /// Relative residual tolerance.
    pub residual_tolerance: f64,
    /// Relative tolerance on the last Newton correction.
    pub increment_tolerance: f64,
    /// Halvings of an increment allowed before giving up.
    pub max_cutbacks: usize,
    /// Print every iteration to standard error.
    pub verbose: bool,
}

impl Default for StaticOptions {
    fn default() -> Self {
        Self {
            load_steps: 10,
            max_iterations: 30,
            residual_tolerance: 1e-9,
            increment_tolerance: 1e-6,
            max_cutbacks: 12,
            verbose: false,
        }
    }
}

/// One Newton iteration, for the log.
#[derive(Clone, Debug, PartialEq)]
pub struct IterationRecord {
    /// Load factor being solved for.
    pub factor: f64,
    /// Iteration number within the increment (0 = initial residual).
    pub iteration: usize,
    /// Residual norm relative to the force scale.
    pub residual: f64,
    /// Infinity norm of the increment applied after this residual (0 if none).
    pub increment: f64,
}

/// A converged, reported load level.
#[derive(Clone, Debug)]
pub struct LoadStep {
    /// Load factor in `(0, 1]`.
    pub factor: f64,
    /// Newton iterations spent reaching it (all sub-increments).
    pub iterations: usize,
    /// Full displacement from the reference at equilibrium.
    pub u: Vec<f64>,
}

/// The result of a static solve.
#[derive(Clone, Debug)]
pub struct StaticSolution {
    /// One entry per reported load step.
    pub steps: Vec<LoadStep>,
    /// Every Newton iteration, in order.
    pub log: Vec<IterationRecord>,
    /// Increments that were cut back.
    pub cutbacks: usize,
}

/// Why a static solve failed.
#[derive(Debug, thiserror::Error)]
pub enum StaticError {
    /// Newton did not converge even at the smallest increment.
    #[error(
        "static solve did not converge at load factor {factor:.6} (last converged {last:.6}) after {cutbacks} cut-backs: \
         {reason} (last relative residual {residual:.3e})"
    )]
    NoConvergence {
        /// The factor being solved for.
        factor: f64,
        /// The last converged factor.
        last: f64,
        /// Cut-backs spent.
        cutbacks: usize,
        /// Last relative residual.
        residual: f64,
        /// What went wrong in the last attempt.
        reason: String,
        /// The reported load steps that converged before the failure (they
        /// stay valid results: `summary.json` keeps them).
        converged: Vec<LoadStep>,
    },
    /// The model has no free coordinates.
    #[error("the model has no free coordinates: the supports fix everything")]
    NothingFree,
}

/// Outcome of one Newton solve.
enum Newton {
    Converged(usize),
    /// Last relative residual and the reason.
    Failed(f64, String),
}

/// Solve the static problem of `model`.
pub fn solve(model: &Model, opts: &StaticOptions) -> Result<StaticSolution, StaticError> {
    let n = model.n_free();
    if n == 0 {
        return Err(StaticError::NothingFree);
    }
    let mut ctx = Context::new(model, opts);
    let mut x = vec![0.0; n];
    let mut lambda = 0.0;
    let full = 1.0 / opts.load_steps as f64;
    let mut dl = full;
    let mut steps = Vec::with_capacity(opts.load_steps);
    let mut cutbacks = 0;
    for k in 1..=opts.load_steps {
        let target = k as f64 / opts.load_steps as f64;
        let mut iterations = 0;
        while lambda < target - 1e-14 {
            let trial = (lambda + dl).min(target);
            let mut xt = x.clone();
            match ctx.newton(&mut xt, trial) {
                Newton::Converged(it) => {
                    iterations += it;
                    x = xt;
                    lambda = trial;
                    dl = (2.0 * dl).min(full);
                }
                Newton::Failed(residual, reason) => {
                    cutbacks += 1;
                    dl *= 0.5;
                    if dl < full / f64::from(1u32 << opts.max_cutbacks.min(30)) {
                        return Err(StaticError::NoConvergence {
                            factor: trial,
                            last: lambda,
                            cutbacks,
                            residual,
                            reason,
                            converged: steps,
                        });
                    }
                    if opts.verbose {
                        eprintln!("  cut-back: factor {trial:.6} failed, retrying with increment {dl:.3e}");
                    }
                }
            }
        }
        steps.push(LoadStep { factor: target, iterations, u: model.expand_at(&x, target) });
    }
    Ok(StaticSolution { steps, log: ctx.log, cutbacks })
}

/// Work arrays of one static solve.
struct Context<'a> {
    model: &'a Model,
    opts: &'a StaticOptions,
    solver: SparseSolver,
    tangent: crate::model::SparseTangent,
    log: Vec<IterationRecord>,
}

impl<'a> Context<'a> {
    fn new(model: &'a Model, opts: &'a StaticOptions) -> Self {
        Self { model, opts, solver: SparseSolver::new(), tangent: model.new_tangent(), log: Vec::new() }
    }

    fn newton(&mut self, x: &mut [f64], factor: f64) -> Newton {
        let model = self.model;
        let nc = model.mesh.n_coords();
        let mut fint = vec![0.0; nc];
        let mut fext = vec![0.0; nc];
        let mut r = vec![0.0; x.len()];
        let symmetric = !model.loads.has_followers();
        let mut first = f64::NAN;
        let mut last_increment = 0.0;
        for it in 0..=self.opts.max_iterations {
            let q = model.expand_at(x, factor);
            model.elastic_tangent(&q, &mut fint, &mut self.tangent);
            model.external_force(&q, &mut fext);
            let mut scale = 0.0f64;
            for (a, b) in fint.iter().zip(&fext) {
                scale = scale.max((factor * b).abs()).max(a.abs());
            }
            let scale = scale.max(1e-300);
            for (ri, &d) in r.iter_mut().zip(&model.dofs.free) {
                *ri = fint[d] - factor * fext[d];
            }
            let rn = r.iter().fold(0.0f64, |m, v| m.max(v.abs())) / scale;
            if !rn.is_finite() {
                return Newton::Failed(rn, "the residual is not finite".to_string());
            }
            if it == 0 {
                first = rn;
            }
            let xmax = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            if rn <= self.opts.residual_tolerance && last_increment <= self.opts.increment_tolerance * xmax {
                self.record(factor, it, rn, 0.0);
                return Newton::Converged(it);
            }
            if it == self.opts.max_iterations {
                self.record(factor, it, rn, 0.0);
                return Newton::Failed(rn, format!("no convergence in {it} Newton iterations"));
            }
            if it > 3 && rn > 1e6 * first.max(1e-12) {
                self.record(factor, it, rn, 0.0);
                return Newton::Failed(rn, "the Newton iteration diverged".to_string());
            }
            if !symmetric {
                model.subtract_load_tangent(&q, factor, &mut self.tangent);
            }
            for v in &mut r {
                *v = -*v;
            }
            if let Err(e) = self.solver.solve(&self.tangent, symmetric, &mut r) {
                self.record(factor, it, rn, f64::NAN);
                return Newton::Failed(rn, e.to_string());
            }
            let inc = r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            last_increment = inc;
            self.record(factor, it, rn, inc);
            for (xi, di) in x.iter_mut().zip(&r) {
                *xi += di;
            }
        }
        unreachable!("the loop returns at its last iteration")
    }

    fn record(&mut self, factor: f64, iteration: usize, residual: f64, increment: f64) {
        if self.opts.verbose {
            eprintln!("  factor {factor:.6}  iter {iteration:2}  residual {residual:.3e}  increment {increment:.3e}");
        }
        self.log.push(IterationRecord { factor, iteration, residual, increment });
    }
}
