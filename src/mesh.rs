//! Structured mesh of a rectangular plate: nodes, elements, edges, material
//! points, and the placement of the flat reference configuration in space.
//!
//! The plate occupies the material rectangle `[0, Lx] x [0, Ly]`, cut into
//! `nx x ny` equal elements. Node `(i, j)` (`i` along X) has index
//! `j (nx + 1) + i` and carries `12` global coordinates
//! `R, R_X, R_Y, R_XY` (FORMULATION.md §1): coordinate `12 n + 3 s + c` is
//! component `c` of slot `s` of node `n`. In the reference configuration
//! `R = origin + X e1 + Y e2`, `R_X = e1`, `R_Y = e2`, `R_XY = 0`.

use crate::element::{Field, Plate48, PlateElement};
use crate::math::{add, cross, dot, normalized, scale, sub, Vec3};

/// One of the four straight edges of the plate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Edge {
    /// `X = 0`
    X0,
    /// `X = Lx`
    X1,
    /// `Y = 0`
    Y0,
    /// `Y = Ly`
    Y1,
}

impl Edge {
    /// Parse `"x0" | "x1" | "y0" | "y1"`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "x0" => Some(Self::X0),
            "x1" => Some(Self::X1),
            "y0" => Some(Self::Y0),
            "y1" => Some(Self::Y1),
            _ => None,
        }
    }

    /// `true` for the edges `X = const` (which run along Y).
    pub fn runs_along_y(self) -> bool {
        matches!(self, Self::X0 | Self::X1)
    }
}

/// Where the flat reference rectangle sits in space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    /// Position of material point `(0, 0)` \[m\].
    pub origin: Vec3,
    /// Unit direction of material X.
    pub e1: Vec3,
    /// Unit direction of material Y (orthogonal to `e1`).
    pub e2: Vec3,
}

impl Placement {
    /// The identity placement: material X, Y along global X, Y.
    pub fn identity() -> Self {
        Self { origin: [0.0; 3], e1: [1.0, 0.0, 0.0], e2: [0.0, 1.0, 0.0] }
    }

    /// Placement from an origin and two axis directions: `x_axis` is
    /// normalized, `y_axis` is orthogonalized against it (Gram–Schmidt) and
    /// normalized. `None` if the axes are zero or parallel.
    pub fn new(origin: Vec3, x_axis: Vec3, y_axis: Vec3) -> Option<Self> {
        let e1 = normalized(&x_axis)?;
        let y = sub(&y_axis, &scale(dot(&y_axis, &e1), &e1));
        if crate::math::norm(&y) < 1e-9 * crate::math::norm(&y_axis) {
            return None;
        }
        let e2 = normalized(&y)?;
        Some(Self { origin, e1, e2 })
    }

    /// The reference normal `e1 x e2`.
    pub fn normal(&self) -> Vec3 {
        cross(&self.e1, &self.e2)
    }

    /// Spatial position of material point `(X, Y)` in the reference.
    pub fn position(&self, x: f64, y: f64) -> Vec3 {
        add(&self.origin, &add(&scale(x, &self.e1), &scale(y, &self.e2)))
    }
}

/// A structured mesh of equal 48-coordinate Hermite rectangles.
#[derive(Clone, Debug)]
pub struct Mesh {
    /// Material size `Lx` \[m\].
    pub lx: f64,
    /// Material size `Ly` \[m\].
    pub ly: f64,
    /// Elements along X.
    pub nx: usize,
    /// Elements along Y.
    pub ny: usize,
    /// Reference placement in space.
    pub placement: Placement,
    element: Plate48,
}

/// Coordinates carried by one node (`R, R_X, R_Y, R_XY`).
pub const COORDS_PER_NODE: usize = 12;

impl Mesh {
    /// A mesh of `nx x ny` elements over `[0, lx] x [0, ly]`.
    ///
    /// # Panics
    /// If a size is not positive or an element count is zero: the scenario
    /// layer rejects those with a message before a mesh is built.
    pub fn new(lx: f64, ly: f64, nx: usize, ny: usize, placement: Placement) -> Self {
        assert!(lx > 0.0 && ly > 0.0 && nx > 0 && ny > 0, "invalid mesh dimensions");
        let element = Plate48::new(lx / nx as f64, ly / ny as f64);
        Self { lx, ly, nx, ny, placement, element }
    }

    /// The (single, shared) element of this uniform mesh.
    pub fn element(&self) -> &dyn PlateElement {
        &self.element
    }

    /// Number of nodes, `(nx + 1)(ny + 1)`.
    pub fn n_nodes(&self) -> usize {
        (self.nx + 1) * (self.ny + 1)
    }

    /// Number of elements, `nx ny`.
    pub fn n_elements(&self) -> usize {
        self.nx * self.ny
    }

