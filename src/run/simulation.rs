//! A dynamic run under the caller's control (the Python package's
//! `lamina.Simulation`): advanced to chosen times, read between advances,
//! its point forces replaced between them.
//!
//! Each advance is a [`Piece`] of the one run to `t_end`: it goes on from
//! the state where the last one paused, kept in memory as a checkpoint is
//! on disk, and pauses at its target ([`DynamicOptions::stop`]). The steps
//! are those of the whole run (a target between two steps shortens the step
//! across it), so pieces that end at output times give the bits of one
//! run, as a resumed run does.

use super::{initial_velocities, new_summary, run_model, Piece, Progress, Record, RunError, RunOptions, Standing};
use crate::model::Model;
use crate::output::Summary;
use crate::scenario::{Analysis, Scenario};
use crate::solver::dynamics::Energies;

use crate::model::loads::LoadSet;
use crate::model::Load;

/// A dynamic run advanced piece by piece.
pub struct Simulation {
    scenario: Scenario,
    model: Model,
    opts: RunOptions,
    record: Record,
    standing: Standing,
    summary: Summary,
    /// Why the run cannot go on (it failed, or reached `t_end`).
    ended: Option<String>,
}

impl Simulation {
    /// A simulation of `scenario` at `t = 0` (a dynamic analysis).
    pub fn new(scenario: Scenario, opts: RunOptions) -> Result<Self, RunError> {
        if !matches!(scenario.analysis, Analysis::Dynamic { .. }) {
            return Err(RunError::Unsupported(format!(
                "a simulation needs analysis.kind = \"dynamic\"; this scenario's is \"{}\" (run it whole instead)",
                scenario.analysis.name()
            )));
        }
        let model = scenario.build_model();
        let ns = model.n_system();
        let standing = Standing { x: vec![0.0; ns], v: initial_velocities(&scenario, &model), ..Standing::default() };
        let summary = new_summary(&scenario, &model);
        Ok(Self { scenario, model, opts, record: Record::default(), standing, summary, ended: None })
    }

    /// The scenario (with the point forces as last set).
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The end time of the run \[s\].
    pub fn t_end(&self) -> f64 {
        match self.scenario.analysis {
            Analysis::Dynamic { t_end, .. } => t_end,
            _ => 0.0,
        }
    }

    /// Time reached \[s\].
    pub fn t(&self) -> f64 {
        self.standing.t
    }

    /// Steps taken.
    pub fn steps(&self) -> usize {
        self.standing.steps
    }

    /// Integrate to time `t` \[s\] exactly (`t <= t_end`; a time already
    /// passed does nothing). `progress` may stop it early: the error is then
    /// [`RunError::Interrupted`], and the simulation holds the state of the
    /// step it stopped after, from which the next advance goes on. After a
    /// failure the simulation cannot go on.
    pub fn advance_to(&mut self, t: f64, progress: &mut dyn Progress) -> Result<(), RunError> {
        if let Some(why) = &self.ended {
            if t > self.standing.t {
                return Err(RunError::Unsupported(format!("the simulation cannot go on: {why}")));
            }
        }
        let t_end = self.t_end();
        if !t.is_finite() || t > t_end * (1.0 + 1e-12) {
            return Err(RunError::Unsupported(format!(
                "advance_to({t}): the time must be a number up to analysis.t_end = {t_end} s"
            )));
        }
        if t <= self.standing.t {
            return Ok(());
        }
        let piece = Piece {
            checkpoint: self.standing.resume.take(),
            record: Some(std::mem::take(&mut self.record)),
            stop: Some(t.min(t_end)),
        };
        let wall = self.summary.wall_time_s;
        let (outcome, standing) = run_model(&self.scenario, &self.model, &self.opts, progress, piece);
        self.record = outcome.record;
        self.summary = outcome.summary;
        self.summary.wall_time_s += wall;
        let interrupted = matches!(outcome.error, Some(RunError::Interrupted { .. }));
        if standing.resume.is_some() || standing.steps > 0 || outcome.error.is_none() {
            self.standing = standing;
        }
        match outcome.error {
            None if self.standing.t >= t_end => {
                self.ended = Some(format!("it reached analysis.t_end = {t_end} s"));
                Ok(())
            }
            None => Ok(()),
            Some(e) if interrupted => Err(e),
            Some(e) => {
                self.ended = Some(e.to_string());
                Err(e)
            }
        }
    }

