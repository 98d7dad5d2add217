//! The seed's method (K. Hara; FORMULATION.md §4): the element's
//! deformation is described in a local element frame, tied to the global
//! ANCF coordinates by artificial constraints whose multipliers are solved in
//! closed form.
//!
//! **Frame.** From the corner positions `R_1..R_4`:
//!
//! ```text
//! d1 = (R_2 - R_1) + (R_3 - R_4)     d2 = (R_4 - R_1) + (R_3 - R_2)
//! e_x = d1/|d1|    e_z = d1 x d2 / |d1 x d2|    e_y = e_z x e_x    R_0 = (R_1+R_2+R_3+R_4)/4
//! ```
//!
//! `T_e` has rows `e_x, e_y, e_z`. Any rigid motion of the element turns the
//! frame with it, so it gives `q = 0` exactly.
//!
//! **Constraints (seed eq. 2).** `G = q + q0 - T (Q - Q0) = 0`, per nodal
//! vector `k`: `q_k = T_e v_k - q0_k` with `v_k = R_i - R_0` for positions and
//! `v_k = R_X,i, R_Y,i, R_XY,i` for slopes and twist; `q0_k = T_ref v_ref,k`
//! (the same map applied to the reference). It is evaluated as
//! `q_k = (T_e - T_ref) v_ref,k + T_e (v_k - v_ref,k)`, with `T_e - T_ref`
//! formed from the displacement without cancellation, so that `q` is as
//! accurate as the displacement itself.
//!
//! **Multipliers (seed eqs. 3–5).** With the Lagrangian
//! `L = T(Q') - U(q) + lambda^T G`, the momenta of `q`, `e_i` and `lambda`
//! vanish (primary constraints). Their consistency conditions
//! `{phi, H} = 0` are linear in `lambda` and, since `dG/dq = I`, solve in
//! closed form: `lambda = dU/dq` — no iteration. The equations of motion
//! stay an index-1 DAE, and the generalized elastic force on the global
//! coordinates is
//!
//! ```text
//! F_e = (dq/dQ_e)^T lambda,     dq/dQ_e = T (I - P0) + T Sk W
//! ```
//!
//! with `P0` the centroid map, `Sk` the skew matrices `[v_k]x` and `W` the
//! spin Jacobian of the frame (`delta e_k = w x e_k`):
//!
//! ```text
//! w.e_z = e_y.delta d1 / |d1|      w.e_y = -e_z.delta d1 / |d1|
//! w.e_x = ( e_z.delta d2 + (d2.e_x)(w.e_y) ) / (d2.e_y)
//! ```
//!
//! In code, with `g_k = T^T lambda_k` and `tau = sum_k g_k x v_k`, the frame
//! term is `tau . w`, distributed to the corner positions through
//! `delta d1, delta d2`. This is exactly the gradient of `U(q(Q))`: energy is
//! conserved and the forces carry no net force or moment. Dropping the
//! frame-variation term is not the seed's method.
//!
//! **Tangent.** The consistent tangent
//! `K_T = (dq/dQ)^T (d2U/dq2) (dq/dQ) + sum_k lambda_k d2q_k/dQ2` is formed
//! column by column: `dq/dQ` and the frame-variation part by forward-mode
//! dual passes ([`super::dual`]) of the constraint map and the
//! transformation for the 12 corner positions only (the other coordinates
//! do not move the frame and are done in closed form), and
//! `dlambda/dQ = (d2U/dq2) dq/dQ` with the closed-form local Hessian of the
//! strain model ([`StrainModel::hessian_times`]). The tests check it against
//! dual passes of the whole force and against finite differences.

use super::dual::{v3, Dual, Real};
use super::strain::{stiffness_products, BendingStiffness, MembraneStiffness, StrainModel};
use super::{Formulation, FormulationKind, Material, BLOCK, NE};
use crate::element::plate48::{CORNERS, SLOTS};
use crate::element::PlateElement;
use crate::math::{cross, dot, Vec3};

/// Nodal vectors of the element.
const NB: usize = NE / 3;

