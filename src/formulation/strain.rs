//! Strain energies of the seed's local-frame method, in the element frame
//! (FORMULATION.md §4). With `u(x, y) = S(x, y) q` the local displacement
//! (`u1, u2` in-plane, `u3` normal) and `C` the plane-stress matrix:
//!
//! - Cauchy (linear): `eps = (u1,x, u2,y, u1,y + u2,x)`,
//!   `kap = (u3,xx, u3,yy, 2 u3,xy)`; `U = 1/2 q^T K q` with `K` constant,
//!   membrane and bending decoupled. `K` is integrated exactly (4 x 4 Gauss)
//!   once per element shape and shared by all elements of that shape.
//! - von Kármán: `eps = (u1,x + u3,x^2/2, u2,y + u3,y^2/2, u1,y + u2,x +
//!   u3,x u3,y)`, bending as Cauchy. `U` is a quartic polynomial in `q`. The
//!   shape-function derivatives at the Gauss points are tabulated once per
//!   element shape. The membrane integrand is of degree 12 in each direction;
//!   `order x order` Gauss points (default [`VON_KARMAN_DEFAULT_ORDER`] = 5)
//!   integrate the linear part and the cubic coupling terms (degree <= 9)
//!   exactly and the quartic `|grad u3|^4` term approximately; 7 would be
//!   exact. The tests show that 5 and 7 differ by less than 1e-5 in the
//!   energy of a large-deflection state.
//!
//! Both return `lambda = dU/dq`: the Lagrange multipliers of the artificial
//! constraints, in closed form (see [`super::local_frame`]).

use super::dual::Real;
use super::{Material, NE};
use crate::element::{PlateElement, D_X, D_XX, D_XY, D_Y, D_YY};

/// Scalar shape functions of the element.
const NB: usize = NE / 3;

/// Membrane stiffness over the in-plane components, index `2k + c`.
pub type MembraneStiffness = [[f64; 2 * NB]; 2 * NB];
/// Bending stiffness over the normal components.
pub type BendingStiffness = [[f64; NB]; NB];

/// Default Gauss order of the von Kármán membrane energy.
pub const VON_KARMAN_DEFAULT_ORDER: usize = 5;

/// One tabulated Gauss point: weight times area and the first derivatives.
#[derive(Clone, Debug)]
struct Point {
    w: f64,
    nx: [f64; NB],
    ny: [f64; NB],
}

/// A strain model in the element frame, with its tables for one element
/// shape.
#[derive(Clone, Debug)]
pub struct StrainModel(Model);

#[derive(Clone, Debug)]
enum Model {
    /// Linear (Cauchy) strain: constant stiffness.
    Cauchy {
        /// Membrane stiffness over `(k, c)`, `c` in `{0, 1}`, index `2k + c` (32 x 32).
        km: Box<[[f64; 2 * NB]; 2 * NB]>,
        /// Bending stiffness over the normal components (16 x 16).
        kb: Box<[[f64; NB]; NB]>,
    },
    /// von Kármán strain: membrane at Gauss points, bending constant.
    VonKarman {
        /// Tabulated Gauss points.
        points: Vec<Point>,
        /// Membrane stiffness `h C`.
        cm: [[f64; 3]; 3],
        /// Bending stiffness over the normal components (16 x 16).
        kb: Box<[[f64; NB]; NB]>,
    },
}

/// `integral B^T D B` with `B` the 3 x n strain-displacement matrix built by
/// `b(point) -> rows` at the exact Gauss points.
fn stiffness<const N: usize>(
    element: &dyn PlateElement,
    d: &[[f64; 3]; 3],
    b: impl Fn(&crate::element::ShapeDerivatives) -> [[f64; N]; 3],
) -> Box<[[f64; N]; N]> {
    let mut k = Box::new([[0.0; N]; N]);
    for (x, y, w) in element.gauss_points(element.exact_order()) {
        let bm = b(&element.shape(x, y));
        for i in 0..N {
            for j in 0..N {
                let mut s = 0.0;
                for r in 0..3 {
                    for c in 0..3 {
                        s += bm[r][i] * d[r][c] * bm[c][j];
                    }
                }
                k[i][j] += w * s;
            }
        }
    }
    k
}

