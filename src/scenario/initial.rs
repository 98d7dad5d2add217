//! The initial velocity field of a dynamic analysis (`[initial]`).

use super::analysis::Analysis;
use super::checker::{Checker, ScenarioError};
use super::plates::PlateDef;
use super::schema::FileSpec;
use crate::mesh::Mesh;
use crate::model::Model;
use toml::Spanned;

/// The initial velocity field: `v = velocity + angular_velocity x (R - center)`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct InitialVelocity {
    /// Translation [m/s].
    pub velocity: crate::math::Vec3,
    /// Rotation rate [rad/s].
    pub angular_velocity: crate::math::Vec3,
    /// Centre of the rotation \[m\].
    pub center: crate::math::Vec3,
}

impl InitialVelocity {
    /// The full coordinate velocity of this field on `mesh` (positions move
    /// rigidly; slopes and twists turn with the rotation rate).
    pub fn coordinates(&self, mesh: &Mesh) -> Vec<f64> {
        let q = mesh.reference_coordinates();
        let mut v = vec![0.0; q.len()];
        let w = self.angular_velocity;
        for n in 0..mesh.n_nodes() {
            for slot in 0..4 {
                let b = 12 * n + 3 * slot;
                let r = [q[b], q[b + 1], q[b + 2]];
                let (arm, base) =
                    if slot == 0 { (crate::math::sub(&r, &self.center), self.velocity) } else { (r, [0.0; 3]) };
                let spin = crate::math::cross(&w, &arm);
                for c in 0..3 {
                    v[b + c] = base[c] + spin[c];
                }
            }
        }
        v
    }

    /// [`InitialVelocity::coordinates`] on every plate of `model`, side by
    /// side (the model's full vector).
    pub fn model_coordinates(&self, model: &Model) -> Vec<f64> {
        model.plates.iter().flat_map(|p| self.coordinates(&p.mesh)).collect()
    }
}

/// Where `[initial]`'s centre is when the file leaves it out: the
/// placement origin of a plate alone, else the centre of mass of all parts
/// at `t = 0` (`plate`: `false` for a file of bodies alone, whose stand-in
/// plate is no part).
pub(super) fn default_center(spec: &FileSpec, plates: &[PlateDef], plate: bool) -> crate::math::Vec3 {
    let mut parts: Vec<(f64, crate::math::Vec3)> = Vec::new();
    if plate {
        parts.extend(plates.iter().map(|p| {
            let m = p.material.areal_density() * p.size.0 * p.size.1;
            (m, p.placement.position(0.5 * p.size.0, 0.5 * p.size.1))
        }));
    }
    parts.extend(spec.body.iter().map(|b| (*b.mass.get_ref(), *b.position.get_ref())));
    if parts.len() > 1 && parts.iter().all(|(m, x)| *m > 0.0 && x.iter().all(|c| c.is_finite())) {
        let total: f64 = parts.iter().map(|p| p.0).sum();
        std::array::from_fn(|c| parts.iter().map(|(m, x)| m * x[c]).sum::<f64>() / total)
    } else {
        plates[0].placement.origin
    }
}

/// `[initial]`, checked: dynamic analyses only, and the field must leave
/// the supported coordinates of the plates (`meshes`) at rest; `center`
/// where the file gives none.
pub(super) fn initial(
    ck: &Checker,
    spec: &FileSpec,
    analysis: &Analysis,
    center: crate::math::Vec3,
    plates: &[PlateDef],
    meshes: &[Mesh],
    plate: bool,
) -> Result<InitialVelocity, ScenarioError> {
    let initial = match &spec.initial {
        None => InitialVelocity { center, ..Default::default() },
        Some(i) => {
            if !matches!(analysis, Analysis::Dynamic { .. }) {
                let span = i.velocity.as_ref().or(i.angular_velocity.as_ref()).or(i.center.as_ref()).map(|v| v.span());
                return Err(ck.err(span, "initial", "an initial velocity applies to dynamic analyses only"));
            }
            let get = |v: &Option<Spanned<[f64; 3]>>, key: &str, default: [f64; 3]| {
                v.as_ref().map(|v| ck.finite(v, key)).transpose().map(|x| x.unwrap_or(default))
            };
            InitialVelocity {
                velocity: get(&i.velocity, "initial.velocity", [0.0; 3])?,
                angular_velocity: get(&i.angular_velocity, "initial.angular_velocity", [0.0; 3])?,
                center: get(&i.center, "initial.center", center)?,
            }
        }
    };
    // The initial velocity must leave the supported coordinates at rest
    // (a file of bodies alone has no supports of its own).
    for (p, mesh) in plates.iter().zip(meshes).filter(|_| plate) {
        let v0 = initial.coordinates(mesh);
        let vmax = v0.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let dofs = crate::model::DofMap::new(mesh, &p.supports);
        let moved = (0..v0.len()).find(|&i| dofs.full_to_free[i].is_none() && v0[i].abs() > 1e-9 * vmax);
        if let (Some(i), true) = (moved, vmax > 0.0) {
            let (x, y) = mesh.node_material(i / 12);
            let span = spec
                .initial
                .as_ref()
                .and_then(|s| s.velocity.as_ref().or(s.angular_velocity.as_ref()))
                .map(|v| v.span());
            return Err(ck.err(
                span,
                "initial",
                format!("the initial velocity field moves a supported coordinate (node at ({x}, {y})); it must leave the supports at rest"),
            ));
        }
    }
    Ok(initial)
}