/// The reference geometry shared by every element of one shape and placement.
#[derive(Clone, Debug)]
struct Reference {
    /// Reference nodal vectors `v_ref,k` (global components).
    v: [Vec3; NB],
    d1: Vec3,
    d2: Vec3,
    n1: f64,
    m: Vec3,
    nm: f64,
    e: [Vec3; 3],
}

/// The local-frame formulation with a Cauchy or von Kármán strain model.
#[derive(Clone, Debug)]
pub struct LocalFrame {
    kind: FormulationKind,
    strain: StrainModel,
    reference: Reference,
}

/// The frame of one element state.
#[derive(Clone, Copy)]
struct Frame<R> {
    /// `e_x, e_y, e_z`.
    e: [[R; 3]; 3],
    /// `e_i - e_i,ref`, formed without cancellation.
    de: [[R; 3]; 3],
    /// Current `d2`.
    d2: [R; 3],
    /// `|d1|`.
    n1: R,
    /// Displacement of the centroid `R_0`.
    dr0: [R; 3],
}

/// Work arrays of [`LocalFrame::force_block`] for the Cauchy model: the
/// frames of a block and the local coordinates and multipliers, one column
/// per element (membrane and bending apart).
struct CauchyScratch {
    frames: [Frame<f64>; BLOCK],
    qm: [f64; 2 * NB * BLOCK],
    qb: [f64; NB * BLOCK],
    lm: [f64; 2 * NB * BLOCK],
    lb: [f64; NB * BLOCK],
}

thread_local! {
    /// One per thread, made on first use: the time loop allocates nothing.
    static SCRATCH: std::cell::RefCell<Box<CauchyScratch>> = std::cell::RefCell::new(Box::new(CauchyScratch {
        frames: [Frame { e: [[0.0; 3]; 3], de: [[0.0; 3]; 3], d2: [0.0; 3], n1: 0.0, dr0: [0.0; 3] }; BLOCK],
        qm: [0.0; 2 * NB * BLOCK],
        qb: [0.0; NB * BLOCK],
        lm: [0.0; 2 * NB * BLOCK],
        lb: [0.0; NB * BLOCK],
    }));
}

impl LocalFrame {
    /// The formulation for elements shaped like `element` of `material`,
    /// whose flat reference has material axes `axes = (e1, e2)` (unit,
    /// orthogonal). `kind` must be a local kind; `order` is the von Kármán
    /// membrane quadrature (ignored by Cauchy, which is integrated exactly).
    pub fn new(
        kind: FormulationKind,
        element: &dyn PlateElement,
        material: &Material,
        order: usize,
        axes: (Vec3, Vec3),
    ) -> Self {
        assert_eq!(element.n_coords(), NE, "the local-frame formulation is written for 48 coordinates");
        let strain = match kind {
            FormulationKind::LocalCauchy => StrainModel::cauchy(element, material),
            FormulationKind::LocalVonKarman => StrainModel::von_karman(element, material, order),
            FormulationKind::Continuum => panic!("LocalFrame needs a local formulation kind"),
        };
        let (a, b) = element.size();
        let (e1, e2) = axes;
        let e3 = cross(&e1, &e2);
        let mut v = [[0.0; 3]; NB];
        for (n, &(i, j)) in CORNERS.iter().enumerate() {
            for (s, _) in SLOTS.iter().enumerate() {
                v[4 * n + s] = match s {
                    0 => {
                        let (x, y) = ((i as f64 - 0.5) * a, (j as f64 - 0.5) * b);
                        [x * e1[0] + y * e2[0], x * e1[1] + y * e2[1], x * e1[2] + y * e2[2]]
                    }
                    1 => e1,
                    2 => e2,
                    _ => [0.0; 3],
                };
            }
        }
        let d1 = [2.0 * a * e1[0], 2.0 * a * e1[1], 2.0 * a * e1[2]];
        let d2 = [2.0 * b * e2[0], 2.0 * b * e2[1], 2.0 * b * e2[2]];
        let m = cross(&d1, &d2);
        let reference = Reference { v, d1, d2, n1: dot(&d1, &d1).sqrt(), m, nm: dot(&m, &m).sqrt(), e: [e1, e2, e3] };
        Self { kind, strain, reference }
    }

