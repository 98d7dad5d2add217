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
//! omega_max`. With `dt = auto` the highest frequency is estimated by power
//! iteration on `M^-1 K` at the initial state and the step is
//! `safety * 2 / omega_max` (shortened for Kelvin–Voigt damping, see
//! [`stable_step`]); as the plate deforms (a stretched membrane
//! stiffens) the estimate is refreshed every [`REFRESH_STEPS`] steps by a
//! few warm-started power iterations whose products `K y` are directional
//! derivatives of the force, and the step is shortened if the limit came
//! closer (the refresh costs [`REFRESH_ITERATIONS`] + 1 force evaluations,
//! 6 % of the steps between two refreshes). A step given by the user is kept as given. Steps always land on
//! the output times. Damping forces use the half-step velocity.

use super::dynamics::{
    DynamicError, DynamicOptions, DynamicStats, Energies, EnergyMonitor, IntegratorState, Observer, System,
};
use serde::{Deserialize, Serialize};

/// Power iterations of the first estimate of the highest frequency.
const INITIAL_ITERATIONS: usize = 80;
/// Power iterations when the frequency estimate is refreshed.
pub const REFRESH_ITERATIONS: usize = 12;
/// Steps between two refreshes of the frequency estimate.
pub const REFRESH_STEPS: usize = 200;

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
    /// Steps since the last refresh of the stability estimate.
    pub since_refresh: usize,
    /// Energies at the last output, with the dissipated energy and the
    /// follower work integrated so far.
    pub energies: Energies,
    /// The energy balance so far.
    pub monitor: EnergyMonitor,
    /// Statistics so far.
    pub stats: DynamicStats,
    /// Warm start of the stability estimate.
    pub power: Vec<f64>,
}

/// Integrate from `(x, v)` at `t = 0` to `opts.t_end`.
pub fn integrate(
    sys: &mut System,
    x: &mut [f64],
    v: &mut [f64],
    opts: &DynamicOptions,
    obs: &mut dyn Observer,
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
    obs: &mut dyn Observer,
    resume: Option<State>,
) -> Result<DynamicStats, DynamicError> {
    let n = sys.n();
    let auto = opts.dt.is_none();
    let mut r = vec![0.0; n];
    let (mut t, mut h, mut a, mut k_out, mut steps, mut since_refresh, mut e, mut monitor, mut stats) = match resume {
        Some(st) => {
            if st.x.len() != n || st.v.len() != n || st.a.len() != n || st.power.len() != n {
                return Err(DynamicError::Options("the saved state does not fit this model".into()));
            }
            x.copy_from_slice(&st.x);
            v.copy_from_slice(&st.v);
            sys.set_power_vector(&st.power);
            (st.t, st.h, st.a, st.k_out, st.steps, st.since_refresh, st.energies, st.monitor, st.stats)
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
                    fit(opts.safety * stable_step(w, sys.damping.stiffness), opts.every)
                }
            };
            stats.dt = h;
            let mut a = vec![0.0; n];
            let elastic = sys.force(x, v, &mut r).elastic;
            a.copy_from_slice(&r);
            sys.solve_mass(&mut a).map_err(|e| DynamicError::Diverged { t: 0.0, why: e.to_string() })?;
            let e = Energies { kinetic: sys.kinetic(v), elastic, potential: sys.potential(x), ..Default::default() };
            let monitor = EnergyMonitor::new(&e);
            obs.output(0.0, x, v, &e).map_err(DynamicError::Output)?;
            (0.0, h, a, 1usize, 0usize, 0usize, e, monitor, stats)
        }
    };
    while t < opts.t_end {
        let target = match opts.every {
            Some(every) => (k_out as f64 * every).min(opts.t_end),
            None => opts.t_end,
        };
        let hs = if target - t <= h * (1.0 + 1e-9) { target - t } else { h };
        let landed = hs == target - t;
        for (vi, ai) in v.iter_mut().zip(&a) {
            *vi += 0.5 * hs * ai;
        }
        for (xi, vi) in x.iter_mut().zip(v.iter()) {
            *xi += hs * vi;
        }
        let info = sys.force(x, v, &mut r);
        let elastic = info.elastic;
        e.dissipated += hs * info.damping_power;
        e.external_work += hs * info.load_power;
        t = if landed { target } else { t + hs };
        steps += 1;
        if r.iter().any(|z| !z.is_finite()) {
            return Err(DynamicError::Diverged {
                t,
                why: "the forces are not finite (time step too large for the explicit method?)".into(),
            });
        }
        a.copy_from_slice(&r);
        sys.solve_mass(&mut a).map_err(|err| DynamicError::Diverged { t, why: err.to_string() })?;
        for (vi, ai) in v.iter_mut().zip(&a) {
            *vi += 0.5 * hs * ai;
        }
        stats.steps = steps;
        let output = match opts.every {
            Some(_) => landed,
            None => true,
        };
        if output {
            if opts.every.is_some() {
                k_out += 1;
            }
            e.kinetic = sys.kinetic(v);
            e.elastic = elastic;
            e.potential = sys.potential(x);
            monitor.record(t, &e)?;
            obs.output(t, x, v, &e).map_err(DynamicError::Output)?;
        }
        since_refresh += 1;
        if auto && since_refresh >= REFRESH_STEPS && t < opts.t_end {
            since_refresh = 0;
            if let Some(w) = sys.omega_max(x, v, REFRESH_ITERATIONS) {
                stats.omega_max = Some(stats.omega_max.unwrap_or(0.0).max(w));
                let limit = opts.safety * stable_step(w, sys.damping.stiffness);
                if limit < h {
                    h = fit(limit, opts.every);
                }
            }
        }
        let state = || {
            IntegratorState::Verlet(State {
                t,
                x: x.to_vec(),
                v: v.to_vec(),
                a: a.clone(),
                h,
                k_out,
                steps,
                since_refresh,
                energies: e,
                monitor: monitor.clone(),
                stats: stats.clone(),
                power: sys.power_vector().to_vec(),
            })
        };
        if output && t < opts.t_end {
            obs.checkpoint(t, &state).map_err(DynamicError::Output)?;
        }
        if !obs.step(t, steps) {
            obs.stopped(t, &state).map_err(DynamicError::Output)?;
            return Err(DynamicError::Stopped(t));
        }
    }
    stats.dt = stats.dt.min(h);
    stats.energy_initial = monitor.initial();
    stats.energy_final = e.total();
    stats.max_abs_drift = monitor.max_abs_drift;
    stats.dissipated = e.dissipated;
    stats.external_work = e.external_work;
    stats.t_reached = t;
    Ok(stats)
}
