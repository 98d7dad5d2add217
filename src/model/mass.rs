//! The constant ANCF mass matrix `M = rho h integral S^T S dA`
//! (FORMULATION.md §2). It is `M_s (x) I3`, with `M_s` the scalar mass over
//! the nodal vectors; for a uniform structured mesh `M_s` is exactly the
//! Kronecker product `rho h (M_X (x) M_Y)` of the 1-D global Hermite mass
//! matrices (up to the ordering of the nodal vectors), which the tests check.

use crate::element::hermite::mass_1d;
use crate::mesh::Mesh;
use std::collections::BTreeMap;

/// The global 1-D Hermite mass matrix of `n` equal elements of length `len`
/// (unit density), dense, over the `2 (n + 1)` nodal values and slopes
/// ordered `value_0, slope_0, value_1, slope_1, ...`.
pub fn hermite_mass_global_1d(n: usize, len: f64) -> Vec<Vec<f64>> {
    let m = mass_1d(len);
    let size = 2 * (n + 1);
    let mut g = vec![vec![0.0; size]; size];
    for e in 0..n {
        for i in 0..4 {
            for j in 0..4 {
                g[2 * e + i][2 * e + j] += m[i][j];
            }
        }
    }
    g
}

/// The element mass matrix `rho h (M_s,e (x) I3)`, row-major `48 x 48` in
/// element order.
pub fn element_mass(mesh: &Mesh, areal_density: f64) -> Vec<f64> {
    let el = mesh.element();
    let me = el.mass_scalar();
    let nb = el.n_basis();
    let n = 3 * nb;
    let mut m = vec![0.0; n * n];
    for k in 0..nb {
        for l in 0..nb {
            for c in 0..3 {
                m[(3 * k + c) * n + 3 * l + c] = areal_density * me[k * nb + l];
            }
        }
    }
    m
}

/// The scalar mass matrix `M_s` (times `areal_density`), assembled from the
/// element matrices, as sorted rows `row -> (col -> value)` over the nodal
/// vectors (index `4 node + slot`).
pub fn scalar_mass(mesh: &Mesh, areal_density: f64) -> Vec<BTreeMap<usize, f64>> {
    let el = mesh.element();
    let me = el.mass_scalar();
    let nb = el.n_basis();
    let mut rows = vec![BTreeMap::new(); 4 * mesh.n_nodes()];
    for e in 0..mesh.n_elements() {
        let nodes = mesh.element_nodes(e);
        let global = |k: usize| 4 * nodes[k / 4] + k % 4;
        for i in 0..nb {
            for j in 0..nb {
                *rows[global(i)].entry(global(j)).or_insert(0.0) += areal_density * me[i * nb + j];
            }
        }
    }
    rows
}

/// A symmetric band matrix with `half` sub-diagonals (the 1-D Hermite mass
/// matrices have `half = 3`), with its Cholesky factor `A = L L^T`.
///
/// Products and solves act on many right-hand sides at once, laid out as
/// `b[i][r]` (`n x inner`, row-major): the innermost loop runs over
/// independent right-hand sides, so the recurrences of the banded
/// substitution do not serialize the arithmetic.
#[derive(Clone, Debug)]
pub struct BandCholesky {
    n: usize,
    half: usize,
    /// `a[i * (half + 1) + k]` = `A[i][i - half + k]` (lower band).
    a: Vec<f64>,
    /// `l[i * (half + 1) + k]` = `L[i][i - half + k]`.
    l: Vec<f64>,
    /// `1 / L[i][i]`.
    inv_diag: Vec<f64>,
}

