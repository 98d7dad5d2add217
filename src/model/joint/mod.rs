//! Joints as constraint equations `g(z) = 0` on the system's coordinates
//! (MULTIBODY.md), with the reactions read from their multipliers.
//!
//! The system's unknowns are the plates' free coordinates followed by 12
//! per rigid body ([`Layout`]); `z` is their absolute value (reference plus
//! displacement). Every position a joint needs, and most directions, are
//! affine in `z` ([`Affine`]), so a joint's equations are polynomials in
//! `z` with exact Jacobians and Hessians ([`Equation`]): linear for
//! coincident points and equal slopes, bilinear for perpendicular
//! directions, cubic where a plate's normal (the cross product of its
//! slopes) enters ([`PolyVec`]).
//!
//! The kinds (MULTIBODY.md, "Meaning"), each built in its own file:
//! - **spherical** (3): the point of side a and the point of side b coincide;
//! - **revolute** (5): spherical, and the axis fixed in a stays perpendicular
//!   to two directions fixed in b that are perpendicular to it at t = 0;
//! - **fixed** (6): spherical, and `e1_a . f2_b = e2_a . f3_b = e3_a . f1_b = 0`
//!   with `f_i` a's axes at t = 0 carried by b (relative rotation frozen);
//! - **hinge** (6 per edge node): the node's `R` and its slope along the
//!   edge follow side b (the hinged support, carried by b);
//! - **clamp** (8 per edge node): hinge, and the slope across the edge and
//!   the twist stay perpendicular to b's copy of the plate normal at t = 0.
//!
//! With the equations of motion `M z'' = f - G^T lambda` (`G = dg/dz`), the
//! generalized force `Q = -G^T lambda` on side a's coordinates gives the
//! reaction of b on a ([`Joint::reaction`]): the force `F = sum Q_R` over
//! a's positions and the moment `M = sum (R - p) x Q_R + sum v x Q_v` about
//! the reaction point `p`, the second sum over a's slopes and body axes.

mod affine;
mod angle;
mod clamp;
mod drive;
mod edge;
mod fixed;
mod hinge;
mod layout;
mod polynomial;
mod revolute;
mod sides;
mod spherical;
#[cfg(test)]
mod tests;

use affine::scaled;
pub use affine::{fixed_vector, rate, value, Affine, AffineVec};
pub use angle::{AngleVectors, TorsionSpring};
pub use drive::DriveLaw;
pub use layout::{orthonormality, reference, Layout, Reference};
use polynomial::{as_affine, direction_dot, poly_cross, poly_dot, poly_sum};
pub use polynomial::{lift, poly_rate, poly_value, Equation, PolyVec};

use crate::math::{cross, sub, Vec3};
use crate::mesh::Edge;
use crate::model::body::RigidBody;
use sides::Context;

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
    /// The joint point at t = 0 \[m\] (spherical, revolute, fixed with a body
    /// or ground side).
    pub at: Option<Vec3>,
    /// The revolute axis at t = 0.
    pub axis: Option<Vec3>,
    /// A torsion spring and damper about the axis (revolute, hinge).
    pub spring: Option<TorsionSpring>,
    /// A prescribed angle (revolute).
    pub drive: Option<DriveLaw>,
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
        /// Side a's edge length \[m\].
        length_a: f64,
        /// Side a's edge node count.
        nodes_a: usize,
        /// Side b's edge length \[m\].
        length_b: f64,
        /// Side b's edge node count.
        nodes_b: usize,
    },
    /// The edges' nodes do not coincide at t = 0, in either order.
    #[error("the edges do not meet at t = 0: their nodes are {gap:.3e} m apart, matched by position")]
    EdgesApart {
        /// The largest distance between matched nodes \[m\], the better order.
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
        /// `X` \[m\]
        x: f64,
        /// `Y` \[m\]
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
        /// Their distance \[m\].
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

/// What a kind's constructor builds ([`Joint::new`] adds the rest).
#[derive(Default)]
struct Parts {
    /// The equations, in order.
    equations: Vec<Equation>,
    /// See [`Joint::reaction_point`].
    reaction_point: AffineVec,
    /// See [`Joint::angle_vectors`].
    angle_vectors: Vec<AngleVectors>,
    /// See [`Joint::drive`].
    drive: Option<(Equation, Equation)>,
}

/// Side a's nodal vectors or body vectors ([`Joint::a_blocks`]): a body's
/// centre and axes, a plate's nodal positions and slopes that are not all
/// held.
fn blocks(layout: &Layout, side: Side) -> Vec<(AffineVec, bool, [Option<usize>; 3])> {
    match side {
        Side::Body(b) => {
            let base = layout.body(b);
            (0..4)
                .map(|k| {
                    let idx = std::array::from_fn(|c| Some(base + 3 * k + c));
                    let v = std::array::from_fn(|c| Affine { terms: vec![(base + 3 * k + c, 1.0)], constant: 0.0 });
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
}

impl Joint {
    /// Build the equations of `spec` on `layout`, with the bodies at t = 0:
    /// its kind's ([`JointKind`]), less those that hold trivially (both
    /// sides held by supports); a torsion spring's unstressed angle left
    /// out becomes the angle at t = 0.
    pub fn new(spec: JointSpec, layout: &Layout, bodies: &[RigidBody]) -> Result<Self, JointError> {
        let ctx = Context::new(layout, bodies, spec.kind);
        if spec.drive.is_some() && spec.kind != JointKind::Revolute {
            return Err(JointError::DriveOnKind(spec.kind));
        }
        let Parts { mut equations, reaction_point, angle_vectors, drive } = match spec.kind {
            JointKind::Spherical => spherical::build(&ctx, &spec),
            JointKind::Revolute => revolute::build(&ctx, &spec),
            JointKind::Fixed => fixed::build(&ctx, &spec),
            JointKind::Hinge => hinge::build(&ctx, &spec),
            JointKind::Clamp => clamp::build(&ctx, &spec),
        }?;
        // Drop equations that hold trivially (both sides held by supports).
        equations.retain(|e| !(e.linear.iter().all(|t| t.1 == 0.0) && e.is_linear()) || e.constant.abs() > 1e-12);
        let mut joint =
            Self { a_blocks: blocks(layout, spec.a), spec, equations, reaction_point, drive, angle_vectors };
        // A spring's unstressed angle defaults to the angle at t = 0.
        let z0 = &ctx.z0;
        let start = joint.angle(z0, &vec![0.0; z0.len()]).map_or(0.0, |a| a.0);
        if let Some(sp) = &mut joint.spec.spring {
            sp.angle0.get_or_insert(start);
        }
        Ok(joint)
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