    /// The frame of displacement `ue`.
    fn frame<R: Real>(&self, ue: &[R; NE]) -> Frame<R> {
        let rf = &self.reference;
        let dr = |n: usize| [ue[12 * n], ue[12 * n + 1], ue[12 * n + 2]];
        let (r1, r2, r3, r4) = (dr(0), dr(1), dr(2), dr(3));
        let dd1 = v3::sub(&v3::add(&v3::sub(&r2, &r1), &r3), &r4);
        let dd2 = v3::sub(&v3::add(&v3::sub(&r4, &r1), &r3), &r2);
        let d1r: [R; 3] = v3::c(&rf.d1);
        let d2r: [R; 3] = v3::c(&rf.d2);
        // Change of 1/|a| when a = a_r + da, without cancellation.
        let inv_change = |ar: &[R; 3], nr: f64, da: &[R; 3]| -> (R, R) {
            let dsq = v3::dot(ar, da) * 2.0 + v3::dot(da, da);
            let n = (R::c(nr * nr) + dsq).sqrt();
            (n, -dsq / (n * (n + R::c(nr)) * nr))
        };
        let (n1, dinv1) = inv_change(&d1r, rf.n1, &dd1);
        let dex = v3::add(&v3::scale(R::c(1.0) / n1, &dd1), &v3::scale(dinv1, &d1r));
        let dm = v3::add(&v3::add(&v3::cross(&dd1, &d2r), &v3::cross(&d1r, &dd2)), &v3::cross(&dd1, &dd2));
        let mr: [R; 3] = v3::c(&rf.m);
        let (nm, dinvm) = inv_change(&mr, rf.nm, &dm);
        let dez = v3::add(&v3::scale(R::c(1.0) / nm, &dm), &v3::scale(dinvm, &mr));
        let [exr, eyr, ezr]: [[R; 3]; 3] = [v3::c(&rf.e[0]), v3::c(&rf.e[1]), v3::c(&rf.e[2])];
        let ex = v3::add(&exr, &dex);
        let ez = v3::add(&ezr, &dez);
        let dey = v3::add(&v3::cross(&dez, &ex), &v3::cross(&ezr, &dex));
        let ey = v3::add(&eyr, &dey);
        let quarter = 0.25;
        let dr0 = v3::scale(R::c(quarter), &v3::add(&v3::add(&r1, &r2), &v3::add(&r3, &r4)));
        let d2 = v3::add(&d2r, &dd2);
        Frame { e: [ex, ey, ez], de: [dex, dey, dez], d2, n1, dr0 }
    }

    /// The nodal vector displacement `v_k - v_ref,k` of `ue` (positions
    /// relative to the centroid).
    fn dv<R: Real>(fr: &Frame<R>, ue: &[R; NE], k: usize) -> [R; 3] {
        let dv = [ue[3 * k], ue[3 * k + 1], ue[3 * k + 2]];
        if k % 4 == 0 {
            v3::sub(&dv, &fr.dr0)
        } else {
            dv
        }
    }

    /// The local coordinates `q` (seed eq. 2) of displacement `ue` in its
    /// frame `fr`: `q_k = (T - T_ref) v_ref,k + T (v_k - v_ref,k)`.
    fn local_q<R: Real>(&self, fr: &Frame<R>, ue: &[R; NE], q: &mut [R; NE]) {
        for k in 0..NB {
            let dv = Self::dv(fr, ue, k);
            let vr: [R; 3] = v3::c(&self.reference.v[k]);
            for c in 0..3 {
                q[3 * k + c] = v3::dot(&fr.de[c], &vr) + v3::dot(&fr.e[c], &dv);
            }
        }
    }

