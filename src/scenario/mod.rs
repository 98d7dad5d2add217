//! The scenario file (SCENARIO.md): TOML schema, validation with errors that
//! name file, line and key, and the construction of the model it describes.
//!
//! Parsing is two-staged: [`schema`] mirrors the file with serde (unknown
//! keys and wrong types are rejected there, with the toml parser's position),
//! and [`Scenario::parse`] checks every value for physical sense and
//! consistency, keeping the position of each value for its message.

pub mod schema;
pub mod set;

use crate::formulation::{Continuum, FormulationKind, Material};
use crate::mesh::{Edge, Mesh, Placement};
use crate::model::body::{inertia_tensor, BodyError, BodyLoad, RigidBody};
use crate::model::joint::{DriveLaw, Joint, JointKind, JointSpec, Side, TorsionSpring};
use crate::model::spring::{LinearSpring, SpringSpec};
use crate::model::table::TimeTable;
use crate::model::{Anchor, Load, Model, Slot, Support};
use crate::output::vtk::Precision;
pub use crate::solver::dynamics::Integrator;
use crate::solver::modal::{About, Method, DENSE_MAX};
use schema::{AnalysisSpec, FileSpec, LoadSpec, PointSpec, SideSpec, SupportSpec};
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// A problem in a scenario file, with where it is.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub struct ScenarioError {
    /// The file (as given, or `<builtin NAME>`).
    pub file: String,
    /// 1-based line, where known.
    pub line: Option<usize>,
    /// Dotted key path, e.g. `material.poisson_ratio` or `support[2].point`
    /// (`support[0]` is the first `[[support]]`); empty if not known.
    pub key: String,
    /// What is wrong and what is accepted.
    pub message: String,
}

impl std::fmt::Display for ScenarioError {
    /// `file:line: key: message`, leaving out what is not known.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut parts = Vec::new();
        if !self.file.is_empty() {
            parts.push(match self.line {
                Some(l) => format!("{}:{l}", self.file),
                None => self.file.clone(),
            });
        }
        if !self.key.is_empty() {
            parts.push(self.key.clone());
        }
        parts.push(self.message.clone());
        write!(f, "{}", parts.join(": "))
    }
}

/// The kind of analysis and its settings.
#[derive(Clone, Debug, PartialEq)]
pub enum Analysis {
    /// Static equilibrium with `load_steps` equal increments.
    Static {
        /// Reported increments.
        load_steps: usize,
    },
    /// Time integration (run by the dynamics module, when present).
    Dynamic {
        /// The integrator (default verlet).
        integrator: Integrator,
        /// End time [s].
        t_end: f64,
        /// Time step [s], `None` for `"auto"`.
        dt: Option<f64>,
        /// Generalized-alpha spectral radius.
        rho_inf: f64,
        /// Generalized-alpha with `dt = "auto"`: the local position error
        /// a step may make [m] (`None`: the default,
        /// [`crate::solver::dynamics::DEFAULT_ERROR_TOLERANCE`]).
        tolerance: Option<f64>,
    },
    /// Natural frequencies and mode shapes (`solver::modal`).
    Modal {
        /// How many (the nearest the shift; default 10).
        modes: usize,
        /// Linearized about the reference or a static equilibrium.
        about: About,
        /// Dense, shift-invert, or chosen by size.
        method: Method,
        /// Shift [Hz]: the modes with `omega^2` nearest `sign(f) (2 pi f)^2`
        /// are found; `None`: the lowest (a shift slightly below zero).
        shift_hz: Option<f64>,
        /// `about = "static"`: equal load increments of the static solve.
        load_steps: usize,
    },
}

impl Analysis {
    /// The scenario-file name of the kind.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Static { .. } => "static",
            Self::Dynamic { .. } => "dynamic",
            Self::Modal { .. } => "modal",
        }
    }
}

/// Output settings.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputSpec {
    /// Directory for the results, relative to the working directory.
    pub dir: PathBuf,
    /// Output interval of a dynamic run [s] (`None`: every step).
    pub every: Option<f64>,
    /// Write VTK files.
    pub vtk: bool,
    /// Floating-point type of the VTK arrays (`vtk_precision`, default single).
    pub vtk_precision: Precision,
    /// Write PNG plots.
    pub plots: bool,
    /// Write `checkpoint.json` at the first output step at least this far
    /// [s of simulated time] past the last one (dynamic runs; `None`: no
    /// checkpoints). `lamina run --resume DIR` goes on from it.
    pub checkpoint_every: Option<f64>,
}

/// A named sensor at a plate's material point or a body point.
#[derive(Clone, Debug, PartialEq)]
pub struct Sensor {
    /// Name, unique within the scenario.
    pub name: String,
    /// Where: a plate's material point `(X, Y)` or a body point in body
    /// axes [m] (never the ground).
    pub at: Anchor,
}

/// The initial velocity field: `v = velocity + angular_velocity x (R - center)`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct InitialVelocity {
    /// Translation [m/s].
    pub velocity: crate::math::Vec3,
    /// Rotation rate [rad/s].
    pub angular_velocity: crate::math::Vec3,
    /// Centre of the rotation [m].
    pub center: crate::math::Vec3,
}

impl InitialVelocity {
    /// The full coordinate velocity of this field on `mesh` (positions move
    /// rigidly; slopes and twists turn with the rotation rate).
    pub fn coordinates(&self, mesh: &Mesh) -> Vec<f64> {
        let q = mesh.reference_coordinates();
        let mut v = vec![0.0; q.len()];
        let w = self.angular_velocity;
        for n in 0..mesh.n_nodes() {
            for slot in 0..4 {
                let b = 12 * n + 3 * slot;
                let r = [q[b], q[b + 1], q[b + 2]];
                let (arm, base) =
                    if slot == 0 { (crate::math::sub(&r, &self.center), self.velocity) } else { (r, [0.0; 3]) };
                let spin = crate::math::cross(&w, &arm);
                for c in 0..3 {
                    v[b + c] = base[c] + spin[c];
                }
            }
        }
        v
    }

    /// [`InitialVelocity::coordinates`] on every plate of `model`, side by
    /// side (the model's full vector).
    pub fn model_coordinates(&self, model: &Model) -> Vec<f64> {
        model.plates.iter().flat_map(|p| self.coordinates(&p.mesh)).collect()
    }
}

/// A rigid body of the scenario and its motion at `t = 0`.
#[derive(Clone, Debug, PartialEq)]
pub struct BodyStart {
    /// The body.
    pub body: RigidBody,
    /// Velocity of its centre of mass [m/s].
    pub velocity: crate::math::Vec3,
    /// Angular velocity, global [rad/s].
    pub angular_velocity: crate::math::Vec3,
}

/// One plate of a scenario, checked (MULTIBODY.md `[[plate]]`).
#[derive(Clone, Debug, PartialEq)]
pub struct PlateDef {
    /// Its name (`"plate"` unless the file names it).
    pub name: String,
    /// Material size `(Lx, Ly)` [m].
    pub size: (f64, f64),
    /// Elements `(nx, ny)`.
    pub elements: (usize, usize),
    /// Reference placement.
    pub placement: Placement,
    /// Material and thickness.
    pub material: Material,
    /// Elastic model.
    pub formulation: FormulationKind,
    /// Its supports.
    pub supports: Vec<Support>,
    /// Its loads (gravity included).
    pub loads: Vec<Load>,
}

impl PlateDef {
    /// Its mesh.
    pub fn mesh(&self) -> Mesh {
        Mesh::new(self.size.0, self.size.1, self.elements.0, self.elements.1, self.placement)
    }
}

/// The model's plates for `defs`, each with its formulation (continuum
/// with `quadrature` Gauss points per direction where that applies).
pub fn model_plates(defs: &[PlateDef], quadrature: usize) -> Vec<crate::model::Plate> {
    defs.iter()
        .map(|d| {
            let mesh = d.mesh();
            let axes = (d.placement.e1, d.placement.e2);
            let formulation = d.formulation.build(mesh.element(), &d.material, quadrature, axes);
            crate::model::Plate::new(&d.name, mesh, d.material, formulation, d.supports.clone(), &d.loads)
        })
        .collect()
}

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
    /// Kelvin–Voigt damping `beta` [s].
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

/// Largest element count accepted per direction (a mesh beyond this is
/// almost certainly a typo, and would not fit in memory anyway).
pub const MAX_ELEMENTS_PER_SIDE: i64 = 2000;

/// Largest number of elements accepted (the tangent's assembly maps take
/// about 9 kB per element).
pub const MAX_ELEMENTS: i64 = 40_000;

/// Byte offset to 1-based line.
fn line_of(src: &str, offset: usize) -> usize {
    src[..offset.min(src.len())].bytes().filter(|&b| b == b'\n').count() + 1
}

/// Checks values and builds errors pointing into one file.
struct Checker<'a> {
    file: &'a str,
    src: &'a str,
    /// The dotted-key settings applied (their keys name their messages).
    sets: &'a [(String, String)],
    /// Files the scenario refers to (drive tables), by path: given ones are
    /// used instead of the disk; every one read is recorded.
    attachments: RefCell<BTreeMap<String, String>>,
}

/// Span given to values that come from the command line, not the file.
const OVERRIDE: usize = usize::MAX;

/// Whether a value at span offset `start` was given on the command line
/// (a named override or a `--set`), not in the file.
fn overridden(start: usize) -> bool {
    start == OVERRIDE || set::index_of(start).is_some()
}

/// A value that comes from elsewhere than the file (an override, or the
/// stand-in plate of a file of bodies alone).
fn over<T>(x: T) -> Spanned<T> {
    Spanned::new(OVERRIDE..OVERRIDE, x)
}

