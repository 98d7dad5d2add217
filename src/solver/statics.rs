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
//! With bodies, joints or springs (MULTIBODY.md) the unknowns are the
//! system's (the plate's free coordinates, then 12 per body) and the joints'
//! multipliers, found by a saddle-point Newton iteration on
//!
//! ```text
//! F_el(x) - lambda_f F_ext(x) - F_mb(x) + G(x)^T mu = 0,     g(x) = 0,
//! [ K + mu . g''   s G^T ] [ dx      ]     [ residual ]
//! [ s G            0     ] [ dmu / s ] = - [ s g      ]
//! ```
//!
//! with `F_mb` the springs' forces and the bodies' weights and loads (these
//! two scaled by the load factor), `K` the plate's tangent and the springs'
//! and body torques' (by finite differences over the few coordinates they
//! touch), the constraints' Hessian exact (the equations are polynomials,
//! [`crate::model::joint`]), and `s` the largest entry of the block,
//! which scales the constraint rows to it ([`super::saddle`],
//! [`super::saddle::Scaling::Rows`]; sparse LU with partial pivoting).
//! Where the matrix is singular because a mechanism moves freely at
//! equilibrium, the solve is retried with a diagonal of 1e-10 `s`
//! (it changes the steps, not the solution). Convergence needs, besides the two tolerances above, every
//! constraint residual below [`POSITION_TOLERANCE`]. The multipliers are the joints'
//! reactions, as in the dynamic analyses.
//!
//! Convergence of an iteration needs both tolerances:
//! - residual: `|r| <= residual_tolerance * F`, with `r` the free residual
//!   and `F` the largest of `|lambda F_ext|` and `|F_el|` over all
//!   coordinates (which includes the support reactions), so the test is
//!   independent of units and of whether a load or a prescribed motion
//!   drives the model;
//! - increment: the last Newton correction `|du|_inf <= increment_tolerance
//!   * |u|_inf` (met trivially when no correction was needed).

use super::constraints::{independent_rows, Constraints, POSITION_TOLERANCE};
use super::linear::SparseSolver;
use super::saddle::{Entry, Rows, Saddle, Scaling};
use crate::model::{Model, System};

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
    /// The system's displacements (the plate's free coordinates, then the
    /// bodies'; [`Model::n_system`]).
    pub x: Vec<f64>,
    /// The constraints' multipliers (bodies' orthonormality, then the
    /// joints'; empty without them).
    pub lambda: Vec<f64>,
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
    /// Joints whose equations repeat or conflict with earlier ones.
    #[error(
        "the joints leave the system singular: {0} adds constraints that are redundant with, or conflict with, \
         those before it (joints are taken in file order)"
    )]
    Redundant(String),
}

/// The diagonal added to the saddle-point tangent, relative to its largest
/// entry (see [`Context::correction`]).
const REGULARIZATION: f64 = 1e-10;

/// Outcome of one Newton solve.
enum Newton {
    Converged(usize),
    /// Last relative residual and the reason.
    Failed(f64, String),
}

