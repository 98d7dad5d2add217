//! The system the time integrators see: the model through its interface
//! (constant mass, forces, tangent, energies), with damping, the
//! constraints of bodies and joints, and the estimate of the highest
//! frequency. What the integrators share besides is in
//! [`crate::solver::integration`] (re-exported here).
//!
//! Equations of motion on the free coordinates `x` (displacements from the
//! reference; supports eliminated, FORMULATION.md §5):
//!
//! ```text
//! M x'' = r(x, x'),    r = f_ext(x) - f_el(x) - alpha M x' - beta f_rate(x, x')
//! ```
//!
//! with `alpha` the mass-proportional damping [1/s] and `beta` the
//! Kelvin–Voigt coefficient \[s\] on the strain and curvature rates. Neither
//! damps a rigid motion: the Kelvin–Voigt force vanishes for rigid
//! velocities, and the mass-proportional force acts on the velocity less
//! its rigid part, `alpha M (v - P v)`, with `P` the `M`-orthogonal
//! projection onto the six rigid velocity fields of the plate in its current
//! configuration (translations, and rotations about the centre of mass).

use super::linear::{cholesky, Factor, LinearError};
use crate::mesh::COORDS_PER_NODE;
use crate::model::mass::KroneckerMass;
use crate::model::{self, ForceWork, Model, SparseTangent};
use crate::solver::constraints::{ConstraintError, Constraints, Driven};
pub use crate::solver::integration::{
    schedule, Damping, DynamicError, DynamicOptions, DynamicStats, Energies, EnergyMonitor, Integrator, Observer,
    Timings, DEFAULT_ERROR_TOLERANCE,
};

/// How `M` and `M^-1` are applied.
enum MassOperator {
    /// Banded 1-D products and solves (structured supports), O(N): one per
    /// plate, on its range of the free coordinates.
    Kronecker(Vec<(std::ops::Range<usize>, KroneckerMass)>),
    /// The sparse matrix and its Cholesky factor (any supports).
    Sparse {
        /// `M` over the free coordinates.
        matrix: Box<SparseTangent>,
        /// Its factor.
        factor: Box<Factor>,
    },
    /// No free plate coordinate (a file of bodies alone).
    Empty,
}

/// The reduced system with its work arrays.
pub struct System<'a> {
    /// The model.
    pub model: &'a Model,
    /// Damping coefficients.
    pub damping: Damping,
    mass: MassOperator,
    u: Vec<f64>,
    v: Vec<f64>,
    f_el: Vec<f64>,
    f_ext: Vec<f64>,
    f_rate: Vec<f64>,
    work: ForceWork,
    /// Mass matrix over all coordinates and the rigid fields (for the
    /// projection of the mass-proportional damping), built only when that
    /// damping is on.
    rigid: Option<RigidProjection>,
    /// Work arrays and warm start of the power iteration for `omega_max`.
    power: PowerIteration,
    /// Largest `|f_el|`, `|f_ext|` over the free coordinates at the last
    /// force evaluation: the force scale of residual tests.
    pub force_scale: f64,
    /// The model's unknowns, reference and constraint equations.
    pub system: model::System<'a>,
    /// The bodies' orthonormality and the joints, with their projections
    /// (no equations for plates alone: every projection then leaves the
    /// state as it is).
    pub constraints: Constraints,
    /// The time of the last force evaluation [s].
    time: f64,
    /// The step's starting state, for the position projection.
    x_start: Vec<f64>,
    /// Absolute coordinates and a gradient, for the springs.
    z: Vec<f64>,
    grad: Vec<(usize, f64)>,
}

/// The full mass operator and the six rigid velocity fields, for
/// `alpha M (v - P v)`.
struct RigidProjection {
    mass: KroneckerMass,
    ones: Vec<f64>,
    phi: [Vec<f64>; 6],
    mphi: [Vec<f64>; 6],
}

/// Warm-started power iteration on `M^-1 K` with its work arrays.
struct PowerIteration {
    y: Vec<f64>,
    r0: Vec<f64>,
    xp: Vec<f64>,
    ky: Vec<f64>,
    my: Vec<f64>,
}

