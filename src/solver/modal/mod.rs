//! Modal analysis: natural frequencies and mode shapes of the plate,
//! linearized about the flat reference or about a static equilibrium.
//!
//! # The eigenproblem
//!
//! On the free coordinates, the linearized undamped equations of motion
//! `M x'' + K x = 0` (FORMULATION.md §5) have the solutions `x = phi sin(omega t)` of
//! the generalized symmetric eigenproblem
//!
//! ```text
//!     K phi = omega^2 M phi,      phi_i^T M phi_j = delta_ij       (1)
//! ```
//!
//! with `M` the constant mass matrix ([`Model::mass_matrix`]) and `K` the
//! tangent stiffness ([`stiffness_about`]):
//!
//! - about the reference (`u = 0`, unloaded): `K = dF_el/dq (0)`, the linear
//!   stiffness; loads are not applied and prescribed support offsets not imposed;
//! - about a static equilibrium `u*` (`about = "static"`, solved first with
//!   [`statics::solve`] under the scenario's loads and support offsets):
//!   `K = dF_el/dq (u*) - d f_ext/dq (u*)` — the elastic tangent, including its
//!   geometric (prestress) part, less the follower-load tangent. A follower load
//!   makes `K` non-symmetric; (1) is then solved for its symmetric part
//!   `(K + K^T)/2`, and [`ModalSolution::stiffness_asymmetry`] reports how far
//!   from symmetric `K` was.
//!
//! Frequencies are `f = sign(lambda) sqrt(|lambda|) / (2 pi)` \[Hz\] for the
//! eigenvalue `lambda = omega^2`, ascending. Rigid-body modes of an unsupported
//! plate come out as `|f| ~ 0`: their `lambda` is zero up to round-off, of
//! either sign (measured on a free plate, 6 x 6: `|lambda| < 2e-10` of the first
//! elastic one, `|f| < 5e-4 Hz` against 32.7 Hz). The sign is kept, not clamped,
//! so that a clearly negative frequency flags a truly negative `lambda` (a static
//! state past a stability limit) instead of hiding it.
//!
//! # The two methods
//!
//! - **dense** ([`Method::Dense`]): `M = L L^T` (dense Cholesky), `C = L^-1 K L^-T`,
//!   `C = Y diag(lambda) Y^T` (dense self-adjoint eigendecomposition), `phi = L^-T Y`.
//!   The scaling `S = diag(M)^-1/2` is applied first (`S K S`, `S M S`): the slope
//!   and twist coordinates leave `M` badly scaled, and without it the round-off
//!   of `C` swamps the low eigenvalues. Every eigenvalue, robustly; `O(n^3)` time
//!   and about `4 n^2` doubles of memory. `auto` uses it up to [`DENSE_AUTO_LIMIT`] free coordinates (see
//!   [`Method::resolve`]); it refuses more than [`DENSE_MAX`].
//! - **shift-invert** ([`Method::ShiftInvert`]): the `modes` eigenvalues nearest a
//!   shift `sigma` are the largest `|theta|` of the operator
//!   `A = (K - sigma M)^-1 M`, `theta = 1 / (lambda - sigma)`, self-adjoint in the `M`
//!   inner product. `K - sigma M` is factorized once with the sparse solver
//!   ([`crate::solver::linear::SparseSolver`]: Cholesky, sparse LU when the shifted matrix is indefinite).
//!   A restarted block Krylov (block Lanczos) iteration with full
//!   `M`-reorthogonalization builds the `M`-orthonormal basis
//!   `V = [X, A X, A^2 X, A^3 X]` of a block `X` of `b = modes + max(modes/2, 6)`
//!   vectors; Rayleigh–Ritz `T = V^T M A V`, `T y = theta y` gives the Ritz pairs
//!   `(sigma + 1/theta, V y)`; the iteration restarts from the `b` Ritz vectors
//!   nearest `sigma` until the wanted `modes` have
//!   `||A x - theta x||_M <= tolerance |theta|`. It never forms an `n x n` matrix:
//!   memory is the sparse factor plus `3 n * 4b` doubles (the basis, its
//!   `M`-images and its `A`-images; `4b = 64` for ten modes), and one product
//!   with `M` per basis vector. The block size exceeds the
//!   multiplicity of the six rigid-body modes and of the double modes of square
//!   plates, which a single-vector Lanczos would miss.
//!
//! With bodies and joints ([`solve_system`]) both methods solve the constrained
//! eigenproblem: dense on a basis of the joints' null space, shift-invert on
//! the sparse saddle-point matrix `[K - sigma M, G^T; G, 0]` ([`super::saddle`]).
//!
//! The default shift starts at `sigma = -1e-9 max_i(|K_ii| / M_ii)`: slightly
//! below zero relative to the largest eigenvalue scale, so that rigid-body modes
//! are found and `K - sigma M` is not singular. The images `A x` are only accurate
//! to about `eps / |sigma|`, though, which relative to the wanted `theta` limits the
//! residual to about `eps |lambda_wanted / sigma|`. So once the wanted pairs are
//! known to a residual of `1e-3`, a default shift moves once to
//! `-1e-3 max |lambda_wanted|` (one more factorization); the modes found are the
//! `modes` nearest zero, i.e. the lowest. An explicit `shift` (an eigenvalue
//! `omega^2`; the scenario gives it in Hz) is kept, and the modes nearest it are found.
//!
//! # Limits and measured accuracy
//!
//! - dense: at most [`DENSE_MAX`] = 5000 free coordinates (about 0.8 GB and
//!   minutes there); `auto` only below [`DENSE_AUTO_LIMIT`] = 500.
//! - shift-invert: any size the sparse factorization handles; M1 (ten modes)
//!   takes four cycles, about 220 solves, on 10 x 10, 25 x 25 and 50 x 50
//!   elements alike, so its cost grows as the factorization's. It finds the modes nearest the shift; a mode far
//!   from it, or a shift on an eigenvalue (singular `K - sigma M`), is the user's
//!   choice to avoid.
//! - `cli/tests/modal.rs`: M1 and M2 (BENCHMARKS.md) on 10 x 10 within 0.044 % and
//!   0.093 % for the first six frequencies with every formulation (identical
//!   numbers: about the unstressed flat plate they share the linear stiffness);
//!   dense and shift-invert agree to 4e-11 (eigenvalues, rigid-body modes
//!   included) and 1e-14 (mode subspaces); `Phi^T M Phi = I` to 6e-15; in-plane
//!   tension raises and compression lowers the bending frequencies as plate
//!   theory says (within 0.02 % for continuum and von Kármán on 8 x 8; local
//!   Cauchy carries the membrane-bending coupling only through its element
//!   rotations and is within 0.75 %, its frequency shift 2.5 to 6.5 % short, O(h^2)).
//!   The README's "Modal analysis" section has the tables.

