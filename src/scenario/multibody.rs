//! Bodies (`[[body]]`), joints (`[[joint]]`) with their drives, springs
//! (`[[spring]]`) and body loads (MULTIBODY.md).

use super::analysis::Analysis;
use super::checker::{Checker, ScenarioError};
use super::initial::InitialVelocity;
use super::plates::{model_plates, off_plate, which_plate, PlateDef};
use super::schema::{BodySpec, FileSpec, JointTable, LoadSpec, PointSpec, SideSpec, SpringTable};
use super::supports::load_keys;
use crate::model::body::{inertia_tensor, BodyError, BodyLoad, RigidBody};
use crate::model::joint::{DriveLaw, Joint, JointKind, JointSpec, Side, TorsionSpring};
use crate::model::spring::{LinearSpring, SpringSpec};
use crate::model::{Anchor, Model};
use toml::Spanned;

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

/// The bodies, joints and springs of a file, checked.
#[derive(Default)]
pub(super) struct Parts {
    /// `[[body]]`, with the motion at `t = 0`.
    pub(super) bodies: Vec<BodyStart>,
    /// `[[joint]]`.
    pub(super) joints: Vec<JointSpec>,
    /// `[[spring]]`.
    pub(super) springs: Vec<SpringSpec>,
    /// `[[load]] kind = "body-force"`.
    pub(super) loads: Vec<BodyLoad>,
}

/// `[[body]]`, `[[joint]]` and `[[spring]]` (MULTIBODY.md): checked, each joint built once
/// on the plate's supports so that a joint whose sides do not meet, or that
/// names what is not there, is an error with its line.
pub(super) fn multibody(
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
        let start = body(ck, i, b, &bodies, initial)?;
        bodies.push(start);
    }
    let model = Model::from_plates(model_plates(plates, quadrature));
    let layout = model.layout();
    let rigid: Vec<RigidBody> = bodies.iter().map(|b| b.body.clone()).collect();
    let parts = Ends { ck, plates, bodies: &bodies, model: &model, plate };
    let mut joints: Vec<JointSpec> = Vec::new();
    for (i, j) in spec.joint.iter().enumerate() {
        let js = joint(&parts, i, j, &joints)?;
        Joint::new(js.clone(), &layout, &rigid)
            .map_err(|m| ck.err(Some(j.name.span()), &format!("joint[{i}]"), m.to_string()))?;
        joints.push(js);
    }
    let z0 = crate::model::joint::reference(&layout, &rigid);
    let mut springs: Vec<SpringSpec> = Vec::new();
    for (i, t) in spec.spring.iter().enumerate() {
        let ss = spring(&parts, i, t, &joints, &springs)?;
        LinearSpring::new(ss.clone(), &layout, &z0)
            .map_err(|m| ck.err(Some(t.name.span()), &format!("spring[{i}]"), m.to_string()))?;
        springs.push(ss);
    }
    let mut loads = Vec::new();
    for (i, l) in body_loads {
        loads.push(body_load(ck, i, l, &bodies)?);
    }
    Ok(Parts { bodies, joints, springs, loads })
}

/// What the ends of joints and springs may be: the plates (and the model
/// made of them), the bodies, and whether the file has a plate at all.
struct Ends<'a> {
    ck: &'a Checker<'a>,
    plates: &'a [PlateDef],
    bodies: &'a [BodyStart],
    model: &'a Model,
    plate: bool,
}

/// The `i`-th `[[body]]` with its motion at `t = 0` (its own, else that of
/// the `initial` field at its centre of mass); `earlier` the bodies before.
fn body(
    ck: &Checker,
    i: usize,
    b: &BodySpec,
    earlier: &[BodyStart],
    initial: &InitialVelocity,
) -> Result<BodyStart, ScenarioError> {
    let key = format!("body[{i}]");
    let name = ck.column_name(&b.name, &key, "body", |n| earlier.iter().any(|o| o.body.name == n))?;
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
    Ok(BodyStart { body, velocity, angular_velocity })
}

