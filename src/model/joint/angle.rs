//! A revolute's or hinge's angle about its axis, its rate and gradient,
//! and the torsion spring and damper that act on it ([`TorsionSpring`]).
//!
//! With `u` fixed in side a and `p` fixed in side b, both across the axis
//! `n`,
//!
//! ```text
//! s = n . (p x u),   c = p . u,   theta = atan2(s, c)
//! theta' = (c s' - s c') / (s^2 + c^2)
//! d theta / dz = (c ds/dz - s dc/dz) / (s^2 + c^2)
//! ds/du = n x p,  ds/dp = u x n,  ds/dn = p x u,  dc/du = p,  dc/dp = u
//! ```
//!
//! A hinge takes the weighted mean of that over its edge nodes
//! ([`AngleVectors`]), each within pi of the first node's. A torsion
//! spring's moment on side a is `tau = -k d - c theta'`, its turn from rest
//! `d = theta - theta_0` taken within `(-pi, pi]`, its potential `k d^2 / 2`.

use super::{poly_rate, poly_value, Joint, PolyVec};
use crate::math::{cross, dot, Vec3};

/// A torsion spring and damper on a revolute or hinge: the moment about
/// the axis on side a (its opposite on b) is
/// `tau = -stiffness (theta - angle0) - damping theta'`, applied as the
/// generalized force `tau d theta / dz` (virtual work `tau d theta`), with
/// the potential `stiffness (theta - angle0)^2 / 2`. `theta` is the joint's
/// angle ([`Joint::angle`]), in `(-pi, pi]`: a spring is meant for turns of
/// less than half a revolution from the start.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TorsionSpring {
    /// [N m / rad]
    pub stiffness: f64,
    /// [N m s / rad]
    pub damping: f64,
    /// Unstressed angle \[rad\]; `None`, the angle at t = 0 (which
    /// [`Joint::new`] puts in).
    pub angle0: Option<f64>,
}

impl TorsionSpring {
    /// The unstressed angle \[rad\] (0 until [`Joint::new`] resolves it).
    pub fn rest(&self) -> f64 {
        self.angle0.unwrap_or(0.0)
    }

    /// The spring's turn from rest at the angle `theta` \[rad\], taken within
    /// `(-pi, pi]` (the angle itself jumps by a turn where it passes +-pi,
    /// as a hinge between plates folded onto each other can).
    pub fn deflection(&self, theta: f64) -> f64 {
        use std::f64::consts::{PI, TAU};
        let d = theta - self.rest();
        d - TAU * ((d - PI) / TAU).ceil()
    }
}

/// The branch of the first node's angle: the others are taken within pi of
/// it, so that the mean of a hinge's angles has no jump where they straddle
/// +-pi.
#[derive(Default)]
struct Branch(Option<f64>);

impl Branch {
    /// `theta` [rad] shifted by whole turns to within pi of the first.
    fn continued(&mut self, theta: f64) -> f64 {
        use std::f64::consts::TAU;
        match self.0 {
            None => {
                self.0 = Some(theta);
                theta
            }
            Some(first) => theta + TAU * ((first - theta) / TAU).round(),
        }
    }
}

/// `(u, p, n)` and a weight: one term of a joint's angle ([`Joint::angle`]).
#[derive(Clone, Debug)]
pub struct AngleVectors {
    /// Fixed in side a.
    pub u: PolyVec,
    /// Fixed in side b.
    pub p: PolyVec,
    /// The axis.
    pub n: PolyVec,
    /// Its share of the angle.
    pub weight: f64,
}

impl Joint {
    /// The angle of a revolute or hinge \[rad\] and its rate [rad/s] at
    /// `(z, z')`: with `u` fixed in a, `p` fixed in b and the axis `n`,
    /// `theta = atan2(n . (p x u), p . u)` in `(-pi, pi]` (right-handed
    /// about the axis, a relative to b), or for a hinge the weighted mean
    /// of that at its edge nodes ([`Joint::angle_vectors`]), each within pi
    /// of the first node's. `None` for other kinds.
    pub fn angle(&self, z: &[f64], zdot: &[f64]) -> Option<(f64, f64)> {
        if self.angle_vectors.is_empty() {
            return None;
        }
        let (mut theta, mut theta_rate) = (0.0, 0.0);
        let mut first = Branch::default();
        for AngleVectors { u, p, n, weight } in &self.angle_vectors {
            let (uv, pv, nv) = (poly_value(u, z), poly_value(p, z), poly_value(n, z));
            let (ud, pd, nd) = (poly_rate(u, z, zdot), poly_rate(p, z, zdot), poly_rate(n, z, zdot));
            let pu = cross(&pv, &uv);
            let s = dot(&nv, &pu);
            let c = dot(&pv, &uv);
            let sd = dot(&nd, &pu) + dot(&nv, &cross(&pd, &uv)) + dot(&nv, &cross(&pv, &ud));
            let cd = dot(&pd, &uv) + dot(&pv, &ud);
            let r2 = s * s + c * c;
            theta += weight * first.continued(s.atan2(c));
            theta_rate += weight * if r2 > 0.0 { (c * sd - s * cd) / r2 } else { 0.0 };
        }
        Some((theta, theta_rate))
    }

    /// `d theta / dz` at `z` (see [`Joint::angle`]), appended to `out` as
    /// `(i, value)` pairs (indices may repeat), with `theta`. `None` for
    /// joints without an angle.
    pub fn angle_gradient(&self, z: &[f64], out: &mut Vec<(usize, f64)>) -> Option<f64> {
        if self.angle_vectors.is_empty() {
            return None;
        }
        let mut theta = 0.0;
        let mut first = Branch::default();
        for AngleVectors { u, p, n, weight } in &self.angle_vectors {
            let (uv, pv, nv) = (poly_value(u, z), poly_value(p, z), poly_value(n, z));
            let s = dot(&nv, &cross(&pv, &uv));
            let c = dot(&pv, &uv);
            let r2 = s * s + c * c;
            if r2 <= 0.0 {
                continue;
            }
            theta += weight * first.continued(s.atan2(c));
            // s = n . (p x u): ds/du = n x p, ds/dp = u x n, ds/dn = p x u;
            // c = p . u: dc/du = p, dc/dp = u.
            let (su, sp, sn) = (cross(&nv, &pv), cross(&uv, &nv), cross(&pv, &uv));
            let mut grad = Vec::new();
            let mut push = |v: &PolyVec, dsv: &Vec3, dcv: &Vec3| {
                for k in 0..3 {
                    let d = weight * (c * dsv[k] - s * dcv[k]) / r2;
                    grad.clear();
                    v[k].gradient(z, &mut grad);
                    out.extend(grad.iter().map(|&(i, g)| (i, d * g)));
                }
            };
            push(u, &su, &pv);
            push(p, &sp, &uv);
            push(n, &sn, &[0.0; 3]);
        }
        Some(theta)
    }

    /// The spring and damper moment about the axis at `(z, z')` [N m]
    /// (0 without a spring).
    pub fn spring_moment(&self, z: &[f64], zdot: &[f64]) -> f64 {
        match (self.spec.spring, self.angle(z, zdot)) {
            (Some(sp), Some((theta, rate))) => -sp.stiffness * sp.deflection(theta) - sp.damping * rate,
            _ => 0.0,
        }
    }
}
