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

use super::driver::{drive, output_time, step_toward, TimeStepper, Toward};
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
/// highest angular frequency `omega` with Kelvin–Voigt damping `beta` \[s\],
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
    /// Kinetic energy carried from step to step \[J\].
    pub kinetic: f64,
    /// `v . r` at the current state \[W\].
    pub v_dot_r: f64,
    /// `a . r` at the current state [W/s].
    pub a_dot_r: f64,
    /// Largest [`Energies::present`] so far, and at least the energy
    /// about to be exchanged at the start ([`System::energy_ahead`]) \[J\].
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
/// [`integrate`] goes on exactly as the run would have.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Time \[s\].
    pub t: f64,
    /// Free displacements.
    pub x: Vec<f64>,
    /// Free velocities.
    pub v: Vec<f64>,
    /// Accelerations `M^-1 r(x, v)`.
    pub a: Vec<f64>,
    /// Current step \[s\].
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
    /// Count `dw` \[J\] as work of the loads done at the state: what a load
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

/// Integrate with velocity Verlet to `opts.t_end`, from `(x, v)` at `t = 0`
/// (`resume = None`) or from a state saved at an output step (`x` and `v`
/// then receive it; the run takes the steps and gives the bits of the run
/// that saved it, [`drive`]). With `dt = auto` the safety factor must be a positive number.
pub fn integrate(
    sys: &mut System,
    x: &mut [f64],
    v: &mut [f64],
    opts: &DynamicOptions,
    obs: &mut dyn Observer<State>,
    resume: Option<State>,
) -> Result<DynamicStats, DynamicError> {
    if opts.dt.is_none() && !(opts.safety > 0.0 && opts.safety.is_finite()) {
        return Err(DynamicError::Options(format!(
            "dt = auto: the safety factor (the step as a multiple of the stability limit 2 / omega_max) must be a positive number, got {}",
            opts.safety
        )));
    }
    drive(Verlet::new(sys, x, v, opts), opts, obs, resume)
}

/// A velocity Verlet run as [`drive`] runs it: the state, in the caller's
/// `x` and `v`, and the system it integrates.
struct Verlet<'a, 'm> {
    sys: &'a mut System<'m>,
    opts: &'a DynamicOptions,
    x: &'a mut [f64],
    v: &'a mut [f64],
    /// Accelerations `M^-1 r(x, v)`.
    a: Vec<f64>,
    /// The force of the last evaluation.
    r: Vec<f64>,
    t: f64,
    /// The current step [s].
    h: f64,
    /// Index of the next output time.
    k_out: usize,
    steps: usize,
    ctl: Control,
    /// The energies: the elastic energy, the energy dissipated and the
    /// work done at the current state; the kinetic and potential energies
    /// at the last output, or with `dt = auto` at the current state too
    /// (the kinetic energy carried from step to step).
    e: Energies,
    stats: DynamicStats,
    /// The state a rejected step rolls back to (`dt = auto`).
    kept: Option<Kept>,
}

/// A step just taken.
struct Taken {
    /// Its size [s].
    h: f64,
    /// Whether it ends on an output time.
    output: bool,
    /// Whether its accelerations could be solved for (a step that could not
    /// is rolled back).
    solved: bool,
}

impl<'a, 'm> Verlet<'a, 'm> {
    /// A run of `sys` with `opts` from `(x, v)`, not yet started.
    fn new(sys: &'a mut System<'m>, x: &'a mut [f64], v: &'a mut [f64], opts: &'a DynamicOptions) -> Self {
        let n = sys.n();
        Self {
            sys,
            opts,
            x,
            v,
            a: vec![0.0; n],
            r: vec![0.0; n],
            t: 0.0,
            h: 0.0,
            k_out: 1,
            steps: 0,
            ctl: Control::default(),
            e: Energies::default(),
            stats: DynamicStats::default(),
            kept: None,
        }
    }

    /// `dt = auto`.
    fn auto(&self) -> bool {
        self.opts.dt.is_none()
    }

    /// The step `dt = auto` takes for the highest frequency `w`.
    fn limit(&self, w: f64) -> f64 {
        self.opts.safety * stable_step(w, self.sys.damping.stiffness)
    }

