//! What a run with bodies and joints writes besides the plate's outputs
//! (MULTIBODY.md, "What a run writes"): the rows of `bodies.csv` and
//! `joints.csv`, and the summary's `bodies`, `joints` and `momentum`.
//!
//! Reactions come from the multipliers (`M z'' = f - G^T lambda`): the force
//! and moment that side b exerts on side a ([`crate::model::joint::Joint::reaction`]).
//! Momentum of the whole system about the global origin: a body's from
//! [`RigidBody::momentum`]; the plate's `phi^T M q'` with `phi` the rigid
//! translation and rotation fields at the current configuration, exact for
//! ANCF (a rigid motion moves every nodal vector rigidly; `M` is constant).
//! With supports the free coordinates' part is reported (a supported plate
//! exchanges momentum with the ground anyway).

use crate::model::body::RigidBody;
use crate::model::joint::Reference;
use crate::model::{Model, SparseTangent};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::ops::Range;

/// A body at an output step (`summary.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BodySummary {
    /// Centre of mass \[m\].
    pub position: [f64; 3],
    /// Orientation quaternion `(w, x, y, z)`.
    pub rotation: [f64; 4],
    /// Velocity of the centre of mass [m/s].
    pub velocity: [f64; 3],
    /// Angular velocity, global [rad/s].
    pub angular_velocity: [f64; 3],
}

/// A joint's reaction at an output step (`summary.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointSummary {
    /// Force of side b on side a \[N\].
    pub force: [f64; 3],
    /// Its moment about the joint point [N m].
    pub moment: [f64; 3],
}

/// The whole system's momentum.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Momentum {
    /// Linear [kg m/s].
    pub linear: [f64; 3],
    /// Angular, about the global origin [kg m^2/s].
    pub angular: [f64; 3],
}

/// The multibody part of one output step.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    /// Bodies by name.
    pub bodies: BTreeMap<String, BodySummary>,
    /// Joints by name.
    pub joints: BTreeMap<String, JointSummary>,
    /// Momentum.
    pub momentum: Momentum,
}

/// Evaluates the multibody outputs of a model.
pub struct MultibodyProbe {
    mass: SparseTangent,
    reference: Reference,
    /// Each joint's equations in the multiplier vector.
    ranges: Vec<Range<usize>>,
}

impl MultibodyProbe {
    /// The probe of `model`, or `None` without bodies and joints.
    pub fn new(model: &Model) -> Option<Self> {
        if model.multibody.is_empty() {
            return None;
        }
        let ranges = model.joint_ranges();
        Some(Self { mass: model.mass_matrix(), reference: model.reference(), ranges })
    }

    /// Columns of `bodies.csv`.
    pub fn body_columns(model: &Model) -> Vec<String> {
        let mut c = vec!["t".to_string()];
        for b in &model.multibody.bodies {
            for k in ["x", "y", "z", "qw", "qx", "qy", "qz", "wx", "wy", "wz"] {
                c.push(format!("{}.{k}", b.name));
            }
        }
        c
    }

    /// Columns of `joints.csv`.
    pub fn joint_columns(model: &Model) -> Vec<String> {
        let mut c = vec!["t".to_string()];
        for j in &model.multibody.joints {
            for k in ["fx", "fy", "fz", "mx", "my", "mz"] {
                c.push(format!("{}.{k}", j.spec.name));
            }
            if j.spec.kind.has_angle() {
                c.push(format!("{}.angle", j.spec.name));
                c.push(format!("{}.rate", j.spec.name));
                c.push(format!("{}.spring", j.spec.name));
            }
            if j.drive.is_some() {
                c.push(format!("{}.drive_torque", j.spec.name));
            }
        }
        for sp in &model.multibody.springs {
            c.push(format!("{}.length", sp.spec.name));
            c.push(format!("{}.force", sp.spec.name));
        }
        c
    }

