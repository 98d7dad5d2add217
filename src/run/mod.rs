//! One run, end to end: a checked scenario becomes a model, the solver its
//! analysis asks for runs on it, and the results are written.
//!
//! Whatever happens, `summary.json` is written last: `"status": "ok"` after a
//! complete run, `"interrupted"` after a run stopped by its [`Progress`]
//! (Ctrl-C in the command), the error text otherwise. A stale summary from an earlier
//! run in the same directory is removed before anything else, so it can
//! never vouch for this one.

use crate::model::body::RigidBody;
use crate::model::range::{StrainExtremes, StrainProbe};
use crate::model::{Anchor, Model};
use crate::output::multibody::MultibodyProbe;
use crate::output::{self, LoadStepSummary, SensorReadings, SensorValue, Summary};
use crate::scenario::{Analysis, Scenario, Sensor};
use crate::solver::dynamics::Energies;
use crate::solver::modal::ModalOptions;
use crate::solver::statics::StaticOptions;
use std::path::PathBuf;
use std::time::Instant;

mod checkpoint;
mod dynamic;
mod modal;
mod simulation;

pub use simulation::Simulation;

pub use checkpoint::{
    load_checkpoint, resume, resume_from, Checkpoint, IntegratorState, MultibodyTrack, RecorderState, CHECKPOINT,
};
use dynamic::dynamic_run;
use modal::modal_run;
pub use modal::{mode_displacement, MODE_AMPLITUDE};

/// Progress of a long run, for a progress bar or periodic lines.
pub trait Progress: Send {
    /// The run starts; it will end at simulated time `t_end` \[s\].
    fn start(&mut self, _t_end: f64) {}
    /// Simulated time `t` reached after `steps` steps; return `false` to
    /// stop the run there (it then ends with [`RunError::Interrupted`] and
    /// status `"interrupted"`, its outputs valid up to the last output step).
    fn update(&mut self, _t: f64, _steps: usize) -> bool {
        true
    }
    /// The run ended (either way).
    fn finish(&mut self) {}
}

/// No progress reporting.
pub struct Silent;

impl Progress for Silent {}

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A file could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The solver failed; `summary.json` records it.
    #[error("{0}")]
    Solve(String),
    /// The analysis is not available in this build.
    #[error("{0}")]
    Unsupported(String),
    /// Stopped by [`Progress::update`] at time `t`; `summary.json` says
    /// `"interrupted"`, the outputs hold every output step up to it, and a
    /// checkpoint at `t` lets [`resume`] go on from there.
    #[error("stopped at t = {t:.6} s, outputs complete up to t = {last_output:.6} s; go on with `lamina run --resume {}`", dir.display())]
    Interrupted {
        /// Time of the step the run stopped after \[s\].
        t: f64,
        /// Time of the last output step written \[s\].
        last_output: f64,
        /// The output directory (holding the checkpoint).
        dir: PathBuf,
    },
}

/// Options of a run that are not part of the scenario.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Print solver iterations.
    pub verbose: bool,
    /// Worker threads of the element loops; `None`: rayon's default (the
    /// `RAYON_NUM_THREADS` variable, else one per core). Results have the
    /// same bits for any number.
    pub threads: Option<usize>,
    /// Keep the results in memory only ([`Outcome::record`]): no directory
    /// is made and no file written (the Python package's `out=None`).
    pub in_memory: bool,
}

/// One table of a run's results, as its CSV file holds it.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Series {
    /// Column names (`t` first).
    pub columns: Vec<String>,
    /// One row per output step.
    pub rows: Vec<Vec<f64>>,
}

/// A dynamic run's results kept in memory, row for row what `sensors.csv`,
/// `energy.csv`, `bodies.csv` and `joints.csv` hold (empty for static and
/// modal runs, whose results are all in the summary).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Record {
    /// `sensors.csv`.
    pub sensors: Series,
    /// `energy.csv`.
    pub energy: Series,
    /// `bodies.csv` (a run with bodies).
    pub bodies: Option<Series>,
    /// `joints.csv` (a run with joints or bodies).
    pub joints: Option<Series>,
}

/// What a run gives, whichever way it ended.
#[derive(Debug)]
pub struct Outcome {
    /// The summary (`summary.json`), its status included.
    pub summary: Summary,
    /// The results in memory.
    pub record: Record,
    /// Why the run did not complete, if it did not.
    pub error: Option<RunError>,
}

