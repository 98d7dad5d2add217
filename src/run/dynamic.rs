//! A dynamic run: the integrator, its [`Observer`] (the recorder that
//! checks every output step and hands it to the output thread), and the
//! files it writes.

use super::{
    initial_velocities, read_sensors, report_range, Checkpoint, IntegratorState, MultibodyTrack, Piece, Progress,
    Record, RecorderState, Series, Standing, CHECKPOINT,
};
use crate::model::range::StrainExtremes;
use crate::model::Model;
use crate::output::csv::CsvWriter;
use crate::output::multibody::{BodiesVtk, MultibodyProbe};
use crate::output::writer::{OutputFiles, OutputStep, OutputThread, PlateFiles, Written};
use crate::output::{self, ConstraintSummary, EnergySummary, MomentumSummary, SensorReadings, Summary};
use crate::scenario::{Analysis, Scenario, Sensor};
use crate::solver::dynamics::{
    Damping, DynamicError, DynamicOptions, DynamicStats, Energies, Integrator, Observer, System,
};
use crate::solver::{generalized_alpha, verlet};
use std::path::{Path, PathBuf};

/// How a dynamic run ended, for [`run_on_pool`](super::run_on_pool).
pub(super) struct DynamicRun {
    pub(super) result: Result<(), String>,
    pub(super) stopped: Option<f64>,
    pub(super) paused: bool,
    pub(super) record: Record,
    pub(super) standing: Standing,
}

/// A dynamic run (a [`Piece`] of one): integrate, write the files into
/// `dir` (none if `None`), and fill in `summary`.
pub(super) fn dynamic_run(
    scenario: &Scenario,
    model: &Model,
    dir: Option<&Path>,
    progress: &mut dyn Progress,
    piece: Piece,
    summary: &mut Summary,
) -> DynamicRun {
    let Analysis::Dynamic { integrator, t_end, dt, rho_inf, tolerance } = &scenario.analysis else {
        unreachable!("called for dynamic analyses only")
    };
    let defaults = DynamicOptions::default();
    let dopts = DynamicOptions {
        t_end: *t_end,
        dt: *dt,
        every: scenario.output.every,
        rho_inf: *rho_inf,
        error_tolerance: tolerance.unwrap_or(defaults.error_tolerance),
        stop: piece.stop,
        ..defaults
    };
    summary.integrator = Some(*integrator);
    progress.start(*t_end);
    let r = dynamic(scenario, model, dir, *integrator, &dopts, progress, piece);
    progress.finish();
    if let Some(stats) = &r.stats {
        fill_dynamic(summary, stats);
    }
    if let Some((track, held)) = &r.multibody {
        if let Some(last) = &track.last {
            summary.bodies = Some(last.bodies.clone());
            summary.joints = Some(last.joints.clone());
            summary.momentum = track.initial.map(|initial| MomentumSummary {
                initial,
                r#final: last.momentum,
                max_linear_drift: track.drift.0,
                max_angular_drift: track.drift.1,
            });
        }
        summary.constraints = Some(*held);
        summary.initial_projection = r.stats.as_ref().map(|s| s.initial_projection);
    }
    summary.sensors = r.sensors;
    if let (Some(e), true) = (&r.extremes, scenario.plate) {
        report_range(summary, e, scenario, "t");
    }
    let paused = r.error.is_none() && r.standing.t < *t_end;
    // A failed step names what the states before it showed (a crushed
    // element explains a Newton failure).
    let result = r
        .error
        .map_or(Ok(()), |e| Err(summary.warnings.iter().fold(e, |acc, w| format!("{acc}; the run had warned: {w}"))));
    DynamicRun { result, stopped: r.stopped, paused, record: r.record, standing: r.standing }
}

