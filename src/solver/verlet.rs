//! Explicit velocity Verlet (Störmer–Verlet), symplectic and second order:
//!
//! ```text
//! v_{n+1/2} = v_n + h/2 a_n
//! x_{n+1}   = x_n + h v_{n+1/2}
//! a_{n+1}   = M^-1 r(x_{n+1}, v_{n+1/2})
//! v_{n+1}   = v_{n+1/2} + h/2 a_{n+1}
//! ```
//!
//! The constant mass matrix is factorized once. Stable for `h < 2 /
//! omega_max`. A step given by the user is kept as given. Steps always land
//! on the output times: an output interval is divided into equal steps not
//! above the current one. Damping forces use the half-step velocity.
//!
//! # `dt = auto`
//!
//! The highest frequency is estimated by power iteration on `M^-1 K` at the
//! initial state and the step is `safety * 2 / omega_max` (shortened for
//! Kelvin–Voigt damping, see [`stable_step`]), fitted to the output
//! interval. As the plate deforms its highest frequency moves, sometimes
//! many-fold within a few hundred steps: B1 with the continuum formulation
//! near t = 0.93 s, about 18-fold, where an element near the middle of the
//! free edge is crushed in plane (area ratio `J = |r_X x r_Y|` down to a
//! few percent) and its bending stiffness grows as `1 / J^2` (the unit
//! normal `(r_X x r_Y) / J` of the curvature); B2, where the elements at
//! the pin stretch to several times their area.
//! Three mechanisms keep the step stable and close to the limit:
//!
//! - **Refresh.** Every [`REFRESH_STEPS`] steps a few warm-started power
//!   iterations ([`REFRESH_ITERATIONS`] + 1 force evaluations, 6 % of the
//!   steps in between) re-estimate `omega_max`; the step shrinks at once if
//!   the limit came closer, and grows back, with hysteresis, only if the
//!   limit exceeds the step by [`GROW_MARGIN`] and the step has not changed
//!   for [`GROW_WAIT`] steps (a wait doubled after each growth that a
//!   rejection soon proves premature), by [`GROW_FACTOR`] at most.
//! - **Detection, every step.** Between refreshes an instability is caught
//!   by the energy balance `B = K + U + P + D - W - W_d` (kinetic, elastic,
//!   potential of the dead loads, dissipated, follower work, driver work;
//!   [`Energies::balance`]). A step above the limit makes a mode grow
//!   geometrically, and with it `B`, whereas a stable Verlet step keeps `B`
//!   within a bounded, `O(h^2)` oscillation. The step is rejected when `B`
//!   has moved by more than [`BALANCE_TOLERANCE`] of the energy scale
//!   (the largest `K + U + |P| + |D| + |W| + |W_d|` so far) since the last
//!   good state, or when the force or the acceleration is not finite.
//!   (From rest the energy present is zero: the scale starts at the energy
//!   about to be exchanged, the largest of the kinetic energies
//!   `tau^2 / 2 a . r` that the forces at `t = 0` and at `t = tau` (an output
//!   interval) would give over `tau`, and, with drives, the least kinetic
//!   energy that turns each drive at its largest rate in the run,
//!   `1/2 w^T M w` of the velocities `w` projected onto the joints with
//!   those rates ([`System::energy_ahead`]). A system set moving by a drive
//!   or a load table from rest needs the last two: its forces and
//!   accelerations at `t = 0` may all vanish, and the balance errors of its
//!   first steps, relative to the energy present, do not shrink with the
//!   step.) The same test rejects a stable step whose energy
//!   error is too large (much energy in modes near the limit, where the
//!   Verlet error is largest): shortening it keeps the balance too. `U`
//!   comes with the force; `P` is a dot product. The kinetic energy would
//!   cost a product with `M` per step; instead it is carried along exactly,
//!   with `M a = r`:
//!   `K_{n+1/2} = K_n + h/2 v_n . r_n + h^2/8 a_n . r_n` and
//!   `K_{n+1} = K_{n+1/2} + h/2 v_{n+1/2} . r_{n+1} + h^2/8 a_{n+1} . r_{n+1}`
//!   (three dot products), and set to `1/2 v^T M v` at every output. An
//!   element-wise frequency bound was not chosen: for the continuum
//!   formulation it costs a tangent per element, and a growth test on the
//!   accelerations needs a threshold that depends on the motion.
//! - **Rollback.** Every [`SNAPSHOT_STEPS`] accepted steps and at every
//!   output the state (`x, v, a`, time, energies, controller) is kept. A
//!   rejected step restores it, re-estimates `omega_max` there with
//!   [`ROLLBACK_ITERATIONS`] power iterations started from the rejected
//!   growth `x - x_good` (rich in the unstable mode), and goes on with the
//!   smaller of half the step and the new limit. Outputs are never undone
//!   (the kept state is never older than the last output). A rejection
//!   that would take the step below `2^-MAX_CUTS` of the smallest
//!   stability limit estimated in the run (the step halved [`MAX_CUTS`]
//!   times in a row from it) stops the run with an error naming the time
//!   and the step, never a crawl.
//!
//! Between step changes the integration is plain velocity Verlet. The
//! steps discarded are counted in [`DynamicStats::rejected_steps`]; the
//! smallest and largest steps kept in `dt_min`, `dt_max`.