/// `text` fit for a one-line message: control characters (a line break
/// inside a quoted value, a stray `\r` in a header) escaped, and at most
/// `max` characters.
fn printable(text: &str, max: usize) -> String {
    let mut out = String::new();
    for (i, c) in text.chars().enumerate() {
        if i == max {
            out.push_str("...");
            break;
        }
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

impl Checker<'_> {
    fn err(&self, span: Option<Range<usize>>, key: &str, message: impl Into<String>) -> ScenarioError {
        let (key, message) = (printable(key, 80), printable(&message.into(), 400));
        let from_settings = span.as_ref().is_some_and(|s| set::index_of(s.start).is_some());
        if span.as_ref().is_some_and(|s| s.start == OVERRIDE) || from_settings {
            return ScenarioError {
                file: "command line".to_string(),
                line: None,
                key: format!("{key} (as overridden)"),
                message,
            };
        }
        // A scenario given as a dictionary (the Python package) has no
        // file and no lines: its messages are `key: message`.
        let line = if self.file.is_empty() { None } else { span.map(|s| line_of(self.src, s.start)) };
        ScenarioError { file: self.file.to_string(), line, key, message }
    }

    fn finite<const N: usize>(&self, v: &Spanned<[f64; N]>, key: &str) -> Result<[f64; N], ScenarioError> {
        if v.get_ref().iter().all(|x| x.is_finite()) {
            Ok(*v.get_ref())
        } else {
            Err(self.err(Some(v.span()), key, "must be finite numbers"))
        }
    }

    fn positive(&self, v: &Spanned<f64>, key: &str, unit: &str) -> Result<f64, ScenarioError> {
        let x = *v.get_ref();
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(self.err(Some(v.span()), key, format!("must be a positive number [{unit}], got {x}")))
        }
    }

    fn non_negative(&self, v: &Option<Spanned<f64>>, key: &str, unit: &str) -> Result<f64, ScenarioError> {
        match v {
            None => Ok(0.0),
            Some(v) => {
                let x = *v.get_ref();
                if x.is_finite() && x >= 0.0 {
                    Ok(x)
                } else {
                    Err(self.err(Some(v.span()), key, format!("must be zero or positive [{unit}], got {x}")))
                }
            }
        }
    }

    fn count(&self, v: &Spanned<i64>, key: &str, max: i64) -> Result<usize, ScenarioError> {
        let x = *v.get_ref();
        if (1..=max).contains(&x) {
            Ok(x as usize)
        } else {
            Err(self.err(Some(v.span()), key, format!("must be a whole number from 1 to {max}, got {x}")))
        }
    }

    fn edge(&self, v: &Spanned<String>, key: &str) -> Result<Edge, ScenarioError> {
        Edge::parse(v.get_ref()).ok_or_else(|| {
            self.err(Some(v.span()), key, format!("unknown edge '{}'; expected one of x0, x1, y0, y1", v.get_ref()))
        })
    }

    /// A name that heads CSV columns (`NAME.x`): letters, digits, `_` or
    /// `-`, and not `taken` already by another `what`.
    fn column_name(
        &self,
        name: &Spanned<String>,
        key: &str,
        what: &str,
        taken: impl Fn(&str) -> bool,
    ) -> Result<String, ScenarioError> {
        let n = name.get_ref();
        let valid = !n.is_empty() && n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if !valid {
            return Err(self.err(
                Some(name.span()),
                &format!("{key}.name"),
                "must be letters, digits, '_' or '-' (it names CSV columns)",
            ));
        }
        if taken(n) {
            return Err(self.err(
                Some(name.span()),
                &format!("{key}.name"),
                format!("{what} name '{n}' is used twice"),
            ));
        }
        Ok(n.clone())
    }

    /// The CSV file `name` (relative to the scenario's folder) as a time
    /// table of the columns `names`; its text is kept with the scenario
    /// ([`Scenario::attachments`]), so that it is read once and travels
    /// with a checkpoint.
    fn time_table(&self, name: &str, names: &[&str]) -> Result<TimeTable, String> {
        let base = Path::new(self.file).parent().unwrap_or(Path::new("."));
        let path = base.join(name);
        let key = path.display().to_string();
        let known = self.attachments.borrow().get(&key).cloned();
        let text = match known {
            Some(text) => text,
            None => std::fs::read_to_string(&path).map_err(|e| format!("cannot read {key}: {e}"))?,
        };
        self.attachments.borrow_mut().insert(key.clone(), text.clone());
        TimeTable::parse(&text, &key, names)
    }

    /// Reject keys that do not belong to a kind.
    fn forbid(&self, present: &[(&str, Option<Range<usize>>)], prefix: &str, kind: &str) -> Result<(), ScenarioError> {
        for (name, span) in present {
            if let Some(span) = span {
                return Err(self.err(
                    Some(span.clone()),
                    &format!("{prefix}.{name}"),
                    format!("does not apply to kind '{kind}'"),
                ));
            }
        }
        Ok(())
    }

    fn require<'b, T>(
        &self,
        v: &'b Option<T>,
        table: Option<Range<usize>>,
        key: &str,
        kind: &str,
    ) -> Result<&'b T, ScenarioError> {
        v.as_ref().ok_or_else(|| self.err(table, key, format!("is required for kind '{kind}'")))
    }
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
        let syntax = |e: toml::de::Error| {
            let message = e.message().trim().replace('\n', " ");
            let at = e.span().map(|s| s.start);
            let key = match at.and_then(set::index_of) {
                Some(i) => ck.sets[i].0.clone(),
                None => schema::key_path(src, at, &message),
            };
            ck.err(e.span(), &key, message)
        };
        let mut doc = toml::de::DeTable::parse(src).map_err(syntax)?;
        set::apply(doc.get_mut(), &overrides.sets)?;
        let mut spec: FileSpec = serde::Deserialize::deserialize(toml::de::Deserializer::from(doc)).map_err(syntax)?;
        // A file of bodies alone (MULTIBODY.md): no plate takes part. The
        // model still holds one, 1 x 1 and clamped on two edges, which has
        // no free coordinate and writes no plate output.
        let plate = spec.plate.is_some();
        if !plate {
            if spec.body.is_empty() {
                return Err(ck.err(Some(0..0), "plate", "missing field `plate`"));
            }
            let table = spec
                .support
                .first()
                .map(|s| ("support[0]".to_string(), s.kind.span()))
                .or_else(|| {
                    let i = spec.sensor.iter().position(|s| s.body.is_none())?;
                    Some((format!("sensor[{i}]"), spec.sensor[i].name.span()))
                })
                .or_else(|| {
                    spec.load
                        .iter()
                        .position(|l| !matches!(l.kind.get_ref().as_str(), "gravity" | "body-force"))
                        .map(|i| (format!("load[{i}]"), spec.load[i].kind.span()))
                });
            if let Some((key, span)) = table {
                return Err(ck.err(
                    Some(span),
                    &key,
                    "this file has no [plate]: only gravity and body-force loads, and sensors on bodies, apply",
                ));
            }
            if let Some(m) = &spec.material {
                return Err(ck.err(
                    Some(m.density.span()),
                    "material",
                    "this file has no [plate]: [material] has nothing to apply to",
                ));
            }
            spec.plate = Some(schema::Plates::One(Box::new(schema::PlateSpec {
                name: None,
                material: None,
                formulation: None,
                size: over([1.0, 1.0]),
                thickness: over(0.01),
                elements: over([1, 1]),
                origin: None,
                x_axis: None,
                y_axis: None,
            })));
            spec.material = Some(schema::MaterialSpec {
                youngs_modulus: over(1.0e9),
                poisson_ratio: over(0.3),
                density: over(1000.0),
                damping_mass: None,
                damping_stiffness: None,
            });
            for edge in ["x0", "x1"] {
                spec.support.push(SupportSpec {
                    plate: None,
                    kind: over("clamped".to_string()),
                    edge: Some(over(edge.to_string())),
                    point: None,
                    slots: None,
                    components: None,
                    offsets: None,
                });
            }
        }
        overrides.apply(&mut spec);
        let tables = spec.plate.as_ref().expect("set above").tables();
        // The defaults of every plate: [material] (with the damping, which
        // is the same for all plates) and [model].
        let shared = spec.material.as_ref().map(|m| material(&ck, m, "material")).transpose()?;
        let (damping_mass, damping_stiffness) = match &spec.material {
            None => (0.0, 0.0),
            Some(m) => (
                ck.non_negative(&m.damping_mass, "material.damping_mass", "1/s")?,
                ck.non_negative(&m.damping_stiffness, "material.damping_stiffness", "s")?,
            ),
        };
        if tables.len() > 1 && damping_mass > 0.0 {
            let span = spec.material.as_ref().and_then(|m| m.damping_mass.as_ref()).map(|d| d.span());
            return Err(ck.err(
                span,
                "material.damping_mass",
                "mass-proportional damping takes one plate (it spares the rigid motion of a single plate); \
                 with several plates use damping_stiffness",
            ));
        }
        let model_formulation = spec.model.as_ref().and_then(|m| m.formulation.as_ref());
        let quadrature = match spec.model.as_ref().and_then(|m| m.quadrature.as_ref()) {
            None => Continuum::DEFAULT_ORDER,
            Some(q) => {
                let n = *q.get_ref();
                if !(4..=10).contains(&n) {
                    return Err(ck.err(
                        Some(q.span()),
                        "model.quadrature",
                        format!(
                            "must be a whole number from 4 to 10 (fewer points under-integrate the stiffness), got {n}"
                        ),
                    ));
                }
                n as usize
            }
        };
        let mut plates: Vec<PlateDef> = Vec::new();
        for (key, p) in &tables {
            plates.push(plate_def(&ck, key, p, shared, model_formulation, tables.len(), &plates)?);
        }
        let owned: Vec<String> = plates.iter().map(|p| p.name.clone()).collect();
        let names: Vec<&str> = owned.iter().map(String::as_str).collect();
        let meshes: Vec<Mesh> = plates.iter().map(PlateDef::mesh).collect();
        // [initial]'s centre defaults to the placement origin of a plate
        // alone, else to the centre of mass of all parts at t = 0.
        let mut parts: Vec<(f64, crate::math::Vec3)> = Vec::new();
        if plate {
            parts.extend(plates.iter().map(|p| {
                let m = p.material.areal_density() * p.size.0 * p.size.1;
                (m, p.placement.position(0.5 * p.size.0, 0.5 * p.size.1))
            }));
        }
        parts.extend(spec.body.iter().map(|b| (*b.mass.get_ref(), *b.position.get_ref())));
        let origin = if parts.len() > 1 && parts.iter().all(|(m, x)| *m > 0.0 && x.iter().all(|c| c.is_finite())) {
            let total: f64 = parts.iter().map(|p| p.0).sum();
            std::array::from_fn(|c| parts.iter().map(|(m, x)| m * x[c]).sum::<f64>() / total)
        } else {
            plates[0].placement.origin
        };
        // Supports and plate loads go to the plate they name.
        let mut owners = Vec::new();
        for (i, sp) in spec.support.iter().enumerate() {
            let p = which_plate(&ck, &sp.plate, &format!("support[{i}]"), &names, sp.kind.span())?;
            plates[p].supports.push(support(&ck, &meshes[p], i, sp)?);
            owners.push(p);
        }
        let mut gravity = [0.0; 3];
        for (i, l) in spec.load.iter().enumerate().filter(|(_, l)| l.kind.get_ref() != "body-force") {
            let key = format!("load[{i}]");
            if l.kind.get_ref() == "gravity" {
                let load = load(&ck, &meshes[0], i, l)?;
                if let Load::Gravity(g) = load {
                    gravity = crate::math::add(&gravity, &g);
                }
                for p in &mut plates {
                    p.loads.push(load.clone());
                }
                continue;
            }
            let p = which_plate(&ck, &l.plate, &key, &names, l.kind.span())?;
            let load = load(&ck, &meshes[p], i, l)?;
            plates[p].loads.push(load);
        }
        let analysis = analysis(&ck, &spec.analysis)?;
        if matches!(analysis, Analysis::Static { .. })
            && spec.support.is_empty()
            && spec.joint.is_empty()
            && spec.spring.is_empty()
        {
            return Err(ck.err(
                Some(spec.analysis.kind.span()),
                "analysis.kind",
                "a static analysis needs at least one [[support]], [[joint]] or [[spring]]: an unsupported plate has no equilibrium",
            ));
        }
        let initial = match &spec.initial {
            None => InitialVelocity { center: origin, ..Default::default() },
            Some(i) => {
                if !matches!(analysis, Analysis::Dynamic { .. }) {
                    let span =
                        i.velocity.as_ref().or(i.angular_velocity.as_ref()).or(i.center.as_ref()).map(|v| v.span());
                    return Err(ck.err(span, "initial", "an initial velocity applies to dynamic analyses only"));
                }
                let get = |v: &Option<Spanned<[f64; 3]>>, key: &str, default: [f64; 3]| {
                    v.as_ref().map(|v| ck.finite(v, key)).transpose().map(|x| x.unwrap_or(default))
                };
                InitialVelocity {
                    velocity: get(&i.velocity, "initial.velocity", [0.0; 3])?,
                    angular_velocity: get(&i.angular_velocity, "initial.angular_velocity", [0.0; 3])?,
                    center: get(&i.center, "initial.center", origin)?,
                }
            }
        };
        // The initial velocity must leave the supported coordinates at rest
        // (a file of bodies alone has no supports of its own).
        for (p, mesh) in plates.iter().zip(&meshes).filter(|_| plate) {
            let v0 = initial.coordinates(mesh);
            let vmax = v0.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let dofs = crate::model::DofMap::new(mesh, &p.supports);
            let moved = (0..v0.len()).find(|&i| dofs.full_to_free[i].is_none() && v0[i].abs() > 1e-9 * vmax);
            if let (Some(i), true) = (moved, vmax > 0.0) {
                let (x, y) = mesh.node_material(i / 12);
                let span = spec
                    .initial
                    .as_ref()
                    .and_then(|s| s.velocity.as_ref().or(s.angular_velocity.as_ref()))
                    .map(|v| v.span());
                return Err(ck.err(
                    span,
                    "initial",
                    format!("the initial velocity field moves a supported coordinate (node at ({x}, {y})); it must leave the supports at rest"),
                ));
            }
        }
        // rho_inf in a file that names verlet itself is a mistake; a file
        // whose integrator was switched on the command line keeps its value.
        let from_file = spec.analysis.integrator.as_ref().is_none_or(|i| !overridden(i.span().start));
        if let (Analysis::Dynamic { integrator, .. }, Some(r), true) = (&analysis, &spec.analysis.rho_inf, from_file) {
            if *integrator == Integrator::Verlet {
                return Err(ck.err(
                    Some(r.span()),
                    "analysis.rho_inf",
                    "applies to the generalized-alpha integrator, not to verlet",
                ));
            }
        }
        if let Analysis::Modal { modes, about, method, .. } = &analysis {
            // Bodies add 12 coordinates each (joints then take some away: the
            // solver says so if too few are left).
            let n_free = if plate {
                plates.iter().zip(&meshes).map(|(p, m)| crate::model::DofMap::new(m, &p.supports).n_free()).sum()
            } else {
                0
            } + crate::model::body::BODY_COORDS * spec.body.len();
            if *modes > n_free {
                let span = spec.analysis.modes.as_ref().map(|m| m.span()).or(Some(spec.analysis.kind.span()));
                return Err(ck.err(
                    span,
                    "analysis.modes",
                    format!(
                        "{modes} modes asked for{}, but the model has only {n_free} free coordinates",
                        if spec.analysis.modes.is_none() { " (the default)" } else { "" }
                    ),
                ));
            }
            if *method == Method::Dense && n_free > DENSE_MAX {
                return Err(ck.err(
                    spec.analysis.method.as_ref().map(|m| m.span()),
                    "analysis.method",
                    format!(
                        "the dense method handles at most {DENSE_MAX} free coordinates, this model has {n_free}; \
                         use \"shift-invert\" or \"auto\""
                    ),
                ));
            }
            if *about == About::Static && spec.support.is_empty() && spec.joint.is_empty() && spec.spring.is_empty() {
                return Err(ck.err(
                    spec.analysis.about.as_ref().map(|m| m.span()),
                    "analysis.about",
                    "about = \"static\" needs at least one [[support]], [[joint]] or [[spring]]: an unsupported plate has no equilibrium",
                ));
            }
        }
        if let (Analysis::Dynamic { dt: Some(dt), .. }, Some(o)) = (&analysis, &spec.output) {
            if let Some(every) = &o.every {
                if *every.get_ref() < *dt * (1.0 - 1e-9) {
                    return Err(ck.err(
                        Some(every.span()),
                        "output.every",
                        format!("the output interval {} s is shorter than the time step {dt} s", every.get_ref()),
                    ));
                }
            }
        }
        // analysis.tolerance sets the error of the implicit automatic step
        // and nothing else: anywhere else it would be silently ignored.
        if let (Analysis::Dynamic { integrator, dt, .. }, Some(r)) = (&analysis, &spec.analysis.tolerance) {
            if *integrator == Integrator::Verlet {
                return Err(ck.err(
                    Some(r.span()),
                    "analysis.tolerance",
                    "applies to the generalized-alpha integrator with dt = \"auto\", not to verlet \
                     (whose automatic step follows the stability limit)",
                ));
            }
            if dt.is_some() {
                return Err(ck.err(
                    Some(r.span()),
                    "analysis.tolerance",
                    "sets the error of dt = \"auto\"; with a fixed dt it would have no effect",
                ));
            }
        }
        consistency(&ck, &spec, &tables, &plates, &owners, &analysis)?;
        let Parts { bodies, joints, springs, loads: body_loads } =
            multibody(&ck, &spec, &plates, quadrature, &analysis, &initial, plate)?;
        let mut sensors: Vec<Sensor> = Vec::new();
        for (i, s) in spec.sensor.iter().enumerate() {
            let key = format!("sensor[{i}]");
            let name = ck.column_name(&s.name, &key, "sensor", |n| sensors.iter().any(|o| o.name == n))?;
            let end = PointSpec { plate: s.plate.clone(), body: s.body.clone(), point: Some(s.point.clone()) };
            let end = Spanned::new(s.name.span(), end);
            // (A file without a plate has no plate sensor: checked above.)
            let at = match (&s.body, &s.plate) {
                (None, None) => {
                    if plates.len() > 1 {
                        return Err(ck.err(
                            Some(s.name.span()),
                            &key,
                            format!("this file has {} plates: name the sensor's with plate = NAME", plates.len()),
                        ));
                    }
                    let name = Spanned::new(s.name.span(), plates[0].name.clone());
                    let end = PointSpec { plate: Some(name), ..end.into_inner() };
                    point_end(&ck, &Spanned::new(s.name.span(), end), &key, &bodies, &plates, plate)?
                }
                _ => point_end(&ck, &end, &key, &bodies, &plates, plate)?,
            };
            sensors.push(Sensor { name, at });
        }
        let output = match &spec.output {
            None => OutputSpec {
                dir: PathBuf::from("out"),
                every: None,
                vtk: false,
                vtk_precision: Precision::default(),
                plots: false,
                checkpoint_every: None,
            },
            Some(o) => OutputSpec {
                dir: o.dir.as_ref().map(|d| PathBuf::from(d.get_ref())).unwrap_or_else(|| PathBuf::from("out")),
                every: o.every.as_ref().map(|e| ck.positive(e, "output.every", "s")).transpose()?,
                vtk: o.vtk.unwrap_or(false),
                vtk_precision: match &o.vtk_precision {
                    None => Precision::default(),
                    Some(p) => Precision::parse(p.get_ref()).ok_or_else(|| {
                        ck.err(
                            Some(p.span()),
                            "output.vtk_precision",
                            format!(
                                "unknown precision '{}'; expected one of {}",
                                p.get_ref(),
                                Precision::NAMES.join(", ")
                            ),
                        )
                    })?,
                },
                plots: o.plots.unwrap_or(false),
                checkpoint_every: match &o.checkpoint_every {
                    Some(c) if !matches!(analysis, Analysis::Dynamic { .. }) => {
                        return Err(ck.err(
                            Some(c.span()),
                            "output.checkpoint_every",
                            "checkpoints are written by dynamic analyses only",
                        ))
                    }
                    c => c.as_ref().map(|c| ck.positive(c, "output.checkpoint_every", "s")).transpose()?,
                },
            },
        };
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

