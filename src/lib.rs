//! # Lamina
//!
//! Thin flexible plates in multibody systems, with the absolute nodal
//! coordinate formulation (ANCF).
//!
//! The data flow one way: a [`scenario`] file is read and checked, and built
//! into a [`model::Model`] — a structured [`mesh`] of [`element`]s, an elastic
//! [`formulation`] (continuum, or the seed's local frame with Cauchy or von
//! Kármán strain), supports and loads. A [`solver`] (static Newton, explicit
//! Verlet, implicit generalized-alpha, modal analysis) sees the model only through its mass,
//! forces, tangents and energies, and its results go to [`output`] (summary,
//! CSV, VTK, PNG). [`run`] strings the stages together for one scenario.
//! The studies made of many runs (validation, benchmarks) are the crate
//! `lamina-study`, and the `lamina` command the crate `lamina-cli`.
//!
//! ```
//! use lamina::element::PlateElement;
//! use lamina::formulation::{Continuum, Material};
//! use lamina::mesh::{Edge, Mesh, Placement};
//! use lamina::model::{Load, Model, Support};
//! use lamina::solver::statics::{solve, StaticOptions};
//!
//! // A simply supported square plate under a small uniform pressure (S1).
//! let (a, h, e, nu) = (1.0, 0.01, 1.0e9, 0.3);
//! let material = Material { youngs_modulus: e, poisson_ratio: nu, density: 1000.0, thickness: h };
//! let mesh = Mesh::new(a, a, 4, 4, Placement::identity());
//! let formulation = Continuum::new(mesh.element(), &material, Continuum::DEFAULT_ORDER, (mesh.placement.e1, mesh.placement.e2));
//! let supports = [Edge::X0, Edge::X1, Edge::Y0, Edge::Y1].map(Support::Hinged).to_vec();
//! let q = 1e-3;
//! let model = Model::new(mesh, material, Box::new(formulation), supports,
//!                        &[Load::Pressure { value: q, follower: false }]);
//! let opts = StaticOptions { load_steps: 1, ..Default::default() };
//! let sol = solve(&model, &opts).unwrap();
//! let w = model.plates[0].field(&model.positions(&sol.steps[0].u), 0.5, 0.5).unwrap().r[2];
//! let reference = 0.00406235 * q * a.powi(4) / material.bending_stiffness();
//! assert!((w / reference - 1.0).abs() < 2e-3);
//! ```

// Index loops mirror the index notation of the equations they implement.
#![allow(clippy::needless_range_loop)]
#![warn(missing_docs)]

pub mod element;
pub mod formulation;
pub mod math;
pub mod mesh;
pub mod model;
pub mod output;
pub mod run;
pub mod scenario;
pub mod solver;