use super::dynamics::{DynamicError, DynamicOptions, DynamicStats, Energies, EnergyMonitor, Observer, System};
use serde::{Deserialize, Serialize};

/// Power iterations of the first estimate of the highest frequency.
const INITIAL_ITERATIONS: usize = 80;
/// Power iterations when the frequency estimate is refreshed.
pub const REFRESH_ITERATIONS: usize = 12;
/// Steps between two refreshes of the frequency estimate.
pub const REFRESH_STEPS: usize = 200;
/// Power iterations of the estimate after a rejected step.
pub const ROLLBACK_ITERATIONS: usize = INITIAL_ITERATIONS;
/// Accepted steps between two kept states (rollback points).
pub const SNAPSHOT_STEPS: usize = 20;
/// A step is rejected when the energy balance has moved by more than this
/// fraction of the energy scale since the last kept state.
pub const BALANCE_TOLERANCE: f64 = 5e-5;
/// The step grows only if the refreshed limit exceeds it by this factor.
pub const GROW_MARGIN: f64 = 1.5;
/// A growth at most multiplies the step by this factor (the refreshed
/// estimate converges from below: it may miss a mode that just stiffened).
pub const GROW_FACTOR: f64 = 2.0;
/// ... and if it has not changed for this many steps (at first; see
/// [`Control::grow_wait`]).
pub const GROW_WAIT: usize = REFRESH_STEPS;
/// A rejected step halves the step at least; one that would take it below
/// `2^-MAX_CUTS` of the smallest stability limit estimated in the run
/// stops the run.
pub const MAX_CUTS: i32 = 20;

/// The stability limit of the central-difference (Verlet) step for the
/// highest angular frequency `omega` with Kelvin–Voigt damping `beta` [s],
/// whose damping ratio at that frequency is `zeta = beta omega / 2`:
/// `h = (2 / omega) (sqrt(1 + zeta^2) - zeta)` (Belytschko, Liu & Moran,
/// Nonlinear Finite Elements, §6.2); `2 / omega` without damping. The
/// mass-proportional damping does not shorten it (it damps the low
/// frequencies, the limit comes from the highest).
pub fn stable_step(omega: f64, beta: f64) -> f64 {
    let zeta = 0.5 * beta * omega;
    2.0 / omega * ((1.0 + zeta * zeta).sqrt() - zeta)
}

/// The largest step not above `limit` that divides the output interval.
fn fit(limit: f64, every: Option<f64>) -> f64 {
    match every {
        Some(e) if e > limit => e / (e / limit - 1e-9).ceil(),
        Some(e) => e,
        None => limit,
    }
}

