//! Where the system's coordinates are ([`Layout`]): the plates' free
//! coordinates first, side by side, then 12 per rigid body
//! ([`crate::model::body`]: the centre `x` and the axes `e_1, e_2, e_3`).
//! A plate coordinate is a free unknown `z_i` or, held by a support, the
//! constant `q_ref + prescribed`; the fields of a plate are interpolated,
//! `r(X, Y) = sum_k N_k(X, Y) q_k`, and a body's point with body
//! coordinates `X` is `x + X_i e_i`. [`reference`] gives `z` at t = 0 and
//! [`orthonormality`] a body's six equations `e_i . e_j = delta_ij`.

use super::affine::{Affine, AffineVec};
use super::polynomial::Equation;
use crate::math::Vec3;
use crate::model::body::{RigidBody, BODY_COORDS};
use crate::model::supports::DofMap;
use crate::model::Plate;

/// The system's absolute coordinates at the reference, `z0`
/// ([`fn@reference`]), and the one map from the solvers' unknowns (the
/// plates' free displacements, then the bodies' coordinates from their
/// start) to absolute coordinates: `z = z0 + x`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Reference(pub Vec<f64>);

impl Reference {
    /// `z0 + x`.
    pub fn absolute(&self, x: &[f64]) -> Vec<f64> {
        self.0.iter().zip(x).map(|(r, xi)| r + xi).collect()
    }

    /// `z0 + x` into `z` (resized to fit).
    pub fn absolute_into(&self, x: &[f64], z: &mut Vec<f64>) {
        z.clear();
        z.extend(self.0.iter().zip(x).map(|(r, xi)| r + xi));
    }

    /// `true` if it holds no coordinates (`Reference::default()`, which the
    /// solvers keep for plates alone, where no equation needs `z`).
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

/// Where the system's coordinates are: the plates' free coordinates first
/// (side by side, [`crate::model::Model::from_plates`]), then 12 per body.
#[derive(Clone, Copy, Debug)]
pub struct Layout<'a> {
    /// The plates.
    pub plates: &'a [Plate],
    /// Their free / prescribed split, side by side.
    pub dofs: &'a DofMap,
    /// Their reference coordinates (full).
    pub q_ref: &'a [f64],
}

impl Layout<'_> {
    /// Index of body `b`'s first coordinate.
    pub fn body(&self, b: usize) -> usize {
        self.dofs.n_free() + BODY_COORDS * b
    }

    /// Plate coordinate `d` (full index over all plates) as an affine form.
    fn plate_coord(&self, d: usize) -> Affine {
        match self.dofs.full_to_free[d] {
            Some(i) => Affine { terms: vec![(i, 1.0)], constant: 0.0 },
            None => Affine::constant(self.q_ref[d] + self.dofs.prescribed[d]),
        }
    }

    /// Nodal vector `slot` (0 position, 1 `R_X`, 2 `R_Y`, 3 `R_XY`) of
    /// plate `p`'s `node`.
    pub fn node_vector(&self, p: usize, node: usize, slot: usize) -> AffineVec {
        let base = self.plates[p].coords.start;
        std::array::from_fn(|c| self.plate_coord(base + 12 * node + 3 * slot + c))
    }

    /// The position of plate `p`'s material point `(X, Y)`, or `None` off
    /// the plate.
    pub fn plate_point(&self, p: usize, x: f64, y: f64) -> Option<AffineVec> {
        self.plate_field(p, x, y, crate::element::D_N)
    }

    /// A field of plate `p` at material point `(X, Y)`: the position
    /// (`derivative` [`crate::element::D_N`]) or a slope `r_X`, `r_Y`
    /// ([`crate::element::D_X`], [`crate::element::D_Y`]); `None` off the plate.
    pub fn plate_field(&self, p: usize, x: f64, y: f64, derivative: usize) -> Option<AffineVec> {
        let plate = &self.plates[p];
        let (e, lx, ly) = plate.mesh.locate(x, y)?;
        let s = plate.mesh.element().shape(lx, ly);
        let dofs = plate.element_dofs(e);
        let mut r: AffineVec = Default::default();
        for k in 0..16 {
            let n = s.d[derivative][k];
            if n == 0.0 {
                continue;
            }
            for (c, rc) in r.iter_mut().enumerate() {
                rc.add_scaled(n, &self.plate_coord(dofs[3 * k + c]));
            }
        }
        Some(r)
    }

    /// Body `b`'s point with body coordinates `x`.
    pub fn body_point(&self, b: usize, x: &Vec3) -> AffineVec {
        let base = self.body(b);
        std::array::from_fn(|c| {
            let mut terms = vec![(base + c, 1.0)];
            terms.extend((0..3).map(|i| (base + 3 + 3 * i + c, x[i])));
            Affine { terms, constant: 0.0 }
        })
    }

    /// Body `b`'s vector with body components `a`.
    pub fn body_vector(&self, b: usize, a: &Vec3) -> AffineVec {
        let base = self.body(b);
        std::array::from_fn(|c| Affine { terms: (0..3).map(|i| (base + 3 + 3 * i + c, a[i])).collect(), constant: 0.0 })
    }
}

/// The six orthonormality equations of body `b` (see [`crate::model::body`]):
/// `(e_i . e_i - 1)/2`, then `e_i . e_j`.
pub fn orthonormality(layout: &Layout, b: usize) -> Vec<Equation> {
    let e: [AffineVec; 3] = std::array::from_fn(|i| {
        let mut unit = [0.0; 3];
        unit[i] = 1.0;
        layout.body_vector(b, &unit)
    });
    RigidBody::ORTHONORMAL_PAIRS
        .iter()
        .map(|&(i, j)| {
            let mut eq = Equation::dot(&e[i], &e[j]);
            if i == j {
                for t in &mut eq.bilinear {
                    t.2 *= 0.5;
                }
                eq.constant -= 0.5;
            }
            eq
        })
        .collect()
}

/// The absolute system coordinates at t = 0: the plates' free reference
/// coordinates, then the bodies'.
pub fn reference(layout: &Layout, bodies: &[RigidBody]) -> Vec<f64> {
    let mut z: Vec<f64> = layout.dofs.free.iter().map(|&d| layout.q_ref[d]).collect();
    for b in bodies {
        z.extend_from_slice(&b.q0);
    }
    z
}
