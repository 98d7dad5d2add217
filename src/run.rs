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
use crate::model::Model;
use crate::output::csv::CsvWriter;
use crate::output::multibody::{BodiesVtk, Momentum, MultibodyProbe, Snapshot};
use crate::output::vtk::VtkWriter;
use crate::output::writer::{OutputFiles, OutputStep, OutputThread, Written};
use crate::output::{
    self, ConstraintSummary, EnergySummary, LoadStepSummary, ModalSummary, MomentumSummary, SensorReadings,
    SensorValue, Summary,
};
use crate::scenario::{Analysis, Overrides, Scenario, Sensor};
use crate::solver::dynamics::{
    Damping, DynamicError, DynamicOptions, DynamicStats, Energies, IntegratorState, Observer, System,
};
use crate::solver::modal::{self, About, ModalOptions};
use crate::solver::statics::{self, StaticOptions};
use crate::solver::{generalized_alpha, verlet};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Progress of a long run, for a progress bar or periodic lines.
pub trait Progress: Send {
    /// The run starts; it will end at simulated time `t_end` [s].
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
        /// Time of the step the run stopped after [s].
        t: f64,
        /// Time of the last output step written [s].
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
}

/// Readings of `sensors` at full displacement `u`.
pub fn read_sensors(model: &Model, sensors: &[Sensor], u: &[f64]) -> SensorReadings {
    let q = model.positions(u);
    sensors
        .iter()
        .map(|s| {
            let (x, y) = s.point;
            let r = model.mesh.field(&q, x, y).map(|f| f.r).unwrap_or([f64::NAN; 3]);
            let r0 = model.mesh.placement.position(x, y);
            let value = SensorValue { position: r, displacement: [r[0] - r0[0], r[1] - r0[1], r[2] - r0[2]] };
            (s.name.clone(), value)
        })
        .collect()
}

fn all_finite(r: &SensorReadings) -> bool {
    r.values().all(|v| v.position.iter().chain(&v.displacement).all(|x| x.is_finite()))
}

/// Run `scenario`, writing its outputs into `scenario.output.dir`.
pub fn run(scenario: &Scenario, opts: &RunOptions, progress: &mut dyn Progress) -> Result<Summary, RunError> {
    run_with(scenario, opts, progress, None)
}

/// The checkpoint file of a dynamic run, in its output directory.
pub const CHECKPOINT: &str = "checkpoint.json";

/// What `checkpoint.json` holds: the scenario (its text and overrides), the
/// state of the outputs written so far and the integrator's state, all at
/// one output step. Numbers round-trip exactly through JSON.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Checkpoint {
    /// Format version (1).
    pub version: u32,
    /// The scenario file as named when the run started.
    pub file: String,
    /// Its text.
    pub source: String,
    /// The command-line overrides applied to it.
    pub overrides: Overrides,
    /// The outputs written up to the checkpoint.
    pub recorder: RecorderState,
    /// The integrator at the checkpoint.
    pub integrator: IntegratorState,
}

/// The part of a run's output bookkeeping that a resumed run takes up.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct RecorderState {
    /// Output steps written (rows of the CSV files).
    pub outputs: usize,
    /// Plate lines drawn in `plate.png`.
    pub shapes: Vec<(f64, Vec<Vec<[f64; 3]>>)>,
    /// Last sensor readings and their time.
    pub last: SensorReadings,
    /// Time of the last output [s].
    pub last_t: f64,
    /// Energy balance at the first output.
    pub first_balance: Option<f64>,
    /// Largest drift seen.
    pub max_drift: f64,
    /// Energies at the last output.
    pub last_energies: Energies,
    /// Largest energy present so far.
    pub energy_scale: f64,
    /// Total energy less follower work at the first output.
    pub first_net: Option<f64>,
    /// VTK steps written.
    pub vtk_series: Vec<(f64, String)>,
    /// The bodies' VTK steps written.
    #[serde(default)]
    pub bodies_vtk_series: Vec<(f64, String)>,
    /// Time of the next checkpoint [s].
    pub next_checkpoint: f64,
    /// The largest strains of the output steps so far.
    #[serde(default)]
    pub extremes: StrainExtremes,
    /// Bodies and joints: each joint's last angle (continued across +-pi),
    /// the momentum at the first output and the largest drifts so far.
    #[serde(default)]
    pub multibody: MultibodyTrack,
}