/// The step controller of `dt = auto` (see the module documentation).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Control {
    /// Steps since the last refresh of the stability estimate.
    pub since_refresh: usize,
    /// Steps since the step last changed.
    pub since_change: usize,
    /// Steps without a change before the step may grow: [`GROW_WAIT`],
    /// doubled whenever a step rejected soon after a growth shows that the
    /// growth was premature.
    pub grow_wait: usize,
    /// The last change of the step was a growth.
    pub grew: bool,
    /// Kinetic energy carried from step to step [J].
    pub kinetic: f64,
    /// `v . r` at the current state [W].
    pub v_dot_r: f64,
    /// `a . r` at the current state [W/s].
    pub a_dot_r: f64,
    /// Largest [`Energies::present`] so far, and at least the energy
    /// about to be exchanged at the start ([`System::energy_ahead`]) [J].
    pub scale: f64,
}

impl Control {
    /// The controller at the start, at rest or not. The energy scale
    /// starts at the energy present or, if larger, at `ahead`, the energy
    /// about to be exchanged ([`System::energy_ahead`]): from rest it is
    /// that energy, not the zero present, that the balance is measured
    /// against.
    fn new(e: &Energies, v: &[f64], a: &[f64], r: &[f64], ahead: f64) -> Self {
        Self {
            kinetic: e.kinetic,
            v_dot_r: dot(v, r),
            a_dot_r: dot(a, r),
            scale: e.present().max(ahead),
            grow_wait: GROW_WAIT,
            ..Default::default()
        }
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The integrator's state after a step: with it,
/// [`integrate_from`] goes on exactly as the run would have.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Time [s].
    pub t: f64,
    /// Free displacements.
    pub x: Vec<f64>,
    /// Free velocities.
    pub v: Vec<f64>,
    /// Accelerations `M^-1 r(x, v)`.
    pub a: Vec<f64>,
    /// Current step [s].
    pub h: f64,
    /// Index of the next output time.
    pub k_out: usize,
    /// Steps taken.
    pub steps: usize,
    /// The step controller.
    pub control: Control,
    /// Energies at the last output, with the dissipated energy and the
    /// follower work integrated so far.
    pub energies: Energies,
    /// The energy balance so far.
    pub monitor: EnergyMonitor,
    /// Statistics so far.
    pub stats: DynamicStats,
    /// Warm start of the stability estimate.
    pub power: Vec<f64>,
    /// The state a rejected step rolls back to (`dt = auto`): the same at an
    /// output step, older at a step between outputs (a run stopped there).
    pub kept: Option<Box<Kept>>,
}

impl State {
    /// Count `dw` [J] as work of the loads done at the state: what a load
    /// changed between two pieces of a run adds to the potential energy at
    /// once, so that the balance and the step controller stay continuous.
    pub fn add_external_work(&mut self, dw: f64) {
        self.energies.external_work += dw;
        if let Some(k) = self.kept.as_mut() {
            k.energies.external_work += dw;
        }
    }
}

/// A good state to roll back to (always the state at an output or later).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Kept {
    t: f64,
    x: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    k_out: usize,
    energies: Energies,
    control: Control,
    stats: DynamicStats,
    /// `energies.balance()`.
    balance: f64,
    /// Accepted steps since it was kept.
    age: usize,
}

impl Kept {
    /// Room for a state of `n` free coordinates (filled by [`Kept::keep`]).
    fn new(n: usize) -> Self {
        Self {
            t: 0.0,
            x: vec![0.0; n],
            v: vec![0.0; n],
            a: vec![0.0; n],
            k_out: 0,
            energies: Energies::default(),
            control: Control::default(),
            stats: DynamicStats::default(),
            balance: 0.0,
            age: 0,
        }
    }

    /// Keep the current state (no allocation).
    #[allow(clippy::too_many_arguments)]
    fn keep(
        &mut self,
        t: f64,
        x: &[f64],
        v: &[f64],
        a: &[f64],
        k_out: usize,
        e: &Energies,
        c: &Control,
        s: &DynamicStats,
    ) {
        self.t = t;
        self.x.copy_from_slice(x);
        self.v.copy_from_slice(v);
        self.a.copy_from_slice(a);
        self.k_out = k_out;
        self.energies = *e;
        self.control = *c;
        self.stats.clone_from(s);
        self.balance = e.balance();
        self.age = 0;
    }
}

