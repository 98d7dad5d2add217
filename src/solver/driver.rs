//! The driver of a time integration: one protocol for every integrator.
//!
//! An integrator ([`super::verlet`], [`super::generalized_alpha`]) says how
//! it starts, resumes from its saved state, steps and what its state is, by
//! implementing [`TimeStepper`]; [`drive`] runs it, and owns what every run
//! does the same way:
//!
//! - **Start** at `t = 0`: [`TimeStepper::start`] (the initial projection
//!   onto the joints, the first force, the multipliers), then the
//!   [`EnergyMonitor`] from the energies there and the first output.
//! - **Resume** from a state saved by a checkpoint, a stop or a pause
//!   ([`TimeStepper::resume`], with the monitor saved in it): no output at
//!   its time (the run that saved it made any output there), and from there
//!   on the steps, outputs and bits of the run that saved it, as if it had
//!   never stopped.
//! - **Outputs** land on their times: the integrator ends a step on every
//!   output time exactly ([`output_time`] and [`step_toward`], or a fixed
//!   schedule whose steps divide the output interval,
//!   [`super::integration::schedule`]) and says which steps are output
//!   steps. At each the monitor records the energies (a blow-up ends the
//!   run with [`DynamicError::Diverged`]) and the observer receives the
//!   multipliers, if there are constraints, and the output.
//! - **Checkpoint** after every output step before `t_end`
//!   ([`Observer::checkpoint`]).
//! - **Stop**: after every step [`Observer::step`]; `false` hands the state
//!   to [`Observer::stopped`] and ends with [`DynamicError::Stopped`].
//! - **Pause** at [`DynamicOptions::until`] before `t_end`: the state goes to
//!   [`Observer::paused`] and the run returns its statistics there.
//! - **Final statistics**: the integrator's, with the energy at the start
//!   and at the end, the largest drift of the balance and the time reached.
//!
//! A state handed to the observer is taken only when the observer asks for
//! it ([`TimeStepper::snapshot`]), so a run that keeps none pays nothing.

use super::integration::{DynamicError, DynamicOptions, DynamicStats, Energies, EnergyMonitor, Observer};

/// A time integrator as [`drive`] runs it: its steps and its state.
pub trait TimeStepper {
    /// Everything it needs to go on from a step exactly as if it had not
    /// stopped there (what a checkpoint saves).
    type State;

    /// Start at `t = 0` from the initial state: project it onto the joints,
    /// evaluate the first force and the multipliers, and set the energies
    /// there. Returns the least energy scale of the balance \[J\] (the floor
    /// of [`EnergyMonitor::new`]).
    fn start(&mut self) -> Result<f64, DynamicError>;

    /// Go on from `state`, saved by a run with the same model and options;
    /// an error if it does not fit them. Returns the energy monitor saved
    /// with it.
    fn resume(&mut self, state: Self::State) -> Result<EnergyMonitor, DynamicError>;

    /// The time of the current state \[s\].
    fn time(&self) -> f64;

    /// Take the next step toward `until` (not past it by more than the
    /// round-off of a step; outside the pause, `until` is `t_end`),
    /// retrying rejected attempts until one is kept. Returns whether it
    /// ended on an output time (the pause and `t_end` included); at an
    /// output step the energies are those of the new state.
    fn advance(&mut self, until: f64) -> Result<bool, DynamicError>;

    /// The steps taken, as [`Observer::step`] reports them.
    fn steps(&self) -> usize;

    /// The free displacements and velocities of the current state.
    fn coordinates(&self) -> (&[f64], &[f64]);

    /// The constraints' multipliers at the current state (empty without
    /// constraints).
    fn multipliers(&self) -> &[f64];

    /// The energies of the current state at the start and after an output
    /// step; between outputs, the energies as the integrator carries them.
    fn energies(&self) -> Energies;

    /// The state now, with `monitor`, the driver's energy monitor.
    fn snapshot(&self, monitor: &EnergyMonitor) -> Self::State;

    /// End the run: the statistics, with the energies dissipated and the
    /// work done (the caller's coordinates receive the state reached).
    fn finish(self) -> DynamicStats;
}

