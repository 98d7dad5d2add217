//! The hinge: a plate edge (side a) carried by side b, free to turn about
//! it. At each edge node the position and the slope along the edge follow
//! side b ([`PlateEdge::hinge_equations`]): 6 linear equations a node.
//!
//! Its angle ([`Joint::angle`](super::Joint::angle)) is the trapezoid-weighted
//! mean over the edge nodes of the angle about the edge tangent: between
//! plates, from the direction out of b across its edge to the direction
//! into a, `-s_b u_b` to `s_a u_a` with `u` the slopes across the edges and
//! `s = +1` on `x0`, `y0`, `-1` on `x1`, `y1` ([`inward`]), about a's slope
//! along its edge; to a body or the
//! ground, a's slope across the edge against b's copy of it at t = 0,
//! about b's copy of the slope along it. The weights are
//! `w_k = (1/2 at the ends, 1 inside) / (nodes - 1)`.

use super::edge::{edge_slots, inward, PlateEdge};
use super::sides::Context;
use super::{lift, scaled, value, AngleVectors, JointError, JointSpec, Parts};

/// A hinge: the six equations at every edge node, the angle's vectors at
/// each, and its reactions about the edge's midpoint.
pub(super) fn build(ctx: &Context, spec: &JointSpec) -> Result<Parts, JointError> {
    let side = PlateEdge::new(ctx, spec)?;
    let mut equations = Vec::new();
    for k in 0..side.nodes.len() {
        side.hinge_equations(ctx, k, &mut equations);
    }
    let layout = ctx.layout;
    let last = side.nodes.len() - 1;
    let angle_vectors = (0..side.nodes.len())
        .map(|k| {
            let weight = if k == 0 || k == last { 0.5 } else { 1.0 } / last as f64;
            let (u, p, n) = match &side.partner {
                // Between plates (MULTIBODY.md): about a's edge tangent, from
                // the direction out of b across its edge to the direction
                // into a.
                Some(partner) => (
                    scaled(inward(side.edge), &side.vector(layout, k, side.across)),
                    scaled(-inward(partner.edge), &partner.vector(layout, k, edge_slots(partner.edge).1)),
                    side.vector(layout, k, side.along),
                ),
                // To a body or the ground: the slope across the edge against
                // b's copy of it at t = 0, about b's copy of the slope along
                // it.
                None => {
                    let (c0, t0) = (
                        value(&side.vector(layout, k, side.across), &ctx.z0),
                        value(&side.vector(layout, k, side.along), &ctx.z0),
                    );
                    (side.vector(layout, k, side.across), ctx.rigid_vector(side.b, &c0), ctx.rigid_vector(side.b, &t0))
                }
            };
            AngleVectors { u: lift(&u), p: lift(&p), n: lift(&n), weight }
        })
        .collect();
    Ok(Parts { equations, reaction_point: side.midpoint(layout), angle_vectors, drive: None })
}