/// Give the observer the constraints' multipliers, if there are any.
fn hand_multipliers(sys: &System, obs: &mut dyn Observer<State>) {
    if !sys.constraints.is_empty() {
        obs.multipliers(&sys.constraints.multipliers);
    }
}

/// Integrate from `(x, v)` at `t = 0` to `opts.t_end`.
pub fn integrate(
    sys: &mut System,
    x: &mut [f64],
    v: &mut [f64],
    opts: &DynamicOptions,
    obs: &mut dyn Observer<State>,
) -> Result<DynamicStats, DynamicError> {
    integrate_from(sys, x, v, opts, obs, None)
}

/// Integrate to `opts.t_end` from `(x, v)` at `t = 0`, or from a state
/// saved at an output step (`resume`; `x` and `v` then receive it). The
/// resumed run takes the same steps and gives the same bits as the run that
/// saved the state.
pub fn integrate_from(
    sys: &mut System,
    x: &mut [f64],
    v: &mut [f64],
    opts: &DynamicOptions,
    obs: &mut dyn Observer<State>,
    resume: Option<State>,
) -> Result<DynamicStats, DynamicError> {
    let n = sys.n();
    let auto = opts.dt.is_none();
    let beta = sys.damping.stiffness;
    let limit_of = |w: f64| opts.safety * stable_step(w, beta);
    let mut r = vec![0.0; n];
    let mut resumed_kept = None;
    let (mut t, mut h, mut a, mut k_out, mut steps, mut ctl, mut e, mut monitor, mut stats) = match resume {
        Some(st) => {
            if st.x.len() != n || st.v.len() != n || st.a.len() != n || st.power.len() != n {
                return Err(DynamicError::Options("the saved state does not fit this model".into()));
            }
            x.copy_from_slice(&st.x);
            v.copy_from_slice(&st.v);
            sys.set_power_vector(&st.power);
            resumed_kept = st.kept.map(|k| *k);
            (st.t, st.h, st.a, st.k_out, st.steps, st.control, st.energies, st.monitor, st.stats)
        }
        None => {
            let mut stats = DynamicStats::default();
            let h = match opts.dt {
                Some(dt) => fit(dt, opts.every),
                None => {
                    let w = sys.omega_max(x, v, INITIAL_ITERATIONS).unwrap_or(0.0);
                    if !(w.is_finite() && w > 0.0) {
                        return Err(DynamicError::Options(
                            "dt = auto: the highest frequency could not be estimated; give dt".into(),
                        ));
                    }
                    stats.omega_max = Some(w);
                    fit(limit_of(w), opts.every)
                }
            };
            stats.dt = h;
            let mut a = vec![0.0; n];
            stats.initial_projection = sys.start_velocities(x, v)?;
            let tau = opts.every.unwrap_or(REFRESH_STEPS as f64 * h);
            let ahead = if auto { sys.energy_ahead(tau, opts.t_end, x, v)? } else { 0.0 };
            let elastic = sys.force(0.0, x, v, &mut r).elastic;
            a.copy_from_slice(&r);
            sys.solve_mass(&mut a).map_err(|e| DynamicError::Diverged { t: 0.0, why: e.to_string() })?;
            sys.start_multipliers(x, v, &a)?;
            stats.driver_power = sys.driver_power(x, v);
            let e = Energies { kinetic: sys.kinetic(v), elastic, potential: sys.potential(x), ..Default::default() };
            let monitor = EnergyMonitor::new(&e, ahead);
            hand_multipliers(sys, obs);
            obs.output(0.0, x, v, &e).map_err(DynamicError::Output)?;
            let ahead = ahead.max(0.5 * tau * tau * dot(&a, &r));
            let ctl = Control::new(&e, v, &a, &r, ahead);
            (0.0, h, a, 1usize, 0usize, ctl, e, monitor, stats)
        }
    };
    let mut kept = resumed_kept.filter(|k: &Kept| k.x.len() == n).or_else(|| {
        auto.then(|| {
            let mut k = Kept::new(n);
            k.keep(t, x, v, &a, k_out, &e, &ctl, &stats);
            k
        })
    });
    let until = opts.until();
    while t < until {
        let grid = match opts.every {
            Some(every) => (k_out as f64 * every).min(opts.t_end),
            None => opts.t_end,
        };
        let target = grid.min(until);
        // The rest of the output interval in equal steps not above h.
        let parts = ((target - t) / h - 1e-9).ceil().max(1.0);
        let landed = parts == 1.0;
        let hs = if landed { target - t } else { (target - t) / parts };
        ctl.kinetic += 0.5 * hs * ctl.v_dot_r + 0.125 * hs * hs * ctl.a_dot_r;
        sys.keep_start(x);
        for (vi, ai) in v.iter_mut().zip(&a) {
            *vi += 0.5 * hs * ai;
        }
        for (xi, vi) in x.iter_mut().zip(v.iter()) {
            *xi += hs * vi;
        }
        let t1 = if landed { target } else { t + hs };
        sys.project_positions(x, v, hs, t, t1).map_err(|e| DynamicError::Diverged { t: t1, why: e.to_string() })?;
        let info = sys.force(t1, x, v, &mut r);
        e.dissipated += hs * info.damping_power;
        e.external_work += hs * info.load_power;
        t = if landed { target } else { t + hs };
        steps += 1;
        let solved = if r.iter().all(|z| z.is_finite()) {
            a.copy_from_slice(&r);
            sys.solve_mass(&mut a).map_err(|err| err.to_string())
        } else {
            Err("the forces are not finite (time step too large for the explicit method?)".to_string())
        };
        // A given step is kept as given: a failure ends the run.
        let solved = match solved {
            Err(why) if !auto => return Err(DynamicError::Diverged { t, why }),
            s => s.is_ok(),
        };
        let output = match opts.every {
            Some(_) => landed,
            None => true,
        };
        if solved {
            ctl.kinetic += 0.5 * hs * dot(v, &r) + 0.125 * hs * hs * dot(&a, &r);
            for (vi, ai) in v.iter_mut().zip(&a) {
                *vi += 0.5 * hs * ai;
            }
            sys.project_velocities(x, v, hs, t).map_err(|e| DynamicError::Diverged { t, why: e.to_string() })?;
            if auto && !sys.constraints.is_empty() {
                // The projection changes the kinetic energy in a way the
                // controller's increments do not see: take it whole.
                ctl.kinetic = sys.kinetic(v);
            }
            // The drives' work by the trapezoidal rule.
            let power = sys.driver_power(x, v);
            e.driver_work += 0.5 * hs * (stats.driver_power + power);
            stats.driver_power = power;
            ctl.v_dot_r = dot(v, &r);
            ctl.a_dot_r = dot(&a, &r);
        }
        e.elastic = info.elastic;
        if output || auto {
            e.potential = sys.potential(x);
        }
        if output {
            e.kinetic = sys.kinetic(v);
            ctl.kinetic = e.kinetic;
        } else if auto {
            e.kinetic = ctl.kinetic;
        }
        if let Some(k) = kept.as_mut() {
            let scale = ctl.scale.max(e.present());
            let good = solved && (e.balance() - k.balance).abs() <= BALANCE_TOLERANCE * scale;
            if !good {
                // Roll back, re-estimate from the rejected growth, go on
                // with a shorter step.
                let growth: Vec<f64> = x.iter().zip(&k.x).map(|(xi, ki)| xi - ki).collect();
                if growth.iter().all(|g| g.is_finite()) && growth.iter().any(|g| *g != 0.0) {
                    sys.set_power_vector(&growth);
                }
                let rejected = stats.rejected_steps + (steps - k.stats.steps);
                let largest = stats.omega_max;
                let premature = ctl.grew && ctl.since_change < ctl.grow_wait;
                let grow_wait = if premature { 2 * ctl.grow_wait } else { ctl.grow_wait };
                t = k.t;
                x.copy_from_slice(&k.x);
                v.copy_from_slice(&k.v);
                a.copy_from_slice(&k.a);
                sys.constraints.forget_start();
                k_out = k.k_out;
                e = k.energies;
                ctl = k.control;
                stats.clone_from(&k.stats);
                steps = stats.steps;
                stats.rejected_steps = rejected;
                stats.omega_max = largest;
                k.age = 0;
                let mut shorter = 0.5 * h;
                if let Some(w) = sys.omega_max(x, v, ROLLBACK_ITERATIONS) {
                    stats.omega_max = Some(stats.omega_max.unwrap_or(0.0).max(w));
                    shorter = shorter.min(limit_of(w));
                }
                let smallest = stats.omega_max.map_or(stats.dt, limit_of);
                if shorter < smallest * 2f64.powi(-MAX_CUTS) {
                    return Err(DynamicError::Diverged {
                        t,
                        why: format!(
                            "dt = auto: the step was cut to {shorter:.3e} s, below 2^-{MAX_CUTS} of the stability limit {smallest:.3e} s: the explicit step cannot follow the motion here; give dt or take integrator = \"generalized-alpha\""
                        ),
                    });
                }
                h = fit(shorter, opts.every);
                ctl.since_refresh = 0;
                ctl.since_change = 0;
                ctl.grow_wait = grow_wait;
                ctl.grew = false;
                continue;
            }
            ctl.scale = scale;
            k.age += 1;
        }
        stats.steps = steps;
        stats.dt_min = if stats.dt_min > 0.0 { stats.dt_min.min(hs) } else { hs };
        stats.dt_max = stats.dt_max.max(hs);
        if output {
            if opts.every.is_some() && t == grid {
                k_out += 1;
            }
            monitor.record(t, &e)?;
            hand_multipliers(sys, obs);
            obs.output(t, x, v, &e).map_err(DynamicError::Output)?;
        }
        ctl.since_refresh += 1;
        ctl.since_change += 1;
        if auto && ctl.since_refresh >= REFRESH_STEPS && t < opts.t_end {
            ctl.since_refresh = 0;
            if let Some(w) = sys.omega_max(x, v, REFRESH_ITERATIONS) {
                stats.omega_max = Some(stats.omega_max.unwrap_or(0.0).max(w));
                let limit = limit_of(w);
                let grow = limit > GROW_MARGIN * h && ctl.since_change >= ctl.grow_wait;
                if limit < h || grow {
                    ctl.grew = grow;
                    h = fit(limit.min(GROW_FACTOR * h), opts.every);
                    ctl.since_change = 0;
                }
            }
        }
        if let Some(k) = kept.as_mut() {
            if output || k.age >= SNAPSHOT_STEPS {
                k.keep(t, x, v, &a, k_out, &e, &ctl, &stats);
            }
        }
        let state = || State {
            t,
            x: x.to_vec(),
            v: v.to_vec(),
            a: a.clone(),
            h,
            k_out,
            steps,
            control: ctl,
            energies: e,
            monitor: monitor.clone(),
            stats: stats.clone(),
            power: sys.power_vector().to_vec(),
            kept: kept.clone().map(Box::new),
        };
        if output && t < opts.t_end {
            obs.checkpoint(t, &state).map_err(DynamicError::Output)?;
        }
        if !obs.step(t, steps) {
            obs.stopped(t, &state).map_err(DynamicError::Output)?;
            return Err(DynamicError::Stopped(t));
        }
        if t >= until && t < opts.t_end {
            obs.paused(t, &state).map_err(DynamicError::Output)?;
        }
    }
    stats.energy_initial = monitor.initial();
    stats.energy_final = e.total();
    stats.max_abs_drift = monitor.max_abs_drift;
    stats.dissipated = e.dissipated;
    stats.external_work = e.external_work;
    stats.driver_work = e.driver_work;
    stats.t_reached = t;
    Ok(stats)
}