    /// The rows of `bodies.csv` and `joints.csv` at `t` for the system state
    /// `(x, v)` and multipliers `lambda`, and the snapshot for the summary.
    /// `angles` holds each joint's last angle and receives the new one,
    /// continued across +-pi (`None`: start from the principal value).
    pub fn rows(
        &self,
        model: &Model,
        t: f64,
        x: &[f64],
        v: &[f64],
        lambda: &[f64],
        angles: &mut Vec<Option<f64>>,
    ) -> (Vec<f64>, Vec<f64>, Snapshot) {
        let z = self.reference.absolute(x);
        let nf = model.n_free();
        let mut snap = Snapshot::default();
        let mut brow = vec![t];
        let mut momentum = self.plate_momentum(model, &z[..nf], &v[..nf]);
        for (k, b) in model.multibody.bodies.iter().enumerate() {
            let r = nf + 12 * k..nf + 12 * (k + 1);
            let (q, qd) = (&z[r.clone()], &v[r]);
            let s = BodySummary {
                position: RigidBody::center(q),
                rotation: RigidBody::quaternion(q),
                velocity: [qd[0], qd[1], qd[2]],
                angular_velocity: RigidBody::angular_velocity(q, qd),
            };
            brow.extend(s.position.iter().chain(&s.rotation).chain(&s.angular_velocity));
            let (p, l) = b.momentum(q, qd);
            for c in 0..3 {
                momentum.linear[c] += p[c];
                momentum.angular[c] += l[c];
            }
            snap.bodies.insert(b.name.clone(), s);
        }
        let mut jrow = vec![t];
        angles.resize(model.multibody.joints.len(), None);
        for (k, (j, range)) in model.multibody.joints.iter().zip(&self.ranges).enumerate() {
            let (force, moment) = j.reaction(&z, &lambda[range.clone()]);
            jrow.extend(force.iter().chain(&moment));
            if let Some((angle, rate)) = j.angle(&z, v) {
                let turns = angles[k].map_or(0.0, |last| ((last - angle) / std::f64::consts::TAU).round());
                let continued = angle + turns * std::f64::consts::TAU;
                angles[k] = Some(continued);
                jrow.push(continued);
                jrow.push(rate);
                jrow.push(j.spring_moment(&z, v));
            }
            if let Some(torque) = j.drive.as_ref().and_then(|_| j.drive_torque(&z, lambda[range.end - 1], t)) {
                jrow.push(torque);
            }
            snap.joints.insert(j.spec.name.clone(), JointSummary { force, moment });
        }
        for sp in &model.multibody.springs {
            let st = sp.state(&z, v);
            jrow.push(st.length);
            jrow.push(st.tension);
        }
        snap.momentum = momentum;
        (brow, jrow, snap)
    }

    /// The largest constraint residuals at the system displacements `x`
    /// (a static solution: no velocity, so no velocity violation).
    pub fn violations(&self, model: &Model, x: &[f64]) -> super::ConstraintSummary {
        let z = self.reference.absolute(x);
        let (mut length, mut direction) = (0.0f64, 0.0f64);
        for e in model.constraint_equations().0 {
            let slot = if e.length { &mut length } else { &mut direction };
            *slot = slot.max(e.value(&z).abs());
        }
        super::ConstraintSummary {
            max_position_violation: length,
            max_orientation_violation: direction,
            max_velocity_violation: 0.0,
        }
    }

    /// `phi^T M q'` for the rigid fields `phi` of the plate at `zp` (its
    /// free coordinates).
    fn plate_momentum(&self, model: &Model, zp: &[f64], vp: &[f64]) -> Momentum {
        let mut mv = vec![0.0; vp.len()];
        self.mass.mul_vec(vp, &mut mv);
        let mut m = Momentum::default();
        for (i, &d) in model.dofs.free.iter().enumerate() {
            let (node_slot, c) = (d / 3, d % 3);
            let slot = node_slot % 4;
            if slot == 0 {
                m.linear[c] += mv[i];
            }
            // Angular: L_a = sum (M q')_c (e_a x q)_c over the nodal vectors q.
            let vecs = |k: usize| {
                // The three components of this nodal vector, where free.
                let d = 3 * node_slot + k;
                model.dofs.full_to_free[d].map(|j| zp[j]).unwrap_or(model.q_ref[d] + model.dofs.prescribed[d])
            };
            let q = [vecs(0), vecs(1), vecs(2)];
            // L_a += mv_c (e_a x q)_c
            let e = |a: usize| {
                let mut u = [0.0; 3];
                u[a] = 1.0;
                crate::math::cross(&u, &q)
            };
            for a in 0..3 {
                m.angular[a] += mv[i] * e(a)[c];
            }
        }
        m
    }
}

