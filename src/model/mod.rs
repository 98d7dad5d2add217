//! The model: mesh, element, formulation, supports and loads, seen by the
//! solvers through a small interface (elastic force and tangent, external
//! force and tangent, energies).

pub mod assembly;
pub mod body;
pub mod joint;
pub mod loads;
pub mod mass;
pub mod range;
pub mod spring;
pub mod supports;
pub mod table;

pub use assembly::SparseTangent;
pub use loads::{Load, LoadSet};
pub use supports::{DofMap, Slot, Support};

use crate::element::plate48::CORNERS;
use crate::formulation::{Formulation, Material, BLOCK, NE};
use crate::mesh::Mesh;

/// Elements whose tangents are computed together by
/// [`Model::elastic_tangent`].
pub const TANGENT_CHUNK: usize = 256;

/// The element tangents, forces and energies of one chunk of
/// [`Model::elastic_tangent`], kept per thread between calls.
#[derive(Default)]
struct TangentWork {
    ke: Vec<f64>,
    fe: Vec<[f64; NE]>,
    energy: Vec<f64>,
}

thread_local! {
    static TANGENT_WORK: std::cell::RefCell<TangentWork> = std::cell::RefCell::new(TangentWork::default());
}

/// Fewest nodes per task of the parallel node gather: below this the gather
/// runs on the calling thread (cheaper than waking a worker).
const GATHER_MIN_NODES: usize = 128;

/// Work arrays of the batched elastic force ([`Model::elastic_force_with`]):
/// element displacements and forces, contiguous and element-major, and the
/// energy of each block.
#[derive(Clone, Debug)]
pub struct ForceWork {
    ue: Vec<[f64; NE]>,
    fe: Vec<[f64; NE]>,
    energy: Vec<f64>,
}

impl ForceWork {
    /// Work arrays for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.mesh.n_elements();
        Self { ue: vec![[0.0; NE]; n], fe: vec![[0.0; NE]; n], energy: vec![0.0; n.div_ceil(BLOCK)] }
    }
}

/// A plate model ready to be solved.
#[derive(Debug)]
pub struct Model {
    /// The structured mesh and its reference placement.
    pub mesh: Mesh,
    /// Material and thickness.
    pub material: Material,
    /// The elastic model shared by every element.
    pub formulation: Box<dyn Formulation>,
    /// The supports, as given.
    pub supports: Vec<Support>,
    /// Free / prescribed split of the coordinates.
    pub dofs: DofMap,
    /// External loads.
    pub loads: LoadSet,
    /// Reference coordinates (full).
    pub q_ref: Vec<f64>,
    /// Rigid bodies and joints (none for a plate alone).
    pub multibody: Multibody,
}

/// A point of the system, as a spring's end or a sensor names it
/// (MULTIBODY.md).
#[derive(Clone, Debug, PartialEq)]
pub enum Anchor {
    /// Body `index`'s point with body coordinates `point` [m].
    Body(usize, crate::math::Vec3),
    /// The plate's material point `(X, Y)` [m].
    PlatePoint(f64, f64),
    /// A ground point [m].
    Ground(crate::math::Vec3),
}