    /// Number of global coordinates, `12 n_nodes`.
    pub fn n_coords(&self) -> usize {
        COORDS_PER_NODE * self.n_nodes()
    }

    /// Index of node `(i, j)`.
    pub fn node(&self, i: usize, j: usize) -> usize {
        j * (self.nx + 1) + i
    }

    /// Material coordinates `(X, Y)` of node `n`.
    pub fn node_material(&self, n: usize) -> (f64, f64) {
        let i = n % (self.nx + 1);
        let j = n / (self.nx + 1);
        (i as f64 * self.element.a, j as f64 * self.element.b)
    }

    /// Element `(ie, je)` index.
    pub fn element_index(&self, ie: usize, je: usize) -> usize {
        je * self.nx + ie
    }

    /// The four nodes of element `e`, in local order
    /// `(0,0), (a,0), (a,b), (0,b)`.
    pub fn element_nodes(&self, e: usize) -> [usize; 4] {
        let ie = e % self.nx;
        let je = e / self.nx;
        [self.node(ie, je), self.node(ie + 1, je), self.node(ie + 1, je + 1), self.node(ie, je + 1)]
    }

    /// Material coordinates of the local origin (corner `(0, 0)`) of element `e`.
    pub fn element_origin(&self, e: usize) -> (f64, f64) {
        let ie = e % self.nx;
        let je = e / self.nx;
        (ie as f64 * self.element.a, je as f64 * self.element.b)
    }

    /// Global coordinate indices of element `e`, in element order
    /// (`3 (4 n + s) + c` for local node `n`, slot `s`, component `c`).
    pub fn element_dofs(&self, e: usize) -> [usize; 48] {
        let nodes = self.element_nodes(e);
        let mut dofs = [0; 48];
        for (n, &node) in nodes.iter().enumerate() {
            for k in 0..COORDS_PER_NODE {
                dofs[COORDS_PER_NODE * n + k] = COORDS_PER_NODE * node + k;
            }
        }
        dofs
    }

    /// Copy the coordinates of element `e` out of the global vector `q`.
    pub fn gather(&self, e: usize, q: &[f64], out: &mut [f64; 48]) {
        for (o, &d) in out.iter_mut().zip(self.element_dofs(e).iter()) {
            *o = q[d];
        }
    }

    /// The reference configuration: `R = origin + X e1 + Y e2`, `R_X = e1`,
    /// `R_Y = e2`, `R_XY = 0`.
    pub fn reference_coordinates(&self) -> Vec<f64> {
        let p = &self.placement;
        let mut q = vec![0.0; self.n_coords()];
        for n in 0..self.n_nodes() {
            let (x, y) = self.node_material(n);
            let r = p.position(x, y);
            let base = COORDS_PER_NODE * n;
            q[base..base + 3].copy_from_slice(&r);
            q[base + 3..base + 6].copy_from_slice(&p.e1);
            q[base + 6..base + 9].copy_from_slice(&p.e2);
        }
        q
    }

    /// Tolerance for "on a node / inside the plate" tests [m].
    fn tol(&self) -> f64 {
        1e-9 * self.element.a.min(self.element.b)
    }

    /// `true` if material point `(X, Y)` lies on the plate (within a
    /// relative tolerance of 1e-9 of an element side).
    pub fn contains(&self, x: f64, y: f64) -> bool {
        let t = self.tol();
        x >= -t && x <= self.lx + t && y >= -t && y <= self.ly + t
    }

    /// The element holding material point `(X, Y)` and the local
    /// coordinates there, or `None` if the point is off the plate.
    pub fn locate(&self, x: f64, y: f64) -> Option<(usize, f64, f64)> {
        if !self.contains(x, y) || !x.is_finite() || !y.is_finite() {
            return None;
        }
        let (a, b) = (self.element.a, self.element.b);
        let ie = ((x / a).floor().max(0.0) as usize).min(self.nx - 1);
        let je = ((y / b).floor().max(0.0) as usize).min(self.ny - 1);
        let lx = (x - ie as f64 * a).clamp(0.0, a);
        let ly = (y - je as f64 * b).clamp(0.0, b);
        Some((self.element_index(ie, je), lx, ly))
    }

    /// The node at material point `(X, Y)`, or `None` if no node is there.
    pub fn node_at(&self, x: f64, y: f64) -> Option<usize> {
        if !self.contains(x, y) {
            return None;
        }
        let fi = x / self.element.a;
        let fj = y / self.element.b;
        let (i, j) = (fi.round(), fj.round());
        let t = 1e-9;
        ((fi - i).abs() < t && (fj - j).abs() < t).then(|| self.node(i as usize, j as usize))
    }