    /// The current state kept as the one to roll back to (`dt = auto`).
    fn kept_here(&self) -> Option<Kept> {
        self.auto().then(|| {
            let mut k = Kept::new(self.x.len());
            k.keep(self.t, self.x, self.v, &self.a, self.k_out, &self.e, &self.ctl, &self.stats);
            k
        })
    }

    /// One step toward `target` (ending on it if it is the last one before
    /// it): half kick, drift, the joints' positions, the force, half kick,
    /// the joints' velocities, with the energies carried along (see the
    /// module documentation). A given step whose accelerations cannot be
    /// solved for ends the run.
    fn step(&mut self, target: f64) -> Result<Taken, DynamicError> {
        let auto = self.auto();
        let Toward { h, end: t1, lands } = step_toward(self.t, target, self.h);
        let (sys, x, v, a, r) = (&mut *self.sys, &mut *self.x, &mut *self.v, &mut self.a, &mut self.r);
        let (ctl, e) = (&mut self.ctl, &mut self.e);
        ctl.kinetic += 0.5 * h * ctl.v_dot_r + 0.125 * h * h * ctl.a_dot_r;
        sys.keep_start(x);
        for (vi, ai) in v.iter_mut().zip(a.iter()) {
            *vi += 0.5 * h * ai;
        }
        for (xi, vi) in x.iter_mut().zip(v.iter()) {
            *xi += h * vi;
        }
        sys.project_positions(x, v, h, self.t, t1).map_err(|e| DynamicError::diverged(t1, e))?;
        let info = sys.force(t1, x, v, r);
        e.dissipated += h * info.damping_power;
        e.external_work += h * info.load_power;
        self.t = t1;
        self.steps += 1;
        let solved = if r.iter().all(|z| z.is_finite()) {
            a.copy_from_slice(r);
            sys.solve_mass(a).map_err(|err| err.to_string())
        } else {
            Err("the forces are not finite (time step too large for the explicit method?)".to_string())
        };
        // A given step is kept as given: a failure ends the run.
        let solved = match solved {
            Err(why) if !auto => return Err(DynamicError::Diverged { t: t1, why }),
            s => s.is_ok(),
        };
        let output = self.opts.every.is_none() || lands;
        if solved {
            ctl.kinetic += 0.5 * h * dot(v, r) + 0.125 * h * h * dot(a, r);
            for (vi, ai) in v.iter_mut().zip(a.iter()) {
                *vi += 0.5 * h * ai;
            }
            sys.project_velocities(x, v, h, t1).map_err(|e| DynamicError::diverged(t1, e))?;
            if auto && !sys.constraints.is_empty() {
                // The projection changes the kinetic energy in a way the
                // controller's increments do not see: take it whole.
                ctl.kinetic = sys.kinetic(v);
            }
            // The drives' work by the trapezoidal rule.
            let power = sys.driver_power(x, v);
            e.driver_work += 0.5 * h * (self.stats.driver_power + power);
            self.stats.driver_power = power;
            ctl.v_dot_r = dot(v, r);
            ctl.a_dot_r = dot(a, r);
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
        Ok(Taken { h, output, solved })
    }

    /// Whether the step just taken keeps the energy balance of the kept
    /// state (and was `solved`); if so it counts towards the next kept
    /// state and raises the energy scale. Without a kept state every step
    /// is kept.
    fn balanced(&mut self, solved: bool) -> bool {
        let Some(k) = self.kept.as_mut() else { return true };
        let scale = self.ctl.scale.max(self.e.present());
        if !(solved && (self.e.balance() - k.balance).abs() <= BALANCE_TOLERANCE * scale) {
            return false;
        }
        self.ctl.scale = scale;
        k.age += 1;
        true
    }

    /// A rejected step: back to the kept state, the highest frequency
    /// estimated there from the rejected growth, and on with the smaller of
    /// half the step and the new limit; an error if that takes the step
    /// below `2^-MAX_CUTS` of the smallest stability limit of the run.
    fn roll_back(&mut self) -> Result<(), DynamicError> {
        let mut k = self.kept.take().expect("dt = auto keeps a state to roll back to");
        let growth: Vec<f64> = self.x.iter().zip(&k.x).map(|(xi, ki)| xi - ki).collect();
        if growth.iter().all(|g| g.is_finite()) && growth.iter().any(|g| *g != 0.0) {
            self.sys.set_power_vector(&growth);
        }
        let rejected = self.stats.rejected_steps + (self.steps - k.stats.steps);
        let largest = self.stats.omega_max;
        let premature = self.ctl.grew && self.ctl.since_change < self.ctl.grow_wait;
        let grow_wait = if premature { 2 * self.ctl.grow_wait } else { self.ctl.grow_wait };
        self.t = k.t;
        self.x.copy_from_slice(&k.x);
        self.v.copy_from_slice(&k.v);
        self.a.copy_from_slice(&k.a);
        self.sys.constraints.forget_start();
        (self.k_out, self.e, self.ctl) = (k.k_out, k.energies, k.control);
        self.stats.clone_from(&k.stats);
        self.steps = self.stats.steps;
        self.stats.rejected_steps = rejected;
        self.stats.omega_max = largest;
        k.age = 0;
        self.kept = Some(k);
        let mut shorter = 0.5 * self.h;
        if let Some(w) = self.sys.omega_max(self.x, self.v, ROLLBACK_ITERATIONS) {
            self.stats.omega_max = Some(self.stats.omega_max.unwrap_or(0.0).max(w));
            shorter = shorter.min(self.limit(w));
        }
        let smallest = self.stats.omega_max.map_or(self.stats.dt, |w| self.limit(w));
        if shorter < smallest * 2f64.powi(-MAX_CUTS) {
            return Err(DynamicError::Diverged {
                t: self.t,
                why: format!(
                    "dt = auto: the step was cut to {shorter:.3e} s, below 2^-{MAX_CUTS} of the stability limit {smallest:.3e} s: the explicit step cannot follow the motion here; give dt or take integrator = \"generalized-alpha\""
                ),
            });
        }
        self.h = fit(shorter, self.opts.every);
        self.ctl.since_refresh = 0;
        self.ctl.since_change = 0;
        self.ctl.grow_wait = grow_wait;
        self.ctl.grew = false;
        Ok(())
    }

    /// Re-estimate the highest frequency (warm-started): shrink the step at
    /// once if the limit came closer, grow it with hysteresis.
    fn refresh(&mut self) {
        self.ctl.since_refresh = 0;
        if let Some(w) = self.sys.omega_max(self.x, self.v, REFRESH_ITERATIONS) {
            self.stats.omega_max = Some(self.stats.omega_max.unwrap_or(0.0).max(w));
            let limit = self.limit(w);
            let grow = limit > GROW_MARGIN * self.h && self.ctl.since_change >= self.ctl.grow_wait;
            if limit < self.h || grow {
                self.ctl.grew = grow;
                self.h = fit(limit.min(GROW_FACTOR * self.h), self.opts.every);
                self.ctl.since_change = 0;
            }
        }
    }
}

impl TimeStepper for Verlet<'_, '_> {
    type State = State;