/// A joint's `drive = { law = ..., ... }` (MULTIBODY.md): the law and its
/// parameters, each checked; a table file is read relative to the scenario
/// file's directory.
fn drive_law(ck: &Checker, d: &Spanned<toml::Value>, key: &str) -> Result<DriveLaw, ScenarioError> {
    let span = Some(d.span());
    let err = |m: String| ck.err(span.clone(), key, m);
    let table = d.get_ref().as_table().ok_or_else(|| err("must be a table { law = ..., ... }".into()))?;
    let law = table
        .get("law")
        .and_then(|v| v.as_str())
        .ok_or_else(|| err("needs law = \"constant-rate\" | \"spin-up\" | \"harmonic\" | \"table\"".into()))?;
    let allowed: &[&str] = match law {
        "constant-rate" => &["law", "rate"],
        "spin-up" => &["law", "rate", "ramp"],
        "harmonic" => &["law", "amplitude", "frequency"],
        "table" => &["law", "file"],
        other => {
            return Err(err(format!("unknown drive law '{other}'; expected constant-rate, spin-up, harmonic or table")))
        }
    };
    if let Some(k) = table.keys().find(|k| !allowed.contains(&k.as_str())) {
        return Err(err(format!("'{k}' does not apply to the {law} law (it takes {})", allowed[1..].join(", "))));
    }
    let number = |name: &str| -> Result<f64, ScenarioError> {
        let v = table.get(name).ok_or_else(|| err(format!("the {law} law needs {name}")))?;
        let x = v
            .as_float()
            .or_else(|| v.as_integer().map(|i| i as f64))
            .ok_or_else(|| err(format!("{name} must be a number")))?;
        if x.is_finite() {
            Ok(x)
        } else {
            Err(err(format!("{name} must be finite")))
        }
    };
    Ok(match law {
        "constant-rate" => DriveLaw::ConstantRate { rate: number("rate")? },
        "spin-up" => {
            let ramp = number("ramp")?;
            if ramp <= 0.0 {
                return Err(err(format!("ramp must be a positive time [s], got {ramp}")));
            }
            DriveLaw::SpinUp { rate: number("rate")?, ramp }
        }
        "harmonic" => DriveLaw::Harmonic { amplitude: number("amplitude")?, frequency: number("frequency")? },
        _ => {
            let name = table
                .get("file")
                .and_then(|v| v.as_str())
                .ok_or_else(|| err("the table law needs file = \"...csv\"".into()))?;
            DriveLaw::Table(ck.time_table(name, &["t", "angle"]).map_err(err)?)
        }
    })
    .and_then(|l| {
        let (a0, _, _) = l.at(0.0);
        if a0.abs() > 1e-12 {
            Err(err(format!(
                "the drive's angle at t = 0 is {a0}, but the joint's angle is 0 there (the angle counts from t = 0)"
            )))
        } else {
            Ok(l)
        }
    })
}

