//! The model: mesh, element, formulation, supports and loads, seen by the
//! solvers through a small interface (elastic force and tangent, external
//! force and tangent, energies).

pub mod assembly;
pub mod body;
pub mod forces;
pub mod joint;
pub mod loads;
pub mod mass;
pub mod multibody;
pub mod range;
pub mod spring;
pub mod supports;
pub mod system;
pub mod table;

pub use assembly::SparseTangent;
pub use forces::ForceProducer;
pub use loads::{Load, LoadSet};
pub use multibody::Multibody;
pub use supports::{DofMap, Slot, Support};
pub use system::System;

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
/// energy of each block, for each plate.
#[derive(Clone, Debug)]
pub struct ForceWork {
    plates: Vec<PlateWork>,
}

/// [`ForceWork`] of one plate.
#[derive(Clone, Debug)]
struct PlateWork {
    ue: Vec<[f64; NE]>,
    fe: Vec<[f64; NE]>,
    energy: Vec<f64>,
}

impl ForceWork {
    /// Work arrays for `model`.
    pub fn new(model: &Model) -> Self {
        let plates = model
            .plates
            .iter()
            .map(|p| {
                let n = p.mesh.n_elements();
                PlateWork { ue: vec![[0.0; NE]; n], fe: vec![[0.0; NE]; n], energy: vec![0.0; n.div_ceil(BLOCK)] }
            })
            .collect();
        Self { plates }
    }
}

/// One plate of a model (MULTIBODY.md `[[plate]]`): its mesh, material,
/// elastic model, supports and loads. The model numbers the plates'
/// coordinates and elements side by side, in file order.
#[derive(Debug)]
pub struct Plate {
    /// Its name (`"plate"` for a file's single `[plate]`).
    pub name: String,
    /// The structured mesh and its reference placement.
    pub mesh: Mesh,
    /// Material and thickness.
    pub material: Material,
    /// The elastic model shared by its elements.
    pub formulation: Box<dyn Formulation>,
    /// Its supports, as given.
    pub supports: Vec<Support>,
    /// Its free / prescribed split, in its own numbering.
    pub dofs: DofMap,
    /// Its loads.
    pub loads: LoadSet,
    /// Its coordinates among the model's full ones.
    pub coords: std::ops::Range<usize>,
    /// Its free coordinates among the model's.
    pub free: std::ops::Range<usize>,
    /// Its elements in the model's numbering.
    pub elements: std::ops::Range<usize>,
}

impl Plate {
    /// A plate; its place in a model is set by [`Model::from_plates`].
    pub fn new(
        name: &str,
        mesh: Mesh,
        material: Material,
        formulation: Box<dyn Formulation>,
        supports: Vec<Support>,
        loads: &[Load],
    ) -> Self {
        let dofs = DofMap::new(&mesh, &supports);
        let loads = LoadSet::new(&mesh, material.areal_density(), loads);
        let (nc, nf, ne) = (mesh.n_coords(), dofs.n_free(), mesh.n_elements());
        Self {
            name: name.to_string(),
            mesh,
            material,
            formulation,
            supports,
            dofs,
            loads,
            coords: 0..nc,
            free: 0..nf,
            elements: 0..ne,
        }
    }

    /// Model coordinate indices of its element `e`.
    pub fn element_dofs(&self, e: usize) -> [usize; NE] {
        self.mesh.element_dofs(e).map(|d| self.coords.start + d)
    }

    /// Its part of a model's full vector.
    pub fn part<'v>(&self, full: &'v [f64]) -> &'v [f64] {
        &full[self.coords.clone()]
    }

    /// Position, slopes and curvatures of its material point `(X, Y)` in
    /// the model's full configuration `q`; `None` off the plate.
    pub fn field(&self, q: &[f64], x: f64, y: f64) -> Option<crate::element::Field> {
        self.mesh.field(self.part(q), x, y)
    }
}