impl BandCholesky {
    /// Factorize the dense symmetric `a` (only the band is read); `None`
    /// if it is not positive definite.
    pub fn new(a: &[Vec<f64>], half: usize) -> Option<Self> {
        assert!(half <= 8, "a narrow band: at most 8 sub-diagonals");
        let n = a.len();
        let w = half + 1;
        let mut l = vec![0.0; n * w];
        let mut band = vec![0.0; n * w];
        let get = |l: &[f64], i: usize, j: usize| if i >= j && i - j <= half { l[i * w + half + j - i] } else { 0.0 };
        for i in 0..n {
            for j in i.saturating_sub(half)..=i {
                band[i * w + half + j - i] = a[i][j];
                let mut s = a[i][j];
                for k in i.saturating_sub(half).max(j.saturating_sub(half))..j {
                    s -= get(&l, i, k) * get(&l, j, k);
                }
                let v = if i == j {
                    if s <= 0.0 {
                        return None;
                    }
                    s.sqrt()
                } else {
                    s / get(&l, j, j)
                };
                l[i * w + half + j - i] = v;
            }
        }
        let inv_diag = (0..n).map(|i| 1.0 / l[i * w + half]).collect();
        Some(Self { n, half, a: band, l, inv_diag })
    }

    /// `b <- A^-1 b` for the `inner` right-hand sides of `b[n][inner]`
    /// (forward, then backward substitution, row by row; each row is
    /// updated from the (at most `half`) rows it depends on in one pass).
    pub fn solve_blocks(&self, b: &mut [f64], inner: usize) {
        let (n, h, w) = (self.n, self.half, self.half + 1);
        debug_assert_eq!(b.len(), n * inner);
        let mut coef = [0.0; 8];
        for i in 0..n {
            let lo = i.saturating_sub(h);
            let (done, rest) = b.split_at_mut(i * inner);
            for (c, k) in coef.iter_mut().zip(lo..i) {
                *c = self.l[i * w + h + k - i];
            }
            update_row(&mut rest[..inner], &done[lo * inner..], inner, &coef[..i - lo], self.inv_diag[i]);
        }
        for i in (0..n).rev() {
            let hi = (i + h + 1).min(n);
            let (head, later) = b.split_at_mut((i + 1) * inner);
            for (c, k) in coef.iter_mut().zip(i + 1..hi) {
                *c = self.l[k * w + h + i - k];
            }
            update_row(&mut head[i * inner..], later, inner, &coef[..hi - i - 1], self.inv_diag[i]);
        }
    }

    /// `y = A x` for the `inner` columns of `x[n][inner]`.
    pub fn mul_blocks(&self, x: &[f64], y: &mut [f64], inner: usize) {
        let (n, h, w) = (self.n, self.half, self.half + 1);
        for i in 0..n {
            let yi = &mut y[i * inner..(i + 1) * inner];
            yi.fill(0.0);
            for k in i.saturating_sub(h)..(i + h + 1).min(n) {
                let aik = if k <= i { self.a[i * w + h + k - i] } else { self.a[k * w + h + i - k] };
                for (z, v) in yi.iter_mut().zip(&x[k * inner..(k + 1) * inner]) {
                    *z += aik * v;
                }
            }
        }
    }
}

/// `row <- (row - sum_k coef[k] rows[k]) * scale`, with `rows[k]` the
/// `k`-th block of `inner` numbers of `rows`: one pass over the row for up
/// to three terms (the half bandwidth of the Hermite mass matrices).
fn update_row(row: &mut [f64], rows: &[f64], inner: usize, coef: &[f64], scale: f64) {
    let r = |k: usize| &rows[k * inner..(k + 1) * inner];
    match *coef {
        [] => row.iter_mut().for_each(|x| *x *= scale),
        [c0] => {
            for (x, a) in row.iter_mut().zip(r(0)) {
                *x = (*x - c0 * a) * scale;
            }
        }
        [c0, c1] => {
            for ((x, a), b) in row.iter_mut().zip(r(0)).zip(r(1)) {
                *x = (*x - c0 * a - c1 * b) * scale;
            }
        }
        [c0, c1, c2] => {
            for (((x, a), b), c) in row.iter_mut().zip(r(0)).zip(r(1)).zip(r(2)) {
                *x = (*x - c0 * a - c1 * b - c2 * c) * scale;
            }
        }
        _ => {
            for (k, &c) in coef.iter().enumerate() {
                for (x, a) in row.iter_mut().zip(r(k)) {
                    *x -= c * a;
                }
            }
            row.iter_mut().for_each(|x| *x *= scale);
        }
    }
}