/// What one force evaluation returns besides the force.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ForceInfo {
    /// Elastic energy \[J\].
    pub elastic: f64,
    /// Power dissipated by damping, `v . f_damp` \[W\].
    pub damping_power: f64,
    /// Power of the follower loads, `v . f_follower` \[W\].
    pub load_power: f64,
}

impl<'a> System<'a> {
    /// Prepare the mass operator of `model`: the O(N) Kronecker form where
    /// the supports allow it (free, hinged and clamped edges), the sparse
    /// matrix and its Cholesky factor otherwise.
    pub fn new(model: &'a Model, damping: Damping) -> Result<Self, DynamicError> {
        // Each plate's Kronecker form, if every plate has one.
        let kronecker = || -> Option<Vec<_>> {
            let plates = model.plates.iter().filter(|p| !p.free.is_empty());
            plates
                .map(|p| Some((p.free.clone(), KroneckerMass::new(&p.mesh, &p.dofs, p.material.areal_density())?)))
                .collect()
        };
        let mass = match (model.n_free() > 0).then(kronecker) {
            None => MassOperator::Empty,
            Some(Some(k)) => MassOperator::Kronecker(k),
            Some(None) => {
                let matrix = model.mass_matrix();
                let factor = cholesky(&matrix).map_err(DynamicError::Mass)?;
                MassOperator::Sparse { matrix: Box::new(matrix), factor: Box::new(factor) }
            }
        };
        let n = model.n_coords();
        let nf = model.n_free();
        let z = || vec![0.0; n];
        if damping.mass > 0.0 && model.plates.len() > 1 {
            return Err(DynamicError::Options(
                "mass-proportional damping (damping_mass) takes one plate; with several, use damping_stiffness".into(),
            ));
        }
        let rigid = (damping.mass > 0.0).then(|| {
            let plate = &model.plates[0];
            let all = crate::model::DofMap::new(&plate.mesh, &[]);
            let rho_h = plate.material.areal_density();
            let mass = KroneckerMass::new(&plate.mesh, &all, rho_h).expect("a free mesh keeps the Kronecker form");
            let mut ones = z();
            for k in 0..n / COORDS_PER_NODE {
                ones[COORDS_PER_NODE * k] = 1.0;
            }
            RigidProjection { mass, ones, phi: std::array::from_fn(|_| z()), mphi: std::array::from_fn(|_| z()) }
        });
        let ns = model.n_system();
        let zf = || vec![0.0; ns];
        let system = model::System::new(model);
        let driven = model
            .multibody
            .joints
            .iter()
            .zip(system.joint_ranges())
            .filter(|(j, _)| j.drive.is_some())
            .map(|(j, r)| Driven { index: r.end - 1, joint: j.clone() })
            .collect();
        let constraints =
            Constraints::new(system.equations().to_vec(), system.reference().0.clone(), nf).with_drives(driven);
        Ok(Self {
            model,
            damping,
            mass,
            u: z(),
            v: z(),
            f_el: z(),
            f_ext: z(),
            f_rate: z(),
            work: ForceWork::new(model),
            rigid,
            power: PowerIteration {
                y: (0..ns).map(|i| 1.0 + 0.5 * ((i as f64) * 0.618).sin()).collect(),
                r0: zf(),
                xp: zf(),
                ky: zf(),
                my: zf(),
            },
            force_scale: 0.0,
            system,
            constraints,
            time: 0.0,
            x_start: Vec::new(),
            z: Vec::new(),
            grad: Vec::new(),
        })
    }

    /// Number of unknowns ([`model::System::n`]).
    pub fn n(&self) -> usize {
        self.system.n()
    }

    /// The free force `r(t, x, v)` into `out`, with the elastic energy at
    /// `x` and the powers of damping and of the follower loads (the body
    /// loads' among them). Only body loads with a table depend on `t` \[s\].
    pub fn force(&mut self, t: f64, x: &[f64], v: &[f64], out: &mut [f64]) -> ForceInfo {
        self.time = t;
        let mut info = self.plate_force(x, v, out);
        let (z, grad) = (&mut self.z, &mut self.grad);
        if let Some(power) = self.system.forces(t, 1.0, x, v, out, z, grad) {
            info.damping_power += power.dissipated;
            info.load_power += power.applied;
        }
        info
    }

