//! The spherical joint: side a's point and side b's coincide,
//!
//! ```text
//! g = r_a(z) - r_b(z) = 0      (3 equations, lengths [m])
//! ```
//!
//! with each point a plate's material point `sum_k N_k q_k`, a body point
//! `x + X_i e_i` or a ground point ([`Context::point`]): affine in `z`, so
//! the equations are linear. The revolute and fixed joints start from
//! these ([`coincident`]).

use super::sides::Context;
use super::{value, AffineVec, Equation, JointError, JointSpec, Parts, Side};
use crate::math::sub;

/// Side a's joint point and the three equations `r_a - r_b = 0`; refused
/// where the two points are apart at t = 0 (by more than `1e-9` of the
/// larger plate's size, or of 1 m).
pub(super) fn coincident(ctx: &Context, spec: &JointSpec) -> Result<(AffineVec, Vec<Equation>), JointError> {
    let (pa, pb) = (ctx.point(spec.a, spec.at)?, ctx.point(spec.b, spec.at)?);
    let gap = crate::math::norm(&sub(&value(&pa, &ctx.z0), &value(&pb, &ctx.z0)));
    let size = [spec.a, spec.b]
        .iter()
        .filter_map(|s| match s {
            Side::PlatePoint(p, ..) => Some(ctx.layout.plates[*p].mesh.lx.max(ctx.layout.plates[*p].mesh.ly)),
            _ => None,
        })
        .fold(0.0, f64::max);
    if gap > 1e-9 * size.max(1.0) {
        return Err(JointError::SidesApart { gap });
    }
    let equations = (0..3).map(|c| Equation { length: true, ..Equation::difference(&pa[c], &pb[c]) }).collect();
    Ok((pa, equations))
}

/// A spherical joint: [`coincident`], its reactions about side a's point.
pub(super) fn build(ctx: &Context, spec: &JointSpec) -> Result<Parts, JointError> {
    let (reaction_point, equations) = coincident(ctx, spec)?;
    Ok(Parts { equations, reaction_point, ..Parts::default() })
}