/// A map from the free coordinates to places in an arrangement, stored as
/// maximal runs `(first free coordinate, first place, length)` contiguous
/// on both sides (the nodal vectors of a node lie together on both), so that
/// moving a vector in or out is a few hundred slice copies.
#[derive(Clone, Debug)]
struct Runs(Vec<(usize, usize, usize)>);

impl Runs {
    fn new(places: impl Iterator<Item = usize>) -> Self {
        let mut runs: Vec<(usize, usize, usize)> = Vec::new();
        for (k, p) in places.enumerate() {
            match runs.last_mut() {
                Some((s, d, len)) if *s + *len == k && *d + *len == p => *len += 1,
                _ => runs.push((k, p, 1)),
            }
        }
        Self(runs)
    }

    /// `to[place(k)] = from[k]`.
    fn scatter(&self, from: &[f64], to: &mut [f64]) {
        for &(s, d, len) in &self.0 {
            to[d..d + len].copy_from_slice(&from[s..s + len]);
        }
    }

    /// `to[k] = scale * from[place(k)]`.
    fn gather(&self, from: &[f64], to: &mut [f64], scale: f64) {
        for &(s, d, len) in &self.0 {
            for (t, f) in to[s..s + len].iter_mut().zip(&from[d..d + len]) {
                *t = scale * f;
            }
        }
    }
}

/// `to[j][i][c] = from[i][j][c]` for `from` of `ni x nj` blocks of 3.
fn transpose3(from: &[f64], to: &mut [f64], ni: usize, nj: usize) {
    for (i, row) in from.chunks_exact(3 * nj).take(ni).enumerate() {
        for (j, v) in row.chunks_exact(3).enumerate() {
            let o = 3 * (j * ni + i);
            let t = &mut to[o..o + 3];
            t[0] = v[0];
            t[1] = v[1];
            t[2] = v[2];
        }
    }
}

/// The mass matrix of a uniform structured mesh whose supports remove
/// whole 1-D basis functions (free edges, hinged and clamped edges). Then
/// the free mass matrix is exactly `rho h (M_X[fx] (x) M_Y[fy]) (x) I3`
/// (FORMULATION.md §2), and `M b` and `M^-1 b` are, per component,
/// `rho h M_X B M_Y` and `M_X^-1 B M_Y^-1 / (rho h)` with `B` the vector
/// arranged as a `|fx| x |fy|` matrix: banded 1-D products or solves along
/// each direction, O(N) operations and memory. [`KroneckerMass::new`] says
/// `None` when the supports break the structure (a pinned node, chosen
/// coordinates), and the caller falls back to the sparse factorization.
#[derive(Clone, Debug)]
pub struct KroneckerMass {
    nx: usize,
    ny: usize,
    lx: BandCholesky,
    ly: BandCholesky,
    areal_density: f64,
    /// Where the free coordinates go in the arrangement `(i * ny + j) * 3 + c`,
    /// as runs that are contiguous on both sides...
    place: Runs,
    /// ...and in the transposed one, `(j * nx + i) * 3 + c`.
    place_t: Runs,
    work: Vec<f64>,
    work2: Vec<f64>,
}

