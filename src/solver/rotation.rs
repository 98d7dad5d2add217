//! A factorization of the iteration matrix reused after the plate has
//! turned, through the best-fit rigid rotation since it was made.
//!
//! Every elastic force law of the crate is objective: turning a
//! configuration `q` by a rotation `R` turns its forces and tangent with it,
//! `K(Q q) = Q K(q) Q^T`, with `Q` the block-diagonal matrix of one `R`
//! block per nodal vector (positions, slopes and twist, 4 per node), and the
//! ANCF mass is invariant under `Q` (`M = m (x) I3`). So when the plate
//! has moved from `q0`, where the iteration matrix `S0` was factorized, to
//! nearly a rotation of it, `q ~ Q q0`, then `S(q) ~ Q S0 Q^T` and
//! `S(q)^-1 b ~ Q S0^-1 Q^T b`: two rotations of the vector around the old
//! factorization's solve.
//!
//! The rotation is the Kabsch (1976) fit of the nodal positions: with `a_i`
//! and `b_i` the positions at the factorization and now, centred on their
//! means, `H = sum a_i b_i^T = U S V^T` and `R = V diag(1, 1, d) U^T`,
//! `d = sign det(V U^T)`, the rotation that minimizes `sum |b_i - R a_i|^2`.
//!
//! Supports break the invariance only where a nodal vector is partly
//! prescribed; the prescribed components are dropped after the rotation.
//! That makes it a preconditioner, not an identity: convergence is always
//! judged on the true residual.

use super::linear::{Factor, LinearError};
use crate::mesh::COORDS_PER_NODE;
use crate::model::{DofMap, Model};

/// A 3 x 3 rotation, row-major.
pub type Rotation = [[f64; 3]; 3];

/// The identity rotation.
pub const IDENTITY: Rotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// The best-fit rotation `R` (Kabsch) taking the nodal positions of the
/// full displacement `from` to those of `to` (`q = q_ref + u`), about
/// their centroids. The identity if the fit is degenerate (fewer than three
/// nodes off one line).
pub fn best_fit_rotation(model: &Model, from: &[f64], to: &[f64]) -> Rotation {
    let nodes = model.n_coords() / COORDS_PER_NODE;
    let position = |u: &[f64], n: usize| -> [f64; 3] {
        let b = COORDS_PER_NODE * n;
        std::array::from_fn(|c| model.q_ref[b + c] + u[b + c])
    };
    let mut ca = [0.0; 3];
    let mut cb = [0.0; 3];
    for n in 0..nodes {
        let (a, b) = (position(from, n), position(to, n));
        for c in 0..3 {
            ca[c] += a[c];
            cb[c] += b[c];
        }
    }
    let inv = 1.0 / nodes as f64;
    let mut h = faer::Mat::<f64>::zeros(3, 3);
    for n in 0..nodes {
        let (a, b) = (position(from, n), position(to, n));
        for i in 0..3 {
            for j in 0..3 {
                h[(i, j)] += (a[i] - ca[i] * inv) * (b[j] - cb[j] * inv);
            }
        }
    }
    let Ok(svd) = h.svd() else { return IDENTITY };
    let (u, v, s) = (svd.U(), svd.V(), svd.S().column_vector());
    if s[1].is_nan() || s[1] <= 1e-12 * s[0] {
        return IDENTITY;
    }
    let vu = v * u.transpose();
    let det = vu[(0, 0)] * (vu[(1, 1)] * vu[(2, 2)] - vu[(1, 2)] * vu[(2, 1)])
        - vu[(0, 1)] * (vu[(1, 0)] * vu[(2, 2)] - vu[(1, 2)] * vu[(2, 0)])
        + vu[(0, 2)] * (vu[(1, 0)] * vu[(2, 1)] - vu[(1, 1)] * vu[(2, 0)]);
    let d = if det < 0.0 { -1.0 } else { 1.0 };
    std::array::from_fn(|i| {
        std::array::from_fn(|j| v[(i, 0)] * u[(j, 0)] + v[(i, 1)] * u[(j, 1)] + d * v[(i, 2)] * u[(j, 2)])
    })
}

/// The angle of a rotation \[rad\].
pub fn angle(r: &Rotation) -> f64 {
    (0.5 * (r[0][0] + r[1][1] + r[2][2] - 1.0)).clamp(-1.0, 1.0).acos()
}

/// The free coordinates grouped by nodal vector (position, slopes, twist
/// of each node): the blocks that `Q` turns.
#[derive(Clone, Debug)]
pub struct NodalBlocks {
    /// Free indices of the three components of each nodal vector with at
    /// least one free component (`None` for a prescribed component).
    blocks: Vec<[Option<usize>; 3]>,
    /// Number of free coordinates.
    n: usize,
}

impl NodalBlocks {
    /// The blocks of the free coordinates of `dofs`.
    pub fn new(dofs: &DofMap) -> Self {
        let blocks = dofs
            .full_to_free
            .chunks_exact(3)
            .map(|b| [b[0], b[1], b[2]])
            .filter(|b| b.iter().any(Option::is_some))
            .collect();
        Self { blocks, n: dofs.n_free() }
    }

