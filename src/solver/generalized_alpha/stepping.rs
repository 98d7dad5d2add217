//! How a generalized-alpha run steps, as
//! [`drive`](crate::solver::driver::drive) runs it: a fixed schedule (`dt`
//! given; a step whose Newton iteration fails is redone in halves) or the
//! step controller of `dt = auto`; its state, saved by checkpoints.

use super::{
    Stepper, CALM_STEPS, CEILING_AFTER_FAILURE, CEILING_RISE, EASY_ITERATIONS, ERROR_SAFETY, GROW_MARGIN, MAX_GROWTH,
    MAX_HALVINGS, MIN_SHRINK, MIN_STEP,
};
use crate::solver::driver::{output_time, step_toward, TimeStepper};
use crate::solver::dynamics::{schedule, DynamicError, DynamicOptions, DynamicStats, Energies, EnergyMonitor, System};
use serde::{Deserialize, Serialize};

impl Stepper<'_, '_> {
    /// Advance by `h`, halving on failure.
    fn advance(&mut self, h: f64, t: f64, depth: usize) -> Result<(), DynamicError> {
        self.time = t;
        match self.attempt(h) {
            Ok(s) => {
                self.commit(h, &s);
                Ok(())
            }
            Err(why) => {
                // Retry with a fresh factorization before cutting the step.
                if depth >= MAX_HALVINGS {
                    return Err(DynamicError::NoConvergence { t, cutbacks: self.stats.cutbacks, why });
                }
                self.factor = None;
                self.stats.cutbacks += 1;
                self.advance(0.5 * h, t, depth + 1)?;
                self.advance(0.5 * h, t + 0.5 * h, depth + 1)?;
                self.factor = None;
                Ok(())
            }
        }
    }

    /// One step of `dt = auto` from `t` towards `target` (the next output
    /// time or the end): tries the controller's step (clipped to land on
    /// `target`), keeps it if Newton converged and its local error is
    /// within the tolerance, and updates the controller. Returns the time
    /// reached (`t` itself after a rejection).
    fn adaptive_step(&mut self, ctl: &mut Controller, t: f64, target: f64) -> Result<f64, DynamicError> {
        // The steps left to the target, made equal (no sliver before it).
        let toward = step_toward(t, target, ctl.h);
        let h = toward.h;
        let tol = self.opts.error_tolerance;
        let iterations = self.stats.newton_iterations;
        self.time = t;
        match self.attempt(h) {
            Ok(s) => {
                let error = self.local_error(h);
                // The step the error asks for: order 3 (the error is h^3 jerk).
                let ideal = h * (ERROR_SAFETY * (tol / error.max(1e-300)).cbrt()).min(MAX_GROWTH);
                if error > tol {
                    self.stats.rejected_steps += 1;
                    ctl.h = ideal.max(MIN_SHRINK * h);
                } else {
                    self.commit(h, &s);
                    self.stats.keep_step(h);
                    // The ceiling left by a Newton failure rises again
                    // after CALM_STEPS steps without one.
                    ctl.calm += 1;
                    if ctl.calm >= CALM_STEPS {
                        ctl.calm = 0;
                        ctl.ceiling = (CEILING_RISE * ctl.ceiling).min(ctl.h_max);
                    }
                    // Grow only by a worthwhile factor (a new step size
                    // ends the reuse of the factorization as the Newton
                    // matrix) and when Newton converged easily; shrink at
                    // once when the error came close.
                    let easy = self.stats.newton_iterations - iterations <= EASY_ITERATIONS;
                    if (easy && ideal >= GROW_MARGIN * ctl.h) || ideal < ctl.h {
                        ctl.h = ideal.min(ctl.ceiling);
                    }
                    return Ok(toward.end);
                }
            }
            Err(_) => {
                // Newton did not converge: halve, and try nothing above
                // CEILING_AFTER_FAILURE of this step for a while.
                self.stats.rejected_steps += 1;
                self.stats.cutbacks += 1;
                self.factor = None;
                ctl.h = 0.5 * h;
                ctl.ceiling = CEILING_AFTER_FAILURE * h;
                ctl.calm = 0;
            }
        }
        if ctl.h < MIN_STEP * self.opts.t_end {
            return Err(DynamicError::NoConvergence {
                t,
                cutbacks: self.stats.cutbacks,
                why: format!("dt = auto needed a step below {:.1e} s", MIN_STEP * self.opts.t_end),
            });
        }
        Ok(t)
    }
}