    /// Elastic energy and force `F_e = (dq/dQ_e)^T lambda` of displacement
    /// `ue`, over any [`Real`].
    fn energy_force<R: Real>(&self, ue: &[R; NE], f: &mut [R; NE]) -> R {
        let fr = self.frame(ue);
        let mut q = [R::c(0.0); NE];
        self.local_q(&fr, ue, &mut q);
        let mut lambda = [R::c(0.0); NE];
        let u = self.strain.energy_gradient(&q, &mut lambda);
        self.transform(&fr, ue, &lambda, f);
        u
    }

    /// `f = (dq/dQ_e)^T lambda` at displacement `ue` with frame `fr`.
    fn transform<R: Real>(&self, fr: &Frame<R>, ue: &[R; NE], lambda: &[R; NE], f: &mut [R; NE]) {
        let [ex, ey, ez] = fr.e;
        let mut tau = [R::c(0.0); 3];
        let mut mean = [R::c(0.0); 3];
        for k in 0..NB {
            let l = [lambda[3 * k], lambda[3 * k + 1], lambda[3 * k + 2]];
            let g = v3::add(&v3::add(&v3::scale(l[0], &ex), &v3::scale(l[1], &ey)), &v3::scale(l[2], &ez));
            f[3 * k..3 * k + 3].copy_from_slice(&g);
            if k % 4 == 0 {
                mean = v3::add(&mean, &g);
            }
            let v = v3::add(&v3::c(&self.reference.v[k]), &Self::dv(fr, ue, k));
            tau = v3::add(&tau, &v3::cross(&g, &v));
        }
        let corner = Self::spin_terms(fr, &tau);
        let mean = v3::scale(R::c(0.25), &mean);
        for (n, cf) in corner.iter().enumerate() {
            for c in 0..3 {
                f[12 * n + c] = f[12 * n + c] - mean[c] + cf[c];
            }
        }
    }

    /// The frame term `tau . w` of the force, distributed to the four
    /// corner positions through `delta d1, delta d2`
    /// (`tau . w = a1 . delta d1 + a2 . delta d2`); linear in `tau`.
    fn spin_terms<R: Real>(fr: &Frame<R>, tau: &[R; 3]) -> [[R; 3]; 4] {
        let [ex, ey, ez] = fr.e;
        let (tx, ty, tz) = (v3::dot(tau, &ex), v3::dot(tau, &ey), v3::dot(tau, &ez));
        let (d2x, d2y) = (v3::dot(&fr.d2, &ex), v3::dot(&fr.d2, &ey));
        let inv1 = R::c(1.0) / fr.n1;
        let s = -(tx * d2x / d2y) - ty;
        let a1 = v3::scale(inv1, &v3::add(&v3::scale(tz, &ey), &v3::scale(s, &ez)));
        let a2 = v3::scale(tx / d2y, &ez);
        [v3::sub(&v3::scale(R::c(-1.0), &a1), &a2), v3::sub(&a1, &a2), v3::add(&a1, &a2), v3::sub(&a2, &a1)]
    }