    /// Every plate coordinate now (absolute, 12 per node, as the mesh orders them).
    pub fn coordinates(&self) -> Vec<f64> {
        self.model.positions(&self.model.expand(&self.standing.x))
    }

    /// The velocities of every plate coordinate now.
    pub fn velocities(&self) -> Vec<f64> {
        self.model.expand_velocity(&self.standing.v)
    }

    /// The index of the plate named `plate` (`None`: the only plate), or
    /// an error naming the plates there are (`what` names the caller).
    fn plate(&self, plate: Option<&str>, what: &str) -> Result<usize, String> {
        let names = || self.model.plates.iter().map(|p| format!("\"{}\"", p.name)).collect::<Vec<_>>().join(", ");
        match plate {
            None if self.model.plates.len() == 1 => Ok(0),
            None => Err(format!("{what}: this model has several plates ({}): name one with plate=", names())),
            Some(n) => self
                .model
                .plate_index(n)
                .ok_or_else(|| format!("{what}: no plate named \"{n}\"; the plates are {}", names())),
        }
    }

    /// The position of material point `(x, y)` \[m\] of `plate` (`None`: the
    /// only plate) now; `Ok(None)` off the plate.
    pub fn position(&self, plate: Option<&str>, x: f64, y: f64) -> Result<Option<[f64; 3]>, String> {
        let p = self.plate(plate, "position")?;
        Ok(self.model.plates[p].field(&self.coordinates(), x, y).map(|f| f.r))
    }

    /// The energies at the last output step.
    pub fn energies(&self) -> Energies {
        self.standing.energies
    }

    /// Replace the point force at material point `at` \[m\] of `plate`
    /// (`None`: the only plate) by `force` \[N\] (global axes), or add one
    /// there; it acts from the next advance on.
    pub fn set_point_force(&mut self, plate: Option<&str>, at: (f64, f64), force: [f64; 3]) -> Result<(), String> {
        let p = self.plate(plate, "set_point_force")?;
        let (lx, ly) = self.scenario.plates[p].size;
        let inside = |v: f64, l: f64| v.is_finite() && (-1e-12 * l..=l * (1.0 + 1e-12)).contains(&v);
        if !self.scenario.plate || !inside(at.0, lx) || !inside(at.1, ly) {
            return Err(format!("set_point_force: the point ({}, {}) is not on the {lx} x {ly} m plate", at.0, at.1));
        }
        if !self.opts.in_memory {
            return Err("set_point_force: only for a simulation without out= (the checkpoints on disk hold the \
                        scenario file, which would not have the changed force); give the force in the file"
                .into());
        }
        if !force.iter().all(|f| f.is_finite()) {
            return Err(format!("set_point_force: the force must be finite numbers [N], got {force:?}"));
        }
        let loads = &mut self.scenario.plates[p].loads;
        match loads.iter_mut().find(|l| matches!(l, Load::Point { at: p, .. } if *p == at)) {
            Some(Load::Point { force: f, .. }) => *f = force,
            _ => loads.push(Load::Point { at, force }),
        }
        let plate = &self.model.plates[p];
        let loads = LoadSet::new(&plate.mesh, plate.material.areal_density(), &self.scenario.plates[p].loads);
        // The potential of the constant loads, -f . u, jumps with them: the
        // jump is work done on the system now.
        let u = self.model.expand(&self.standing.x);
        let jump = loads.dead_potential(plate.part(&u)) - plate.loads.dead_potential(plate.part(&u));
        if let Some(ck) = self.standing.resume.as_mut() {
            ck.integrator.add_external_work(jump);
            ck.recorder.last_energies.external_work += jump;
            ck.recorder.last_energies.potential += jump;
        }
        self.standing.energies.potential += jump;
        self.standing.energies.external_work += jump;
        self.model.plates[p].loads = loads;
        Ok(())
    }

    /// The summary so far (status `"paused"` before `t_end`).
    pub fn summary(&self) -> &Summary {
        &self.summary
    }

    /// The results so far.
    pub fn record(&self) -> &Record {
        &self.record
    }
}
