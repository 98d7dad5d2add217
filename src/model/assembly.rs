//! Scatter and gather between element and global quantities, and the sparse
//! tangent over the free coordinates.
//!
//! The tangent's sparsity pattern (compressed sparse columns, both
//! triangles) is built once per model; every element carries a map from its
//! `48 x 48` local entries to positions in the value array, so assembling a
//! tangent is a plain indexed add with no search and no allocation.

use super::supports::DofMap;
use super::Plate;
use crate::formulation::NE;
use crate::mesh::{Mesh, COORDS_PER_NODE};

/// The free coordinates node by node in the nested-dissection order of the
/// node grid: split the grid along a line of nodes across its longer side
/// (no element couples the two halves), order each half the same way, the
/// line after them.
fn nested_dissection(mesh: &Mesh, dofs: &DofMap) -> Vec<usize> {
    fn dissect(i: (usize, usize), j: (usize, usize), nx1: usize, out: &mut Vec<usize>) {
        let (w, h) = (i.1 - i.0, j.1 - j.0);
        if w == 0 || h == 0 {
            return;
        }
        if w * h == 1 {
            out.push(j.0 * nx1 + i.0);
        } else if w >= h {
            let m = i.0 + w / 2;
            dissect((i.0, m), j, nx1, out);
            dissect((m + 1, i.1), j, nx1, out);
            out.extend((j.0..j.1).map(|jj| jj * nx1 + m));
        } else {
            let m = j.0 + h / 2;
            dissect(i, (j.0, m), nx1, out);
            dissect(i, (m + 1, j.1), nx1, out);
            out.extend((i.0..i.1).map(|ii| m * nx1 + ii));
        }
    }
    let nx1 = mesh.nx + 1;
    let mut nodes = Vec::with_capacity(mesh.n_nodes());
    dissect((0, nx1), (0, mesh.ny + 1), nx1, &mut nodes);
    debug_assert_eq!(nodes.len(), mesh.n_nodes());
    let free = |node: usize| (0..COORDS_PER_NODE).filter_map(move |k| dofs.full_to_free[COORDS_PER_NODE * node + k]);
    nodes.into_iter().flat_map(free).collect()
}

/// Marks a local entry that touches a prescribed coordinate.
const NONE: u32 = u32::MAX;

/// A sparse matrix over the free coordinates with a fixed pattern.
#[derive(Clone, Debug)]
pub struct SparseTangent {
    /// Dimension (number of free coordinates).
    pub n: usize,
    /// Column pointers (`n + 1`).
    pub col_ptr: Vec<usize>,
    /// Row indices, sorted within each column.
    pub row_idx: Vec<usize>,
    /// Values, aligned with `row_idx`.
    pub values: Vec<f64>,
    /// Per element, `NE * NE` positions into `values` (row-major local
    /// `(i, j)` -> entry `(row = dof_i, col = dof_j)`), `NONE` if fixed.
    element_map: Vec<u32>,
    /// See [`SparseTangent::fill_order`].
    fill_order: Vec<usize>,
}

