//! What every time integrator shares besides the system it integrates:
//! the energies and their balance monitor, damping coefficients, options,
//! statistics, errors, the observer that receives the results, the
//! integrator's name and the output schedule.
//!
//! Energies: kinetic `1/2 x'^T M x'`, elastic `U(x)`, potential of the dead
//! loads (gravity included) `-x . f_dead`; their sum is the total. The
//! energy dissipated by damping, the work of follower loads and the work of
//! the drives are integrated alongside, so that
//! `total + dissipated - follower work - driver work` is conserved
//! ([`Energies::balance`], watched by [`EnergyMonitor`]).

use super::constraints::ConstraintError;
use super::linear::LinearError;
use serde::{Deserialize, Serialize};

/// Damping coefficients.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Damping {
    /// Mass-proportional `alpha` [1/s].
    pub mass: f64,
    /// Kelvin–Voigt `beta` \[s\].
    pub stiffness: f64,
}

/// Energies at one instant \[J\].
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Energies {
    /// `1/2 v^T M v`
    pub kinetic: f64,
    /// Strain energy.
    pub elastic: f64,
    /// Potential of the dead loads, `-u . f_dead`.
    pub potential: f64,
    /// Energy dissipated by damping since the start.
    pub dissipated: f64,
    /// Work done by the follower (non-conservative) loads since the start.
    pub external_work: f64,
    /// Work done by the drives of revolute joints since the start.
    #[serde(default)]
    pub driver_work: f64,
}

impl Energies {
    /// `total + dissipated - external_work - driver_work`: constant in
    /// exact arithmetic.
    pub fn balance(&self) -> f64 {
        self.total() + self.dissipated - self.external_work - self.driver_work
    }

    /// `kinetic + elastic + potential`.
    pub fn total(&self) -> f64 {
        self.kinetic + self.elastic + self.potential
    }

    /// The energy present, the scale of the balance's errors:
    /// `K + U + |P| + |D| + |W| + |W_drive|`.
    pub fn present(&self) -> f64 {
        self.kinetic
            + self.elastic
            + self.potential.abs()
            + self.dissipated.abs()
            + self.external_work.abs()
            + self.driver_work.abs()
    }
}

/// A time integrator, as a scenario names it (`analysis.integrator`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// Explicit velocity Verlet (`"verlet"`).
    Verlet,
    /// Implicit generalized-alpha (`"generalized-alpha"`).
    GeneralizedAlpha,
}

impl Integrator {
    /// Its name in a scenario file, a summary and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Verlet => "verlet",
            Self::GeneralizedAlpha => "generalized-alpha",
        }
    }

    /// The integrator named `name` (`"verlet"` or `"generalized-alpha"`).
    pub fn parse(name: &str) -> Option<Self> {
        [Self::Verlet, Self::GeneralizedAlpha].into_iter().find(|i| i.as_str() == name)
    }
}

impl std::fmt::Display for Integrator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl Serialize for Integrator {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(self.as_str())
    }
}

/// Receives the results of a time integration whose state (a checkpoint's
/// content) is of type `S`: `verlet::State`, `generalized_alpha::State`.
pub trait Observer<S> {
    /// Called at `t = 0` and at every output time with the free
    /// displacements `x`, velocities `v` and the energies.
    fn output(&mut self, t: f64, x: &[f64], v: &[f64], energies: &Energies) -> Result<(), String>;
    /// Called before [`Observer::output`] in a system with constraints:
    /// their multipliers at that time (the default ignores them).
    fn multipliers(&mut self, _lambda: &[f64]) {}
    /// Called after every output but the first: `state()` gives the
    /// integrator's state there, for a checkpoint (the default keeps none).
    fn checkpoint(&mut self, _t: f64, _state: &dyn Fn() -> S) -> Result<(), String> {
        Ok(())
    }
    /// Called after every step (progress reporting); return `false` to stop.
    fn step(&mut self, _t: f64, _steps: usize) -> bool {
        true
    }
    /// Called when [`Observer::step`] returned `false`, before the
    /// integration ends with [`DynamicError::Stopped`]: `state()` gives the
    /// integrator's state at that step, so that a checkpoint of it lets the
    /// run go on exactly as if it had not been stopped (the default keeps
    /// none).
    fn stopped(&mut self, _t: f64, _state: &dyn Fn() -> S) -> Result<(), String> {
        Ok(())
    }
    /// Called when the integration reaches [`DynamicOptions::stop`] (after
    /// the output there): `state()` gives the state to go on from.
    fn paused(&mut self, _t: f64, _state: &dyn Fn() -> S) -> Result<(), String> {
        Ok(())
    }
}

