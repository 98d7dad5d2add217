//! Constraint equations as polynomials in the system's coordinates `z`
//! ([`Equation`]), with exact gradients, Hessians and curvatures, and
//! vectors of them ([`PolyVec`]).
//!
//! A joint equation is mostly a difference of two affine vectors
//! (coincident points, equal slopes: linear in `z`) or a dot product of two
//! (perpendicular directions: bilinear). A plate's normal is the cross
//! product of its slopes, quadratic: where a joint needs it (a clamp
//! between two plates, a direction out of a plate point's plane) the
//! equations are cubic or quartic. A monomial `t z_{i_1} ... z_{i_n}`
//! contributes, over its positions `m != l`,
//!
//! ```text
//! dg/dz_{i_m}             += t prod_{k != m} z_{i_k}
//! d2g/dz_{i_m} dz_{i_l}   += t prod_{k != m, l} z_{i_k}
//! v^T g'' v               += t v_{i_m} v_{i_l} prod_{k != m, l} z_{i_k}
//! ```
//!
//! (a repeated index is counted once per position, which gives the powers'
//! derivatives).

use super::affine::{Affine, AffineVec};
use crate::math::Vec3;

/// One constraint equation, a polynomial in `z`:
/// `g(z) = constant + sum c_i z_i + sum h_ij z_i z_j + sum t_m prod_{k in m} z_k`,
/// the last over monomials `m` of degree 3 or 4 (a clamp between plates, and
/// the normal of a plate point, a product of its slopes, dotted with
/// another direction).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Equation {
    /// `(i, c_i)`.
    pub linear: Vec<(usize, f64)>,
    /// `(i, j, h_ij)`.
    pub bilinear: Vec<(usize, usize, f64)>,
    /// `(indices, t)`: the monomials of degree 3 and more.
    pub higher: Vec<(Vec<usize>, f64)>,
    /// The constant.
    pub constant: f64,
    /// `true` if `g` is a length \[m\] (points that coincide), `false` if
    /// dimensionless (directions).
    pub length: bool,
}

/// `prod_k z[idx[k]]` over `k` not in `skip`.
fn product_but(idx: &[usize], z: &[f64], skip: &[usize]) -> f64 {
    idx.iter().enumerate().filter(|(k, _)| !skip.contains(k)).map(|(_, &i)| z[i]).product()
}

impl Equation {
    /// `g(z)`.
    pub fn value(&self, z: &[f64]) -> f64 {
        self.constant
            + self.linear.iter().map(|&(i, c)| c * z[i]).sum::<f64>()
            + self.bilinear.iter().map(|&(i, j, h)| h * z[i] * z[j]).sum::<f64>()
            + self.higher.iter().map(|(idx, t)| t * product_but(idx, z, &[])).sum::<f64>()
    }

    /// Append `dg/dz` at `z` to `out` as `(i, value)` pairs (an index may
    /// repeat; the pairs are to be summed).
    pub fn gradient(&self, z: &[f64], out: &mut Vec<(usize, f64)>) {
        out.extend(self.linear.iter().copied());
        for &(i, j, h) in &self.bilinear {
            out.push((i, h * z[j]));
            out.push((j, h * z[i]));
        }
        for (idx, t) in &self.higher {
            out.extend(idx.iter().enumerate().map(|(m, &i)| (i, t * product_but(idx, z, &[m]))));
        }
    }

    /// Append `scale g''(z)` to `out` as `(row, column, value)` entries,
    /// both triangles (repeated positions are to be summed). Constant but
    /// for the monomials of degree 3 and more.
    pub fn hessian_entries(&self, z: &[f64], scale: f64, out: &mut Vec<(usize, usize, f64)>) {
        for &(i, j, h) in &self.bilinear {
            out.push((i, j, scale * h));
            out.push((j, i, scale * h));
        }
        for (idx, t) in &self.higher {
            for m in 0..idx.len() {
                for l in (0..idx.len()).filter(|&l| l != m) {
                    out.push((idx[m], idx[l], scale * t * product_but(idx, z, &[m, l])));
                }
            }
        }
    }