pub(super) fn fill_dynamic(summary: &mut Summary, stats: &DynamicStats) {
    summary.steps = Some(stats.steps);
    summary.dt = (stats.dt > 0.0).then_some(stats.dt);
    summary.dt_min = (stats.dt_min > 0.0).then_some(stats.dt_min);
    summary.dt_max = (stats.dt_max > 0.0).then_some(stats.dt_max);
    summary.rejected_steps = (stats.dt_max > 0.0).then_some(stats.rejected_steps);
    summary.t = Some(stats.t_reached);
    summary.newton_iterations = Some(stats.newton_iterations);
    summary.factorizations = Some(stats.factorizations);
    summary.krylov_iterations = Some(stats.krylov_iterations);
    summary.timings = (stats.factorizations > 0).then_some(stats.timings);
    summary.energy = Some(EnergySummary {
        initial: stats.energy_initial,
        r#final: stats.energy_final,
        max_abs_drift: stats.max_abs_drift,
        dissipated: stats.dissipated,
        follower_work: stats.external_work,
        driver_work: (stats.driver_work != 0.0).then_some(stats.driver_work),
    });
}

/// The row of `energy.csv` at time `t`.
/// With `drives`, `driver_work` is the last column.
pub(super) fn energy_row(t: f64, e: &Energies, drives: bool) -> Vec<f64> {
    let mut row = vec![t, e.kinetic, e.elastic, e.potential, e.total(), e.dissipated];
    if drives {
        row.push(e.driver_work);
    }
    row
}

/// Receives the integrator's output steps: checks them, and hands them to
/// the output thread, which writes them while the solver goes on.
struct Recorder<'a> {
    model: &'a Model,
    sensors: &'a [Sensor],
    writer: OutputThread,
    progress: &'a mut dyn Progress,
    last: SensorReadings,
    last_t: f64,
    stats: DynamicStats,
    /// Energy balance at the first output, the largest drift seen and the
    /// last energies: what a failed run can still report truthfully.
    first_balance: Option<f64>,
    max_drift: f64,
    last_energies: Energies,
    /// Largest energy present at the output steps so far [J].
    energy_scale: f64,
    /// Total energy less the follower work at the first output [J].
    first_net: Option<f64>,
    /// The scenario (kept in checkpoints) and the checkpoint interval.
    scenario: &'a Scenario,
    dir: Option<PathBuf>,
    next_checkpoint: f64,
    /// `energy.csv` has the `driver_work` column.
    drives: bool,
    /// Bodies and joints: the probe, the last multipliers, and the track.
    probe: Option<MultibodyProbe>,
    lambda: Vec<f64>,
    track: MultibodyTrack,
    /// The results so far, in memory (if `keep_record`).
    record: Record,
    keep_record: bool,
    /// The state handed over at a pause or an interruption, and the last
    /// output's free coordinates and velocities.
    held: Option<IntegratorState>,
    last_x: Vec<f64>,
    last_v: Vec<f64>,
}

impl Recorder<'_> {
    /// The checkpoint of integrator state `state`; the outputs' part of it
    /// is filled in by [`fill_written`] from what the writer has written.
    fn checkpoint_of(&self, state: IntegratorState) -> Checkpoint {
        Checkpoint {
            version: 2,
            file: self.scenario.file.clone(),
            source: self.scenario.source.clone(),
            overrides: self.scenario.overrides.clone(),
            attachments: self.scenario.attachments.clone(),
            recorder: RecorderState {
                outputs: 0,
                shapes: Vec::new(),
                last: self.last.clone(),
                last_t: self.last_t,
                first_balance: self.first_balance,
                max_drift: self.max_drift,
                last_energies: self.last_energies,
                energy_scale: self.energy_scale,
                first_net: self.first_net,
                vtk_series: Vec::new(),
                bodies_vtk_series: Vec::new(),
                next_checkpoint: self.next_checkpoint,
                extremes: Vec::new(),
                multibody: self.track.clone(),
            },
            integrator: state,
        }
    }

    /// Write `checkpoint.json` for the integrator state `state`, once every
    /// output step handed over so far is on disk (nothing in memory only).
    fn write_checkpoint(&mut self, state: IntegratorState) -> Result<(), String> {
        let Some(dir) = &self.dir else { return Ok(()) };
        let mut ck = self.checkpoint_of(state);
        let path = dir.join(CHECKPOINT);
        self.writer.after_written(Box::new(move |w: &Written| {
            fill_written(&mut ck, w);
            let json = serde_json::to_vec(&ck).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
            output::write_atomic(&path, &json).map_err(|e| format!("cannot write {}: {e}", path.display()))
        }))
    }
}

