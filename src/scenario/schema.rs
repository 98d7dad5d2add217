//! The scenario file as serde sees it: one struct per table, every key
//! optional where SCENARIO.md gives a default, unknown keys rejected.
//! Values keep their byte spans ([`toml::Spanned`]) so that checks made after
//! parsing can still say on which line a value stands.

use serde::Deserialize;
use toml::Spanned;

/// The whole file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileSpec {
    /// `[plate]` or `[[plate]]` (may be left out in a file of bodies alone)
    pub plate: Option<Plates>,
    /// `[material]` (the same)
    pub material: Option<MaterialSpec>,
    /// `[model]`
    pub model: Option<ModelSpec>,
    /// `[[support]]`
    #[serde(default)]
    pub support: Vec<SupportSpec>,
    /// `[[load]]`
    #[serde(default)]
    pub load: Vec<LoadSpec>,
    /// `[analysis]`
    pub analysis: AnalysisSpec,
    /// `[[sensor]]`
    #[serde(default)]
    pub sensor: Vec<SensorSpec>,
    /// `[output]`
    pub output: Option<OutputTable>,
    /// `[initial]`
    pub initial: Option<InitialSpec>,
    /// `[[body]]` (MULTIBODY.md)
    #[serde(default)]
    pub body: Vec<BodySpec>,
    /// `[[joint]]` (MULTIBODY.md)
    #[serde(default)]
    pub joint: Vec<JointTable>,
    /// `[[spring]]` (MULTIBODY.md)
    #[serde(default)]
    pub spring: Vec<SpringTable>,
}

/// `[[spring]]`: a linear spring-damper between two points.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpringTable {
    /// unique name
    pub name: Spanned<String>,
    /// end a
    pub a: Spanned<PointSpec>,
    /// end b (left out: the ground point `at`)
    pub b: Option<Spanned<PointSpec>>,
    /// the ground point of end b \[m\]
    pub at: Option<Spanned<[f64; 3]>>,
    /// [N/m]
    pub stiffness: Spanned<f64>,
    /// [N s/m]
    pub damping: Option<Spanned<f64>>,
    /// unstressed length \[m\] (default: the distance at t = 0)
    pub length: Option<Spanned<f64>>,
}

/// A point of a spring or sensor: `{ body, point = [x, y, z] }` (body
/// axes; left out: the centre of mass) or `{ plate, point = [X, Y] }`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointSpec {
    /// plate name
    pub plate: Option<Spanned<String>>,
    /// body name
    pub body: Option<Spanned<String>>,
    /// the point: [X, Y] on a plate, [x, y, z] in body axes \[m\]
    pub point: Option<Spanned<Vec<f64>>>,
}

/// `[[body]]`: a rigid body.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodySpec {
    /// unique name
    pub name: Spanned<String>,
    /// \[kg\]
    pub mass: Spanned<f64>,
    /// about the centre of mass, body axes [kg m^2]: 3 principal values or
    /// `[Ixx, Iyy, Izz, Ixy, Iyz, Ixz]`
    pub inertia: Spanned<Vec<f64>>,
    /// centre of mass at t = 0 \[m\]
    pub position: Spanned<[f64; 3]>,
    /// body axes at t = 0, a rotation vector from the global axes \[rad\]
    pub rotation: Option<Spanned<[f64; 3]>>,
    /// [m/s]
    pub velocity: Option<Spanned<[f64; 3]>>,
    /// global components [rad/s]
    pub angular_velocity: Option<Spanned<[f64; 3]>>,
    /// drawn as this box \[m\]
    #[serde(rename = "box")]
    pub box_size: Option<Spanned<[f64; 3]>>,
}