/// Readings of `sensors` at the plate's full displacement `u` and the
/// bodies' displacements `bodies` (12 each, after the plate's free
/// coordinates in the system's vector; empty without bodies).
pub fn read_sensors(model: &Model, sensors: &[Sensor], u: &[f64], bodies: &[f64]) -> SensorReadings {
    let q = model.positions(u);
    let body_point = |b: usize, p: &crate::math::Vec3, moved: bool| {
        let q0 = &model.multibody.bodies[b].q0;
        // (No body state given: NaN, which the callers' finiteness checks report.)
        let z: Vec<f64> = (0..12)
            .map(|i| q0[i] + if moved { bodies.get(12 * b + i).copied().unwrap_or(f64::NAN) } else { 0.0 })
            .collect();
        let mut r = RigidBody::center(&z);
        for (i, pi) in p.iter().enumerate() {
            r = crate::math::add(&r, &crate::math::scale(*pi, &RigidBody::axis(&z, i)));
        }
        r
    };
    sensors
        .iter()
        .map(|s| {
            let (r, r0) = match &s.at {
                Anchor::PlatePoint(p, x, y) => (
                    model.plates[*p].field(&q, *x, *y).map(|f| f.r).unwrap_or([f64::NAN; 3]),
                    model.plates[*p].mesh.placement.position(*x, *y),
                ),
                Anchor::Body(b, p) => (body_point(*b, p, true), body_point(*b, p, false)),
                Anchor::Ground(p) => (*p, *p),
            };
            let value = SensorValue { position: r, displacement: [r[0] - r0[0], r[1] - r0[1], r[2] - r0[2]] };
            (s.name.clone(), value)
        })
        .collect()
}

/// The system velocities at `t = 0`: the plate's `[initial]` field and
/// each body's velocity and spin.
fn initial_velocities(scenario: &Scenario, model: &Model) -> Vec<f64> {
    let nf = model.n_free();
    let mut v = vec![0.0; model.n_system()];
    model.dofs.restrict(&scenario.initial.model_coordinates(model), &mut v[..nf]);
    for (k, b) in scenario.bodies.iter().enumerate() {
        let vb = RigidBody::velocities(&b.body.q0, &b.velocity, &b.angular_velocity);
        v[nf + 12 * k..nf + 12 * (k + 1)].copy_from_slice(&vb);
    }
    v
}

fn all_finite(r: &SensorReadings) -> bool {
    r.values().all(|v| v.position.iter().chain(&v.displacement).all(|x| x.is_finite()))
}

/// Run `scenario`, writing its outputs into `scenario.output.dir`.
pub fn run(scenario: &Scenario, opts: &RunOptions, progress: &mut dyn Progress) -> Result<Summary, RunError> {
    let model = scenario.build_model();
    let (o, _) = run_model(scenario, &model, opts, progress, Piece::default());
    o.error.map_or(Ok(o.summary), Err)
}

/// Run `scenario` and keep its results in memory as well (and only there
/// with [`RunOptions::in_memory`]).
pub fn run_recorded(scenario: &Scenario, opts: &RunOptions, progress: &mut dyn Progress) -> Outcome {
    let model = scenario.build_model();
    let piece = Piece { record: Some(Record::default()), ..Piece::default() };
    let (outcome, _) = run_model(scenario, &model, opts, progress, piece);
    outcome
}

/// Where a dynamic run starts and stops: from the beginning or a
/// checkpoint, to `t_end` or a pause; with the record so far, or `None`
/// to keep no record (the command's runs, which have their files).
#[derive(Default)]
pub(crate) struct Piece {
    pub(crate) checkpoint: Option<Checkpoint>,
    pub(crate) record: Option<Record>,
    pub(crate) stop: Option<f64>,
}

/// Where a dynamic run stood when it returned: the state to go on from (a
/// pause or an interruption; `None` after the end or a failure) and the last
/// free coordinates and velocities seen, at time `t` after `steps` steps.
#[derive(Clone, Debug, Default)]
pub(crate) struct Standing {
    pub(crate) resume: Option<Checkpoint>,
    pub(crate) t: f64,
    pub(crate) steps: usize,
    pub(crate) x: Vec<f64>,
    pub(crate) v: Vec<f64>,
    pub(crate) energies: Energies,
}

