//! The scenario file (SCENARIO.md): TOML schema, validation with errors that
//! name file, line and key, and the construction of the model it describes.
//!
//! Parsing is two-staged: [`schema`] mirrors the file with serde (unknown
//! keys and wrong types are rejected there, with the toml parser's position),
//! and [`Scenario::parse`] checks every value for physical sense and
//! consistency, keeping the position of each value for its message. The
//! checks go by part: `checker` (messages and positions), `plates`,
//! `supports` (supports and plate loads), `analysis`, `initial`,
//! `multibody` (bodies, joints, springs, body loads), `outputs` (sensors
//! and output settings) and `overrides` (the command line).

mod analysis;
mod builtin;
mod checker;
mod initial;
mod multibody;
mod outputs;
mod overrides;
mod plates;
pub mod schema;
pub mod set;
mod supports;

pub use crate::solver::dynamics::Integrator;
pub use analysis::Analysis;
pub use builtin::{builtin, BUILTIN};
pub use checker::ScenarioError;
pub use initial::InitialVelocity;
pub use multibody::BodyStart;
pub use outputs::{OutputSpec, Sensor};
pub use overrides::Overrides;
pub use plates::{model_plates, PlateDef, MAX_ELEMENTS, MAX_ELEMENTS_PER_SIDE};

use crate::mesh::Mesh;
use crate::model::body::{BodyLoad, RigidBody};
use crate::model::joint::{Joint, JointSpec};
use crate::model::spring::{LinearSpring, SpringSpec};
use crate::model::Model;
use checker::Checker;
use multibody::Parts;
use schema::FileSpec;
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::path::Path;

/// A checked scenario: every value physical, every reference on a plate.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    /// Where it came from (for messages).
    pub file: String,
    /// The plates, in file order (a file of bodies alone: one stand-in
    /// plate, see [`Scenario::plate`](#structfield.plate)).
    pub plates: Vec<PlateDef>,
    /// The sum of the gravity loads [m/s^2] (on every plate and body).
    pub gravity: crate::math::Vec3,
    /// Mass-proportional damping `alpha` [1/s].
    pub damping_mass: f64,
    /// Kelvin–Voigt damping `beta` \[s\].
    pub damping_stiffness: f64,
    /// Gauss points per direction of the continuum formulation.
    pub quadrature: usize,
    /// Analysis.
    pub analysis: Analysis,
    /// Sensors.
    pub sensors: Vec<Sensor>,
    /// Output.
    pub output: OutputSpec,
    /// Initial velocity field (dynamic analyses).
    pub initial: InitialVelocity,
    /// `false` for a file of bodies alone (its model holds a 1 x 1 plate
    /// with no free coordinate and writes no plate output).
    pub plate: bool,
    /// Rigid bodies with their initial velocities (MULTIBODY.md).
    pub bodies: Vec<BodyStart>,
    /// Joints, as given (built into equations by [`Scenario::build_model`]).
    pub joints: Vec<JointSpec>,
    /// Linear spring-dampers, as given.
    pub springs: Vec<SpringSpec>,
    /// Forces and torques on bodies.
    pub body_loads: Vec<BodyLoad>,
    /// The text it was parsed from and the command-line overrides applied
    /// (a checkpoint keeps both, so that a run resumes from its directory
    /// alone).
    pub source: String,
    /// See [`Scenario::source`].
    pub overrides: Overrides,
    /// The files it refers to (drive tables), by path as resolved, with
    /// their text as read at load time.
    pub attachments: BTreeMap<String, String>,
}