    /// The plates' share of [`System::force`] (their first `nf` entries).
    fn plate_force(&mut self, x: &[f64], v: &[f64], out: &mut [f64]) -> ForceInfo {
        let m = self.model;
        let nf = self.system.n_plates();
        let (x, v, out) = (&x[..nf], &v[..nf], &mut out[..nf]);
        m.dofs.expand(x, &mut self.u);
        let elastic = m.elastic_force_with(&self.u, &mut self.f_el, &mut self.work);
        m.external_force(&self.u, &mut self.f_ext);
        let mut info = ForceInfo { elastic, ..Default::default() };
        let mut scale = 0.0f64;
        for (o, &d) in out.iter_mut().zip(&m.dofs.free) {
            *o = self.f_ext[d] - self.f_el[d];
            scale = scale.max(self.f_ext[d].abs()).max(self.f_el[d].abs());
        }
        info.load_power = m.follower_power(&self.f_ext, v);
        self.force_scale = scale;
        if self.damping.stiffness > 0.0 || self.damping.mass > 0.0 {
            self.v.fill(0.0);
            for (&d, vi) in m.dofs.free.iter().zip(v) {
                self.v[d] = *vi;
            }
        }
        if self.damping.stiffness > 0.0 {
            m.rate_force(&self.u, &self.v, &mut self.f_rate);
            for ((o, &d), vi) in out.iter_mut().zip(&m.dofs.free).zip(v) {
                let fd = self.damping.stiffness * self.f_rate[d];
                *o -= fd;
                info.damping_power += vi * fd;
            }
        }
        if self.damping.mass > 0.0 {
            self.deformation_velocity();
            let rigid = self.rigid.as_mut().expect("built with mass damping");
            rigid.mass.mul(&self.v, &mut self.f_rate);
            for ((o, &d), vi) in out.iter_mut().zip(&m.dofs.free).zip(v) {
                let fd = self.damping.mass * self.f_rate[d];
                *o -= fd;
                info.damping_power += vi * fd;
            }
        }
        info
    }

    /// Replace the full velocity `self.v` by its deformation part
    /// `v - P v` (`P`: `M`-orthogonal projection onto the rigid velocity
    /// fields at the configuration `self.u`).
    fn deformation_velocity(&mut self) {
        let m = self.model;
        let RigidProjection { mass, ones, phi, mphi } = self.rigid.as_mut().expect("built with mass damping");
        let n = self.u.len();
        let q = |i: usize| m.q_ref[i] + self.u[i];
        // Centre of mass (value slots carry the positions).
        let nodes = n / COORDS_PER_NODE;
        let mut c = [0.0; 3];
        let mut w = 0.0;
        mass.mul(ones, &mut self.f_rate);
        for k in 0..nodes {
            let mk = self.f_rate[COORDS_PER_NODE * k];
            w += mk;
            for i in 0..3 {
                c[i] += mk * q(COORDS_PER_NODE * k + i);
            }
        }
        for ci in &mut c {
            *ci /= w;
        }
        // The six rigid fields.
        for p in phi.iter_mut() {
            p.fill(0.0);
        }
        for k in 0..nodes {
            for slot in 0..4 {
                let b = COORDS_PER_NODE * k + 3 * slot;
                let r = if slot == 0 {
                    [q(b) - c[0], q(b + 1) - c[1], q(b + 2) - c[2]]
                } else {
                    [q(b), q(b + 1), q(b + 2)]
                };
                for axis in 0..3 {
                    if slot == 0 {
                        phi[axis][b + axis] = 1.0;
                    }
                    let mut e = [0.0; 3];
                    e[axis] = 1.0;
                    let s = crate::math::cross(&e, &r);
                    phi[3 + axis][b..b + 3].copy_from_slice(&s);
                }
            }
        }
        for (p, mp) in phi.iter().zip(mphi.iter_mut()) {
            mass.mul(p, mp);
        }
        let mut g = [[0.0; 7]; 6];
        for i in 0..6 {
            for j in 0..6 {
                g[i][j] = dot(&phi[j], &mphi[i]);
            }
            g[i][6] = dot(&self.v, &mphi[i]);
        }
        let coef = solve6(g);
        for (p, ci) in phi.iter().zip(coef) {
            for (vi, pi) in self.v.iter_mut().zip(p) {
                *vi -= ci * pi;
            }
        }
    }