/// Run `scenario` on its `model` (a [`Piece`] of it, for dynamic runs) on
/// a pool of `opts.threads`.
pub(crate) fn run_model(
    scenario: &Scenario,
    model: &Model,
    opts: &RunOptions,
    progress: &mut dyn Progress,
    piece: Piece,
) -> (Outcome, Standing) {
    // The whole run executes on the pool, so that its element loops start
    // from a worker thread and a one-thread pool runs them in place.
    let pool = match rayon::ThreadPoolBuilder::new().num_threads(opts.threads.unwrap_or(0)).build() {
        Ok(p) => p,
        Err(e) => {
            let error = RunError::Unsupported(format!("cannot start the worker threads: {e}"));
            let summary = new_summary(scenario, model);
            return (
                Outcome { summary, record: piece.record.unwrap_or_default(), error: Some(error) },
                Standing::default(),
            );
        }
    };
    pool.install(|| run_on_pool(scenario, model, opts, progress, piece))
}

/// The summary of a run of `scenario` before it starts.
fn new_summary(scenario: &Scenario, model: &Model) -> Summary {
    Summary {
        analysis: scenario.analysis.name().to_string(),
        formulation: scenario.first_plate().formulation.name().to_string(),
        elements: if scenario.plate {
            [scenario.first_plate().elements.0, scenario.first_plate().elements.1]
        } else {
            [0, 0]
        },
        coordinates: model.n_system(),
        plates: (scenario.plates.len() > 1).then(|| {
            let each = scenario.plates.iter().zip(&model.plates).map(|(d, p)| {
                let s = crate::output::PlateSummary {
                    formulation: d.formulation.name().to_string(),
                    elements: [d.elements.0, d.elements.1],
                    coordinates: p.free.len(),
                };
                (d.name.clone(), s)
            });
            each.collect()
        }),
        wall_time_s: 0.0,
        status: "ok".to_string(),
        sensors: SensorReadings::new(),
        load_steps: None,
        steps: None,
        dt: None,
        dt_min: None,
        dt_max: None,
        rejected_steps: None,
        t: None,
        integrator: None,
        newton_iterations: None,
        factorizations: None,
        krylov_iterations: None,
        timings: None,
        energy: None,
        frequencies_hz: None,
        modal: None,
        max_membrane_strain: None,
        max_curvature_thickness: None,
        min_membrane_stretch: None,
        bodies: None,
        joints: None,
        constraints: None,
        momentum: None,
        initial_projection: None,
        warnings: Vec::new(),
    }
}

/// The status a paused run reports (`summary.json` and `Result.status`).
pub const PAUSED: &str = "paused";

fn run_on_pool(
    scenario: &Scenario,
    model: &Model,
    opts: &RunOptions,
    progress: &mut dyn Progress,
    piece: Piece,
) -> (Outcome, Standing) {
    let mut summary = new_summary(scenario, model);
    let dir = (!opts.in_memory).then(|| scenario.output.dir.clone());
    let summary_path = dir.as_ref().map(|d| d.join("summary.json"));
    if let (Some(dir), Some(path)) = (&dir, &summary_path) {
        let prepared = std::fs::create_dir_all(dir)
            .map_err(|source| RunError::Io { path: dir.clone(), source })
            .and_then(|()| match path.exists() {
                true => std::fs::remove_file(path).map_err(|source| RunError::Io { path: path.clone(), source }),
                false => Ok(()),
            });
        if let Err(e) = prepared {
            return (
                Outcome { summary, record: piece.record.unwrap_or_default(), error: Some(e) },
                Standing::default(),
            );
        }
    }
    let start = Instant::now();
    let mut stopped = None;
    let mut paused = false;
    let mut record = Record::default();
    let mut standing = Standing::default();
    let result = match &scenario.analysis {
        Analysis::Static { load_steps } => {
            let sopts = StaticOptions { load_steps: *load_steps, verbose: opts.verbose, ..Default::default() };
            static_run(scenario, model, &sopts, &mut summary)
        }
        Analysis::Dynamic { .. } => {
            let r = dynamic_run(scenario, model, dir.as_deref(), progress, piece, &mut summary);
            stopped = r.stopped;
            paused = r.paused;
            record = r.record;
            standing = r.standing;
            r.result
        }
        Analysis::Modal { modes, about, method, shift_hz, load_steps } => {
            let mopts = ModalOptions {
                modes: *modes,
                method: *method,
                shift: shift_hz.map(crate::solver::modal::shift_of_frequency),
                verbose: opts.verbose,
                ..Default::default()
            };
            let sopts = StaticOptions { load_steps: *load_steps, verbose: opts.verbose, ..Default::default() };
            modal_run(scenario, model, dir.as_deref(), *about, &sopts, &mopts, &mut summary)
        }
    };
    summary.wall_time_s = start.elapsed().as_secs_f64();
    match (&result, stopped) {
        (_, Some(_)) => summary.status = "interrupted".to_string(),
        (Err(e), None) => summary.status = format!("error: {e}"),
        (Ok(()), None) if paused => summary.status = PAUSED.to_string(),
        (Ok(()), None) => {}
    }
    let mut error = None;
    if let (Some(dir), Some(path)) = (&dir, summary_path) {
        if let Err(source) = output::write_summary(dir, &summary) {
            error = Some(RunError::Io { path, source });
        }
    }
    let error = error.or_else(|| match (stopped, result) {
        (Some(t), _) => Some(RunError::Interrupted {
            t,
            last_output: summary.t.unwrap_or(0.0),
            dir: dir.clone().unwrap_or_default(),
        }),
        (None, Err(e)) => Some(RunError::Solve(e)),
        (None, Ok(())) => None,
    });
    (Outcome { summary, record, error }, standing)
}

