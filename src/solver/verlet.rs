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
//! `safety * 2 / omega_max`; as the plate deforms (a stretched membrane
//! stiffens) the estimate is refreshed every [`REFRESH_STEPS`] steps by a
//! few warm-started power iterations whose products `K y` are directional
//! derivatives of the force, and the step is shortened if the limit came
//! closer (the refresh costs [`REFRESH_ITERATIONS`] + 1 force evaluations,
//! 6 % of the steps between two refreshes). A step given by the user is kept as given. Steps always land on
//! the output times. Damping forces use the half-step velocity.

use super::dynamics::{DynamicError, DynamicOptions, DynamicStats, Energies, EnergyMonitor, Observer, System};

/// Power iterations of the first estimate of the highest frequency.
const INITIAL_ITERATIONS: usize = 80;
/// Power iterations when the frequency estimate is refreshed.
pub const REFRESH_ITERATIONS: usize = 12;
/// Steps between two refreshes of the frequency estimate.
pub const REFRESH_STEPS: usize = 200;

/// The largest step not above `limit` that divides the output interval.
fn fit(limit: f64, every: Option<f64>) -> f64 {
    match every {
        Some(e) if e > limit => e / (e / limit - 1e-9).ceil(),
        Some(e) => e,
        None => limit,
    }
}

/// Integrate from `(x, v)` at `t = 0` to `opts.t_end`.
pub fn integrate(
    sys: &mut System,
    x: &mut [f64],
    v: &mut [f64],
    opts: &DynamicOptions,
    obs: &mut dyn Observer,
) -> Result<DynamicStats, DynamicError> {
    let n = sys.n();
    let mut stats = DynamicStats::default();
    let auto = opts.dt.is_none();
    let mut h = match opts.dt {
        Some(dt) => fit(dt, opts.every),
        None => {
            let w = sys.omega_max(x, v, INITIAL_ITERATIONS).unwrap_or(0.0);
            if !(w.is_finite() && w > 0.0) {
                return Err(DynamicError::Options(
                    "dt = auto: the highest frequency could not be estimated; give dt".into(),
                ));
            }
            stats.omega_max = Some(w);
            fit(opts.safety * 2.0 / w, opts.every)
        }
    };
    stats.dt = h;
    let mut r = vec![0.0; n];
    let mut a = vec![0.0; n];
    let mut elastic = sys.force(x, v, &mut r).elastic;
    a.copy_from_slice(&r);
    sys.solve_mass(&mut a).map_err(|e| DynamicError::Diverged { t: 0.0, why: e.to_string() })?;
    let mut e = Energies { kinetic: sys.kinetic(v), elastic, potential: sys.potential(x), ..Default::default() };
    let mut monitor = EnergyMonitor::new(&e);
    obs.output(0.0, x, v, &e).map_err(DynamicError::Output)?;
    let mut t = 0.0;
    let mut k_out = 1usize;
    let mut steps = 0usize;
    let mut since_refresh = 0usize;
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
        elastic = info.elastic;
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
                let limit = opts.safety * 2.0 / w;
                if limit < h {
                    h = fit(limit, opts.every);
                }
            }
        }
        if !obs.step(t, steps) {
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