/// The bodies, joints and springs of a file, checked.
#[derive(Default)]
struct Parts {
    bodies: Vec<BodyStart>,
    joints: Vec<JointSpec>,
    springs: Vec<SpringSpec>,
    loads: Vec<BodyLoad>,
}

/// `[[body]]`, `[[joint]]` and `[[spring]]` (MULTIBODY.md): checked, each joint built once
/// on the plate's supports so that a joint whose sides do not meet, or that
/// names what is not there, is an error with its line.
fn multibody(
    ck: &Checker,
    spec: &FileSpec,
    plates: &[PlateDef],
    quadrature: usize,
    analysis: &Analysis,
    initial: &InitialVelocity,
    plate: bool,
) -> Result<Parts, ScenarioError> {
    let body_loads: Vec<(usize, &LoadSpec)> =
        spec.load.iter().enumerate().filter(|(_, l)| l.kind.get_ref() == "body-force").collect();
    if spec.body.is_empty() && spec.joint.is_empty() && spec.spring.is_empty() && body_loads.is_empty() {
        return Ok(Parts::default());
    }
    match analysis {
        Analysis::Dynamic { .. } if spec.body.is_empty() && spec.joint.is_empty() => {}
        Analysis::Dynamic { dt: None, .. } if !plate => {
            let span = spec.analysis.integrator.as_ref().map(|i| i.span()).or(Some(spec.analysis.kind.span()));
            return Err(ck.err(
                spec.analysis.dt.as_ref().map(|d| d.span()).or(span),
                "analysis.dt",
                "a file with no plate has no error scale or stability limit for dt = \"auto\": give a step [s]",
            ));
        }
        _ => {}
    }
    let mut bodies: Vec<BodyStart> = Vec::new();
    for (i, b) in spec.body.iter().enumerate() {
        let key = format!("body[{i}]");
        let name = ck.column_name(&b.name, &key, "body", |n| bodies.iter().any(|o| o.body.name == n))?;
        let values = b.inertia.get_ref();
        let inertia = inertia_tensor(values).ok_or_else(|| {
            ck.err(
                Some(b.inertia.span()),
                &format!("{key}.inertia"),
                format!("needs 3 principal values or [Ixx, Iyy, Izz, Ixy, Iyz, Ixz], got {} values", values.len()),
            )
        })?;
        let position = ck.finite(&b.position, &format!("{key}.position"))?;
        let rv = b.rotation.as_ref().map(|r| ck.finite(r, &format!("{key}.rotation"))).transpose()?.unwrap_or([0.0; 3]);
        let angle = crate::math::norm(&rv);
        let rotation = match crate::math::normalized(&rv) {
            Some(axis) if angle > 0.0 => crate::math::rotation(&axis, angle),
            _ => crate::math::rotation(&[0.0, 0.0, 1.0], 0.0),
        };
        let box_size = b.box_size.as_ref().map(|v| ck.finite(v, &format!("{key}.box"))).transpose()?;
        if let (Some(v), Some(bs)) = (box_size, &b.box_size) {
            if v.iter().any(|x| *x <= 0.0) {
                return Err(ck.err(Some(bs.span()), &format!("{key}.box"), "must be three positive lengths [m]"));
            }
        }
        let body =
            RigidBody::new(&name, *b.mass.get_ref(), inertia, position, &rotation, box_size).map_err(|e| match e {
                BodyError::Mass => ck.err(
                    Some(b.mass.span()),
                    &format!("{key}.mass"),
                    format!("must be a positive number [kg], got {}", b.mass.get_ref()),
                ),
                BodyError::Inertia(m) => ck.err(Some(b.inertia.span()), &format!("{key}.inertia"), m),
            })?;
        let own = b.velocity.is_some() || b.angular_velocity.is_some();
        let (velocity, angular_velocity) = if own {
            (
                b.velocity.as_ref().map(|v| ck.finite(v, &format!("{key}.velocity"))).transpose()?.unwrap_or([0.0; 3]),
                b.angular_velocity
                    .as_ref()
                    .map(|v| ck.finite(v, &format!("{key}.angular_velocity")))
                    .transpose()?
                    .unwrap_or([0.0; 3]),
            )
        } else {
            let w = initial.angular_velocity;
            let spin = crate::math::cross(&w, &crate::math::sub(&position, &initial.center));
            (crate::math::add(&initial.velocity, &spin), w)
        };
        bodies.push(BodyStart { body, velocity, angular_velocity });
    }
    let model = Model::from_plates(model_plates(plates, quadrature));
    let layout = model.layout();
    let names: Vec<&str> = plates.iter().map(|p| p.name.as_str()).collect();
    let rigid: Vec<RigidBody> = bodies.iter().map(|b| b.body.clone()).collect();
    let mut joints: Vec<JointSpec> = Vec::new();
    for (i, j) in spec.joint.iter().enumerate() {
        let key = format!("joint[{i}]");
        let name = ck.column_name(&j.name, &key, "joint", |n| joints.iter().any(|o| o.name == n))?;
        let kind = JointKind::parse(j.kind.get_ref()).ok_or_else(|| {
            ck.err(
                Some(j.kind.span()),
                &format!("{key}.kind"),
                format!(
                    "unknown joint kind '{}'; expected spherical, revolute, fixed, hinge or clamp",
                    j.kind.get_ref()
                ),
            )
        })?;
        let drive = match &j.drive {
            None => None,
            Some(d) => {
                if kind != JointKind::Revolute {
                    return Err(ck.err(
                        Some(d.span()),
                        &format!("{key}.drive"),
                        format!("a drive prescribes the angle of a revolute joint, not of a {} joint", kind.name()),
                    ));
                }
                Some(drive_law(ck, d, &format!("{key}.drive"))?)
            }
        };
        let spring = if j.stiffness.is_some() || j.damping.is_some() || j.angle0.is_some() {
            if !kind.has_angle() {
                let span = j.stiffness.as_ref().or(j.damping.as_ref()).or(j.angle0.as_ref()).map(|v| v.span());
                return Err(ck.err(
                    span,
                    &key,
                    format!(
                        "a torsion spring or damper applies to revolute and hinge joints, not to a {} joint",
                        kind.name()
                    ),
                ));
            }
            let angle0 = match &j.angle0 {
                None => None,
                Some(a) if a.get_ref().is_finite() && a.get_ref().abs() < std::f64::consts::PI => Some(*a.get_ref()),
                Some(a) => {
                    return Err(ck.err(
                        Some(a.span()),
                        &format!("{key}.angle0"),
                        format!("must lie in (-pi, pi) [rad], got {}", a.get_ref()),
                    ))
                }
            };
            Some(TorsionSpring {
                stiffness: ck.non_negative(&j.stiffness, &format!("{key}.stiffness"), "N m/rad")?,
                damping: ck.non_negative(&j.damping, &format!("{key}.damping"), "N m s/rad")?,
                angle0,
            })
        } else {
            None
        };
        let side = |s: &Spanned<SideSpec>, which: &str| -> Result<Side, ScenarioError> {
            let k = format!("{key}.{which}");
            let v = s.get_ref();
            if !plate && (v.plate.is_some() || v.edge.is_some() || v.point.is_some()) {
                return Err(ck.err(
                    Some(s.span()),
                    &k,
                    "this file has no [plate]: a joint's sides are bodies or the ground",
                ));
            }
            let on_plate = || which_plate(ck, &v.plate, &k, &names, s.span());
            match (&v.body, &v.edge, &v.point) {
                (Some(b), None, None) if v.plate.is_none() => {
                    bodies.iter().position(|o| o.body.name == *b.get_ref()).map(Side::Body).ok_or_else(|| {
                        ck.err(Some(b.span()), &format!("{k}.body"), format!("unknown body '{}'", b.get_ref()))
                    })
                }
                (None, Some(e), None) => {
                    let plate = on_plate()?;
                    Ok(Side::PlateEdge(plate, ck.edge(e, &format!("{k}.edge"))?))
                }
                (None, None, Some(p)) => {
                    let plate = on_plate()?;
                    let [x, y] = ck.finite(p, &format!("{k}.point"))?;
                    let (lx, ly) = plates[plate].size;
                    if !model.plates[plate].mesh.contains(x, y) {
                        return Err(ck.err(Some(p.span()), &format!("{k}.point"), off_plate(x, y, lx, ly)));
                    }
                    Ok(Side::PlatePoint(plate, x, y))
                }
                _ => Err(ck.err(
                    Some(s.span()),
                    &k,
                    "must be { body = NAME }, { plate = NAME, edge = EDGE } or { plate = NAME, point = [X, Y] }",
                )),
            }
        };
        let a = side(&j.a, "a")?;
        let b = j.b.as_ref().map(|b| side(b, "b")).transpose()?.unwrap_or(Side::Ground);
        let at = j.at.as_ref().map(|v| ck.finite(v, &format!("{key}.at"))).transpose()?;
        let axis = j.axis.as_ref().map(|v| ck.finite(v, &format!("{key}.axis"))).transpose()?;
        let js = JointSpec { name, kind, a, b, at, axis, spring, drive };
        Joint::new(js.clone(), &layout, &rigid).map_err(|m| ck.err(Some(j.name.span()), &key, m))?;
        joints.push(js);
    }
    let z0 = crate::model::joint::reference(&layout, &rigid);
    let mut springs: Vec<SpringSpec> = Vec::new();
    for (i, t) in spec.spring.iter().enumerate() {
        let key = format!("spring[{i}]");
        let name = ck.column_name(&t.name, &key, "joint or spring", |n| {
            joints.iter().any(|o| o.name == n) || springs.iter().any(|o| o.name == n)
        })?;
        let a = point_end(ck, &t.a, &format!("{key}.a"), &bodies, plates, plate)?;
        let b = match (&t.b, &t.at) {
            (Some(b), None) => point_end(ck, b, &format!("{key}.b"), &bodies, plates, plate)?,
            (None, Some(at)) => Anchor::Ground(ck.finite(at, &format!("{key}.at"))?),
            (Some(b), Some(_)) => {
                return Err(ck.err(Some(b.span()), &key, "give end b or the ground point `at`, not both"))
            }
            (None, None) => {
                return Err(ck.err(
                    Some(t.name.span()),
                    &key,
                    "end b is left out, so it is the ground: give its point as at = [x, y, z] [m]",
                ))
            }
        };
        let length = match &t.length {
            None => None,
            Some(l) => Some(ck.non_negative(&Some(l.clone()), &format!("{key}.length"), "m")?),
        };
        let stiffness = ck.non_negative(&Some(t.stiffness.clone()), &format!("{key}.stiffness"), "N/m")?;
        let damping = ck.non_negative(&t.damping, &format!("{key}.damping"), "N s/m")?;
        let ss = SpringSpec { name, a, b, stiffness, damping, length };
        LinearSpring::new(ss.clone(), &layout, &z0).map_err(|m| ck.err(Some(t.name.span()), &key, m))?;
        springs.push(ss);
    }
    let mut loads = Vec::new();
    for (i, l) in body_loads {
        loads.push(body_load(ck, i, l, &bodies)?);
    }
    Ok(Parts { bodies, joints, springs, loads })
}