mod block_krylov;
mod dense;
#[cfg(test)]
mod tests;

use super::constraints::independent_rows;
use super::linear::LinearError;
use super::saddle::{Saddle, Scaling};
use super::statics::{self, StaticError, StaticOptions};
use crate::model::{Model, SparseTangent, System};
use block_krylov::{block_size, shift_invert, Constrained, Shifted, Symmetric};
use dense::{dense, dense_on_null_space, to_dense_entries};
use faer::Mat;

/// `method = "auto"` uses the dense method up to this many free coordinates.
/// Measured on this project's machine (one core, M1 with 10 x 10 elements,
/// n = 1200, ten modes): dense 1.0 s, shift-invert 0.17 s; dense costs `O(n^3)`
/// (0.1 s at n = 500), so beyond a few hundred coordinates shift-invert wins.
pub const DENSE_AUTO_LIMIT: usize = 500;

/// The dense method refuses models with more free coordinates than this
/// (about `4 n^2` doubles: 0.8 GB, and minutes of time, at the limit).
pub const DENSE_MAX: usize = 5000;

/// Default shift as a fraction of the eigenvalue scale `max_i |K_ii| / M_ii`
/// (below zero): `sigma = -DEFAULT_SHIFT_FRACTION * scale`.
pub const DEFAULT_SHIFT_FRACTION: f64 = 1e-9;

/// Krylov blocks per restart cycle of the shift-invert method.
const BLOCKS: usize = 4;

/// Residual of the wanted Ritz pairs at which a default shift is re-placed.
const RESHIFT_RESIDUAL: f64 = 1e-3;