fn bending(element: &dyn PlateElement, material: &Material) -> Box<[[f64; NB]; NB]> {
    let h = material.thickness;
    let d = material.plane_stress().map(|r| r.map(|v| v * h * h * h / 12.0));
    stiffness::<NB>(element, &d, |s| {
        let mut b = [[0.0; NB]; 3];
        for k in 0..NB {
            b[0][k] = s.d[D_XX][k];
            b[1][k] = s.d[D_YY][k];
            b[2][k] = 2.0 * s.d[D_XY][k];
        }
        b
    })
}

impl StrainModel {
    /// The Cauchy model of elements shaped like `element`.
    pub fn cauchy(element: &dyn PlateElement, material: &Material) -> Self {
        let h = material.thickness;
        let d = material.plane_stress().map(|r| r.map(|v| v * h));
        let km = stiffness::<{ 2 * NB }>(element, &d, |s| {
            let mut b = [[0.0; 2 * NB]; 3];
            for k in 0..NB {
                b[0][2 * k] = s.d[D_X][k];
                b[2][2 * k] = s.d[D_Y][k];
                b[1][2 * k + 1] = s.d[D_Y][k];
                b[2][2 * k + 1] = s.d[D_X][k];
            }
            b
        });
        Self(Model::Cauchy { km, kb: bending(element, material) })
    }

    /// The von Kármán model of elements shaped like `element`, its membrane
    /// energy integrated with `order x order` Gauss points.
    pub fn von_karman(element: &dyn PlateElement, material: &Material, order: usize) -> Self {
        let points = element
            .gauss_points(order)
            .into_iter()
            .map(|(x, y, w)| {
                let s = element.shape(x, y);
                let mut nx = [0.0; NB];
                let mut ny = [0.0; NB];
                nx.copy_from_slice(&s.d[D_X][..NB]);
                ny.copy_from_slice(&s.d[D_Y][..NB]);
                Point { w, nx, ny }
            })
            .collect();
        let h = material.thickness;
        Self(Model::VonKarman {
            points,
            cm: material.plane_stress().map(|r| r.map(|v| v * h)),
            kb: bending(element, material),
        })
    }

    /// The constant stiffness of the Cauchy model: membrane `K_m` over the
    /// in-plane components `(k, c)`, index `2k + c` (32 x 32), and bending
    /// `K_b` over the normal components (16 x 16), both symmetric; `None`
    /// for von Kármán.
    pub fn cauchy_stiffness(&self) -> Option<(&MembraneStiffness, &BendingStiffness)> {
        match &self.0 {
            Model::Cauchy { km, kb } => Some((km, kb)),
            Model::VonKarman { .. } => None,
        }
    }