impl Scenario {
    /// Read and check the scenario file at `path`.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let src = std::fs::read_to_string(path).map_err(|e| ScenarioError {
            file: file.clone(),
            line: None,
            key: String::new(),
            message: format!("cannot read the file: {e}"),
        })?;
        Self::parse(&src, &file)
    }

    /// Parse and check scenario text `src`; `file` names it in messages.
    pub fn parse(src: &str, file: &str) -> Result<Self, ScenarioError> {
        Self::parse_with(src, file, &Overrides::default())
    }

    /// Parse scenario text `src`, replace the values named in `overrides`
    /// (command-line options), then check everything.
    pub fn parse_with(src: &str, file: &str, overrides: &Overrides) -> Result<Self, ScenarioError> {
        Self::parse_attached(src, file, overrides, &BTreeMap::new())
    }

    /// [`Scenario::parse_with`], with the files the scenario refers to
    /// (drive tables) given by path in `attachments` instead of read from
    /// disk: what [`Scenario::attachments`] holds, so that a scenario
    /// travels to another machine with its files. An empty `file` marks
    /// text made from a dictionary: messages are then `key: message`.
    pub fn parse_attached(
        src: &str,
        file: &str,
        overrides: &Overrides,
        attachments: &BTreeMap<String, String>,
    ) -> Result<Self, ScenarioError> {
        let ck = Checker { file, src, sets: &overrides.sets, attachments: RefCell::new(attachments.clone()) };
        let mut spec = file_spec(&ck, overrides)?;
        // A file of bodies alone (MULTIBODY.md) takes a stand-in plate.
        let plate = spec.plate.is_some();
        if !plate {
            plates::stand_in(&ck, &mut spec)?;
        }
        overrides.apply(&mut spec);
        let tables = spec.plate.as_ref().expect("the file's plates or the stand-in").tables();
        // The defaults of every plate: [material] (with the damping, which
        // is the same for all plates) and [model].
        let shared = spec.material.as_ref().map(|m| plates::material(&ck, m, "material")).transpose()?;
        let (damping_mass, damping_stiffness) = plates::damping(&ck, &spec, tables.len())?;
        let quadrature = plates::quadrature(&ck, &spec)?;
        let mut plates = plates::plate_defs(&ck, &spec, &tables, shared)?;
        let meshes: Vec<Mesh> = plates.iter().map(PlateDef::mesh).collect();
        let center = initial::default_center(&spec, &plates, plate);
        let (owners, gravity) = supports::place(&ck, &spec, &mut plates, &meshes)?;
        let analysis = analysis::analysis(&ck, &spec)?;
        let initial = initial::initial(&ck, &spec, &analysis, center, &plates, &meshes, plate)?;
        analysis::fits(&ck, &spec, &analysis, &plates, &meshes, plate)?;
        // Values each fine on their own that do not go together, or that
        // leave the model without sense.
        plates::consistency(&ck, &spec, &tables, &plates)?;
        outputs::consistency(&ck, &spec, &analysis)?;
        supports::consistency(&ck, &spec, &plates, &owners)?;
        let Parts { bodies, joints, springs, loads: body_loads } =
            multibody::multibody(&ck, &spec, &plates, quadrature, &analysis, &initial, plate)?;
        let sensors = outputs::sensors(&ck, &spec, &bodies, &plates, plate)?;
        let output = outputs::output(&ck, &spec, &analysis)?;
        Ok(Self {
            file: file.to_string(),
            plates,
            gravity,
            damping_mass,
            damping_stiffness,
            quadrature,
            analysis,
            sensors,
            output,
            initial,
            plate,
            bodies,
            joints,
            springs,
            body_loads,
            source: src.to_string(),
            overrides: overrides.clone(),
            attachments: ck.attachments.into_inner(),
        })
    }

    /// The first plate (the only one of a file with a single `[plate]`).
    pub fn first_plate(&self) -> &PlateDef {
        &self.plates[0]
    }

    /// Build the model: plates (mesh, formulation, supports and loads),
    /// bodies, joints and springs.
    pub fn build_model(&self) -> Model {
        let mut model = Model::from_plates(model_plates(&self.plates, self.quadrature));
        if !self.bodies.is_empty() || !self.joints.is_empty() || !self.springs.is_empty() {
            // (Body loads need bodies: the scenario checked that.)
            let bodies: Vec<RigidBody> = self.bodies.iter().map(|b| b.body.clone()).collect();
            let layout = model.layout();
            let joints = self
                .joints
                .iter()
                .map(|j| Joint::new(j.clone(), &layout, &bodies).expect("checked when the scenario was read"))
                .collect();
            let z0 = crate::model::joint::reference(&layout, &bodies);
            let springs = self
                .springs
                .iter()
                .map(|s| LinearSpring::new(s.clone(), &layout, &z0).expect("checked when the scenario was read"))
                .collect();
            let body_loads = self.body_loads.clone();
            model.multibody = crate::model::Multibody { bodies, joints, springs, body_loads, gravity: self.gravity };
        }
        model
    }
}

/// The file as serde reads it, with the `--set` settings of `overrides`
/// applied (the named overrides come later, after the stand-in plate of a
/// file of bodies alone): syntax, unknown keys and wrong types are errors
/// here.
fn file_spec(ck: &Checker, overrides: &Overrides) -> Result<FileSpec, ScenarioError> {
    let syntax = |e: toml::de::Error| {
        let message = e.message().trim().replace('\n', " ");
        let at = e.span().map(|s| s.start);
        let key = match at.and_then(set::index_of) {
            Some(i) => ck.sets[i].0.clone(),
            None => schema::key_path(ck.src, at, &message),
        };
        ck.err(e.span(), &key, message)
    };
    let mut doc = toml::de::DeTable::parse(ck.src).map_err(syntax)?;
    set::apply(doc.get_mut(), &overrides.sets)?;
    serde::Deserialize::deserialize(toml::de::Deserializer::from(doc)).map_err(syntax)
}