/// `[[joint]]`: a joint between two sides.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointTable {
    /// unique name
    pub name: Spanned<String>,
    /// `"spherical" | "revolute" | "fixed" | "hinge" | "clamp"`
    pub kind: Spanned<String>,
    /// side a
    pub a: Spanned<SideSpec>,
    /// side b (left out: the ground)
    pub b: Option<Spanned<SideSpec>>,
    /// the joint point at t = 0 \[m\]
    pub at: Option<Spanned<[f64; 3]>>,
    /// revolute axis at t = 0
    pub axis: Option<Spanned<[f64; 3]>>,
    /// torsion spring [N m / rad] (revolute, hinge)
    pub stiffness: Option<Spanned<f64>>,
    /// torsion damper [N m s / rad] (revolute, hinge)
    pub damping: Option<Spanned<f64>>,
    /// unstressed angle \[rad\] (revolute, hinge)
    pub angle0: Option<Spanned<f64>>,
    /// a drive `{ law, ... }` (revolute)
    pub drive: Option<Spanned<toml::Value>>,
}

/// A joint side: `{ plate, edge }`, `{ plate, point = [X, Y] }` or `{ body }`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SideSpec {
    /// plate name
    pub plate: Option<Spanned<String>>,
    /// plate edge
    pub edge: Option<Spanned<String>>,
    /// plate material point \[m\]
    pub point: Option<Spanned<[f64; 2]>>,
    /// body name
    pub body: Option<Spanned<String>>,
}

/// `[initial]`: the velocity field at `t = 0` of a dynamic run, a rigid
/// one: `v = velocity + angular_velocity x (R - center)` (slopes turn with
/// `angular_velocity`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// Translation velocity [m/s].
    pub velocity: Option<Spanned<[f64; 3]>>,
    /// Rotation rate [rad/s].
    pub angular_velocity: Option<Spanned<[f64; 3]>>,
    /// Point the rotation is about \[m\] (default: the placement origin).
    pub center: Option<Spanned<[f64; 3]>>,
}

/// One `[plate]` table, or several `[[plate]]` (MULTIBODY.md).
#[derive(Debug)]
pub enum Plates {
    /// `[plate]`
    One(Box<PlateSpec>),
    /// `[[plate]]`
    Many(Vec<PlateSpec>),
}

impl Plates {
    /// Each plate's table with its key (`plate`, or `plate[i]`).
    pub fn tables(&self) -> Vec<(String, &PlateSpec)> {
        match self {
            Self::One(p) => vec![("plate".to_string(), &**p)],
            Self::Many(v) => v.iter().enumerate().map(|(i, p)| (format!("plate[{i}]"), p)).collect(),
        }
    }

    /// Each plate's table, to change.
    pub fn tables_mut(&mut self) -> Vec<&mut PlateSpec> {
        match self {
            Self::One(p) => vec![&mut **p],
            Self::Many(v) => v.iter_mut().collect(),
        }
    }
}

impl<'de> Deserialize<'de> for Plates {
    /// A table (`[plate]`) or an array of tables (`[[plate]]`).
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Plates;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a [plate] table or [[plate]] tables")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> Result<Plates, A::Error> {
                PlateSpec::deserialize(serde::de::value::MapAccessDeserializer::new(map))
                    .map(|p| Plates::One(Box::new(p)))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, seq: A) -> Result<Plates, A::Error> {
                Vec::<PlateSpec>::deserialize(serde::de::value::SeqAccessDeserializer::new(seq)).map(Plates::Many)
            }
        }
        d.deserialize_any(V)
    }
}

/// `[plate]`, or one `[[plate]]`
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlateSpec {
    /// its name (default `"plate"`; needed with several plates)
    pub name: Option<Spanned<String>>,
    /// its own material (else `[material]`)
    pub material: Option<MaterialSpec>,
    /// its own formulation (else `[model]`)
    pub formulation: Option<Spanned<String>>,
    /// `[Lx, Ly]` \[m\]
    pub size: Spanned<[f64; 2]>,
    /// \[m\]
    pub thickness: Spanned<f64>,
    /// `[nx, ny]`
    pub elements: Spanned<[i64; 2]>,
    /// \[m\]
    pub origin: Option<Spanned<[f64; 3]>>,
    /// direction of material X
    pub x_axis: Option<Spanned<[f64; 3]>>,
    /// direction of material Y
    pub y_axis: Option<Spanned<[f64; 3]>>,
}