    /// Strain energy `U(q)`; writes `lambda = dU/dq` into `grad`.
    pub fn energy_gradient<R: Real>(&self, q: &[R; NE], grad: &mut [R; NE]) -> R {
        let zero = R::c(0.0);
        grad.fill(zero);
        match &self.0 {
            Model::Cauchy { km, kb } => {
                for k in 0..NB {
                    for c in 0..2 {
                        let row = &km[2 * k + c];
                        let mut s = zero;
                        for l in 0..NB {
                            s += q[3 * l] * row[2 * l] + q[3 * l + 1] * row[2 * l + 1];
                        }
                        grad[3 * k + c] = s;
                    }
                }
                bending_gradient(kb, q, grad);
                let mut u = zero;
                for i in 0..NE {
                    u += q[i] * grad[i];
                }
                u * 0.5
            }
            Model::VonKarman { points, cm, kb } => {
                bending_gradient(kb, q, grad);
                let mut u = zero;
                for k in 0..NB {
                    u += q[3 * k + 2] * grad[3 * k + 2];
                }
                u = u * 0.5;
                for p in points {
                    let (mut u1x, mut u1y, mut u2x, mut u2y, mut tx, mut ty) = (zero, zero, zero, zero, zero, zero);
                    for k in 0..NB {
                        let (a, b) = (p.nx[k], p.ny[k]);
                        u1x += q[3 * k] * a;
                        u1y += q[3 * k] * b;
                        u2x += q[3 * k + 1] * a;
                        u2y += q[3 * k + 1] * b;
                        tx += q[3 * k + 2] * a;
                        ty += q[3 * k + 2] * b;
                    }
                    let eps = [u1x + tx * tx * 0.5, u2y + ty * ty * 0.5, u1y + u2x + tx * ty];
                    let n = [
                        eps[0] * cm[0][0] + eps[1] * cm[0][1] + eps[2] * cm[0][2],
                        eps[0] * cm[1][0] + eps[1] * cm[1][1] + eps[2] * cm[1][2],
                        eps[0] * cm[2][0] + eps[1] * cm[2][1] + eps[2] * cm[2][2],
                    ];
                    u += (eps[0] * n[0] + eps[1] * n[1] + eps[2] * n[2]) * (0.5 * p.w);
                    let (n1, n2, n3) = (n[0] * p.w, n[1] * p.w, n[2] * p.w);
                    let gx3 = n1 * tx + n3 * ty;
                    let gy3 = n2 * ty + n3 * tx;
                    for k in 0..NB {
                        let (a, b) = (p.nx[k], p.ny[k]);
                        grad[3 * k] += n1 * a + n3 * b;
                        grad[3 * k + 1] += n2 * b + n3 * a;
                        grad[3 * k + 2] += gx3 * a + gy3 * b;
                    }
                }
                u
            }
        }
    }
}

impl StrainModel {
    /// Kelvin–Voigt "multipliers" `(d eps/dq)^T h C eps' + (d kap/dq)^T
    /// h^3/12 C kap'` of the strain and curvature rates at local coordinates
    /// `q` moving at `qdot`: the material stiffness applied to `qdot`.
    pub fn rate_multipliers(&self, q: &[f64; NE], qdot: &[f64; NE], out: &mut [f64; NE]) {
        match &self.0 {
            Model::Cauchy { .. } => {
                // Linear strains: the rate force is K qdot.
                self.energy_gradient(qdot, out);
            }
            Model::VonKarman { points, cm, kb } => {
                out.fill(0.0);
                bending_gradient(kb, qdot, out);
                for p in points {
                    let (mut e1, mut e2, mut e3, mut tx, mut ty, mut sx, mut sy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
                    for k in 0..NB {
                        let (a, b) = (p.nx[k], p.ny[k]);
                        e1 += qdot[3 * k] * a;
                        e2 += qdot[3 * k + 1] * b;
                        e3 += qdot[3 * k] * b + qdot[3 * k + 1] * a;
                        tx += q[3 * k + 2] * a;
                        ty += q[3 * k + 2] * b;
                        sx += qdot[3 * k + 2] * a;
                        sy += qdot[3 * k + 2] * b;
                    }
                    // eps' = B qdot_m + (tx sx, ty sy, tx sy + ty sx)
                    let rate = [e1 + tx * sx, e2 + ty * sy, e3 + tx * sy + ty * sx];
                    let n: [f64; 3] =
                        std::array::from_fn(|i| p.w * (cm[i][0] * rate[0] + cm[i][1] * rate[1] + cm[i][2] * rate[2]));
                    let gx3 = n[0] * tx + n[2] * ty;
                    let gy3 = n[1] * ty + n[2] * tx;
                    for k in 0..NB {
                        let (a, b) = (p.nx[k], p.ny[k]);
                        out[3 * k] += n[0] * a + n[2] * b;
                        out[3 * k + 1] += n[1] * b + n[2] * a;
                        out[3 * k + 2] += gx3 * a + gy3 * b;
                    }
                }
            }
        }
    }
}

/// `grad_3 = K_b q_3` over the normal components.
fn bending_gradient<R: Real>(kb: &[[f64; NB]; NB], q: &[R; NE], grad: &mut [R; NE]) {
    for k in 0..NB {
        let row = &kb[k];
        let mut s = R::c(0.0);
        for l in 0..NB {
            s += q[3 * l + 2] * row[l];
        }
        grad[3 * k + 2] = s;
    }
}