/// The bodies drawn as boxes for ParaView: `bodies_NNNNNN.vtu` (one
/// hexahedron per body, with its index as cell data) at every output step
/// and `bodies.pvd` listing them. A body without a `box` is drawn as the
/// cube of its mass and mean moment of inertia (`side^2 = 6 I / m`).
#[derive(Clone, Debug)]
pub struct BodiesVtk {
    dir: std::path::PathBuf,
    /// Half sides of each body's box, body axes [m].
    half: Vec<[f64; 3]>,
    /// `(t, file)` of the steps written.
    pub series: Vec<(f64, String)>,
}

impl BodiesVtk {
    /// The writer of `model`'s bodies into `dir`.
    pub fn new(model: &Model, dir: &std::path::Path) -> Self {
        let half = model
            .multibody
            .bodies
            .iter()
            .map(|b| {
                b.box_size.map(|s| [0.5 * s[0], 0.5 * s[1], 0.5 * s[2]]).unwrap_or_else(|| {
                    let mean = (b.inertia[0][0] + b.inertia[1][1] + b.inertia[2][2]) / 3.0;
                    let side = (6.0 * mean / b.mass).sqrt();
                    [0.5 * side; 3]
                })
            })
            .collect();
        Self { dir: dir.to_path_buf(), half, series: Vec::new() }
    }

    /// Write step `index` at `t` from a row of `bodies.csv` (`t` first,
    /// then per body centre, quaternion, angular velocity).
    pub fn write(&mut self, index: usize, t: f64, row: &[f64]) -> Result<(), String> {
        let n = self.half.len();
        let mut points = String::new();
        for (k, h) in self.half.iter().enumerate() {
            let b = &row[1 + 10 * k..1 + 10 * (k + 1)];
            let [w, x, y, z] = [b[3], b[4], b[5], b[6]];
            // Rotation matrix of the unit quaternion.
            let r = [
                [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
                [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
                [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
            ];
            // VTK_HEXAHEDRON corner order: bottom face, then top face.
            for (sx, sy, sz) in [
                (-1., -1., -1.),
                (1., -1., -1.),
                (1., 1., -1.),
                (-1., 1., -1.),
                (-1., -1., 1.),
                (1., -1., 1.),
                (1., 1., 1.),
                (-1., 1., 1.),
            ] {
                let local = [sx * h[0], sy * h[1], sz * h[2]];
                for c in 0..3 {
                    let p = b[c] + (0..3).map(|i| r[c][i] * local[i]).sum::<f64>();
                    points += &format!("{p:.9e} ");
                }
            }
        }
        let connectivity: Vec<String> = (0..8 * n).map(|i| i.to_string()).collect();
        let offsets: Vec<String> = (1..=n).map(|k| (8 * k).to_string()).collect();
        let ids: Vec<String> = (0..n).map(|k| k.to_string()).collect();
        let vtu = format!(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n<UnstructuredGrid>\n<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{n}\">\n\
             <Points><DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">{points}</DataArray></Points>\n\
             <Cells><DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">{}</DataArray>\n\
             <DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">{}</DataArray>\n\
             <DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">{}</DataArray></Cells>\n\
             <CellData><DataArray type=\"Int32\" Name=\"body\" format=\"ascii\">{}</DataArray></CellData>\n\
             </Piece>\n</UnstructuredGrid>\n</VTKFile>\n",
            8 * n,
            connectivity.join(" "),
            offsets.join(" "),
            vec!["12"; n].join(" "),
            ids.join(" ")
        );
        let name = format!("bodies_{index:06}.vtu");
        crate::output::write_atomic(&self.dir.join(&name), vtu.as_bytes())
            .map_err(|e| format!("cannot write {name}: {e}"))?;
        self.series.push((t, name));
        Ok(())
    }

    /// Write `bodies.pvd` listing the steps written.
    pub fn finish(&self) -> Result<(), String> {
        let mut s = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n");
        for (t, name) in &self.series {
            s += &format!("    <DataSet timestep=\"{t:.9e}\" group=\"\" part=\"0\" file=\"{name}\"/>\n");
        }
        s += "  </Collection>\n</VTKFile>\n";
        crate::output::write_atomic(&self.dir.join("bodies.pvd"), s.as_bytes())
            .map_err(|e| format!("cannot write bodies.pvd: {e}"))
    }
}