    /// The local Cauchy forces of a block of elements: the kinematics of
    /// each element, then `Lambda = K Q` for the whole block as two
    /// matrix–matrix products (membrane `32 x 32` and bending `16 x 16`
    /// stiffness times the local coordinates of all elements, one column
    /// per element, element-major), then the transformation of each
    /// element's multipliers. Nothing is allocated: the block lives on the
    /// stack.
    fn cauchy_block(
        &self,
        km: &MembraneStiffness,
        kb: &BendingStiffness,
        ue: &[[f64; NE]],
        fe: &mut [[f64; NE]],
    ) -> f64 {
        const M: usize = 2 * NB;
        let nb = ue.len();
        assert!(nb <= BLOCK && fe.len() == nb, "a block holds at most {BLOCK} elements");
        SCRATCH.with_borrow_mut(|sc| {
            let CauchyScratch { frames, qm, qb, lm, lb } = &mut **sc;
            for (e, (fr, u)) in frames.iter_mut().zip(ue).enumerate() {
                *fr = self.frame(u);
                let mut q = [0.0; NE];
                self.local_q(fr, u, &mut q);
                for k in 0..NB {
                    qm[M * e + 2 * k] = q[3 * k];
                    qm[M * e + 2 * k + 1] = q[3 * k + 1];
                    qb[NB * e + k] = q[3 * k + 2];
                }
            }
            stiffness_products(km, kb, &qm[..M * nb], &qb[..NB * nb], &mut lm[..M * nb], &mut lb[..NB * nb]);
            let mut energy = 0.0;
            for (e, ((fr, u), f)) in frames.iter().zip(ue).zip(fe.iter_mut()).enumerate() {
                let mut lambda = [0.0; NE];
                let mut twice = 0.0;
                for k in 0..NB {
                    let (a, b, c) = (lm[M * e + 2 * k], lm[M * e + 2 * k + 1], lb[NB * e + k]);
                    lambda[3 * k] = a;
                    lambda[3 * k + 1] = b;
                    lambda[3 * k + 2] = c;
                    twice += a * qm[M * e + 2 * k] + b * qm[M * e + 2 * k + 1] + c * qb[NB * e + k];
                }
                energy += 0.5 * twice;
                self.transform(fr, u, &lambda, f);
            }
            energy
        })
    }

    /// The consistent tangent
    /// `K_T = (dq/dQ)^T H (dq/dQ) + sum_k lambda_k d2q_k/dQ2`, `H = d2U/dq2`
    /// the local Hessian of the strain model, column by column (`j` a
    /// coordinate of the element):
    ///
    /// - `dq/dQ_j`: for the 12 corner positions, which move the frame, by a
    ///   forward-mode dual pass of the constraint map; for the 36 slopes and
    ///   twists, which do not, in closed form: `dq_k/dQ_j = e_c` for the
    ///   coordinate's own nodal vector `k` and component `c`, zero
    ///   otherwise;
    /// - `dlambda/dQ = H dq/dQ` for all 48 columns at once
    ///   ([`StrainModel::hessian_times`]: the constant `K` of Cauchy, the
    ///   closed-form Hessian of von Kármán);
    /// - `dF/dQ_j`: for the corner positions, a dual pass of the
    ///   transformation with `lambda` carrying its derivative; for the
    ///   others the frame is fixed and the transformation is linear in
    ///   `lambda`, so the column is the transformation of `dlambda/dQ_j`
    ///   plus the frame term of `d tau = g_k x e_c` (`tau = sum g_k x v_k`).
    ///
    /// Exact like the plain dual-number tangent of the whole force, which
    /// the tests compare it with, and with finite differences of the force.
    fn closed_tangent(&self, ue: &[f64; NE], f: &mut [f64; NE], k: &mut [f64; NE * NE]) -> f64 {
        let fr = self.frame(ue);
        let mut q = [0.0; NE];
        self.local_q(&fr, ue, &mut q);
        let mut lambda = [0.0; NE];
        let u = self.strain.energy_gradient(&q, &mut lambda);
        self.transform(&fr, ue, &lambda, f);
        let position = |j: usize| j % 12 < 3;
        let mut ud = ue.map(|v| Dual::new(v, 0.0));
        let mut jq = [0.0; NE * NE];
        let mut frames = [None; NE];
        for (j, col) in jq.chunks_exact_mut(NE).enumerate() {
            if position(j) {
                ud[j].d = 1.0;
                let frd = self.frame(&ud);
                let mut qd = [Dual::default(); NE];
                self.local_q(&frd, &ud, &mut qd);
                ud[j].d = 0.0;
                for (x, y) in col.iter_mut().zip(&qd) {
                    *x = y.d;
                }
                frames[j] = Some(frd);
            } else {
                let (n, c) = (j / 3, j % 3);
                for i in 0..3 {
                    col[3 * n + i] = fr.e[i][c];
                }
            }
        }
        let mut dl = [0.0; NE * NE];
        self.strain.hessian_times(&q, &jq, &mut dl);
        let mut col = [0.0; NE];
        for (j, dlambda) in dl.chunks_exact(NE).enumerate() {
            match &frames[j] {
                Some(frd) => {
                    ud[j].d = 1.0;
                    let ld: [Dual; NE] = std::array::from_fn(|i| Dual::new(lambda[i], dlambda[i]));
                    let mut fd = [Dual::default(); NE];
                    self.transform(frd, &ud, &ld, &mut fd);
                    ud[j].d = 0.0;
                    for (c, x) in col.iter_mut().zip(&fd) {
                        *c = x.d;
                    }
                }
                None => {
                    let ld: &[f64; NE] = dlambda.try_into().expect("a column of 48");
                    self.transform(&fr, ue, ld, &mut col);
                    let (n, c) = (j / 3, j % 3);
                    let l = &lambda[3 * n..3 * n + 3];
                    let g: [f64; 3] =
                        std::array::from_fn(|i| l[0] * fr.e[0][i] + l[1] * fr.e[1][i] + l[2] * fr.e[2][i]);
                    let mut unit = [0.0; 3];
                    unit[c] = 1.0;
                    for (node, cf) in Self::spin_terms(&fr, &cross(&g, &unit)).iter().enumerate() {
                        for i in 0..3 {
                            col[12 * node + i] += cf[i];
                        }
                    }
                }
            }
            for i in 0..NE {
                k[i * NE + j] = col[i];
            }
        }
        u
    }