/// The step controller of `dt = auto` (saved in checkpoints).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Controller {
    /// The next step to try \[s\].
    pub h: f64,
    /// The largest step allowed: the output interval, or a tenth of the
    /// run \[s\].
    pub h_max: f64,
    /// Outputs written after `t = 0`.
    pub outputs: usize,
    /// No step above this is tried \[s\]: lowered by a Newton failure.
    pub ceiling: f64,
    /// Steps kept since the ceiling last moved.
    pub calm: usize,
}

/// The integrator's state after a step: with it,
/// [`integrate`](super::integrate) goes on exactly as the run
/// would have (the factorization in use is redone from the state it was
/// made at).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Time \[s\].
    pub t: f64,
    /// Steps of the schedule done.
    pub step: usize,
    /// Free displacements.
    pub x: Vec<f64>,
    /// Free velocities.
    pub v: Vec<f64>,
    /// Accelerations `x''`.
    pub acc: Vec<f64>,
    /// The method's acceleration-like variable.
    pub a: Vec<f64>,
    /// Damping power at the last step \[W\].
    pub power: f64,
    /// Follower-load power at the last step \[W\].
    pub load_power: f64,
    /// Elastic energy at the last step \[J\].
    pub elastic: f64,
    /// Where and for which step the factorization in use was made.
    pub factor_at: Option<(Vec<f64>, f64)>,
    /// Steps left that start with a fresh factorization.
    pub skip_carry: usize,
    /// The step controller (`dt = auto`).
    #[serde(default)]
    pub controller: Option<Controller>,
    /// The constraints' multipliers (bodies and joints).
    #[serde(default)]
    pub lambda: Vec<f64>,
    /// The scheduled end of a step cut short by a pause \[s\] (0 otherwise).
    #[serde(default)]
    pub cut_end: f64,
    /// Statistics so far.
    pub stats: DynamicStats,
    /// Energies at the last output.
    pub energies: Energies,
    /// The energy balance so far.
    pub monitor: EnergyMonitor,
}

/// A generalized-alpha run as [`drive`](crate::solver::driver::drive) runs it: the stepper, the time, the
/// schedule or the controller, and the caller's coordinates (the initial
/// state, and at the end the state reached).
pub(super) struct GeneralizedAlpha<'s, 'm> {
    st: Stepper<'s, 'm>,
    x: &'s mut [f64],
    v: &'s mut [f64],
    t: f64,
    /// Steps done: of the schedule, or kept by the controller.
    done: usize,
    /// The scheduled end of a step cut short by a pause [s] (0 otherwise).
    cut_end: f64,
    /// The step controller (`dt = auto`; `None`: the fixed schedule).
    ctl: Option<Controller>,
    /// The fixed schedule: the step [s], the number of steps and the steps
    /// per output interval.
    h: f64,
    n_steps: usize,
    per_output: usize,
    /// Energies at the last output.
    e: Energies,
}

impl<'s, 'm> GeneralizedAlpha<'s, 'm> {
    /// A run with `opts` from `(x, v)`; an error for a spectral radius
    /// outside `[0, 1]` or, with `dt = auto`, an error tolerance that is
    /// not a positive length.
    pub(super) fn new(
        sys: &'s mut System<'m>,
        x: &'s mut [f64],
        v: &'s mut [f64],
        opts: &'s DynamicOptions,
    ) -> Result<Self, DynamicError> {
        if !(0.0..=1.0).contains(&opts.rho_inf) {
            return Err(DynamicError::Options(format!("rho_inf must lie in [0, 1], got {}", opts.rho_inf)));
        }
        if opts.dt.is_none() && !(opts.error_tolerance > 0.0 && opts.error_tolerance.is_finite()) {
            return Err(DynamicError::Options(format!(
                "the error tolerance of dt = auto must be a positive length [m], got {}",
                opts.error_tolerance
            )));
        }
        // Fixed step: the schedule. Automatic: the controller's first step, a
        // tenth of the output interval (or of a tenth of the run).
        let h_max = opts.every.unwrap_or(0.1 * opts.t_end).min(opts.t_end);
        let (h, n_steps, per_output) = match opts.dt {
            Some(dt) => schedule(opts.t_end, dt, opts.every),
            None => (0.1 * h_max, 0, 0),
        };
        let ctl = opts.dt.is_none().then_some(Controller { h, h_max, outputs: 0, ceiling: h_max, calm: 0 });
        let st = Stepper::new(sys, opts, x, v, h);
        Ok(Self { st, x, v, t: 0.0, done: 0, cut_end: 0.0, ctl, h, n_steps, per_output, e: Energies::default() })
    }

