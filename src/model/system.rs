//! The system the solvers see: the model's unknowns and their layout, the
//! reference they are measured from, the forces and tangent entries beside
//! the plates' own (every [`ForceProducer`]: the bodies' springs, dampers and
//! loads, and the forces added to the model), and the constraint set of the
//! bodies and joints. Statics, the time integrators and modal analysis all
//! start from one [`System`]; a model without bodies and joints has an
//! empty constraint set, no producer and an empty reference, an ordinary
//! case.
//!
//! # Coordinate spaces
//!
//! | name | what | length |
//! |---|---|---|
//! | `q` | the plates' nodal coordinates, all of them: [`COORDS_PER_NODE`] a node (`R, R_X, R_Y, R_XY`; [`System::node`]), plate after plate | [`Model::n_coords`] |
//! | `u` | the displacement `q - q_ref` of every plate coordinate (a support's is its prescribed offset) | [`Model::n_coords`] |
//! | `x` | the unknowns: the plates' free displacements, plate after plate, then [`BODY_COORDS`] a body (centre of mass and axes `e_1, e_2, e_3`, from their start; [`System::body`]); [`System::unknown`] finds a plate coordinate's | [`System::n`] |
//! | `z` | the absolute coordinates `z0 + x` of the unknowns, in which the joints' equations and the springs are written ([`System::absolute`]) | [`System::n`] |
//!
//! Velocities and accelerations live in the space of `x`. [`Model::expand`]
//! maps `x` (its plate part) to `u`; [`Reference`] maps `x` to `z`.

use super::body::BODY_COORDS;
use super::forces::{At, Entry, ForceProducer, Power};
use super::joint::{Equation, Reference};
use super::Model;
use crate::mesh::COORDS_PER_NODE;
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
    /// The multibody system's springs, dampers and body loads (if it has
    /// any), then the model's added forces.
    producers: Vec<&'a dyn ForceProducer>,
}

impl<'a> System<'a> {
    /// The system of `model`.
    pub fn new(model: &'a Model) -> Self {
        let reference = if model.plates_alone() { Reference::default() } else { model.reference() };
        let (equations, joint_ranges) = model.constraint_equations();
        let multibody = model.multibody.has_forces().then_some(&model.multibody as &dyn ForceProducer);
        let producers = multibody.into_iter().chain(model.producers.iter().map(|p| p.as_ref())).collect();
        Self { model, reference, equations, joint_ranges, producers }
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

    /// The coordinates (space `q`) of node `k` of plate `p`
    /// ([`crate::mesh::Mesh::node`] numbers a plate's nodes):
    /// [`COORDS_PER_NODE`] of them, `R, R_X, R_Y, R_XY` with three
    /// components each.
    pub fn node(&self, p: usize, k: usize) -> Range<usize> {
        let start = self.model.plates[p].coords.start + COORDS_PER_NODE * k;
        start..start + COORDS_PER_NODE
    }

    /// The unknown (space `x`) of the plates' coordinate `i` (space `q`), or
    /// `None` where a support prescribes it.
    pub fn unknown(&self, i: usize) -> Option<usize> {
        self.model.dofs.full_to_free[i]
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

    /// The forces beside the plates' own at time `t` \[s\] into `out` (over
    /// the unknowns): the bodies' centre entries set to `factor` times their
    /// weights (their axes' cleared), then every producer's force at `x`
    /// and the velocities `v` added (its applied loads times `factor`). `z`
    /// and `work` are work space. Returns the producers' powers summed, or
    /// `None` if there is no producer (only the weights were set).
    #[allow(clippy::too_many_arguments)]
    pub fn forces(
        &self,
        t: f64,
        factor: f64,
        x: &[f64],
        v: &[f64],
        out: &mut [f64],
        z: &mut Vec<f64>,
        work: &mut Vec<(usize, f64)>,
    ) -> Option<Power> {
        let nf = self.n_plates();
        self.model.multibody.set_weights(nf, factor, out);
        if self.producers.is_empty() {
            return None;
        }
        self.reference.absolute_into(x, z);
        let at = At { nf, t, factor, z, zdot: v };
        let mut power = Power::default();
        for p in &self.producers {
            let pp = p.add_force(&at, out, work);
            power.dissipated += pp.dissipated;
            power.applied += pp.applied;
        }
        Some(power)
    }

    /// The producers' stiffness `-d f / d x` at rest at `x` and time `t`
    /// \[s\] (applied loads times `factor`), as entries over the unknowns
    /// ([`ForceProducer::stiffness_entries`]); none without producers.
    pub fn stiffness_entries(&self, t: f64, factor: f64, x: &[f64]) -> Vec<Entry> {
        if self.producers.is_empty() {
            return Vec::new();
        }
        let z = self.absolute(x);
        let still = vec![0.0; z.len()];
        let at = At { nf: self.n_plates(), t, factor, z: &z, zdot: &still };
        self.producers.iter().flat_map(|p| p.stiffness_entries(&at)).collect()
    }

    /// The producers' damping `-d f / d v` at `x`
    /// ([`ForceProducer::damping_entries`]); none without producers.
    pub fn damping_entries(&self, x: &[f64]) -> Vec<Entry> {
        if self.producers.is_empty() {
            return Vec::new();
        }
        let z = self.absolute(x);
        self.producers.iter().flat_map(|p| p.damping_entries(&z)).collect()
    }

    /// The producers' potential at `x` \[J\] (0 for plates alone); `z` is
    /// work space.
    pub fn potential(&self, x: &[f64], z: &mut Vec<f64>) -> f64 {
        if self.reference.is_empty() {
            return 0.0;
        }
        self.reference.absolute_into(x, z);
        self.producers.iter().map(|p| p.potential(z)).sum()
    }
}
