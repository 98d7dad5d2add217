//! The revolute joint: spherical ([`super::spherical::coincident`]), and
//! the axis `n` fixed in side a perpendicular to two directions `p1`, `p2`
//! fixed in side b that are perpendicular to it at t = 0,
//!
//! ```text
//! n_a . p1_b = n_a . p2_b = 0      (or n_b . p1_a = n_b . p2_a = 0)
//! ```
//!
//! (5 equations). On the ground or a body the directions are affine in
//! `z` and the equations bilinear; a direction fixed in a plate point out
//! of its plane is quadratic ([`Context::direction`]), so between two plate
//! points the equations take the axis in whichever side keeps them cubic,
//! and an axis oblique to both plates is refused. Its angle
//! ([`Joint::angle`](super::Joint::angle)) is read from `p1` fixed in a and
//! in b about the axis in b; a drive ([`super::DriveLaw`]) adds
//! `cos theta_d (p1_a . p2_b) - sin theta_d (p1_a . p1_b) = 0`.

use super::sides::Context;
use super::spherical::coincident;
use super::{as_affine, direction_dot, AngleVectors, JointError, JointSpec, Parts, PolyVec, Side};
use crate::math::{cross, Vec3};

/// Two unit vectors perpendicular to `n` and to each other.
fn perpendiculars(n: &Vec3) -> (Vec3, Vec3) {
    let t = if n[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    let p = crate::math::normalized(&cross(n, &t)).expect("n is not along t");
    (p, cross(n, &p))
}

/// A revolute joint: the three equations of the points, the two of the
/// axis and, driven, the drive's; its angle and its reactions about side
/// a's point.
pub(super) fn build(ctx: &Context, spec: &JointSpec) -> Result<Parts, JointError> {
    let (reaction_point, mut equations) = coincident(ctx, spec)?;
    let axis = spec.axis.ok_or(JointError::MissingAxis)?;
    let axis = crate::math::normalized(&axis).ok_or(JointError::ZeroAxis)?;
    // On a plate point side a, the first perpendicular is taken in the
    // plate's plane (its direction is affine there, which keeps the
    // equations' degree low).
    let (p1, p2) = match spec.a {
        Side::PlatePoint(..) => match crate::math::normalized(&cross(&ctx.placement(spec.a).normal(), &axis)) {
            Some(p1) => (p1, cross(&axis, &p1)),
            None => perpendiculars(&axis),
        },
        _ => perpendiculars(&axis),
    };
    let (on_a, on_b) = (ctx.direction(spec.a, &axis)?, ctx.direction(spec.b, &axis)?);
    let (a1, b1, b2) = (ctx.direction(spec.a, &p1)?, ctx.direction(spec.b, &p1)?, ctx.direction(spec.b, &p2)?);
    // The axis fixed in a perpendicular to two directions fixed in b, or
    // (the same constraint) the axis fixed in b perpendicular to two fixed
    // in a, whichever keeps the degree at 3: a product of two plate normals
    // (4) would run to some 1e5 monomials, seconds per Newton iteration.
    let quartic = |u: &PolyVec, v: &PolyVec, w: &PolyVec| {
        as_affine(u).is_none() && (as_affine(v).is_none() || as_affine(w).is_none())
    };
    if quartic(&on_a, &b1, &b2) {
        let a2 = ctx.direction(spec.a, &p2)?;
        if quartic(&on_b, &a1, &a2) {
            return Err(JointError::ObliqueAxis);
        }
        equations.push(direction_dot(&on_b, &a1));
        equations.push(direction_dot(&on_b, &a2));
    } else {
        equations.push(direction_dot(&on_a, &b1));
        equations.push(direction_dot(&on_a, &b2));
    }
    let drive = spec.drive.as_ref().map(|_| {
        // q = n x p = axis x p1 = p2 (right-handed perpendiculars).
        let (uq, up) = (direction_dot(&a1, &b2), direction_dot(&a1, &b1));
        equations.push(uq.clone());
        (uq, up)
    });
    let angle_vectors = vec![AngleVectors { u: a1, p: b1, n: on_b, weight: 1.0 }];
    Ok(Parts { equations, reaction_point, angle_vectors, drive })
}