/// How the eigenproblem is solved.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Dense up to [`DENSE_AUTO_LIMIT`] free coordinates, shift-invert beyond.
    Auto,
    /// Dense Cholesky and self-adjoint eigendecomposition (all eigenvalues).
    Dense,
    /// Sparse shift-invert block Krylov iteration (the modes nearest the shift).
    ShiftInvert,
}

impl Method {
    /// The scenario-file names.
    pub const NAMES: [&'static str; 3] = ["auto", "dense", "shift-invert"];

    /// Parse `"auto" | "dense" | "shift-invert"`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "auto" => Some(Self::Auto),
            "dense" => Some(Self::Dense),
            "shift-invert" => Some(Self::ShiftInvert),
            _ => None,
        }
    }

    /// The scenario-file name.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::Dense => "dense",
            Self::ShiftInvert => "shift-invert",
        }
    }

    /// The method `auto` stands for on a model with `n` free coordinates and
    /// `modes` wanted: dense up to [`DENSE_AUTO_LIMIT`] coordinates, and up to
    /// [`DENSE_MAX`] when the shift-invert basis would span the whole space
    /// anyway (`modes` close to `n`); shift-invert otherwise.
    pub fn resolve(self, n: usize, modes: usize) -> Self {
        match self {
            Self::Auto if n <= DENSE_AUTO_LIMIT || (n <= DENSE_MAX && BLOCKS * block_size(modes, n) >= n) => {
                Self::Dense
            }
            Self::Auto => Self::ShiftInvert,
            other => other,
        }
    }
}

/// The state the stiffness is linearized about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum About {
    /// The flat, unloaded reference `u = 0`.
    Reference,
    /// The static equilibrium under the model's loads (and support offsets).
    Static,
}

impl About {
    /// Parse `"reference" | "static"`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "reference" => Some(Self::Reference),
            "static" => Some(Self::Static),
            _ => None,
        }
    }

    /// The scenario-file name.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Reference => "reference",
            Self::Static => "static",
        }
    }
}

/// Options of a modal solve.
#[derive(Clone, Debug)]
pub struct ModalOptions {
    /// How many eigenpairs (the nearest the shift), `1 <= modes <= n_free`.
    pub modes: usize,
    /// Dense, shift-invert, or chosen by size.
    pub method: Method,
    /// The shift `sigma` [rad^2/s^2] (an eigenvalue `omega^2`, not a frequency);
    /// `None`: [`DEFAULT_SHIFT_FRACTION`] below zero.
    pub shift: Option<f64>,
    /// Shift-invert convergence: `||A x - theta x||_M <= tolerance |theta|`.
    pub tolerance: f64,
    /// Shift-invert restart cycles allowed.
    pub max_cycles: usize,
    /// Print every cycle to standard error.
    pub verbose: bool,
}

impl Default for ModalOptions {
    fn default() -> Self {
        Self { modes: 10, method: Method::Auto, shift: None, tolerance: 1e-10, max_cycles: 200, verbose: false }
    }
}

/// Eigenpairs of (1), ascending.
#[derive(Clone, Debug)]
pub struct ModalSolution {
    /// `lambda_i = omega_i^2` [rad^2/s^2], ascending.
    pub eigenvalues: Vec<f64>,
    /// `sign(lambda) sqrt(|lambda|) / (2 pi)` \[Hz\], ascending.
    pub frequencies_hz: Vec<f64>,
    /// Mode shapes over the free coordinates, `M`-orthonormal
    /// (`phi_i^T M phi_j = delta_ij`), each with its largest entry positive.
    pub shapes: Vec<Vec<f64>>,
    /// The method used (`Dense` or `ShiftInvert`, never `Auto`).
    pub method: Method,
    /// The shift used [rad^2/s^2].
    pub shift: f64,
    /// Shift-invert restart cycles (0 for dense).
    pub cycles: usize,
    /// Shift-invert linear solves (right-hand sides; 0 for dense).
    pub solves: usize,
    /// Largest backward residual `||K phi - lambda M phi|| / (s ||M phi||)` of the
    /// returned pairs, `s = max_i |K_ii| / M_ii` the eigenvalue scale.
    pub max_residual: f64,
    /// `max |K - K^T| / max |K|` of the stiffness before symmetrization
    /// (non-zero only with follower loads about a static state).
    pub stiffness_asymmetry: f64,
}