/// Solve the static problem of `model`.
pub fn solve(model: &Model, opts: &StaticOptions) -> Result<StaticSolution, StaticError> {
    let n = model.n_system();
    if n == 0 {
        return Err(StaticError::NothingFree);
    }
    let mut ctx = Context::new(model, opts);
    let mut x = vec![0.0; n];
    {
        let (_, rows) = ctx.constraints.linearize(&x);
        let kept = independent_rows(&rows);
        if kept.len() < rows.len() {
            let dropped = (0..rows.len()).filter(|k| kept.binary_search(k).is_err());
            return Err(StaticError::Redundant(ctx.system.joints_of(dropped)));
        }
    }
    let mut mu = vec![0.0; ctx.constraints.len()];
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
            let (mut xt, mut mt) = (x.clone(), mu.clone());
            match ctx.newton(&mut xt, &mut mt, trial) {
                Newton::Converged(it) => {
                    iterations += it;
                    x = xt;
                    mu = mt;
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
        let u = model.expand_at(&x[..model.n_free()], target);
        steps.push(LoadStep { factor: target, iterations, u, x: x.clone(), lambda: mu.clone() });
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
    /// The model's unknowns, reference and constraint equations.
    system: System<'a>,
    /// The bodies' and joints' equations (none without them).
    constraints: Constraints,
    /// The saddle point of the Newton corrections of a model that is not
    /// the plates alone.
    saddle: Saddle,
}

impl<'a> Context<'a> {
    fn new(model: &'a Model, opts: &'a StaticOptions) -> Self {
        let system = System::new(model);
        let constraints = if model.multibody.is_empty() {
            Constraints::default()
        } else {
            let (eqs, z0) = (system.equations().to_vec(), system.reference().0.clone());
            Constraints::new(eqs, z0, model.n_free()).with_drives(Vec::new())
        };
        Self {
            model,
            opts,
            solver: SparseSolver::new(),
            tangent: model.new_tangent(),
            log: Vec::new(),
            system,
            constraints,
            saddle: Saddle::new(Scaling::Rows),
        }
    }

    /// The forces beside the plates' own ([`System::forces`]: `factor` times
    /// the bodies' weights and the producers' applied loads, their springs)
    /// at `x` (system), into `out` (cleared first).
    fn producer_force(&self, x: &[f64], factor: f64, out: &mut [f64], grad: &mut Vec<(usize, f64)>) {
        out.fill(0.0);
        let still = vec![0.0; x.len()];
        self.system.forces(0.0, factor, x, &still, out, &mut Vec::new(), grad);
    }

    /// The Newton iteration of one load level (see the module docs): `x`
    /// the system's displacements and `mu` the multipliers (none for a
    /// plate alone), both updated in place.
    fn newton(&mut self, x: &mut [f64], mu: &mut [f64], factor: f64) -> Newton {
        let model = self.model;
        let nf = model.n_free();
        let n = x.len();
        let ncoords = model.n_coords();
        let (mut fint, mut fext) = (vec![0.0; ncoords], vec![0.0; ncoords]);
        let mut fpr = vec![0.0; n];
        let mut grad = Vec::new();
        let mut r = vec![0.0; n];
        let mut dmu = vec![0.0; mu.len()];
        let what = if model.multibody.is_empty() { "" } else { " (with the joints)" };
        let mut first = f64::NAN;
        let mut last_increment = 0.0;
        for it in 0..=self.opts.max_iterations {
            let q = model.expand_at(&x[..nf], factor);
            model.elastic_tangent(&q, &mut fint, &mut self.tangent);
            model.external_force(&q, &mut fext);
            self.producer_force(x, factor, &mut fpr, &mut grad);
            let mut scale = 0.0f64;
            for (a, b) in fint.iter().zip(&fext) {
                scale = scale.max((factor * b).abs()).max(a.abs());
            }
            for v in &fpr {
                scale = scale.max(v.abs());
            }
            let scale = scale.max(1e-300);
            for (ri, &d) in r.iter_mut().zip(&model.dofs.free) {
                *ri = fint[d] - factor * fext[d];
            }
            for (i, f) in fpr.iter().enumerate() {
                if i >= nf {
                    r[i] = 0.0;
                }
                r[i] -= f;
            }
            let (g, rows) = self.constraints.linearize(x);
            for (row, m) in rows.iter().zip(mu.iter()) {
                for &(i, gi) in row {
                    r[i] += gi * m;
                }
            }
            let rn = r.iter().fold(0.0f64, |m, v| m.max(v.abs())) / scale;
            let gmax = g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            if !rn.is_finite() || !gmax.is_finite() {
                return Newton::Failed(rn, "the residual is not finite".to_string());
            }
            if it == 0 {
                first = rn;
            }
            let xmax = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let done = rn <= self.opts.residual_tolerance
                && gmax <= POSITION_TOLERANCE
                && last_increment <= self.opts.increment_tolerance * xmax;
            if let Some(v) = self.verdict(factor, it, (rn, first), done, what) {
                return v;
            }
            if model.has_followers() {
                model.subtract_load_tangent(&q, factor, &mut self.tangent);
            }
            for v in &mut r {
                *v = -*v;
            }
            if let Err(e) = self.correction(x, mu, factor, (&g, &rows), &mut r, &mut dmu) {
                self.record(factor, it, rn, f64::NAN);
                return Newton::Failed(rn, e);
            }
            let inc = r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            last_increment = inc;
            self.record(factor, it, rn, inc);
            for (xi, di) in x.iter_mut().zip(&r) {
                *xi += di;
            }
            for (m, d) in mu.iter_mut().zip(&dmu) {
                *m += d;
            }
        }
        unreachable!("the loop returns at its last iteration")
    }

    /// The Newton correction at `x`: `r` holds the negated residual and
    /// receives `dx`, `dmu` the multipliers' correction. A plate alone
    /// solves its tangent by the sparse symmetric (or, with follower loads,
    /// unsymmetric) solver; any other model the saddle point of the
    /// tangent, the constraints' Hessian and the producers' stiffness
    /// ([`System::stiffness_entries`]) ([`Saddle`], regularized where a
    /// mechanism leaves it singular).
    fn correction(
        &mut self,
        x: &[f64],
        mu: &[f64],
        factor: f64,
        (g, rows): (&[f64], &Rows),
        r: &mut [f64],
        dmu: &mut [f64],
    ) -> Result<(), String> {
        let model = self.model;
        if model.plates_alone() {
            return self.solver.solve(&self.tangent, !model.has_followers(), r).map_err(|e| e.to_string());
        }
        let n = x.len();
        let t = &self.tangent;
        let mut entries: Vec<Entry> = Vec::with_capacity(t.values.len() + 8 * n);
        entries.extend(t.entries());
        self.constraints.hessian_entries(mu, 1.0, &mut entries);
        // The springs' and body torques' tangent, by finite differences.
        entries.extend(self.system.stiffness_entries(0.0, factor, x));
        let saddle = &mut self.saddle;
        let solved = saddle.factor(n, entries, rows).and_then(|()| saddle.solve(r, Some(g), 1.0, dmu));
        solved
            .or_else(|_| saddle.regularize(REGULARIZATION).and_then(|()| saddle.solve(r, Some(g), 1.0, dmu)))
            .map_err(|e| format!("{e} (are the bodies held? a body needs joints or springs to have an equilibrium)"))
    }

    /// The end of an increment's iteration `it`, if it ends there:
    /// converged (`done`), out of iterations, or diverged (the relative
    /// residual `rn` a millionfold its first value); `None` to go on.
    /// `what` qualifies the message of the second.
    fn verdict(&mut self, factor: f64, it: usize, (rn, first): (f64, f64), done: bool, what: &str) -> Option<Newton> {
        let out = if done {
            Newton::Converged(it)
        } else if it == self.opts.max_iterations {
            Newton::Failed(rn, format!("no convergence in {it} Newton iterations{what}"))
        } else if it > 3 && rn > 1e6 * first.max(1e-12) {
            Newton::Failed(rn, "the Newton iteration diverged".to_string())
        } else {
            return None;
        };
        self.record(factor, it, rn, 0.0);
        Some(out)
    }

    fn record(&mut self, factor: f64, iteration: usize, residual: f64, increment: f64) {
        if self.opts.verbose {
            eprintln!("  factor {factor:.6}  iter {iteration:2}  residual {residual:.3e}  increment {increment:.3e}");
        }
        self.log.push(IterationRecord { factor, iteration, residual, increment });
    }
}
