//! Joints as constraint equations `g(z) = 0` on the system's coordinates
//! (MULTIBODY.md), with the reactions read from their multipliers.
//!
//! The system's unknowns are the plates' free coordinates followed by 12
//! per rigid body ([`crate::model::body`]); `z` is their absolute value
//! (reference plus displacement). Every position a joint needs, and most
//! directions, are **affine** in `z`: a plate's material point `r = sum_k N_k q_k`
//! (ANCF: positions are interpolated, not rotated), a body point
//! `x + X_i e_i`, a body vector `a_i e_i`, a ground point or vector (a
//! constant; a plate coordinate held by a support is a constant too). A joint
//! equation is then a difference of two such vectors (coincident points,
//! equal slopes: linear in `z`) or a dot product of two (perpendicular
//! directions: bilinear), so its Jacobian is exact and its Hessian constant
//! ([`Equation`]). A plate's normal is the cross product of its slopes,
//! quadratic: where a joint needs it (a clamp between two plates, a
//! direction out of a plate point's plane) the equations are cubic or
//! quartic polynomials ([`PolyVec`]), still with exact Jacobians and
//! Hessians.
//!
//! The kinds (MULTIBODY.md, "Meaning"):
//! - **spherical** (3): the point of side a and the point of side b coincide;
//! - **revolute** (5): spherical, and the axis fixed in a stays perpendicular
//!   to two directions fixed in b that are perpendicular to it at t = 0;
//! - **fixed** (6): spherical, and `e1_a . f2_b = e2_a . f3_b = e3_a . f1_b = 0`
//!   with `f_i` a's axes at t = 0 carried by b (relative rotation frozen).
//!   At a plate point the frame is `(r_X, r_Y, r_X x r_Y)`: the slopes are
//!   affine, the normal a product of them, so a plate side a takes
//!   `e1_a . f2_b = e1_a . f3_b = e2_a . f3_b = 0` (`e1_a = r_X`,
//!   `e2_a = r_Y`: `r_X` keeps its direction and `r_Y` its plane) and a
//!   plate side b facing a body or the ground the mirror image; a direction
//!   fixed in a plate point out of its plane is quadratic, and the equations
//!   it enters cubic or quartic;
//! - **hinge** (6 per edge node): the node's `R` and its slope along the
//!   edge follow side b (the hinged support, carried by b);
//! - **clamp** (8 per edge node): hinge, and the slope across the edge and
//!   the twist stay perpendicular to b's copy of the plate normal at t = 0:
//!   a body's or the ground's fixed vector, or on a plate edge
//!   `alpha t_b + beta u_b + gamma t_b x u_b` in b's slopes along and across
//!   its edge, with the coefficients that give a's normal at t = 0.

mod affine;
mod layout;
mod polynomial;

use affine::scaled;
pub use affine::{fixed_vector, rate, value, Affine, AffineVec};
pub use layout::{orthonormality, reference, Layout};
use polynomial::{as_affine, direction_dot, poly_cross, poly_dot, poly_sum};
pub use polynomial::{lift, poly_rate, poly_value, Equation, PolyVec};

use crate::math::{cross, dot, sub, Vec3};
use crate::mesh::Edge;
use crate::model::body::RigidBody;

/// One side of a joint, as the model sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Side {
    /// The ground.
    Ground,
    /// A rigid body (its index).
    Body(usize),
    /// Plate `index`'s material point `(X, Y)`.
    PlatePoint(usize, f64, f64),
    /// Plate `index`'s edge.
    PlateEdge(usize, Edge),
}

/// The joint kinds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Points coincide (3 equations).
    Spherical,
    /// Spherical and a common axis (5).
    Revolute,
    /// Relative position and orientation frozen (6).
    Fixed,
    /// A plate edge carried by side b, free to turn about it (6 per node).
    Hinge,
    /// A plate edge carried by side b, its turn frozen too (8 per node).
    Clamp,
}

impl JointKind {
    /// Parse a scenario's `kind`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "spherical" => Some(Self::Spherical),
            "revolute" => Some(Self::Revolute),
            "fixed" => Some(Self::Fixed),
            "hinge" => Some(Self::Hinge),
            "clamp" => Some(Self::Clamp),
            _ => None,
        }
    }

    /// Its name in the scenario.
    pub fn name(self) -> &'static str {
        match self {
            Self::Spherical => "spherical",
            Self::Revolute => "revolute",
            Self::Fixed => "fixed",
            Self::Hinge => "hinge",
            Self::Clamp => "clamp",
        }
    }

    /// `true` for the kinds with an angle (revolute, hinge).
    pub fn has_angle(self) -> bool {
        matches!(self, Self::Revolute | Self::Hinge)
    }
}

/// A joint as given: kind, sides, and the data its kind needs.
#[derive(Clone, Debug, PartialEq)]
pub struct JointSpec {
    /// Its name.
    pub name: String,
    /// Its kind.
    pub kind: JointKind,
    /// Side a.
    pub a: Side,
    /// Side b (`Side::Ground` when left out).
    pub b: Side,
    /// The joint point at t = 0 [m] (spherical, revolute, fixed with a body
    /// or ground side).
    pub at: Option<Vec3>,
    /// The revolute axis at t = 0.
    pub axis: Option<Vec3>,
    /// A torsion spring and damper about the axis (revolute, hinge).
    pub spring: Option<TorsionSpring>,
    /// A prescribed angle (revolute).
    pub drive: Option<DriveLaw>,
}

/// A drive's law: the revolute angle `theta_d(t)` [rad] (MULTIBODY.md).
#[derive(Clone, Debug, PartialEq)]
pub enum DriveLaw {
    /// `w t`.
    ConstantRate {
        /// `w` [rad/s]
        rate: f64,
    },
    /// Simo & Vu-Quoc (1986): `(w/T)(t^2/2 + (T/2pi)^2 (cos(2 pi t/T) - 1))`
    /// for `t <= T`, `w (t - T/2)` after.
    SpinUp {
        /// `w` [rad/s]
        rate: f64,
        /// `T` [s]
        ramp: f64,
    },
    /// `A sin(2 pi f t)`.
    Harmonic {
        /// `A` [rad]
        amplitude: f64,
        /// `f` [Hz]
        frequency: f64,
    },
    /// Linear between the rows `(t, angle)`, the last value held.
    Table(super::table::TimeTable),
}

impl DriveLaw {
    /// `(theta, theta', theta'')` at `t`.
    pub fn at(&self, t: f64) -> (f64, f64, f64) {
        use std::f64::consts::TAU;
        match self {
            Self::ConstantRate { rate } => (rate * t, *rate, 0.0),
            Self::SpinUp { rate, ramp } => {
                let (w, big_t) = (*rate, *ramp);
                if t <= big_t {
                    let k = TAU / big_t;
                    (
                        w / big_t * (0.5 * t * t + ((k * t).cos() - 1.0) / (k * k)),
                        w / big_t * (t - (k * t).sin() / k),
                        w / big_t * (1.0 - (k * t).cos()),
                    )
                } else {
                    (w * (t - 0.5 * big_t), w, 0.0)
                }
            }
            Self::Harmonic { amplitude, frequency } => {
                let k = TAU * frequency;
                (amplitude * (k * t).sin(), amplitude * k * (k * t).cos(), -amplitude * k * k * (k * t).sin())
            }
            Self::Table(table) => {
                let (angle, slope) = table.at(t, 0);
                (angle, slope, 0.0)
            }
        }
    }
}

/// A torsion spring and damper on a revolute or hinge: the moment about
/// the axis on side a (its opposite on b) is
/// `tau = -stiffness (theta - angle0) - damping theta'`, applied as the
/// generalized force `tau d theta / dz` (virtual work `tau d theta`), with
/// the potential `stiffness (theta - angle0)^2 / 2`. `theta` is the joint's
/// angle ([`Joint::angle`]), in `(-pi, pi]`: a spring is meant for turns of
/// less than half a revolution from the start.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TorsionSpring {
    /// [N m / rad]
    pub stiffness: f64,
    /// [N m s / rad]
    pub damping: f64,
    /// Unstressed angle [rad]; `None`, the angle at t = 0 (which
    /// [`Joint::new`] puts in).
    pub angle0: Option<f64>,
}

