//! Linear spring-dampers between two points (MULTIBODY.md, `[[spring]]`).
//!
//! Each end is a point affine in the system's absolute coordinates `z`
//! ([`crate::model::joint`]): a body point `x + X_i e_i`, a plate material
//! point `sum_k N_k q_k`, or a ground point. With `d = p_a - p_b`, the
//! length `l = |d|`, the direction `e = d / l` and the rate
//! `l' = e . (p_a' - p_b')`, the tension is
//!
//! ```text
//! T = k (l - l0) + c l'          [N, positive when stretched]
//! Q = -T dl/dz,   dl/dz = e . (dp_a/dz - dp_b/dz)
//! ```
//!
//! with the potential `k (l - l0)^2 / 2` and the dissipated power `c l'^2`.
//! Where the ends meet (`l = 0`) the direction is undefined: the force is
//! zero there (the scenario refuses ends that meet at t = 0).

use super::joint::{rate, value, AffineVec, Layout};
use super::Anchor;
use crate::math::{dot, norm, sub, Vec3};

/// A spring as given in the scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct SpringSpec {
    /// Its name.
    pub name: String,
    /// End a.
    pub a: Anchor,
    /// End b.
    pub b: Anchor,
    /// `k` [N/m].
    pub stiffness: f64,
    /// `c` [N s/m].
    pub damping: f64,
    /// Unstressed length `l0` \[m\]; `None`: the distance at t = 0.
    pub length: Option<f64>,
}

/// Why a spring cannot be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SpringError {
    /// An end's plate point is outside its plate.
    #[error("end {end}: ({x}, {y}) is off the plate")]
    OffPlate {
        /// `"a"` or `"b"`.
        end: &'static str,
        /// `X` \[m\]
        x: f64,
        /// `Y` \[m\]
        y: f64,
    },
    /// The ends coincide at t = 0.
    #[error("its ends meet at t = 0: a spring needs two points apart (its direction is undefined)")]
    EndsMeet,
}

/// A spring-damper ready to be evaluated.
#[derive(Clone, Debug)]
pub struct LinearSpring {
    /// As given.
    pub spec: SpringSpec,
    /// The unstressed length `l0` \[m\].
    pub length: f64,
    a: AffineVec,
    b: AffineVec,
}

/// A spring's state at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpringState {
    /// Length `l` \[m\].
    pub length: f64,
    /// Rate `l'` [m/s].
    pub rate: f64,
    /// Tension `T` \[N\].
    pub tension: f64,
}

