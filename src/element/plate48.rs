//! The 48-coordinate bicubic Hermite rectangle (Bogner–Fox–Schmit), the thin
//! plate element of the seed (Dmitrochenko & Pogorelov 2003).
//!
//! Each of the four nodes carries `R, R_x, R_y, R_xy` (12 coordinates). The
//! 16 scalar shape functions are products of 1-D cubic Hermite functions
//! ([`super::hermite::cubic`]): for node `n` with corner `(i, j)` in
//! `{0, 1}^2` and nodal slot `(p, q)` (`p` = x-derivative order, `q` =
//! y-derivative order), `s = H_{2i+p}(x) H_{2j+q}(y)`. The element is
//! C1-conforming on rectangular meshes and reproduces rigid motions and
//! constant strain and curvature exactly.

use super::hermite::cubic;
use super::{PlateElement, ShapeDerivatives, D_N, D_X, D_XX, D_XY, D_Y, D_YY, MAX_BASIS};

/// Corner `(i, j)` of each local node.
pub const CORNERS: [(usize, usize); 4] = [(0, 0), (1, 0), (1, 1), (0, 1)];

/// Derivative orders `(p, q)` of each nodal slot: `R, R_x, R_y, R_xy`.
pub const SLOTS: [(usize, usize); 4] = [(0, 0), (1, 0), (0, 1), (1, 1)];

/// The bicubic Hermite rectangle of side lengths `a x b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plate48 {
    /// Side along local x \[m\].
    pub a: f64,
    /// Side along local y \[m\].
    pub b: f64,
}

impl Plate48 {
    /// An element of size `a x b` (both positive).
    pub fn new(a: f64, b: f64) -> Self {
        Self { a, b }
    }
}

impl PlateElement for Plate48 {
    fn nodes(&self) -> usize {
        4
    }

    fn basis_per_node(&self) -> usize {
        4
    }

    fn size(&self) -> (f64, f64) {
        (self.a, self.b)
    }

    fn exact_order(&self) -> usize {
        4
    }

    fn shape(&self, x: f64, y: f64) -> ShapeDerivatives {
        let hx = cubic(x, self.a);
        let hy = cubic(y, self.b);
        let mut d = [[0.0; MAX_BASIS]; 6];
        for (n, &(i, j)) in CORNERS.iter().enumerate() {
            for (s, &(p, q)) in SLOTS.iter().enumerate() {
                let k = 4 * n + s;
                let ix = 2 * i + p;
                let iy = 2 * j + q;
                d[D_N][k] = hx[0][ix] * hy[0][iy];
                d[D_X][k] = hx[1][ix] * hy[0][iy];
                d[D_Y][k] = hx[0][ix] * hy[1][iy];
                d[D_XX][k] = hx[2][ix] * hy[0][iy];
                d[D_YY][k] = hx[0][ix] * hy[2][iy];
                d[D_XY][k] = hx[1][ix] * hy[1][iy];
            }
        }
        ShapeDerivatives { d }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::element::hermite::mass_1d;

    #[test]
    fn partition_of_unity_and_nodal_interpolation() {
        let el = Plate48::new(0.4, 0.25);
        for &(x, y) in &[(0.0, 0.0), (0.13, 0.2), (0.4, 0.1), (0.31, 0.25)] {
            let s = el.shape(x, y);
            // Sum of the value functions is 1, their derivatives vanish.
            let sum: f64 = (0..4).map(|n| s.d[D_N][4 * n]).sum();
            assert!((sum - 1.0).abs() < 1e-14);
            for d in 1..6 {
                let sd: f64 = (0..4).map(|n| s.d[d][4 * n]).sum();
                assert!(sd.abs() < 1e-12);
            }
        }
        // At corner n, slot s function of node n is the only one with a unit
        // value of its own derivative.
        for (n, &(i, j)) in CORNERS.iter().enumerate() {
            let s = el.shape(i as f64 * el.a, j as f64 * el.b);
            for k in 0..16 {
                let own = |slot: usize| f64::from(u8::from(k == 4 * n + slot));
                assert!((s.d[D_N][k] - own(0)).abs() < 1e-14);
                assert!((s.d[D_X][k] - own(1)).abs() < 1e-14);
                assert!((s.d[D_Y][k] - own(2)).abs() < 1e-14);
                assert!((s.d[D_XY][k] - own(3)).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn mass_is_the_tensor_product_of_1d_masses() {
        let el = Plate48::new(0.4, 0.25);
        let m = el.mass_scalar();
        let mx = mass_1d(el.a);
        let my = mass_1d(el.b);
        for (n1, &(i1, j1)) in CORNERS.iter().enumerate() {
            for (s1, &(p1, q1)) in SLOTS.iter().enumerate() {
                for (n2, &(i2, j2)) in CORNERS.iter().enumerate() {
                    for (s2, &(p2, q2)) in SLOTS.iter().enumerate() {
                        let exact = mx[2 * i1 + p1][2 * i2 + p2] * my[2 * j1 + q1][2 * j2 + q2];
                        let got = m[(4 * n1 + s1) * 16 + 4 * n2 + s2];
                        assert!((got - exact).abs() < 1e-15, "{got} vs {exact}");
                    }
                }
            }
        }
    }
}
