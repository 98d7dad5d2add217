//! The finite element: shape functions, mass and field evaluation of a thin
//! plate element in absolute nodal coordinates.
//!
//! An element maps its nodal coordinates `e` (global, `3 * n_basis` numbers,
//! ordered basis-major: `e[3k + c]` is component `c` of the `k`-th nodal
//! vector) to the mid-surface position `r(x, y) = sum_k s_k(x, y) e_k`
//! (FORMULATION.md §2). Elements know nothing of strain measures or of time
//! integration; formulations and solvers build on the [`PlateElement`] trait.

pub mod hermite;
pub mod plate48;
pub mod quadrature;

pub use plate48::Plate48;
pub use quadrature::GaussRule;

use crate::math::Vec3;

/// Largest number of scalar shape functions of any element (16 for the
/// 48-coordinate rectangle; 12 for a 36-coordinate one).
pub const MAX_BASIS: usize = 16;

/// Shape functions and their derivatives at one point of an element.
///
/// Row `d` of [`ShapeDerivatives::d`] holds, for every scalar shape function,
/// the quantity named by the `D_*` constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapeDerivatives {
    /// `d[D_*][k]` for shape function `k`.
    pub d: [[f64; MAX_BASIS]; 6],
}

/// Index of the value row in [`ShapeDerivatives::d`].
pub const D_N: usize = 0;
/// Index of `d/dx`.
pub const D_X: usize = 1;
/// Index of `d/dy`.
pub const D_Y: usize = 2;
/// Index of `d2/dx2`.
pub const D_XX: usize = 3;
/// Index of `d2/dy2`.
pub const D_YY: usize = 4;
/// Index of `d2/dxdy`.
pub const D_XY: usize = 5;

/// What a plate element offers to formulations, loads and output.
///
/// Local coordinates `(x, y)` run over `[0, a] x [0, b]` with `(a, b)` =
/// [`PlateElement::size`]; local node `n` sits at corner `n` of
/// `(0,0), (a,0), (a,b), (0,b)`.
pub trait PlateElement: Send + Sync + std::fmt::Debug {
    /// Number of nodes.
    fn nodes(&self) -> usize;
    /// Scalar shape functions (nodal vectors) per node.
    fn basis_per_node(&self) -> usize;
    /// Element side lengths `(a, b)` \[m\].
    fn size(&self) -> (f64, f64);
    /// Shape functions and derivatives at local `(x, y)`.
    fn shape(&self, x: f64, y: f64) -> ShapeDerivatives;
    /// Gauss points per direction that integrate the mass matrix and the
    /// linear stiffness exactly.
    fn exact_order(&self) -> usize;

    /// Total scalar shape functions, `nodes * basis_per_node`.
    fn n_basis(&self) -> usize {
        self.nodes() * self.basis_per_node()
    }

    /// Number of element coordinates, `3 * n_basis`.
    fn n_coords(&self) -> usize {
        3 * self.n_basis()
    }

    /// The scalar mass matrix `integral s s^T dA` (unit areal density),
    /// row-major `n_basis x n_basis`; the element mass matrix is
    /// `rho h (this (x) I3)`.
    fn mass_scalar(&self) -> Vec<f64> {
        let nb = self.n_basis();
        let mut m = vec![0.0; nb * nb];
        for (x, y, w) in self.gauss_points(self.exact_order()) {
            let s = self.shape(x, y);
            for i in 0..nb {
                for j in 0..nb {
                    m[i * nb + j] += w * s.d[D_N][i] * s.d[D_N][j];
                }
            }
        }
        m
    }

    /// Tensor-product Gauss points `(x, y, weight * dA)` of order `n` per
    /// direction over the element.
    fn gauss_points(&self, n: usize) -> Vec<(f64, f64, f64)> {
        let (a, b) = self.size();
        let rule = GaussRule::new(n);
        let mut pts = Vec::with_capacity(n * n);
        for (px, wx) in rule.points.iter().zip(&rule.weights) {
            for (py, wy) in rule.points.iter().zip(&rule.weights) {
                pts.push((px * a, py * b, wx * wy * a * b));
            }
        }
        pts
    }
}

/// Mid-surface position and derivatives at one point.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Field {
    /// `r`
    pub r: Vec3,
    /// `dr/dx`
    pub r_x: Vec3,
    /// `dr/dy`
    pub r_y: Vec3,
    /// `d2r/dx2`
    pub r_xx: Vec3,
    /// `d2r/dy2`
    pub r_yy: Vec3,
    /// `d2r/dxdy`
    pub r_xy: Vec3,
}

impl Field {
    /// Interpolate `r` and its derivatives from element coordinates `e`
    /// (`e[3k + c]`) with the shape functions `s`.
    pub fn interpolate(s: &ShapeDerivatives, e: &[f64]) -> Self {
        let nb = e.len() / 3;
        let mut out = [[0.0; 3]; 6];
        for k in 0..nb {
            let ek = [e[3 * k], e[3 * k + 1], e[3 * k + 2]];
            for (d, o) in out.iter_mut().enumerate() {
                let sk = s.d[d][k];
                o[0] += sk * ek[0];
                o[1] += sk * ek[1];
                o[2] += sk * ek[2];
            }
        }
        Self { r: out[D_N], r_x: out[D_X], r_y: out[D_Y], r_xx: out[D_XX], r_yy: out[D_YY], r_xy: out[D_XY] }
    }

    /// Unit normal `r_x x r_y / |r_x x r_y|` (zero if degenerate).
    pub fn normal(&self) -> Vec3 {
        crate::math::normalized(&crate::math::cross(&self.r_x, &self.r_y)).unwrap_or([0.0; 3])
    }

    /// Green–Lagrange membrane strain tensor `(E_xx, E_yy, E_xy)`,
    /// `E_ab = (r_a . r_b - delta_ab) / 2`, of a surface whose material
    /// coordinates are arc lengths of the flat reference.
    pub fn membrane_strain(&self) -> [f64; 3] {
        use crate::math::dot;
        [
            0.5 * (dot(&self.r_x, &self.r_x) - 1.0),
            0.5 * (dot(&self.r_y, &self.r_y) - 1.0),
            0.5 * dot(&self.r_x, &self.r_y),
        ]
    }

    /// Kirchhoff–Love curvature tensor `(k_xx, k_yy, k_xy)`, `k_ab = n . r_ab`.
    pub fn curvature(&self) -> [f64; 3] {
        use crate::math::dot;
        let n = self.normal();
        [dot(&n, &self.r_xx), dot(&n, &self.r_yy), dot(&n, &self.r_xy)]
    }
}