/// Why a modal solve failed.
#[derive(Debug, thiserror::Error)]
pub enum ModalError {
    /// The model has no free coordinates.
    #[error("the model has no free coordinates: the supports fix everything")]
    NothingFree,
    /// More modes than free coordinates (or none).
    #[error("{modes} modes asked for, but the model has {n} free coordinates (1 to {n} modes are possible)")]
    Modes {
        /// Asked for.
        modes: usize,
        /// Free coordinates.
        n: usize,
    },
    /// More modes than the joints leave motions (or none).
    #[error(
        "{modes} modes asked for, but the joints leave {n} motions (the coordinates less the independent \
         constraint equations; 1 to {n} modes are possible)"
    )]
    Motions {
        /// Asked for.
        modes: usize,
        /// Motions left.
        n: usize,
    },
    /// [`solve`] on a model that is not the plates alone.
    #[error("the model has bodies, joints, springs or added forces: its modes come from modal::solve_system")]
    NotPlatesAlone,
    /// The dense method on a model too large for it.
    #[error("the dense method handles at most {DENSE_MAX} free coordinates, this model has {0}; use method = \"shift-invert\"")]
    TooLargeForDense(usize),
    /// A factorization or eigendecomposition failed.
    #[error("{0}")]
    Numerical(String),
    /// The shift-invert iteration did not converge.
    #[error(
        "the shift-invert iteration did not converge in {cycles} cycles: {converged} of {modes} modes converged \
         (largest relative residual {residual:.3e}); try another shift or method = \"dense\""
    )]
    NoConvergence {
        /// Cycles spent.
        cycles: usize,
        /// Modes converged.
        converged: usize,
        /// Modes wanted.
        modes: usize,
        /// Largest residual of the wanted modes.
        residual: f64,
    },
    /// The static solve (for `about = "static"`) failed.
    #[error("the static equilibrium for the modal analysis: {0}")]
    Static(#[from] StaticError),
}

impl From<LinearError> for ModalError {
    fn from(e: LinearError) -> Self {
        Self::Numerical(format!("shift-invert: K - sigma M: {e}; if the shift is an eigenvalue, choose another"))
    }
}

/// `f = sign(lambda) sqrt(|lambda|) / (2 pi)` \[Hz\] of an eigenvalue `lambda = omega^2`.
pub fn frequency_hz(lambda: f64) -> f64 {
    lambda.signum() * lambda.abs().sqrt() / (2.0 * std::f64::consts::PI)
}

/// The shift `sigma = sign(f) (2 pi f)^2` [rad^2/s^2] of a frequency `f` \[Hz\]
/// (the inverse of [`frequency_hz`]).
pub fn shift_of_frequency(f: f64) -> f64 {
    let w = 2.0 * std::f64::consts::PI * f;
    f.signum() * w * w
}

/// The stiffness of (1) about full displacement `u` under load factor
/// `factor`: `K = dF_el/dq (u) - factor d f_ext/dq (u)` over the free
/// coordinates (the load tangent only exists for follower loads; dead loads
/// add none). `factor = 0` at the reference, `1` at a static equilibrium.
pub fn stiffness_about(model: &Model, u: &[f64], factor: f64) -> SparseTangent {
    let mut k = model.new_tangent();
    let mut f = vec![0.0; model.n_coords()];
    model.elastic_tangent(u, &mut f, &mut k);
    if factor != 0.0 && model.has_followers() {
        model.subtract_load_tangent(u, factor, &mut k);
    }
    k
}

/// The static equilibrium a modal analysis with `about = "static"`
/// linearizes about: the last load step of [`statics::solve`].
pub fn static_state(model: &Model, opts: &StaticOptions) -> Result<statics::LoadStep, ModalError> {
    let sol = statics::solve(model, opts)?;
    sol.steps.last().cloned().ok_or_else(|| ModalError::Numerical("the static solve gave no load step".to_string()))
}

