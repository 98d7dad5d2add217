//! Supports by elimination: fixed coordinates are removed from the unknowns
//! and held at prescribed values (FORMULATION.md §5).
//!
//! - Hinged edge (simply supported line): `R` and the slope along the edge
//!   (`R_Y` on `x0`/`x1`, `R_X` on `y0`/`y1`) fixed at every edge node; the
//!   whole edge line is then fixed while the plate turns freely about it.
//! - Clamped edge: all 12 coordinates of every edge node.
//! - Pinned node (spherical joint to ground): `R`.
//! - Fixed node: all 12 coordinates.
//! - Any list of coordinates: chosen slots and global components of chosen
//!   nodes, held at the reference value plus a prescribed offset.

use crate::mesh::{Edge, Mesh, COORDS_PER_NODE};

/// Nodal slot: which of the four nodal vectors.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Slot {
    /// Position `R`.
    Position = 0,
    /// Slope `R_X`.
    SlopeX = 1,
    /// Slope `R_Y`.
    SlopeY = 2,
    /// Twist `R_XY`.
    Twist = 3,
}

impl Slot {
    /// Parse `"position" | "slope-x" | "slope-y" | "twist"`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "position" => Some(Self::Position),
            "slope-x" => Some(Self::SlopeX),
            "slope-y" => Some(Self::SlopeY),
            "twist" => Some(Self::Twist),
            _ => None,
        }
    }
}

/// One support of the plate.
#[derive(Clone, Debug, PartialEq)]
pub enum Support {
    /// A simply supported (hinged) edge.
    Hinged(Edge),
    /// A clamped edge.
    Clamped(Edge),
    /// A node whose position is fixed (spherical joint).
    Pinned(usize),
    /// A node with all 12 coordinates fixed.
    Fixed(usize),
    /// Chosen coordinates of chosen nodes.
    Coordinates {
        /// The nodes.
        nodes: Vec<usize>,
        /// The nodal slots fixed at each node.
        slots: Vec<Slot>,
        /// Global components (0 = X, 1 = Y, 2 = Z) fixed in each slot.
        components: Vec<usize>,
        /// Prescribed offsets from the reference value, one per component
        /// (all zero if empty).
        offsets: Vec<f64>,
    },
}

/// The split of the global coordinates into free unknowns and prescribed
/// values. Solvers work on displacements `u = q - q_ref`, so the prescribed
/// values are displacements too (zero for the plain supports).
#[derive(Clone, Debug)]
pub struct DofMap {
    /// Full index of each free coordinate, ascending.
    pub free: Vec<usize>,
    /// Free index of each full coordinate, or `None` if prescribed.
    pub full_to_free: Vec<Option<usize>>,
    /// Full displacement vector holding the prescribed values (zero at the
    /// free entries).
    pub prescribed: Vec<f64>,
}

impl DofMap {
    /// Build the map for `supports` on `mesh`.
    pub fn new(mesh: &Mesh, supports: &[Support]) -> Self {
        let n = mesh.n_coords();
        let mut fixed = vec![false; n];
        let mut prescribed = vec![0.0; n];
        let mut fix = |node: usize, slot: usize, comp: usize, offset: f64| {
            let i = COORDS_PER_NODE * node + 3 * slot + comp;
            fixed[i] = true;
            prescribed[i] = offset;
        };
        for s in supports {
            match s {
                Support::Hinged(edge) => {
                    let along = if edge.runs_along_y() { Slot::SlopeY } else { Slot::SlopeX };
                    for node in mesh.edge_nodes(*edge) {
                        for c in 0..3 {
                            fix(node, Slot::Position as usize, c, 0.0);
                            fix(node, along as usize, c, 0.0);
                        }
                    }
                }
                Support::Clamped(edge) => {
                    for node in mesh.edge_nodes(*edge) {
                        for k in 0..COORDS_PER_NODE {
                            fix(node, k / 3, k % 3, 0.0);
                        }
                    }
                }
                Support::Pinned(node) => (0..3).for_each(|c| fix(*node, 0, c, 0.0)),
                Support::Fixed(node) => (0..COORDS_PER_NODE).for_each(|k| fix(*node, k / 3, k % 3, 0.0)),
                Support::Coordinates { nodes, slots, components, offsets } => {
                    for &node in nodes {
                        for &slot in slots {
                            for (i, &c) in components.iter().enumerate() {
                                fix(node, slot as usize, c, offsets.get(i).copied().unwrap_or(0.0));
                            }
                        }
                    }
                }
            }
        }
        let mut full_to_free = vec![None; n];
        let mut free = Vec::new();
        for (i, f) in fixed.iter().enumerate() {
            if !f {
                full_to_free[i] = Some(free.len());
                free.push(i);
            }
        }
        Self { free, full_to_free, prescribed }
    }