/// A `[[load]] kind = "body-force"` (MULTIBODY.md).
fn body_load(ck: &Checker, i: usize, l: &LoadSpec, bodies: &[BodyStart]) -> Result<BodyLoad, ScenarioError> {
    let key = format!("load[{i}]");
    let other: Vec<_> =
        load_keys(l).into_iter().filter(|(n, _)| !["body", "force", "torque", "table"].contains(n)).collect();
    ck.forbid(&other, &key, "body-force")?;
    let b = ck.require(&l.body, Some(l.kind.span()), &format!("{key}.body"), "body-force")?;
    let body = bodies
        .iter()
        .position(|o| o.body.name == *b.get_ref())
        .ok_or_else(|| ck.err(Some(b.span()), &format!("{key}.body"), format!("unknown body '{}'", b.get_ref())))?;
    if l.force.is_none() && l.torque.is_none() {
        return Err(ck.err(
            Some(l.kind.span()),
            &key,
            "a body-force load needs force = [...] [N], torque = [...] [N m] or both",
        ));
    }
    let force = l.force.as_ref().map(|v| ck.finite(v, &format!("{key}.force"))).transpose()?.unwrap_or([0.0; 3]);
    let torque = l.torque.as_ref().map(|v| ck.finite(v, &format!("{key}.torque"))).transpose()?.unwrap_or([0.0; 3]);
    let table = match &l.table {
        None => None,
        Some(t) => Some(
            ck.time_table(t.get_ref(), &["t", "fx", "fy", "fz", "mx", "my", "mz"])
                .map_err(|m| ck.err(Some(t.span()), &format!("{key}.table"), m))?,
        ),
    };
    Ok(BodyLoad { body, force, torque, table })
}

/// A spring's end or a sensor's point: `{ body, point }` (body axes,
/// default the centre of mass) or `{ plate, point = [X, Y] }` (MULTIBODY.md).
fn point_end(
    ck: &Checker,
    s: &Spanned<PointSpec>,
    k: &str,
    bodies: &[BodyStart],
    plates: &[PlateDef],
    plate: bool,
) -> Result<Anchor, ScenarioError> {
    let v = s.get_ref();
    let point = |n: usize| -> Result<Option<Vec<f64>>, ScenarioError> {
        let Some(p) = &v.point else { return Ok(None) };
        let x = p.get_ref();
        if x.len() != n || x.iter().any(|c| !c.is_finite()) {
            let what = if n == 2 { "[X, Y] on the plate" } else { "[x, y, z] in body axes" };
            return Err(ck.err(
                Some(p.span()),
                &format!("{k}.point"),
                format!("must be {n} finite numbers, {what} [m]"),
            ));
        }
        Ok(Some(x.clone()))
    };
    match (&v.body, &v.plate) {
        (Some(b), None) => {
            let index = bodies.iter().position(|o| o.body.name == *b.get_ref()).ok_or_else(|| {
                ck.err(Some(b.span()), &format!("{k}.body"), format!("unknown body '{}'", b.get_ref()))
            })?;
            let x = point(3)?.map_or([0.0; 3], |p| [p[0], p[1], p[2]]);
            Ok(Anchor::Body(index, x))
        }
        (None, Some(p)) => {
            if !plate {
                return Err(ck.err(Some(p.span()), &format!("{k}.plate"), "this file has no [plate]"));
            }
            let names: Vec<&str> = plates.iter().map(|p| p.name.as_str()).collect();
            let index = which_plate(ck, &v.plate, k, &names, s.span())?;
            let Some([x, y]) = point(2)?.map(|p| [p[0], p[1]]) else {
                return Err(ck.err(Some(s.span()), k, "a plate end needs point = [X, Y] [m]"));
            };
            let (lx, ly) = plates[index].size;
            if !plates[index].mesh().contains(x, y) {
                let span = v.point.as_ref().map(|p| p.span());
                return Err(ck.err(span, &format!("{k}.point"), off_plate(x, y, lx, ly)));
            }
            Ok(Anchor::PlatePoint(index, x, y))
        }
        _ => Err(ck.err(
            Some(s.span()),
            k,
            "must be { body = NAME, point = [x, y, z] } or { plate = NAME, point = [X, Y] }",
        )),
    }
}