    /// The nodes of an edge, in order along it.
    pub fn edge_nodes(&self, edge: Edge) -> Vec<usize> {
        match edge {
            Edge::X0 => (0..=self.ny).map(|j| self.node(0, j)).collect(),
            Edge::X1 => (0..=self.ny).map(|j| self.node(self.nx, j)).collect(),
            Edge::Y0 => (0..=self.nx).map(|i| self.node(i, 0)).collect(),
            Edge::Y1 => (0..=self.nx).map(|i| self.node(i, self.ny)).collect(),
        }
    }

    /// The elements along an edge, in order.
    pub fn edge_elements(&self, edge: Edge) -> Vec<usize> {
        match edge {
            Edge::X0 => (0..self.ny).map(|j| self.element_index(0, j)).collect(),
            Edge::X1 => (0..self.ny).map(|j| self.element_index(self.nx - 1, j)).collect(),
            Edge::Y0 => (0..self.nx).map(|i| self.element_index(i, 0)).collect(),
            Edge::Y1 => (0..self.nx).map(|i| self.element_index(i, self.ny - 1)).collect(),
        }
    }

    /// Position, slopes and curvature vectors of material point `(X, Y)` in
    /// the configuration `q`, or `None` if the point is off the plate.
    pub fn field(&self, q: &[f64], x: f64, y: f64) -> Option<Field> {
        let (e, lx, ly) = self.locate(x, y)?;
        let mut qe = [0.0; 48];
        self.gather(e, q, &mut qe);
        Some(Field::interpolate(&self.element.shape(lx, ly), &qe))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::norm;

    fn mesh() -> Mesh {
        let p = Placement::new([0.1, -0.2, 0.3], [1.0, 1.0, 0.0], [0.0, 1.0, 1.0]).unwrap();
        Mesh::new(0.6, 0.4, 3, 2, p)
    }

    #[test]
    fn counts_and_indices() {
        let m = Mesh::new(0.3, 0.3, 25, 25, Placement::identity());
        assert_eq!(m.n_nodes(), 676);
        assert_eq!(m.n_coords(), 8112);
        let m = mesh();
        assert_eq!(m.element_nodes(4), [5, 6, 10, 9]);
        assert_eq!(m.node_at(0.4, 0.2), Some(6));
        assert_eq!(m.node_at(0.41, 0.2), None);
        assert_eq!(m.edge_nodes(Edge::X1), vec![3, 7, 11]);
        assert_eq!(m.edge_elements(Edge::Y1), vec![3, 4, 5]);
        assert!(m.locate(0.61, 0.1).is_none());
    }

    #[test]
    fn reference_field_is_the_placement_everywhere() {
        let m = mesh();
        let q = m.reference_coordinates();
        let p = m.placement;
        assert!(dot(&p.e1, &p.e2).abs() < 1e-15);
        for &(x, y) in &[(0.0, 0.0), (0.17, 0.33), (0.6, 0.4), (0.2, 0.2)] {
            let f = m.field(&q, x, y).unwrap();
            assert!(norm(&sub(&f.r, &p.position(x, y))) < 1e-14);
            assert!(norm(&sub(&f.r_x, &p.e1)) < 1e-14);
            assert!(norm(&sub(&f.r_y, &p.e2)) < 1e-14);
            assert!(norm(&f.r_xx) + norm(&f.r_yy) + norm(&f.r_xy) < 1e-12);
            assert!(norm(&sub(&f.normal(), &p.normal())) < 1e-14);
        }
    }

    #[test]
    fn fields_are_c1_across_element_edges() {
        // A smooth but non-polynomial nodal field: C0 and C1 continuity
        // across element boundaries must hold for any nodal values.
        let m = mesh();
        let mut q = m.reference_coordinates();
        for (i, v) in q.iter_mut().enumerate() {
            *v += 0.05 * ((i as f64) * 0.37).sin();
        }
        let eps = 1e-10;
        // Across X = 0.2 (between element columns) and Y = 0.2 (rows).
        for &y in &[0.05, 0.13, 0.31] {
            let l = m.field(&q, 0.2 - eps, y).unwrap();
            let r = m.field(&q, 0.2 + eps, y).unwrap();
            assert!(norm(&sub(&l.r, &r.r)) < 1e-8);
            assert!(norm(&sub(&l.r_x, &r.r_x)) < 1e-8);
            assert!(norm(&sub(&l.r_y, &r.r_y)) < 1e-8);
        }
        for &x in &[0.05, 0.27, 0.55] {
            let l = m.field(&q, x, 0.2 - eps).unwrap();
            let r = m.field(&q, x, 0.2 + eps).unwrap();
            assert!(norm(&sub(&l.r, &r.r)) < 1e-8);
            assert!(norm(&sub(&l.r_x, &r.r_x)) < 1e-8);
            assert!(norm(&sub(&l.r_y, &r.r_y)) < 1e-8);
        }
    }
}