/// Eigenpairs of (1) for `model` linearized about full displacement `u` at
/// load factor `factor` (see [`stiffness_about`]): the plates alone
/// ([`Model::plates_alone`]); any other model takes [`solve_system`].
pub fn solve(model: &Model, u: &[f64], factor: f64, opts: &ModalOptions) -> Result<ModalSolution, ModalError> {
    if !model.plates_alone() {
        return Err(ModalError::NotPlatesAlone);
    }
    if model.n_free() == 0 {
        return Err(ModalError::NothingFree);
    }
    let k = stiffness_about(model, u, factor);
    let m = model.mass_matrix();
    eigen(&k, &m, opts)
}

/// Eigenpairs of a model with bodies, joints, springs or added forces
/// ([`crate::model::Model::add_producer`]) linearized about the system displacements `x` (the plates' free
/// coordinates, then the bodies') with the multipliers `mu` at load factor
/// `factor` (`x = 0`, `mu = 0`, `factor = 0` at the reference; a static
/// solution's at a static equilibrium).
///
/// The motions the joints allow are those with `G phi = 0` (`G` the
/// constraints' Jacobian at `x`). On them
///
/// ```text
/// (K + mu . g'' + K_mb) phi + G^T nu = lambda M phi,     G phi = 0,
/// ```
///
/// with `K` the plates' tangent ([`stiffness_about`]), `mu . g''` the
/// constraints' Hessian weighted by the multipliers (the prestress of the
/// joints: a pendulum's `m g / d`), `K_mb` the stiffness of the forces
/// beside the plates' ([`crate::model::System::stiffness_entries`]) and `M` the plates'
/// and the bodies' constant mass (`K` is symmetrized, as in [`eigen`]; its
/// asymmetry is reported as the plates' tangent's). The two methods:
///
/// - dense: on `N`, an orthonormal basis of the null space of `G` from a
///   column-pivoted QR of `G^T` (a column counts when its `|R_kk|` exceeds
///   1e-10 of the largest), `N^T K N y = lambda N^T M N y`, `phi = N y`; for
///   at most [`DENSE_MAX`] system coordinates;
/// - shift-invert: the block Krylov iteration of [`eigen`] on the constrained
///   inverse ([`crate::solver::saddle`]), the sparse saddle-point matrix
///   `[K - sigma M, G^T; G, 0]` factorized by sparse LU; it never forms a dense
///   matrix of the system's size, and its start vectors are mapped into the
///   joints' motions, so that every basis vector keeps `G v = 0`.
///
/// `auto` chooses as [`Method::resolve`] does on the `n - (number of
/// equations)` motions. The residual reported is that of the constrained
/// problem: `K phi - lambda M phi` and `M phi` projected onto the null space of
/// `G` (the same measure as the dense method's on `N`).
pub fn solve_system(
    model: &Model,
    x: &[f64],
    mu: &[f64],
    factor: f64,
    opts: &ModalOptions,
) -> Result<ModalSolution, ModalError> {
    let nf = model.n_free();
    let n = model.n_system();
    let u = model.expand_at(&x[..nf], factor);
    let system = System::new(model);
    let z = system.absolute(x);
    // K and M over the system's coordinates, as entries.
    let plate_tangent = stiffness_about(model, &u, factor);
    let stiffness_asymmetry = plate_tangent.asymmetry();
    let mut k: Vec<(usize, usize, f64)> = symmetric_part(&plate_tangent).entries().filter(|e| e.2 != 0.0).collect();
    let mut m: Vec<(usize, usize, f64)> = model.mass_matrix().entries().filter(|e| e.2 != 0.0).collect();
    m.extend(model.multibody.mass_entries(nf));
    let equations = system.equations();
    for (e, l) in equations.iter().zip(mu) {
        e.hessian_entries(&z, *l, &mut k);
    }
    for (i, j, kij) in system.stiffness_entries(0.0, factor, x) {
        k.push((i, j, 0.5 * kij));
        k.push((j, i, 0.5 * kij));
    }
    let rows: Vec<Vec<(usize, f64)>> = equations
        .iter()
        .map(|e| {
            let mut r = Vec::new();
            e.gradient(&z, &mut r);
            r
        })
        .collect();
    // Redundant equations (a corner held by two edge joints, two coaxial
    // revolutes) add nothing to G's row space: only independent rows are kept.
    let rows: Vec<Vec<(usize, f64)>> = independent_rows(&rows).into_iter().map(|k| rows[k].clone()).collect();
    let (ks, ms) = (Symmetric::from_entries(n, &k), Symmetric::from_entries(n, &m));
    let scale = scale_of_diagonals(&ks.diagonal(), &ms.diagonal());
    let mut sigma = opts.shift.unwrap_or(-DEFAULT_SHIFT_FRACTION * scale);
    if !sigma.is_finite() {
        return Err(ModalError::Numerical(format!("the shift must be finite, got {sigma}")));
    }
    let motions = n.saturating_sub(rows.len());
    if opts.modes == 0 || opts.modes > motions {
        return Err(ModalError::Motions { modes: opts.modes, n: motions });
    }
    let method = match opts.method.resolve(motions, opts.modes) {
        Method::Dense if opts.method == Method::Auto && n > DENSE_MAX => Method::ShiftInvert,
        m => m,
    };
    let (pairs, cycles, solves) = if method == Method::Dense {
        if n > DENSE_MAX {
            return Err(ModalError::TooLargeForDense(n));
        }
        (dense_on_null_space(&to_dense_entries(n, &k), &to_dense_entries(n, &m), &rows, sigma, opts.modes)?, 0, 0)
    } else {
        let mut op = Constrained::new(n, &k, &m, &rows);
        let r = shift_invert(&mut op, &ms, motions, sigma, opts)?;
        sigma = r.sigma;
        (r.pairs, r.cycles, r.solves)
    };
    finish(pairs, &ks, &ms, &rows, scale, method, sigma, (cycles, solves), stiffness_asymmetry)
}