/// The `i`-th `[[joint]]` as given (not yet built); `earlier` the joints
/// before.
fn joint(e: &Ends, i: usize, j: &JointTable, earlier: &[JointSpec]) -> Result<JointSpec, ScenarioError> {
    let ck = e.ck;
    let key = format!("joint[{i}]");
    let name = ck.column_name(&j.name, &key, "joint", |n| earlier.iter().any(|o| o.name == n))?;
    let kind = JointKind::parse(j.kind.get_ref()).ok_or_else(|| {
        ck.err(
            Some(j.kind.span()),
            &format!("{key}.kind"),
            format!("unknown joint kind '{}'; expected spherical, revolute, fixed, hinge or clamp", j.kind.get_ref()),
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
    let spring = torsion_spring(ck, j, &key, kind)?;
    let a = side(e, &j.a, &format!("{key}.a"))?;
    let b = j.b.as_ref().map(|b| side(e, b, &format!("{key}.b"))).transpose()?.unwrap_or(Side::Ground);
    let at = j.at.as_ref().map(|v| ck.finite(v, &format!("{key}.at"))).transpose()?;
    let axis = j.axis.as_ref().map(|v| ck.finite(v, &format!("{key}.axis"))).transpose()?;
    Ok(JointSpec { name, kind, a, b, at, axis, spring, drive })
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

/// The torsion spring and damper of joint `j` (key `key`) of kind `kind`,
/// if it has one.
fn torsion_spring(
    ck: &Checker,
    j: &JointTable,
    key: &str,
    kind: JointKind,
) -> Result<Option<TorsionSpring>, ScenarioError> {
    if j.stiffness.is_none() && j.damping.is_none() && j.angle0.is_none() {
        return Ok(None);
    }
    if !kind.has_angle() {
        let span = j.stiffness.as_ref().or(j.damping.as_ref()).or(j.angle0.as_ref()).map(|v| v.span());
        return Err(ck.err(
            span,
            key,
            format!("a torsion spring or damper applies to revolute and hinge joints, not to a {} joint", kind.name()),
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
    Ok(Some(TorsionSpring {
        stiffness: ck.non_negative(&j.stiffness, &format!("{key}.stiffness"), "N m/rad")?,
        damping: ck.non_negative(&j.damping, &format!("{key}.damping"), "N m s/rad")?,
        angle0,
    }))
}

/// A joint's side `s` (key `k`): a body, a plate edge or a plate point.
fn side(e: &Ends, s: &Spanned<SideSpec>, k: &str) -> Result<Side, ScenarioError> {
    let ck = e.ck;
    let v = s.get_ref();
    if !e.plate && (v.plate.is_some() || v.edge.is_some() || v.point.is_some()) {
        return Err(ck.err(Some(s.span()), k, "this file has no [plate]: a joint's sides are bodies or the ground"));
    }
    let names: Vec<&str> = e.plates.iter().map(|p| p.name.as_str()).collect();
    let on_plate = || which_plate(ck, &v.plate, k, &names, s.span());
    match (&v.body, &v.edge, &v.point) {
        (Some(b), None, None) if v.plate.is_none() => body_index(ck, e.bodies, b, &format!("{k}.body")).map(Side::Body),
        (None, Some(edge), None) => {
            let plate = on_plate()?;
            Ok(Side::PlateEdge(plate, ck.edge(edge, &format!("{k}.edge"))?))
        }
        (None, None, Some(p)) => {
            let plate = on_plate()?;
            let [x, y] = ck.finite(p, &format!("{k}.point"))?;
            let (lx, ly) = e.plates[plate].size;
            if !e.model.plates[plate].mesh.contains(x, y) {
                return Err(ck.err(Some(p.span()), &format!("{k}.point"), off_plate(x, y, lx, ly)));
            }
            Ok(Side::PlatePoint(plate, x, y))
        }
        _ => Err(ck.err(
            Some(s.span()),
            k,
            "must be { body = NAME }, { plate = NAME, edge = EDGE } or { plate = NAME, point = [X, Y] }",
        )),
    }
}

/// The `i`-th `[[spring]]` as given (not yet built); `joints` and
/// `earlier` springs hold the names taken.
fn spring(
    e: &Ends,
    i: usize,
    t: &SpringTable,
    joints: &[JointSpec],
    earlier: &[SpringSpec],
) -> Result<SpringSpec, ScenarioError> {
    let ck = e.ck;
    let key = format!("spring[{i}]");
    let name = ck.column_name(&t.name, &key, "joint or spring", |n| {
        joints.iter().any(|o| o.name == n) || earlier.iter().any(|o| o.name == n)
    })?;
    let a = point_end(ck, &t.a, &format!("{key}.a"), e.bodies, e.plates, e.plate)?;
    let b = match (&t.b, &t.at) {
        (Some(b), None) => point_end(ck, b, &format!("{key}.b"), e.bodies, e.plates, e.plate)?,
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
    Ok(SpringSpec { name, a, b, stiffness, damping, length })
}

/// A `[[load]] kind = "body-force"` (MULTIBODY.md).
fn body_load(ck: &Checker, i: usize, l: &LoadSpec, bodies: &[BodyStart]) -> Result<BodyLoad, ScenarioError> {
    let key = format!("load[{i}]");
    let other: Vec<_> =
        load_keys(l).into_iter().filter(|(n, _)| !["body", "force", "torque", "table"].contains(n)).collect();
    ck.forbid(&other, &key, "body-force")?;
    let b = ck.require(&l.body, Some(l.kind.span()), &format!("{key}.body"), "body-force")?;
    let body = body_index(ck, bodies, b, &format!("{key}.body"))?;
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
pub(super) fn point_end(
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
            let index = body_index(ck, bodies, b, &format!("{k}.body"))?;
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

/// The index among `bodies` of the body `b` names (`key`: its key).
fn body_index(ck: &Checker, bodies: &[BodyStart], b: &Spanned<String>, key: &str) -> Result<usize, ScenarioError> {
    bodies
        .iter()
        .position(|o| o.body.name == *b.get_ref())
        .ok_or_else(|| ck.err(Some(b.span()), key, format!("unknown body '{}'", b.get_ref())))
}