    /// The step (given, or from the highest frequency at the initial
    /// state), the initial projection, the force and accelerations at
    /// `t = 0` and the step controller; the energy floor is the energy
    /// about to be exchanged with `dt = auto` ([`System::energy_ahead`]),
    /// else zero.
    fn start(&mut self) -> Result<f64, DynamicError> {
        let opts = self.opts;
        self.h = match opts.dt {
            Some(dt) => fit(dt, opts.every),
            None => {
                let w = self.sys.omega_max(self.x, self.v, INITIAL_ITERATIONS).unwrap_or(0.0);
                if !(w.is_finite() && w > 0.0) {
                    return Err(DynamicError::Options(
                        "dt = auto: the highest frequency could not be estimated; give dt".into(),
                    ));
                }
                self.stats.omega_max = Some(w);
                fit(self.limit(w), opts.every)
            }
        };
        self.stats.dt = self.h;
        self.stats.initial_projection = self.sys.start_velocities(self.x, self.v)?;
        let tau = opts.every.unwrap_or(REFRESH_STEPS as f64 * self.h);
        let ahead = if self.auto() { self.sys.energy_ahead(tau, opts.t_end, self.x, self.v)? } else { 0.0 };
        let elastic = self.sys.force(0.0, self.x, self.v, &mut self.r).elastic;
        self.a.copy_from_slice(&self.r);
        self.sys.solve_mass(&mut self.a).map_err(|e| DynamicError::diverged(0.0, e))?;
        self.sys.start_multipliers(self.x, self.v, &self.a)?;
        self.stats.driver_power = self.sys.driver_power(self.x, self.v);
        let (kinetic, potential) = (self.sys.kinetic(self.v), self.sys.potential(self.x));
        self.e = Energies { kinetic, elastic, potential, ..Default::default() };
        let scale = ahead.max(0.5 * tau * tau * dot(&self.a, &self.r));
        self.ctl = Control::new(&self.e, self.v, &self.a, &self.r, scale);
        self.kept = self.kept_here();
        Ok(ahead)
    }