/// Rigid bodies and the joints between them, the plate and the ground
/// (MULTIBODY.md). Their coordinates follow the plate's free ones in the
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

    /// Add to `out` the generalized forces at time `t` [s] of the torsion
    /// springs and dampers ([`joint::TorsionSpring`]), the linear
    /// spring-dampers ([`spring`]) and `factor` times the body loads
    /// ([`body::BodyLoad`]), at the absolute coordinates `z` and their rates
    /// `zdot` (the bodies' from index `nf`); `grad` is work space. Returns
    /// the power the dampers dissipate and the power of the body loads [W].
    #[allow(clippy::too_many_arguments)]
    pub fn add_forces(
        &self,
        nf: usize,
        t: f64,
        factor: f64,
        z: &[f64],
        zdot: &[f64],
        out: &mut [f64],
        grad: &mut Vec<(usize, f64)>,
    ) -> (f64, f64) {
        let mut dissipated = 0.0;
        for j in self.joints.iter().filter(|j| j.spec.spring.is_some()) {
            let tau = j.spring_moment(z, zdot);
            grad.clear();
            if j.angle_gradient(z, grad).is_some() {
                for &(i, g) in grad.iter() {
                    out[i] += tau * g;
                }
                let sp = j.spec.spring.expect("filtered");
                let rate = j.angle(z, zdot).map_or(0.0, |a| a.1);
                dissipated += sp.damping * rate * rate;
            }
        }
        for s in &self.springs {
            dissipated += s.add_force(z, zdot, out);
        }
        let mut load_power = 0.0;
        for l in &self.body_loads {
            let r = nf + body::BODY_COORDS * l.body..nf + body::BODY_COORDS * (l.body + 1);
            let mut f = [0.0; body::BODY_COORDS];
            l.add_force(t, &z[r.clone()], &mut f);
            for ((o, fi), vi) in out[r.clone()].iter_mut().zip(&f).zip(&zdot[r.clone()]) {
                *o += factor * fi;
                load_power += factor * fi * vi;
            }
        }
        (dissipated, load_power)
    }

    /// The springs' potential at the absolute coordinates `z` [J] (torsion
    /// and linear).
    pub fn spring_potential(&self, z: &[f64]) -> f64 {
        let zero = vec![0.0; z.len()];
        let torsion: f64 = self
            .joints
            .iter()
            .filter_map(|j| {
                let sp = j.spec.spring?;
                let (theta, _) = j.angle(z, &zero)?;
                Some(0.5 * sp.stiffness * (theta - sp.angle0).powi(2))
            })
            .sum();
        torsion + self.springs.iter().map(|s| s.potential(z)).sum::<f64>()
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

    /// The system coordinates the forces of [`Multibody::add_forces`] act
    /// on and depend on, sorted (the bodies' from index `nf`).
    pub fn force_coordinates(&self, nf: usize) -> Vec<usize> {
        let mut out: Vec<usize> = Vec::new();
        for j in self.joints.iter().filter(|j| j.spec.spring.is_some()) {
            for e in &j.equations {
                out.extend(e.linear.iter().map(|t| t.0));
                out.extend(e.bilinear.iter().flat_map(|t| [t.0, t.1]));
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

    /// The tangent `-d F / dz` of the forces of [`Multibody::add_forces`]
    /// (at rest, load factor `factor`) at the absolute coordinates `z`, by
    /// forward differences over [`Multibody::force_coordinates`]: entries
    /// `(row, column, value)`, zeros left out. The springs' and body
    /// torques' share of a static or modal tangent.
    pub fn tangent_entries(&self, nf: usize, factor: f64, z: &[f64]) -> Vec<(usize, usize, f64)> {
        if !self.has_forces() {
            return Vec::new();
        }
        let touched = self.force_coordinates(nf);
        let still = vec![0.0; z.len()];
        let mut grad = Vec::new();
        let force = |z: &[f64], out: &mut Vec<f64>, grad: &mut Vec<(usize, f64)>| {
            out.clear();
            out.resize(z.len(), 0.0);
            self.add_forces(nf, 0.0, factor, z, &still, out, grad);
        };
        let (mut f0, mut fp) = (Vec::new(), Vec::new());
        force(z, &mut f0, &mut grad);
        let mut zp = z.to_vec();
        let mut out = Vec::new();
        for &j in &touched {
            let eps = 1e-7 * z[j].abs().max(1.0);
            zp[j] = z[j] + eps;
            force(&zp, &mut fp, &mut grad);
            zp[j] = z[j];
            for &i in &touched {
                let kij = -(fp[i] - f0[i]) / eps;
                if kij != 0.0 {
                    out.push((i, j, kij));
                }
            }
        }
        out
    }

    /// `true` if [`Multibody::add_forces`] adds anything.
    pub fn has_forces(&self) -> bool {
        !self.springs.is_empty() || !self.body_loads.is_empty() || self.joints.iter().any(|j| j.spec.spring.is_some())
    }
}

impl Model {
    /// Assemble a model.
    pub fn new(
        mesh: Mesh,
        material: Material,
        formulation: Box<dyn Formulation>,
        supports: Vec<Support>,
        loads: &[Load],
    ) -> Self {
        let q_ref = mesh.reference_coordinates();
        let dofs = DofMap::new(&mesh, &supports);
        let loads = LoadSet::new(&mesh, material.areal_density(), loads);
        Self { mesh, material, formulation, supports, dofs, loads, q_ref, multibody: Multibody::default() }
    }

    /// Where the system's coordinates are (plate, then bodies).
    pub fn layout(&self) -> joint::Layout<'_> {
        joint::Layout { mesh: &self.mesh, dofs: &self.dofs, q_ref: &self.q_ref }
    }

    /// Number of the system's coordinates: the plate's free ones and 12 per body.
    pub fn n_system(&self) -> usize {
        self.n_free() + body::BODY_COORDS * self.multibody.bodies.len()
    }

    /// The range of each joint's equations among the system's constraint
    /// equations ([`Model::constraint_equations`]): after the bodies'
    /// orthonormality, in file order.
    pub fn joint_ranges(&self) -> Vec<std::ops::Range<usize>> {
        let mut start = body::BODY_CONSTRAINTS * self.multibody.bodies.len();
        self.multibody
            .joints
            .iter()
            .map(|j| {
                let r = start..start + j.equations.len();
                start = r.end;
                r
            })
            .collect()
    }

    /// All constraint equations of the system: the bodies' orthonormality,
    /// then the joints' in order, with the range of each joint's.
    pub fn constraint_equations(&self) -> (Vec<joint::Equation>, Vec<std::ops::Range<usize>>) {
        let layout = self.layout();
        let mut eqs: Vec<joint::Equation> =
            (0..self.multibody.bodies.len()).flat_map(|b| joint::orthonormality(&layout, b)).collect();
        for j in &self.multibody.joints {
            eqs.extend(j.equations.iter().cloned());
        }
        (eqs, self.joint_ranges())
    }

    /// Number of free coordinates.
    pub fn n_free(&self) -> usize {
        self.dofs.n_free()
    }

    /// Full displacement from the free displacements.
    pub fn expand(&self, x: &[f64]) -> Vec<f64> {
        let mut q = vec![0.0; self.mesh.n_coords()];
        self.dofs.expand(x, &mut q);
        q
    }

    /// Full displacement from the free displacements, with the prescribed
    /// offsets scaled by `factor` (static load stepping).
    pub fn expand_at(&self, x: &[f64], factor: f64) -> Vec<f64> {
        let mut q: Vec<f64> = self.dofs.prescribed.iter().map(|p| factor * p).collect();
        for (xi, &i) in x.iter().zip(&self.dofs.free) {
            q[i] = *xi;
        }
        q
    }

    /// Full coordinate velocities from the free ones (prescribed
    /// coordinates are at rest).
    pub fn expand_velocity(&self, v: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.mesh.n_coords()];
        for (&d, vi) in self.dofs.free.iter().zip(v) {
            out[d] = *vi;
        }
        out
    }

    /// Absolute coordinates `q_ref + u` of a full displacement `u`.
    pub fn positions(&self, u: &[f64]) -> Vec<f64> {
        self.q_ref.iter().zip(u).map(|(a, b)| a + b).collect()
    }

    /// Total elastic energy [J] at full displacement `q`.
    pub fn elastic_energy(&self, q: &[f64]) -> f64 {
        let mut qe = [0.0; NE];
        (0..self.mesh.n_elements())
            .map(|e| {
                self.mesh.gather(e, q, &mut qe);
                self.formulation.energy(&qe)
            })
            .sum()
    }

    /// Elastic force `dU/dq` at full displacement `q` (full vector, written
    /// into `f`); returns `U`. Allocates its work arrays: in a loop, use
    /// [`Model::elastic_force_with`].
    pub fn elastic_force(&self, q: &[f64], f: &mut [f64]) -> f64 {
        self.elastic_force_with(q, f, &mut ForceWork::new(self))
    }

    /// [`Model::elastic_force`] with reused work arrays, no allocation.
    ///
    /// The elements are taken in fixed blocks of [`BLOCK`] (rayon runs the
    /// blocks in parallel): each block gathers its displacements, calls
    /// [`Formulation::force_block`] and keeps the element forces. Then every
    /// node sums the forces of its (at most four) elements in a fixed order,
    /// and the block energies are added in block order. No step depends on
    /// how the blocks were spread over threads, so the result has the same
    /// bits for any number of threads.
    pub fn elastic_force_with(&self, q: &[f64], f: &mut [f64], work: &mut ForceWork) -> f64 {
        use rayon::prelude::*;
        let mesh = &self.mesh;
        let blocks = work.ue.par_chunks_mut(BLOCK).zip(work.fe.par_chunks_mut(BLOCK)).zip(work.energy.par_iter_mut());
        blocks.enumerate().for_each(|(b, ((ue, fe), energy))| {
            for (k, u) in ue.iter_mut().enumerate() {
                mesh.gather(b * BLOCK + k, q, u);
            }
            *energy = self.formulation.force_block(ue, fe);
        });
        let fe = &work.fe;
        let (nx, ny) = (mesh.nx, mesh.ny);
        f.par_chunks_mut(12).enumerate().with_min_len(GATHER_MIN_NODES).for_each(|(node, out)| {
            let (i, j) = (node % (nx + 1), node / (nx + 1));
            out.fill(0.0);
            for (corner, &(ci, cj)) in CORNERS.iter().enumerate() {
                if i >= ci && j >= cj && i - ci < nx && j - cj < ny {
                    let e = mesh.element_index(i - ci, j - cj);
                    for (o, v) in out.iter_mut().zip(&fe[e][12 * corner..12 * corner + 12]) {
                        *o += v;
                    }
                }
            }
        });
        work.energy.iter().sum()
    }

    /// Elastic force (full, into `f`) and tangent over the free coordinates
    /// (into `k`, cleared first); returns `U`.
    ///
    /// The element tangents are computed in parallel, a chunk of
    /// [`TANGENT_CHUNK`] elements at a time, and added to `k` in element
    /// order: the same bits for any number of threads, and a bounded
    /// buffer (18 kB per element of the chunk) on any mesh, kept per
    /// thread: assembling a tangent allocates nothing after the first.
    pub fn elastic_tangent(&self, q: &[f64], f: &mut [f64], k: &mut SparseTangent) -> f64 {
        use rayon::prelude::*;
        f.fill(0.0);
        k.clear();
        let n = self.mesh.n_elements();
        let chunk = TANGENT_CHUNK.min(n).max(1);
        // Taken out of the thread's cell for the call (a nested call, from
        // a job that rayon runs on this thread meanwhile, starts a new one).
        let mut work = TANGENT_WORK.take();
        let u = {
            let TangentWork { ke, fe, energy } = &mut work;
            // Sized on the first call: no allocation per tangent after it.
            ke.resize(chunk * NE * NE, 0.0);
            fe.resize(chunk, [0.0; NE]);
            energy.resize(chunk, 0.0);
            let mut u = 0.0;
            for start in (0..n).step_by(chunk) {
                let len = chunk.min(n - start);
                ke[..len * NE * NE]
                    .par_chunks_mut(NE * NE)
                    .zip(fe[..len].par_iter_mut())
                    .zip(energy[..len].par_iter_mut())
                    .enumerate()
                    .for_each(|(i, ((ke, fe), energy))| {
                        let mut qe = [0.0; NE];
                        self.mesh.gather(start + i, q, &mut qe);
                        let ke: &mut [f64; NE * NE] = ke.try_into().expect("48 x 48");
                        *energy = self.formulation.tangent(&qe, fe, ke);
                    });
                for i in 0..len {
                    let e = start + i;
                    u += energy[i];
                    for (v, &d) in fe[i].iter().zip(self.mesh.element_dofs(e).iter()) {
                        f[d] += v;
                    }
                    k.add_element(e, &ke[i * NE * NE..(i + 1) * NE * NE], 1.0);
                }
            }
            u
        };
        TANGENT_WORK.set(work);
        u
    }

    /// External force at factor 1 and full displacement `u` (full vector,
    /// into `f`).
    pub fn external_force(&self, u: &[f64], f: &mut [f64]) {
        self.loads.force(&self.mesh, &self.q_ref, u, f);
    }

    /// Add `-factor * d f_ext / du` of the follower loads to `k`.
    pub fn subtract_load_tangent(&self, u: &[f64], factor: f64, k: &mut SparseTangent) {
        self.loads.follower_tangents(&self.mesh, &self.q_ref, u, |e, _, ke| {
            if let Some(ke) = ke {
                k.add_element(e, ke, -factor);
            }
        });
    }

    /// The constant mass matrix over the free coordinates (same pattern as
    /// the tangent).
    pub fn mass_matrix(&self) -> SparseTangent {
        let mut m = self.new_tangent();
        let me = mass::element_mass(&self.mesh, self.material.areal_density());
        for e in 0..self.mesh.n_elements() {
            m.add_element(e, &me, 1.0);
        }
        m
    }

    /// Kelvin–Voigt rate force `sum_e L_e^T f_rate,e(u_e, v_e)` (full, into
    /// `f`; multiply by the damping coefficient `beta` for the damping force).
    pub fn rate_force(&self, u: &[f64], v: &[f64], f: &mut [f64]) {
        f.fill(0.0);
        let (mut ue, mut ve, mut fe) = ([0.0; NE], [0.0; NE], [0.0; NE]);
        for e in 0..self.mesh.n_elements() {
            self.mesh.gather(e, u, &mut ue);
            self.mesh.gather(e, v, &mut ve);
            self.formulation.rate_force(&ue, &ve, &mut fe);
            for (x, &d) in fe.iter().zip(self.mesh.element_dofs(e).iter()) {
                f[d] += x;
            }
        }
    }

    /// A fresh tangent with this model's pattern.
    pub fn new_tangent(&self) -> SparseTangent {
        SparseTangent::new(&self.mesh, &self.dofs)
    }
}
