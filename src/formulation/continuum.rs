//! Continuum-mechanics Kirchhoff–Love formulation (FORMULATION.md §3;
//! Dufva & Shabana 2005, Dmitrochenko & Pogorelov 2003).
//!
//! With `r_x, r_y` the mid-surface tangents and `n = r_x x r_y / |r_x x r_y|`:
//!
//! ```text
//! eps = ( (r_x.r_x - 1)/2, (r_y.r_y - 1)/2, r_x.r_y )          Green–Lagrange membrane strain
//! kap = ( n.r_xx, n.r_yy, 2 n.r_xy )                             curvature (flat reference)
//! U   = 1/2 integral( h eps^T C eps + h^3/12 kap^T C kap ) dA
//! ```
//!
//! At each Gauss point the energy density is a function of the 15 numbers
//! `(r_x, r_y, r_xx, r_yy, r_xy)`, all affine in the element displacement
//! `ue = qe - qe_ref` (`z = B ue`, `B = b (x) I3`). Its gradient and Hessian in `z` are written
//! out in closed form below; the element force is `sum w B^T dW/dz` and the
//! tangent `sum w B^T d2W/dz2 B` (one matrix product over all points).
//!
//! Quadrature: the energy is not polynomial (the normal is normalized), so no
//! rule is exact. `order x order` Gauss points, default
//! [`Continuum::DEFAULT_ORDER`] = 5: one more than the 4 that integrate the
//! linear stiffness exactly. The large-deflection benchmarks S4 and S5 move by
//! less than 1e-4 relative when it is raised to 7 (see the tests).

use super::{stacked_product, Formulation, FormulationKind, Material, NE};
use crate::element::{PlateElement, D_X, D_XX, D_XY, D_Y, D_YY};
use crate::math::{cross, dot, Vec3};

/// Number of kinematic quantities per Gauss point: `r_x, r_y, r_xx, r_yy, r_xy`.
const NZ: usize = 15;
/// Scalar shape functions of the element.
const NB: usize = NE / 3;

/// The component pairs `(c, d)`, `c <= d`, of the `16 x 16` tangent blocks
/// that are formed; the others are their transposes.
const PAIRS: [(usize, usize); 6] = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)];