impl LinearSpring {
    /// The spring `spec` on the system `layout`, with the reference
    /// coordinates `z0`; an error if an end is off the plate or the ends
    /// meet at t = 0.
    pub fn new(spec: SpringSpec, layout: &Layout, z0: &[f64]) -> Result<Self, SpringError> {
        let end = |e: &Anchor, which: &'static str| -> Result<AffineVec, SpringError> {
            match e {
                Anchor::Body(b, x) => Ok(layout.body_point(*b, x)),
                Anchor::PlatePoint(p, x, y) => {
                    layout.plate_point(*p, *x, *y).ok_or(SpringError::OffPlate { end: which, x: *x, y: *y })
                }
                Anchor::Ground(p) => Ok(super::joint::fixed_vector(p)),
            }
        };
        let (a, b) = (end(&spec.a, "a")?, end(&spec.b, "b")?);
        let l = norm(&sub(&value(&a, z0), &value(&b, z0)));
        if l <= 1e-12 {
            return Err(SpringError::EndsMeet);
        }
        let length = spec.length.unwrap_or(l);
        Ok(Self { spec, length, a, b })
    }

    /// The vector `d = p_a - p_b`, its rate, and the direction `e` (zero
    /// where the ends meet).
    fn geometry(&self, z: &[f64], zdot: &[f64]) -> (f64, f64, Vec3) {
        let d = sub(&value(&self.a, z), &value(&self.b, z));
        let l = norm(&d);
        let e = if l > 0.0 { [d[0] / l, d[1] / l, d[2] / l] } else { [0.0; 3] };
        let ddot = sub(&rate(&self.a, zdot), &rate(&self.b, zdot));
        (l, dot(&e, &ddot), e)
    }

    /// Length, rate and tension from the geometry `(l, l', e)`.
    fn state_of(&self, (l, ldot, e): (f64, f64, Vec3)) -> SpringState {
        let active = if e == [0.0; 3] { 0.0 } else { 1.0 };
        let tension = active * (self.spec.stiffness * (l - self.length) + self.spec.damping * ldot);
        SpringState { length: l, rate: ldot, tension }
    }

    /// Length, rate and tension at `(z, zdot)`.
    pub fn state(&self, z: &[f64], zdot: &[f64]) -> SpringState {
        self.state_of(self.geometry(z, zdot))
    }

    /// Add the generalized force `-T dl/dz` at `(z, zdot)` to `out`;
    /// returns the power the damper dissipates, `c l'^2` \[W\].
    pub fn add_force(&self, z: &[f64], zdot: &[f64], out: &mut [f64]) -> f64 {
        let geometry = self.geometry(z, zdot);
        let (_, ldot, e) = geometry;
        let s = self.state_of(geometry);
        for (side, sign) in [(&self.a, -1.0), (&self.b, 1.0)] {
            for (c, form) in side.iter().enumerate() {
                for &(i, k) in &form.terms {
                    out[i] += sign * s.tension * e[c] * k;
                }
            }
        }
        if e == [0.0; 3] {
            0.0
        } else {
            self.spec.damping * ldot * ldot
        }
    }

    /// `dl/dz` at `z`, as `(i, value)` pairs (indices may repeat): the
    /// direction of the damper's force, `-c l' dl/dz`.
    pub fn length_gradient(&self, z: &[f64], out: &mut Vec<(usize, f64)>) {
        let (_, _, e) = self.geometry(z, &vec![0.0; z.len()]);
        for (side, sign) in [(&self.a, 1.0), (&self.b, -1.0)] {
            for (c, form) in side.iter().enumerate() {
                out.extend(form.terms.iter().map(|&(i, k)| (i, sign * e[c] * k)));
            }
        }
    }

    /// The system coordinates its ends depend on (indices may repeat).
    pub fn coordinates(&self) -> impl Iterator<Item = usize> + '_ {
        self.a.iter().chain(&self.b).flat_map(|c| c.terms.iter().map(|t| t.0))
    }

    /// The potential `k (l - l0)^2 / 2` at `z` \[J\].
    pub fn potential(&self, z: &[f64]) -> f64 {
        let l = norm(&sub(&value(&self.a, z), &value(&self.b, z)));
        0.5 * self.spec.stiffness * (l - self.length).powi(2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{Mesh, Placement};
    use crate::model::body::{inertia_tensor, RigidBody};
    use crate::model::joint::reference;

    #[test]
    fn the_force_is_minus_the_gradient_of_the_potential_and_damping_opposes_the_rate() {
        let model = crate::model::testing::steel_plate(Mesh::new(0.3, 0.2, 3, 2, Placement::identity()), vec![]);
        let layout = model.layout();
        let r = crate::math::rotation(&[0.0, 0.6, 0.8], 0.4);
        let body =
            RigidBody::new("tip", 1.5, inertia_tensor(&[0.1, 0.2, 0.25]).expect("three"), [0.5, 0.1, 0.3], &r, None)
                .expect("body");
        let z0 = reference(&layout, &[body]);
        let spec = SpringSpec {
            name: "s".into(),
            a: Anchor::Body(0, [0.05, -0.02, 0.01]),
            b: Anchor::PlatePoint(0, 0.17, 0.11),
            stiffness: 250.0,
            damping: 0.0,
            length: Some(0.2),
        };
        let s = LinearSpring::new(spec.clone(), &layout, &z0).expect("apart");
        let z: Vec<f64> = z0.iter().enumerate().map(|(i, v)| v + 0.01 * ((i as f64) * 0.7).sin()).collect();
        let still = vec![0.0; z.len()];
        let mut f = vec![0.0; z.len()];
        assert_eq!(s.add_force(&z, &still, &mut f), 0.0);
        for i in 0..z.len() {
            let h = 1e-6;
            let (mut zp, mut zm) = (z.clone(), z.clone());
            zp[i] += h;
            zm[i] -= h;
            let fd = -(s.potential(&zp) - s.potential(&zm)) / (2.0 * h);
            assert!((fd - f[i]).abs() < 1e-6 * (1.0 + f[i].abs()), "coordinate {i}: {fd} vs {}", f[i]);
        }
        let damped =
            LinearSpring::new(SpringSpec { stiffness: 0.0, damping: 3.0, ..spec }, &layout, &z0).expect("apart");
        let v: Vec<f64> = (0..z.len()).map(|i| ((i as f64) * 1.3).cos()).collect();
        let mut f = vec![0.0; z.len()];
        let power = damped.add_force(&z, &v, &mut f);
        let st = damped.state(&z, &v);
        assert!(st.rate.abs() > 1e-3);
        assert!((power - 3.0 * st.rate * st.rate).abs() < 1e-12 * power.max(1.0));
        let work: f64 = f.iter().zip(&v).map(|(a, b)| a * b).sum();
        assert!(
            (work + power).abs() < 1e-12 * power.max(1.0),
            "the damper's force does -c l'^2 of work: {work} vs {power}"
        );
    }

    #[test]
    fn ends_that_meet_at_the_start_are_refused() {
        let model = crate::model::testing::steel_plate(Mesh::new(0.3, 0.2, 3, 2, Placement::identity()), vec![]);
        let layout = model.layout();
        let z0 = reference(&layout, &[]);
        let spec = SpringSpec {
            name: "s".into(),
            a: Anchor::PlatePoint(0, 0.1, 0.1),
            b: Anchor::Ground([0.1, 0.1, 0.0]),
            stiffness: 1.0,
            damping: 0.0,
            length: None,
        };
        assert_eq!(LinearSpring::new(spec, &layout, &z0).unwrap_err(), SpringError::EndsMeet);
        assert_eq!(
            SpringError::EndsMeet.to_string(),
            "its ends meet at t = 0: a spring needs two points apart (its direction is undefined)"
        );
        assert_eq!(
            SpringError::OffPlate { end: "b", x: 0.5, y: -1.0 }.to_string(),
            "end b: (0.5, -1) is off the plate"
        );
    }
}