    /// Number of free coordinates.
    pub fn n_free(&self) -> usize {
        self.free.len()
    }

    /// The maps of several plates side by side: plate `k`'s coordinates
    /// follow plate `k - 1`'s, in full and free numbering alike.
    pub fn concat<'a>(parts: impl IntoIterator<Item = &'a DofMap>) -> Self {
        let mut out = Self { free: Vec::new(), full_to_free: Vec::new(), prescribed: Vec::new() };
        for p in parts {
            let (full0, free0) = (out.full_to_free.len(), out.free.len());
            out.free.extend(p.free.iter().map(|i| full0 + i));
            out.full_to_free.extend(p.full_to_free.iter().map(|f| f.map(|i| free0 + i)));
            out.prescribed.extend_from_slice(&p.prescribed);
        }
        out
    }

    /// The full coordinate vector for free values `x`.
    pub fn expand(&self, x: &[f64], q: &mut [f64]) {
        q.copy_from_slice(&self.prescribed);
        for (xi, &i) in x.iter().zip(&self.free) {
            q[i] = *xi;
        }
    }

    /// The free part of a full vector.
    pub fn restrict(&self, q: &[f64], x: &mut [f64]) {
        for (xi, &i) in x.iter_mut().zip(&self.free) {
            *xi = q[i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Placement;

    #[test]
    fn hinged_and_clamped_edges_fix_the_right_coordinates() {
        let mesh = Mesh::new(1.0, 1.0, 2, 2, Placement::identity());
        let q = vec![0.5; mesh.n_coords()];
        let hinged = DofMap::new(&mesh, &[Support::Hinged(Edge::X0)]);
        // 3 nodes x (R + R_Y) x 3 components.
        assert_eq!(hinged.n_free(), mesh.n_coords() - 18);
        let node = mesh.node(0, 1);
        assert!(hinged.full_to_free[12 * node + 3].is_some()); // R_X free
        assert!(hinged.full_to_free[12 * node + 6].is_none()); // R_Y fixed
        let clamped = DofMap::new(&mesh, &[Support::Clamped(Edge::Y1), Support::Pinned(0)]);
        assert_eq!(clamped.n_free(), mesh.n_coords() - 36 - 3);
        let custom = DofMap::new(
            &mesh,
            &[Support::Coordinates {
                nodes: vec![4],
                slots: vec![Slot::Position],
                components: vec![2],
                offsets: vec![0.1],
            }],
        );
        assert_eq!(custom.n_free(), mesh.n_coords() - 1);
        assert!((custom.prescribed[12 * 4 + 2] - 0.1).abs() < 1e-15);
        let mut x = vec![0.0; custom.n_free()];
        custom.restrict(&q, &mut x);
        let mut back = vec![0.0; q.len()];
        custom.expand(&x, &mut back);
        assert!((back[12 * 4 + 2] - 0.1).abs() < 1e-15);
        assert_eq!(back[12 * 4 + 1], q[12 * 4 + 1]);
    }
}