/// Checks across tables: values each fine on their own that do not go
/// together, or that leave the model without sense.
fn consistency(
    ck: &Checker,
    spec: &FileSpec,
    tables: &[(String, &schema::PlateSpec)],
    plates: &[PlateDef],
    owners: &[usize],
    analysis: &Analysis,
) -> Result<(), ScenarioError> {
    // A thin plate: thicker than it is wide is a unit slip (mm for m).
    for ((key, table), p) in tables.iter().zip(plates) {
        let (h, (lx, ly)) = (p.material.thickness, p.size);
        if h >= lx.min(ly) {
            return Err(ck.err(
                Some(table.thickness.span()),
                &format!("{key}.thickness"),
                format!("{h} m is not thin: it must be smaller than both sides of the plate ({lx} x {ly} m)"),
            ));
        }
    }
    // `quadrature` where the file itself names local-cauchy, which has no
    // Gauss points (a formulation switched on the command line keeps it).
    if let Some(m) = &spec.model {
        let named = m.formulation.as_ref().is_some_and(|f| !overridden(f.span().start));
        let gauss = plates.iter().any(|p| p.formulation != FormulationKind::LocalCauchy);
        if let (Some(q), false, true) = (&m.quadrature, gauss, named) {
            return Err(ck.err(
                Some(q.span()),
                "model.quadrature",
                "applies to the continuum and local-von-karman formulations, not to local-cauchy",
            ));
        }
    }
    // Output settings that only a dynamic run uses.
    if let Some(o) = &spec.output {
        if let (Some(every), false) = (&o.every, matches!(analysis, Analysis::Dynamic { .. })) {
            return Err(ck.err(
                Some(every.span()),
                "output.every",
                format!("the output interval applies to dynamic analyses only, not to a {} one", analysis.name()),
            ));
        }
        if let Some(d) = &o.dir {
            if d.get_ref().trim().is_empty() {
                return Err(ck.err(Some(d.span()), "output.dir", "must name a directory, got an empty string"));
            }
        }
    }
    let last = spec.support.len().saturating_sub(1);
    let last_span = spec.support.last().map(|s| s.kind.span());
    // Supports that fix everything: nothing left to solve for.
    let n_free: usize = plates.iter().map(|p| crate::model::DofMap::new(&p.mesh(), &p.supports).n_free()).sum();
    if !spec.support.is_empty() && n_free == 0 && spec.body.is_empty() {
        return Err(ck.err(
            last_span,
            &format!("support[{last}]"),
            "the supports fix every coordinate of the plate: nothing is left to move",
        ));
    }
    // One coordinate prescribed two different values by two supports.
    let prescribes =
        |s: &Support| matches!(s, Support::Coordinates { offsets, .. } if offsets.iter().any(|o| *o != 0.0));
    for (p, plate) in plates.iter().enumerate().filter(|(_, p)| p.supports.iter().any(prescribes)) {
        let mesh = plate.mesh();
        // The file's index of each of this plate's supports.
        let index: Vec<usize> = (0..owners.len()).filter(|&j| owners[j] == p).collect();
        let mut owner: Vec<Option<(usize, f64)>> = vec![None; mesh.n_coords()];
        for (s, &j) in plate.supports.iter().zip(&index) {
            let dofs = crate::model::DofMap::new(&mesh, std::slice::from_ref(s));
            for (i, free) in dofs.full_to_free.iter().enumerate() {
                if free.is_some() {
                    continue;
                }
                let value = dofs.prescribed[i];
                match owner[i] {
                    Some((k, other)) if (other - value).abs() > 1e-12 * other.abs().max(value.abs()) => {
                        let spec_j = &spec.support[j];
                        let span = spec_j.offsets.as_ref().map(|o| o.span()).unwrap_or(spec_j.kind.span());
                        let (x, y) = mesh.node_material(i / 12);
                        return Err(ck.err(
                            Some(span),
                            &format!("support[{j}].offsets"),
                            format!(
                                "contradicts support[{k}]: the {} {} coordinate of the node at ({x}, {y}) would be held at both {other} and {value}",
                                ["position", "slope-x", "slope-y", "twist"][i % 12 / 3],
                                ["x", "y", "z"][i % 3]
                            ),
                        ));
                    }
                    Some(_) => {}
                    None => owner[i] = Some((j, value)),
                }
            }
        }
    }
    Ok(())
}

/// The plate a table names with `plate = NAME` (`name`; `key` the table,
/// `span` where to point if it is left out): by index among `names`. With
/// one plate the key may be left out.
fn which_plate(
    ck: &Checker,
    name: &Option<Spanned<String>>,
    key: &str,
    names: &[&str],
    span: Range<usize>,
) -> Result<usize, ScenarioError> {
    match name {
        Some(n) => names.iter().position(|p| *p == n.get_ref()).ok_or_else(|| {
            let list = names.iter().map(|p| format!("\"{p}\"")).collect::<Vec<_>>().join(", ");
            let has = if names.len() == 1 { format!("one plate, named {list}") } else { format!("the plates {list}") };
            ck.err(
                Some(n.span()),
                &format!("{key}.plate"),
                format!("unknown plate '{}'; this file has {has}", n.get_ref()),
            )
        }),
        None if names.len() == 1 => Ok(0),
        None => Err(ck.err(
            Some(span),
            key,
            format!("this file has {} plates ({}): name this one's with plate = NAME", names.len(), names.join(", ")),
        )),
    }
}

/// `[material]` or a plate's `material = { ... }` (key `key`): the elastic
/// constants and density, checked (the thickness, 0 here, is the plate's).
fn material(ck: &Checker, m: &schema::MaterialSpec, key: &str) -> Result<Material, ScenarioError> {
    let youngs_modulus = ck.positive(&m.youngs_modulus, &format!("{key}.youngs_modulus"), "Pa")?;
    let nu = *m.poisson_ratio.get_ref();
    if !(nu > -1.0 && nu < 0.5) {
        return Err(ck.err(
            Some(m.poisson_ratio.span()),
            &format!("{key}.poisson_ratio"),
            format!("must lie in (-1, 0.5) for an isotropic solid, got {nu}"),
        ));
    }
    let density = ck.positive(&m.density, &format!("{key}.density"), "kg/m^3")?;
    Ok(Material { youngs_modulus, poisson_ratio: nu, density, thickness: 0.0 })
}

/// One `[plate]` or `[[plate]]` table `p` (key `key`), checked, with the
/// file's `[material]` (`shared`) and `[model]` formulation as defaults;
/// `count` plates in all, `earlier` those before it. No supports or loads
/// yet.
fn plate_def(
    ck: &Checker,
    key: &str,
    p: &schema::PlateSpec,
    shared: Option<Material>,
    model_formulation: Option<&Spanned<String>>,
    count: usize,
    earlier: &[PlateDef],
) -> Result<PlateDef, ScenarioError> {
    let k = |n: &str| format!("{key}.{n}");
    let name = match &p.name {
        Some(n) => {
            let name = ck.column_name(n, key, "plate", |x| earlier.iter().any(|o| o.name == x))?;
            if name == "bodies" {
                return Err(ck.err(
                    Some(n.span()),
                    &k("name"),
                    "\"bodies\" names the bodies' VTK files (bodies.pvd): choose another plate name",
                ));
            }
            name
        }
        None if count == 1 => "plate".to_string(),
        None => {
            return Err(ck.err(
                Some(p.size.span()),
                key,
                format!(
                    "this file has {count} plates: give each a name = \"...\" (supports, loads and joints name them)"
                ),
            ))
        }
    };
    let [lx, ly] = ck.finite(&p.size, &k("size"))?;
    if lx <= 0.0 || ly <= 0.0 {
        return Err(ck.err(
            Some(p.size.span()),
            &k("size"),
            format!("both sides must be positive [m], got [{lx}, {ly}]"),
        ));
    }
    let thickness = ck.positive(&p.thickness, &k("thickness"), "m")?;
    let [nx, ny] = *p.elements.get_ref();
    for n in [nx, ny] {
        if !(1..=MAX_ELEMENTS_PER_SIDE).contains(&n) {
            return Err(ck.err(
                Some(p.elements.span()),
                &k("elements"),
                format!("element counts must be whole numbers from 1 to {MAX_ELEMENTS_PER_SIDE}, got [{nx}, {ny}]"),
            ));
        }
    }
    let total = nx * ny + earlier.iter().map(|o| (o.elements.0 * o.elements.1) as i64).sum::<i64>();
    if total > MAX_ELEMENTS {
        return Err(ck.err(
            Some(p.elements.span()),
            &k("elements"),
            format!(
                "{nx} x {ny} = {} elements{} is more than this version handles ({MAX_ELEMENTS}, e.g. 200 x 200)",
                nx * ny,
                if earlier.is_empty() { String::new() } else { format!(" ({total} with the plates before)") }
            ),
        ));
    }
    let origin = p.origin.as_ref().map(|v| ck.finite(v, &k("origin"))).transpose()?.unwrap_or([0.0; 3]);
    let x_axis = p.x_axis.as_ref().map(|v| ck.finite(v, &k("x_axis"))).transpose()?.unwrap_or([1.0, 0.0, 0.0]);
    let y_axis = p.y_axis.as_ref().map(|v| ck.finite(v, &k("y_axis"))).transpose()?.unwrap_or([0.0, 1.0, 0.0]);
    let placement = Placement::new(origin, x_axis, y_axis).ok_or_else(|| {
        let span = p.y_axis.as_ref().or(p.x_axis.as_ref()).map(|s| s.span());
        ck.err(span, &k("y_axis"), "x_axis and y_axis must be non-zero and not parallel")
    })?;
    let material = match (&p.material, shared) {
        (Some(m), _) => {
            let damping = m.damping_mass.as_ref().or(m.damping_stiffness.as_ref());
            if let Some(d) = damping {
                return Err(ck.err(
                    Some(d.span()),
                    &k("material"),
                    "damping is set once for all plates, in [material]",
                ));
            }
            material(ck, m, &k("material"))?
        }
        (None, Some(m)) => m,
        (None, None) if count == 1 => return Err(ck.err(Some(0..0), "material", "missing field `material`")),
        (None, None) => {
            return Err(ck.err(
                Some(p.size.span()),
                &k("material"),
                "needs material = { youngs_modulus, poisson_ratio, density } or a [material] table",
            ))
        }
    };
    let material = Material { thickness, ..material };
    let (formulation, fkey) = match (&p.formulation, model_formulation) {
        (Some(f), _) => (Some(f), k("formulation")),
        (None, f) => (f, "model.formulation".to_string()),
    };
    let formulation = match formulation {
        None => FormulationKind::Continuum,
        Some(f) => FormulationKind::parse(f.get_ref()).ok_or_else(|| {
            ck.err(
                Some(f.span()),
                &fkey,
                format!("unknown formulation '{}'; expected one of {}", f.get_ref(), FormulationKind::NAMES.join(", ")),
            )
        })?,
    };
    Ok(PlateDef {
        name,
        size: (lx, ly),
        elements: (nx as usize, ny as usize),
        placement,
        material,
        formulation,
        supports: Vec::new(),
        loads: Vec::new(),
    })
}