    /// `v^T g''(z) v`: with the gradient's rate `G z''`, the second time
    /// derivative of `g` along a motion with velocity `v`.
    pub fn curvature(&self, z: &[f64], v: &[f64]) -> f64 {
        let mut sum = self.bilinear.iter().map(|&(i, j, h)| 2.0 * h * v[i] * v[j]).sum::<f64>();
        for (idx, t) in &self.higher {
            for m in 0..idx.len() {
                for l in (0..idx.len()).filter(|&l| l != m) {
                    sum += t * v[idx[m]] * v[idx[l]] * product_but(idx, z, &[m, l]);
                }
            }
        }
        sum
    }

    /// `true` if the gradient does not depend on `z`.
    pub fn is_linear(&self) -> bool {
        self.bilinear.is_empty() && self.higher.is_empty()
    }

    /// The coordinates it depends on (an index may repeat).
    pub fn coordinates(&self) -> impl Iterator<Item = usize> + '_ {
        self.linear
            .iter()
            .map(|t| t.0)
            .chain(self.bilinear.iter().flat_map(|t| [t.0, t.1]))
            .chain(self.higher.iter().flat_map(|t| t.0.iter().copied()))
    }

    /// The highest degree of its terms.
    pub fn degree(&self) -> usize {
        let low = if !self.bilinear.is_empty() { 2 } else { usize::from(!self.linear.is_empty()) };
        self.higher.iter().map(|(idx, _)| idx.len()).fold(low, usize::max)
    }

    /// `u - v` component `c`.
    pub(super) fn difference(u: &Affine, v: &Affine) -> Self {
        let mut a = u.clone();
        a.add_scaled(-1.0, v);
        Self { linear: a.terms, constant: a.constant, ..Self::default() }
    }

    /// The affine form `a` as a polynomial.
    pub(super) fn of(a: &Affine) -> Self {
        Self { linear: a.terms.clone(), constant: a.constant, ..Self::default() }
    }

    /// `a e + b f`.
    pub fn combine(a: f64, e: &Equation, b: f64, f: &Equation) -> Self {
        let mut out = Self { constant: a * e.constant + b * f.constant, ..Self::default() };
        for (s, x) in [(a, e), (b, f)] {
            out.linear.extend(x.linear.iter().map(|&(i, c)| (i, s * c)));
            out.bilinear.extend(x.bilinear.iter().map(|&(i, j, h)| (i, j, s * h)));
            out.higher.extend(x.higher.iter().map(|(idx, t)| (idx.clone(), s * t)));
        }
        out
    }

    /// Its terms as `(indices, coefficient)`, the constant's indices empty.
    fn terms(&self) -> impl Iterator<Item = (Vec<usize>, f64)> + '_ {
        std::iter::once((Vec::new(), self.constant))
            .chain(self.linear.iter().map(|&(i, c)| (vec![i], c)))
            .chain(self.bilinear.iter().map(|&(i, j, h)| (vec![i, j], h)))
            .chain(self.higher.iter().cloned())
    }

    /// Add the monomial `coef prod_k z[idx[k]]`.
    fn add_monomial(&mut self, idx: Vec<usize>, coef: f64) {
        match idx.len() {
            0 => self.constant += coef,
            1 => self.linear.push((idx[0], coef)),
            2 => self.bilinear.push((idx[0], idx[1], coef)),
            _ => self.higher.push((idx, coef)),
        }
    }

    /// `e f`, expanded, like monomials merged ([`Equation::merged`]).
    fn product(e: &Equation, f: &Equation) -> Self {
        let mut out = Self::default();
        let g: Vec<(Vec<usize>, f64)> = f.terms().filter(|t| t.1 != 0.0).collect();
        for (a, ca) in e.terms().filter(|t| t.1 != 0.0) {
            for (b, cb) in &g {
                out.add_monomial(a.iter().chain(b).copied().collect(), ca * cb);
            }
        }
        out.merged()
    }

    /// The same polynomial with each monomial's indices sorted and like
    /// monomials summed (in the order of their first appearance), zeros
    /// dropped: products of interpolated slopes repeat monomials many times.
    fn merged(self) -> Self {
        let mut slot: std::collections::HashMap<Vec<usize>, usize> = std::collections::HashMap::new();
        let mut terms: Vec<(Vec<usize>, f64)> = Vec::new();
        for (mut idx, c) in self.terms().skip(1) {
            idx.sort_unstable();
            match slot.get(&idx) {
                Some(&k) => terms[k].1 += c,
                None => {
                    slot.insert(idx.clone(), terms.len());
                    terms.push((idx, c));
                }
            }
        }
        let mut out = Self { constant: self.constant, length: self.length, ..Self::default() };
        for (idx, c) in terms.into_iter().filter(|t| t.1 != 0.0) {
            out.add_monomial(idx, c);
        }
        out
    }

    /// `u . v`.
    pub(super) fn dot(u: &AffineVec, v: &AffineVec) -> Self {
        let mut e = Self::default();
        for c in 0..3 {
            let (a, b) = (&u[c], &v[c]);
            e.constant += a.constant * b.constant;
            e.linear.extend(a.terms.iter().map(|&(i, ci)| (i, ci * b.constant)));
            e.linear.extend(b.terms.iter().map(|&(j, cj)| (j, cj * a.constant)));
            for &(i, ci) in &a.terms {
                for &(j, cj) in &b.terms {
                    e.bilinear.push((i, j, ci * cj));
                }
            }
        }
        e
    }
}

