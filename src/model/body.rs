//! Rigid bodies in natural (fully Cartesian) coordinates.
//!
//! A body's configuration is its centre of mass `x` and its three body
//! axes `e1, e2, e3` as global vectors: 12 coordinates, stored
//! `[x, e1, e2, e3]` like the 12 of an ANCF node (`R, R_X, R_Y, R_XY`). A
//! material point with body coordinates `X` (about the centre of mass) is at
//!
//! ```text
//! r(X) = x + X_1 e1 + X_2 e2 + X_3 e3        (linear in the coordinates)
//! ```
//!
//! so the kinetic energy is `T = 1/2 m |x'|^2 + 1/2 sum_ij J_ij e_i' . e_j'`
//! with the second moments `J = integral X X^T dm = tr(I)/2 1 - I` (`I` the
//! inertia tensor about the centre of mass, in body axes). The mass matrix
//! `diag(m I_3, J (x) I_3)` is **constant**, as the ANCF plate's is, and gravity
//! is a constant force on `x`; the price is six quadratic constraints that
//! keep the axes orthonormal, `(e_i . e_i - 1)/2 = 0` and `e_i . e_j = 0`,
//! enforced with Lagrange multipliers like the joints (García de Jalón &
//! Bayo 1994, "Kinematic and Dynamic Simulation of Multibody Systems",
//! ch. 3; the choice keeps both integrators' structure: a constant mass
//! solve, and constraints at most quadratic, whose Jacobians are exact and
//! cheap). Rotation vectors on a Lie group would need a configuration-
//! dependent mass matrix and a non-additive update of the coordinates.
//!
//! `J` must be positive semi-definite: every principal moment at most the
//! sum of the other two. A flat body (equality) has no second moment along
//! its normal `n` (`J n = 0`) and so a singular mass matrix in these
//! coordinates: it is given the second moment [`FLAT_MOMENT`] `tr(J)` along
//! `n`, the inertia of a layer about a millionth as thick as the body is
//! wide. That adds `FLAT_MOMENT tr(J)` to its moments about the two axes in
//! its plane (relative changes of 2e-6 for a square) and leaves the moment
//! about the normal as given.

use crate::math::{cross, Vec3};

/// The second moment given to a flat body along its normal, relative to
/// `tr(J)` (see the module docs).
pub const FLAT_MOMENT: f64 = 1e-6;

/// Coordinates of one rigid body.
pub const BODY_COORDS: usize = 12;

/// Orthonormality constraints of one body.
pub const BODY_CONSTRAINTS: usize = 6;

/// A 3 x 3 matrix, row-major.
pub type Mat3 = [[f64; 3]; 3];

/// A rigid body: its inertia and its configuration at `t = 0`.
#[derive(Clone, Debug, PartialEq)]
pub struct RigidBody {
    /// Its name in the scenario.
    pub name: String,
    /// Mass \[kg\].
    pub mass: f64,
    /// Inertia tensor about the centre of mass, body axes [kg m^2].
    pub inertia: Mat3,
    /// Second moments `J = tr(I)/2 1 - I` [kg m^2].
    pub second_moments: Mat3,
    /// `J^-1`.
    j_inv: Mat3,
    /// Coordinates at `t = 0`: centre of mass, then the body axes.
    pub q0: [f64; BODY_COORDS],
    /// Box drawn in VTK \[m\] (body axes), if given.
    pub box_size: Option<Vec3>,
}

/// A force and a torque on a body (MULTIBODY.md, `kind = "body-force"`):
/// global components, the force at the centre of mass; with a table, each
/// of the six components is multiplied by its column at time `t`.
///
/// In natural coordinates a torque `tau` is the generalized force
/// `Q_i = tau x e_i / 2` on each axis `e_i`: with `de_i = dtheta x e_i` its
/// virtual work is `sum Q_i . de_i = dtheta . sum e_i x (tau x e_i) / 2
/// = dtheta . (3 tau - tau) / 2 = tau . dtheta`. Its power counts as
/// external work in the energy balance.
#[derive(Clone, Debug, PartialEq)]
pub struct BodyLoad {
    /// The body's index.
    pub body: usize,
    /// Force \[N\].
    pub force: Vec3,
    /// Torque [N m].
    pub torque: Vec3,
    /// Factors on `fx, fy, fz, mx, my, mz` in time.
    pub table: Option<super::table::TimeTable>,
}