    /// Number of free coordinates.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// `x <- Q x` (or `Q^T x` if `transpose`) on a vector of the free
    /// coordinates; a prescribed component counts as zero and its turned
    /// value is dropped.
    pub fn turn(&self, r: &Rotation, x: &mut [f64], transpose: bool) {
        if *r == IDENTITY {
            return;
        }
        for b in &self.blocks {
            let v: [f64; 3] = std::array::from_fn(|c| b[c].map_or(0.0, |i| x[i]));
            for (c, i) in b.iter().enumerate() {
                if let Some(i) = i {
                    x[*i] = if transpose {
                        r[0][c] * v[0] + r[1][c] * v[1] + r[2][c] * v[2]
                    } else {
                        r[c][0] * v[0] + r[c][1] * v[1] + r[c][2] * v[2]
                    };
                }
            }
        }
    }

    /// Solve `S x = b` in place approximately by `x = Q S0^-1 Q^T b`, with
    /// `S0` factorized in `factor` and `Q` the blocks of `r`.
    pub fn solve(&self, factor: &Factor, r: &Rotation, rhs: &mut [f64]) -> Result<(), LinearError> {
        self.turn(r, rhs, true);
        factor.solve(rhs)?;
        self.turn(r, rhs, false);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formulation::{FormulationKind, Material};
    use crate::math::{mat_vec, normalized, rotation};
    use crate::mesh::{Mesh, Placement};

    /// A free plate (no supports), a deformed state `u0`, and the full
    /// displacement of that state turned by `r` about the origin and moved
    /// by `shift`.
    fn turned(kind: FormulationKind, r: &Rotation, shift: f64) -> (Model, Vec<f64>, Vec<f64>) {
        let m = Material { youngs_modulus: 2.0e7, poisson_ratio: 0.3, density: 1000.0, thickness: 0.01 };
        let mesh = Mesh::new(0.3, 0.2, 3, 2, Placement::identity());
        let f = kind.build(mesh.element(), &m, 5, (mesh.placement.e1, mesh.placement.e2));
        let model = Model::new(mesh, m, f, vec![], &[]);
        let n = model.n_coords();
        let u0: Vec<f64> = (0..n).map(|i| 2e-3 * (((i * 7919) % 13) as f64 - 6.0)).collect();
        let mut u1 = vec![0.0; n];
        for (k, (b1, b0)) in u1.chunks_exact_mut(3).zip(u0.chunks_exact(3)).enumerate() {
            let q0: [f64; 3] = std::array::from_fn(|c| model.q_ref[3 * k + c] + b0[c]);
            let q1 = mat_vec(r, &q0);
            // Positions also move by `shift`; slopes and twist only turn.
            let moved = if k % 4 == 0 { shift } else { 0.0 };
            for c in 0..3 {
                b1[c] = q1[c] + moved - model.q_ref[3 * k + c];
            }
        }
        (model, u0, u1)
    }

    #[test]
    fn recovers_the_rotation_of_a_turned_plate() {
        let r = rotation(&normalized(&[0.3, -0.5, 0.8]).expect("axis"), 0.7);
        let (model, u0, u1) = turned(FormulationKind::LocalCauchy, &r, 0.25);
        let fit = best_fit_rotation(&model, &u0, &u1);
        for i in 0..3 {
            for j in 0..3 {
                assert!((fit[i][j] - r[i][j]).abs() < 1e-12, "{fit:?} vs {r:?}");
            }
        }
        assert!((angle(&fit) - 0.7).abs() < 1e-12);
        assert!(angle(&best_fit_rotation(&model, &u0, &u0)) < 1e-7);
    }

    /// `S(Q q) = Q S(q) Q^T` for the iteration matrix `S = M + c K_T` of
    /// every formulation: the rotated old factorization solves the turned
    /// plate's system to round-off.
    #[test]
    fn a_rotated_factorization_solves_the_turned_plate() {
        let r = rotation(&normalized(&[-0.2, 0.9, 0.4]).expect("axis"), 1.1);
        for kind in FormulationKind::ALL {
            let (model, u0, u1) = turned(kind, &r, -0.1);
            let mass = model.mass_matrix();
            let matrix = |u: &[f64]| {
                let mut k = model.new_tangent();
                let mut f = vec![0.0; model.n_coords()];
                model.elastic_tangent(u, &mut f, &mut k);
                for (s, m) in k.values.iter_mut().zip(&mass.values) {
                    *s = m + 1e-4 * *s;
                }
                k
            };
            let (s0, s1) = (matrix(&u0), matrix(&u1));
            let mut solver = crate::solver::linear::SparseSolver::new();
            let factor = solver.factor(&s0, true).expect("factorized");
            let b: Vec<f64> = (0..model.n_free()).map(|i| (0.37 * i as f64).sin()).collect();
            let mut x = b.clone();
            let blocks = NodalBlocks::new(&model.dofs);
            blocks.solve(&factor, &best_fit_rotation(&model, &u0, &u1), &mut x).expect("solved");
            let mut sx = vec![0.0; b.len()];
            s1.mul_vec(&x, &mut sx);
            let err = sx.iter().zip(&b).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(err < 1e-9, "{}: |S1 x - b| = {err:e}", kind.name());
            // Unrotated, the old factorization is far off.
            let mut y = b.clone();
            factor.solve(&mut y).expect("solved");
            s1.mul_vec(&y, &mut sx);
            let off = sx.iter().zip(&b).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(off > 1e-3, "{}: {off:e}", kind.name());
        }
    }
}