fn off_plate(x: f64, y: f64, lx: f64, ly: f64) -> String {
    format!("material point ({x}, {y}) is off the plate [0, {lx}] x [0, {ly}]")
}

/// A node at a material point, or an error saying where the nodes are.
fn node_at(ck: &Checker, mesh: &Mesh, p: &Spanned<[f64; 2]>, key: &str) -> Result<usize, ScenarioError> {
    let [x, y] = ck.finite(p, key)?;
    if !mesh.contains(x, y) {
        return Err(ck.err(Some(p.span()), key, off_plate(x, y, mesh.lx, mesh.ly)));
    }
    let (a, b) = mesh.element().size();
    mesh.node_at(x, y).ok_or_else(|| {
        ck.err(Some(p.span()), key, format!("no node at ({x}, {y}): nodes lie every {a} m in X and every {b} m in Y"))
    })
}

fn support(ck: &Checker, mesh: &Mesh, i: usize, s: &SupportSpec) -> Result<Support, ScenarioError> {
    let key = format!("support[{i}]");
    let kind = s.kind.get_ref().as_str();
    let table = Some(s.kind.span());
    let sp = |v: &Option<Spanned<Vec<String>>>| v.as_ref().map(|x| x.span());
    let edge_span = s.edge.as_ref().map(|e| e.span());
    let point_span = s.point.as_ref().map(|e| e.span());
    let extras =
        [("slots", sp(&s.slots)), ("components", sp(&s.components)), ("offsets", s.offsets.as_ref().map(|o| o.span()))];
    match kind {
        "hinged" | "clamped" => {
            ck.forbid(&[("point", point_span)], &key, kind)?;
            ck.forbid(&extras, &key, kind)?;
            let edge = ck.edge(ck.require(&s.edge, table, &format!("{key}.edge"), kind)?, &format!("{key}.edge"))?;
            Ok(if kind == "hinged" { Support::Hinged(edge) } else { Support::Clamped(edge) })
        }
        "pinned" | "fixed" => {
            ck.forbid(&[("edge", edge_span)], &key, kind)?;
            ck.forbid(&extras, &key, kind)?;
            let node = node_at(
                ck,
                mesh,
                ck.require(&s.point, table, &format!("{key}.point"), kind)?,
                &format!("{key}.point"),
            )?;
            Ok(if kind == "pinned" { Support::Pinned(node) } else { Support::Fixed(node) })
        }
        "coordinates" => {
            let nodes = match (&s.edge, &s.point) {
                (Some(e), None) => mesh.edge_nodes(ck.edge(e, &format!("{key}.edge"))?),
                (None, Some(p)) => vec![node_at(ck, mesh, p, &format!("{key}.point"))?],
                _ => return Err(ck.err(table, &key, "kind 'coordinates' needs exactly one of 'edge' or 'point'")),
            };
            let slots_spec = ck.require(&s.slots, table.clone(), &format!("{key}.slots"), kind)?;
            let slots = slots_spec
                .get_ref()
                .iter()
                .map(|n| {
                    Slot::parse(n).ok_or_else(|| {
                        ck.err(
                            Some(slots_spec.span()),
                            &format!("{key}.slots"),
                            format!("unknown slot '{n}'; expected position, slope-x, slope-y or twist"),
                        )
                    })
                })
                .collect::<Result<Vec<_>, _>>()?;
            let comps_spec = ck.require(&s.components, table.clone(), &format!("{key}.components"), kind)?;
            let components = comps_spec
                .get_ref()
                .iter()
                .map(|c| match c.as_str() {
                    "x" => Ok(0),
                    "y" => Ok(1),
                    "z" => Ok(2),
                    _ => Err(ck.err(
                        Some(comps_spec.span()),
                        &format!("{key}.components"),
                        format!("unknown component '{c}'; expected x, y or z"),
                    )),
                })
                .collect::<Result<Vec<_>, _>>()?;
            if slots.is_empty() || components.is_empty() {
                return Err(ck.err(table, &key, "slots and components must not be empty"));
            }
            let offsets = match &s.offsets {
                None => Vec::new(),
                Some(o) => {
                    if o.get_ref().len() != components.len() || o.get_ref().iter().any(|v| !v.is_finite()) {
                        return Err(ck.err(
                            Some(o.span()),
                            &format!("{key}.offsets"),
                            format!("must be {} finite numbers, one per component", components.len()),
                        ));
                    }
                    o.get_ref().clone()
                }
            };
            Ok(Support::Coordinates { nodes, slots, components, offsets })
        }
        other => Err(ck.err(
            Some(s.kind.span()),
            &format!("{key}.kind"),
            format!("unknown support kind '{other}'; expected hinged, clamped, pinned, fixed or coordinates"),
        )),
    }
}

