//! Newton corrections of the implicit step by preconditioned conjugate
//! gradients ([`solve`]) on the exact iteration matrix
//! `S` of the step, with an older factorization, turned by the best-fit
//! rotation of the plate since it was made ([`super::rotation`]), as the
//! preconditioner.
//!
//! On a stiff membrane (B3) a factorization one step old, as the Newton
//! matrix, does not reduce the residual at all: between two steps the
//! plate bends a little, its stiff membrane directions turn a little, and
//! a membrane stiffness `(L/h)^2` times the bending one amplifies that.
//! The error of the old factorization is nevertheless confined to few
//! directions, which conjugate gradients remove in two to four iterations.
//! When that is cheaper than a new factorization is measured in
//! [`super::generalized_alpha`].

use super::linear::Factor;
use super::rotation::{NodalBlocks, Rotation};
use crate::model::SparseTangent;

/// `x = Q S0^-1 Q^T b`: a factorization `S0` seen through the rotation `Q`.
#[derive(Debug)]
pub struct Preconditioner<'a> {
    /// The factorization of the iteration matrix at an earlier state.
    pub factor: &'a Factor,
    /// The nodal vectors of the free coordinates.
    pub blocks: &'a NodalBlocks,
    /// The best-fit rotation of the plate since the factorization.
    pub rotation: Rotation,
}

impl Preconditioner<'_> {
    /// `x <- Q S0^-1 Q^T x`; `false` if the solve was not finite.
    fn apply(&self, x: &mut [f64]) -> bool {
        self.blocks.solve(self.factor, &self.rotation, x).is_ok()
    }
}

/// Work vectors of the conjugate gradients, kept between solves.
#[derive(Debug, Default)]
pub struct Workspace {
    x: Vec<f64>,
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    sp: Vec<f64>,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Solve `S x = b` for symmetric positive definite `s` by preconditioned
/// conjugate gradients (Hestenes–Stiefel) from `x = 0`, to
/// `|b - S x| <= tolerance |b|` in at most `max_iterations` iterations.
/// `rhs` holds `b` on entry and, if the solve converged, `x` on exit.
/// Returns the iterations taken, or `None` (and `rhs` untouched) if it did
/// not converge, met a direction of non-positive curvature or a non-finite
/// preconditioner solve.
///
/// Written here rather than taken from faer: faer 0.24.4's
/// `conjugate_gradient` with a zero initial guess reads its residual
/// before setting it, and this loop uses the tangent's own parallel
/// symmetric product.
pub fn solve(
    s: &SparseTangent,
    pre: &Preconditioner,
    rhs: &mut [f64],
    tolerance: f64,
    max_iterations: usize,
    work: &mut Workspace,
) -> Option<usize> {
    let n = rhs.len();
    let Workspace { x, r, z, p, sp } = work;
    for v in [&mut *x, &mut *r, &mut *z, &mut *p, &mut *sp] {
        v.clear();
        v.resize(n, 0.0);
    }
    r.copy_from_slice(rhs);
    let threshold = tolerance * dot(r, r).sqrt();
    z.copy_from_slice(r);
    if !pre.apply(z) {
        return None;
    }
    p.copy_from_slice(z);
    let mut rz = dot(r, z);
    for k in 1..=max_iterations {
        s.mul_symmetric(p, sp);
        let curvature = dot(p, sp);
        if curvature.is_nan() || curvature <= 0.0 {
            return None;
        }
        let alpha = rz / curvature;
        for i in 0..n {
            x[i] += alpha * p[i];
            r[i] -= alpha * sp[i];
        }
        if dot(r, r).sqrt() <= threshold {
            rhs.copy_from_slice(x);
            return Some(k);
        }
        z.copy_from_slice(r);
        if !pre.apply(z) {
            return None;
        }
        let rz_new = dot(r, z);
        let beta = rz_new / rz;
        rz = rz_new;
        for i in 0..n {
            p[i] = z[i] + beta * p[i];
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formulation::{FormulationKind, Material};
    use crate::mesh::{Edge, Mesh, Placement};
    use crate::model::{Model, Support};
    use crate::solver::rotation::IDENTITY;

    #[test]
    fn conjugate_gradients_solve_with_an_older_factorization() {
        let m = Material { youngs_modulus: 2.0e7, poisson_ratio: 0.3, density: 1000.0, thickness: 0.01 };
        let mesh = Mesh::new(0.3, 0.2, 3, 2, Placement::identity());
        let f = FormulationKind::LocalCauchy.build(mesh.element(), &m, 5, (mesh.placement.e1, mesh.placement.e2));
        let model = Model::new(mesh, m, f, vec![Support::Hinged(Edge::X0)], &[]);
        let mass = model.mass_matrix();
        let matrix = |amp: f64| {
            let u: Vec<f64> = (0..model.n_coords()).map(|i| amp * (0.3 * i as f64).sin()).collect();
            let mut k = model.new_tangent();
            let mut f = vec![0.0; model.n_coords()];
            model.elastic_tangent(&u, &mut f, &mut k);
            for (s, m) in k.values.iter_mut().zip(&mass.values) {
                *s = m + 1e-4 * *s;
            }
            k
        };
        // S1 at a deformed state (a larger one makes K_T, and with this
        // small mass S, indefinite: conjugate gradients then return None).
        let (s0, s1) = (matrix(0.0), matrix(1e-4));
        let factor = crate::solver::linear::SparseSolver::new().factor(&s0, true).expect("factorized");
        let blocks = NodalBlocks::new(&model.dofs);
        let pre = Preconditioner { factor: &factor, blocks: &blocks, rotation: IDENTITY };
        let b: Vec<f64> = (0..model.n_free()).map(|i| (0.37 * i as f64).cos()).collect();
        let mut x = b.clone();
        let k = solve(&s1, &pre, &mut x, 1e-10, 200, &mut Workspace::default()).expect("converged");
        let mut sx = vec![0.0; b.len()];
        s1.mul_vec(&x, &mut sx);
        let norm = |v: &[f64]| v.iter().map(|a| a * a).sum::<f64>().sqrt();
        let err: Vec<f64> = sx.iter().zip(&b).map(|(a, b)| a - b).collect();
        assert!(norm(&err) <= 1e-9 * norm(&b), "{k} iterations, |S x - b| / |b| = {:e}", norm(&err) / norm(&b));
        assert!(k > 1, "{k}");
    }
}