/// A vector whose components are polynomials in `z` ([`Equation`]): a
/// direction fixed in a plate point, `alpha r_X + beta r_Y + gamma r_X x r_Y`
/// (its normal is a product of its slopes), or any [`AffineVec`] ([`lift`]).
pub type PolyVec = [Equation; 3];

/// `v` as a [`PolyVec`].
pub fn lift(v: &AffineVec) -> PolyVec {
    std::array::from_fn(|c| Equation::of(&v[c]))
}

/// `u . v`, expanded.
pub(super) fn poly_dot(u: &PolyVec, v: &PolyVec) -> Equation {
    (0..3)
        .fold(Equation::default(), |acc, c| Equation::combine(1.0, &acc, 1.0, &Equation::product(&u[c], &v[c])))
        .merged()
}

/// `u x v`, expanded.
pub(super) fn poly_cross(u: &PolyVec, v: &PolyVec) -> PolyVec {
    std::array::from_fn(|c| {
        let (i, j) = ((c + 1) % 3, (c + 2) % 3);
        Equation::combine(1.0, &Equation::product(&u[i], &v[j]), -1.0, &Equation::product(&u[j], &v[i])).merged()
    })
}

/// `sum_k s_k v_k`.
pub(super) fn poly_sum(terms: &[(f64, &PolyVec)]) -> PolyVec {
    std::array::from_fn(|c| {
        terms.iter().fold(Equation::default(), |acc, (s, v)| Equation::combine(1.0, &acc, *s, &v[c]))
    })
}

/// The value of `v` at `z`.
pub fn poly_value(v: &PolyVec, z: &[f64]) -> Vec3 {
    std::array::from_fn(|c| v[c].value(z))
}

/// `v` as an [`AffineVec`] if it is one.
pub(super) fn as_affine(v: &PolyVec) -> Option<AffineVec> {
    v.iter()
        .all(|c| c.bilinear.is_empty() && c.higher.is_empty())
        .then(|| std::array::from_fn(|c| Affine { terms: v[c].linear.clone(), constant: v[c].constant }))
}

/// `u . v` of two directions: [`Equation::dot`] when both are affine (the
/// usual case), else expanded.
pub(super) fn direction_dot(u: &PolyVec, v: &PolyVec) -> Equation {
    match (as_affine(u), as_affine(v)) {
        (Some(a), Some(b)) => Equation::dot(&a, &b),
        _ => poly_dot(u, v),
    }
}

/// The rate of `v` at `(z, z')`.
pub fn poly_rate(v: &PolyVec, z: &[f64], zdot: &[f64]) -> Vec3 {
    let mut g = Vec::new();
    std::array::from_fn(|c| {
        g.clear();
        v[c].gradient(z, &mut g);
        g.iter().map(|&(i, gi)| gi * zdot[i]).sum()
    })
}