/// A model ready to be solved: plates, rigid bodies and joints.
#[derive(Debug)]
pub struct Model {
    /// The plates, in file order (a file of bodies alone holds one stand-in
    /// plate with no free coordinate).
    pub plates: Vec<Plate>,
    /// Free / prescribed split of all plates' coordinates, side by side.
    pub dofs: DofMap,
    /// Reference coordinates (full, all plates).
    pub q_ref: Vec<f64>,
    /// Rigid bodies and joints (none for a plate alone).
    pub multibody: Multibody,
    /// The forces added to the plates' and the multibody system's
    /// ([`Model::add_producer`]; none from a scenario file).
    pub producers: Vec<Box<dyn ForceProducer>>,
}

/// A point of the system, as a spring's end or a sensor names it
/// (MULTIBODY.md).
#[derive(Clone, Debug, PartialEq)]
pub enum Anchor {
    /// Body `index`'s point with body coordinates `point` \[m\].
    Body(usize, crate::math::Vec3),
    /// Plate `index`'s material point `(X, Y)` \[m\].
    PlatePoint(usize, f64, f64),
    /// A ground point \[m\].
    Ground(crate::math::Vec3),
}

impl Model {
    /// A model of one plate named `"plate"`.
    pub fn new(
        mesh: Mesh,
        material: Material,
        formulation: Box<dyn Formulation>,
        supports: Vec<Support>,
        loads: &[Load],
    ) -> Self {
        Self::from_plates(vec![Plate::new("plate", mesh, material, formulation, supports, loads)])
    }

    /// A model of `plates`, numbered side by side in the given order.
    pub fn from_plates(mut plates: Vec<Plate>) -> Self {
        let (mut nc, mut nf, mut ne) = (0, 0, 0);
        let mut q_ref = Vec::new();
        for p in &mut plates {
            p.coords = nc..nc + p.mesh.n_coords();
            p.free = nf..nf + p.dofs.n_free();
            p.elements = ne..ne + p.mesh.n_elements();
            (nc, nf, ne) = (p.coords.end, p.free.end, p.elements.end);
            q_ref.extend(p.mesh.reference_coordinates());
        }
        let dofs = DofMap::concat(plates.iter().map(|p| &p.dofs));
        Self { plates, dofs, q_ref, multibody: Multibody::default(), producers: Vec::new() }
    }

    /// Add a force on the system's unknowns ([`forces`]): the solvers
    /// evaluate it beside the plates' and the multibody system's forces,
    /// and the model takes their general path (the saddle point, with or
    /// without constraint rows).
    pub fn add_producer(&mut self, producer: Box<dyn ForceProducer>) {
        self.producers.push(producer);
    }

    /// `true` if the plates' own structured path is the whole system: no
    /// body, joint or spring and no added force ([`Model::add_producer`]).
    pub fn plates_alone(&self) -> bool {
        self.multibody.is_empty() && self.producers.is_empty()
    }

    /// The plate named `name`, by index.
    pub fn plate_index(&self, name: &str) -> Option<usize> {
        self.plates.iter().position(|p| p.name == name)
    }