    /// `k = dF/dQ_e` (row-major, not symmetrized) by one forward-mode dual
    /// pass of the whole force per element coordinate: exact for any strain
    /// model, the tests' reference of the closed form.
    #[cfg(test)]
    fn dual_tangent(&self, ue: &[f64; NE], k: &mut [f64; NE * NE]) {
        let mut ud = ue.map(|v| Dual::new(v, 0.0));
        let mut fd = [Dual::default(); NE];
        for j in 0..NE {
            ud[j].d = 1.0;
            self.energy_force(&ud, &mut fd);
            ud[j].d = 0.0;
            for i in 0..NE {
                k[i * NE + j] = fd[i].d;
            }
        }
    }

    /// The local velocities `dq/dt = (dq/dQ_e) ve` at displacement `ue`
    /// (one dual-number pass of the constraint map).
    fn local_rates(&self, ue: &[f64; NE], ve: &[f64; NE]) -> ([f64; NE], [f64; NE]) {
        let mut ud = [Dual::default(); NE];
        for i in 0..NE {
            ud[i] = Dual::new(ue[i], ve[i]);
        }
        let fr = self.frame(&ud);
        let mut q = [Dual::default(); NE];
        self.local_q(&fr, &ud, &mut q);
        (q.map(|x| x.v), q.map(|x| x.d))
    }

    /// The local coordinates `q` (seed eq. 2) of element displacement `ue`.
    pub fn local_coordinates(&self, ue: &[f64; NE]) -> [f64; NE] {
        let mut q = [0.0; NE];
        self.local_q(&self.frame(ue), ue, &mut q);
        q
    }

    /// The multipliers `lambda = dU/dq` of the artificial constraints at
    /// element displacement `ue` (closed form, no iteration).
    pub fn multipliers(&self, ue: &[f64; NE]) -> [f64; NE] {
        let q = self.local_coordinates(ue);
        let mut lambda = [0.0; NE];
        self.strain.energy_gradient(&q, &mut lambda);
        lambda
    }
}

impl Formulation for LocalFrame {
    fn kind(&self) -> FormulationKind {
        self.kind
    }

    fn rate_force(&self, ue: &[f64; NE], ve: &[f64; NE], f: &mut [f64; NE]) {
        // Strain rates follow from the local velocities; a rigid motion has
        // dq/dt = 0 and so no rate force.
        let (q, qdot) = self.local_rates(ue, ve);
        let mut lambda = [0.0; NE];
        self.strain.rate_multipliers(&q, &qdot, &mut lambda);
        self.transform(&self.frame(ue), ue, &lambda, f);
    }

    fn energy(&self, ue: &[f64; NE]) -> f64 {
        let q = self.local_coordinates(ue);
        let mut lambda = [0.0; NE];
        self.strain.energy_gradient(&q, &mut lambda)
    }