impl TorsionSpring {
    /// The unstressed angle [rad] (0 until [`Joint::new`] resolves it).
    pub fn rest(&self) -> f64 {
        self.angle0.unwrap_or(0.0)
    }

    /// The spring's turn from rest at the angle `theta` [rad], taken within
    /// `(-pi, pi]` (the angle itself jumps by a turn where it passes +-pi,
    /// as a hinge between plates folded onto each other can).
    pub fn deflection(&self, theta: f64) -> f64 {
        use std::f64::consts::{PI, TAU};
        let d = theta - self.rest();
        d - TAU * ((d - PI) / TAU).ceil()
    }
}

/// A joint built into equations.
#[derive(Clone, Debug)]
pub struct Joint {
    /// As given.
    pub spec: JointSpec,
    /// Its equations.
    pub equations: Vec<Equation>,
    /// The point (affine in `z`) about which its reaction moment is given:
    /// side a's joint point, or the midpoint of a's edge.
    pub reaction_point: AffineVec,
    /// Side a's nodal vectors and body vectors: `(vector, is a position)`,
    /// each with the system indices of its components (`None`: held).
    pub a_blocks: Vec<(AffineVec, bool, [Option<usize>; 3])>,
    /// A driven revolute: `u . q` and `u . p` (`u` fixed in a; `p` fixed in
    /// b, equal to `u` at t = 0; `q = n x p`, `n` the axis): the drive's
    /// equation at `t` is `cos theta_d (u . q) - sin theta_d (u . p) = 0`,
    /// that is `|u| sin(theta - theta_d) = 0`, bilinear with time-dependent
    /// coefficients. It is the joint's last equation.
    pub drive: Option<(Equation, Equation)>,
    /// What [`Joint::angle`] reads: for a revolute, a direction fixed in a,
    /// one fixed in b (equal at t = 0) and the axis in b, weight 1; for a
    /// hinge, the same at every edge node, with the trapezoid weights along
    /// the edge (the angle is their mean, so that a torsion spring acts
    /// along the whole edge, not on one node). Empty for the other kinds.
    pub angle_vectors: Vec<AngleVectors>,
}

/// The branch of the first node's angle: the others are taken within pi of
/// it, so that the mean of a hinge's angles has no jump where they straddle
/// +-pi.
#[derive(Default)]
struct Branch(Option<f64>);

impl Branch {
    /// `theta` [rad] shifted by whole turns to within pi of the first.
    fn continued(&mut self, theta: f64) -> f64 {
        use std::f64::consts::TAU;
        match self.0 {
            None => {
                self.0 = Some(theta);
                theta
            }
            Some(first) => theta + TAU * ((first - theta) / TAU).round(),
        }
    }
}

/// `(u, p, n)` and a weight: one term of a joint's angle ([`Joint::angle`]).
#[derive(Clone, Debug)]
pub struct AngleVectors {
    /// Fixed in side a.
    pub u: PolyVec,
    /// Fixed in side b.
    pub p: PolyVec,
    /// The axis.
    pub n: PolyVec,
    /// Its share of the angle.
    pub weight: f64,
}

/// Why a joint cannot be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum JointError {
    /// An edge-to-edge joint names the same plate twice.
    #[error("an edge-to-edge joint joins two different plates")]
    SamePlate,
    /// The two edges of an edge-to-edge joint differ in length or node count.
    #[error(
        "the edges must have the same length and node count: {length_a} m with {nodes_a} nodes against \
         {length_b} m with {nodes_b} nodes"
    )]
    EdgesDiffer {
        /// Side a's edge length [m].
        length_a: f64,
        /// Side a's edge node count.
        nodes_a: usize,
        /// Side b's edge length [m].
        length_b: f64,
        /// Side b's edge node count.
        nodes_b: usize,
    },
    /// The edges' nodes do not coincide at t = 0, in either order.
    #[error("the edges do not meet at t = 0: their nodes are {gap:.3e} m apart, matched by position")]
    EdgesApart {
        /// The largest distance between matched nodes [m], the better order.
        gap: f64,
    },
    /// A ground side without `at`.
    #[error("`at` is needed to place the joint on the ground")]
    GroundNeedsAt,
    /// A body side without `at`.
    #[error("`at` is needed to place the joint on a body")]
    BodyNeedsAt,
    /// A plate point outside its plate.
    #[error("the point [{x}, {y}] is off the plate")]
    OffPlate {
        /// `X` [m]
        x: f64,
        /// `Y` [m]
        y: f64,
    },
    /// A plate edge as a side of a point kind (spherical, revolute, fixed).
    #[error("a {} joint takes points or bodies, not an edge", .0.name())]
    EdgeOfPointKind(JointKind),
    /// A drive on a kind other than revolute.
    #[error("a drive prescribes the angle of a revolute joint, not of a {} joint", .0.name())]
    DriveOnKind(JointKind),
    /// The two sides' points are apart at t = 0.
    #[error("the sides of the joint do not meet at t = 0: they are {gap:.3e} m apart")]
    SidesApart {
        /// Their distance [m].
        gap: f64,
    },
    /// A revolute without `axis`.
    #[error("`axis` is needed by a revolute joint")]
    MissingAxis,
    /// A zero `axis`.
    #[error("`axis` must not be zero")]
    ZeroAxis,
    /// A revolute between two plate points, its axis oblique to both plates
    /// (its equations would be quartic).
    #[error(
        "a revolute between two plate points needs its axis in the plane of, or normal to, one of them; with an \
         axis oblique to both, put a body between"
    )]
    ObliqueAxis,
    /// Side a of a hinge or clamp is not a plate edge.
    #[error("side a of a {} joint must be a plate edge, {{ plate, edge }}", .0.name())]
    SideANotEdge(JointKind),
    /// Side b of a hinge or clamp is a plate point.
    #[error("side b of a {} joint must be a body, the ground or another plate's edge", .0.name())]
    SideBPoint(JointKind),
}

