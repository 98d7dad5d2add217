//! The clamp: a plate edge (side a) carried by side b, its turn about the
//! edge frozen too. At each edge node the hinge's six equations
//! ([`PlateEdge::hinge_equations`]) and two more: a's slope across the edge
//! `u` and its twist `w` (`R_XY`) stay perpendicular to b's copy `n_b` of
//! a's normal at t = 0,
//!
//! ```text
//! u . n_b = 0,   w . n_b = 0                     (to a body or the ground)
//! u . n_b = 0,   w . n_b + u . n_b' = 0          (edge to edge, cubic)
//! ```
//!
//! with `n_b` a body's or the ground's fixed vector (bilinear or linear
//! equations), or on a plate edge `alpha t_b + beta u_b + gamma t_b x u_b`
//! in b's slopes along and across its edge ([`plate_clamp`]).

use super::edge::{edge_slots, PlateEdge};
use super::sides::Context;
use super::{lift, poly_cross, poly_dot, poly_sum, scaled, value, AffineVec, Equation, JointError, JointSpec, Parts};
use crate::math::{cross, dot, Vec3};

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

/// A clamp: at every edge node the hinge's six equations and the two of
/// the normal; its reactions about the edge's midpoint.
pub(super) fn build(ctx: &Context, spec: &JointSpec) -> Result<Parts, JointError> {
    let side = PlateEdge::new(ctx, spec)?;
    let layout = ctx.layout;
    // The plate normal at t = 0.
    let n0 = layout.plates[side.plate].mesh.placement.normal();
    let mut equations = Vec::new();
    for k in 0..side.nodes.len() {
        let tb = side.hinge_equations(ctx, k, &mut equations);
        let (u, w) = (side.vector(layout, k, side.across), side.vector(layout, k, 3));
        match &side.partner {
            Some(partner) => {
                let ub = partner.vector(layout, k, edge_slots(partner.edge).1);
                let wb = scaled(partner.sign, &partner.vector(layout, k, 3));
                equations.extend(plate_clamp(&n0, &ctx.z0, (&u, &w), (&tb, &ub, &wb)));
            }
            None => {
                let nb = ctx.rigid_vector(side.b, &n0);
                equations.extend([Equation::dot(&u, &nb), Equation::dot(&w, &nb)]);
            }
        }
    }
    Ok(Parts { equations, reaction_point: side.midpoint(layout), ..Parts::default() })
}