    /// `M^-1 b` in place.
    pub fn solve_mass(&mut self, b: &mut [f64]) -> Result<(), LinearError> {
        let nf = self.system.n_plates();
        for (k, body) in self.model.multibody.bodies.iter().enumerate() {
            body.solve_mass(&mut b[self.system.body(k)]);
        }
        let b = &mut b[..nf];
        match &mut self.mass {
            MassOperator::Kronecker(parts) => {
                for (r, k) in parts {
                    k.solve(&mut b[r.clone()]);
                }
                if b.iter().all(|v| v.is_finite()) {
                    Ok(())
                } else {
                    Err(LinearError::NotFinite)
                }
            }
            MassOperator::Sparse { factor, .. } => factor.solve(b),
            MassOperator::Empty => Ok(()),
        }
    }

    /// `M^-1 b` in place, the plate's part only if `plate` (else it must be
    /// zero and stays so).
    fn solve_mass_part(&mut self, b: &mut [f64], plate: bool) -> Result<(), LinearError> {
        if plate {
            return self.solve_mass(b);
        }
        for (k, body) in self.model.multibody.bodies.iter().enumerate() {
            body.solve_mass(&mut b[self.system.body(k)]);
        }
        Ok(())
    }

    /// `y = M x` over the free coordinates.
    pub fn mul_mass(&mut self, x: &[f64], y: &mut [f64]) {
        let nf = self.system.n_plates();
        for (k, body) in self.model.multibody.bodies.iter().enumerate() {
            let r = self.system.body(k);
            body.mul_mass(&x[r.clone()], &mut y[r]);
        }
        let (x, y) = (&x[..nf], &mut y[..nf]);
        match &mut self.mass {
            MassOperator::Kronecker(parts) => {
                for (r, k) in parts {
                    k.mul(&x[r.clone()], &mut y[r.clone()]);
                }
            }
            MassOperator::Sparse { matrix, .. } => matrix.mul_vec(x, y),
            MassOperator::Empty => {}
        }
    }

    /// The warm start of the power iteration of [`System::omega_max`].
    pub fn power_vector(&self) -> &[f64] {
        &self.power.y
    }

    /// Set the warm start of the power iteration (resuming a run).
    pub fn set_power_vector(&mut self, y: &[f64]) {
        self.power.y.copy_from_slice(y);
    }

    /// `true` if `M` is applied in the O(N) Kronecker form.
    pub fn kronecker_mass(&self) -> bool {
        matches!(self.mass, MassOperator::Kronecker(..))
    }

    /// Kinetic energy `1/2 v^T M v`.
    pub fn kinetic(&mut self, v: &[f64]) -> f64 {
        let mut mv = std::mem::take(&mut self.power.my);
        self.mul_mass(v, &mut mv);
        let k = 0.5 * dot(v, &mv);
        self.power.my = mv;
        k
    }

    /// Potential of the dead loads at `x`.
    pub fn potential(&mut self, x: &[f64]) -> f64 {
        let m = self.model;
        let nf = self.system.n_plates();
        self.model.dofs.expand(&x[..nf], &mut self.u);
        let bodies: f64 = m
            .multibody
            .bodies
            .iter()
            .enumerate()
            .map(|(k, b)| {
                let c: [f64; 3] = std::array::from_fn(|i| b.q0[i] + x[self.system.body(k).start + i]);
                -b.mass * crate::math::dot(&m.multibody.gravity, &c)
            })
            .sum();
        self.model.dead_potential(&self.u) + bodies + self.system.potential(x, &mut self.z)
    }

    /// RATTLE's position projection (see [`crate::solver::constraints`]):
    /// `x` drifted from the start kept by [`System::keep_start`] with the
    /// half-step velocities `v`, step `h` from time `t0`, onto the
    /// constraints at time `t1` (the step's end). Nothing without constraints.
    pub fn project_positions(
        &mut self,
        x: &mut [f64],
        v: &mut [f64],
        h: f64,
        t0: f64,
        t1: f64,
    ) -> Result<(), ConstraintError> {
        let mut c = std::mem::take(&mut self.constraints);
        let x0 = std::mem::take(&mut self.x_start);
        let out = c.project_positions(&x0, x, v, h, (t0, t1), &mut |b, plate| self.solve_mass_part(b, plate));
        self.x_start = x0;
        self.constraints = c;
        out
    }