impl KroneckerMass {
    /// The Kronecker solver for `dofs` on `mesh`, if the supports keep the
    /// tensor-product structure.
    pub fn new(mesh: &Mesh, dofs: &crate::model::DofMap, areal_density: f64) -> Option<Self> {
        let (a, b) = mesh.element().size();
        let (nbx, nby) = (2 * (mesh.nx + 1), 2 * (mesh.ny + 1));
        let slots = crate::element::plate48::SLOTS;
        let basis = |full: usize| {
            let node = full / 12;
            let (p, q) = slots[(full % 12) / 3];
            let (i, j) = (node % (mesh.nx + 1), node / (mesh.nx + 1));
            (2 * i + p, 2 * j + q)
        };
        // A 1-D basis function is removed when every coordinate on it is fixed.
        let mut free_x = vec![false; nbx];
        let mut free_y = vec![false; nby];
        for &d in &dofs.free {
            let (i, j) = basis(d);
            free_x[i] = true;
            free_y[j] = true;
        }
        for (full, f) in dofs.full_to_free.iter().enumerate() {
            let (i, j) = basis(full);
            if f.is_some() != (free_x[i] && free_y[j]) {
                return None;
            }
        }
        let fx: Vec<usize> = (0..nbx).filter(|&i| free_x[i]).collect();
        let fy: Vec<usize> = (0..nby).filter(|&j| free_y[j]).collect();
        let restrict = |m: Vec<Vec<f64>>, keep: &[usize]| -> Vec<Vec<f64>> {
            keep.iter().map(|&r| keep.iter().map(|&c| m[r][c]).collect()).collect()
        };
        let lx = BandCholesky::new(&restrict(hermite_mass_global_1d(mesh.nx, a), &fx), 3)?;
        let ly = BandCholesky::new(&restrict(hermite_mass_global_1d(mesh.ny, b), &fy), 3)?;
        let pos_x: Vec<usize> = {
            let mut p = vec![usize::MAX; nbx];
            for (k, &i) in fx.iter().enumerate() {
                p[i] = k;
            }
            p
        };
        let pos_y: Vec<usize> = {
            let mut p = vec![usize::MAX; nby];
            for (k, &j) in fy.iter().enumerate() {
                p[j] = k;
            }
            p
        };
        let place = Runs::new(dofs.free.iter().map(|&d| {
            let (i, j) = basis(d);
            (pos_x[i] * fy.len() + pos_y[j]) * 3 + d % 3
        }));
        let place_t = Runs::new(dofs.free.iter().map(|&d| {
            let (i, j) = basis(d);
            (pos_y[j] * fx.len() + pos_x[i]) * 3 + d % 3
        }));
        let size = 3 * fx.len() * fy.len();
        Some(Self {
            nx: fx.len(),
            ny: fy.len(),
            lx,
            ly,
            areal_density,
            place,
            place_t,
            work: vec![0.0; size],
            work2: vec![0.0; size],
        })
    }

    /// `b <- M^-1 b` over the free coordinates.
    pub fn solve(&mut self, b: &mut [f64]) {
        self.place.scatter(b, &mut self.work);
        // Along X for every (j, c) at once, then, transposed, along Y for
        // every (i, c) at once.
        self.lx.solve_blocks(&mut self.work, 3 * self.ny);
        transpose3(&self.work, &mut self.work2, self.nx, self.ny);
        self.ly.solve_blocks(&mut self.work2, 3 * self.nx);
        self.place_t.gather(&self.work2, b, 1.0 / self.areal_density);
    }

