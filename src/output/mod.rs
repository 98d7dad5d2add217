//! What a run writes (SCENARIO.md): `summary.json`, always last, so that its
//! presence means the run finished — with `"status": "ok"` or the error.
//!
//! `summary.json`, every `.vtu` and the `.pvd` are written to a temporary
//! name in the same directory and renamed into place, so a reader never sees
//! one partly written. The CSV time series are streamed and flushed at every
//! output step: complete up to the last output step at any time.

pub mod csv;
pub mod multibody;
pub mod plots;
pub mod vtk;
pub mod writer;

use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Position and displacement of one sensor.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct SensorValue {
    /// `[x, y, z]` \[m\]
    pub position: [f64; 3],
    /// `[ux, uy, uz]` \[m\]
    pub displacement: [f64; 3],
}

/// Sensor readings by name.
pub type SensorReadings = BTreeMap<String, SensorValue>;

/// One reported static load step.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct LoadStepSummary {
    /// Load factor.
    pub factor: f64,
    /// Newton iterations spent on it.
    pub iterations: usize,
    /// Sensor readings at it.
    pub sensors: SensorReadings,
}

/// One plate in the summary of a file with several.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlateSummary {
    /// Formulation name.
    pub formulation: String,
    /// `[nx, ny]`.
    pub elements: [usize; 2],
    /// Free coordinates.
    pub coordinates: usize,
}

/// The contents of `summary.json`.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Summary {
    /// `"static"`, `"dynamic"` or `"modal"`.
    pub analysis: String,
    /// Formulation name (of the first plate; see `plates`).
    pub formulation: String,
    /// `[nx, ny]` (of the first plate; see `plates`).
    pub elements: [usize; 2],
    /// Free coordinates.
    pub coordinates: usize,
    /// With several plates: each one's formulation, elements and free
    /// coordinates, by name.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plates: Option<std::collections::BTreeMap<String, PlateSummary>>,
    /// Wall time of the solve \[s\].
    pub wall_time_s: f64,
    /// `"ok"` or the error.
    pub status: String,
    /// Sensors at the end of the run.
    pub sensors: SensorReadings,
    /// Static: every reported load step.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub load_steps: Option<Vec<LoadStepSummary>>,
    /// Dynamic: the steps taken.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub steps: Option<usize>,
    /// Dynamic: the time step \[s\].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    /// Dynamic, `dt = auto`: the smallest step taken and kept \[s\].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dt_min: Option<f64>,
    /// Dynamic, `dt = auto`: the largest step taken and kept \[s\].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dt_max: Option<f64>,
    /// Dynamic, `dt = auto`: steps discarded (explicit: by a rollback;
    /// implicit: for their error or a Newton failure; not counted in
    /// `steps`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rejected_steps: Option<usize>,
    /// Dynamic: the time reached \[s\].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t: Option<f64>,
    /// Dynamic: the integrator.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub integrator: Option<crate::solver::dynamics::Integrator>,
    /// Dynamic (implicit): Newton iterations.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub newton_iterations: Option<usize>,
    /// Dynamic (implicit): numeric factorizations of the iteration matrix.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub factorizations: Option<usize>,
    /// Dynamic (implicit): conjugate-gradient iterations of the Newton
    /// corrections.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub krylov_iterations: Option<usize>,
    /// Dynamic (implicit): where the wall time went.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub timings: Option<crate::solver::dynamics::Timings>,
    /// Dynamic: the energy balance.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub energy: Option<EnergySummary>,
    /// Modal: the natural frequencies \[Hz\], ascending (rigid-body modes ~0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frequencies_hz: Option<Vec<f64>>,
    /// Modal: how they were computed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub modal: Option<ModalSummary>,
    /// Static and dynamic: the largest principal Green–Lagrange membrane
    /// strain of the run (at the reported load steps or output steps; see
    /// [`crate::model::range`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_membrane_strain: Option<f64>,
    /// Static and dynamic: the largest principal curvature times the
    /// thickness, `|kappa| h`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_curvature_thickness: Option<f64>,
    /// Static and dynamic: the smallest principal membrane stretch
    /// `sqrt(1 + 2 E_min)` (1 unstrained; below `1/sqrt(3)` the continuum
    /// material softens in compression, see [`crate::model::range`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_membrane_stretch: Option<f64>,
    /// Bodies at the end (MULTIBODY.md).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bodies: Option<std::collections::BTreeMap<String, multibody::BodySummary>>,
    /// Joint reactions at the end.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub joints: Option<std::collections::BTreeMap<String, multibody::JointSummary>>,
    /// How well the joints held.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub constraints: Option<ConstraintSummary>,
    /// The whole system's momentum.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub momentum: Option<MomentumSummary>,
    /// Largest change of an initial velocity coordinate when projected
    /// onto the joints [m/s].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub initial_projection: Option<f64>,
    /// What the user should know about the results: a small-strain
    /// formulation taken past its range, for one (empty if nothing).
    pub warnings: Vec<String>,
}