impl BodyLoad {
    /// Force and torque at time `t` \[s\].
    pub fn at(&self, t: f64) -> (Vec3, Vec3) {
        let factor = |c: usize| self.table.as_ref().map_or(1.0, |tab| tab.at(t, c).0);
        (std::array::from_fn(|c| self.force[c] * factor(c)), std::array::from_fn(|c| self.torque[c] * factor(3 + c)))
    }

    /// Add the generalized force at time `t` to the body's 12 entries of
    /// `out`, its coordinates `q` (absolute).
    pub fn add_force(&self, t: f64, q: &[f64], out: &mut [f64]) {
        let (f, tau) = self.at(t);
        for c in 0..3 {
            out[c] += f[c];
        }
        for i in 0..3 {
            let q_i = cross(&tau, &RigidBody::axis(q, i));
            for c in 0..3 {
                out[3 + 3 * i + c] += 0.5 * q_i[c];
            }
        }
    }
}

/// Why a body cannot be built.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum BodyError {
    /// The mass is not a positive number.
    #[error("the mass must be a positive number [kg]")]
    Mass,
    /// The inertia is not a physical one.
    #[error("{0}")]
    Inertia(String),
}

impl RigidBody {
    /// A body of `mass` and `inertia` (about its centre of mass, body axes),
    /// its centre of mass at `position` and its axes the columns of
    /// `rotation` at `t = 0`.
    pub fn new(
        name: &str,
        mass: f64,
        inertia: Mat3,
        position: Vec3,
        rotation: &Mat3,
        box_size: Option<Vec3>,
    ) -> Result<Self, BodyError> {
        if !(mass > 0.0 && mass.is_finite()) {
            return Err(BodyError::Mass);
        }
        if inertia.iter().flatten().any(|v| !v.is_finite()) {
            return Err(BodyError::Inertia("the inertia must be finite".into()));
        }
        let trace = inertia[0][0] + inertia[1][1] + inertia[2][2];
        let mut j = [[0.0; 3]; 3];
        for a in 0..3 {
            for b in 0..3 {
                j[a][b] = if a == b { 0.5 * trace } else { 0.0 } - inertia[a][b];
            }
        }
        // J positive definite <=> every principal moment below the sum of
        // the other two (Sylvester: leading minors).
        let m1 = j[0][0];
        let m2 = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        let m3 = det3(&j);
        let scale = trace.abs().max(f64::MIN_POSITIVE);
        let tol = 1e-12;
        if m1 < -tol * scale || m2 < -tol * scale * scale || m3 < -tol * scale.powi(3) || trace <= 0.0 {
            return Err(BodyError::Inertia(
                "not a physical inertia: every principal moment must be at most the sum of the other two".into(),
            ));
        }
        if m1 <= tol * scale || m2 <= tol * scale * scale || m3 <= tol * scale.powi(3) {
            // A flat body: J has a null direction n (the body's normal),
            // the cross product of two of its rows. Give it the second
            // moment FLAT_MOMENT tr(J) (see the module docs).
            let rows = [j[0], j[1], j[2]];
            let n = [(0, 1), (1, 2), (2, 0)]
                .iter()
                .map(|&(a, b)| cross(&rows[a], &rows[b]))
                .max_by(|u, v| crate::math::norm(u).total_cmp(&crate::math::norm(v)))
                .and_then(|u| crate::math::normalized(&u))
                .ok_or_else(|| {
                    BodyError::Inertia(
                        "a body with two principal moments zero (a rod or a point) is not supported".into(),
                    )
                })?;
            let eps = FLAT_MOMENT * (j[0][0] + j[1][1] + j[2][2]);
            for a in 0..3 {
                for b in 0..3 {
                    j[a][b] += eps * n[a] * n[b];
                }
            }
        }
        let m3 = det3(&j);
        let j_inv = inverse3(&j, m3);
        let mut q0 = [0.0; BODY_COORDS];
        q0[..3].copy_from_slice(&position);
        for i in 0..3 {
            for c in 0..3 {
                q0[3 + 3 * i + c] = rotation[c][i];
            }
        }
        Ok(Self { name: name.to_string(), mass, inertia, second_moments: j, j_inv, q0, box_size })
    }