    /// `dt = auto`: steps toward the next output time (or the pause) until
    /// the controller keeps one. Returns whether it ends on an output time.
    fn controlled(&mut self, until: f64) -> Result<bool, DynamicError> {
        let opts = self.st.opts;
        let ctl = self.ctl.as_mut().expect("dt = auto has a controller");
        let grid = output_time(opts, ctl.outputs + 1);
        let target = grid.min(until);
        self.t = loop {
            let reached = self.st.adaptive_step(ctl, self.t, target)?;
            if reached != self.t {
                break reached;
            }
        };
        if opts.every.is_some() && self.t == grid {
            ctl.outputs += 1;
        }
        Ok(opts.every.is_none() || self.t == target)
    }

    /// Step `step` of the fixed schedule (or the rest of it, after a
    /// pause cut it short). Its scheduled end is an output time exactly at
    /// an output step; a pause inside it cuts the step there and leaves the
    /// rest for the next. Returns whether it ends on an output time.
    fn scheduled(&mut self, step: usize, until: f64) -> Result<bool, DynamicError> {
        let (opts, t) = (self.st.opts, self.t);
        let end = match opts.every {
            _ if self.cut_end > 0.0 => self.cut_end,
            _ if step == self.n_steps => opts.t_end,
            Some(every) if step % self.per_output == 0 => (step / self.per_output) as f64 * every,
            _ => t + self.h,
        };
        let cut = end > until && until - t < (1.0 - 1e-9) * (end - t);
        let t1 = if cut { until } else { end };
        self.st.advance(t1 - t, t, 0)?;
        self.cut_end = if cut { end } else { 0.0 };
        self.t = t1;
        Ok(cut || step % self.per_output == 0 || step == self.n_steps)
    }
}

impl TimeStepper for GeneralizedAlpha<'_, '_> {
    type State = State;

    /// The initial projection, the force at `t = 0` and the accelerations
    /// there (with constraints, `M^-1 (f - G^T lambda)` with the initial
    /// multipliers); the energy floor is zero.
    fn start(&mut self) -> Result<f64, DynamicError> {
        let (st, x, v) = (&mut self.st, &mut *self.x, &mut *self.v);
        let mut acc = vec![0.0; st.sys.n()];
        st.stats.initial_projection = st.sys.start_velocities(x, v)?;
        let info = st.sys.force(0.0, x, v, &mut acc);
        (st.elastic, st.power, st.load_power) = (info.elastic, info.damping_power, info.load_power);
        let f = acc.clone();
        st.sys.solve_mass(&mut acc).map_err(|e| DynamicError::diverged(0.0, e))?;
        st.sys.start_multipliers(x, v, &acc)?;
        if !st.sys.constraints.is_empty() {
            let c = &mut st.sys.constraints;
            // The constrained acceleration M^-1 (f - G^T lambda).
            st.lambda.clone_from(&c.multipliers);
            let (_, rows) = c.linearize(x);
            acc.copy_from_slice(&f);
            for (row, l) in rows.iter().zip(&st.lambda) {
                for &(i, gi) in row {
                    acc[i] -= gi * l;
                }
            }
            st.sys.solve_mass(&mut acc).map_err(|e| DynamicError::diverged(0.0, e))?;
            st.x.copy_from_slice(x);
            st.v.copy_from_slice(v);
            st.stats.driver_power = st.sys.driver_power(x, v);
        }
        (st.a, st.acc) = (acc.clone(), acc);
        let (kinetic, potential) = (st.sys.kinetic(v), st.sys.potential(x));
        self.e = Energies { kinetic, elastic: st.elastic, potential, ..Default::default() };
        Ok(0.0)
    }

