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
use super::{stacked_product, Material, NE};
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

impl Point {
    /// The von Kármán membrane strain
    /// `eps = (u1,x + t_x^2/2, u2,y + t_y^2/2, u1,y + u2,x + t_x t_y)`, the
    /// membrane forces `N = C_m eps` and the slopes `t = (u3,x, u3,y)` at
    /// this point for local coordinates `q`.
    fn membrane<R: Real>(&self, cm: &[[f64; 3]; 3], q: &[R; NE]) -> ([R; 3], [R; 3], [R; 2]) {
        let zero = R::c(0.0);
        let (mut u1x, mut u1y, mut u2x, mut u2y, mut tx, mut ty) = (zero, zero, zero, zero, zero, zero);
        for k in 0..NB {
            let (a, b) = (self.nx[k], self.ny[k]);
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
        (eps, n, [tx, ty])
    }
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
        /// The shape-function derivatives of every point stacked:
        /// column-major `2P x 16`, rows `2p, 2p + 1` holding `N,x` and
        /// `N,y` of point `p`: the left factor `Phi` of the Hessian blocks
        /// `Phi^T W` ([`weighted_rows`]).
        phi: Vec<f64>,
        /// The part of the Hessian `d2U/dq2` that does not depend on `q`
        /// (see [`StrainModel::hessian_times`]): the in-plane blocks
        /// `sum_p w (d eps/dq_m)^T C_m (d eps/dq_m)` and the bending `K_b`;
        /// column-major `48 x 48`, index `3k + c`.
        base: Box<[f64; NE * NE]>,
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
        let points: Vec<Point> = element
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
        let cm = material.plane_stress().map(|r| r.map(|v| v * h));
        let kb = bending(element, material);
        let rows = 2 * points.len();
        let mut phi = vec![0.0; rows * NB];
        for (i, p) in points.iter().enumerate() {
            for l in 0..NB {
                phi[rows * l + 2 * i] = p.nx[l];
                phi[rows * l + 2 * i + 1] = p.ny[l];
            }
        }
        // The in-plane blocks (c, d), c, d in {1, 2}, do not depend on q.
        const IN_PLANE: [(usize, usize); 4] = [(0, 0), (0, 1), (1, 0), (1, 1)];
        let mut w = vec![0.0; rows * IN_PLANE.len() * NB];
        for (p, rows) in points.iter().zip(w.chunks_exact_mut(2 * IN_PLANE.len() * NB)) {
            let m = IN_PLANE
                .map(|(c, d)| strain_product(&cm, &strain_directions(c, 0.0, 0.0), &strain_directions(d, 0.0, 0.0)));
            weighted_rows(p, &m, rows);
        }
        let mut blocks = vec![0.0; NB * IN_PLANE.len() * NB];
        stacked_product(&phi, &w, &mut blocks);
        let mut base = Box::new([0.0; NE * NE]);
        for (&(c, d), block) in IN_PLANE.iter().zip(blocks.chunks_exact(NB * NB)) {
            for (l, col) in block.chunks_exact(NB).enumerate() {
                for (k, &v) in col.iter().enumerate() {
                    base[NE * (3 * l + d) + 3 * k + c] = v;
                }
            }
        }
        for k in 0..NB {
            for l in 0..NB {
                base[NE * (3 * l + 2) + 3 * k + 2] = kb[k][l];
            }
        }
        Self(Model::VonKarman { points, phi, base, cm, kb })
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

    /// `out = H(q) J`, with `H = d2U/dq2` the local Hessian at local
    /// coordinates `q` and `J`, `out` column-major `48 x 48` (row index
    /// `3k + c`): the step `d lambda/dQ = H dq/dQ` of the consistent tangent.
    ///
    /// - Cauchy: `H = K`, constant; applied as two matrix–matrix products
    ///   ([`stiffness_products`]).
    /// - von Kármán: with `a = N,x`, `b = N,y` the shape-function
    ///   derivatives at Gauss point `p` (weight `w`), `t_x, t_y` the slopes
    ///   of `u3` and `N = C_m eps` the membrane forces,
    ///
    ///   ```text
    ///   H = K_b + sum_p w [ (d eps/dq)^T C_m (d eps/dq) + N_1 d2eps_1/dq2 + N_2 d2eps_2/dq2 + N_3 d2eps_3/dq2 ]
    ///   d eps/dq_1k = (a_k, 0, b_k)    d eps/dq_2k = (0, b_k, a_k)    d eps/dq_3k = (t_x a_k, t_y b_k, t_y a_k + t_x b_k)
    ///   d2eps/dq_3k dq_3l = (a_k a_l, b_k b_l, a_k b_l + b_k a_l)    (zero for in-plane components)
    ///   ```
    ///
    ///   Every `16 x 16` block `(c, d)` of `H` is `sum_p phi_k^T M_cd phi_l`
    ///   with `phi_k = (a_k, b_k)` and a `2 x 2` matrix `M_cd` per point.
    ///   `M_cd = w (E_c^T C_m E_d + G_cd)`, with `d eps/dq_ck = E_c phi_k`
    ///   (`strain_directions`) and `G_33 = [[N_1, N_3], [N_3, N_2]]` the only
    ///   nonzero `G_cd`. The in-plane blocks (`c, d` in `{1, 2}`: no
    ///   `t`) and `K_b` are tabulated; the three blocks `(c, 3)` are formed
    ///   per call by one matrix product over all points
    ///   (`Phi^T W`), their transposes mirrored, then `H` is applied
    ///   as one matrix product.
    pub fn hessian_times(&self, q: &[f64; NE], j: &[f64; NE * NE], out: &mut [f64; NE * NE]) {
        const M: usize = 2 * NB;
        match &self.0 {
            Model::Cauchy { km, kb } => {
                let (mut jm, mut jb) = ([0.0; M * NE], [0.0; NB * NE]);
                for (col, (m, b)) in j.chunks_exact(NE).zip(jm.chunks_exact_mut(M).zip(jb.chunks_exact_mut(NB))) {
                    for k in 0..NB {
                        m[2 * k] = col[3 * k];
                        m[2 * k + 1] = col[3 * k + 1];
                        b[k] = col[3 * k + 2];
                    }
                }
                let (mut lm, mut lb) = ([0.0; M * NE], [0.0; NB * NE]);
                stiffness_products(km, kb, &jm, &jb, &mut lm, &mut lb);
                for (col, (m, b)) in out.chunks_exact_mut(NE).zip(lm.chunks_exact(M).zip(lb.chunks_exact(NB))) {
                    for k in 0..NB {
                        col[3 * k] = m[2 * k];
                        col[3 * k + 1] = m[2 * k + 1];
                        col[3 * k + 2] = b[k];
                    }
                }
            }
            Model::VonKarman { points, phi, base, cm, .. } => {
                use faer::linalg::matmul::matmul;
                use faer::{Accum, MatMut, MatRef, Par};
                // The blocks (c, 3) of H, c = 1, 2, 3, less their tabulated part.
                let mut blocks = [0.0; NB * 3 * NB];
                WEIGHTED.with_borrow_mut(|w| {
                    w.resize(2 * points.len() * 3 * NB, 0.0);
                    for (p, rows) in points.iter().zip(w.chunks_exact_mut(2 * 3 * NB)) {
                        let (_, n, [tx, ty]) = p.membrane(cm, q);
                        let normal = strain_directions(2, tx, ty);
                        let m: [[[f64; 2]; 2]; 3] = std::array::from_fn(|c| {
                            let mut m = strain_product(cm, &strain_directions(c, tx, ty), &normal);
                            if c == 2 {
                                m[0][0] += n[0];
                                m[1][1] += n[1];
                                m[0][1] += n[2];
                                m[1][0] += n[2];
                            }
                            m
                        });
                        weighted_rows(p, &m, rows);
                    }
                    stacked_product(phi, w, &mut blocks);
                });
                let mut h = **base;
                for (c, block) in blocks.chunks_exact(NB * NB).enumerate() {
                    for (l, col) in block.chunks_exact(NB).enumerate() {
                        for (k, &v) in col.iter().enumerate() {
                            h[NE * (3 * l + 2) + 3 * k + c] += v;
                            if c < 2 {
                                h[NE * (3 * k + c) + 3 * l + 2] += v;
                            }
                        }
                    }
                }
                matmul(
                    MatMut::from_column_major_slice_mut(out, NE, NE),
                    Accum::Replace,
                    MatRef::from_column_major_slice(&h, NE, NE),
                    MatRef::from_column_major_slice(j, NE, NE),
                    1.0,
                    Par::Seq,
                );
            }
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
            Model::VonKarman { points, cm, kb, .. } => {
                bending_gradient(kb, q, grad);
                let mut u = zero;
                for k in 0..NB {
                    u += q[3 * k + 2] * grad[3 * k + 2];
                }
                u = u * 0.5;
                for p in points {
                    let (eps, n, [tx, ty]) = p.membrane(cm, q);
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
            Model::VonKarman { points, cm, kb, .. } => {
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

/// `Lm = K_m Qm` and `Lb = K_b Qb` for column-major `Qm` (32 rows) and `Qb`
/// (16 rows) with the same number of columns: the Cauchy stiffness applied
/// to many local coordinate vectors at once, as two matrix–matrix products.
/// The stiffness matrices are symmetric, so their row-major storage reads as
/// column-major.
pub fn stiffness_products(
    km: &MembraneStiffness,
    kb: &BendingStiffness,
    qm: &[f64],
    qb: &[f64],
    lm: &mut [f64],
    lb: &mut [f64],
) {
    use faer::linalg::matmul::matmul;
    use faer::{Accum, MatMut, MatRef, Par};
    const M: usize = 2 * NB;
    let cols = qb.len() / NB;
    let product = |l: &mut [f64], k: &[f64], q: &[f64], rows: usize| {
        matmul(
            MatMut::from_column_major_slice_mut(l, rows, cols),
            Accum::Replace,
            MatRef::from_column_major_slice(k, rows, rows),
            MatRef::from_column_major_slice(q, rows, cols),
            1.0,
            Par::Seq,
        )
    };
    product(lm, km.as_flattened(), qm, M);
    product(lb, kb.as_flattened(), qb, NB);
}

/// `d eps/dq_ck = E_c phi_k` with `phi_k = (a_k, b_k)` the shape-function
/// derivatives: the `3 x 2` matrix `E_c` of component `c` of the von
/// Kármán strain at slopes `t_x, t_y` of `u3` (see
/// [`StrainModel::hessian_times`]).
fn strain_directions(c: usize, tx: f64, ty: f64) -> [[f64; 2]; 3] {
    match c {
        0 => [[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]],
        1 => [[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]],
        _ => [[tx, 0.0], [0.0, ty], [ty, tx]],
    }
}

/// `E_c^T C E_d` (`2 x 2`).
fn strain_product(cm: &[[f64; 3]; 3], ec: &[[f64; 2]; 3], ed: &[[f64; 2]; 3]) -> [[f64; 2]; 2] {
    std::array::from_fn(|r| {
        std::array::from_fn(|s| {
            let mut x = 0.0;
            for i in 0..3 {
                for j in 0..3 {
                    x += ec[i][r] * cm[i][j] * ed[j][s];
                }
            }
            x
        })
    })
}

/// The rows `2p, 2p + 1` of point `p` in the right factor of the product
/// `Phi^T W` ([`super::stacked_product`]) that forms the `16 x 16` blocks
/// `sum_p phi_k^T m_i,p phi_l` of the Hessian, for the `2 x 2` matrices `m`
/// of one block each: row-major `2 x 16 m.len()`,
/// `rows[r][16 i + l] = w (m_i phi_l)_r` with `phi_l = (a_l, b_l)`.
fn weighted_rows<const B: usize>(p: &Point, m: &[[[f64; 2]; 2]; B], rows: &mut [f64]) {
    for (r, row) in rows.chunks_exact_mut(B * NB).enumerate() {
        for (mi, block) in m.iter().zip(row.chunks_exact_mut(NB)) {
            let (ma, mb) = (p.w * mi[r][0], p.w * mi[r][1]);
            for (x, (a, b)) in block.iter_mut().zip(p.nx.iter().zip(&p.ny)) {
                *x = ma * a + mb * b;
            }
        }
    }
}

thread_local! {
    /// The right factor `W` ([`weighted_rows`]) in
    /// [`StrainModel::hessian_times`], one per thread, sized on first use:
    /// the tangent allocates nothing after that.
    static WEIGHTED: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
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