/// Sort the pairs, give each shape its sign (largest entry positive), measure
/// the residuals (of the constrained problem when there are constraint rows:
/// both `K phi - lambda M phi` and `M phi` projected onto the null space of
/// `G`) and make the solution.
#[allow(clippy::too_many_arguments)]
fn finish(
    mut pairs: Pairs,
    k: &Symmetric,
    m: &Symmetric,
    rows: &[Vec<(usize, f64)>],
    scale: f64,
    method: Method,
    shift: f64,
    (cycles, solves): (usize, usize),
    stiffness_asymmetry: f64,
) -> Result<ModalSolution, ModalError> {
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    if pairs.iter().any(|(l, p)| !l.is_finite() || p.iter().any(|v| !v.is_finite())) {
        return Err(ModalError::Numerical("the eigenpairs hold non-finite values".to_string()));
    }
    let n = k.col_ptr.len() - 1;
    // Columns: r_j = K phi_j - lambda_j M phi_j, then M phi_j.
    let mut res = Mat::<f64>::zeros(n, 2 * pairs.len());
    let mut kx = vec![0.0; n];
    for (j, (lambda, phi)) in pairs.iter_mut().enumerate() {
        let big = phi.iter().fold(0.0f64, |b, v| if v.abs() > b.abs() { *v } else { b });
        if big < 0.0 {
            phi.iter_mut().for_each(|v| *v = -*v);
        }
        k.mul_vec(phi, &mut kx);
        m.mul_vec(phi, res.col_as_slice_mut(2 * j + 1));
        for i in 0..n {
            res[(i, 2 * j)] = kx[i] - *lambda * res[(i, 2 * j + 1)];
        }
    }
    if !rows.is_empty() {
        project_on_null_space(rows, &mut res)?;
    }
    let norm = |c: usize| res.col_as_slice(c).iter().map(|v| v * v).sum::<f64>().sqrt();
    let max_residual = (0..pairs.len())
        .map(|j| {
            let d = norm(2 * j + 1) * scale;
            if d > 0.0 {
                norm(2 * j) / d
            } else {
                norm(2 * j)
            }
        })
        .fold(0.0f64, f64::max);
    let eigenvalues: Vec<f64> = pairs.iter().map(|p| p.0).collect();
    Ok(ModalSolution {
        frequencies_hz: eigenvalues.iter().map(|&l| frequency_hz(l)).collect(),
        eigenvalues,
        shapes: pairs.into_iter().map(|p| p.1).collect(),
        method,
        shift,
        cycles,
        solves,
        max_residual,
        stiffness_asymmetry,
    })
}