/// The outputs' part of checkpoint `ck`: what the writer has written, `w`.
fn fill_written(ck: &mut Checkpoint, w: &Written) {
    ck.recorder.outputs = w.outputs;
    ck.recorder.shapes = w.shapes.clone();
    ck.recorder.vtk_series = w.vtk_series.clone();
    ck.recorder.bodies_vtk_series = w.bodies_vtk_series.clone();
    ck.recorder.extremes.clone_from(&w.extremes);
}

impl<S: Into<IntegratorState>> Observer<S> for Recorder<'_> {
    fn output(&mut self, t: f64, x: &[f64], v: &[f64], e: &Energies) -> Result<(), String> {
        // Everything is checked before anything is handed over, so a
        // diverged step leaves no trace: the CSV rows and the VTK series stay
        // complete and in step up to the last good output.
        let diverged = |why: String| format!("the solution diverged at t = {t:.6} s: {why}");
        if x.iter().chain(v).any(|z| !z.is_finite()) {
            return Err(diverged("the state holds non-finite values (NaN or Inf)".into()));
        }
        let u = self.model.expand(x);
        let readings = read_sensors(self.model, self.sensors, &u, &x[self.model.n_free()..]);
        let mut row = vec![t];
        for s in self.sensors {
            row.extend_from_slice(&readings[&s.name].position);
        }
        if row.iter().any(|v| !v.is_finite()) {
            return Err(format!("non-finite sensor values at t = {t}"));
        }
        let energy_row = energy_row(t, e, self.drives);
        if energy_row.iter().any(|v| !v.is_finite()) {
            return Err(diverged("the energy is not finite".into()));
        }
        // An energy blow-up: the total energy less the work of follower
        // loads gains more than half of the energy now present and more than
        // all the energy present before — energy out of nothing, which no
        // stable step produces. (Damping only ever takes energy away; its
        // estimate, coarse over long steps, is left out.)
        let present = e.kinetic
            + e.elastic
            + e.potential.abs()
            + e.dissipated.abs()
            + e.external_work.abs()
            + e.driver_work.abs();
        let net = e.total() - e.external_work - e.driver_work;
        let gain = net - *self.first_net.get_or_insert(net);
        if gain > 0.5 * present && gain > self.energy_scale {
            return Err(diverged(format!(
                "the energy gained {gain:.3e} J, more than half of the {present:.3e} J now present and more than the {:.3e} J ever present before (time step too large?)",
                self.energy_scale
            )));
        }
        let multibody = match &self.probe {
            None => None,
            Some(p) => {
                let mut track = self.track.clone();
                let (bodies, joints, snap) = p.rows(self.model, t, x, v, &self.lambda, &mut track.angles);
                if bodies.iter().chain(&joints).any(|z| !z.is_finite()) {
                    return Err(diverged("a body or joint value is not finite".into()));
                }
                let m0 = *track.initial.get_or_insert(snap.momentum);
                let drift = |now: &[f64; 3], then: &[f64; 3]| {
                    let d = crate::math::norm(&crate::math::sub(now, then));
                    let size = crate::math::norm(then);
                    if size > 0.0 {
                        d / size
                    } else {
                        d
                    }
                };
                track.drift.0 = track.drift.0.max(drift(&snap.momentum.linear, &m0.linear));
                track.drift.1 = track.drift.1.max(drift(&snap.momentum.angular, &m0.angular));
                track.last = Some(snap);
                self.track = track;
                Some((bodies, joints))
            }
        };
        self.energy_scale = self.energy_scale.max(present);
        let step = OutputStep {
            t,
            q: self.model.positions(&u),
            v: self.model.expand_velocity(v),
            sensors: row,
            energy: energy_row,
            readings: readings.clone(),
            multibody,
        };
        if self.keep_record {
            let rec = &mut self.record;
            rec.sensors.rows.push(step.sensors.clone());
            rec.energy.rows.push(step.energy.clone());
            if let (Some(b), Some(j), Some((bodies, joints))) = (&mut rec.bodies, &mut rec.joints, &step.multibody) {
                b.rows.push(bodies.clone());
                j.rows.push(joints.clone());
            }
        }
        self.writer.step(step)?;
        self.last_x.clear();
        self.last_x.extend_from_slice(x);
        self.last_v.clear();
        self.last_v.extend_from_slice(v);
        self.last = readings;
        self.last_t = t;
        let first = *self.first_balance.get_or_insert(e.balance());
        self.max_drift = self.max_drift.max((e.balance() - first).abs());
        self.last_energies = *e;
        Ok(())
    }

    fn multipliers(&mut self, lambda: &[f64]) {
        self.lambda.clear();
        self.lambda.extend_from_slice(lambda);
    }

    fn checkpoint(&mut self, t: f64, state: &dyn Fn() -> S) -> Result<(), String> {
        let Some(every) = self.scenario.output.checkpoint_every else { return Ok(()) };
        if t < self.next_checkpoint - 1e-9 * every {
            return Ok(());
        }
        self.next_checkpoint = t + every;
        self.write_checkpoint(state().into())
    }

    fn stopped(&mut self, _t: f64, state: &dyn Fn() -> S) -> Result<(), String> {
        let s: IntegratorState = state().into();
        self.held = Some(s.clone());
        self.write_checkpoint(s)
    }

    fn paused(&mut self, t: f64, state: &dyn Fn() -> S) -> Result<(), String> {
        self.stopped(t, state)
    }

    fn step(&mut self, t: f64, steps: usize) -> bool {
        self.stats.steps = steps;
        self.stats.t_reached = t;
        self.progress.update(t, steps)
    }
}

