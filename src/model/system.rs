//! The system the solvers see: the model's unknowns and their layout, the
//! reference they are measured from, the forces and tangent entries of the
//! bodies and springs beside the plates' own, and the constraint set of the
//! bodies and joints. Statics, the time integrators and modal analysis all
//! start from one [`System`]; a model without bodies and joints has an
//! empty constraint set and an empty reference, an ordinary case.
//!
//! # Coordinate spaces
//!
//! | name | what | length |
//! |---|---|---|
//! | `q` | the plates' nodal coordinates, all of them: [`crate::mesh::COORDS_PER_NODE`] a node (`R, R_X, R_Y, R_XY`) | [`Model::n_coords`] |
//! | `u` | the displacement `q - q_ref` of every plate coordinate (a support's is its prescribed offset) | [`Model::n_coords`] |
//! | `x` | the unknowns: the plates' free displacements, plate after plate, then [`BODY_COORDS`] a body (centre of mass and axes `e_1, e_2, e_3`, from their start) | [`System::n`] |
//! | `z` | the absolute coordinates `z0 + x` of the unknowns, in which the joints' equations and the springs are written ([`System::absolute`]) | [`System::n`] |
//!
//! Velocities and accelerations live in the space of `x`. [`Model::expand`]
//! maps `x` (its plate part) to `u`; [`Reference`] maps `x` to `z`.

use super::body::BODY_COORDS;
use super::joint::{Equation, Reference};
use super::Model;
use std::ops::Range;

/// The model's unknowns, reference and constraint set (see the module
/// docs).
#[derive(Debug)]
pub struct System<'a> {
    /// The model.
    pub model: &'a Model,
    /// `z0`: empty for plates alone, where no equation or spring needs `z`.
    reference: Reference,
    /// The bodies' orthonormality equations, then each joint's, in file
    /// order.
    equations: Vec<Equation>,
    /// The range of each joint's equations in `equations`.
    joint_ranges: Vec<Range<usize>>,
}

impl<'a> System<'a> {
    /// The system of `model`.
    pub fn new(model: &'a Model) -> Self {
        let reference = if model.multibody.is_empty() { Reference::default() } else { model.reference() };
        let (equations, joint_ranges) = model.constraint_equations();
        Self { model, reference, equations, joint_ranges }
    }

    /// Number of unknowns: the plates' free coordinates, then
    /// [`BODY_COORDS`] a body.
    pub fn n(&self) -> usize {
        self.model.n_system()
    }

    /// Number of the plates' free coordinates (the first unknowns).
    pub fn n_plates(&self) -> usize {
        self.model.n_free()
    }

    /// The unknowns of body `k`.
    pub fn body(&self, k: usize) -> Range<usize> {
        let start = self.n_plates() + BODY_COORDS * k;
        start..start + BODY_COORDS
    }

    /// `z0`, the absolute coordinates at the reference (empty for plates
    /// alone).
    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// The absolute coordinates `z = z0 + x` (`x` itself for plates alone).
    pub fn absolute(&self, x: &[f64]) -> Vec<f64> {
        if self.reference.is_empty() {
            return x.to_vec();
        }
        self.reference.absolute(x)
    }

    /// The constraint equations in `z`: [`super::body::BODY_CONSTRAINTS`] a body
    /// (`e_i . e_j = delta_ij`), then each joint's.
    pub fn equations(&self) -> &[Equation] {
        &self.equations
    }

    /// The range of each joint's equations in [`System::equations`].
    pub fn joint_ranges(&self) -> &[Range<usize>] {
        &self.joint_ranges
    }

    /// The names of the joints that own the equations `ks`, once each, in
    /// name order, joined by commas (the bodies' own equations name none).
    pub fn joints_of(&self, ks: impl IntoIterator<Item = usize>) -> String {
        let joints = &self.model.multibody.joints;
        let names: std::collections::BTreeSet<&str> = ks
            .into_iter()
            .filter_map(|k| self.joint_ranges.iter().position(|r| r.contains(&k)))
            .map(|j| joints[j].spec.name.as_str())
            .collect();
        names.into_iter().collect::<Vec<_>>().join(", ")
    }

    /// The bodies' and springs' forces at time `t` [s] into `out` (over the
    /// unknowns): the bodies' centre entries set to `factor` times their
    /// weights (their axes' cleared), then the springs and dampers at `x`
    /// and the velocities `v` and `factor` times the body loads added.
    /// `z` and `grad` are work space. Returns the power the dampers
    /// dissipate and the power of the body loads [W], or `None` if the model
    /// has neither springs nor body loads (only the weights were set).
    #[allow(clippy::too_many_arguments)]
    pub fn multibody_forces(
        &self,
        t: f64,
        factor: f64,
        x: &[f64],
        v: &[f64],
        out: &mut [f64],
        z: &mut Vec<f64>,
        grad: &mut Vec<(usize, f64)>,
    ) -> Option<(f64, f64)> {
        let mb = &self.model.multibody;
        let nf = self.n_plates();
        mb.set_weights(nf, factor, out);
        if !mb.has_forces() {
            return None;
        }
        self.reference.absolute_into(x, z);
        Some(mb.add_forces(nf, t, factor, z, v, out, grad))
    }

    /// The springs' and body torques' stiffness at `x` and time `t` [s]
    /// (body loads times `factor`), as `(row, column, value)` entries over
    /// the unknowns ([`crate::model::Multibody::tangent_entries`]); none
    /// without springs and body loads.
    pub fn multibody_tangent_entries(&self, t: f64, factor: f64, x: &[f64]) -> Vec<(usize, usize, f64)> {
        let mb = &self.model.multibody;
        if !mb.has_forces() {
            return Vec::new();
        }
        mb.tangent_entries(self.n_plates(), t, factor, &self.absolute(x))
    }

    /// The dampers' entries `d f / d v` at `x` ([`crate::model::Multibody::damping_entries`]);
    /// none without springs.
    pub fn multibody_damping_entries(&self, x: &[f64]) -> Vec<(usize, usize, f64)> {
        let mb = &self.model.multibody;
        if !mb.has_forces() {
            return Vec::new();
        }
        mb.damping_entries(&self.absolute(x))
    }

    /// The springs' potential at `x` [J] (torsion and linear); `z` is work
    /// space.
    pub fn spring_potential(&self, x: &[f64], z: &mut Vec<f64>) -> f64 {
        if self.reference.is_empty() {
            return 0.0;
        }
        self.reference.absolute_into(x, z);
        self.model.multibody.spring_potential(z)
    }
}