    /// The saved state, its warm start of the frequency estimate and its
    /// kept state (or, with `dt = auto`, the state itself kept).
    fn resume(&mut self, st: State) -> Result<EnergyMonitor, DynamicError> {
        let n = self.sys.n();
        if st.x.len() != n || st.v.len() != n || st.a.len() != n || st.power.len() != n {
            return Err(DynamicError::Options("the saved state does not fit this model".into()));
        }
        self.x.copy_from_slice(&st.x);
        self.v.copy_from_slice(&st.v);
        self.sys.set_power_vector(&st.power);
        (self.t, self.h, self.a, self.k_out, self.steps) = (st.t, st.h, st.a, st.k_out, st.steps);
        (self.ctl, self.e, self.stats) = (st.control, st.energies, st.stats);
        let kept = st.kept.map(|k| *k).filter(|k| k.x.len() == n);
        self.kept = kept.or_else(|| self.kept_here());
        Ok(st.monitor)
    }

    fn time(&self) -> f64 {
        self.t
    }

    /// Steps toward the next output time (or the pause) in equal steps not
    /// above the current one; with `dt = auto` a step that breaks the
    /// energy balance is rolled back and retried shorter, and the step
    /// kept may refresh the frequency estimate and become the state kept.
    fn advance(&mut self, until: f64) -> Result<bool, DynamicError> {
        loop {
            let grid = output_time(self.opts, self.k_out);
            let taken = self.step(grid.min(until))?;
            if !self.balanced(taken.solved) {
                self.roll_back()?;
                continue;
            }
            self.stats.steps = self.steps;
            self.stats.keep_step(taken.h);
            if taken.output && self.opts.every.is_some() && self.t == grid {
                self.k_out += 1;
            }
            self.ctl.since_refresh += 1;
            self.ctl.since_change += 1;
            if self.auto() && self.ctl.since_refresh >= REFRESH_STEPS && self.t < self.opts.t_end {
                self.refresh();
            }
            if let Some(k) = self.kept.as_mut() {
                if taken.output || k.age >= SNAPSHOT_STEPS {
                    k.keep(self.t, self.x, self.v, &self.a, self.k_out, &self.e, &self.ctl, &self.stats);
                }
            }
            return Ok(taken.output);
        }
    }

    fn steps(&self) -> usize {
        self.steps
    }

    fn coordinates(&self) -> (&[f64], &[f64]) {
        (self.x, self.v)
    }

    fn multipliers(&self) -> &[f64] {
        &self.sys.constraints.multipliers
    }

    fn energies(&self) -> Energies {
        self.e
    }

    fn snapshot(&self, monitor: &EnergyMonitor) -> State {
        State {
            t: self.t,
            x: self.x.to_vec(),
            v: self.v.to_vec(),
            a: self.a.clone(),
            h: self.h,
            k_out: self.k_out,
            steps: self.steps,
            control: self.ctl,
            energies: self.e,
            monitor: monitor.clone(),
            stats: self.stats.clone(),
            power: self.sys.power_vector().to_vec(),
            kept: self.kept.clone().map(Box::new),
        }
    }

    /// The statistics, with the energy integrals carried in the energies.
    fn finish(self) -> DynamicStats {
        let e = self.e;
        DynamicStats {
            dissipated: e.dissipated,
            external_work: e.external_work,
            driver_work: e.driver_work,
            ..self.stats
        }
    }
}