/// `[material]`
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    /// \[Pa\]
    pub youngs_modulus: Spanned<f64>,
    /// dimensionless
    pub poisson_ratio: Spanned<f64>,
    /// [kg/m^3]
    pub density: Spanned<f64>,
    /// [1/s]
    pub damping_mass: Option<Spanned<f64>>,
    /// \[s\]
    pub damping_stiffness: Option<Spanned<f64>>,
}

/// `[model]`
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSpec {
    /// `"continuum" | "local-cauchy" | "local-von-karman"`
    pub formulation: Option<Spanned<String>>,
    /// Gauss points per direction for the continuum formulation.
    pub quadrature: Option<Spanned<i64>>,
}

/// One `[[support]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupportSpec {
    /// the plate (with one plate it may be left out)
    pub plate: Option<Spanned<String>>,
    /// `"hinged" | "clamped" | "pinned" | "fixed" | "coordinates"`
    pub kind: Spanned<String>,
    /// `"x0" | "x1" | "y0" | "y1"`
    pub edge: Option<Spanned<String>>,
    /// material coordinates of a node
    pub point: Option<Spanned<[f64; 2]>>,
    /// `coordinates`: nodal slots
    pub slots: Option<Spanned<Vec<String>>>,
    /// `coordinates`: global components
    pub components: Option<Spanned<Vec<String>>>,
    /// `coordinates`: prescribed offsets
    pub offsets: Option<Spanned<Vec<f64>>>,
}

/// One `[[load]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadSpec {
    /// `"gravity" | "pressure" | "point" | "edge-force" | "edge-moment" | "body-force"`
    pub kind: Spanned<String>,
    /// the plate of a plate load (with one plate it may be left out)
    pub plate: Option<Spanned<String>>,
    /// body-force: the body's name
    pub body: Option<Spanned<String>>,
    /// body-force: torque, global components [N m]
    pub torque: Option<Spanned<[f64; 3]>>,
    /// body-force: CSV `t,fx,fy,fz,mx,my,mz` of factors on the components
    pub table: Option<Spanned<String>>,
    /// gravity [m/s^2]
    pub acceleration: Option<Spanned<[f64; 3]>>,
    /// pressure \[Pa\]
    pub value: Option<Spanned<f64>>,
    /// pressure follows the normal
    pub follower: Option<Spanned<bool>>,
    /// point load position (material)
    pub point: Option<Spanned<[f64; 2]>>,
    /// point load \[N\]
    pub force: Option<Spanned<[f64; 3]>>,
    /// edge of an edge load
    pub edge: Option<Spanned<String>>,
    /// edge force [N/m]
    pub force_per_length: Option<Spanned<[f64; 3]>>,
    /// edge moment [N m/m]
    pub moment_per_length: Option<Spanned<f64>>,
}

/// A time step: a number or `"auto"`.
#[derive(Debug, Clone, PartialEq)]
pub enum Dt {
    /// \[s\]
    Value(f64),
    /// `"auto"`
    Auto(String),
}