    /// The saved state, with the factorization in use redone from the
    /// state it was made at; an error if the state does not fit the model
    /// or is of the other kind of time step.
    fn resume(&mut self, s: State) -> Result<EnergyMonitor, DynamicError> {
        let n = self.st.sys.n();
        let factor_len = s.factor_at.as_ref().map_or(n, |(xf, _)| xf.len());
        if [s.x.len(), s.v.len(), s.acc.len(), s.a.len(), factor_len].iter().any(|&l| l != n) {
            return Err(DynamicError::Options("the saved state does not fit this model".into()));
        }
        self.x.copy_from_slice(&s.x);
        self.v.copy_from_slice(&s.v);
        let st = &mut self.st;
        (st.x, st.v, st.acc, st.a) = (s.x, s.v, s.acc, s.a);
        (st.power, st.load_power, st.elastic) = (s.power, s.load_power, s.elastic);
        if let Some((xf, hf)) = s.factor_at {
            st.refresh(&xf, hf).map_err(|why| DynamicError::Diverged { t: s.t, why })?;
        }
        (st.skip_carry, st.stats) = (s.skip_carry, s.stats);
        if st.lambda.len() != s.lambda.len() && !st.lambda.is_empty() {
            return Err(DynamicError::Options("the saved state does not fit this model".into()));
        }
        st.lambda = s.lambda;
        st.time = s.t;
        if st.opts.dt.is_none() != s.controller.is_some() {
            return Err(DynamicError::Options("the saved state is of the other kind of time step".into()));
        }
        (self.t, self.done, self.cut_end, self.ctl, self.e) = (s.t, s.step, s.cut_end, s.controller, s.energies);
        Ok(s.monitor)
    }

    fn time(&self) -> f64 {
        self.t
    }

    /// The next step of the schedule, or one kept by the controller
    /// (rejected attempts do not count as steps), and at an output step the
    /// energies of the new state.
    fn advance(&mut self, until: f64) -> Result<bool, DynamicError> {
        // The next step, or the rest of one that a pause cut short.
        let step = if self.cut_end > 0.0 { self.done } else { self.done + 1 };
        let output = if self.ctl.is_some() { self.controlled(until)? } else { self.scheduled(step, until)? };
        self.done = step;
        if output {
            let st = &mut self.st;
            let kinetic = st.sys.kinetic(&st.v);
            let potential = st.sys.potential(&st.x);
            self.e = Energies {
                kinetic,
                elastic: st.elastic,
                potential,
                dissipated: st.stats.dissipated,
                external_work: st.stats.external_work,
                driver_work: st.stats.driver_work,
            };
        }
        Ok(output)
    }

    fn steps(&self) -> usize {
        self.done
    }

    fn coordinates(&self) -> (&[f64], &[f64]) {
        (&self.st.x, &self.st.v)
    }

    fn multipliers(&self) -> &[f64] {
        &self.st.lambda
    }

    fn energies(&self) -> Energies {
        self.e
    }

    fn snapshot(&self, monitor: &EnergyMonitor) -> State {
        let st = &self.st;
        State {
            t: self.t,
            step: self.done,
            x: st.x.clone(),
            v: st.v.clone(),
            acc: st.acc.clone(),
            a: st.a.clone(),
            power: st.power,
            load_power: st.load_power,
            elastic: st.elastic,
            factor_at: st.factor.as_ref().map(|(_, hf)| (st.factor_x.clone(), *hf)),
            skip_carry: st.skip_carry,
            controller: self.ctl.clone(),
            lambda: st.lambda.clone(),
            cut_end: self.cut_end,
            stats: st.stats.clone(),
            energies: self.e,
            monitor: monitor.clone(),
        }
    }

    /// The stepper's statistics (the energy integrals are kept in them);
    /// the caller's coordinates receive the state reached.
    fn finish(self) -> DynamicStats {
        let Self { st, x, v, .. } = self;
        x.copy_from_slice(&st.x);
        v.copy_from_slice(&st.v);
        st.stats
    }
}