/// Two unit vectors perpendicular to `n` and to each other.
fn perpendiculars(n: &Vec3) -> (Vec3, Vec3) {
    let t = if n[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    let p = crate::math::normalized(&cross(n, &t)).expect("n is not along t");
    (p, cross(n, &p))
}

/// The body components of the global vector `v` for body `b` at t = 0.
fn in_body(body: &RigidBody, v: &Vec3) -> Vec3 {
    std::array::from_fn(|i| dot(&RigidBody::axis(&body.q0, i), v))
}

/// The nodal slots of an edge: the slope along it and the slope across it.
fn edge_slots(edge: Edge) -> (usize, usize) {
    if edge.runs_along_y() {
        (2, 1)
    } else {
        (1, 2)
    }
}

/// The sign that turns an edge's slope across it into the direction
/// pointing into the plate (`+` on `x0`, `y0`).
fn inward(edge: Edge) -> f64 {
    if matches!(edge, Edge::X0 | Edge::Y0) {
        1.0
    } else {
        -1.0
    }
}

/// For an edge-to-edge hinge or clamp: plate `b`'s edge node at each node of plate
/// `a`'s edge, matched by position at `z0`, and the sign of b's slope along
/// its edge against a's (`-1` where the edges run opposite ways). The edges
/// must have the same length and node count and meet node for node.
fn edge_partners(
    layout: &Layout,
    z0: &[f64],
    (pa, ea): (usize, Edge),
    (pb, eb): (usize, Edge),
) -> Result<(Vec<usize>, f64), JointError> {
    if pa == pb {
        return Err(JointError::SamePlate);
    }
    let (ma, mb) = (&layout.plates[pa].mesh, &layout.plates[pb].mesh);
    let length = |m: &crate::mesh::Mesh, e: Edge| if e.runs_along_y() { m.ly } else { m.lx };
    let (la, lb) = (length(ma, ea), length(mb, eb));
    let (na, nb) = (ma.edge_nodes(ea), mb.edge_nodes(eb));
    if na.len() != nb.len() || (la - lb).abs() > 1e-9 * la.max(lb) {
        return Err(JointError::EdgesDiffer { length_a: la, nodes_a: na.len(), length_b: lb, nodes_b: nb.len() });
    }
    let at = |p: usize, n: usize| value(&layout.node_vector(p, n, 0), z0);
    let gap = |order: &mut dyn Iterator<Item = &usize>| {
        na.iter().zip(order).map(|(&i, &j)| crate::math::norm(&sub(&at(pa, i), &at(pb, j)))).fold(0.0, f64::max)
    };
    let (same, reversed) = (gap(&mut nb.iter()), gap(&mut nb.iter().rev()));
    let tol = 1e-9 * la.max(1.0);
    if same <= tol {
        Ok((nb, 1.0))
    } else if reversed <= tol {
        Ok((nb.into_iter().rev().collect(), -1.0))
    } else {
        Err(JointError::EdgesApart { gap: same.min(reversed) })
    }
}

/// The two clamp equations at one node of an edge-to-edge clamp, beyond the
/// hinge's: side a's slope across the edge `u` and twist `w`; side b's slope
/// along the edge `t_b` (the hinge makes it a's), across it `u_b`, and its
/// twist `w_b` (both derivatives along a's edge); `n0` a's normal at t = 0.
///
/// b's copy of `n0` is `n_b = alpha t_b + beta u_b + gamma t_b x u_b`, the
/// coefficients solved at t = 0 (`n_b = n0` there). The first equation is
/// the body clamp's `u . n_b = 0`: a does not turn about the edge relative
/// to b at the node. The second keeps that along the edge: its derivative
/// along the edge, `w . n_b + u . n_b' = 0`, with
/// `n_b' ~ beta w_b + gamma t_b x w_b` (the terms in b's curvature along
/// the edge, which multiply `alpha` or `u . (u_b x ...)` and vanish with the
/// plates' in-plane shear at the edge, are left out: the second derivative
/// along an edge is not a nodal coordinate). Against a body the second
/// equation is `w . n_b = 0` (a rigid copy does not twist); between plates
/// the literal `w . n_b = 0` would hold a's twist at zero while b's is free,
/// leaving the turn free between the nodes: measured on a cantilever spliced
/// at mid-length, that made it 1.0, 1.6 and 1.9 % softer than the whole plate
/// on 6, 12 and 24 elements per half, growing with refinement. Both
/// equations are cubic.
fn plate_clamp(
    n0: &Vec3,
    z0: &[f64],
    (u, w): (&AffineVec, &AffineVec),
    (tb, ub, wb): (&AffineVec, &AffineVec, &AffineVec),
) -> [Equation; 2] {
    let (t0, u0) = (value(tb, z0), value(ub, z0));
    let w0 = cross(&t0, &u0);
    let det = dot(&t0, &cross(&u0, &w0));
    let (alpha, beta, gamma) =
        (dot(n0, &cross(&u0, &w0)) / det, dot(&t0, &cross(n0, &w0)) / det, dot(&t0, &cross(&u0, n0)) / det);
    let (tb, ub, wb) = (lift(tb), lift(ub), lift(wb));
    let nb = poly_sum(&[(alpha, &tb), (beta, &ub), (gamma, &poly_cross(&tb, &ub))]);
    let nb_rate = poly_sum(&[(beta, &wb), (gamma, &poly_cross(&tb, &wb))]);
    let (u, w) = (lift(u), lift(w));
    [poly_dot(&u, &nb), Equation::combine(1.0, &poly_dot(&w, &nb), 1.0, &poly_dot(&u, &nb_rate))]
}

impl Joint {
    /// Build the equations of `spec` on `layout`, with the bodies at t = 0.
    pub fn new(spec: JointSpec, layout: &Layout, bodies: &[RigidBody]) -> Result<Self, JointError> {
        let z0 = reference(layout, bodies);
        // Side a's blocks, for the reactions.
        let blocks = |side: Side| -> Vec<(AffineVec, bool, [Option<usize>; 3])> {
            match side {
                Side::Body(b) => {
                    let base = layout.body(b);
                    (0..4)
                        .map(|k| {
                            let idx = std::array::from_fn(|c| Some(base + 3 * k + c));
                            let v =
                                std::array::from_fn(|c| Affine { terms: vec![(base + 3 * k + c, 1.0)], constant: 0.0 });
                            (v, k == 0, idx)
                        })
                        .collect()
                }
                Side::PlatePoint(p, ..) | Side::PlateEdge(p, _) => (0..layout.plates[p].mesh.n_nodes())
                    .flat_map(|n| (0..4).map(move |s| (n, s)))
                    .map(|(n, s)| {
                        let base = layout.plates[p].coords.start + 12 * n + 3 * s;
                        let idx = std::array::from_fn(|c| layout.dofs.full_to_free[base + c]);
                        (layout.node_vector(p, n, s), s == 0, idx)
                    })
                    .filter(|(_, _, idx)| idx.iter().any(Option::is_some))
                    .collect(),
                Side::Ground => Vec::new(),
            }
        };
        // A side's point for the at-kinds.
        let point_of = |side: Side, at: Option<Vec3>| -> Result<AffineVec, JointError> {
            match side {
                Side::Ground => at.map(|p| fixed_vector(&p)).ok_or(JointError::GroundNeedsAt),
                Side::Body(b) => {
                    let p = at.ok_or(JointError::BodyNeedsAt)?;
                    let x = in_body(&bodies[b], &sub(&p, &RigidBody::center(&bodies[b].q0)));
                    Ok(layout.body_point(b, &x))
                }
                Side::PlatePoint(p, x, y) => layout.plate_point(p, x, y).ok_or(JointError::OffPlate { x, y }),
                Side::PlateEdge(..) => Err(JointError::EdgeOfPointKind(spec.kind)),
            }
        };
        // A direction fixed in a side (global `v` at t = 0). At a plate
        // point `alpha r_X + beta r_Y + gamma r_X x r_Y`: affine in the
        // coordinates in the plate's plane, quadratic out of it.
        let placement_of = |side: Side| match side {
            Side::PlatePoint(p, ..) | Side::PlateEdge(p, _) => layout.plates[p].mesh.placement,
            _ => crate::mesh::Placement::identity(),
        };
        let direction_of = |side: Side, v: &Vec3| -> Result<PolyVec, JointError> {
            match side {
                Side::Ground => Ok(lift(&fixed_vector(v))),
                Side::Body(b) => Ok(lift(&layout.body_vector(b, &in_body(&bodies[b], v)))),
                Side::PlatePoint(p, x, y) => {
                    let placement = placement_of(side);
                    let (alpha, beta, gamma) =
                        (dot(v, &placement.e1), dot(v, &placement.e2), dot(v, &placement.normal()));
                    let off = JointError::OffPlate { x, y };
                    let rx = layout.plate_field(p, x, y, crate::element::D_X).ok_or(off.clone())?;
                    let ry = layout.plate_field(p, x, y, crate::element::D_Y).ok_or(off.clone())?;
                    let in_plane = lift(&std::array::from_fn(|c| {
                        let mut a = Affine::default();
                        a.add_scaled(alpha, &rx[c]);
                        a.add_scaled(beta, &ry[c]);
                        a
                    }));
                    // (A direction in the plane to round-off stays affine.)
                    if gamma.abs() <= 1e-14 * crate::math::norm(v) {
                        return Ok(in_plane);
                    }
                    Ok(poly_sum(&[(1.0, &in_plane), (gamma, &poly_cross(&lift(&rx), &lift(&ry)))]))
                }
                Side::PlateEdge(..) => Err(JointError::EdgeOfPointKind(spec.kind)),
            }
        };
        let mut equations = Vec::new();
        let mut angle_vectors = Vec::new();
        let mut drive = None;
        if spec.drive.is_some() && spec.kind != JointKind::Revolute {
            return Err(JointError::DriveOnKind(spec.kind));
        }
        let reaction_point;
        match spec.kind {
            JointKind::Spherical | JointKind::Revolute | JointKind::Fixed => {
                let (pa, pb) = (point_of(spec.a, spec.at)?, point_of(spec.b, spec.at)?);
                let gap = crate::math::norm(&sub(&value(&pa, &z0), &value(&pb, &z0)));
                let size = [spec.a, spec.b]
                    .iter()
                    .filter_map(|s| match s {
                        Side::PlatePoint(p, ..) => Some(layout.plates[*p].mesh.lx.max(layout.plates[*p].mesh.ly)),
                        _ => None,
                    })
                    .fold(0.0, f64::max);
                if gap > 1e-9 * size.max(1.0) {
                    return Err(JointError::SidesApart { gap });
                }
                for c in 0..3 {
                    equations.push(Equation { length: true, ..Equation::difference(&pa[c], &pb[c]) });
                }
                if spec.kind == JointKind::Revolute {
                    let axis = spec.axis.ok_or(JointError::MissingAxis)?;
                    let axis = crate::math::normalized(&axis).ok_or(JointError::ZeroAxis)?;
                    // On a plate point side a, the first perpendicular is
                    // taken in the plate's plane (its direction is affine
                    // there, which keeps the equations' degree low).
                    let (p1, p2) = match spec.a {
                        Side::PlatePoint(..) => {
                            match crate::math::normalized(&cross(&placement_of(spec.a).normal(), &axis)) {
                                Some(p1) => (p1, cross(&axis, &p1)),
                                None => perpendiculars(&axis),
                            }
                        }
                        _ => perpendiculars(&axis),
                    };
                    let on_a = direction_of(spec.a, &axis)?;
                    let (b1, b2) = (direction_of(spec.b, &p1)?, direction_of(spec.b, &p2)?);
                    // The axis fixed in a perpendicular to two directions
                    // fixed in b, or (the same constraint) the axis fixed in
                    // b perpendicular to two fixed in a, whichever keeps the
                    // degree at 3: a product of two plate normals (4) would
                    // run to some 1e5 monomials, seconds per Newton iteration.
                    let quartic = |u: &PolyVec, v: &PolyVec, w: &PolyVec| {
                        as_affine(u).is_none() && (as_affine(v).is_none() || as_affine(w).is_none())
                    };
                    if quartic(&on_a, &b1, &b2) {
                        let on_b = direction_of(spec.b, &axis)?;
                        let (a1, a2) = (direction_of(spec.a, &p1)?, direction_of(spec.a, &p2)?);
                        if quartic(&on_b, &a1, &a2) {
                            return Err(JointError::ObliqueAxis);
                        }
                        equations.push(direction_dot(&on_b, &a1));
                        equations.push(direction_dot(&on_b, &a2));
                    } else {
                        equations.push(direction_dot(&on_a, &b1));
                        equations.push(direction_dot(&on_a, &b2));
                    }
                    let (u, p, n) = (direction_of(spec.a, &p1)?, b1.clone(), direction_of(spec.b, &axis)?);
                    angle_vectors = vec![AngleVectors { u, p, n, weight: 1.0 }];
                    if spec.drive.is_some() {
                        let u = direction_of(spec.a, &p1)?;
                        // q = n x p = axis x p1 = p2 (right-handed perpendiculars).
                        let (uq, up) = (direction_dot(&u, &b2), direction_dot(&u, &b1));
                        equations.push(uq.clone());
                        drive = Some((uq, up));
                    }
                }
                if spec.kind == JointKind::Fixed {
                    // The frame: the global axes, or the plate's (e1, e2, n)
                    // where a side is a plate point (side a's when both are).
                    // `a_i . b_j = 0` for three pairs freezes the relative
                    // rotation; a plate point's side a takes no normal (its
                    // slopes are affine, the normal a product of them), nor
                    // a plate point's side b when side a is not a plate.
                    let plate_a = matches!(spec.a, Side::PlatePoint(..));
                    let plate_b = matches!(spec.b, Side::PlatePoint(..));
                    let e: [Vec3; 3] = if plate_a || plate_b {
                        let placement = placement_of(if plate_a { spec.a } else { spec.b });
                        [placement.e1, placement.e2, placement.normal()]
                    } else {
                        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
                    };
                    let pairs = if plate_a {
                        [(0, 1), (0, 2), (1, 2)]
                    } else if plate_b {
                        [(1, 0), (2, 0), (2, 1)]
                    } else {
                        [(0, 1), (1, 2), (2, 0)]
                    };
                    for (i, j) in pairs {
                        equations.push(direction_dot(&direction_of(spec.a, &e[i])?, &direction_of(spec.b, &e[j])?));
                    }
                }
                reaction_point = pa;
            }
            JointKind::Hinge | JointKind::Clamp => {
                let Side::PlateEdge(pa, edge) = spec.a else {
                    return Err(JointError::SideANotEdge(spec.kind));
                };
                let (along, across) = edge_slots(edge);
                let mesh = &layout.plates[pa].mesh;
                let nodes = mesh.edge_nodes(edge);
                // The plate normal at t = 0, for the clamp.
                let n0 = mesh.placement.normal();
                // Edge to edge: side b's node at each of a's, and the sign
                // of b's slope along its edge against a's.
                let partner = match spec.b {
                    Side::PlateEdge(pb, eb) => Some((pb, eb, edge_partners(layout, &z0, (pa, edge), (pb, eb))?)),
                    Side::PlatePoint(..) => return Err(JointError::SideBPoint(spec.kind)),
                    _ => None,
                };
                for (k, &node) in nodes.iter().enumerate() {
                    let r = layout.node_vector(pa, node, 0);
                    let t = layout.node_vector(pa, node, along);
                    let (r0, t0) = (value(&r, &z0), value(&t, &z0));
                    let (rb, tb) = match (spec.b, &partner) {
                        (_, Some((pb, eb, (matched, sign)))) => (
                            layout.node_vector(*pb, matched[k], 0),
                            scaled(*sign, &layout.node_vector(*pb, matched[k], edge_slots(*eb).0)),
                        ),
                        (Side::Body(b), _) => {
                            let x = in_body(&bodies[b], &sub(&r0, &RigidBody::center(&bodies[b].q0)));
                            (layout.body_point(b, &x), layout.body_vector(b, &in_body(&bodies[b], &t0)))
                        }
                        _ => (fixed_vector(&r0), fixed_vector(&t0)),
                    };
                    for c in 0..3 {
                        equations.push(Equation { length: true, ..Equation::difference(&r[c], &rb[c]) });
                    }
                    for c in 0..3 {
                        equations.push(Equation::difference(&t[c], &tb[c]));
                    }
                    if spec.kind == JointKind::Clamp {
                        let (u, w) = (layout.node_vector(pa, node, across), layout.node_vector(pa, node, 3));
                        match (spec.b, &partner) {
                            (_, Some((pb, eb, (matched, sign)))) => {
                                let ub = layout.node_vector(*pb, matched[k], edge_slots(*eb).1);
                                let wb = scaled(*sign, &layout.node_vector(*pb, matched[k], 3));
                                equations.extend(plate_clamp(&n0, &z0, (&u, &w), (&tb, &ub, &wb)));
                            }
                            (Side::Body(b), _) => {
                                let nb = layout.body_vector(b, &in_body(&bodies[b], &n0));
                                equations.extend([Equation::dot(&u, &nb), Equation::dot(&w, &nb)]);
                            }
                            _ => {
                                let nb = fixed_vector(&n0);
                                equations.extend([Equation::dot(&u, &nb), Equation::dot(&w, &nb)]);
                            }
                        }
                    }
                }
                if spec.kind == JointKind::Hinge {
                    let last = nodes.len() - 1;
                    for (k, &node) in nodes.iter().enumerate() {
                        let weight = if k == 0 || k == last { 0.5 } else { 1.0 } / last as f64;
                        let (u, p, n) = match &partner {
                            // Between plates (MULTIBODY.md): about a's edge
                            // tangent, from the direction out of b across its
                            // edge to the direction into a.
                            Some((pb, eb, (matched, _))) => (
                                scaled(inward(edge), &layout.node_vector(pa, node, across)),
                                scaled(-inward(*eb), &layout.node_vector(*pb, matched[k], edge_slots(*eb).1)),
                                layout.node_vector(pa, node, along),
                            ),
                            // To a body or the ground: the slope across the
                            // edge against b's copy of it at t = 0, about b's
                            // copy of the slope along it.
                            None => {
                                let (c0, t0) = (
                                    value(&layout.node_vector(pa, node, across), &z0),
                                    value(&layout.node_vector(pa, node, along), &z0),
                                );
                                let carried = |v: &Vec3| match spec.b {
                                    Side::Body(b) => layout.body_vector(b, &in_body(&bodies[b], v)),
                                    _ => fixed_vector(v),
                                };
                                (layout.node_vector(pa, node, across), carried(&c0), carried(&t0))
                            }
                        };
                        angle_vectors.push(AngleVectors { u: lift(&u), p: lift(&p), n: lift(&n), weight });
                    }
                }
                // Reactions about the edge midpoint.
                let (x0, y0) = mesh.node_material(nodes[0]);
                let (x1, y1) = mesh.node_material(nodes[nodes.len() - 1]);
                reaction_point = layout
                    .plate_point(pa, 0.5 * (x0 + x1), 0.5 * (y0 + y1))
                    .expect("the midpoint of an edge is on the plate");
            }
        }
        // Drop equations that hold trivially (both sides held by supports).
        equations.retain(|e| !(e.linear.iter().all(|t| t.1 == 0.0) && e.is_linear()) || e.constant.abs() > 1e-12);
        let mut joint = Self { a_blocks: blocks(spec.a), spec, equations, reaction_point, drive, angle_vectors };
        // A spring's unstressed angle defaults to the angle at t = 0.
        let start = joint.angle(&z0, &vec![0.0; z0.len()]).map_or(0.0, |a| a.0);
        if let Some(sp) = &mut joint.spec.spring {
            sp.angle0.get_or_insert(start);
        }
        Ok(joint)
    }

    /// The angle of a revolute or hinge [rad] and its rate [rad/s] at
    /// `(z, z')`: with `u` fixed in a, `p` fixed in b and the axis `n`,
    /// `theta = atan2(n . (p x u), p . u)` in `(-pi, pi]` (right-handed
    /// about the axis, a relative to b), or for a hinge the weighted mean
    /// of that at its edge nodes ([`Joint::angle_vectors`]), each within pi
    /// of the first node's. `None` for other kinds.
    pub fn angle(&self, z: &[f64], zdot: &[f64]) -> Option<(f64, f64)> {
        if self.angle_vectors.is_empty() {
            return None;
        }
        let (mut theta, mut theta_rate) = (0.0, 0.0);
        let mut first = Branch::default();
        for AngleVectors { u, p, n, weight } in &self.angle_vectors {
            let (uv, pv, nv) = (poly_value(u, z), poly_value(p, z), poly_value(n, z));
            let (ud, pd, nd) = (poly_rate(u, z, zdot), poly_rate(p, z, zdot), poly_rate(n, z, zdot));
            let pu = cross(&pv, &uv);
            let s = dot(&nv, &pu);
            let c = dot(&pv, &uv);
            let sd = dot(&nd, &pu) + dot(&nv, &cross(&pd, &uv)) + dot(&nv, &cross(&pv, &ud));
            let cd = dot(&pd, &uv) + dot(&pv, &ud);
            let r2 = s * s + c * c;
            theta += weight * first.continued(s.atan2(c));
            theta_rate += weight * if r2 > 0.0 { (c * sd - s * cd) / r2 } else { 0.0 };
        }
        Some((theta, theta_rate))
    }

    /// The drive's equation at `t`, `cos theta_d (u . q) - sin theta_d (u . p)`.
    pub fn drive_equation(&self, t: f64) -> Option<Equation> {
        let (uq, up) = self.drive.as_ref()?;
        let (theta, _, _) = self.spec.drive.as_ref()?.at(t);
        Some(Equation::combine(theta.cos(), uq, -theta.sin(), up))
    }

    /// The drive equation's explicit time derivatives at `(z, z', t)`:
    /// `g_t = -theta_d' (s (u.q) + c (u.p))` and the part of `g''` that is
    /// not `G z'' + z'^T H z'`:
    /// `2 theta_d' (-s grad(u.q) - c grad(u.p)) . z' + theta_d'' (-s (u.q) - c (u.p)) - theta_d'^2 g`.
    pub fn drive_rates(&self, z: &[f64], zdot: &[f64], t: f64) -> Option<(f64, f64)> {
        let (uq, up) = self.drive.as_ref()?;
        let (theta, rate, accel) = self.spec.drive.as_ref()?.at(t);
        let (s, c) = theta.sin_cos();
        let (eq, ep) = (uq.value(z), up.value(z));
        let slope = |e: &Equation| {
            let mut g = Vec::new();
            e.gradient(z, &mut g);
            g.iter().map(|&(i, v)| v * zdot[i]).sum::<f64>()
        };
        let g = c * eq - s * ep;
        let g_t = -rate * (s * eq + c * ep);
        let extra = 2.0 * rate * (-s * slope(uq) - c * slope(up)) + accel * (-s * eq - c * ep) - rate * rate * g;
        Some((g_t, extra))
    }

    /// The torque about the axis that the drive exerts on side a [N m], for
    /// its multiplier `lambda` at `(z, t)`: the constraint force `-G^T lambda`
    /// does the virtual work `-lambda |u| cos(theta - theta_d) d theta`.
    pub fn drive_torque(&self, z: &[f64], lambda: f64, t: f64) -> Option<f64> {
        let (uq, up) = self.drive.as_ref()?;
        let (theta, _, _) = self.spec.drive.as_ref()?.at(t);
        let (s, c) = theta.sin_cos();
        // d g / d theta = |u| cos(theta - theta_d) = c (u.p) + s (u.q).
        Some(-lambda * (c * up.value(z) + s * uq.value(z)))
    }

    /// `d theta / dz` at `z` (see [`Joint::angle`]), appended to `out` as
    /// `(i, value)` pairs (indices may repeat), with `theta`. `None` for
    /// joints without an angle.
    pub fn angle_gradient(&self, z: &[f64], out: &mut Vec<(usize, f64)>) -> Option<f64> {
        if self.angle_vectors.is_empty() {
            return None;
        }
        let mut theta = 0.0;
        let mut first = Branch::default();
        for AngleVectors { u, p, n, weight } in &self.angle_vectors {
            let (uv, pv, nv) = (poly_value(u, z), poly_value(p, z), poly_value(n, z));
            let s = dot(&nv, &cross(&pv, &uv));
            let c = dot(&pv, &uv);
            let r2 = s * s + c * c;
            if r2 <= 0.0 {
                continue;
            }
            theta += weight * first.continued(s.atan2(c));
            // s = n . (p x u): ds/du = n x p, ds/dp = u x n, ds/dn = p x u;
            // c = p . u: dc/du = p, dc/dp = u.
            let (su, sp, sn) = (cross(&nv, &pv), cross(&uv, &nv), cross(&pv, &uv));
            let mut grad = Vec::new();
            let mut push = |v: &PolyVec, dsv: &Vec3, dcv: &Vec3| {
                for k in 0..3 {
                    let d = weight * (c * dsv[k] - s * dcv[k]) / r2;
                    grad.clear();
                    v[k].gradient(z, &mut grad);
                    out.extend(grad.iter().map(|&(i, g)| (i, d * g)));
                }
            };
            push(u, &su, &pv);
            push(p, &sp, &uv);
            push(n, &sn, &[0.0; 3]);
        }
        Some(theta)
    }

    /// The spring and damper moment about the axis at `(z, z')` [N m]
    /// (0 without a spring).
    pub fn spring_moment(&self, z: &[f64], zdot: &[f64]) -> f64 {
        match (self.spec.spring, self.angle(z, zdot)) {
            (Some(sp), Some((theta, rate))) => -sp.stiffness * sp.deflection(theta) - sp.damping * rate,
            _ => 0.0,
        }
    }

    /// The force and moment (about [`Joint::reaction_point`]) that side b
    /// exerts on side a, for the joint's multipliers `lambda` (equations of
    /// motion `M z'' = f - G^T lambda`).
    pub fn reaction(&self, z: &[f64], lambda: &[f64]) -> (Vec3, Vec3) {
        // The generalized constraint force on side a's coordinates.
        let mut q: std::collections::HashMap<usize, f64> = std::collections::HashMap::new();
        let mut grad = Vec::new();
        for (e, l) in self.equations.iter().zip(lambda) {
            grad.clear();
            e.gradient(z, &mut grad);
            for &(i, g) in &grad {
                *q.entry(i).or_insert(0.0) -= g * l;
            }
        }
        let p = value(&self.reaction_point, z);
        let (mut f, mut m) = ([0.0; 3], [0.0; 3]);
        for (v, is_position, idx) in &self.a_blocks {
            let qv: Vec3 = std::array::from_fn(|c| idx[c].and_then(|i| q.get(&i).copied()).unwrap_or(0.0));
            if qv == [0.0; 3] {
                continue;
            }
            let vv = value(v, z);
            let arm = if *is_position {
                for c in 0..3 {
                    f[c] += qv[c];
                }
                sub(&vv, &p)
            } else {
                vv
            };
            let mc = cross(&arm, &qv);
            for c in 0..3 {
                m[c] += mc[c];
            }
        }
        (f, m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{normalized, rotation};
    use crate::mesh::{Mesh, Placement};
    use crate::model::body::inertia_tensor;

    fn finite_difference_check(e: &Equation, z: &[f64]) {
        let mut g = Vec::new();
        e.gradient(z, &mut g);
        let mut dense = vec![0.0; z.len()];
        for (i, v) in g {
            dense[i] += v;
        }
        for i in 0..z.len() {
            let h = 1e-6;
            let (mut zp, mut zm) = (z.to_vec(), z.to_vec());
            zp[i] += h;
            zm[i] -= h;
            let fd = (e.value(&zp) - e.value(&zm)) / (2.0 * h);
            assert!((fd - dense[i]).abs() < 1e-8, "coordinate {i}: {fd} vs {}", dense[i]);
        }
    }

    /// The gradient, Hessian and curvature of `e` at `z` against central
    /// differences (along a fixed direction for the last two).
    fn second_derivatives_check(e: &Equation, z: &[f64]) {
        finite_difference_check(e, z);
        let v: Vec<f64> = (0..z.len()).map(|i| ((i as f64) * 0.73).cos()).collect();
        let mut hess = Vec::new();
        e.hessian_entries(z, 1.0, &mut hess);
        let mut hv = vec![0.0; z.len()];
        for (r, c, h) in hess {
            hv[r] += h * v[c];
        }
        let h = 1e-6;
        let grad_at = |s: f64| {
            let zs: Vec<f64> = z.iter().zip(&v).map(|(a, b)| a + s * b).collect();
            let mut g = Vec::new();
            e.gradient(&zs, &mut g);
            let mut d = vec![0.0; z.len()];
            for (i, gi) in g {
                d[i] += gi;
            }
            d
        };
        let (gp, gm) = (grad_at(h), grad_at(-h));
        for i in 0..z.len() {
            let fd = (gp[i] - gm[i]) / (2.0 * h);
            assert!((fd - hv[i]).abs() < 1e-7, "Hessian row {i}: {fd} against {}", hv[i]);
        }
        let g2 = |s: f64| e.value(&z.iter().zip(&v).map(|(a, b)| a + s * b).collect::<Vec<_>>());
        let fd = (g2(1e-4) - 2.0 * g2(0.0) + g2(-1e-4)) / 1e-8;
        assert!((fd - e.curvature(z, &v)).abs() < 1e-5, "curvature {fd} against {}", e.curvature(z, &v));
    }

    #[test]
    fn joint_equations_hold_at_the_start_and_their_gradients_are_exact() {
        let model = crate::model::testing::steel_plate(Mesh::new(0.3, 0.2, 3, 2, Placement::identity()), vec![]);
        let layout = model.layout();
        let r = rotation(&normalized(&[0.3, 0.4, 0.5]).expect("axis"), 0.6);
        let body =
            RigidBody::new("hub", 2.0, inertia_tensor(&[0.1, 0.2, 0.25]).expect("three"), [-0.1, 0.1, 0.05], &r, None)
                .expect("body");
        let bodies = vec![body];
        let z0 = reference(&layout, &bodies);
        let specs = [
            JointSpec {
                name: "s".into(),
                kind: JointKind::Spherical,
                a: Side::PlatePoint(0, 0.3, 0.2),
                b: Side::Ground,
                at: Some([0.3, 0.2, 0.0]),
                axis: None,
                spring: None,
                drive: None,
            },
            JointSpec {
                name: "r".into(),
                kind: JointKind::Revolute,
                a: Side::Body(0),
                b: Side::Ground,
                at: Some([0.0, 0.1, 0.0]),
                axis: Some([0.0, 1.0, 0.0]),
                spring: None,
                drive: None,
            },
            JointSpec {
                name: "f".into(),
                kind: JointKind::Fixed,
                a: Side::Body(0),
                b: Side::Ground,
                at: Some([0.0, 0.0, 0.0]),
                axis: None,
                spring: None,
                drive: None,
            },
            JointSpec {
                name: "c".into(),
                kind: JointKind::Clamp,
                a: Side::PlateEdge(0, Edge::X0),
                b: Side::Body(0),
                at: None,
                axis: None,
                spring: None,
                drive: None,
            },
        ];
        // Perturbed coordinates, for the gradients.
        let z: Vec<f64> = z0.iter().enumerate().map(|(i, v)| v + 0.01 * ((i * 31 % 17) as f64 - 8.0)).collect();
        for spec in specs.iter().cloned() {
            let j = Joint::new(spec.clone(), &layout, &bodies).unwrap_or_else(|e| panic!("{}: {e}", spec.name));
            let expect = match spec.kind {
                JointKind::Spherical => 3,
                JointKind::Revolute => 5,
                JointKind::Fixed => 6,
                _ => 8 * 3,
            };
            assert_eq!(j.equations.len(), expect, "{}", spec.name);
            for e in &j.equations {
                assert!(e.value(&z0).abs() < 1e-12, "{}: g = {} at t = 0", spec.name, e.value(&z0));
                finite_difference_check(e, &z);
            }
        }
        // The angle's gradient, by central differences, for a revolute and a hinge.
        for spec in [
            specs[1].clone(),
            JointSpec {
                name: "h".into(),
                kind: JointKind::Hinge,
                a: Side::PlateEdge(0, Edge::X0),
                b: Side::Body(0),
                at: None,
                axis: None,
                spring: None,
                drive: None,
            },
        ] {
            let j = Joint::new(spec, &layout, &bodies).expect("joint");
            let mut g = Vec::new();
            j.angle_gradient(&z, &mut g).expect("an angle");
            let mut dense = vec![0.0; z.len()];
            for (i, v) in g {
                dense[i] += v;
            }
            let zero = vec![0.0; z.len()];
            let theta = |zz: &[f64]| j.angle(zz, &zero).expect("an angle").0;
            for i in 0..z.len() {
                let h = 1e-6;
                let (mut zp, mut zm) = (z.clone(), z.clone());
                zp[i] += h;
                zm[i] -= h;
                let fd = (theta(&zp) - theta(&zm)) / (2.0 * h);
                assert!((fd - dense[i]).abs() < 1e-7, "{}: coordinate {i}: {fd} vs {}", j.spec.name, dense[i]);
            }
        }
        // Sides that do not meet are refused.
        let apart = JointSpec {
            name: "x".into(),
            kind: JointKind::Spherical,
            a: Side::PlatePoint(0, 0.3, 0.2),
            b: Side::Ground,
            at: Some([0.3, 0.2, 0.1]),
            axis: None,
            spring: None,
            drive: None,
        };
        assert!(Joint::new(apart, &layout, &bodies).unwrap_err().to_string().contains("do not meet"));
    }

    #[test]
    fn the_reaction_of_a_spherical_joint_on_a_body() {
        // Body point X = (0.1, 0, 0) at the joint: multipliers lambda give the
        // force -lambda on the body (g = r_a - r_b) and no moment about the point.
        let supports = vec![crate::model::Support::Clamped(Edge::X0), crate::model::Support::Clamped(Edge::X1)];
        let model = crate::model::testing::steel_plate(Mesh::new(0.3, 0.2, 1, 1, Placement::identity()), supports);
        let layout = model.layout();
        let id = rotation(&[0.0, 0.0, 1.0], 0.0);
        let bodies = vec![RigidBody::new(
            "b",
            1.0,
            inertia_tensor(&[1.0, 1.0, 1.0]).expect("three"),
            [1.0, 0.0, 0.0],
            &id,
            None,
        )
        .expect("body")];
        let spec = JointSpec {
            name: "s".into(),
            kind: JointKind::Spherical,
            a: Side::Body(0),
            b: Side::Ground,
            at: Some([1.1, 0.0, 0.0]),
            axis: None,
            spring: None,
            drive: None,
        };
        let j = Joint::new(spec, &layout, &bodies).expect("joint");
        let z0 = reference(&layout, &bodies);
        let (f, m) = j.reaction(&z0, &[1.0, -2.0, 3.0]);
        assert_eq!(f, [-1.0, 2.0, -3.0]);
        assert!(m.iter().all(|v| v.abs() < 1e-15), "{m:?}");
    }

    /// Two 0.4 x 0.3 plates folded at the edge x = 0.4: the second's X axis
    /// `fold` deg up from -X, its Y axis along -Y (the edges run opposite
    /// ways).
    fn folded(fold: f64) -> crate::model::Model {
        let plate = |name: &str, placement: Placement| {
            let mesh = Mesh::new(0.4, 0.3, 2, 3, placement);
            let m = crate::formulation::Material {
                youngs_modulus: 7e10,
                poisson_ratio: 0.3,
                density: 2700.0,
                thickness: 0.002,
            };
            let f = crate::formulation::FormulationKind::LocalCauchy.build(
                mesh.element(),
                &m,
                5,
                (placement.e1, placement.e2),
            );
            crate::model::Plate::new(name, mesh, m, f, vec![], &[])
        };
        let (c, s) = (fold.to_radians().cos(), fold.to_radians().sin());
        let second = Placement::new([0.4, 0.3, 0.0], [-c, 0.0, s], [0.0, -1.0, 0.0]).expect("axes");
        crate::model::Model::from_plates(vec![plate("a", Placement::identity()), plate("b", second)])
    }

    #[test]
    fn an_edge_to_edge_hinge_holds_its_edges_together_and_reads_its_angle() {
        use crate::mesh::Edge;
        for fold in [10.0, 60.0, 135.0] {
            let model = folded(fold);
            let layout = model.layout();
            let spec = JointSpec {
                name: "fold".into(),
                kind: JointKind::Hinge,
                a: Side::PlateEdge(1, Edge::X0),
                b: Side::PlateEdge(0, Edge::X1),
                at: None,
                axis: None,
                spring: Some(TorsionSpring { stiffness: 2.0, damping: 0.0, angle0: None }),
                drive: None,
            };
            let j = Joint::new(spec, &layout, &[]).expect("joint");
            let z0 = reference(&layout, &[]);
            // 6 per node of the edge, all holding at t = 0.
            assert_eq!(j.equations.len(), 6 * 4);
            assert!(j.equations.iter().all(|e| e.value(&z0).abs() < 1e-14));
            // Side a (the second plate) leaves the edge fold deg up from
            // over the first: about its edge tangent (-Y) the angle from
            // the first's outward direction (+X) is 180 - fold deg; the
            // spring's rest angle defaults to it.
            let (theta, rate) = j.angle(&z0, &vec![0.0; z0.len()]).expect("angle");
            assert!((theta.to_degrees() - (180.0 - fold)).abs() < 1e-9, "{fold}: {}", theta.to_degrees());
            assert_eq!(rate, 0.0);
            assert_eq!(j.spec.spring.and_then(|s| s.angle0), Some(theta));
            // The angle's gradient against central differences, at a
            // perturbed state.
            let z: Vec<f64> = z0.iter().enumerate().map(|(i, v)| v + 1e-3 * ((i as f64) * 0.37).sin()).collect();
            let mut g = Vec::new();
            let at = j.angle_gradient(&z, &mut g).expect("angle");
            assert!((at - j.angle(&z, &vec![0.0; z.len()]).expect("angle").0).abs() < 1e-15);
            let mut dense = vec![0.0; z.len()];
            for (i, v) in g {
                dense[i] += v;
            }
            for i in 0..z.len() {
                let h = 1e-7;
                let (mut zp, mut zm) = (z.clone(), z.clone());
                zp[i] += h;
                zm[i] -= h;
                let zero = vec![0.0; z.len()];
                let fd = (j.angle(&zp, &zero).expect("a").0 - j.angle(&zm, &zero).expect("a").0) / (2.0 * h);
                assert!((fd - dense[i]).abs() < 1e-7, "{fold}, coordinate {i}: {fd} vs {}", dense[i]);
            }
            // The equations' gradients are exact too.
            for e in &j.equations {
                finite_difference_check(e, &z);
            }
        }
    }

    /// `z` with plate `p`'s nodes turned by `q` about the point `o`
    /// (positions `o + q (r - o)`, slopes and twist `q r'`).
    fn turned(layout: &Layout, z: &[f64], p: usize, q: &[[f64; 3]; 3], o: &Vec3) -> Vec<f64> {
        let mut out = z.to_vec();
        for node in 0..layout.plates[p].mesh.n_nodes() {
            for slot in 0..4 {
                let base = layout.plates[p].coords.start + 12 * node + 3 * slot;
                let idx: [usize; 3] = std::array::from_fn(|c| layout.dofs.full_to_free[base + c].expect("free"));
                let v: Vec3 = std::array::from_fn(|c| z[idx[c]]);
                let w = if slot == 0 {
                    crate::math::add(o, &crate::math::mat_vec(q, &sub(&v, o)))
                } else {
                    crate::math::mat_vec(q, &v)
                };
                for c in 0..3 {
                    out[idx[c]] = w[c];
                }
            }
        }
        out
    }

    #[test]
    fn an_edge_to_edge_clamp_freezes_the_fold_and_its_cubic_equations_are_exact() {
        use crate::mesh::Edge;
        let model = folded(60.0);
        let layout = model.layout();
        let spec = JointSpec {
            name: "fold".into(),
            kind: JointKind::Clamp,
            a: Side::PlateEdge(1, Edge::X0),
            b: Side::PlateEdge(0, Edge::X1),
            at: None,
            axis: None,
            spring: None,
            drive: None,
        };
        let j = Joint::new(spec, &layout, &[]).expect("joint");
        let z0 = reference(&layout, &[]);
        // 8 per node of the edge, all holding at t = 0; two per node cubic.
        assert_eq!(j.equations.len(), 8 * 4);
        assert_eq!(j.equations.iter().filter(|e| !e.higher.is_empty()).count(), 2 * 4);
        assert!(j.equations.iter().all(|e| e.value(&z0).abs() < 1e-14));
        // Both plates turned together: every equation still holds. Plate a
        // turned about the common edge (the line x = 0.4, z = 0 along Y):
        // the hinge's equations hold, the clamp's across the edge do not.
        let q = rotation(&normalized(&[0.2, -0.5, 0.8]).expect("axis"), 0.7);
        let both = turned(&layout, &turned(&layout, &z0, 0, &q, &[0.1, 0.2, 0.3]), 1, &q, &[0.1, 0.2, 0.3]);
        let worst = j.equations.iter().map(|e| e.value(&both).abs()).fold(0.0, f64::max);
        assert!(worst < 1e-14, "a rigid turn of both plates breaks the clamp by {worst:e}");
        let fold = turned(&layout, &z0, 1, &rotation(&[0.0, 1.0, 0.0], 0.1), &[0.4, 0.0, 0.0]);
        let (held, broken): (Vec<_>, Vec<_>) = j.equations.iter().partition(|e| e.higher.is_empty());
        assert!(held.iter().all(|e| e.value(&fold).abs() < 1e-14));
        let across = broken.iter().map(|e| e.value(&fold).abs()).fold(0.0, f64::max);
        assert!(across > 0.05, "the turn about the edge leaves the clamp at {across:e}");
        // Gradients, Hessians and curvatures against central differences at
        // a perturbed state.
        let z: Vec<f64> = z0.iter().enumerate().map(|(i, v)| v + 1e-2 * ((i as f64) * 0.37).sin()).collect();
        for e in &broken {
            second_derivatives_check(e, &z);
        }
    }

    #[test]
    fn joints_between_plate_points_take_their_normals() {
        // Between the folded plates' points at the fold's middle: revolutes
        // whose axis is in a's plane, or along a's normal (the equations
        // then take the axis in b), and a fixed joint (all cubic: a slope .
        // b's normal). An axis oblique to both planes would make them
        // quartic: refused.
        let model = folded(60.0);
        let layout = model.layout();
        let z0 = reference(&layout, &[]);
        let q = rotation(&normalized(&[0.2, -0.5, 0.8]).expect("axis"), 0.7);
        let both = turned(&layout, &turned(&layout, &z0, 0, &q, &[0.1, 0.2, 0.3]), 1, &q, &[0.1, 0.2, 0.3]);
        let one = turned(&layout, &z0, 1, &rotation(&[1.0, 0.0, 0.0], 0.05), &[0.4, 0.15, 0.0]);
        let z: Vec<f64> = z0.iter().enumerate().map(|(i, v)| v + 1e-2 * ((i as f64) * 0.37).sin()).collect();
        let spec = |kind, axis| JointSpec {
            name: "j".into(),
            kind,
            a: Side::PlatePoint(1, 0.0, 0.15),
            b: Side::PlatePoint(0, 0.4, 0.15),
            at: Some([0.4, 0.15, 0.0]),
            axis,
            spring: None,
            drive: None,
        };
        let e = Joint::new(spec(JointKind::Revolute, Some([0.3, 0.0, 1.0])), &layout, &[]).expect_err("quartic");
        assert!(e.to_string().contains("oblique to both"), "{e}");
        // Plate a (the second) lies along (-cos 60, 0, sin 60) and -Y.
        let (s60, c60) = (0.75f64.sqrt(), 0.5);
        let in_a = [-c60 * 0.6, 0.8, s60 * 0.6];
        let normal_a = [s60, 0.0, c60];
        for (kind, axis, degree) in [
            (JointKind::Revolute, Some(in_a), 3),
            (JointKind::Revolute, Some(normal_a), 3),
            (JointKind::Fixed, None, 3),
        ] {
            let j = Joint::new(spec(kind, axis), &layout, &[]).expect("joint");
            assert_eq!(j.equations.iter().map(Equation::degree).max(), Some(degree), "{kind:?}");
            // They hold at t = 0 and under a rigid turn of both plates, not
            // when one plate turns about an axis off the revolute's.
            for (state, at) in [(&z0, "t = 0"), (&both, "a rigid turn")] {
                let worst = j.equations.iter().map(|e| e.value(state).abs()).fold(0.0, f64::max);
                assert!(worst < 1e-14, "{kind:?} at {at}: {worst:e}");
            }
            let broken = j.equations.iter().skip(3).map(|e| e.value(&one).abs()).fold(0.0, f64::max);
            assert!(broken > 1e-3, "{kind:?}: a relative turn leaves {broken:e}");
            for e in &j.equations {
                second_derivatives_check(e, &z);
            }
        }
    }

    #[test]
    fn joint_errors_read_in_the_scenario_s_words() {
        use JointError as E;
        let cases = [
            (E::SamePlate, "an edge-to-edge joint joins two different plates"),
            (
                E::EdgesDiffer { length_a: 0.4, nodes_a: 3, length_b: 0.3, nodes_b: 4 },
                "the edges must have the same length and node count: 0.4 m with 3 nodes against 0.3 m with 4 nodes",
            ),
            (
                E::EdgesApart { gap: 0.0123 },
                "the edges do not meet at t = 0: their nodes are 1.230e-2 m apart, matched by position",
            ),
            (E::GroundNeedsAt, "`at` is needed to place the joint on the ground"),
            (E::BodyNeedsAt, "`at` is needed to place the joint on a body"),
            (E::OffPlate { x: 0.5, y: -1.0 }, "the point [0.5, -1] is off the plate"),
            (E::EdgeOfPointKind(JointKind::Fixed), "a fixed joint takes points or bodies, not an edge"),
            (
                E::DriveOnKind(JointKind::Hinge),
                "a drive prescribes the angle of a revolute joint, not of a hinge joint",
            ),
            (E::SidesApart { gap: 2.5 }, "the sides of the joint do not meet at t = 0: they are 2.500e0 m apart"),
            (E::MissingAxis, "`axis` is needed by a revolute joint"),
            (E::ZeroAxis, "`axis` must not be zero"),
            (
                E::ObliqueAxis,
                "a revolute between two plate points needs its axis in the plane of, or normal to, one of them; \
                 with an axis oblique to both, put a body between",
            ),
            (E::SideANotEdge(JointKind::Clamp), "side a of a clamp joint must be a plate edge, { plate, edge }"),
            (
                E::SideBPoint(JointKind::Hinge),
                "side b of a hinge joint must be a body, the ground or another plate's edge",
            ),
        ];
        for (error, text) in cases {
            assert_eq!(error.to_string(), text);
        }
    }

    #[test]
    fn a_torsion_spring_turns_the_short_way_across_half_a_turn() {
        // A hinge at rest at -175 deg that turns 7 deg on, past -180 deg,
        // reads +178 deg: the spring's turn from rest is -7 deg, not +353.
        let sp = TorsionSpring { stiffness: 1.0, damping: 0.0, angle0: Some((-175.0f64).to_radians()) };
        for (theta, turn) in [(178.0, -7.0), (-178.0, -3.0), (-175.0, 0.0), (5.0, 180.0), (4.0, 179.0), (6.0, -179.0)] {
            let d = sp.deflection(f64::to_radians(theta)).to_degrees();
            assert!((d - turn).abs() < 1e-9, "{theta}: {d} against {turn}");
        }
    }
}