    fn force(&self, ue: &[f64; NE], f: &mut [f64; NE]) -> f64 {
        self.energy_force(ue, f)
    }

    fn force_block(&self, ue: &[[f64; NE]], fe: &mut [[f64; NE]]) -> f64 {
        match self.strain.cauchy_stiffness() {
            Some((km, kb)) => self.cauchy_block(km, kb, ue, fe),
            None => ue.iter().zip(fe.iter_mut()).map(|(u, f)| self.energy_force(u, f)).sum(),
        }
    }

    fn tangent(&self, ue: &[f64; NE], f: &mut [f64; NE], k: &mut [f64; NE * NE]) -> f64 {
        let u = self.closed_tangent(ue, f, k);
        // Symmetrize the rounding: K_T is a Hessian.
        for i in 0..NE {
            for j in 0..i {
                let s = 0.5 * (k[i * NE + j] + k[j * NE + i]);
                k[i * NE + j] = s;
                k[j * NE + i] = s;
            }
        }
        u
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::element::Plate48;

    /// The formulation of `kind` on a 50 x 40 mm element, its tangent at a
    /// large deformation with a large rotation (not small anywhere), and
    /// that state.
    fn tangent_at_large_deformation(kind: FormulationKind) -> (LocalFrame, [f64; NE], Box<[f64; NE * NE]>) {
        let m = Material { youngs_modulus: 2.0e5, poisson_ratio: 0.3, density: 1.0, thickness: 0.01 };
        let el = Plate48::new(0.05, 0.04);
        let f = LocalFrame::new(kind, &el, &m, 5, ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]));
        let ue: [f64; NE] = std::array::from_fn(|i| 0.03 * ((i as f64) * 1.37).sin() + 0.2 * ((i as f64) * 0.41).cos());
        let (mut force, mut k) = ([0.0; NE], Box::new([0.0; NE * NE]));
        f.tangent(&ue, &mut force, &mut k);
        (f, ue, k)
    }

    /// The closed-form tangent of `kind` against the symmetrized plain
    /// dual-number tangent, to `tol` relative to its largest entry.
    fn assert_closed_form_equals_dual(kind: FormulationKind, tol: f64) {
        let (f, ue, k) = tangent_at_large_deformation(kind);
        let mut plain = [0.0; NE * NE];
        f.dual_tangent(&ue, &mut plain);
        let kmax = k.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for i in 0..NE {
            for j in 0..NE {
                let p = 0.5 * (plain[i * NE + j] + plain[j * NE + i]);
                assert!((p - k[i * NE + j]).abs() <= tol * kmax, "({i}, {j}): {p} vs {}", k[i * NE + j]);
            }
        }
    }

    #[test]
    fn closed_form_cauchy_tangent_equals_the_plain_dual_number_tangent() {
        assert_closed_form_equals_dual(FormulationKind::LocalCauchy, 1e-11);
    }

    #[test]
    fn closed_form_von_karman_tangent_equals_the_plain_dual_number_tangent() {
        assert_closed_form_equals_dual(FormulationKind::LocalVonKarman, 1e-11);
    }

    #[test]
    fn closed_form_von_karman_tangent_equals_finite_differences_of_the_force() {
        let (f, ue, k) = tangent_at_large_deformation(FormulationKind::LocalVonKarman);
        let kmax = k.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let h = 1e-6;
        let force = |j: usize, s: f64| {
            let mut u = ue;
            u[j] += s;
            let mut fo = [0.0; NE];
            f.force(&u, &mut fo);
            fo
        };
        let mut worst = 0.0f64;
        for j in 0..NE {
            let (fp, fm) = (force(j, h), force(j, -h));
            for i in 0..NE {
                worst = worst.max(((fp[i] - fm[i]) / (2.0 * h) - k[i * NE + j]).abs());
            }
        }
        assert!(worst <= 1e-8 * kmax, "worst difference {worst} of {kmax}");
    }
}
