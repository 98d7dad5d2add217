//! Forces beside the plates' own and the bodies' weights: the one interface
//! through which every other force reaches the solvers.
//!
//! The plates' elastic forces and their applied loads keep a structured
//! path of their own (element batches, the Kronecker mass, the sparse
//! Cholesky and `L B L^T` factorizations: [`super::Model::elastic_force_with`],
//! [`super::Model::elastic_tangent`], [`super::Model::external_force`]).
//! Every other force on the unknowns is a [`ForceProducer`]: the springs,
//! dampers and body loads of the multibody system ([`super::Multibody`]),
//! and any producer added to the model with [`super::Model::add_producer`].
//! The solvers meet all of them through [`super::System`] alone, in the same
//! four terms:
//!
//! | solver | term |
//! |---|---|
//! | statics | the residual `f_plates(u) + sum_p f_p(t = 0, z, 0)` at the load factor, its tangent `K_plates + sum_p K_p` |
//! | explicit (Verlet) | the force `r(t, x, v) = f_plates + sum_p f_p(t, z, zdot)` |
//! | implicit (generalized-alpha) | the same force, and the iteration matrix `M' + gamma' (C + sum_p C_p) + beta' (K + sum_p K_p)` |
//! | modal | the symmetric part of `K_plates + sum_p K_p` |
//!
//! with `K_p = -d f_p / d z` at rest, `zdot = 0` ([`ForceProducer::stiffness_entries`])
//! and `C_p = -d f_p / d zdot` ([`ForceProducer::damping_entries`]). A
//! producer whose force has a potential gives it
//! ([`ForceProducer::potential`]), which the energy balance counts; one
//! whose force has none reports the power it dissipates or puts in
//! ([`Power`]). The bodies' weights (constant) are set by
//! [`super::System::forces`] itself. A model with a producer added takes the
//! solvers' general path (the saddle point, with or without constraint rows)
//! in place of the plates' structured one; only generalized-alpha's steps on
//! plates with springs and no constraint row keep the plates' factorization
//! and leave the springs' stiffness out of it (a modified Newton).

use std::fmt::Debug;

/// `(row, column, value)` of a matrix over the unknowns; entries at the same
/// place add up.
pub type Entry = (usize, usize, f64);

/// Where a producer is evaluated.
#[derive(Clone, Copy, Debug)]
pub struct At<'s> {
    /// Number of the plates' free coordinates: the bodies' unknowns start
    /// there ([`super::System::body`]).
    pub nf: usize,
    /// Time \[s\] (0 in statics and modal analysis).
    pub t: f64,
    /// The load factor of statics (1 in dynamics); a producer scales the
    /// loads it applies by it, not its springs.
    pub factor: f64,
    /// The absolute coordinates `z = z0 + x` ([`super::System::absolute`]).
    pub z: &'s [f64],
    /// Their rates, the velocities of the unknowns (zero in statics).
    pub zdot: &'s [f64],
}

/// The powers of a producer's force \[W\]: what its dampers take out and what
/// its applied loads put in.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Power {
    /// Power dissipated (positive).
    pub dissipated: f64,
    /// Power of the loads that have no potential.
    pub applied: f64,
}

/// A force on the system's unknowns (see the module docs).
pub trait ForceProducer: Debug + Send + Sync {
    /// Add the force `f(t, z, zdot)` over the unknowns to `out`; `work` is
    /// work space for gradients, in any state. Returns its powers.
    fn add_force(&self, at: &At, out: &mut [f64], work: &mut Vec<(usize, f64)>) -> Power;

    /// The unknowns the force acts on and depends on, sorted and without
    /// repeats.
    fn coordinates(&self, nf: usize) -> Vec<usize>;

    /// The stiffness `K = -d f / d z` at `at` (the solvers ask for it at
    /// rest, `zdot = 0`), as entries. By default forward differences of
    /// [`ForceProducer::add_force`] over [`ForceProducer::coordinates`]
    /// ([`forward_differences`]).
    fn stiffness_entries(&self, at: &At) -> Vec<Entry> {
        forward_differences(self, at)
    }

    /// The damping `C = -d f / d zdot` at `z`, as entries; none by default.
    fn damping_entries(&self, z: &[f64]) -> Vec<Entry> {
        let _ = z;
        Vec::new()
    }

    /// The potential of the force at `z` \[J\], if it has one (0 by default:
    /// a force without one reports its work as [`Power`]).
    fn potential(&self, z: &[f64]) -> f64 {
        let _ = z;
        0.0
    }
}

/// `K = -d f / d z` of `producer` at `at`, by forward differences with the
/// step `1e-7 max(|z_j|, 1)` over its coordinates: entries, zeros left out,
/// column after column.
pub fn forward_differences<P: ForceProducer + ?Sized>(producer: &P, at: &At) -> Vec<Entry> {
    let touched = producer.coordinates(at.nf);
    let mut grad = Vec::new();
    let force = |z: &[f64], out: &mut Vec<f64>, grad: &mut Vec<(usize, f64)>| {
        out.clear();
        out.resize(z.len(), 0.0);
        producer.add_force(&At { z, ..*at }, out, grad);
    };
    let (mut f0, mut fp) = (Vec::new(), Vec::new());
    force(at.z, &mut f0, &mut grad);
    let mut zp = at.z.to_vec();
    let mut out = Vec::new();
    for &j in &touched {
        let eps = 1e-7 * at.z[j].abs().max(1.0);
        zp[j] = at.z[j] + eps;
        force(&zp, &mut fp, &mut grad);
        zp[j] = at.z[j];
        for &i in &touched {
            let kij = -(fp[i] - f0[i]) / eps;
            if kij != 0.0 {
                out.push((i, j, kij));
            }
        }
    }
    out
}
