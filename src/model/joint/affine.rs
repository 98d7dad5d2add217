//! Affine forms in the system's absolute coordinates `z`,
//! `a(z) = constant + sum_i c_i z_i`, and vectors of three of them
//! ([`AffineVec`]).
//!
//! Every position a joint or a spring end needs, and most directions, are
//! affine in `z`: a plate's material point `r = sum_k N_k q_k` (ANCF:
//! positions are interpolated, not rotated), a body point `x + X_i e_i`, a
//! body vector `a_i e_i`, a ground point or vector (a constant; a plate
//! coordinate held by a support is a constant too). The rate of a form is
//! `a' = sum_i c_i z_i'`.

use crate::math::Vec3;

/// An affine form `constant + sum c_i z_i`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Affine {
    /// `(i, c_i)`.
    pub terms: Vec<(usize, f64)>,
    /// The constant.
    pub constant: f64,
}

impl Affine {
    /// The constant form `c`.
    pub(super) fn constant(c: f64) -> Self {
        Self { terms: Vec::new(), constant: c }
    }

    /// Its value at `z`.
    pub fn value(&self, z: &[f64]) -> f64 {
        self.constant + self.terms.iter().map(|&(i, c)| c * z[i]).sum::<f64>()
    }

    /// `self += s other`.
    pub(super) fn add_scaled(&mut self, s: f64, other: &Affine) {
        self.constant += s * other.constant;
        self.terms.extend(other.terms.iter().map(|&(i, c)| (i, s * c)));
    }
}

/// A vector whose components are affine in `z`.
pub type AffineVec = [Affine; 3];

/// A constant vector.
pub fn fixed_vector(v: &Vec3) -> AffineVec {
    std::array::from_fn(|c| Affine::constant(v[c]))
}

/// The rate of an affine vector at coordinate velocities `zdot`.
pub fn rate(v: &AffineVec, zdot: &[f64]) -> Vec3 {
    std::array::from_fn(|c| v[c].terms.iter().map(|&(i, k)| k * zdot[i]).sum())
}

/// The value of an affine vector at `z`.
pub fn value(v: &AffineVec, z: &[f64]) -> Vec3 {
    std::array::from_fn(|c| v[c].value(z))
}

/// `s v`.
pub(super) fn scaled(s: f64, v: &AffineVec) -> AffineVec {
    std::array::from_fn(|c| {
        let mut a = Affine::default();
        a.add_scaled(s, &v[c]);
        a
    })
}