    /// `y = M v` for the body's 12 coordinates.
    pub fn mul_mass(&self, v: &[f64], y: &mut [f64]) {
        for c in 0..3 {
            y[c] = self.mass * v[c];
        }
        for i in 0..3 {
            for c in 0..3 {
                y[3 + 3 * i + c] = (0..3).map(|k| self.second_moments[i][k] * v[3 + 3 * k + c]).sum();
            }
        }
    }

    /// `b <- M^-1 b` for the body's 12 coordinates.
    pub fn solve_mass(&self, b: &mut [f64]) {
        for v in &mut b[..3] {
            *v /= self.mass;
        }
        for c in 0..3 {
            let r: Vec3 = std::array::from_fn(|k| b[3 + 3 * k + c]);
            for i in 0..3 {
                b[3 + 3 * i + c] = (0..3).map(|k| self.j_inv[i][k] * r[k]).sum();
            }
        }
    }

    /// Kinetic energy `1/2 v^T M v` \[J\].
    pub fn kinetic(&self, v: &[f64]) -> f64 {
        let mut mv = [0.0; BODY_COORDS];
        self.mul_mass(v, &mut mv);
        0.5 * v.iter().zip(&mv).map(|(a, b)| a * b).sum::<f64>()
    }

    /// The centre of mass.
    pub fn center(q: &[f64]) -> Vec3 {
        [q[0], q[1], q[2]]
    }

    /// Body axis `i` (0, 1, 2) as a global vector.
    pub fn axis(q: &[f64], i: usize) -> Vec3 {
        [q[3 + 3 * i], q[4 + 3 * i], q[5 + 3 * i]]
    }

    /// The rotation matrix whose columns are the body axes.
    pub fn rotation(q: &[f64]) -> Mat3 {
        std::array::from_fn(|r| std::array::from_fn(|c| q[3 + 3 * c + r]))
    }

    /// Angular velocity `w = 1/2 sum_i e_i x e_i'` (global), exact for
    /// orthonormal axes moving rigidly (`e_i' = w x e_i`).
    pub fn angular_velocity(q: &[f64], v: &[f64]) -> Vec3 {
        let mut w = [0.0; 3];
        for i in 0..3 {
            let c = cross(&Self::axis(q, i), &Self::axis(v, i));
            for k in 0..3 {
                w[k] += 0.5 * c[k];
            }
        }
        w
    }

    /// The coordinate velocities of a body at `q` moving with centre
    /// velocity `vc` and angular velocity `w`: `e_i' = w x e_i`.
    pub fn velocities(q: &[f64], vc: &Vec3, w: &Vec3) -> [f64; BODY_COORDS] {
        let mut v = [0.0; BODY_COORDS];
        v[..3].copy_from_slice(vc);
        for i in 0..3 {
            v[3 + 3 * i..6 + 3 * i].copy_from_slice(&cross(w, &Self::axis(q, i)));
        }
        v
    }

    /// Linear momentum `m x'` and angular momentum about the global origin,
    /// `x x m x' + sum_ij J_ij e_i x e_j'`.
    pub fn momentum(&self, q: &[f64], v: &[f64]) -> (Vec3, Vec3) {
        let p: Vec3 = std::array::from_fn(|c| self.mass * v[c]);
        let mut l = cross(&Self::center(q), &p);
        for i in 0..3 {
            for j in 0..3 {
                let c = cross(&Self::axis(q, i), &Self::axis(v, j));
                for k in 0..3 {
                    l[k] += self.second_moments[i][j] * c[k];
                }
            }
        }
        (p, l)
    }