impl<'de> Deserialize<'de> for Dt {
    /// A number (integer or float) or a string; anything else is a type
    /// error that says what is accepted.
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Dt;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a time step [s] or \"auto\"")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Dt, E> {
                Ok(Dt::Value(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Dt, E> {
                Ok(Dt::Value(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Dt, E> {
                Ok(Dt::Value(v as f64))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Dt, E> {
                Ok(Dt::Auto(v.to_string()))
            }
        }
        d.deserialize_any(V)
    }
}

/// `[analysis]`
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalysisSpec {
    /// `"static" | "dynamic" | "modal"`
    pub kind: Spanned<String>,
    /// dynamic
    pub integrator: Option<Spanned<String>>,
    /// dynamic \[s\]
    pub t_end: Option<Spanned<f64>>,
    /// dynamic \[s\] or `"auto"`
    pub dt: Option<Spanned<Dt>>,
    /// generalized-alpha
    pub rho_inf: Option<Spanned<f64>>,
    /// generalized-alpha with `dt = "auto"`: local position error per step \[m\]
    pub tolerance: Option<Spanned<f64>>,
    /// static
    pub load_steps: Option<Spanned<i64>>,
    /// modal
    pub modes: Option<Spanned<i64>>,
    /// modal: `"reference" | "static"`
    pub about: Option<Spanned<String>>,
    /// modal: `"auto" | "dense" | "shift-invert"`
    pub method: Option<Spanned<String>>,
    /// modal: shift \[Hz\]
    pub shift: Option<Spanned<f64>>,
}

/// One `[[sensor]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSpec {
    /// unique name
    pub name: Spanned<String>,
    /// material coordinates [X, Y] on a plate, or [x, y, z] in body axes \[m\]
    pub point: Spanned<Vec<f64>>,
    /// the plate (with one plate it may be left out)
    pub plate: Option<Spanned<String>>,
    /// the body (MULTIBODY.md)
    pub body: Option<Spanned<String>>,
}

/// `[output]`
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputTable {
    /// results directory
    pub dir: Option<Spanned<String>>,
    /// dynamic output interval \[s\]
    pub every: Option<Spanned<f64>>,
    /// write VTK
    pub vtk: Option<bool>,
    /// VTK array precision: `"single" | "double"`
    pub vtk_precision: Option<Spanned<String>>,
    /// write PNG plots
    pub plots: Option<bool>,
    /// checkpoint interval of a dynamic run [s of simulated time]
    pub checkpoint_every: Option<Spanned<f64>>,
}

/// The dotted key a toml/serde error is about: the table header in force at
/// the error's line (with the index of an array of tables) and the key
/// assigned on that line, or else the field the message names in
/// backquotes, e.g. `support[1].edgee`. An error on a header line is about
/// that table: `sensor[0].point` for a missing key of the first
/// `[[sensor]]`, `analysiss` for an unknown table.
pub fn key_path(src: &str, offset: Option<usize>, message: &str) -> String {
    let named = message.split('`').nth(1).unwrap_or("");
    // A whole table missing: the key is its name, wherever the span points.
    const TABLES: [&str; 9] =
        ["plate", "material", "model", "support", "load", "analysis", "sensor", "output", "initial"];
    if message.starts_with("missing field") && TABLES.contains(&named) {
        return named.to_string();
    }
    let Some(offset) = offset else {
        return named.to_string();
    };
    let mut offset = offset.min(src.len());
    while !src.is_char_boundary(offset) {
        offset -= 1;
    }
    let line_start = src[..offset].rfind('\n').map_or(0, |i| i + 1);
    let line = src[line_start..].lines().next().unwrap_or("");
    let on_header = line.trim_start().starts_with('[');
    // The key assigned on the error's line, if it is a `key = value` line
    // (of a dotted key `a.b = 1`, the first part).
    let assigned = (!on_header)
        .then(|| line.split_once('=').map(|(k, _)| k.split('.').next().unwrap_or("").trim().trim_matches('"')))
        .flatten()
        .filter(|k| !k.is_empty() && k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-'));
    let field = assigned.unwrap_or(named);
    // The table in force: headers up to the error's line, that line included.
    let upto = if on_header { &src[..line_start + line.len()] } else { &src[..line_start] };
    let mut table = String::new();
    let mut header = String::new();
    let mut counts: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
    for line in upto.lines() {
        let t = line.trim();
        if let Some(name) = t.strip_prefix("[[").and_then(|r| r.split("]]").next()) {
            let name = name.trim().to_string();
            let c = counts.entry(name.clone()).or_insert(0);
            table = format!("{name}[{c}]");
            header = name;
            *c += 1;
        } else if let Some(name) = t.strip_prefix('[').and_then(|r| r.split(']').next()) {
            table = name.trim().to_string();
            header = table.clone();
        }
    }
    if on_header && (field.is_empty() || field == header) {
        // The table itself: unknown, of the wrong kind, or defined twice.
        return header;
    }
    match (table.is_empty(), field.is_empty()) {
        (true, _) => field.to_string(),
        (false, true) => table,
        (false, false) => format!("{table}.{field}"),
    }
}
