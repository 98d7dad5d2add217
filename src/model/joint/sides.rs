//! The sides of a joint as its constructors see them ([`Context`]): a
//! side's joint point, a direction fixed in it, and a rigid side's copy of
//! a point or vector given at t = 0.
//!
//! On the ground a point or direction is a constant. On a body with the
//! centre `x_0` and the axes `e_i^0` at t = 0, the global point `p` is the
//! body point `X_i = e_i^0 . (p - x_0)` and the direction `v` the body
//! vector `a_i = e_i^0 . v`. At a plate point the position is `r(X, Y)` and
//! the direction
//!
//! ```text
//! alpha r_X + beta r_Y + gamma r_X x r_Y,   (alpha, beta, gamma) = (v . e1, v . e2, v . n)
//! ```
//!
//! with `(e1, e2, n)` the plate's axes at t = 0: affine in `z` for a
//! direction in the plate's plane, quadratic out of it.

use super::{fixed_vector, lift, poly_cross, poly_sum, reference, Affine, AffineVec, JointError, JointKind};
use super::{Layout, PolyVec, Side};
use crate::math::{dot, sub, Vec3};
use crate::mesh::Placement;
use crate::model::body::RigidBody;

/// What a joint's constructor reads: the system's layout, the bodies, the
/// coordinates at t = 0 and the joint's kind (for the messages).
pub(super) struct Context<'a> {
    /// Where the coordinates are.
    pub(super) layout: &'a Layout<'a>,
    /// The bodies at t = 0.
    pub(super) bodies: &'a [RigidBody],
    /// The absolute coordinates at t = 0 ([`reference`]).
    pub(super) z0: Vec<f64>,
    /// The kind being built.
    kind: JointKind,
}

/// The body components of the global vector `v` for body `b` at t = 0.
fn in_body(body: &RigidBody, v: &Vec3) -> Vec3 {
    std::array::from_fn(|i| dot(&RigidBody::axis(&body.q0, i), v))
}

impl<'a> Context<'a> {
    /// The context of a `kind` joint on `layout` with `bodies`.
    pub(super) fn new(layout: &'a Layout<'a>, bodies: &'a [RigidBody], kind: JointKind) -> Self {
        Self { layout, bodies, z0: reference(layout, bodies), kind }
    }

    /// A side's joint point: on the ground or a body, its copy of the
    /// global point `at`; at a plate point, the plate's position there.
    pub(super) fn point(&self, side: Side, at: Option<Vec3>) -> Result<AffineVec, JointError> {
        match side {
            Side::Ground => at.map(|p| self.rigid_point(side, &p)).ok_or(JointError::GroundNeedsAt),
            Side::Body(_) => at.map(|p| self.rigid_point(side, &p)).ok_or(JointError::BodyNeedsAt),
            Side::PlatePoint(p, x, y) => self.layout.plate_point(p, x, y).ok_or(JointError::OffPlate { x, y }),
            Side::PlateEdge(..) => Err(JointError::EdgeOfPointKind(self.kind)),
        }
    }

    /// The direction fixed in a side that is the global `v` at t = 0: a
    /// constant, a body vector, or at a plate point
    /// `alpha r_X + beta r_Y + gamma r_X x r_Y` (affine in the coordinates
    /// in the plate's plane, quadratic out of it).
    pub(super) fn direction(&self, side: Side, v: &Vec3) -> Result<PolyVec, JointError> {
        match side {
            Side::Ground | Side::Body(_) => Ok(lift(&self.rigid_vector(side, v))),
            Side::PlatePoint(p, x, y) => {
                let placement = self.placement(side);
                let (alpha, beta, gamma) = (dot(v, &placement.e1), dot(v, &placement.e2), dot(v, &placement.normal()));
                let off = JointError::OffPlate { x, y };
                let rx = self.layout.plate_field(p, x, y, crate::element::D_X).ok_or(off.clone())?;
                let ry = self.layout.plate_field(p, x, y, crate::element::D_Y).ok_or(off)?;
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
            Side::PlateEdge(..) => Err(JointError::EdgeOfPointKind(self.kind)),
        }
    }

    /// A plate side's placement (its axes at t = 0); the global axes for
    /// the ground and bodies.
    pub(super) fn placement(&self, side: Side) -> Placement {
        match side {
            Side::PlatePoint(p, ..) | Side::PlateEdge(p, _) => self.layout.plates[p].mesh.placement,
            _ => Placement::identity(),
        }
    }

    /// The point of a rigid side that is the global `p` at t = 0: the body
    /// point `X_i = e_i^0 . (p - x_0)` on a body, the constant `p` on the
    /// ground (`side` a body or the ground).
    pub(super) fn rigid_point(&self, side: Side, p: &Vec3) -> AffineVec {
        match side {
            Side::Body(b) => {
                let body = &self.bodies[b];
                self.layout.body_point(b, &in_body(body, &sub(p, &RigidBody::center(&body.q0))))
            }
            _ => fixed_vector(p),
        }
    }

    /// The vector of a rigid side that is the global `v` at t = 0: the body
    /// vector `a_i = e_i^0 . v` on a body, the constant `v` on the ground
    /// (`side` a body or the ground).
    pub(super) fn rigid_vector(&self, side: Side, v: &Vec3) -> AffineVec {
        match side {
            Side::Body(b) => self.layout.body_vector(b, &in_body(&self.bodies[b], v)),
            _ => fixed_vector(v),
        }
    }
}