/// How a dynamic run ended: its statistics (as far as it got), the last
/// sensor readings, the largest strains, and the error if it failed.
struct DynamicOutcome {
    stats: Option<DynamicStats>,
    sensors: SensorReadings,
    extremes: Option<Vec<StrainExtremes>>,
    error: Option<String>,
    /// Stopped by the progress callback after the step at this time [s],
    /// where its checkpoint was written (the integrators call
    /// [`Observer::stopped`] before they stop; had the checkpoint failed,
    /// the run would have ended with that error instead).
    stopped: Option<f64>,
    /// Bodies and joints: what the recorder tracked, and how well the
    /// joints held.
    multibody: Option<(MultibodyTrack, ConstraintSummary)>,
    /// The results in memory.
    record: Record,
    /// Where the run stands.
    standing: Standing,
}

/// The files a dynamic run writes into its directory (`plate_NNNNNN.vtu`
/// besides these).
const DYNAMIC_FILES: [&str; 12] = [
    "plate.pvd",
    "bodies.pvd",
    "joints.png",
    "bodies.png",
    "sensors.csv",
    "energy.csv",
    "bodies.csv",
    "joints.csv",
    "sensors.png",
    "energy.png",
    "plate.png",
    CHECKPOINT,
];

/// Remove what an earlier dynamic run left in `dir`: the files of
/// [`DYNAMIC_FILES`] and each plate's `NAME.pvd` (unless `keep_files`, when
/// resuming) and every `NAME_NNNNNN.vtu` of a plate, or `bodies_NNNNNN.vtu`,
/// not named in `keep_vtu` — so that a resumed run drops the steps the
/// stopped run wrote after its checkpoint.
fn remove_stale_outputs(dir: &Path, plates: &[&str], keep_files: bool, keep_vtu: &[(f64, String)]) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let series = plates.iter().chain(&["bodies"]).any(|p| name.starts_with(&format!("{p}_")));
        let collection = plates.iter().any(|p| name == format!("{p}.pvd"));
        let stale = if series && name.ends_with(".vtu") {
            !keep_vtu.iter().any(|(_, kept)| *kept == name)
        } else {
            !keep_files && (collection || DYNAMIC_FILES.contains(&name.as_str()))
        };
        if stale {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// The output files of a dynamic run in `dir` (none without one):
/// `sensors.csv`, `energy.csv` (with the drives' work if there are drives),
/// `bodies.csv` and `joints.csv` with bodies or joints, VTK and plots as the
/// scenario asks; created, or reopened after the outputs of the checkpoint
/// `recorded` (`resuming`). The in-memory `record` gets their columns.
/// Returns the files, whether there are drives and the bodies' and joints'
/// probe.
fn open_outputs(
    scenario: &Scenario,
    model: &Model,
    dir: Option<&Path>,
    t_end: f64,
    recorded: &mut RecorderState,
    resuming: bool,
    record: &mut Record,
) -> Result<(OutputFiles, bool, Option<MultibodyProbe>), String> {
    let mut columns = vec!["t".to_string()];
    for s in &scenario.sensors {
        for c in ["x", "y", "z"] {
            columns.push(format!("{}.{c}", s.name));
        }
    }
    let outputs = recorded.outputs;
    let open = |name: &str, columns: &[String]| match dir {
        None => Ok(None),
        Some(dir) if resuming => CsvWriter::resume(&dir.join(name), columns, outputs).map(Some),
        Some(dir) => CsvWriter::create(&dir.join(name), columns).map(Some),
    };
    let sensors_csv = match open("sensors.csv", &columns) {
        Ok(w) => w,
        Err(e) => return Err(format!("cannot write sensors.csv: {e}")),
    };
    let drives = model.multibody.joints.iter().any(|j| j.drive.is_some());
    let mut energy_cols: Vec<String> =
        ["t", "kinetic", "elastic", "potential", "total", "dissipated"].iter().map(|s| s.to_string()).collect();
    if drives {
        energy_cols.push("driver_work".into());
    }
    let energy_csv = match open("energy.csv", &energy_cols) {
        Ok(w) => w,
        Err(e) => return Err(format!("cannot write energy.csv: {e}")),
    };
    let probe = MultibodyProbe::new(model);
    let multibody_csv = match &probe {
        None => None,
        Some(_) => {
            let (body_cols, joint_cols) = (MultibodyProbe::body_columns(model), MultibodyProbe::joint_columns(model));
            let blank = |columns: Vec<String>| Some(Series { columns, rows: Vec::new() });
            if record.bodies.is_none() {
                (record.bodies, record.joints) = (blank(body_cols.clone()), blank(joint_cols.clone()));
            }
            match (open("bodies.csv", &body_cols), open("joints.csv", &joint_cols)) {
                (Ok(Some(b)), Ok(Some(j))) => Some((b, j)),
                (Ok(_), Ok(_)) => None,
                (Err(e), _) | (_, Err(e)) => {
                    return Err(format!("cannot write bodies.csv or joints.csv: {e}"));
                }
            }
        }
    };
    if record.sensors.columns.is_empty() {
        record.sensors.columns.clone_from(&columns);
        record.energy.columns.clone_from(&energy_cols);
    }
    let files_dir = dir.map(Path::to_path_buf).unwrap_or_default();
    let vtk = (scenario.output.vtk && scenario.plate && dir.is_some()).then_some(scenario.output.vtk_precision);
    let mut plates = PlateFiles::of(model, &files_dir, vtk);
    for (p, series) in plates.iter_mut().zip(std::mem::take(&mut recorded.vtk_series)) {
        if let Some(w) = &mut p.vtk {
            w.restore_series(series);
        }
    }
    let files = OutputFiles {
        plates,
        sensors_csv,
        energy_csv,
        multibody_csv,
        bodies_vtk: (scenario.output.vtk && !model.multibody.bodies.is_empty() && dir.is_some()).then(|| {
            let mut b = BodiesVtk::new(model, &files_dir);
            b.series = recorded.bodies_vtk_series.clone();
            b
        }),
        plots: scenario.output.plots && dir.is_some(),
        plate: scenario.plate,
        dir: files_dir,
        t_end,
        written: Written {
            outputs: recorded.outputs,
            shapes: std::mem::take(&mut recorded.shapes),
            vtk_series: Vec::new(),
            bodies_vtk_series: Vec::new(),
            extremes: std::mem::take(&mut recorded.extremes),
            last_t: recorded.last_t,
            last_sensors: recorded.last.clone(),
            last_energy: energy_row(recorded.last_t, &recorded.last_energies, drives),
        },
    };
    Ok((files, drives, probe))
}

/// The outcome of a dynamic run from its recorder `rec` and the
/// integrator's `result`: the statistics, or on a failure or a stop those
/// the outputs written show; the state to go on from after a pause or a
/// stop; the constraints' violations held by `sys`.
fn conclude(
    mut rec: Recorder,
    result: Result<DynamicStats, DynamicError>,
    sys: &System,
    model: &Model,
) -> DynamicOutcome {
    // Whatever happened, what was handed over is written and the series closed.
    // Where the run stands: the state to go on from (a pause or an
    // interruption), else the last output.
    let resume = rec.held.take().map(|state| rec.checkpoint_of(state));
    let mut standing = Standing {
        t: rec.last_t,
        steps: rec.stats.steps,
        x: std::mem::take(&mut rec.last_x),
        v: std::mem::take(&mut rec.last_v),
        energies: rec.last_energies,
        resume: None,
    };
    if let Some(ck) = &resume {
        (standing.t, standing.steps) = (ck.integrator.t(), ck.integrator.steps());
        (standing.x, standing.v) = ck.integrator.coordinates();
    }
    let Recorder {
        writer,
        last,
        last_t,
        stats: mut partial,
        first_balance,
        max_drift,
        last_energies,
        track,
        record,
        ..
    } = rec;
    // Springs alone make no constraint: then nothing was violated.
    let multibody = (!model.multibody.is_empty()).then(|| {
        let c = &sys.constraints;
        let held = ConstraintSummary {
            max_position_violation: c.max_position_violation,
            max_orientation_violation: c.max_orientation_violation,
            max_velocity_violation: c.max_velocity_violation,
        };
        (track, held)
    });
    let (written, post) = writer.finish();
    let extremes = written.as_ref().map(|w| w.extremes.clone());
    standing.resume = resume.map(|mut ck| {
        if let Some(w) = &written {
            fill_written(&mut ck, w);
        }
        ck
    });
    let error = match (result, post) {
        (Ok(stats), None) => {
            standing.steps = stats.steps;
            return DynamicOutcome {
                stats: Some(stats),
                sensors: last,
                extremes,
                error: None,
                stopped: None,
                multibody,
                record,
                standing,
            };
        }
        (Ok(_), Some(p)) => Err(p),
        (Err(e), None) => Ok(e),
        (Err(e), Some(p)) => Err(format!("{e}; {p}")),
    };
    // What the outputs hold: up to the last output step -- the last one
    // written where the writer failed (later ones were only handed over).
    let (mut sensors, mut total, mut dissipated) = (last, last_energies.total(), last_energies.dissipated);
    partial.t_reached = last_t;
    if let (Err(_), Some(w)) = (&error, &written) {
        sensors = w.last_sensors.clone();
        partial.t_reached = w.last_t;
        total = w.last_energy.get(4).copied().unwrap_or(0.0);
        dissipated = w.last_energy.get(5).copied().unwrap_or(0.0);
    }
    partial.energy_initial = first_balance.unwrap_or(0.0);
    partial.energy_final = total;
    partial.max_abs_drift = max_drift;
    partial.dissipated = dissipated;
    partial.external_work = last_energies.external_work;
    partial.driver_work = last_energies.driver_work;
    let (message, stopped) = match error {
        Ok(DynamicError::Stopped(t)) => (DynamicError::Stopped(t).to_string(), Some(t)),
        Ok(e) => (e.to_string(), None),
        Err(e) => (e, None),
    };
    if stopped.is_none() {
        standing.resume = None;
    }
    DynamicOutcome {
        stats: Some(partial),
        sensors,
        extremes,
        error: Some(message),
        stopped,
        multibody,
        record,
        standing,
    }
}

/// A dynamic run: integrate and write `sensors.csv`, `energy.csv`, VTK and
/// plots into `dir` (on the output thread).
fn dynamic(
    scenario: &Scenario,
    model: &Model,
    dir: Option<&Path>,
    integrator: Integrator,
    opts: &DynamicOptions,
    progress: &mut dyn Progress,
    piece: Piece,
) -> DynamicOutcome {
    let Piece { checkpoint, record, .. } = piece;
    let keep_record = record.is_some();
    let mut record = record.unwrap_or_default();
    let fail = |e: String, record: Record| DynamicOutcome {
        stats: None,
        sensors: SensorReadings::new(),
        extremes: None,
        error: Some(e),
        stopped: None,
        multibody: None,
        record,
        standing: Standing::default(),
    };
    let (mut recorded, state) = match checkpoint {
        Some(ck) => (ck.recorder, Some(ck.integrator)),
        None => (RecorderState::default(), None),
    };
    // Outputs of an earlier run in the same directory would mix with this
    // one's: remove the files this run writes (and only those) -- unless
    // this run resumes that one, when only the VTK steps after its
    // checkpoint go.
    let damping = Damping { mass: scenario.damping_mass, stiffness: scenario.damping_stiffness };
    let mut sys = match System::new(model, damping) {
        Ok(s) => s,
        Err(e) => return fail(e.to_string(), record),
    };
    let kept: Vec<(f64, String)> =
        recorded.vtk_series.iter().flatten().chain(&recorded.bodies_vtk_series).cloned().collect();
    if let Some(dir) = dir {
        let plates: Vec<&str> = model.plates.iter().map(|p| p.name.as_str()).collect();
        remove_stale_outputs(dir, &plates, state.is_some(), &kept);
    }
    let (files, drives, probe) =
        match open_outputs(scenario, model, dir, opts.t_end, &mut recorded, state.is_some(), &mut record) {
            Ok(f) => f,
            Err(e) => return fail(e, record),
        };
    let writer = match OutputThread::spawn(files) {
        Ok(w) => w,
        Err(e) => return fail(e, record),
    };
    let ns = model.n_system();
    let mut x = vec![0.0; ns];
    let mut v = initial_velocities(scenario, model);
    let lambda = vec![0.0; sys.constraints.len()];
    let mut rec = Recorder {
        model,
        sensors: &scenario.sensors,
        writer,
        progress,
        last: recorded.last,
        last_t: recorded.last_t,
        stats: DynamicStats::default(),
        first_balance: recorded.first_balance,
        max_drift: recorded.max_drift,
        last_energies: recorded.last_energies,
        energy_scale: recorded.energy_scale,
        first_net: recorded.first_net,
        scenario,
        dir: dir.map(Path::to_path_buf),
        next_checkpoint: recorded.next_checkpoint,
        drives,
        probe,
        lambda,
        track: recorded.multibody,
        record,
        keep_record,
        held: None,
        last_x: Vec::new(),
        last_v: Vec::new(),
    };
    let result = match (integrator, state) {
        (Integrator::GeneralizedAlpha, None) => {
            generalized_alpha::integrate(&mut sys, &mut x, &mut v, opts, &mut rec, None)
        }
        (Integrator::GeneralizedAlpha, Some(IntegratorState::GeneralizedAlpha(s))) => {
            generalized_alpha::integrate(&mut sys, &mut x, &mut v, opts, &mut rec, Some(s))
        }
        (Integrator::Verlet, None) => verlet::integrate(&mut sys, &mut x, &mut v, opts, &mut rec, None),
        (Integrator::Verlet, Some(IntegratorState::Verlet(s))) => {
            verlet::integrate(&mut sys, &mut x, &mut v, opts, &mut rec, Some(s))
        }
        _ => Err(DynamicError::Options("the checkpoint was written by another integrator".into())),
    };
    conclude(rec, result, &sys, model)
}
