//! The studies run on top of Lamina's pipeline, each a command of its own:
//! the reference values of BENCHMARKS.md ([`benchmarks`]), the mesh
//! convergence of S4/S5 ([`convergence`], `lamina convergence`), every
//! reference problem against its reference ([`validate`], `lamina
//! validate`) and the performance report ([`mod@bench`], `lamina bench`).

// Index loops mirror the index notation of the equations they implement.
#![allow(clippy::needless_range_loop)]
#![warn(missing_docs)]

pub mod bench;
pub mod benchmarks;
pub mod convergence;
pub mod validate;