/// Run `integrator` to `opts.t_end` (or to the pause `opts.stop`), from
/// `t = 0` or from `resume`, by the protocol of the module documentation.
pub fn drive<I: TimeStepper>(
    mut integrator: I,
    opts: &DynamicOptions,
    obs: &mut dyn Observer<I::State>,
    resume: Option<I::State>,
) -> Result<DynamicStats, DynamicError> {
    let mut monitor = match resume {
        Some(state) => integrator.resume(state)?,
        None => {
            let floor = integrator.start()?;
            let monitor = EnergyMonitor::new(&integrator.energies(), floor);
            hand_output(&integrator, obs)?;
            monitor
        }
    };
    let until = opts.until();
    while integrator.time() < until {
        let output = integrator.advance(until)?;
        let t = integrator.time();
        if output {
            monitor.record(t, &integrator.energies())?;
            hand_output(&integrator, obs)?;
        }
        let state = || integrator.snapshot(&monitor);
        if output && t < opts.t_end {
            obs.checkpoint(t, &state).map_err(DynamicError::Output)?;
        }
        if !obs.step(t, integrator.steps()) {
            obs.stopped(t, &state).map_err(DynamicError::Output)?;
            return Err(DynamicError::Stopped(t));
        }
        if t >= until && t < opts.t_end {
            obs.paused(t, &state).map_err(DynamicError::Output)?;
        }
    }
    let (t, e) = (integrator.time(), integrator.energies());
    let mut stats = integrator.finish();
    stats.energy_initial = monitor.initial();
    stats.energy_final = e.total();
    stats.max_abs_drift = monitor.max_abs_drift;
    stats.t_reached = t;
    Ok(stats)
}

/// Hand the current state to the observer as an output: the multipliers
/// first, if there are any.
fn hand_output<I: TimeStepper>(integrator: &I, obs: &mut dyn Observer<I::State>) -> Result<(), DynamicError> {
    let lambda = integrator.multipliers();
    if !lambda.is_empty() {
        obs.multipliers(lambda);
    }
    let (x, v) = integrator.coordinates();
    obs.output(integrator.time(), x, v, &integrator.energies()).map_err(DynamicError::Output)
}

/// Output time number `k` (from 1): `k` output intervals, the last one cut
/// at `t_end`; `t_end` itself without an output interval (every step is
/// then an output step).
pub fn output_time(opts: &DynamicOptions, k: usize) -> f64 {
    match opts.every {
        Some(every) => (k as f64 * every).min(opts.t_end),
        None => opts.t_end,
    }
}

/// The next step from `t` toward `target` with steps not above `h`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Toward {
    /// Its size \[s\].
    pub h: f64,
    /// The time it ends at \[s\]: `target` itself for the last one.
    pub end: f64,
    /// Whether it is the last one, ending on `target`.
    pub lands: bool,
}

/// The rest of the way from `t` to `target` in equal steps not above `h`
/// (no sliver before the target): the first of them. The last one ends on
/// `target` exactly, not on a sum of steps.
pub fn step_toward(t: f64, target: f64, h: f64) -> Toward {
    let remaining = target - t;
    let parts = (remaining / h - 1e-9).ceil().max(1.0);
    if parts == 1.0 {
        Toward { h: remaining, end: target, lands: true }
    } else {
        let h = remaining / parts;
        Toward { h, end: t + h, lands: false }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_toward_a_target_are_equal_and_the_last_lands_on_it() {
        let (mut t, target, mut steps) = (0.1, 0.7, 0);
        loop {
            let s = step_toward(t, target, 0.25);
            assert!(s.h <= 0.25);
            steps += 1;
            t = s.end;
            if s.lands {
                break;
            }
        }
        // 0.6 in steps not above 0.25: three of 0.2, the last one on 0.7.
        assert_eq!((steps, t), (3, target));
        // A step longer than the rest is the rest.
        assert_eq!(step_toward(0.5, 0.7, 1.0), Toward { h: 0.7 - 0.5, end: 0.7, lands: true });
    }

    #[test]
    fn output_times_are_multiples_of_the_interval_cut_at_the_end() {
        let opts = DynamicOptions { t_end: 1.0, every: Some(0.3), ..Default::default() };
        let times: Vec<f64> = (1..=4).map(|k| output_time(&opts, k)).collect();
        assert_eq!(times, [0.3, 2.0 * 0.3, 3.0 * 0.3, 1.0]);
        let every_step = DynamicOptions { every: None, ..opts };
        assert_eq!(output_time(&every_step, 7), 1.0);
    }
}
