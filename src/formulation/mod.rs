//! Elastic models of the plate: every formulation turns one element's global
//! coordinates into its strain energy, generalized elastic force and
//! consistent tangent stiffness.
//!
//! - [`continuum::Continuum`]: Green–Lagrange membrane strain and the
//!   Kirchhoff–Love curvature `n . r_ab` (FORMULATION.md §3).
//! - [`local_frame::LocalFrame`]: the seed's method — strains in a local
//!   element frame tied to the global coordinates by artificial constraints
//!   with analytic multipliers (§4), with the Cauchy or von Kármán strain
//!   models of [`strain`].
//!
//! All formulations implement [`Formulation`], so models and solvers never
//! know which one they run.

pub mod continuum;
pub mod dual;
pub mod local_frame;
pub mod strain;

pub use continuum::Continuum;
pub use local_frame::LocalFrame;

/// Elastic constants and thickness of a homogeneous isotropic plate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Young's modulus `E` \[Pa\].
    pub youngs_modulus: f64,
    /// Poisson's ratio `nu` (in `(-1, 0.5)`).
    pub poisson_ratio: f64,
    /// Density `rho` [kg/m^3].
    pub density: f64,
    /// Thickness `h` \[m\].
    pub thickness: f64,
}

impl Material {
    /// Plane-stress elasticity matrix `C = E/(1-nu^2) [[1, nu, 0], [nu, 1, 0], [0, 0, (1-nu)/2]]`
    /// acting on engineering strains `(e11, e22, 2 e12)`.
    pub fn plane_stress(&self) -> [[f64; 3]; 3] {
        let nu = self.poisson_ratio;
        let c = self.youngs_modulus / (1.0 - nu * nu);
        [[c, c * nu, 0.0], [c * nu, c, 0.0], [0.0, 0.0, c * (1.0 - nu) / 2.0]]
    }

    /// Bending stiffness `D = E h^3 / (12 (1 - nu^2))` [N m].
    pub fn bending_stiffness(&self) -> f64 {
        let nu = self.poisson_ratio;
        self.youngs_modulus * self.thickness.powi(3) / (12.0 * (1.0 - nu * nu))
    }

    /// Mass per unit area `rho h` [kg/m^2].
    pub fn areal_density(&self) -> f64 {
        self.density * self.thickness
    }
}

/// Which elastic model a run uses (`model.formulation` in a scenario).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FormulationKind {
    /// Green–Lagrange Kirchhoff–Love continuum mechanics.
    Continuum,
    /// The seed's local frame with linear (Cauchy) strain.
    LocalCauchy,
    /// The seed's local frame with von Kármán strain.
    LocalVonKarman,
}

impl FormulationKind {
    /// The scenario-file name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Continuum => "continuum",
            Self::LocalCauchy => "local-cauchy",
            Self::LocalVonKarman => "local-von-karman",
        }
    }

    /// Parse a scenario-file name.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "continuum" => Some(Self::Continuum),
            "local-cauchy" => Some(Self::LocalCauchy),
            "local-von-karman" => Some(Self::LocalVonKarman),
            _ => None,
        }
    }

    /// Every accepted name, for error messages.
    pub const NAMES: &'static [&'static str] = &["continuum", "local-cauchy", "local-von-karman"];

    /// Every kind.
    pub const ALL: [Self; 3] = [Self::Continuum, Self::LocalCauchy, Self::LocalVonKarman];

    /// The formulation of this kind for elements shaped like `element` of
    /// `material`, about a flat reference with material axes `axes`, with
    /// `order` Gauss points per direction where the model uses a rule
    /// (continuum, von Kármán membrane).
    pub fn build(
        self,
        element: &dyn crate::element::PlateElement,
        material: &Material,
        order: usize,
        axes: (crate::math::Vec3, crate::math::Vec3),
    ) -> Box<dyn Formulation> {
        match self {
            Self::Continuum => Box::new(Continuum::new(element, material, order, axes)),
            Self::LocalCauchy | Self::LocalVonKarman => Box::new(LocalFrame::new(self, element, material, order, axes)),
        }
    }
}

/// `out = A^T B` over stacked Gauss-point rows, for column-major `A`
/// (`rows x 16`: shape-function data per row), row-major `B`
/// (`rows x m`: the same rows weighted by the point's Hessian) and
/// column-major `out` (`16 x m`): the one matrix product in which the
/// continuum and von Kármán tangents sum `w B^T H B` over all points.
fn stacked_product(a: &[f64], b: &[f64], out: &mut [f64]) {
    use faer::linalg::matmul::matmul;
    use faer::{Accum, MatMut, MatRef, Par};
    const N: usize = NE / 3;
    let (rows, m) = (a.len() / N, out.len() / N);
    matmul(
        MatMut::from_column_major_slice_mut(out, N, m),
        Accum::Replace,
        MatRef::from_column_major_slice(a, rows, N).transpose(),
        MatRef::from_row_major_slice(b, rows, m),
        1.0,
        Par::Seq,
    );
}

/// Number of coordinates of the 48-coordinate element.
pub const NE: usize = 48;

/// Elements per block of the batched force evaluation
/// ([`Formulation::force_block`]): the unit of work of the parallel element
/// loop, fixed so that the results do not depend on the number of threads.
pub const BLOCK: usize = 64;

/// The elastic model of one element, shared by every element of the same
/// shape.
///
/// `ue = qe - qe_ref` is the element's displacement from its flat reference,
/// in global components and element order (see
/// [`crate::mesh::Mesh::element_dofs`]). Working on displacements keeps the
/// strains accurate to round-off of the displacement, not of the position.
/// Forces are `dU/dqe` and the tangent is `d2U/dqe2`, row-major `48 x 48`.
pub trait Formulation: Send + Sync + std::fmt::Debug {
    /// Which model this is.
    fn kind(&self) -> FormulationKind;
    /// Strain energy `U` \[J\].
    fn energy(&self, ue: &[f64; NE]) -> f64;
    /// Writes `dU/dqe` into `f` and returns `U`.
    fn force(&self, ue: &[f64; NE], f: &mut [f64; NE]) -> f64;
    /// Writes `dU/dqe` into `f`, `d2U/dqe2` into `k`, and returns `U`.
    fn tangent(&self, ue: &[f64; NE], f: &mut [f64; NE], k: &mut [f64; NE * NE]) -> f64;
    /// The Kelvin–Voigt rate force at displacement `ue` moving at `ve`:
    /// `(d s/dqe)^T D (d s/dqe) ve`, with `s` the strains and curvatures
    /// of the model and `D` its elasticity (`h C`, `h^3/12 C`). Times the
    /// damping coefficient `beta` \[s\] it is the damping force of strain and
    /// curvature rates; it vanishes for every rigid velocity field.
    fn rate_force(&self, ue: &[f64; NE], ve: &[f64; NE], f: &mut [f64; NE]);
    /// Forces `fe[k] = dU/dqe` of a block of at most [`BLOCK`] elements at
    /// displacements `ue[k]`; returns the sum of their energies, added in
    /// element order. The default evaluates the elements one by one with
    /// [`Formulation::force`]; the local Cauchy formulation batches the
    /// stiffness products of the block into matrix–matrix products.
    fn force_block(&self, ue: &[[f64; NE]], fe: &mut [[f64; NE]]) -> f64 {
        ue.iter().zip(fe.iter_mut()).map(|(u, f)| self.force(u, f)).sum()
    }
}