impl SparseTangent {
    /// Build the pattern of all element couplings between free coordinates
    /// of the plates, numbered side by side (`dofs` their joint map,
    /// [`DofMap::concat`]); element `e` of plate `p` is entry
    /// `p.elements.start + e`.
    pub fn new(plates: &[Plate], dofs: &DofMap) -> Self {
        let n = dofs.n_free();
        let mut cols: Vec<Vec<usize>> = vec![Vec::new(); n];
        let elements = || plates.iter().flat_map(|p| (0..p.mesh.n_elements()).map(move |e| p.element_dofs(e)));
        let free_of = |d: [usize; NE]| -> [Option<usize>; NE] { d.map(|d| dofs.full_to_free[d]) };
        for d in elements() {
            let f = free_of(d);
            for c in f.iter().flatten() {
                cols[*c].extend(f.iter().flatten());
            }
        }
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0);
        for col in &mut cols {
            col.sort_unstable();
            col.dedup();
            row_idx.extend_from_slice(col);
            col_ptr.push(row_idx.len());
        }
        assert!(row_idx.len() < NONE as usize, "tangent too large for 32-bit entry maps");
        let n_elements: usize = plates.iter().map(|p| p.mesh.n_elements()).sum();
        let mut element_map = vec![NONE; n_elements * NE * NE];
        for (e, d) in elements().enumerate() {
            let f = free_of(d);
            let map = &mut element_map[e * NE * NE..(e + 1) * NE * NE];
            for (j, cj) in f.iter().enumerate() {
                let Some(cj) = cj else { continue };
                let rows = &row_idx[col_ptr[*cj]..col_ptr[cj + 1]];
                for (i, ri) in f.iter().enumerate() {
                    let Some(ri) = ri else { continue };
                    let pos = rows.binary_search(ri).expect("pattern holds every element coupling");
                    map[i * NE + j] = (col_ptr[*cj] + pos) as u32;
                }
            }
        }
        let values = vec![0.0; row_idx.len()];
        // No element couples two plates: each is dissected on its own.
        let fill_order = plates
            .iter()
            .flat_map(|p| nested_dissection(&p.mesh, &p.dofs).into_iter().map(move |i| p.free.start + i))
            .collect();
        Self { n, col_ptr, row_idx, values, element_map, fill_order }
    }

    /// A fill-reducing elimination order of the free coordinates for sparse
    /// Cholesky: a nested dissection of the node grid (each node's
    /// coordinates together), `fill_order[k]` the coordinate eliminated
    /// `k`-th. On B3's 25 x 25 mesh it needs 8 % fewer flops than faer's AMD.
    pub fn fill_order(&self) -> &[usize] {
        &self.fill_order
    }

    /// Its entries `(row, column, value)`, column by column.
    pub fn entries(&self) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
        (0..self.n).flat_map(move |j| {
            (self.col_ptr[j]..self.col_ptr[j + 1]).map(move |k| (self.row_idx[k], j, self.values[k]))
        })
    }

    /// Set every value to zero (pattern kept).
    pub fn clear(&mut self) {
        self.values.fill(0.0);
    }

    /// Add `scale * ke` (row-major `48 x 48`, element order) of element `e`
    /// (numbered over all plates, [`SparseTangent::new`]).
    pub fn add_element(&mut self, e: usize, ke: &[f64], scale: f64) {
        let map = &self.element_map[e * NE * NE..(e + 1) * NE * NE];
        for (m, k) in map.iter().zip(ke) {
            if *m != NONE {
                self.values[*m as usize] += scale * k;
            }
        }
    }

    /// `y = A x`.
    pub fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        y.fill(0.0);
        for c in 0..self.n {
            for p in self.col_ptr[c]..self.col_ptr[c + 1] {
                y[self.row_idx[p]] += self.values[p] * x[c];
            }
        }
    }

    /// `y = A x` for a symmetric `A`, as `A^T x`: one dot product per
    /// column (a gather, no scattered writes), the columns in parallel.
    pub fn mul_symmetric(&self, x: &[f64], y: &mut [f64]) {
        use rayon::prelude::*;
        y.par_iter_mut().enumerate().with_min_len(256).for_each(|(c, yc)| {
            let range = self.col_ptr[c]..self.col_ptr[c + 1];
            *yc = self.row_idx[range.clone()].iter().zip(&self.values[range]).map(|(r, v)| v * x[*r]).sum();
        });
    }

    /// Largest `|A - A^T|` entry relative to the largest `|A|` entry.
    pub fn asymmetry(&self) -> f64 {
        let mut amax = 0.0f64;
        let mut dmax = 0.0f64;
        for c in 0..self.n {
            for p in self.col_ptr[c]..self.col_ptr[c + 1] {
                let r = self.row_idx[p];
                amax = amax.max(self.values[p].abs());
                let rows = &self.row_idx[self.col_ptr[r]..self.col_ptr[r + 1]];
                if let Ok(q) = rows.binary_search(&c) {
                    dmax = dmax.max((self.values[p] - self.values[self.col_ptr[r] + q]).abs());
                }
            }
        }
        if amax > 0.0 {
            dmax / amax
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{Edge, Placement};
    use crate::model::Support;

    #[test]
    fn fill_order_is_a_nested_dissection_of_the_free_coordinates() {
        let mesh = Mesh::new(1.0, 0.5, 6, 3, Placement::identity());
        let dofs = DofMap::new(&mesh, &[Support::Hinged(Edge::X0)]);
        let order = nested_dissection(&mesh, &dofs);
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..dofs.n_free()).collect::<Vec<_>>());
        // The 7 x 4 node grid is split at node column 3, eliminated last.
        let last: Vec<usize> =
            (0..4).map(|j| mesh.node(3, j)).flat_map(|node| (0..12).map(move |k| 12 * node + k)).collect();
        let last: Vec<usize> = last.iter().map(|&d| dofs.full_to_free[d].unwrap()).collect();
        assert_eq!(&order[order.len() - last.len()..], &last[..]);
    }
}