/// The default local error tolerance of implicit `dt = auto` \[m\]
/// (`analysis.tolerance`; see `solver::generalized_alpha`).
pub const DEFAULT_ERROR_TOLERANCE: f64 = 1e-5;

/// Options of a time integration.
#[derive(Clone, Debug)]
pub struct DynamicOptions {
    /// End time \[s\].
    pub t_end: f64,
    /// Time step \[s\]; `None`: `dt = auto` (explicit: from the highest
    /// frequency; implicit: from the local error, `error_tolerance`).
    pub dt: Option<f64>,
    /// Output interval \[s\]; `None`: every step.
    pub every: Option<f64>,
    /// Generalized-alpha spectral radius at infinite frequency, in `[0, 1]`.
    pub rho_inf: f64,
    /// Fraction of the stability limit `2 / omega_max` used by `dt = auto`.
    pub safety: f64,
    /// Newton iterations per implicit step before cutting it back.
    pub max_iterations: usize,
    /// Relative residual tolerance of the implicit Newton iteration.
    pub tolerance: f64,
    /// Implicit `dt = auto`: the largest local error of the nodal positions
    /// a step may make \[m\] (`analysis.tolerance`).
    pub error_tolerance: f64,
    /// Pause at this time \[s\] before `t_end`: the integration returns there
    /// (an output step; a step across it is shortened to land on it) and
    /// hands its state to [`Observer::paused`], from which
    /// `integrate` goes on. The steps and outputs are those of the run
    /// to `t_end` (the schedule is `t_end`'s), so a run paused at output
    /// times gives the bits of one never paused. `None`: run to `t_end`.
    pub stop: Option<f64>,
}

impl Default for DynamicOptions {
    fn default() -> Self {
        Self {
            t_end: 1.0,
            dt: None,
            every: None,
            rho_inf: 0.9,
            safety: 0.8,
            max_iterations: 20,
            tolerance: 1e-8,
            error_tolerance: DEFAULT_ERROR_TOLERANCE,
            stop: None,
        }
    }
}

impl DynamicOptions {
    /// Where this integration ends: the pause `stop`, or `t_end`.
    pub fn until(&self) -> f64 {
        self.stop.map_or(self.t_end, |s| s.min(self.t_end))
    }
}

/// What a time integration did.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DynamicStats {
    /// Steps taken (cut-back sub-steps counted; explicit: the accepted
    /// steps, see `rejected_steps`).
    pub steps: usize,
    /// The nominal time step \[s\]: the step given, or with `dt = auto` the
    /// step chosen at the start (it changes as the run goes, see `dt_min`,
    /// `dt_max`).
    pub dt: f64,
    /// Smallest step taken and kept \[s\] (`dt = auto`).
    pub dt_min: f64,
    /// Largest step taken and kept \[s\] (`dt = auto`).
    pub dt_max: f64,
    /// Steps of `dt = auto` taken and then discarded, not counted in
    /// `steps`: explicit, by a rollback to the last good state
    /// (`solver::verlet`); implicit, for a local error above the tolerance
    /// or a Newton failure (`solver::generalized_alpha`).
    pub rejected_steps: usize,
    /// Estimated highest angular frequency [rad/s] (`dt = auto` only).
    pub omega_max: Option<f64>,
    /// Newton iterations (implicit).
    pub newton_iterations: usize,
    /// Numeric factorizations of the iteration matrix (implicit).
    pub factorizations: usize,
    /// Conjugate-gradient iterations of the Newton corrections (implicit;
    /// `solver::krylov`).
    #[serde(default)]
    pub krylov_iterations: usize,
    /// Steps cut back (implicit).
    pub cutbacks: usize,
    /// Largest change of a velocity coordinate when the initial velocities
    /// were projected onto the joints [m/s] (bodies or joints only).
    #[serde(default)]
    pub initial_projection: f64,
    /// Total energy at the start \[J\].
    pub energy_initial: f64,
    /// Total energy at the end \[J\].
    pub energy_final: f64,
    /// Largest `|total + dissipated - follower work - initial|` over the
    /// output steps \[J\].
    pub max_abs_drift: f64,
    /// Energy dissipated by damping \[J\].
    pub dissipated: f64,
    /// Work of the follower loads \[J\].
    pub external_work: f64,
    /// Work of the drives \[J\].
    #[serde(default)]
    pub driver_work: f64,
    /// The drives' power at the last step \[W\] (for the trapezoidal rule).
    #[serde(default)]
    pub driver_power: f64,
    /// Time reached \[s\] (equals `t_end` unless stopped).
    pub t_reached: f64,
    /// Where the wall time of an implicit run went.
    pub timings: Timings,
}

