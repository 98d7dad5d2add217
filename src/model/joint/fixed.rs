//! The fixed joint: spherical ([`super::spherical::coincident`]), and the
//! relative rotation frozen by three dot products of directions fixed in
//! the two sides that are perpendicular at t = 0,
//!
//! ```text
//! e1_a . f2_b = e2_a . f3_b = e3_a . f1_b = 0
//! ```
//!
//! with `e_i` the frame fixed in a and `f_i` its copy carried by b. The
//! frame is the global axes, or a plate's `(e1, e2, n)` where a side is a
//! plate point (side a's when both are). At a plate point the slopes are
//! affine in `z` and the normal a product of them, so a plate side a takes
//! no normal, `e1_a . f2_b = e1_a . f3_b = e2_a . f3_b = 0` (`r_X` keeps its
//! direction and `r_Y` its plane), and a plate side b facing a body or the
//! ground the mirror image, `e2_a . f1_b = e3_a . f1_b = e3_a . f2_b = 0`.
//! Between two plate points the equations are cubic (a slope dotted with
//! the other plate's normal).

use super::sides::Context;
use super::spherical::coincident;
use super::{direction_dot, JointError, JointSpec, Parts, Side};
use crate::math::Vec3;

/// A fixed joint: the three equations of the points, then the three of
/// the frames; its reactions about side a's point.
pub(super) fn build(ctx: &Context, spec: &JointSpec) -> Result<Parts, JointError> {
    let (reaction_point, mut equations) = coincident(ctx, spec)?;
    let plate_a = matches!(spec.a, Side::PlatePoint(..));
    let plate_b = matches!(spec.b, Side::PlatePoint(..));
    let e: [Vec3; 3] = if plate_a || plate_b {
        let placement = ctx.placement(if plate_a { spec.a } else { spec.b });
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
        equations.push(direction_dot(&ctx.direction(spec.a, &e[i])?, &ctx.direction(spec.b, &e[j])?));
    }
    Ok(Parts { equations, reaction_point, ..Parts::default() })
}