/// What the recorder keeps of bodies and joints between output steps.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MultibodyTrack {
    /// Each joint's last angle [rad] (`None` for joints without one).
    pub angles: Vec<Option<f64>>,
    /// The momentum at the first output.
    pub initial: Option<Momentum>,
    /// Largest linear and angular momentum drifts (see [`MomentumSummary`]).
    pub drift: (f64, f64),
    /// The last output step's bodies, joints and momentum.
    pub last: Option<Snapshot>,
}

/// Go on with the dynamic run whose outputs are in `dir`, from its last
/// checkpoint (`lamina run --resume DIR`): outputs after the checkpoint are
/// replaced, and the result is the same as that of a run never stopped.
pub fn resume(dir: &Path, opts: &RunOptions, progress: &mut dyn Progress) -> Result<Summary, RunError> {
    let (scenario, ck) = load_checkpoint(dir)?;
    resume_from(&scenario, ck, opts, progress)
}

/// Read the checkpoint in `dir` and the scenario it holds (writing into
/// `dir`).
pub fn load_checkpoint(dir: &Path) -> Result<(Scenario, Checkpoint), RunError> {
    let nothing = |why: String| RunError::Unsupported(format!("{}: nothing to resume: {why}", dir.display()));
    if !dir.is_dir() {
        return Err(nothing("no such directory".into()));
    }
    let path = dir.join(CHECKPOINT);
    if !path.exists() {
        return Err(nothing(format!(
            "no {CHECKPOINT} here (a dynamic run leaves one when Ctrl-C stops it, and every \
             output.checkpoint_every); run the scenario afresh with `lamina run SCENARIO`"
        )));
    }
    let finished = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .is_some_and(|v| v["status"] == "ok");
    if finished {
        return Err(nothing("the run there is complete (summary.json says \"ok\")".into()));
    }
    let text = std::fs::read_to_string(&path)
        .map_err(|e| RunError::Unsupported(format!("{}: cannot read the checkpoint: {e}", path.display())))?;
    let ck: Checkpoint = serde_json::from_str(&text)
        .map_err(|e| RunError::Unsupported(format!("{}: not a checkpoint of this version: {e}", path.display())))?;
    if ck.version != 1 {
        return Err(RunError::Unsupported(format!("{}: checkpoint version {} unknown", path.display(), ck.version)));
    }
    let overrides = Overrides { out: Some(dir.to_path_buf()), ..ck.overrides.clone() };
    let scenario = Scenario::parse_with(&ck.source, &ck.file, &overrides)
        .map_err(|e| RunError::Unsupported(format!("{}: the saved scenario: {e}", path.display())))?;
    Ok((scenario, ck))
}

/// Go on with `scenario` from checkpoint `ck` (see [`load_checkpoint`]).
pub fn resume_from(
    scenario: &Scenario,
    ck: Checkpoint,
    opts: &RunOptions,
    progress: &mut dyn Progress,
) -> Result<Summary, RunError> {
    run_with(scenario, opts, progress, Some(ck))
}

fn run_with(
    scenario: &Scenario,
    opts: &RunOptions,
    progress: &mut dyn Progress,
    checkpoint: Option<Checkpoint>,
) -> Result<Summary, RunError> {
    // The whole run executes on the pool, so that its element loops start
    // from a worker thread and a one-thread pool runs them in place.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.unwrap_or(0))
        .build()
        .map_err(|e| RunError::Unsupported(format!("cannot start the worker threads: {e}")))?;
    pool.install(|| run_on_pool(scenario, opts, progress, checkpoint))
}