/// Every optional key of a `[[load]]` with its span where given.
fn load_keys(l: &LoadSpec) -> [(&'static str, Option<Range<usize>>); 12] {
    [
        ("plate", l.plate.as_ref().map(|v| v.span())),
        ("acceleration", l.acceleration.as_ref().map(|v| v.span())),
        ("value", l.value.as_ref().map(|v| v.span())),
        ("follower", l.follower.as_ref().map(|v| v.span())),
        ("point", l.point.as_ref().map(|v| v.span())),
        ("force", l.force.as_ref().map(|v| v.span())),
        ("edge", l.edge.as_ref().map(|v| v.span())),
        ("force_per_length", l.force_per_length.as_ref().map(|v| v.span())),
        ("moment_per_length", l.moment_per_length.as_ref().map(|v| v.span())),
        ("body", l.body.as_ref().map(|v| v.span())),
        ("torque", l.torque.as_ref().map(|v| v.span())),
        ("table", l.table.as_ref().map(|v| v.span())),
    ]
}

fn load(ck: &Checker, mesh: &Mesh, i: usize, l: &LoadSpec) -> Result<Load, ScenarioError> {
    let key = format!("load[{i}]");
    let kind = l.kind.get_ref().as_str();
    let table = Some(l.kind.span());
    let all = load_keys(l);
    let allowed: &[&str] = match kind {
        "gravity" => &["acceleration"],
        "pressure" => &["plate", "value", "follower"],
        "point" => &["plate", "point", "force"],
        "edge-force" => &["plate", "edge", "force_per_length"],
        "edge-moment" => &["plate", "edge", "moment_per_length"],
        other => {
            return Err(ck.err(
                Some(l.kind.span()),
                &format!("{key}.kind"),
                format!(
                "unknown load kind '{other}'; expected gravity, pressure, point, edge-force, edge-moment or body-force"
            ),
            ))
        }
    };
    let extra: Vec<_> = all.iter().filter(|(n, _)| !allowed.contains(n)).cloned().collect();
    ck.forbid(&extra, &key, kind)?;
    let k = |n: &str| format!("{key}.{n}");
    let scalar = |v: &Option<Spanned<f64>>, n: &str| -> Result<f64, ScenarioError> {
        let v = ck.require(v, table.clone(), &k(n), kind)?;
        if v.get_ref().is_finite() {
            Ok(*v.get_ref())
        } else {
            Err(ck.err(Some(v.span()), &k(n), "must be a finite number"))
        }
    };
    Ok(match kind {
        "gravity" => Load::Gravity(
            ck.finite(ck.require(&l.acceleration, table.clone(), &k("acceleration"), kind)?, &k("acceleration"))?,
        ),
        "pressure" => Load::Pressure {
            value: scalar(&l.value, "value")?,
            follower: l.follower.as_ref().is_some_and(|f| *f.get_ref()),
        },
        "point" => {
            let p = ck.require(&l.point, table.clone(), &k("point"), kind)?;
            let [x, y] = ck.finite(p, &k("point"))?;
            if !mesh.contains(x, y) {
                return Err(ck.err(Some(p.span()), &k("point"), off_plate(x, y, mesh.lx, mesh.ly)));
            }
            Load::Point {
                at: (x, y),
                force: ck.finite(ck.require(&l.force, table.clone(), &k("force"), kind)?, &k("force"))?,
            }
        }
        "edge-force" => Load::EdgeForce {
            edge: ck.edge(ck.require(&l.edge, table.clone(), &k("edge"), kind)?, &k("edge"))?,
            per_length: ck.finite(
                ck.require(&l.force_per_length, table.clone(), &k("force_per_length"), kind)?,
                &k("force_per_length"),
            )?,
        },
        _ => Load::EdgeMoment {
            edge: ck.edge(ck.require(&l.edge, table.clone(), &k("edge"), kind)?, &k("edge"))?,
            per_length: scalar(&l.moment_per_length, "moment_per_length")?,
        },
    })
}

fn analysis(ck: &Checker, a: &AnalysisSpec) -> Result<Analysis, ScenarioError> {
    let kind = a.kind.get_ref().as_str();
    let spans = [
        ("integrator", a.integrator.as_ref().map(|v| v.span())),
        ("t_end", a.t_end.as_ref().map(|v| v.span())),
        ("dt", a.dt.as_ref().map(|v| v.span())),
        ("rho_inf", a.rho_inf.as_ref().map(|v| v.span())),
        ("tolerance", a.tolerance.as_ref().map(|v| v.span())),
        ("load_steps", a.load_steps.as_ref().map(|v| v.span())),
        ("modes", a.modes.as_ref().map(|v| v.span())),
        ("about", a.about.as_ref().map(|v| v.span())),
        ("method", a.method.as_ref().map(|v| v.span())),
        ("shift", a.shift.as_ref().map(|v| v.span())),
    ];
    let allowed: &[&str] = match kind {
        "static" => &["load_steps"],
        "dynamic" => &["integrator", "t_end", "dt", "rho_inf", "tolerance"],
        "modal" => &["modes", "about", "method", "shift", "load_steps"],
        other => {
            return Err(ck.err(
                Some(a.kind.span()),
                "analysis.kind",
                format!("unknown analysis kind '{other}'; expected static, dynamic or modal"),
            ))
        }
    };
    let extra: Vec<_> = spans.iter().filter(|(n, _)| !allowed.contains(n)).cloned().collect();
    ck.forbid(&extra, "analysis", kind)?;
    Ok(match kind {
        "static" => Analysis::Static {
            load_steps: a
                .load_steps
                .as_ref()
                .map(|s| ck.count(s, "analysis.load_steps", 100_000))
                .transpose()?
                .unwrap_or(10),
        },
        "dynamic" => {
            let integrator = match &a.integrator {
                None => Integrator::Verlet,
                Some(i) => Integrator::parse(i.get_ref()).ok_or_else(|| {
                    ck.err(
                        Some(i.span()),
                        "analysis.integrator",
                        format!("unknown integrator '{}'; expected verlet or generalized-alpha", i.get_ref()),
                    )
                })?,
            };
            let t_end =
                ck.positive(ck.require(&a.t_end, Some(a.kind.span()), "analysis.t_end", kind)?, "analysis.t_end", "s")?;
            let dt = match &a.dt {
                None => None,
                Some(d) => match d.get_ref() {
                    schema::Dt::Auto(s) if s == "auto" => None,
                    schema::Dt::Auto(s) => {
                        return Err(ck.err(
                            Some(d.span()),
                            "analysis.dt",
                            format!("must be a positive number [s] or \"auto\", got \"{s}\""),
                        ))
                    }
                    schema::Dt::Value(v) => {
                        if !(v.is_finite() && *v > 0.0 && *v <= t_end) {
                            return Err(ck.err(
                                Some(d.span()),
                                "analysis.dt",
                                format!("must be positive and at most t_end [s], got {v}"),
                            ));
                        }
                        Some(*v)
                    }
                },
            };
            let rho_inf = match &a.rho_inf {
                None => 0.9,
                Some(r) => {
                    let v = *r.get_ref();
                    if !(0.0..=1.0).contains(&v) {
                        return Err(ck.err(Some(r.span()), "analysis.rho_inf", format!("must lie in [0, 1], got {v}")));
                    }
                    v
                }
            };
            let tolerance = match &a.tolerance {
                None => None,
                Some(r) => {
                    let v = *r.get_ref();
                    if !(v.is_finite() && v > 0.0) {
                        return Err(ck.err(
                            Some(r.span()),
                            "analysis.tolerance",
                            format!("must be a positive length [m], got {v}"),
                        ));
                    }
                    Some(v)
                }
            };
            Analysis::Dynamic { integrator, t_end, dt, rho_inf, tolerance }
        }
        _ => {
            let about = match &a.about {
                None => About::Reference,
                Some(s) => About::parse(s.get_ref()).ok_or_else(|| {
                    ck.err(
                        Some(s.span()),
                        "analysis.about",
                        format!("unknown state '{}'; expected reference or static", s.get_ref()),
                    )
                })?,
            };
            let method = match &a.method {
                None => Method::Auto,
                Some(s) => Method::parse(s.get_ref()).ok_or_else(|| {
                    ck.err(
                        Some(s.span()),
                        "analysis.method",
                        format!("unknown method '{}'; expected one of {}", s.get_ref(), Method::NAMES.join(", ")),
                    )
                })?,
            };
            let shift_hz = match &a.shift {
                None => None,
                Some(s) if s.get_ref().is_finite() => Some(*s.get_ref()),
                Some(s) => {
                    return Err(ck.err(
                        Some(s.span()),
                        "analysis.shift",
                        format!("must be a finite frequency [Hz], got {}", s.get_ref()),
                    ))
                }
            };
            if let (About::Reference, Some(s)) = (about, &a.load_steps) {
                return Err(ck.err(
                    Some(s.span()),
                    "analysis.load_steps",
                    "applies to a modal analysis only with about = \"static\" (the reference is unloaded)",
                ));
            }
            Analysis::Modal {
                modes: a.modes.as_ref().map(|s| ck.count(s, "analysis.modes", 10_000)).transpose()?.unwrap_or(10),
                about,
                method,
                shift_hz,
                load_steps: a
                    .load_steps
                    .as_ref()
                    .map(|s| ck.count(s, "analysis.load_steps", 100_000))
                    .transpose()?
                    .unwrap_or(10),
            }
        }
    })
}

/// Values given on the command line that replace those of the file
/// (SCENARIO.md: `--formulation`, `--elements`, `--dt`, `--t-end`, `--out`).
/// They are checked like file values; messages then name the command line.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Overrides {
    /// `model.formulation`
    pub formulation: Option<String>,
    /// `plate.elements`
    pub elements: Option<(i64, i64)>,
    /// `analysis.dt` [s]
    pub dt: Option<f64>,
    /// `analysis.t_end` [s]
    pub t_end: Option<f64>,
    /// `output.dir`
    pub out: Option<PathBuf>,
    /// `analysis.integrator`
    pub integrator: Option<String>,
    /// Dotted-key settings `(key, value)` in order (`--set KEY=VALUE`;
    /// see [`set`]).
    #[serde(default)]
    pub sets: Vec<(String, String)>,
}

impl Overrides {
    fn apply(&self, spec: &mut FileSpec) {
        let sp = |v| Spanned::new(OVERRIDE..OVERRIDE, v);
        // Formulation and elements apply to every plate.
        let plates = spec.plate.as_mut().map(|p| p.tables_mut()).unwrap_or_default();
        for p in plates {
            if let Some(f) = &self.formulation {
                if p.formulation.is_some() {
                    p.formulation = Some(sp(f.clone()));
                }
            }
            if let Some((nx, ny)) = self.elements {
                p.elements = Spanned::new(OVERRIDE..OVERRIDE, [nx, ny]);
            }
        }
        if let Some(f) = &self.formulation {
            let m = spec.model.get_or_insert(schema::ModelSpec { formulation: None, quadrature: None });
            m.formulation = Some(sp(f.clone()));
        }
        if let Some(dt) = self.dt {
            spec.analysis.dt = Some(Spanned::new(OVERRIDE..OVERRIDE, schema::Dt::Value(dt)));
        }
        if let Some(i) = &self.integrator {
            spec.analysis.integrator = Some(Spanned::new(OVERRIDE..OVERRIDE, i.clone()));
        }
        if let Some(t) = self.t_end {
            spec.analysis.t_end = Some(Spanned::new(OVERRIDE..OVERRIDE, t));
        }
        if let Some(out) = &self.out {
            let o = spec.output.get_or_insert(schema::OutputTable {
                dir: None,
                every: None,
                vtk: None,
                vtk_precision: None,
                plots: None,
                checkpoint_every: None,
            });
            o.dir = Some(Spanned::new(OVERRIDE..OVERRIDE, out.display().to_string()));
        }
    }
}

/// A built-in scenario shipped with the binary, by name (`s1`, `s2`, ...).
pub fn builtin(name: &str) -> Option<&'static str> {
    BUILTIN.iter().find(|(n, _)| *n == name).map(|(_, s)| *s)
}

/// The scenario files of `examples/`, compiled in.
pub const BUILTIN: &[(&str, &str)] = &[
    ("b1", include_str!("../../examples/b1.toml")),
    ("b2", include_str!("../../examples/b2.toml")),
    ("b3", include_str!("../../examples/b3.toml")),
    ("s1", include_str!("../../examples/s1.toml")),
    ("s1p", include_str!("../../examples/s1p.toml")),
    ("s2", include_str!("../../examples/s2.toml")),
    ("s3", include_str!("../../examples/s3.toml")),
    ("s4", include_str!("../../examples/s4.toml")),
    ("s5", include_str!("../../examples/s5.toml")),
    ("m1", include_str!("../../examples/m1.toml")),
    ("m2", include_str!("../../examples/m2.toml")),
    ("mb1", include_str!("../../examples/mb1.toml")),
    ("mb3", include_str!("../../examples/mb3.toml")),
    ("mb4", include_str!("../../examples/mb4.toml")),
    ("mb5", include_str!("../../examples/mb5.toml")),
    ("mb6", include_str!("../../examples/mb6.toml")),
    ("mb7", include_str!("../../examples/mb7.toml")),
];