    /// Where the system's coordinates are (plates, then bodies).
    pub fn layout(&self) -> joint::Layout<'_> {
        joint::Layout { plates: &self.plates, dofs: &self.dofs, q_ref: &self.q_ref }
    }

    /// The system's absolute coordinates at the reference, `z0`, with the
    /// map `z = z0 + x` ([`joint::Reference`]).
    pub fn reference(&self) -> joint::Reference {
        joint::Reference(joint::reference(&self.layout(), &self.multibody.bodies))
    }

    /// Number of the system's coordinates: the plates' free ones and 12 per body.
    pub fn n_system(&self) -> usize {
        self.n_free() + body::BODY_COORDS * self.multibody.bodies.len()
    }

    /// Number of the plates' coordinates (full, all plates).
    pub fn n_coords(&self) -> usize {
        self.q_ref.len()
    }

    /// The longest side of any plate \[m\]: the model's length scale.
    pub fn length_scale(&self) -> f64 {
        self.plates.iter().map(|p| p.mesh.lx.max(p.mesh.ly)).fold(0.0, f64::max)
    }

    /// `true` if some plate's load follows the deformation.
    pub fn has_followers(&self) -> bool {
        self.plates.iter().any(|p| p.loads.has_followers())
    }

    /// Work potential of all plates' dead loads at full displacement `u` \[J\].
    pub fn dead_potential(&self, u: &[f64]) -> f64 {
        self.plates.iter().map(|p| p.loads.dead_potential(p.part(u))).sum()
    }

    /// Power of the follower loads, `v . (f_ext - f_dead)` over the free
    /// coordinates \[W\], for the full external force `f_ext` and the free
    /// velocities `v`.
    pub fn follower_power(&self, f_ext: &[f64], v: &[f64]) -> f64 {
        let plates = self.plates.iter().filter(|p| p.loads.has_followers());
        plates
            .map(|p| {
                let f = p.part(f_ext);
                p.dofs
                    .free
                    .iter()
                    .zip(&v[p.free.clone()])
                    .map(|(&d, vi)| vi * (f[d] - p.loads.constant[d]))
                    .sum::<f64>()
            })
            .sum()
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
        let mut q = vec![0.0; self.n_coords()];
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
        let mut out = vec![0.0; self.n_coords()];
        for (&d, vi) in self.dofs.free.iter().zip(v) {
            out[d] = *vi;
        }
        out
    }

    /// Absolute coordinates `q_ref + u` of a full displacement `u`.
    pub fn positions(&self, u: &[f64]) -> Vec<f64> {
        self.q_ref.iter().zip(u).map(|(a, b)| a + b).collect()
    }

    /// The elements of all plates in the model's numbering, each with its
    /// plate and its number there.
    fn elements(&self) -> impl Iterator<Item = (&Plate, usize)> {
        self.plates.iter().flat_map(|p| (0..p.mesh.n_elements()).map(move |e| (p, e)))
    }

    /// Total elastic energy \[J\] at full displacement `q`.
    pub fn elastic_energy(&self, q: &[f64]) -> f64 {
        let mut qe = [0.0; NE];
        self.elements()
            .map(|(p, e)| {
                p.mesh.gather(e, p.part(q), &mut qe);
                p.formulation.energy(&qe)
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
    /// Plate by plate, the elements are taken in fixed blocks of [`BLOCK`]
    /// (rayon runs the blocks in parallel): each block gathers its
    /// displacements, calls [`Formulation::force_block`] and keeps the
    /// element forces. Then every node sums the forces of its (at most
    /// four) elements in a fixed order, and the block energies are added in
    /// block order. No step depends on how the blocks were spread over
    /// threads, so the result has the same bits for any number of threads.
    pub fn elastic_force_with(&self, q: &[f64], f: &mut [f64], work: &mut ForceWork) -> f64 {
        use rayon::prelude::*;
        let mut total = 0.0;
        for (p, w) in self.plates.iter().zip(&mut work.plates) {
            let (mesh, q, f) = (&p.mesh, p.part(q), &mut f[p.coords.clone()]);
            let blocks = w.ue.par_chunks_mut(BLOCK).zip(w.fe.par_chunks_mut(BLOCK)).zip(w.energy.par_iter_mut());
            blocks.enumerate().for_each(|(b, ((ue, fe), energy))| {
                for (k, u) in ue.iter_mut().enumerate() {
                    mesh.gather(b * BLOCK + k, q, u);
                }
                *energy = p.formulation.force_block(ue, fe);
            });
            let fe = &w.fe;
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
            total += w.energy.iter().sum::<f64>();
        }
        total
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
        // Taken out of the thread's cell for the call (a nested call, from
        // a job that rayon runs on this thread meanwhile, starts a new one).
        let mut work = TANGENT_WORK.take();
        let mut u = 0.0;
        for p in &self.plates {
            let n = p.mesh.n_elements();
            let chunk = TANGENT_CHUNK.min(n).max(1);
            let TangentWork { ke, fe, energy } = &mut work;
            // Sized on the first call: no allocation per tangent after it.
            if ke.len() < chunk * NE * NE {
                ke.resize(chunk * NE * NE, 0.0);
                fe.resize(chunk, [0.0; NE]);
                energy.resize(chunk, 0.0);
            }
            for start in (0..n).step_by(chunk) {
                let len = chunk.min(n - start);
                ke[..len * NE * NE]
                    .par_chunks_mut(NE * NE)
                    .zip(fe[..len].par_iter_mut())
                    .zip(energy[..len].par_iter_mut())
                    .enumerate()
                    .for_each(|(i, ((ke, fe), energy))| {
                        let mut qe = [0.0; NE];
                        p.mesh.gather(start + i, p.part(q), &mut qe);
                        let ke: &mut [f64; NE * NE] = ke.try_into().expect("48 x 48");
                        *energy = p.formulation.tangent(&qe, fe, ke);
                    });
                for i in 0..len {
                    let e = start + i;
                    u += energy[i];
                    for (v, &d) in fe[i].iter().zip(p.element_dofs(e).iter()) {
                        f[d] += v;
                    }
                    k.add_element(p.elements.start + e, &ke[i * NE * NE..(i + 1) * NE * NE], 1.0);
                }
            }
        }
        TANGENT_WORK.set(work);
        u
    }

    /// External force at factor 1 and full displacement `u` (full vector,
    /// into `f`).
    pub fn external_force(&self, u: &[f64], f: &mut [f64]) {
        for p in &self.plates {
            p.loads.force(&p.mesh, p.part(&self.q_ref), p.part(u), &mut f[p.coords.clone()]);
        }
    }

    /// Add `-factor * d f_ext / du` of the follower loads to `k`.
    pub fn subtract_load_tangent(&self, u: &[f64], factor: f64, k: &mut SparseTangent) {
        for p in &self.plates {
            p.loads.follower_tangents(&p.mesh, p.part(&self.q_ref), p.part(u), |e, _, ke| {
                if let Some(ke) = ke {
                    k.add_element(p.elements.start + e, ke, -factor);
                }
            });
        }
    }

    /// The constant mass matrix over the free coordinates (same pattern as
    /// the tangent).
    pub fn mass_matrix(&self) -> SparseTangent {
        let mut m = self.new_tangent();
        for p in &self.plates {
            let me = mass::element_mass(&p.mesh, p.material.areal_density());
            for e in p.elements.clone() {
                m.add_element(e, &me, 1.0);
            }
        }
        m
    }

    /// Kelvin–Voigt rate force `sum_e L_e^T f_rate,e(u_e, v_e)` (full, into
    /// `f`; multiply by the damping coefficient `beta` for the damping force).
    pub fn rate_force(&self, u: &[f64], v: &[f64], f: &mut [f64]) {
        f.fill(0.0);
        let (mut ue, mut ve, mut fe) = ([0.0; NE], [0.0; NE], [0.0; NE]);
        for (p, e) in self.elements() {
            p.mesh.gather(e, p.part(u), &mut ue);
            p.mesh.gather(e, p.part(v), &mut ve);
            p.formulation.rate_force(&ue, &ve, &mut fe);
            for (x, &d) in fe.iter().zip(p.element_dofs(e).iter()) {
                f[d] += x;
            }
        }
    }

    /// A fresh tangent with this model's pattern.
    pub fn new_tangent(&self) -> SparseTangent {
        SparseTangent::new(&self.plates, &self.dofs)
    }
}

/// Fixtures of the model's unit tests.
#[cfg(test)]
pub(crate) mod testing {
    use super::*;

    /// A model of one local-cauchy steel plate (h = 0.01 m) on `mesh`.
    pub(crate) fn steel_plate(mesh: Mesh, supports: Vec<Support>) -> Model {
        let m = Material { youngs_modulus: 2.1e11, poisson_ratio: 0.3, density: 7850.0, thickness: 0.01 };
        let axes = (mesh.placement.e1, mesh.placement.e2);
        let f = crate::formulation::FormulationKind::LocalCauchy.build(mesh.element(), &m, 5, axes);
        Model::new(mesh, m, f, supports, &[])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formulation::FormulationKind;
    use crate::mesh::{Edge, Placement};

    /// Two plates of different meshes, materials and formulations, side by
    /// side, the first hinged at x0.
    fn two_plates() -> Model {
        let plate = |name: &str, mesh: Mesh, kind: FormulationKind, e: f64, supports: Vec<Support>| {
            let m = Material { youngs_modulus: e, poisson_ratio: 0.3, density: 2700.0, thickness: 0.002 };
            let f = kind.build(mesh.element(), &m, 5, (mesh.placement.e1, mesh.placement.e2));
            Plate::new(name, mesh, m, f, supports, &[Load::Gravity([0.0, 0.0, -9.81])])
        };
        let second = Placement::new([1.0, 0.0, 0.0], [-0.9, 0.0, 0.3], [0.0, 1.0, 0.0]).expect("axes");
        Model::from_plates(vec![
            plate(
                "a",
                Mesh::new(1.0, 0.5, 3, 2, Placement::identity()),
                FormulationKind::LocalCauchy,
                7e10,
                vec![Support::Hinged(Edge::X0)],
            ),
            plate("b", Mesh::new(0.6, 0.5, 2, 3, second), FormulationKind::Continuum, 2e9, vec![]),
        ])
    }

    #[test]
    fn plates_are_numbered_side_by_side() {
        let m = two_plates();
        let (a, b) = (&m.plates[0], &m.plates[1]);
        assert_eq!((a.coords.clone(), b.coords.clone()), (0..144, 144..288));
        assert_eq!(a.free.end, b.free.start);
        assert_eq!(b.free.end, m.n_free());
        assert_eq!((a.elements.clone(), b.elements.clone()), (0..6, 6..12));
        // Plate b's reference coordinates and free coordinates are its own, shifted.
        assert_eq!(b.part(&m.q_ref), &b.mesh.reference_coordinates()[..]);
        for (k, &d) in b.dofs.free.iter().enumerate() {
            assert_eq!(m.dofs.free[b.free.start + k], b.coords.start + d);
        }
    }

    #[test]
    fn the_tangent_of_several_plates_is_the_derivative_of_their_force() {
        let m = two_plates();
        let n = m.n_free();
        let x: Vec<f64> = (0..n).map(|i| 1e-3 * ((i as f64) * 0.71).sin()).collect();
        let u = m.expand(&x);
        let (mut f, mut k) = (vec![0.0; m.n_coords()], m.new_tangent());
        m.elastic_tangent(&u, &mut f, &mut k);
        let mut f0 = vec![0.0; m.n_coords()];
        let energy = m.elastic_force(&u, &mut f0);
        assert!((energy - m.elastic_energy(&u)).abs() <= 1e-12 * energy.abs());
        assert!(f.iter().zip(&f0).all(|(a, b)| (a - b).abs() <= 1e-9 * b.abs().max(1.0)));
        // K e_j against central differences of the force, column by column.
        let mut worst = 0.0f64;
        let scale = f0.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for j in (0..n).step_by(7) {
            let h = 1e-7;
            let mut e = vec![0.0; n];
            e[j] = 1.0;
            let mut kj = vec![0.0; n];
            k.mul_vec(&e, &mut kj);
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[j] += h;
            xm[j] -= h;
            let (mut fp, mut fm) = (vec![0.0; m.n_coords()], vec![0.0; m.n_coords()]);
            m.elastic_force(&m.expand(&xp), &mut fp);
            m.elastic_force(&m.expand(&xm), &mut fm);
            for (i, &d) in m.dofs.free.iter().enumerate() {
                worst = worst.max((kj[i] - (fp[d] - fm[d]) / (2.0 * h)).abs());
            }
        }
        println!("tangent: worst {worst:e}, force scale {scale:e}");
        assert!(worst < 1e-5 * scale / 1e-3, "tangent off by {worst} (force scale {scale})");
        // The mass: plate b (free) translated along z carries rho h A.
        let mass = m.mass_matrix();
        let b = &m.plates[1];
        let ones: Vec<f64> =
            (0..n).map(|i| if b.free.contains(&i) && m.dofs.free[i] % 12 == 2 { 1.0 } else { 0.0 }).collect();
        let mut y = vec![0.0; n];
        mass.mul_vec(&ones, &mut y);
        let total: f64 = ones.iter().zip(&y).map(|(a, b)| a * b).sum();
        assert!((total - 2700.0 * 0.002 * 0.3).abs() < 1e-12, "{total}");
    }
}
