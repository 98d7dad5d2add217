//! Rigid bodies, joints, springs and body loads (the scenario's `[[body]]`,
//! `[[joint]]`, `[[spring]]` and body loads): the
//! multibody part of a model, and its springs', dampers' and body loads'
//! force as a [`ForceProducer`].

use super::forces::{At, Entry, ForceProducer, Power};
use super::{body, joint, spring};

/// Rigid bodies and the joints between them, the plate and the ground. Their coordinates follow the plate's free ones in the
/// solvers' vectors, 12 per body ([`body`]).
#[derive(Clone, Debug, Default)]
pub struct Multibody {
    /// The bodies.
    pub bodies: Vec<body::RigidBody>,
    /// The joints.
    pub joints: Vec<joint::Joint>,
    /// The linear spring-dampers.
    pub springs: Vec<spring::LinearSpring>,
    /// Forces and torques on bodies.
    pub body_loads: Vec<body::BodyLoad>,
    /// Gravity acting on the bodies [m/s^2].
    pub gravity: crate::math::Vec3,
}

impl Multibody {
    /// `true` if there is nothing but the plate.
    pub fn is_empty(&self) -> bool {
        self.bodies.is_empty() && self.joints.is_empty() && self.springs.is_empty()
    }

    /// Set the bodies' centre-of-mass entries of `out` to `factor` times
    /// their weights (the bodies' from index `nf`; their axes' entries are
    /// cleared).
    pub fn set_weights(&self, nf: usize, factor: f64, out: &mut [f64]) {
        for (b, body) in self.bodies.iter().enumerate() {
            let o = &mut out[nf + body::BODY_COORDS * b..nf + body::BODY_COORDS * (b + 1)];
            o.fill(0.0);
            for c in 0..3 {
                o[c] = factor * body.mass * self.gravity[c];
            }
        }
    }

    /// The bodies' constant mass matrices ([`body::RigidBody::mul_mass`]) as
    /// `(row, column, value)` entries of the system's matrix, whose first
    /// `nf` coordinates are the plates'; zeros left out.
    pub fn mass_entries(&self, nf: usize) -> Vec<(usize, usize, f64)> {
        let mut out = Vec::new();
        for (k, b) in self.bodies.iter().enumerate() {
            let base = nf + body::BODY_COORDS * k;
            let (mut e, mut col) = ([0.0; body::BODY_COORDS], [0.0; body::BODY_COORDS]);
            for j in 0..body::BODY_COORDS {
                e.fill(0.0);
                e[j] = 1.0;
                b.mul_mass(&e, &mut col);
                out.extend(col.iter().enumerate().filter(|(_, v)| **v != 0.0).map(|(i, v)| (base + i, base + j, *v)));
            }
        }
        out
    }

    /// `true` if [`Multibody`]'s force ([`ForceProducer::add_force`]) adds anything.
    pub fn has_forces(&self) -> bool {
        !self.springs.is_empty() || !self.body_loads.is_empty() || self.joints.iter().any(|j| j.spec.spring.is_some())
    }
}

/// The torsion springs and dampers of revolutes and hinges
/// ([`joint::TorsionSpring`]), the linear spring-dampers ([`spring`]) and
/// the body loads ([`body::BodyLoad`], times the load factor), at the
/// absolute coordinates `z` and their rates. Their stiffness is the
/// default forward differences, their damping `c g g^T` for each damper,
/// with `g` the gradient of its angle or length.
impl ForceProducer for Multibody {
    fn add_force(&self, at: &At, out: &mut [f64], work: &mut Vec<(usize, f64)>) -> Power {
        let mut dissipated = 0.0;
        for j in self.joints.iter().filter(|j| j.spec.spring.is_some()) {
            let tau = j.spring_moment(at.z, at.zdot);
            work.clear();
            if j.angle_gradient(at.z, work).is_some() {
                for &(i, g) in work.iter() {
                    out[i] += tau * g;
                }
                let sp = j.spec.spring.expect("filtered");
                let rate = j.angle(at.z, at.zdot).map_or(0.0, |a| a.1);
                dissipated += sp.damping * rate * rate;
            }
        }
        for s in &self.springs {
            dissipated += s.add_force(at.z, at.zdot, out);
        }
        let mut load_power = 0.0;
        for l in &self.body_loads {
            let r = at.nf + body::BODY_COORDS * l.body..at.nf + body::BODY_COORDS * (l.body + 1);
            let mut f = [0.0; body::BODY_COORDS];
            l.add_force(at.t, &at.z[r.clone()], &mut f);
            for ((o, fi), vi) in out[r.clone()].iter_mut().zip(&f).zip(&at.zdot[r.clone()]) {
                *o += at.factor * fi;
                load_power += at.factor * fi * vi;
            }
        }
        Power { dissipated, applied: load_power }
    }

    fn coordinates(&self, nf: usize) -> Vec<usize> {
        let mut out: Vec<usize> = Vec::new();
        for j in self.joints.iter().filter(|j| j.spec.spring.is_some()) {
            for a in &j.angle_vectors {
                for v in [&a.u, &a.p, &a.n] {
                    out.extend(v.iter().flat_map(|c| c.coordinates()));
                }
            }
        }
        for s in &self.springs {
            out.extend(s.coordinates());
        }
        for l in &self.body_loads {
            out.extend(nf + body::BODY_COORDS * l.body..nf + body::BODY_COORDS * (l.body + 1));
        }
        out.sort_unstable();
        out.dedup();
        out
    }

    fn damping_entries(&self, z: &[f64]) -> Vec<Entry> {
        let mut out = Vec::new();
        let mut grad = Vec::new();
        let mut add = |c: f64, grad: &mut Vec<(usize, f64)>| {
            grad.sort_unstable_by_key(|g| g.0);
            let mut merged: Vec<(usize, f64)> = Vec::with_capacity(grad.len());
            for &(i, v) in grad.iter() {
                match merged.last_mut() {
                    Some(last) if last.0 == i => last.1 += v,
                    _ => merged.push((i, v)),
                }
            }
            for &(i, gi) in &merged {
                out.extend(merged.iter().map(|&(j, gj)| (i, j, c * gi * gj)));
            }
        };
        for j in &self.joints {
            let Some(sp) = j.spec.spring.filter(|sp| sp.damping > 0.0) else { continue };
            grad.clear();
            if j.angle_gradient(z, &mut grad).is_some() {
                add(sp.damping, &mut grad);
            }
        }
        for s in self.springs.iter().filter(|s| s.spec.damping > 0.0) {
            grad.clear();
            s.length_gradient(z, &mut grad);
            add(s.spec.damping, &mut grad);
        }
        out
    }

    fn potential(&self, z: &[f64]) -> f64 {
        let zero = vec![0.0; z.len()];
        let torsion: f64 = self
            .joints
            .iter()
            .filter_map(|j| {
                let sp = j.spec.spring?;
                let (theta, _) = j.angle(z, &zero)?;
                Some(0.5 * sp.stiffness * sp.deflection(theta).powi(2))
            })
            .sum();
        torsion + self.springs.iter().map(|s| s.potential(z)).sum::<f64>()
    }
}
