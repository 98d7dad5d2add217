//! How far a state has left the range a formulation is meant for.
//!
//! The local-frame formulations (the seed's method, local Cauchy and local
//! von Kármán) measure membrane strain linearly in the element's local
//! displacements. The exact (Green–Lagrange) strain of a stretch `e` is
//! `E = e + e^2 / 2`: the linear measure is off by `e / 2` relative, 1 % at
//! `e = 2 %`. Beyond [`SMALL_STRAIN_LIMIT`] the small-strain models describe
//! another material than the continuum one, and their results legitimately
//! differ (BENCHMARKS.md, B1: "near the hinge the membrane strain reaches
//! tens of percent"). The same bound is applied to the bending strain at the
//! plate's faces, `kappa h / 2` (Kirchhoff–Love).
//!
//! The measures are taken on the interpolated mid-surface at every
//! element's 3 x 3 Gauss points: the largest principal Green–Lagrange
//! membrane strain `|E|` of `E_ab = (r_a . r_b - delta_ab) / 2`, and the
//! largest principal curvature `|kappa|` of `kappa_ab = n . r_ab`, times
//! the thickness `h`. The reference is flat and unstrained, so both are
//! zero there.
//!
//! Compression has a limit of its own, for every formulation. The
//! continuum model's material is St. Venant–Kirchhoff (Green–Lagrange
//! strain, stress linear in it): in uniaxial compression to stretch
//! `lambda` its force per reference area is `E lambda (lambda^2 - 1) / 2`,
//! largest in magnitude at `lambda = 1/sqrt(3)` ([`COMPRESSION_LIMIT`]) and
//! back to zero as `lambda -> 0`. Past that limit a compressed element
//! softens and can be crushed flat, which no real material allows; and as
//! a tangent `r_a` shrinks to zero the normal `r_x x r_y / |r_x x r_y|` of
//! the bending strain is undefined, its derivatives growing as
//! `1 / |r_x x r_y|^2`, so Newton iterations stop converging there. The
//! probe therefore also records the smallest principal stretch
//! `lambda_min = sqrt(1 + 2 E_min)` (1 unstrained).

use crate::element::{Field, ShapeDerivatives};
use crate::formulation::FormulationKind;
use crate::mesh::Mesh;
use serde::{Deserialize, Serialize};

/// The strain (membrane, and bending at the faces) up to which the
/// small-strain formulations are meant: 2 %, where the linear strain is off
/// the Green–Lagrange strain by 1 % (see the module docs).
pub const SMALL_STRAIN_LIMIT: f64 = 0.02;

/// The principal stretch `1 / sqrt(3)` below which the St. Venant–Kirchhoff
/// material softens in compression (see the module docs).
pub const COMPRESSION_LIMIT: f64 = 0.577_350_269_189_625_8;

/// The largest strain measures of the states seen so far, and when each
/// was reached.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StrainExtremes {
    /// Largest principal Green–Lagrange membrane strain `|E|`.
    pub membrane: f64,
    /// Time (or load factor) where it was reached.
    pub membrane_at: f64,
    /// Largest principal curvature times the thickness, `|kappa| h`.
    pub curvature_thickness: f64,
    /// Time (or load factor) where it was reached.
    pub curvature_at: f64,
    /// Smallest principal membrane stretch `sqrt(1 + 2 E_min)` (1 unstrained).
    #[serde(default = "unstretched")]
    pub min_stretch: f64,
    /// Time (or load factor) where it was reached.
    #[serde(default)]
    pub min_stretch_at: f64,
}

/// The stretch of an unstrained state (checkpoints written before
/// [`StrainExtremes::min_stretch`] existed read as unstrained there).
fn unstretched() -> f64 {
    1.0
}

impl Default for StrainExtremes {
    /// No state seen: nothing strained.
    fn default() -> Self {
        Self {
            membrane: 0.0,
            membrane_at: 0.0,
            curvature_thickness: 0.0,
            curvature_at: 0.0,
            min_stretch: 1.0,
            min_stretch_at: 0.0,
        }
    }
}

impl StrainExtremes {
    /// Take the larger of each measure from `other`.
    pub fn merge(&mut self, other: &StrainExtremes) {
        if other.membrane > self.membrane {
            (self.membrane, self.membrane_at) = (other.membrane, other.membrane_at);
        }
        if other.curvature_thickness > self.curvature_thickness {
            (self.curvature_thickness, self.curvature_at) = (other.curvature_thickness, other.curvature_at);
        }
        if other.min_stretch < self.min_stretch {
            (self.min_stretch, self.min_stretch_at) = (other.min_stretch, other.min_stretch_at);
        }
    }