    /// The unit quaternion `(w, x, y, z)` of the body axes (Shepperd's
    /// method on the rotation matrix; `w >= 0`).
    pub fn quaternion(q: &[f64]) -> [f64; 4] {
        let r = Self::rotation(q);
        let t = r[0][0] + r[1][1] + r[2][2];
        let cands = [t, r[0][0], r[1][1], r[2][2]];
        let k = (0..4).max_by(|&a, &b| cands[a].total_cmp(&cands[b])).unwrap_or(0);
        let mut out = match k {
            0 => {
                let s = 2.0 * (1.0 + t).sqrt();
                [0.25 * s, (r[2][1] - r[1][2]) / s, (r[0][2] - r[2][0]) / s, (r[1][0] - r[0][1]) / s]
            }
            1 => {
                let s = 2.0 * (1.0 + r[0][0] - r[1][1] - r[2][2]).sqrt();
                [(r[2][1] - r[1][2]) / s, 0.25 * s, (r[0][1] + r[1][0]) / s, (r[0][2] + r[2][0]) / s]
            }
            2 => {
                let s = 2.0 * (1.0 - r[0][0] + r[1][1] - r[2][2]).sqrt();
                [(r[0][2] - r[2][0]) / s, (r[0][1] + r[1][0]) / s, 0.25 * s, (r[1][2] + r[2][1]) / s]
            }
            _ => {
                let s = 2.0 * (1.0 - r[0][0] - r[1][1] + r[2][2]).sqrt();
                [(r[1][0] - r[0][1]) / s, (r[0][2] + r[2][0]) / s, (r[1][2] + r[2][1]) / s, 0.25 * s]
            }
        };
        let n = out.iter().map(|v| v * v).sum::<f64>().sqrt();
        let sign = if out[0] < 0.0 { -1.0 } else { 1.0 };
        for v in &mut out {
            *v *= sign / n;
        }
        out
    }

    /// The pairs of axes of the six orthonormality equations
    /// (`crate::model::joint::orthonormality`): `(e_i . e_i - 1)/2` for
    /// i = 1..3, then `e1 . e2`, `e2 . e3`, `e1 . e3`.
    pub const ORTHONORMAL_PAIRS: [(usize, usize); BODY_CONSTRAINTS] = [(0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2)];
}

fn det3(a: &Mat3) -> f64 {
    a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
}

fn inverse3(a: &Mat3, det: f64) -> Mat3 {
    let c = |r0: usize, c0: usize, r1: usize, c1: usize| a[r0][c0] * a[r1][c1] - a[r0][c1] * a[r1][c0];
    [
        [c(1, 1, 2, 2) / det, -c(0, 1, 2, 2) / det, c(0, 1, 1, 2) / det],
        [-c(1, 0, 2, 2) / det, c(0, 0, 2, 2) / det, -c(0, 0, 1, 2) / det],
        [c(1, 0, 2, 1) / det, -c(0, 0, 2, 1) / det, c(0, 0, 1, 1) / det],
    ]
}