/// How well the joints held over a run (largest residuals after the
/// projections, `solver::constraints`).
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct ConstraintSummary {
    /// Points that should coincide \[m\].
    pub max_position_violation: f64,
    /// Directions that should be orthonormal, perpendicular or equal [-].
    pub max_orientation_violation: f64,
    /// `|G v|` after the velocity projections [m/s].
    pub max_velocity_violation: f64,
}

/// The whole system's momentum over a run (about the global origin).
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct MomentumSummary {
    /// At the first output.
    pub initial: multibody::Momentum,
    /// At the last.
    pub r#final: multibody::Momentum,
    /// Largest `|P - P0|` over the outputs, relative to `|P0|` (absolute
    /// where that is zero).
    pub max_linear_drift: f64,
    /// The same for the angular momentum.
    pub max_angular_drift: f64,
}

/// How a modal analysis was computed (`solver::modal`).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ModalSummary {
    /// `"reference"` or `"static"`.
    pub about: String,
    /// `"dense"` or `"shift-invert"` (what `"auto"` chose).
    pub method: String,
    /// The shift, as a frequency `sign(sigma) sqrt(|sigma|) / (2 pi)` \[Hz\].
    pub shift_hz: f64,
    /// `omega^2` of every mode [rad^2/s^2], ascending.
    pub eigenvalues: Vec<f64>,
    /// Shift-invert restart cycles (0 for dense).
    pub cycles: usize,
    /// Shift-invert linear solves (0 for dense).
    pub solves: usize,
    /// Largest backward residual `||K phi - lambda M phi|| / (s ||M phi||)`.
    pub max_residual: f64,
    /// Relative asymmetry of the stiffness before symmetrization (follower loads).
    pub stiffness_asymmetry: f64,
}

/// The energy balance of a dynamic run \[J\].
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct EnergySummary {
    /// Total at `t = 0`.
    pub initial: f64,
    /// Total at the end.
    pub r#final: f64,
    /// Largest `|total + dissipated - follower_work - driver_work - initial|` over the
    /// output steps (the balance; equals the drift of the total when there
    /// is neither damping nor a follower load).
    pub max_abs_drift: f64,
    /// Dissipated by damping.
    pub dissipated: f64,
    /// Work done by follower loads.
    pub follower_work: f64,
    /// Work done by the drives of revolute joints (MULTIBODY.md; the
    /// balance is `total + dissipated - follower_work - driver_work`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub driver_work: Option<f64>,
}

/// Write `contents` to `path` atomically (temporary file, then rename).
pub fn write_atomic(path: &Path, contents: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension("partial");
    std::fs::write(&tmp, contents)?;
    std::fs::rename(&tmp, path)
}

/// Write `summary.json` into `dir`. Non-finite numbers would make invalid
/// JSON and are refused by the caller before this point.
pub fn write_summary(dir: &Path, summary: &Summary) -> std::io::Result<()> {
    let text = serde_json::to_string_pretty(summary).map_err(std::io::Error::other)?;
    write_atomic(&dir.join("summary.json"), text.as_bytes())
}