/// A static run: the load steps, their sensor readings and strain range.
fn static_run(scenario: &Scenario, model: &Model, sopts: &StaticOptions, summary: &mut Summary) -> Result<(), String> {
    // A failed solve keeps the load steps that converged before it.
    let (converged, result) = match crate::solver::statics::solve(model, sopts) {
        Ok(sol) => (sol.steps, Ok(())),
        Err(e) => match e {
            crate::solver::statics::StaticError::NoConvergence { ref converged, .. } => {
                (converged.clone(), Err(e.to_string()))
            }
            e => (Vec::new(), Err(e.to_string())),
        },
    };
    let steps: Vec<LoadStepSummary> = converged
        .iter()
        .map(|s| LoadStepSummary {
            factor: s.factor,
            iterations: s.iterations,
            sensors: read_sensors(model, &scenario.sensors, &s.u, &s.x[model.n_free()..]),
        })
        .collect();
    let probes = strain_probes(model);
    let mut extremes = vec![StrainExtremes::default(); model.plates.len()];
    for s in &converged {
        merge_extremes(&mut extremes, &probe_extremes(model, &probes, &model.positions(&s.u), s.factor));
    }
    if steps.iter().any(|s| !all_finite(&s.sensors)) {
        return Err("the solution holds non-finite values".to_string());
    }
    report_range(summary, &extremes, scenario, "load factor");
    if let (Some(probe), Some(last)) = (MultibodyProbe::new(model), converged.last()) {
        let still = vec![0.0; last.x.len()];
        // (Statics hold the drives at t = 0.)
        let (_, _, snap) = probe.rows(model, 0.0, &last.x, &still, &last.lambda, &mut Vec::new());
        summary.bodies = Some(snap.bodies);
        summary.joints = Some(snap.joints);
        summary.constraints = Some(probe.violations(model, &last.x));
    }
    summary.sensors = steps.last().map(|s| s.sensors.clone()).unwrap_or_default();
    summary.load_steps = Some(steps);
    result
}

/// A strain probe for each plate of `model`.
fn strain_probes(model: &Model) -> Vec<StrainProbe> {
    model.plates.iter().map(|p| StrainProbe::new(&p.mesh, p.material.thickness)).collect()
}

/// Each plate's strain extremes in the model's full configuration `q`,
/// stamped `at`.
fn probe_extremes(model: &Model, probes: &[StrainProbe], q: &[f64], at: f64) -> Vec<StrainExtremes> {
    model.plates.iter().zip(probes).map(|(p, probe)| probe.extremes(&p.mesh, p.part(q), at)).collect()
}

/// Merge each plate's `new` extremes into `into`.
fn merge_extremes(into: &mut [StrainExtremes], new: &[StrainExtremes]) {
    for (a, b) in into.iter_mut().zip(new) {
        a.merge(b);
    }
}

/// The strain range of a run in its summary (over all plates), with the
/// warnings for each plate's formulation (named by the plate where there
/// are several; `when` names what the extremes are stamped with).
fn report_range(summary: &mut Summary, extremes: &[StrainExtremes], scenario: &Scenario, when: &str) {
    let mut all = StrainExtremes::default();
    for (e, p) in extremes.iter().zip(&scenario.plates) {
        all.merge(e);
        let warnings = e.warnings(p.formulation, when);
        if scenario.plates.len() > 1 {
            summary.warnings.extend(warnings.into_iter().map(|w| format!("plate {}: {w}", p.name)));
        } else {
            summary.warnings.extend(warnings);
        }
    }
    summary.max_membrane_strain = Some(all.membrane);
    summary.max_curvature_thickness = Some(all.curvature_thickness);
    summary.min_membrane_stretch = Some(all.min_stretch);
}