thread_local! {
    /// The right factor of the tangent product
    /// ([`Continuum::weighted_rows`]), one per thread, sized on first use:
    /// the tangent allocates nothing after that.
    static WEIGHTED: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// One Gauss point: its weight times area and the derivative rows of `B`.
#[derive(Clone, Debug)]
struct Point {
    w: f64,
    /// `b[alpha][k]`: derivative `alpha` (x, y, xx, yy, xy) of shape function `k`.
    b: [[f64; NB]; 5],
}

/// Green–Lagrange Kirchhoff–Love elasticity of the 48-coordinate element.
#[derive(Clone, Debug)]
pub struct Continuum {
    points: Vec<Point>,
    /// The derivative rows of every point stacked: column-major `5P x 16`,
    /// row `5p + alpha` holding `b[alpha]` of point `p` (the left factor of
    /// the tangent product, see [`Continuum::scatter_hessians`]).
    stacked: Vec<f64>,
    /// Membrane stiffness `h C`.
    cm: [[f64; 3]; 3],
    /// Bending stiffness `h^3/12 C`.
    cb: [[f64; 3]; 3],
    /// Reference tangents `(r_x, r_y)` of the flat reference placement. The
    /// element works on displacements `u = q - q_ref`, and the strains are
    /// evaluated as `r0 . d + d . d / 2` with `d = u_x`, free of the
    /// cancellation in `(r . r - 1) / 2` that would otherwise put a
    /// round-off floor of about `E h eps_machine` under every residual.
    r0: [Vec3; 2],
}

impl Continuum {
    /// Default Gauss order per direction.
    pub const DEFAULT_ORDER: usize = 5;

    /// The formulation for elements of the shape `element` made of
    /// `material`, integrated with `order x order` Gauss points, about a flat
    /// reference whose material axes point along the unit, orthogonal
    /// `axes = (e1, e2)`.
    pub fn new(element: &dyn PlateElement, material: &Material, order: usize, axes: (Vec3, Vec3)) -> Self {
        assert_eq!(element.n_coords(), NE, "the continuum formulation is written for 48 coordinates");
        let rows = [D_X, D_Y, D_XX, D_YY, D_XY];
        let points = element
            .gauss_points(order)
            .into_iter()
            .map(|(x, y, w)| {
                let s = element.shape(x, y);
                let mut b = [[0.0; NB]; 5];
                for (a, &row) in rows.iter().enumerate() {
                    b[a].copy_from_slice(&s.d[row][..NB]);
                }
                Point { w, b }
            })
            .collect::<Vec<Point>>();
        let rows = 5 * points.len();
        let mut stacked = vec![0.0; rows * NB];
        for (i, p) in points.iter().enumerate() {
            for (a, b) in p.b.iter().enumerate() {
                for (l, v) in b.iter().enumerate() {
                    stacked[rows * l + 5 * i + a] = *v;
                }
            }
        }
        let c = material.plane_stress();
        let h = material.thickness;
        let scale = |s: f64| c.map(|row| row.map(|v| v * s));
        Self { points, stacked, cm: scale(h), cb: scale(h * h * h / 12.0), r0: [axes.0, axes.1] }
    }

    /// `z = B ue` at one point: the displacement derivatives (the reference
    /// curvatures vanish, the reference tangents are added in `density`).
    fn kinematics(p: &Point, ue: &[f64; NE]) -> [f64; NZ] {
        let mut z = [0.0; NZ];
        for k in 0..NB {
            let e = [ue[3 * k], ue[3 * k + 1], ue[3 * k + 2]];
            for a in 0..5 {
                let bk = p.b[a][k];
                z[3 * a] += bk * e[0];
                z[3 * a + 1] += bk * e[1];
                z[3 * a + 2] += bk * e[2];
            }
        }
        z
    }

    /// `f += w B^T g`.
    fn scatter_gradient(p: &Point, g: &[f64; NZ], f: &mut [f64; NE]) {
        for k in 0..NB {
            for a in 0..5 {
                let bk = p.w * p.b[a][k];
                f[3 * k] += bk * g[3 * a];
                f[3 * k + 1] += bk * g[3 * a + 1];
                f[3 * k + 2] += bk * g[3 * a + 2];
            }
        }
    }

    /// The rows of point `p` in the right factor of the tangent product
    /// ([`Continuum::scatter_hessians`]): row-major `5 x 96`,
    /// `y[alpha][16 pr + l] = w sum_beta H[3 alpha + c][3 beta + d] b[beta][l]`
    /// for the component pairs `(c, d) = PAIRS[pr]`.
    fn weighted_rows(p: &Point, h: &[[f64; NZ]; NZ], y: &mut [f64]) {
        for (a, row) in y.chunks_exact_mut(PAIRS.len() * NB).enumerate() {
            for (&(c, d), block) in PAIRS.iter().zip(row.chunks_exact_mut(NB)) {
                let hw: [f64; 5] = std::array::from_fn(|beta| p.w * h[3 * a + c][3 * beta + d]);
                for (l, x) in block.iter_mut().enumerate() {
                    *x = hw[0] * p.b[0][l]
                        + hw[1] * p.b[1][l]
                        + hw[2] * p.b[2][l]
                        + hw[3] * p.b[3][l]
                        + hw[4] * p.b[4][l];
                }
            }
        }
    }

    /// `K = sum_p w B^T H B` from the stacked [`Continuum::weighted_rows`]
    /// `y` of all points (row-major `5P x 96`), exploiting `B = b (x) I3`:
    /// the `16 x 16` block of components `(c, d)` is
    /// `K_cd[k][l] = sum_p sum_alpha,beta b[alpha][k] w H[3 alpha + c][3 beta + d] b[beta][l]`,
    /// for the six pairs `c <= d` at once one matrix product
    /// `stacked^T y` (`16 x 5P` times `5P x 96`); the blocks `d < c` are
    /// their transposes, since `H` is symmetric.
    fn scatter_hessians(&self, y: &[f64], k: &mut [f64; NE * NE]) {
        let mut r = [0.0; NB * PAIRS.len() * NB];
        stacked_product(&self.stacked, y, &mut r);
        for (&(c, d), block) in PAIRS.iter().zip(r.chunks_exact(NB * NB)) {
            for (l, col) in block.chunks_exact(NB).enumerate() {
                for (kk, &v) in col.iter().enumerate() {
                    k[(3 * kk + c) * NE + 3 * l + d] = v;
                    if c != d {
                        k[(3 * l + d) * NE + 3 * kk + c] = v;
                    }
                }
            }
        }
    }

    /// Energy density and, if asked, its gradient and Hessian in `z`.
    ///
    /// With `rate = Some(zdot)` the "gradient" is instead the Kelvin–Voigt
    /// rate density `(d s/dz)^T D (d s/dz) zdot` of the strains and
    /// curvatures `s` (no Hessian then).
    fn density(
        &self,
        z: &[f64; NZ],
        grad: Option<&mut [f64; NZ]>,
        hess: Option<&mut [[f64; NZ]; NZ]>,
        rate: Option<&[f64; NZ]>,
    ) -> f64 {
        let v3 = |i: usize| -> Vec3 { [z[3 * i], z[3 * i + 1], z[3 * i + 2]] };
        // z holds displacement derivatives: r_x = e1 + dx, r_y = e2 + dy.
        let (dx, dy) = (v3(0), v3(1));
        let rx = crate::math::add(&self.r0[0], &dx);
        let ry = crate::math::add(&self.r0[1], &dy);
        let a = [v3(2), v3(3), {
            let t = v3(4);
            [2.0 * t[0], 2.0 * t[1], 2.0 * t[2]]
        }];
        // Membrane.
        let eps = [
            dot(&self.r0[0], &dx) + 0.5 * dot(&dx, &dx),
            dot(&self.r0[1], &dy) + 0.5 * dot(&dy, &dy),
            dot(&self.r0[0], &dy) + dot(&dx, &self.r0[1]) + dot(&dx, &dy),
        ];
        let nm = mat3_vec(&self.cm, &eps);
        // Bending.
        let m = cross(&rx, &ry);
        let g = dot(&m, &m).sqrt();
        let n = [m[0] / g, m[1] / g, m[2] / g];
        let kap = [dot(&n, &a[0]), dot(&n, &a[1]), dot(&n, &a[2])];
        let mb = mat3_vec(&self.cb, &kap);
        let w = 0.5 * (dot(&eps, &nm) + dot(&kap, &mb));
        if grad.is_none() && hess.is_none() {
            return w;
        }
        // Gradients of eps_i and kap_i in z.
        let mut de = [[0.0; NZ]; 3];
        put(&mut de[0], 0, &rx);
        put(&mut de[1], 1, &ry);
        put(&mut de[2], 0, &ry);
        put(&mut de[2], 1, &rx);
        let mut dk = [[0.0; NZ]; 3];
        let mut v = [[0.0; 3]; 3];
        for i in 0..3 {
            // v_i / g = d kap_i / d m
            v[i] = [(a[i][0] - kap[i] * n[0]) / g, (a[i][1] - kap[i] * n[1]) / g, (a[i][2] - kap[i] * n[2]) / g];
            put(&mut dk[i], 0, &cross(&ry, &v[i]));
            put(&mut dk[i], 1, &cross(&v[i], &rx));
            let s = if i == 2 { 2.0 } else { 1.0 };
            put(&mut dk[i], 2 + i, &[s * n[0], s * n[1], s * n[2]]);
        }
        if let Some(zd) = rate {
            let along = |d: &[[f64; NZ]; 3]| -> [f64; 3] { std::array::from_fn(|i| dot_z(&d[i], zd)) };
            let (sn, sm) = (mat3_vec(&self.cm, &along(&de)), mat3_vec(&self.cb, &along(&dk)));
            if let Some(gr) = grad {
                for (j, gj) in gr.iter_mut().enumerate() {
                    *gj = (0..3).map(|i| sn[i] * de[i][j] + sm[i] * dk[i][j]).sum();
                }
            }
            return w;
        }
        if let Some(gr) = grad {
            for (j, gj) in gr.iter_mut().enumerate() {
                *gj = (0..3).map(|i| nm[i] * de[i][j] + mb[i] * dk[i][j]).sum();
            }
        }
        if let Some(hs) = hess {
            // Gauss–Newton parts: sum C_ij grad_i grad_j^T, as grad_i (C grad)_i^T.
            let times = |cm: &[[f64; 3]; 3], d: &[[f64; NZ]; 3]| -> [[f64; NZ]; 3] {
                std::array::from_fn(|i| {
                    std::array::from_fn(|c| cm[i][0] * d[0][c] + cm[i][1] * d[1][c] + cm[i][2] * d[2][c])
                })
            };
            let (cde, cdk) = (times(&self.cm, &de), times(&self.cb, &dk));
            for (r, hr) in hs.iter_mut().enumerate() {
                for (c, x) in hr.iter_mut().enumerate() {
                    *x = (0..3).map(|i| de[i][r] * cde[i][c] + dk[i][r] * cdk[i][c]).sum();
                }
            }
            // Membrane second derivatives: N1 I(rx,rx) + N2 I(ry,ry) + N3 (I(rx,ry) + I(ry,rx)).
            for d in 0..3 {
                hs[d][d] += nm[0];
                hs[3 + d][3 + d] += nm[1];
                hs[d][3 + d] += nm[2];
                hs[3 + d][d] += nm[2];
            }
            // Bending second derivatives: sum_i M_i d2 kap_i.
            let p = {
                let mut p = [[0.0; 3]; 3];
                for (r, pr) in p.iter_mut().enumerate() {
                    for (c, pc) in pr.iter_mut().enumerate() {
                        *pc = (f64::from(u8::from(r == c)) - n[r] * n[c]) / g;
                    }
                }
                p
            };
            let jx = neg3(&skew3(&ry)); // dm/drx
            let jy = skew3(&rx); // dm/dry
            let mut hmm = [[0.0; 3]; 3];
            let mut gm = [0.0; 3];
            for i in 0..3 {
                for r in 0..3 {
                    gm[r] += mb[i] * v[i][r];
                    for c in 0..3 {
                        // -(n v^T + v n^T + kap P g) / g  with v already divided by g
                        hmm[r][c] -= mb[i] * (n[r] * v[i][c] + v[i][r] * n[c] + kap[i] * p[r][c]) / g;
                    }
                }
            }
            let hxx = mat3_mul(&transpose3(&jx), &mat3_mul(&hmm, &jx));
            let hyy = mat3_mul(&transpose3(&jy), &mat3_mul(&hmm, &jy));
            let mut hxy = mat3_mul(&transpose3(&jx), &mat3_mul(&hmm, &jy));
            let sg = skew3(&gm);
            for r in 0..3 {
                for c in 0..3 {
                    hxy[r][c] -= sg[r][c];
                }
            }
            add_block(hs, 0, 0, &hxx, 1.0);
            add_block(hs, 1, 1, &hyy, 1.0);
            add_block(hs, 0, 1, &hxy, 1.0);
            add_block(hs, 1, 0, &transpose3(&hxy), 1.0);
            // Mixed (a_i, m) terms: M_i P/g, chained to r_x and r_y.
            for i in 0..3 {
                let s = if i == 2 { 2.0 } else { 1.0 };
                let ax = mat3_mul(&p, &jx);
                let ay = mat3_mul(&p, &jy);
                add_block(hs, 2 + i, 0, &ax, s * mb[i]);
                add_block(hs, 2 + i, 1, &ay, s * mb[i]);
                add_block(hs, 0, 2 + i, &transpose3(&ax), s * mb[i]);
                add_block(hs, 1, 2 + i, &transpose3(&ay), s * mb[i]);
            }
        }
        w
    }
}

fn dot_z(a: &[f64; NZ], b: &[f64; NZ]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn put(g: &mut [f64; NZ], block: usize, v: &Vec3) {
    g[3 * block..3 * block + 3].copy_from_slice(v);
}

fn add_block(h: &mut [[f64; NZ]; NZ], bi: usize, bj: usize, m: &[[f64; 3]; 3], s: f64) {
    for r in 0..3 {
        for c in 0..3 {
            h[3 * bi + r][3 * bj + c] += s * m[r][c];
        }
    }
}

fn mat3_vec(m: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
    [dot(&m[0], v), dot(&m[1], v), dot(&m[2], v)]
}

fn mat3_mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    c
}

fn transpose3(a: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    [[a[0][0], a[1][0], a[2][0]], [a[0][1], a[1][1], a[2][1]], [a[0][2], a[1][2], a[2][2]]]
}

fn skew3(a: &Vec3) -> [[f64; 3]; 3] {
    crate::math::skew(a)
}

fn neg3(a: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    a.map(|r| r.map(|v| -v))
}

impl Formulation for Continuum {
    fn kind(&self) -> FormulationKind {
        FormulationKind::Continuum
    }

    fn rate_force(&self, ue: &[f64; NE], ve: &[f64; NE], f: &mut [f64; NE]) {
        f.fill(0.0);
        let mut g = [0.0; NZ];
        for p in &self.points {
            let zdot = Self::kinematics(p, ve);
            self.density(&Self::kinematics(p, ue), Some(&mut g), None, Some(&zdot));
            Self::scatter_gradient(p, &g, f);
        }
    }

    fn energy(&self, ue: &[f64; NE]) -> f64 {
        self.points.iter().map(|p| p.w * self.density(&Self::kinematics(p, ue), None, None, None)).sum()
    }

    fn force(&self, ue: &[f64; NE], f: &mut [f64; NE]) -> f64 {
        f.fill(0.0);
        let mut u = 0.0;
        let mut g = [0.0; NZ];
        for p in &self.points {
            u += p.w * self.density(&Self::kinematics(p, ue), Some(&mut g), None, None);
            Self::scatter_gradient(p, &g, f);
        }
        u
    }

    fn tangent(&self, ue: &[f64; NE], f: &mut [f64; NE], k: &mut [f64; NE * NE]) -> f64 {
        f.fill(0.0);
        let mut u = 0.0;
        let mut g = [0.0; NZ];
        let mut h = [[0.0; NZ]; NZ];
        WEIGHTED.with_borrow_mut(|y| {
            y.resize(5 * self.points.len() * PAIRS.len() * NB, 0.0);
            for (p, rows) in self.points.iter().zip(y.chunks_exact_mut(5 * PAIRS.len() * NB)) {
                u += p.w * self.density(&Self::kinematics(p, ue), Some(&mut g), Some(&mut h), None);
                Self::scatter_gradient(p, &g, f);
                Self::weighted_rows(p, &h, rows);
            }
            self.scatter_hessians(y, k);
        });
        u
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::element::Plate48;

    /// A deformed state of one element: a displacement from the reference.
    fn state(amp: f64) -> [f64; NE] {
        let mut qe = [0.0; NE];
        for (i, v) in qe.iter_mut().enumerate() {
            *v = amp * ((i as f64) * 1.7).sin();
        }
        qe
    }

    fn formulation() -> Continuum {
        let m = Material { youngs_modulus: 2.0e5, poisson_ratio: 0.3, density: 1.0, thickness: 0.02 };
        Continuum::new(&Plate48::new(0.5, 0.3), &m, 5, ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]))
    }

    #[test]
    fn force_is_the_gradient_of_energy() {
        let f = formulation();
        let qe = state(0.05);
        let mut g = [0.0; NE];
        f.force(&qe, &mut g);
        let gmax = g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let h = 1e-6;
        for i in 0..NE {
            let (mut p, mut m) = (qe, qe);
            p[i] += h;
            m[i] -= h;
            let fd = (f.energy(&p) - f.energy(&m)) / (2.0 * h);
            assert!((fd - g[i]).abs() < 1e-6 * gmax, "{i}: {fd} vs {}", g[i]);
        }
    }

    #[test]
    fn tangent_is_the_derivative_of_force() {
        let f = formulation();
        let qe = state(0.05);
        let mut g = [0.0; NE];
        let mut k = [0.0; NE * NE];
        f.tangent(&qe, &mut g, &mut k);
        let kmax = k.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let h = 1e-6;
        let (mut fp, mut fm) = ([0.0; NE], [0.0; NE]);
        for j in 0..NE {
            let (mut p, mut m) = (qe, qe);
            p[j] += h;
            m[j] -= h;
            f.force(&p, &mut fp);
            f.force(&m, &mut fm);
            for i in 0..NE {
                let fd = (fp[i] - fm[i]) / (2.0 * h);
                assert!((fd - k[i * NE + j]).abs() < 1e-6 * kmax, "({i},{j}): {fd} vs {}", k[i * NE + j]);
            }
        }
    }
}
