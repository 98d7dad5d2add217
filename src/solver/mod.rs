//! Solvers: they see a [`crate::model::Model`] only through its mass, force,
//! tangent and energy interface.
//!
//! - [`statics`]: Newton–Raphson with load stepping and cut-back.
//! - [`dynamics`]: what the time integrators share (system, energies,
//!   observer); [`verlet`] (explicit) and [`generalized_alpha`] (implicit).
//! - [`linear`]: sparse factorizations with reused symbolic analysis.
//! - [`krylov`]: Newton corrections by conjugate gradients preconditioned
//!   by an older factorization.
//! - [`rotation`]: an old factorization reused through the best-fit rotation
//!   of the plate since it was made (preconditioner of the implicit step).
//! - [`modal`]: natural frequencies and mode shapes (dense, or sparse
//!   shift-invert block Krylov), about the reference or a static equilibrium.

pub mod constraints;
pub mod dynamics;
pub mod generalized_alpha;
pub mod krylov;
pub mod linear;
pub mod modal;
pub mod rotation;
pub mod statics;
pub mod verlet;