    /// The warnings for a run of `kind` that reached these extremes
    /// (`when`: "t" or "load factor", naming what `*_at` holds): one line
    /// per measure beyond [`SMALL_STRAIN_LIMIT`] for a small-strain
    /// formulation, and for any formulation a stretch below
    /// [`COMPRESSION_LIMIT`].
    pub fn warnings(&self, kind: FormulationKind, when: &str) -> Vec<String> {
        let mut out = Vec::new();
        if self.min_stretch < COMPRESSION_LIMIT {
            out.push(format!(
                "the plate was compressed to a principal stretch of {:.4} (at {when} = {:.4}), below 1/sqrt(3) = {:.3}, where the St. Venant-Kirchhoff material softens in compression and an element can be crushed flat (its normal then undefined): results near there are not physical, and implicit steps may stop converging",
                self.min_stretch, self.min_stretch_at, COMPRESSION_LIMIT
            ));
        }
        if kind == FormulationKind::Continuum {
            return out;
        }
        let limit = SMALL_STRAIN_LIMIT;
        let why = "its linear strain is off the Green-Lagrange strain by half the strain, 1 % at 2 %";
        let advice = "formulation = \"continuum\" is the model for large strain";
        if self.membrane > limit {
            out.push(format!(
                "the membrane strain reached {:.1} % (at {when} = {:.4}), beyond the {:.0} % range of the small-strain {} model ({why}); {advice}",
                100.0 * self.membrane,
                self.membrane_at,
                100.0 * limit,
                kind.name()
            ));
        }
        if 0.5 * self.curvature_thickness > limit {
            out.push(format!(
                "the bending strain at the faces, curvature x thickness / 2, reached {:.1} % (at {when} = {:.4}), beyond the {:.0} % range of the small-strain {} model ({why}); {advice}",
                50.0 * self.curvature_thickness,
                self.curvature_at,
                100.0 * limit,
                kind.name()
            ));
        }
        out
    }
}

/// Evaluates [`StrainExtremes`] of a state: the shape functions at the
/// 3 x 3 Gauss points, the same in every element of a structured mesh.
#[derive(Clone, Debug)]
pub struct StrainProbe {
    shapes: Vec<ShapeDerivatives>,
    thickness: f64,
}

impl StrainProbe {
    /// The probe of `mesh`, for plates of `thickness` \[m\].
    pub fn new(mesh: &Mesh, thickness: f64) -> Self {
        let element = mesh.element();
        let shapes = element.gauss_points(3).iter().map(|&(x, y, _)| element.shape(x, y)).collect();
        Self { shapes, thickness }
    }

    /// The extremes of the state with absolute coordinates `q` (full),
    /// stamped with `at` (time or load factor).
    pub fn extremes(&self, mesh: &Mesh, q: &[f64], at: f64) -> StrainExtremes {
        let mut qe = [0.0; 48];
        let (mut membrane, mut curvature, mut smallest) = (0.0f64, 0.0f64, f64::INFINITY);
        for e in 0..mesh.n_elements() {
            mesh.gather(e, q, &mut qe);
            for s in &self.shapes {
                let f = Field::interpolate(s, &qe);
                let [exx, eyy, exy] = f.membrane_strain();
                membrane = membrane.max(largest_principal(exx, eyy, exy));
                smallest = smallest.min(smallest_principal(exx, eyy, exy));
                let [kxx, kyy, kxy] = f.curvature();
                curvature = curvature.max(largest_principal(kxx, kyy, kxy));
            }
        }
        StrainExtremes {
            membrane,
            membrane_at: at,
            curvature_thickness: curvature * self.thickness,
            curvature_at: at,
            // C = I + 2E is positive semidefinite: E_min >= -1/2 up to rounding.
            min_stretch: if smallest.is_finite() { (1.0 + 2.0 * smallest).max(0.0).sqrt() } else { 1.0 },
            min_stretch_at: at,
        }
    }
}

/// The largest `|lambda|` of the symmetric 2 x 2 tensor `[[a, c], [c, b]]`.
fn largest_principal(a: f64, b: f64, c: f64) -> f64 {
    let mean = 0.5 * (a + b);
    let radius = (0.25 * (a - b) * (a - b) + c * c).sqrt();
    mean.abs() + radius
}