fn run_on_pool(
    scenario: &Scenario,
    opts: &RunOptions,
    progress: &mut dyn Progress,
    checkpoint: Option<Checkpoint>,
) -> Result<Summary, RunError> {
    let dir = scenario.output.dir.clone();
    std::fs::create_dir_all(&dir).map_err(|source| RunError::Io { path: dir.clone(), source })?;
    let summary_path = dir.join("summary.json");
    if summary_path.exists() {
        std::fs::remove_file(&summary_path).map_err(|source| RunError::Io { path: summary_path.clone(), source })?;
    }
    let model = scenario.build_model();
    let mut summary = Summary {
        analysis: scenario.analysis.name().to_string(),
        formulation: scenario.formulation.name().to_string(),
        elements: if scenario.plate { [scenario.elements.0, scenario.elements.1] } else { [0, 0] },
        coordinates: model.n_system(),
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
    };
    let start = Instant::now();
    let mut stopped = None;
    let result = match &scenario.analysis {
        Analysis::Static { load_steps } => {
            let sopts = StaticOptions { load_steps: *load_steps, verbose: opts.verbose, ..Default::default() };
            // A failed solve keeps the load steps that converged before it.
            let (converged, result) = match statics::solve(&model, &sopts) {
                Ok(sol) => (sol.steps, Ok(())),
                Err(e) => match e {
                    statics::StaticError::NoConvergence { ref converged, .. } => {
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
                    sensors: read_sensors(&model, &scenario.sensors, &s.u),
                })
                .collect();
            let probe = StrainProbe::new(&model.mesh, model.material.thickness);
            let mut extremes = StrainExtremes::default();
            for s in &converged {
                extremes.merge(&probe.extremes(&model.mesh, &model.positions(&s.u), s.factor));
            }
            if steps.iter().any(|s| !all_finite(&s.sensors)) {
                Err("the solution holds non-finite values".to_string())
            } else {
                report_range(&mut summary, &extremes, scenario, "load factor");
                summary.sensors = steps.last().map(|s| s.sensors.clone()).unwrap_or_default();
                summary.load_steps = Some(steps);
                result
            }
        }
        Analysis::Dynamic { integrator, t_end, dt, rho_inf, tolerance } => {
            let defaults = DynamicOptions::default();
            let dopts = DynamicOptions {
                t_end: *t_end,
                dt: *dt,
                every: scenario.output.every,
                rho_inf: *rho_inf,
                error_tolerance: tolerance.unwrap_or(defaults.error_tolerance),
                ..defaults
            };
            summary.integrator = Some(integrator.clone());
            progress.start(*t_end);
            let r = dynamic(scenario, &model, &dir, integrator, &dopts, progress, checkpoint);
            progress.finish();
            if let Some(stats) = &r.stats {
                fill_dynamic(&mut summary, stats);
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
                report_range(&mut summary, e, scenario, "t");
            }
            stopped = r.stopped;
            // A failed step names what the states before it showed (a
            // crushed element explains a Newton failure).
            r.error.map_or(Ok(()), |e| {
                Err(summary.warnings.iter().fold(e, |acc, w| format!("{acc}; the run had warned: {w}")))
            })
        }
        Analysis::Modal { modes, about, method, shift_hz, load_steps } => {
            let mopts = ModalOptions {
                modes: *modes,
                method: *method,
                shift: shift_hz.map(modal::shift_of_frequency),
                verbose: opts.verbose,
                ..Default::default()
            };
            let sopts = StaticOptions { load_steps: *load_steps, verbose: opts.verbose, ..Default::default() };
            modal_run(scenario, &model, &dir, *about, &sopts, &mopts, &mut summary)
        }
    };
    summary.wall_time_s = start.elapsed().as_secs_f64();
    match (&result, stopped) {
        (_, Some(_)) => summary.status = "interrupted".to_string(),
        (Err(e), None) => summary.status = format!("error: {e}"),
        (Ok(()), None) => {}
    }
    output::write_summary(&dir, &summary).map_err(|source| RunError::Io { path: summary_path, source })?;
    if let Some(t) = stopped {
        return Err(RunError::Interrupted { t, last_output: summary.t.unwrap_or(0.0), dir });
    }
    result.map_err(RunError::Solve)?;
    Ok(summary)
}

/// A modal run: the eigenpairs about the reference or the static state, then
/// `frequencies.csv` and (with `vtk`) `modes.pvd` with one `mode_NNNNNN.vtu`
/// per mode; the summary gets the frequencies.
fn modal_run(
    scenario: &Scenario,
    model: &Model,
    dir: &Path,
    about: About,
    sopts: &StaticOptions,
    mopts: &ModalOptions,
    summary: &mut Summary,
) -> Result<(), String> {
    // Outputs of an earlier run in the same directory would mix with this
    // one's: remove the files this run writes (and only those).
    if let Ok(entries) = std::fs::read_dir(dir) {
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if (name.starts_with("mode_") && name.ends_with(".vtu")) || name == "modes.pvd" || name == "frequencies.csv"
            {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
    let (u, factor) = match about {
        About::Reference => (vec![0.0; model.mesh.n_coords()], 0.0),
        About::Static => (modal::static_state(model, sopts).map_err(|e| e.to_string())?, 1.0),
    };
    summary.sensors = read_sensors(model, &scenario.sensors, &u);
    if !all_finite(&summary.sensors) {
        return Err("the static state holds non-finite values".to_string());
    }
    let sol = modal::solve(model, &u, factor, mopts).map_err(|e| e.to_string())?;
    summary.frequencies_hz = Some(sol.frequencies_hz.clone());
    summary.modal = Some(ModalSummary {
        about: about.name().to_string(),
        method: sol.method.name().to_string(),
        shift_hz: modal::frequency_hz(sol.shift),
        eigenvalues: sol.eigenvalues.clone(),
        cycles: sol.cycles,
        solves: sol.solves,
        max_residual: sol.max_residual,
        stiffness_asymmetry: sol.stiffness_asymmetry,
    });
    let mut csv = String::from("mode,frequency_hz\n");
    for (i, f) in sol.frequencies_hz.iter().enumerate() {
        csv += &format!("{},{f:.12e}\n", i + 1);
    }
    let path = dir.join("frequencies.csv");
    output::write_atomic(&path, csv.as_bytes()).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    if scenario.output.vtk {
        let mut vtk = VtkWriter::new(&model.mesh, dir).named("modes", "mode").precision(scenario.output.vtk_precision);
        let size = model.mesh.lx.max(model.mesh.ly);
        let rest = vec![0.0; model.mesh.n_coords()];
        for (i, phi) in sol.shapes.iter().enumerate() {
            let q = model.positions(&mode_displacement(model, &u, phi, MODE_AMPLITUDE * size));
            vtk.write(&model.mesh, i + 1, (i + 1) as f64, &q, &rest)?;
        }
        vtk.finish()?;
    }
    Ok(())
}

/// The largest nodal displacement of a mode shape in `modes.pvd`, as a
/// fraction of the larger side of the plate.
pub const MODE_AMPLITUDE: f64 = 0.1;

/// The full displacement drawn for mode shape `phi` (free coordinates) about
/// the state `u`: `u + s phi`, with `s` such that the largest nodal
/// displacement `|s phi_R|` is `amplitude` [m] (`phi` itself if it moves no node).
pub fn mode_displacement(model: &Model, u: &[f64], phi: &[f64], amplitude: f64) -> Vec<f64> {
    let full = model.expand_velocity(phi);
    let largest = (0..model.mesh.n_nodes())
        .map(|n| (0..3).map(|c| full[12 * n + c].powi(2)).sum::<f64>().sqrt())
        .fold(0.0f64, f64::max);
    let s = if largest > 0.0 { amplitude / largest } else { 1.0 };
    u.iter().zip(&full).map(|(a, b)| a + s * b).collect()
}

/// The strain range of a run in its summary, with the warnings for its
/// formulation (`when` names what the extremes are stamped with).
fn report_range(summary: &mut Summary, extremes: &StrainExtremes, scenario: &Scenario, when: &str) {
    summary.max_membrane_strain = Some(extremes.membrane);
    summary.max_curvature_thickness = Some(extremes.curvature_thickness);
    summary.min_membrane_stretch = Some(extremes.min_stretch);
    summary.warnings.extend(extremes.warnings(scenario.formulation, when));
}

fn fill_dynamic(summary: &mut Summary, stats: &DynamicStats) {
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
fn energy_row(t: f64, e: &Energies, drives: bool) -> Vec<f64> {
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
    dir: PathBuf,
    next_checkpoint: f64,
    /// `energy.csv` has the `driver_work` column.
    drives: bool,
    /// Bodies and joints: the probe, the last multipliers, and the track.
    probe: Option<MultibodyProbe>,
    lambda: Vec<f64>,
    track: MultibodyTrack,
}

impl Recorder<'_> {
    /// Write `checkpoint.json` for the integrator state `state`, once every
    /// output step handed over so far is on disk.
    fn write_checkpoint(&mut self, state: IntegratorState) -> Result<(), String> {
        let mut ck = Checkpoint {
            version: 1,
            file: self.scenario.file.clone(),
            source: self.scenario.source.clone(),
            overrides: self.scenario.overrides.clone(),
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
                extremes: StrainExtremes::default(),
                multibody: self.track.clone(),
            },
            integrator: state,
        };
        let path = self.dir.join(CHECKPOINT);
        self.writer.after_written(Box::new(move |w: &Written| {
            ck.recorder.outputs = w.outputs;
            ck.recorder.shapes = w.shapes.clone();
            ck.recorder.vtk_series = w.vtk_series.clone();
            ck.recorder.bodies_vtk_series = w.bodies_vtk_series.clone();
            ck.recorder.extremes = w.extremes;
            let json = serde_json::to_vec(&ck).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
            output::write_atomic(&path, &json).map_err(|e| format!("cannot write {}: {e}", path.display()))
        }))
    }
}

impl Observer for Recorder<'_> {
    fn output(&mut self, t: f64, x: &[f64], v: &[f64], e: &Energies) -> Result<(), String> {
        // Everything is checked before anything is handed over, so a
        // diverged step leaves no trace: the CSV rows and the VTK series stay
        // complete and in step up to the last good output.
        let diverged = |why: String| format!("the solution diverged at t = {t:.6} s: {why}");
        if x.iter().chain(v).any(|z| !z.is_finite()) {
            return Err(diverged("the state holds non-finite values (NaN or Inf)".into()));
        }
        let u = self.model.expand(x);
        let readings = read_sensors(self.model, self.sensors, &u);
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
        self.writer.step(step)?;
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

    fn checkpoint(&mut self, t: f64, state: &dyn Fn() -> IntegratorState) -> Result<(), String> {
        let Some(every) = self.scenario.output.checkpoint_every else { return Ok(()) };
        if t < self.next_checkpoint - 1e-9 * every {
            return Ok(());
        }
        self.next_checkpoint = t + every;
        self.write_checkpoint(state())
    }

    fn stopped(&mut self, _t: f64, state: &dyn Fn() -> IntegratorState) -> Result<(), String> {
        self.write_checkpoint(state())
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
    extremes: Option<StrainExtremes>,
    error: Option<String>,
    /// Stopped by the progress callback after the step at this time [s],
    /// where its checkpoint was written (the integrators call
    /// [`Observer::stopped`] before they stop; had the checkpoint failed,
    /// the run would have ended with that error instead).
    stopped: Option<f64>,
    /// Bodies and joints: what the recorder tracked, and how well the
    /// joints held.
    multibody: Option<(MultibodyTrack, ConstraintSummary)>,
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
/// [`DYNAMIC_FILES`] (unless `keep_files`, when resuming) and every
/// `plate_NNNNNN.vtu` not named in `keep_vtu` — so that a resumed run drops
/// the steps the stopped run wrote after its checkpoint.
fn remove_stale_outputs(dir: &Path, keep_files: bool, keep_vtu: &[(f64, String)]) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let stale = if (name.starts_with("plate_") || name.starts_with("bodies_")) && name.ends_with(".vtu") {
            !keep_vtu.iter().any(|(_, kept)| *kept == name)
        } else {
            !keep_files && DYNAMIC_FILES.contains(&name.as_str())
        };
        if stale {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// A dynamic run: integrate and write `sensors.csv`, `energy.csv`, VTK and
/// plots into `dir` (on the output thread).
fn dynamic(
    scenario: &Scenario,
    model: &Model,
    dir: &Path,
    integrator: &str,
    opts: &DynamicOptions,
    progress: &mut dyn Progress,
    checkpoint: Option<Checkpoint>,
) -> DynamicOutcome {
    let fail = |e: String| DynamicOutcome {
        stats: None,
        sensors: SensorReadings::new(),
        extremes: None,
        error: Some(e),
        stopped: None,
        multibody: None,
    };
    let (recorded, state) = match checkpoint {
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
        Err(e) => return fail(e.to_string()),
    };
    let kept: Vec<(f64, String)> = recorded.vtk_series.iter().chain(&recorded.bodies_vtk_series).cloned().collect();
    remove_stale_outputs(dir, state.is_some(), &kept);
    let mut columns = vec!["t".to_string()];
    for s in &scenario.sensors {
        for c in ["x", "y", "z"] {
            columns.push(format!("{}.{c}", s.name));
        }
    }
    let open = |name: &str, columns: &[String]| match state {
        Some(_) => CsvWriter::resume(&dir.join(name), columns, recorded.outputs),
        None => CsvWriter::create(&dir.join(name), columns),
    };
    let sensors_csv = match open("sensors.csv", &columns) {
        Ok(w) => w,
        Err(e) => return fail(format!("cannot write sensors.csv: {e}")),
    };
    let drives = model.multibody.joints.iter().any(|j| j.drive.is_some());
    let mut energy_cols: Vec<String> =
        ["t", "kinetic", "elastic", "potential", "total", "dissipated"].iter().map(|s| s.to_string()).collect();
    if drives {
        energy_cols.push("driver_work".into());
    }
    let energy_csv = match open("energy.csv", &energy_cols) {
        Ok(w) => w,
        Err(e) => return fail(format!("cannot write energy.csv: {e}")),
    };
    let probe = MultibodyProbe::new(model);
    let multibody_csv = match &probe {
        None => None,
        Some(_) => {
            let bodies = open("bodies.csv", &MultibodyProbe::body_columns(model));
            let joints = open("joints.csv", &MultibodyProbe::joint_columns(model));
            match (bodies, joints) {
                (Ok(b), Ok(j)) => Some((b, j)),
                (Err(e), _) | (_, Err(e)) => return fail(format!("cannot write bodies.csv or joints.csv: {e}")),
            }
        }
    };
    let vtk = (scenario.output.vtk && scenario.plate).then(|| {
        let mut w = VtkWriter::new(&model.mesh, dir).precision(scenario.output.vtk_precision);
        w.restore_series(recorded.vtk_series);
        w
    });
    let files = OutputFiles {
        mesh: model.mesh.clone(),
        thickness: model.material.thickness,
        sensors_csv,
        energy_csv,
        multibody_csv,
        bodies_vtk: (scenario.output.vtk && !model.multibody.bodies.is_empty()).then(|| {
            let mut b = BodiesVtk::new(model, dir);
            b.series = recorded.bodies_vtk_series.clone();
            b
        }),
        vtk,
        plots: scenario.output.plots,
        plate: scenario.plate,
        dir: dir.to_path_buf(),
        t_end: opts.t_end,
        written: Written {
            outputs: recorded.outputs,
            shapes: recorded.shapes,
            vtk_series: Vec::new(),
            bodies_vtk_series: Vec::new(),
            extremes: recorded.extremes,
            last_t: recorded.last_t,
            last_sensors: recorded.last.clone(),
            last_energy: energy_row(recorded.last_t, &recorded.last_energies, drives),
        },
    };
    let writer = match OutputThread::spawn(files) {
        Ok(w) => w,
        Err(e) => return fail(e),
    };
    let (nf, ns) = (model.n_free(), model.n_system());
    let mut x = vec![0.0; ns];
    let mut v = vec![0.0; ns];
    model.dofs.restrict(&scenario.initial.coordinates(&model.mesh), &mut v[..nf]);
    for (k, b) in scenario.bodies.iter().enumerate() {
        let vb = RigidBody::velocities(&b.body.q0, &b.velocity, &b.angular_velocity);
        v[nf + 12 * k..nf + 12 * (k + 1)].copy_from_slice(&vb);
    }
    let lambda = vec![0.0; sys.constraints.as_ref().map_or(0, |c| c.len())];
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
        dir: dir.to_path_buf(),
        next_checkpoint: recorded.next_checkpoint,
        drives,
        probe,
        lambda,
        track: recorded.multibody,
    };
    let result = match (integrator, state) {
        ("generalized-alpha", None) => generalized_alpha::integrate(&mut sys, &mut x, &mut v, opts, &mut rec),
        ("generalized-alpha", Some(IntegratorState::GeneralizedAlpha(s))) => {
            generalized_alpha::integrate_from(&mut sys, &mut x, &mut v, opts, &mut rec, Some(s))
        }
        (_, None) => verlet::integrate(&mut sys, &mut x, &mut v, opts, &mut rec),
        (_, Some(IntegratorState::Verlet(s))) => {
            verlet::integrate_from(&mut sys, &mut x, &mut v, opts, &mut rec, Some(s))
        }
        _ => Err(DynamicError::Options("the checkpoint was written by another integrator".into())),
    };
    // Whatever happened, what was handed over is written and the series closed.
    let Recorder { writer, last, last_t, stats: mut partial, first_balance, max_drift, last_energies, track, .. } = rec;
    let multibody = sys.constraints.as_ref().map(|c| {
        let held = ConstraintSummary {
            max_position_violation: c.max_position_violation,
            max_orientation_violation: c.max_orientation_violation,
            max_velocity_violation: c.max_velocity_violation,
        };
        (track, held)
    });
    let (written, post) = writer.finish();
    let extremes = written.as_ref().map(|w| w.extremes);
    let error = match (result, post) {
        (Ok(stats), None) => {
            return DynamicOutcome {
                stats: Some(stats),
                sensors: last,
                extremes,
                error: None,
                stopped: None,
                multibody,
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
    DynamicOutcome { stats: Some(partial), sensors, extremes, error: Some(message), stopped, multibody }
}