impl DynamicStats {
    /// Count a kept step of size `h` \[s\] in `dt_min` and `dt_max`.
    pub fn keep_step(&mut self, h: f64) {
        self.dt_min = if self.dt_min > 0.0 { self.dt_min.min(h) } else { h };
        self.dt_max = self.dt_max.max(h);
    }
}

/// Wall time \[s\] spent in the parts of an implicit step (measured with
/// `std::time::Instant` around each call): the profile that the benchmark
/// table reports.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timings {
    /// Element tangents and their assembly.
    pub tangent_s: f64,
    /// Numeric factorizations of the iteration matrix.
    pub factorization_s: f64,
    /// Triangular solves with the factorization.
    pub solve_s: f64,
    /// Force evaluations (elastic, external, damping).
    pub force_s: f64,
}

/// Why a time integration stopped early.
#[derive(Debug, thiserror::Error)]
pub enum DynamicError {
    /// The mass matrix could not be factorized.
    #[error("the mass matrix is not positive definite: {0}")]
    Mass(LinearError),
    /// The state or the energy became non-finite or blew up.
    #[error("the solution diverged at t = {t:.6} s: {why}")]
    Diverged {
        /// Time of the failure \[s\].
        t: f64,
        /// What happened.
        why: String,
    },
    /// The implicit step could not be completed even after cut-backs.
    #[error("the implicit step at t = {t:.6} s did not converge, even with the step halved repeatedly ({cutbacks} cut-backs in the run): {why}")]
    NoConvergence {
        /// Time of the failure \[s\].
        t: f64,
        /// Cut-backs spent on it.
        cutbacks: usize,
        /// Last reason.
        why: String,
    },
    /// The observer refused a result (an output could not be written).
    #[error("{0}")]
    Output(String),
    /// Stopped by the observer (interrupt).
    #[error("stopped at t = {0:.6} s")]
    Stopped(f64),
    /// A bad option.
    #[error("{0}")]
    Options(String),
    /// The joints at the start: redundant, or not to be satisfied.
    #[error(transparent)]
    Constraints(#[from] ConstraintError),
}

impl DynamicError {
    /// [`DynamicError::Diverged`] at `t` \[s\] for the reason `why`.
    pub fn diverged(t: f64, why: impl std::fmt::Display) -> Self {
        Self::Diverged { t, why: why.to_string() }
    }
}

/// The step size and step count for `t_end`, a target step `dt` and an
/// output interval: the step divides the output interval exactly, and the
/// last step ends on `t_end`.
pub fn schedule(t_end: f64, dt: f64, every: Option<f64>) -> (f64, usize, usize) {
    let (h, per_output) = match every {
        Some(e) if e > dt => {
            let m = (e / dt - 1e-9).ceil().max(1.0) as usize;
            (e / m as f64, m)
        }
        Some(e) => (e.min(dt), 1),
        None => (dt, 1),
    };
    let steps = (t_end / h - 1e-9).ceil().max(1.0) as usize;
    (h, steps, per_output)
}

/// Energy bookkeeping and divergence detection shared by the integrators.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnergyMonitor {
    initial: f64,
    scale: f64,
    /// Largest absolute drift seen.
    pub max_abs_drift: f64,
}

impl EnergyMonitor {
    /// Start from the energies at `t = 0`, with `floor` \[J\] the least
    /// energy scale (the energy about to be exchanged, for a system at rest
    /// that a drive or a load sets moving; see
    /// [`crate::solver::dynamics::System::energy_ahead`]).
    pub fn new(e: &Energies, floor: f64) -> Self {
        Self { initial: e.balance(), scale: e.present().max(floor), max_abs_drift: 0.0 }
    }

    /// The total energy at the start.
    pub fn initial(&self) -> f64 {
        self.initial
    }

    /// Record `e` at time `t`; an error if it is not finite or the balance
    /// is off by more than the energy ever present (a blow-up).
    pub fn record(&mut self, t: f64, e: &Energies) -> Result<(), DynamicError> {
        let balance = e.balance();
        if !balance.is_finite() {
            return Err(DynamicError::Diverged { t, why: "the energy is not finite".into() });
        }
        self.scale = self.scale.max(e.present());
        let drift = (balance - self.initial).abs();
        self.max_abs_drift = self.max_abs_drift.max(drift);
        if drift > self.scale.max(1e-300) {
            return Err(DynamicError::Diverged {
                t,
                why: format!(
                    "the energy balance is off by {drift:.3e} J, more than the {:.3e} J ever present (time step too large?)",
                    self.scale
                ),
            });
        }
        Ok(())
    }
}