/// The smallest eigenvalue of the symmetric 2 x 2 tensor `[[a, c], [c, b]]`.
fn smallest_principal(a: f64, b: f64, c: f64) -> f64 {
    0.5 * (a + b) - (0.25 * (a - b) * (a - b) + c * c).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Placement;

    fn mesh() -> Mesh {
        Mesh::new(0.3, 0.2, 3, 2, Placement::identity())
    }

    #[test]
    fn principal_values_of_a_two_by_two_tensor() {
        // Eigenvalues of [[3, 1], [1, 3]] are 2 and 4; of [[-5, 0], [0, 1]] -5 and 1.
        assert!((largest_principal(3.0, 3.0, 1.0) - 4.0).abs() < 1e-15);
        assert!((largest_principal(-5.0, 1.0, 0.0) - 5.0).abs() < 1e-15);
        assert!((smallest_principal(3.0, 3.0, 1.0) - 2.0).abs() < 1e-15);
        assert!((smallest_principal(-5.0, 1.0, 0.0) + 5.0).abs() < 1e-15);
    }

    #[test]
    fn a_uniform_stretch_and_a_rigid_rotation() {
        let m = mesh();
        let probe = StrainProbe::new(&m, 0.01);
        // A rigid rotation about z by 1 rad: no strain, no curvature.
        let (c, s) = (1f64.cos(), 1f64.sin());
        let rot = |v: &[f64]| [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]];
        let q0 = m.reference_coordinates();
        let mut q = q0.clone();
        for k in 0..q.len() / 3 {
            q[3 * k..3 * k + 3].copy_from_slice(&rot(&q0[3 * k..3 * k + 3]));
        }
        let e = probe.extremes(&m, &q, 0.5);
        assert!(e.membrane < 1e-14 && e.curvature_thickness < 1e-14, "{e:?}");
        assert!((e.min_stretch - 1.0).abs() < 1e-14, "{e:?}");
        assert!(e.warnings(FormulationKind::Continuum, "t").is_empty());
        // A stretch by 1.1 along x: E_xx = (1.1^2 - 1) / 2 = 0.105.
        let mut q = q0.clone();
        for k in 0..q.len() / 3 {
            q[3 * k] *= 1.1;
        }
        let e = probe.extremes(&m, &q, 0.25);
        assert!((e.membrane - 0.105).abs() < 1e-12, "{e:?}");
        assert_eq!(e.membrane_at, 0.25);
        let w = e.warnings(FormulationKind::LocalCauchy, "t");
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].contains("10.5 %") && w[0].contains("continuum"), "{w:?}");
        assert!(e.warnings(FormulationKind::Continuum, "t").is_empty());
        // Compressed to half along y: stretch 0.5 < 1/sqrt(3), warned for
        // every formulation (the continuum one included).
        let mut q = q0.clone();
        for k in 0..q.len() / 3 {
            q[3 * k + 1] *= 0.5;
        }
        let e = probe.extremes(&m, &q, 0.75);
        assert!((e.min_stretch - 0.5).abs() < 1e-12 && e.min_stretch_at == 0.75, "{e:?}");
        let w = e.warnings(FormulationKind::Continuum, "t");
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].contains("0.5000") && w[0].contains("St. Venant-Kirchhoff"), "{w:?}");
        // 0.6 is above the limit: nothing for the continuum formulation.
        for k in 0..q.len() / 3 {
            q[3 * k + 1] *= 1.2;
        }
        assert!(probe.extremes(&m, &q, 0.0).warnings(FormulationKind::Continuum, "t").is_empty());
    }

    #[test]
    fn a_cylinder_has_curvature_one_over_its_radius() {
        // Bend the plate onto a cylinder of radius R about the y axis with the
        // exact map (x, y) -> (R sin(x/R), y, R (1 - cos(x/R))): no membrane
        // strain along the arc, curvature 1/R, to the interpolation error.
        let m = Mesh::new(0.3, 0.2, 12, 2, Placement::identity());
        let radius = 0.5;
        let mut q = m.reference_coordinates();
        for n in 0..m.n_nodes() {
            let (x, _) = m.node_material(n);
            let (sn, cs) = ((x / radius).sin(), (x / radius).cos());
            let b = 12 * n;
            // R, R_X, R_Y, R_XY
            q[b] = radius * sn;
            q[b + 2] = radius * (1.0 - cs);
            q[b + 3] = cs;
            q[b + 5] = sn;
        }
        let e = StrainProbe::new(&m, 0.01).extremes(&m, &q, 1.0);
        assert!(e.membrane < 1e-5, "{e:?}");
        assert!((e.curvature_thickness / (0.01 / radius) - 1.0).abs() < 1e-4, "{e:?}");
    }

    #[test]
    fn merge_keeps_the_largest_and_its_time() {
        let mut a = StrainExtremes {
            membrane: 0.1,
            membrane_at: 1.0,
            curvature_thickness: 0.0,
            curvature_at: 1.0,
            min_stretch: 0.9,
            min_stretch_at: 1.0,
        };
        a.merge(&StrainExtremes {
            membrane: 0.05,
            membrane_at: 2.0,
            curvature_thickness: 0.2,
            curvature_at: 2.0,
            min_stretch: 0.8,
            min_stretch_at: 2.0,
        });
        assert_eq!((a.membrane, a.membrane_at, a.curvature_thickness, a.curvature_at), (0.1, 1.0, 0.2, 2.0));
        assert_eq!((a.min_stretch, a.min_stretch_at), (0.8, 2.0));
        // A checkpoint from before min_stretch existed reads as unstretched.
        let old: StrainExtremes =
            serde_json::from_str(r#"{"membrane":0.1,"membrane_at":1.0,"curvature_thickness":0.0,"curvature_at":1.0}"#)
                .unwrap();
        assert_eq!(old.min_stretch, 1.0);
    }
}