/// Replace each column `r` of `cols` by its orthogonal projection onto the
/// null space of `G` (rows `rows`): `r - G^T nu` from the sparse saddle-point
/// system `[I, G^T; G, 0] [p; nu] = [r; 0]`.
fn project_on_null_space(rows: &[Vec<(usize, f64)>], cols: &mut Mat<f64>) -> Result<(), ModalError> {
    let n = cols.nrows();
    let err = |e: LinearError| ModalError::Numerical(format!("the projection onto the joints' motions: {e}"));
    let mut saddle = Saddle::new(Scaling::Rows);
    saddle.factor(n, (0..n).map(|i| (i, i, 1.0)).collect(), rows).map_err(err)?;
    saddle.solve_columns(cols).map_err(err)
}

/// Eigenpairs of `K phi = lambda M phi` (1) for sparse `k` and `m` of the
/// same pattern (`m` symmetric positive definite; `k` symmetrized first).
pub fn eigen(k: &SparseTangent, m: &SparseTangent, opts: &ModalOptions) -> Result<ModalSolution, ModalError> {
    let n = k.n;
    if n == 0 {
        return Err(ModalError::NothingFree);
    }
    if opts.modes == 0 || opts.modes > n {
        return Err(ModalError::Modes { modes: opts.modes, n });
    }
    if m.n != n || m.col_ptr != k.col_ptr || m.row_idx != k.row_idx {
        return Err(ModalError::Numerical("K and M must share one sparsity pattern".to_string()));
    }
    let stiffness_asymmetry = k.asymmetry();
    let k = symmetric_part(k);
    let scale = eigenvalue_scale(&k, m);
    let mut sigma = opts.shift.unwrap_or(-DEFAULT_SHIFT_FRACTION * scale);
    if !sigma.is_finite() {
        return Err(ModalError::Numerical(format!("the shift must be finite, got {sigma}")));
    }
    let method = opts.method.resolve(n, opts.modes);
    let (pairs, cycles, solves) = match method {
        Method::Dense => {
            if n > DENSE_MAX {
                return Err(ModalError::TooLargeForDense(n));
            }
            (dense(&k, m, sigma, opts.modes)?, 0, 0)
        }
        _ => {
            let mut op = Shifted::new(&k, m);
            let r = shift_invert(&mut op, &Symmetric::new(m), n, sigma, opts)?;
            sigma = r.sigma;
            (r.pairs, r.cycles, r.solves)
        }
    };
    finish(
        pairs,
        &Symmetric::new(&k),
        &Symmetric::new(m),
        &[],
        scale,
        method,
        sigma,
        (cycles, solves),
        stiffness_asymmetry,
    )
}

/// `(A + A^T) / 2` of a matrix whose pattern is symmetric (the tangent's is).
fn symmetric_part(a: &SparseTangent) -> SparseTangent {
    let mut s = a.clone();
    for c in 0..a.n {
        for p in a.col_ptr[c]..a.col_ptr[c + 1] {
            let r = a.row_idx[p];
            let rows = &a.row_idx[a.col_ptr[r]..a.col_ptr[r + 1]];
            if let Ok(q) = rows.binary_search(&c) {
                s.values[p] = 0.5 * (a.values[p] + a.values[a.col_ptr[r] + q]);
            }
        }
    }
    s
}

/// `max_i |K_ii| / M_ii`: a lower estimate of the largest eigenvalue, the
/// scale of the default shift and of the residuals.
fn eigenvalue_scale(k: &SparseTangent, m: &SparseTangent) -> f64 {
    scale_of_diagonals(&Symmetric::new(k).diagonal(), &Symmetric::new(m).diagonal())
}

/// `max_i |K_ii| / M_ii` of the diagonals `k` and `m` (the finite ratios; 1
/// if none is positive).
fn scale_of_diagonals(k: &[f64], m: &[f64]) -> f64 {
    let s = k.iter().zip(m).map(|(a, b)| a.abs() / b).filter(|v| v.is_finite()).fold(0.0f64, f64::max);
    if s > 0.0 {
        s
    } else {
        1.0
    }
}

/// Eigenpairs `(lambda, phi)` as the methods return them (unsorted).
type Pairs = Vec<(f64, Vec<f64>)>;