    /// RATTLE's velocity projection at the step's end, time `t1`; the
    /// multipliers there become the constraints' `multipliers`. Nothing
    /// without constraints.
    pub fn project_velocities(&mut self, x: &[f64], v: &mut [f64], h: f64, t1: f64) -> Result<(), ConstraintError> {
        let mut c = std::mem::take(&mut self.constraints);
        c.set_time(t1);
        let out = c.project_velocities(x, v, h, &mut |b, plate| self.solve_mass_part(b, plate));
        self.constraints = c;
        out
    }

    /// The power the drives put in at `(x, v)` \[W\] (see
    /// [`Constraints::driver_power`]); 0 without drives.
    pub fn driver_power(&mut self, x: &[f64], v: &[f64]) -> f64 {
        self.constraints.driver_power(x, v)
    }

    /// Keep `x` as the start of a step (for [`System::project_positions`]).
    pub fn keep_start(&mut self, x: &[f64]) {
        if !self.constraints.is_empty() {
            self.x_start.clear();
            self.x_start.extend_from_slice(x);
        }
    }

    /// At `t = 0`, before the first force: check that the joints leave the
    /// system regular (an error names the joints that do not) and project
    /// the velocities onto them; returns the largest change [m/s or 1/s].
    pub fn start_velocities(&mut self, x: &[f64], v: &mut [f64]) -> Result<f64, ConstraintError> {
        if self.constraints.is_empty() {
            return Ok(0.0);
        }
        let mut c = std::mem::take(&mut self.constraints);
        let out = self.start_with(&mut c, x, v);
        self.constraints = c;
        out
    }

    /// The energy about to be exchanged from `(x, v)` at `t = 0` \[J\], the
    /// floor of the explicit step controller's energy scale
    /// (`solver::verlet`): the larger of the kinetic energy
    /// `tau^2 / 2 a . r` that the force at `t = tau` (an output interval)
    /// would give over `tau` (`a = M^-1 r`; a load table that starts at zero
    /// has its force there) and, with drives, the least kinetic energy
    /// `1/2 w^T M w` that turns each drive at its largest rate over
    /// `[0, t_end]` ([`crate::model::joint::DriveLaw::max_rate`]; `w`: `v`
    /// projected onto the joints at `t = 0` with those rates). A drive that
    /// spins a system up from rest exchanges little energy in the first
    /// interval, and the balance errors of the constraint projections would
    /// be measured against it. Call before the force at `t = 0`.
    pub fn energy_ahead(&mut self, tau: f64, t_end: f64, x: &[f64], v: &[f64]) -> Result<f64, ConstraintError> {
        let mut r = vec![0.0; x.len()];
        self.force(tau, x, v, &mut r);
        let mut a = r.clone();
        let forced = match self.solve_mass(&mut a) {
            Ok(()) => 0.5 * tau * tau * dot(&a, &r),
            Err(_) => 0.0,
        };
        if !self.constraints.has_drives() {
            return Ok(forced);
        }
        let mut c = std::mem::take(&mut self.constraints);
        let mut w = v.to_vec();
        let rate = |j: &crate::model::joint::Joint| j.spec.drive.as_ref().map_or(0.0, |d| d.max_rate(t_end));
        let out = c.velocities_at_rates(x, &mut w, &rate, &mut |b, plate| self.solve_mass_part(b, plate));
        self.constraints = c;
        out?;
        Ok(forced.max(self.kinetic(&w)))
    }

    /// At `t = 0`, after the first force: the multipliers from the
    /// unconstrained accelerations `a = M^-1 f`.
    pub fn start_multipliers(&mut self, x: &[f64], v: &[f64], a: &[f64]) -> Result<(), ConstraintError> {
        let mut c = std::mem::take(&mut self.constraints);
        let out = c.acceleration_multipliers(x, v, a, &mut |b, plate| self.solve_mass_part(b, plate));
        self.constraints = c;
        out
    }

