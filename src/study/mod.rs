//! The studies run on top of the pipeline, each a command of its own:
//! the reference values of BENCHMARKS.md ([`benchmarks`]), the mesh
//! convergence of S4/S5 ([`convergence`], `lamina convergence`), every
//! reference problem against its reference ([`validate`], `lamina
//! validate`) and the performance report ([`bench`], `lamina bench`).

pub mod bench;
pub mod benchmarks;
pub mod convergence;
pub mod validate;
