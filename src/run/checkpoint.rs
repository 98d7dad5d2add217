//! Checkpoints: what a dynamic run saves at its output steps, and going on
//! from one (`lamina run --resume DIR`).

use super::{run_model, Piece, Progress, RunError, RunOptions};
use crate::model::range::StrainExtremes;
use crate::output::multibody::{Momentum, Snapshot};
use crate::output::{SensorReadings, Summary};
use crate::scenario::{Overrides, Scenario};
use crate::solver::dynamics::Energies;
use crate::solver::{generalized_alpha, verlet};
use std::path::Path;

/// The checkpoint file of a dynamic run, in its output directory.
pub const CHECKPOINT: &str = "checkpoint.json";

/// What `checkpoint.json` holds: the scenario (its text and overrides), the
/// state of the outputs written so far and the integrator's state, all at
/// one output step. Numbers round-trip exactly through JSON.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Checkpoint {
    /// Format version (2: a VTK series and a strain range per plate).
    pub version: u32,
    /// The scenario file as named when the run started.
    pub file: String,
    /// Its text.
    pub source: String,
    /// The command-line overrides applied to it.
    pub overrides: Overrides,
    /// The files it refers to (drive tables), as read when it was loaded.
    #[serde(default)]
    pub attachments: std::collections::BTreeMap<String, String>,
    /// The outputs written up to the checkpoint.
    pub recorder: RecorderState,
    /// The integrator at the checkpoint.
    pub integrator: IntegratorState,
}

/// Everything an integrator needs to go on from an output step exactly as
/// if it had not stopped there (a checkpoint; `lamina run --resume`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum IntegratorState {
    /// Velocity Verlet.
    Verlet(verlet::State),
    /// Generalized-alpha.
    GeneralizedAlpha(generalized_alpha::State),
}

impl IntegratorState {
    /// The time of the state \[s\].
    pub fn t(&self) -> f64 {
        match self {
            Self::Verlet(s) => s.t,
            Self::GeneralizedAlpha(s) => s.t,
        }
    }

    /// The steps taken up to the state.
    pub fn steps(&self) -> usize {
        match self {
            Self::Verlet(s) => s.steps,
            Self::GeneralizedAlpha(s) => s.stats.steps,
        }
    }

    /// Count `dw` \[J\] as work of the loads done at the state: what a load
    /// changed between two pieces of a run adds to the potential energy at
    /// once, so that the energy balance and the step controller's account
    /// of it stay continuous.
    pub fn add_external_work(&mut self, dw: f64) {
        match self {
            Self::Verlet(s) => s.add_external_work(dw),
            Self::GeneralizedAlpha(s) => {
                s.energies.external_work += dw;
                s.stats.external_work += dw;
            }
        }
    }

    /// The free displacements and velocities of the state.
    pub fn coordinates(&self) -> (Vec<f64>, Vec<f64>) {
        match self {
            Self::Verlet(s) => (s.x.clone(), s.v.clone()),
            Self::GeneralizedAlpha(s) => (s.x.clone(), s.v.clone()),
        }
    }
}

impl From<verlet::State> for IntegratorState {
    fn from(s: verlet::State) -> Self {
        Self::Verlet(s)
    }
}

impl From<generalized_alpha::State> for IntegratorState {
    fn from(s: generalized_alpha::State) -> Self {
        Self::GeneralizedAlpha(s)
    }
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
    /// Time of the last output \[s\].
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
    /// Each plate's VTK steps written.
    pub vtk_series: Vec<Vec<(f64, String)>>,
    /// The bodies' VTK steps written.
    #[serde(default)]
    pub bodies_vtk_series: Vec<(f64, String)>,
    /// Time of the next checkpoint \[s\].
    pub next_checkpoint: f64,
    /// Each plate's largest strains of the output steps so far.
    #[serde(default)]
    pub extremes: Vec<StrainExtremes>,
    /// Bodies and joints: each joint's last angle (continued across +-pi),
    /// the momentum at the first output and the largest drifts so far.
    #[serde(default)]
    pub multibody: MultibodyTrack,
}

/// What the recorder keeps of bodies and joints between output steps.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MultibodyTrack {
    /// Each joint's last angle \[rad\] (`None` for joints without one).
    pub angles: Vec<Option<f64>>,
    /// The momentum at the first output.
    pub initial: Option<Momentum>,
    /// Largest linear and angular momentum drifts (see [`crate::output::MomentumSummary`]).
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
    if ck.version != 2 {
        return Err(RunError::Unsupported(format!("{}: checkpoint version {} unknown", path.display(), ck.version)));
    }
    let overrides = Overrides { out: Some(dir.to_path_buf()), ..ck.overrides.clone() };
    let scenario = Scenario::parse_attached(&ck.source, &ck.file, &overrides, &ck.attachments)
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
    let model = scenario.build_model();
    let piece = Piece { checkpoint: Some(ck), ..Piece::default() };
    let (o, _) = run_model(scenario, &model, opts, progress, piece);
    o.error.map_or(Ok(o.summary), Err)
}