    fn start_with(&mut self, c: &mut Constraints, x: &[f64], v: &mut [f64]) -> Result<f64, ConstraintError> {
        c.set_time(0.0);
        let dependent = c.dependent(x, &mut |b, plate| self.solve_mass_part(b, plate))?;
        if !dependent.is_empty() {
            let joints = self.system.joints_of(dependent.iter().copied());
            return Err(ConstraintError::Redundant { joints });
        }
        let before = v.to_vec();
        c.project_velocities(x, v, 1.0, &mut |b, plate| self.solve_mass_part(b, plate))?;
        Ok(v.iter().zip(&before).fold(0.0f64, |m, (p, q)| m.max((p - q).abs())))
    }

    /// Estimate the highest angular frequency `omega_max` [rad/s] of the
    /// linearization at `(x, v)` by `iterations` steps of power iteration on
    /// `M^-1 K`, warm-started from the previous call. The products `K y`
    /// are directional derivatives of the force,
    /// `K y ~ -(r(x + eps y, v) - r(x, v)) / eps`, both at the same
    /// velocity so that damping does not count as stiffness; no matrix is
    /// formed. Rayleigh quotients: a lower bound that converges from below.
    /// `None` if no estimate could be made.
    pub fn omega_max(&mut self, x: &[f64], v: &[f64], iterations: usize) -> Option<f64> {
        let mut p = std::mem::replace(
            &mut self.power,
            PowerIteration { y: Vec::new(), r0: Vec::new(), xp: Vec::new(), ky: Vec::new(), my: Vec::new() },
        );
        let lambda = self.power_iterations(&mut p, x, v, iterations);
        self.power = p;
        lambda.map(|l| l.max(0.0).sqrt())
    }

    fn power_iterations(&mut self, p: &mut PowerIteration, x: &[f64], v: &[f64], iterations: usize) -> Option<f64> {
        let t = self.time;
        self.force(t, x, v, &mut p.r0);
        let scale = x.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-3);
        let mut lambda = None;
        for _ in 0..iterations {
            let ymax = p.y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            if !(ymax > 0.0 && ymax.is_finite()) {
                break;
            }
            let eps = 1e-7 * scale / ymax;
            for ((xp, xi), yi) in p.xp.iter_mut().zip(x).zip(&p.y) {
                *xp = xi + eps * yi;
            }
            self.force(t, &p.xp, v, &mut p.ky);
            for (k, r) in p.ky.iter_mut().zip(&p.r0) {
                *k = -(*k - r) / eps;
            }
            self.mul_mass(&p.y, &mut p.my);
            lambda = Some(dot(&p.y, &p.ky) / dot(&p.y, &p.my));
            if self.solve_mass(&mut p.ky).is_err() {
                break;
            }
            let norm = p.ky.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            if !(norm > 0.0 && norm.is_finite()) {
                break;
            }
            for (yi, ki) in p.y.iter_mut().zip(&p.ky) {
                *yi = ki / norm;
            }
        }
        lambda.filter(|l| l.is_finite())
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Solve the 6 x 6 system held as an augmented matrix (Gaussian
/// elimination with partial pivoting); a singular direction gets 0.
fn solve6(mut a: [[f64; 7]; 6]) -> [f64; 6] {
    let scale = a.iter().map(|r| r[..6].iter().fold(0.0f64, |m, v| m.max(v.abs()))).fold(0.0, f64::max);
    for col in 0..6 {
        let piv = (col..6).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs())).unwrap_or(col);
        a.swap(col, piv);
        if a[col][col].abs() <= 1e-14 * scale {
            continue;
        }
        for row in col + 1..6 {
            let f = a[row][col] / a[col][col];
            for k in col..7 {
                a[row][k] -= f * a[col][k];
            }
        }
    }
    let mut x = [0.0; 6];
    for row in (0..6).rev() {
        if a[row][row].abs() <= 1e-14 * scale {
            continue;
        }
        let mut s = a[row][6];
        for k in row + 1..6 {
            s -= a[row][k] * x[k];
        }
        x[row] = s / a[row][row];
    }
    x
}
