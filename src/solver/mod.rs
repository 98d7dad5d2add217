//! Solvers: they see a [`crate::model::Model`] only through its mass, force,
//! tangent and energy interface.
//!
//! - [`statics`]: Newton–Raphson with load stepping and cut-back.
//! - [`dynamics`]: the system the time integrators see (mass, forces,
//!   constraints, the highest frequency); [`integration`]: what they share
//!   besides (energies, options, statistics, errors, the observer);
//!   [`driver`]: the one driver that runs them (start, resume, outputs on
//!   their times, energy monitor, checkpoint, stop, pause, final
//!   statistics) through their [`driver::TimeStepper`];
//!   [`verlet`] (explicit) and [`generalized_alpha`] (implicit).
//! - [`linear`]: sparse factorizations with reused symbolic analysis.
//! - [`saddle`]: the saddle-point systems `[K, G^T; G, 0]` of constrained
//!   problems (statics, the implicit step, modal), scaled and factorized.
//! - [`krylov`]: Newton corrections by conjugate gradients preconditioned
//!   by an older factorization.
//! - [`rotation`]: an old factorization reused through the best-fit rotation
//!   of the plate since it was made (preconditioner of the implicit step).
//! - [`modal`]: natural frequencies and mode shapes (dense, or sparse
//!   shift-invert block Krylov), about the reference or a static equilibrium.

pub mod constraints;
pub mod driver;
pub mod dynamics;
pub mod generalized_alpha;
pub mod integration;
pub mod krylov;
pub mod linear;
pub mod modal;
pub mod rotation;
pub mod saddle;
pub mod statics;
pub mod verlet;