/// The inertia tensor of a scenario's `inertia`: three principal values,
/// or `[Ixx, Iyy, Izz, Ixy, Iyz, Ixz]` (tensor entries).
pub fn inertia_tensor(values: &[f64]) -> Option<Mat3> {
    match *values {
        [a, b, c] => Some([[a, 0.0, 0.0], [0.0, b, 0.0], [0.0, 0.0, c]]),
        [xx, yy, zz, xy, yz, xz] => Some([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{dot, normalized, rotation};

    fn body() -> RigidBody {
        let r = rotation(&normalized(&[0.2, -0.4, 0.9]).expect("axis"), 0.8);
        let inertia = inertia_tensor(&[0.3, 0.5, 0.6, 0.02, -0.01, 0.03]).expect("six values");
        RigidBody::new("b", 2.0, inertia, [0.1, 0.2, -0.3], &r, None).expect("a physical body")
    }

    #[test]
    fn kinetic_energy_is_that_of_the_rigid_motion() {
        // T = m |v|^2 / 2 + w . I_global w / 2 with I_global = R I R^T.
        let b = body();
        let (vc, w) = ([0.3, -0.2, 0.5], [1.5, -0.7, 2.0]);
        let v = RigidBody::velocities(&b.q0, &vc, &w);
        let r = RigidBody::rotation(&b.q0);
        let wb: Vec3 = std::array::from_fn(|i| (0..3).map(|k| r[k][i] * w[k]).sum());
        let iw: Vec3 = std::array::from_fn(|i| (0..3).map(|k| b.inertia[i][k] * wb[k]).sum());
        let expect = 0.5 * b.mass * dot(&vc, &vc) + 0.5 * dot(&wb, &iw);
        assert!((b.kinetic(&v) - expect).abs() < 1e-13 * expect, "{} vs {expect}", b.kinetic(&v));
        // The angular velocity is read back.
        let back = RigidBody::angular_velocity(&b.q0, &v);
        assert!((0..3).all(|k| (back[k] - w[k]).abs() < 1e-14), "{back:?}");
        // Angular momentum about the centre: R I R^T w.
        let (p, l) = b.momentum(&b.q0, &v);
        let c = RigidBody::center(&b.q0);
        let spin: Vec3 = std::array::from_fn(|i| (0..3).map(|k| r[i][k] * iw[k]).sum());
        let orbit = cross(&c, &p);
        assert!((0..3).all(|k| (l[k] - orbit[k] - spin[k]).abs() < 1e-13), "{l:?}");
    }

    #[test]
    fn the_mass_solve_inverts_the_mass_product() {
        let b = body();
        let v: Vec<f64> = (0..12).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut y = [0.0; 12];
        b.mul_mass(&v, &mut y);
        b.solve_mass(&mut y);
        assert!(y.iter().zip(&v).all(|(a, b)| (a - b).abs() < 1e-12), "{y:?}");
    }

    #[test]
    fn the_quaternion_of_a_known_rotation() {
        // 120 degrees about (1, 1, 1)/sqrt(3): q = (1/2, 1/2, 1/2, 1/2).
        let r = rotation(&normalized(&[1.0, 1.0, 1.0]).expect("axis"), 2.0 * std::f64::consts::PI / 3.0);
        let b = RigidBody::new("b", 1.0, inertia_tensor(&[1.0, 1.0, 1.0]).expect("three"), [0.0; 3], &r, None)
            .expect("body");
        let q = RigidBody::quaternion(&b.q0);
        assert!(q.iter().all(|v| (v - 0.5).abs() < 1e-14), "{q:?}");
        // The axes stored are those of the rotation: orthonormal.
        let r = RigidBody::rotation(&b.q0);
        for i in 0..3 {
            for j in 0..3 {
                let rr: f64 = (0..3).map(|k| r[k][i] * r[k][j]).sum();
                assert!((rr - if i == j { 1.0 } else { 0.0 }).abs() < 1e-15, "{r:?}");
            }
        }
    }

    #[test]
    fn unphysical_inertias_are_refused_and_flat_ones_get_a_thin_layer() {
        let id = rotation(&[0.0, 0.0, 1.0], 0.0);
        let new = |i: &[f64]| RigidBody::new("b", 1.0, inertia_tensor(i).expect("values"), [0.0; 3], &id, None);
        assert!(matches!(new(&[1.0, 1.0, 3.0]), Err(BodyError::Inertia(m)) if m.contains("not a physical")));
        assert!(matches!(new(&[0.0, 1.0, 1.0]), Err(BodyError::Inertia(m)) if m.contains("rod")));
        assert!(new(&[1.0, 1.0, 1.9]).is_ok());
        // Flat in its own xy plane, and flat about a tilted normal (a full
        // tensor): J n = FLAT_MOMENT tr(J) n along the normal, unchanged
        // across it.
        let flat = new(&[1.0, 1.5, 2.5]).expect("flat");
        let tr = 1.5 + 1.0;
        assert!((flat.second_moments[2][2] - FLAT_MOMENT * tr).abs() < 1e-15);
        assert_eq!((flat.second_moments[0][0], flat.second_moments[1][1]), (1.5, 1.0));
        let r = rotation(&[0.6, 0.0, 0.8], 0.7);
        let d = [1.0, 1.5, 2.5];
        let tilted: Mat3 =
            std::array::from_fn(|a| std::array::from_fn(|b| (0..3).map(|k| r[a][k] * d[k] * r[b][k]).sum()));
        let body = RigidBody::new("b", 1.0, tilted, [0.0; 3], &id, None).expect("flat, tilted");
        let n = [r[0][2], r[1][2], r[2][2]];
        let jn: Vec<f64> = (0..3).map(|a| (0..3).map(|b| body.second_moments[a][b] * n[b]).sum()).collect();
        for a in 0..3 {
            assert!((jn[a] - FLAT_MOMENT * tr * n[a]).abs() < 1e-12, "{jn:?}");
        }
        assert_eq!(RigidBody::new("b", 0.0, [[1.0, 0.0, 0.0]; 3], [0.0; 3], &id, None), Err(BodyError::Mass));
    }
}
