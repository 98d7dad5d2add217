//! A plate edge as side a of a hinge or clamp ([`PlateEdge`]), and side
//! b's copy of it: another plate's edge matched node for node
//! ([`Partner`]), a body's or the ground's rigid copy.
//!
//! At each node of a's edge, with `R` the position and `t` the slope along
//! the edge (`R_X` on an edge along X, `R_Y` on one along Y), the hinge's
//! six equations are
//!
//! ```text
//! R_a - R_b = 0      (lengths [m]),      t_a - t_b = 0
//! ```
//!
//! with `R_b`, `t_b` the partner node's (its slope along its edge turned by
//! the edges' relative sense, `+-1`), or the rigid copy of `R_a`, `t_a` at
//! t = 0 ([`Context::rigid_point`], [`Context::rigid_vector`]). Either is
//! affine in `z`: the equations are linear.

use super::sides::Context;
use super::{scaled, value, AffineVec, Equation, JointError, JointSpec, Layout, Side};
use crate::math::sub;
use crate::mesh::Edge;

/// The nodal slots of an edge: the slope along it and the slope across it.
pub(super) fn edge_slots(edge: Edge) -> (usize, usize) {
    if edge.runs_along_y() {
        (2, 1)
    } else {
        (1, 2)
    }
}

/// The sign that turns an edge's slope across it into the direction
/// pointing into the plate (`+` on `x0`, `y0`).
pub(super) fn inward(edge: Edge) -> f64 {
    if matches!(edge, Edge::X0 | Edge::Y0) {
        1.0
    } else {
        -1.0
    }
}

/// Side b's edge in an edge-to-edge hinge or clamp.
pub(super) struct Partner {
    /// Its plate.
    pub(super) plate: usize,
    /// Its edge.
    pub(super) edge: Edge,
    /// Its node at each node of side a's edge, in a's order.
    pub(super) nodes: Vec<usize>,
    /// The sign of its slope along the edge against a's (`-1` where the
    /// edges run opposite ways).
    pub(super) sign: f64,
}

impl Partner {
    /// Plate `pb`'s edge `eb` matched to plate `pa`'s edge `ea` by position
    /// at `z0`. The edges must be on two plates, have the same length and
    /// node count and meet node for node.
    fn new(layout: &Layout, z0: &[f64], (pa, ea): (usize, Edge), (pb, eb): (usize, Edge)) -> Result<Self, JointError> {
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
            Ok(Self { plate: pb, edge: eb, nodes: nb, sign: 1.0 })
        } else if reversed <= tol {
            Ok(Self { plate: pb, edge: eb, nodes: nb.into_iter().rev().collect(), sign: -1.0 })
        } else {
            Err(JointError::EdgesApart { gap: same.min(reversed) })
        }
    }

    /// Its nodal vector `slot` at the node matched to a's `k`-th.
    pub(super) fn vector(&self, layout: &Layout, k: usize, slot: usize) -> AffineVec {
        layout.node_vector(self.plate, self.nodes[k], slot)
    }
}

/// Side a of a hinge or clamp: a plate edge, and what carries it.
pub(super) struct PlateEdge {
    /// Its plate.
    pub(super) plate: usize,
    /// Its edge.
    pub(super) edge: Edge,
    /// The nodal slots of the slopes along and across it.
    pub(super) along: usize,
    /// See `along`.
    pub(super) across: usize,
    /// Its nodes, in order along it.
    pub(super) nodes: Vec<usize>,
    /// Side b.
    pub(super) b: Side,
    /// Side b's matched edge, edge to edge.
    pub(super) partner: Option<Partner>,
}

impl PlateEdge {
    /// The edge of `spec`'s side a; refused unless side a is a plate edge
    /// and side b a body, the ground or another plate's edge that meets it.
    pub(super) fn new(ctx: &Context, spec: &JointSpec) -> Result<Self, JointError> {
        let Side::PlateEdge(plate, edge) = spec.a else {
            return Err(JointError::SideANotEdge(spec.kind));
        };
        let partner = match spec.b {
            Side::PlateEdge(pb, eb) => Some(Partner::new(ctx.layout, &ctx.z0, (plate, edge), (pb, eb))?),
            Side::PlatePoint(..) => return Err(JointError::SideBPoint(spec.kind)),
            _ => None,
        };
        let (along, across) = edge_slots(edge);
        let nodes = ctx.layout.plates[plate].mesh.edge_nodes(edge);
        Ok(Self { plate, edge, along, across, nodes, b: spec.b, partner })
    }

    /// Side a's nodal vector `slot` at its `k`-th edge node.
    pub(super) fn vector(&self, layout: &Layout, k: usize, slot: usize) -> AffineVec {
        layout.node_vector(self.plate, self.nodes[k], slot)
    }

    /// Append the hinge's six equations at the `k`-th edge node to `out`,
    /// `R_a - R_b = 0` then `t_a - t_b = 0`; returns `t_b`.
    pub(super) fn hinge_equations(&self, ctx: &Context, k: usize, out: &mut Vec<Equation>) -> AffineVec {
        let r = self.vector(ctx.layout, k, 0);
        let t = self.vector(ctx.layout, k, self.along);
        let (rb, tb) = match &self.partner {
            Some(partner) => (
                partner.vector(ctx.layout, k, 0),
                scaled(partner.sign, &partner.vector(ctx.layout, k, edge_slots(partner.edge).0)),
            ),
            None => (ctx.rigid_point(self.b, &value(&r, &ctx.z0)), ctx.rigid_vector(self.b, &value(&t, &ctx.z0))),
        };
        for c in 0..3 {
            out.push(Equation { length: true, ..Equation::difference(&r[c], &rb[c]) });
        }
        for c in 0..3 {
            out.push(Equation::difference(&t[c], &tb[c]));
        }
        tb
    }

    /// The point about which the reactions are given: the midpoint of the
    /// edge.
    pub(super) fn midpoint(&self, layout: &Layout) -> AffineVec {
        let mesh = &layout.plates[self.plate].mesh;
        let (x0, y0) = mesh.node_material(self.nodes[0]);
        let (x1, y1) = mesh.node_material(self.nodes[self.nodes.len() - 1]);
        layout
            .plate_point(self.plate, 0.5 * (x0 + x1), 0.5 * (y0 + y1))
            .expect("the midpoint of an edge is on the plate")
    }
}