    /// `y = M x` over the free coordinates.
    pub fn mul(&mut self, x: &[f64], y: &mut [f64]) {
        self.place.scatter(x, &mut self.work);
        self.lx.mul_blocks(&self.work, &mut self.work2, 3 * self.ny);
        transpose3(&self.work2, &mut self.work, self.nx, self.ny);
        self.ly.mul_blocks(&self.work, &mut self.work2, 3 * self.nx);
        self.place_t.gather(&self.work2, y, self.areal_density);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Placement;

    #[test]
    fn total_mass_is_rho_h_area() {
        let mesh = Mesh::new(0.3, 0.3, 5, 4, Placement::identity());
        let rho_h = 7810.0 * 0.01;
        let m = scalar_mass(&mesh, rho_h);
        // A unit translation has nodal values 1 and zero slopes and twists:
        // its kinetic "mass" is the sum over value-slot entries.
        let total: f64 = (0..mesh.n_nodes())
            .flat_map(|a| (0..mesh.n_nodes()).map(move |b| (a, b)))
            .map(|(a, b)| m[4 * a].get(&(4 * b)).copied().unwrap_or(0.0))
            .sum();
        assert!((total - rho_h * 0.09).abs() < 1e-12 * total, "{total}");
        assert!((total - 7.029).abs() < 1e-3, "B1 plate mass 7.029 kg, got {total}");
    }

    #[test]
    fn global_mass_is_the_kronecker_product_of_1d_masses() {
        let (nx, ny) = (3, 2);
        let mesh = Mesh::new(0.6, 0.5, nx, ny, Placement::identity());
        let rho_h = 2.5;
        let m = scalar_mass(&mesh, rho_h);
        let (a, b) = mesh.element().size();
        let mx = hermite_mass_global_1d(nx, a);
        let my = hermite_mass_global_1d(ny, b);
        // Nodal vector (node (i, j), slot (p, q)) is 1-D basis (2i + p) x (2j + q).
        let slots = crate::element::plate48::SLOTS;
        let index = |i: usize, j: usize, s: usize| 4 * mesh.node(i, j) + s;
        let mut checked = 0;
        for i1 in 0..=nx {
            for j1 in 0..=ny {
                for (s1, &(p1, q1)) in slots.iter().enumerate() {
                    for i2 in 0..=nx {
                        for j2 in 0..=ny {
                            for (s2, &(p2, q2)) in slots.iter().enumerate() {
                                let kron = rho_h * mx[2 * i1 + p1][2 * i2 + p2] * my[2 * j1 + q1][2 * j2 + q2];
                                let got = m[index(i1, j1, s1)].get(&index(i2, j2, s2)).copied().unwrap_or(0.0);
                                assert!((got - kron).abs() < 1e-14, "{got} vs {kron}");
                                checked += 1;
                            }
                        }
                    }
                }
            }
        }
        assert_eq!(checked, (4 * 12usize).pow(2));
    }

    #[test]
    fn kronecker_solve_and_product_match_the_sparse_matrix() {
        use crate::formulation::{FormulationKind, Material};
        use crate::mesh::Edge;
        use crate::model::{Model, Support};
        let m = Material { youngs_modulus: 1.0e5, poisson_ratio: 0.3, density: 7810.0, thickness: 0.01 };
        let cases: Vec<(Vec<Support>, bool)> = vec![
            (vec![], true),
            (vec![Support::Hinged(Edge::X0)], true),
            (vec![Support::Clamped(Edge::Y1), Support::Hinged(Edge::X1)], true),
            (vec![Support::Pinned(0)], false),
        ];
        for (supports, structured) in cases {
            let mesh = Mesh::new(0.3, 0.2, 5, 3, Placement::identity());
            let f = FormulationKind::LocalCauchy.build(mesh.element(), &m, 5, (mesh.placement.e1, mesh.placement.e2));
            let model = Model::new(mesh, m, f, supports.clone(), &[]);
            let kron = KroneckerMass::new(&model.plates[0].mesh, &model.dofs, m.areal_density());
            assert_eq!(kron.is_some(), structured, "{supports:?}");
            let mass = model.mass_matrix();
            let sparse = crate::solver::linear::cholesky(&mass).unwrap();
            let b: Vec<f64> = (0..model.n_free()).map(|i| ((i as f64) * 0.77).sin()).collect();
            let mut x_sparse = b.clone();
            sparse.solve(&mut x_sparse).unwrap();
            if let Some(mut k) = kron {
                let mut x = b.clone();
                k.solve(&mut x);
                let worst = x.iter().zip(&x_sparse).map(|(a, c)| (a - c).abs()).fold(0.0, f64::max);
                let size = x_sparse.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                assert!(worst < 1e-10 * size, "{supports:?}: {worst} of {size}");
                let (mut y, mut y_sparse) = (vec![0.0; b.len()], vec![0.0; b.len()]);
                k.mul(&b, &mut y);
                mass.mul_vec(&b, &mut y_sparse);
                let worst = y.iter().zip(&y_sparse).map(|(a, c)| (a - c).abs()).fold(0.0, f64::max);
                let size = y_sparse.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                assert!(worst < 1e-13 * size, "{supports:?}: product {worst} of {size}");
            }
        }
    }
}
