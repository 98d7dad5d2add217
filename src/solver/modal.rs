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
//! Frequencies are `f = sign(lambda) sqrt(|lambda|) / (2 pi)` [Hz] for the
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
//!   ([`SparseSolver`]: Cholesky, sparse LU when the shifted matrix is indefinite).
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
//! the sparse saddle-point matrix `[K - sigma M, G^T; G, 0]` ([`Constrained`]).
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

use super::constraints::independent_rows;
use super::linear::{Factor, LinearError, SparseSolver};
use super::saddle::{Saddle, Scaling};
use super::statics::{self, StaticError, StaticOptions};
use crate::model::{Model, SparseTangent};
use faer::linalg::triangular_solve::{solve_lower_triangular_in_place, solve_upper_triangular_in_place};
use faer::{Col, Mat, MatRef, Par, Side};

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
    /// `sign(lambda) sqrt(|lambda|) / (2 pi)` [Hz], ascending.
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

/// `f = sign(lambda) sqrt(|lambda|) / (2 pi)` [Hz] of an eigenvalue `lambda = omega^2`.
pub fn frequency_hz(lambda: f64) -> f64 {
    lambda.signum() * lambda.abs().sqrt() / (2.0 * std::f64::consts::PI)
}

/// The shift `sigma = sign(f) (2 pi f)^2` [rad^2/s^2] of a frequency `f` [Hz]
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
/// load factor `factor` (see [`stiffness_about`]).
pub fn solve(model: &Model, u: &[f64], factor: f64, opts: &ModalOptions) -> Result<ModalSolution, ModalError> {
    if model.n_free() == 0 {
        return Err(ModalError::NothingFree);
    }
    let k = stiffness_about(model, u, factor);
    let m = model.mass_matrix();
    eigen(&k, &m, opts)
}

/// Eigenpairs of a model with bodies, joints or springs (MULTIBODY.md)
/// linearized about the system displacements `x` (the plates' free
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
/// joints: a pendulum's `m g / d`), `K_mb` the springs' and body torques'
/// tangent ([`crate::model::Multibody::tangent_entries`]) and `M` the plates'
/// and the bodies' constant mass (`K` is symmetrized, as in [`eigen`]; its
/// asymmetry is reported as the plates' tangent's). The two methods:
///
/// - dense: on `N`, an orthonormal basis of the null space of `G` from a
///   column-pivoted QR of `G^T` (a column counts when its `|R_kk|` exceeds
///   1e-10 of the largest), `N^T K N y = lambda N^T M N y`, `phi = N y`; for
///   at most [`DENSE_MAX`] system coordinates;
/// - shift-invert: the block Krylov iteration of [`eigen`] on the constrained
///   inverse ([`Constrained`]), the sparse saddle-point matrix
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
    let z = model.reference().absolute(x);
    // K and M over the system's coordinates, as entries.
    let plate_tangent = stiffness_about(model, &u, factor);
    let stiffness_asymmetry = plate_tangent.asymmetry();
    let mut k: Vec<(usize, usize, f64)> = symmetric_part(&plate_tangent).entries().filter(|e| e.2 != 0.0).collect();
    let mut m: Vec<(usize, usize, f64)> = model.mass_matrix().entries().filter(|e| e.2 != 0.0).collect();
    m.extend(model.multibody.mass_entries(nf));
    let (equations, _) = model.constraint_equations();
    for (e, l) in equations.iter().zip(mu) {
        e.hessian_entries(&z, *l, &mut k);
    }
    for (i, j, kij) in model.multibody.tangent_entries(nf, 0.0, factor, &z) {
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

/// The dense method of [`solve_system`]: the `modes` eigenpairs nearest
/// `sigma` of `(k, m)` (dense, symmetric) on the null space of the rows `rows`.
fn dense_on_null_space(
    k: &Mat<f64>,
    m: &Mat<f64>,
    rows: &[Vec<(usize, f64)>],
    sigma: f64,
    modes: usize,
) -> Result<Pairs, ModalError> {
    let n = k.nrows();
    let nc = rows.len();
    let basis = if nc == 0 {
        Mat::<f64>::identity(n, n)
    } else {
        let mut gt = Mat::<f64>::zeros(n, nc);
        for (c, row) in rows.iter().enumerate() {
            for &(i, g) in row {
                gt[(i, c)] += g;
            }
        }
        let qr = gt.col_piv_qr();
        let r = qr.R();
        let big = (0..nc.min(n)).map(|i| r[(i, i)].abs()).fold(0.0f64, f64::max);
        let rank = (0..nc.min(n)).filter(|&i| r[(i, i)].abs() > 1e-10 * big).count();
        let q = qr.compute_Q();
        q.as_ref().subcols(rank, n - rank).to_owned()
    };
    let nr = basis.ncols();
    if nr == 0 {
        return Err(ModalError::Numerical("the joints leave no motion: every coordinate is held".to_string()));
    }
    if modes == 0 || modes > nr {
        return Err(ModalError::Modes { modes, n: nr });
    }
    let kr = basis.transpose() * k * &basis;
    let mr = basis.transpose() * m * &basis;
    let kr = Mat::<f64>::from_fn(nr, nr, |i, j| 0.5 * (kr[(i, j)] + kr[(j, i)]));
    let mr = Mat::<f64>::from_fn(nr, nr, |i, j| 0.5 * (mr[(i, j)] + mr[(j, i)]));
    let pairs = dense_pencil(kr, mr, sigma, modes)?;
    Ok(pairs
        .into_iter()
        .map(|(lambda, y)| {
            let yc = Mat::<f64>::from_fn(nr, 1, |i, _| y[i]);
            let phi = &basis * &yc;
            (lambda, (0..n).map(|i| phi[(i, 0)]).collect())
        })
        .collect())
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
    let mut col = vec![0.0; n];
    let mut nu = vec![0.0; rows.len()];
    for j in 0..cols.ncols() {
        for (i, c) in col.iter_mut().enumerate() {
            *c = cols[(i, j)];
        }
        saddle.solve(&mut col, None, 1.0, &mut nu).map_err(err)?;
        for (i, c) in col.iter().enumerate() {
            cols[(i, j)] = *c;
        }
    }
    Ok(())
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
            let mut op = Shifted { k: &k, m, solver: SparseSolver::new(), factor: None };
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

/// Eigenvalues (ascending) and orthonormal eigenvectors of the symmetric
/// matrix `a` (its lower triangle is read): Householder tridiagonalization and
/// the implicit QR algorithm.
///
/// faer's default switches to divide and conquer above 128 rows; in faer 0.24.4
/// that path returned wrong eigenpairs on the M1 matrix `C` (10 x 10 elements,
/// n = 1200: residuals `1e-5 ||C||`, a double eigenvalue split by 3e-4), where
/// the QR algorithm is accurate to `1e-15 ||C||`. The QR path is forced here
/// (about twice as slow).
fn symmetric_eigen(a: MatRef<'_, f64>) -> Result<(Vec<f64>, Mat<f64>), ModalError> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::evd::{self, ComputeEigenvectors, SelfAdjointEvdParams};
    let n = a.nrows();
    let mut params: SelfAdjointEvdParams = faer::auto!(f64);
    params.recursion_threshold = usize::MAX;
    let mut u = Mat::zeros(n, n);
    let mut s = faer::diag::Diag::<f64>::zeros(n);
    let mut mem =
        MemBuffer::new(evd::self_adjoint_evd_scratch::<f64>(n, ComputeEigenvectors::Yes, Par::Seq, params.into()));
    evd::self_adjoint_evd(a, s.as_mut(), Some(u.as_mut()), Par::Seq, MemStack::new(&mut mem), params.into())
        .map_err(|e| ModalError::Numerical(format!("the symmetric eigendecomposition failed ({e:?})")))?;
    let sv = s.column_vector();
    Ok(((0..n).map(|i| sv[i]).collect(), u))
}

fn to_dense(a: &SparseTangent) -> Mat<f64> {
    to_dense_entries(a.n, &a.entries().collect::<Vec<_>>())
}

/// The dense `n x n` matrix of `(row, column, value)` entries (repeated
/// positions summed).
fn to_dense_entries(n: usize, entries: &[(usize, usize, f64)]) -> Mat<f64> {
    let mut d = Mat::zeros(n, n);
    for &(i, j, v) in entries {
        d[(i, j)] += v;
    }
    d
}

/// The dense method on the Jacobi-scaled pencil `S K S`, `S M S`
/// (`S = diag(M)^-1/2`): `S M S = L L^T`, `C = L^-1 S K S L^-T = Y diag(lambda) Y^T`,
/// `phi = S L^-T Y`; the `modes` eigenvalues nearest `sigma`.
///
/// The scaling changes no eigenvalue but matters: the slope and twist
/// coordinates make `M` ill-conditioned (entries scale with powers of the element
/// size), and without it `L^-1` amplifies the round-off of `C` far beyond
/// `eps lambda_max` (measured on M1, 10 x 10: frequency errors of 3e-4 instead of 1e-13).
fn dense(k: &SparseTangent, m: &SparseTangent, sigma: f64, modes: usize) -> Result<Pairs, ModalError> {
    dense_pencil(to_dense(k), to_dense(m), sigma, modes)
}

/// [`dense`] on dense matrices `k` (symmetric) and `m` (symmetric positive
/// definite).
fn dense_pencil(k: Mat<f64>, m: Mat<f64>, sigma: f64, modes: usize) -> Result<Pairs, ModalError> {
    let n = k.nrows();
    let scale: Vec<f64> = (0..n).map(|c| if m[(c, c)] > 0.0 { 1.0 / m[(c, c)].sqrt() } else { 1.0 }).collect();
    let scaled = |mut d: Mat<f64>| {
        for j in 0..n {
            for i in 0..n {
                d[(i, j)] *= scale[i] * scale[j];
            }
        }
        d
    };
    let llt = scaled(m)
        .llt(Side::Lower)
        .map_err(|e| ModalError::Numerical(format!("the mass matrix is not positive definite ({e:?})")))?;
    let l = llt.L();
    // X = L^-1 K, then C = L^-1 X^T = L^-1 K L^-T (K symmetric).
    let mut x = scaled(k);
    solve_lower_triangular_in_place(l, x.as_mut(), Par::Seq);
    let mut c = x.transpose().to_owned();
    drop(x);
    solve_lower_triangular_in_place(l, c.as_mut(), Par::Seq);
    for j in 0..n {
        for i in j + 1..n {
            let v = 0.5 * (c[(i, j)] + c[(j, i)]);
            c[(i, j)] = v;
            c[(j, i)] = v;
        }
    }
    let (lambda, u) = symmetric_eigen(c.as_ref())?;
    drop(c);
    let mut idx: Vec<usize> = (0..n).collect();
    idx.sort_by(|&a, &b| (lambda[a] - sigma).abs().total_cmp(&(lambda[b] - sigma).abs()));
    idx.truncate(modes);
    let mut y = Mat::zeros(n, modes);
    for (j, &i) in idx.iter().enumerate() {
        y.col_mut(j).copy_from(u.col(i));
    }
    solve_upper_triangular_in_place(l.transpose(), y.as_mut(), Par::Seq);
    Ok(idx
        .iter()
        .enumerate()
        .map(|(j, &i)| (lambda[i], y.col_as_slice(j).iter().zip(&scale).map(|(v, s)| v * s).collect()))
        .collect())
}

/// Shift-invert block size for `modes` wanted of `n`: `modes + max(modes/2, 6)`,
/// at most `n` (more than the six rigid-body modes, so that a multiple
/// eigenvalue is found with its whole eigenspace).
fn block_size(modes: usize, n: usize) -> usize {
    (modes + (modes / 2).max(6)).min(n)
}

/// Eigenpairs `(lambda, phi)` as the methods return them (unsorted).
type Pairs = Vec<(f64, Vec<f64>)>;

/// What the shift-invert iteration returns: the pairs, the shift finally
/// used, the cycles and the solves.
struct ShiftInvertResult {
    pairs: Pairs,
    sigma: f64,
    cycles: usize,
    solves: usize,
}

/// A small deterministic generator for start vectors (xorshift64*).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let v = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (v >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }

    fn fill(&mut self, v: &mut [f64]) {
        v.iter_mut().for_each(|x| *x = self.next());
    }
}

/// A symmetric sparse matrix without its exact zeros, for fast products:
/// the mass matrix `M = m (x) I3` fills only a third of the tangent's pattern
/// (no coupling between the X, Y and Z components).
struct Symmetric {
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
}

impl Symmetric {
    /// The non-zero entries of `a`.
    fn new(a: &SparseTangent) -> Self {
        let mut col_ptr = Vec::with_capacity(a.n + 1);
        let (mut row_idx, mut values) = (Vec::new(), Vec::new());
        col_ptr.push(0);
        for c in 0..a.n {
            for p in a.col_ptr[c]..a.col_ptr[c + 1] {
                if a.values[p] != 0.0 {
                    row_idx.push(a.row_idx[p]);
                    values.push(a.values[p]);
                }
            }
            col_ptr.push(row_idx.len());
        }
        Self { col_ptr, row_idx, values }
    }

    /// The symmetric `n x n` matrix of `(row, column, value)` entries
    /// (repeated positions summed; both triangles given).
    fn from_entries(n: usize, entries: &[(usize, usize, f64)]) -> Self {
        let mut sorted: Vec<(usize, usize, f64)> = entries.iter().map(|&(i, j, v)| (j, i, v)).collect();
        sorted.sort_unstable_by_key(|a| (a.0, a.1));
        let mut col_ptr = vec![0; n + 1];
        let (mut row_idx, mut values): (Vec<usize>, Vec<f64>) = (Vec::new(), Vec::new());
        let mut last: Option<(usize, usize)> = None;
        for (c, r, v) in sorted {
            if last == Some((c, r)) {
                *values.last_mut().expect("an entry") += v;
            } else {
                row_idx.push(r);
                values.push(v);
                col_ptr[c + 1] += 1;
                last = Some((c, r));
            }
        }
        for c in 0..n {
            col_ptr[c + 1] += col_ptr[c];
        }
        Self { col_ptr, row_idx, values }
    }

    /// The diagonal.
    fn diagonal(&self) -> Vec<f64> {
        (0..self.col_ptr.len() - 1)
            .map(|c| {
                let (a, b) = (self.col_ptr[c], self.col_ptr[c + 1]);
                self.row_idx[a..b].iter().zip(&self.values[a..b]).filter(|(r, _)| **r == c).map(|(_, v)| v).sum()
            })
            .collect()
    }

    /// `y = A x`, as `y_c = sum_r A_rc x_r` (column `c` is row `c`).
    fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        for (c, yc) in y.iter_mut().enumerate() {
            let (a, b) = (self.col_ptr[c], self.col_ptr[c + 1]);
            *yc = self.row_idx[a..b].iter().zip(&self.values[a..b]).map(|(r, v)| v * x[*r]).sum();
        }
    }
}

/// `sqrt(x^T M x)`, with `mx` as work space.
fn m_norm(m: &Symmetric, x: &[f64], mx: &mut [f64]) -> f64 {
    m.mul_vec(x, mx);
    x.iter().zip(mx.iter()).map(|(a, b)| a * b).sum::<f64>().max(0.0).sqrt()
}

/// A block of `M`-orthonormal vectors `V` with their `M`-images `M V` and
/// operator images `A V`, `A = (K - sigma M)^-1 M`.
struct Basis {
    v: Mat<f64>,
    mv: Mat<f64>,
    w: Mat<f64>,
}

impl Basis {
    fn new(n: usize, k: usize) -> Self {
        Self { v: Mat::zeros(n, k), mv: Mat::zeros(n, k), w: Mat::zeros(n, k) }
    }

    /// `M`-orthonormalize column `j` of `v` against columns `0..j` (two
    /// classical Gram–Schmidt passes with the stored `M V`: `c = (M V)^T v_j`,
    /// `v_j -= V c`) and store `M v_j` (the only product with `M`); `false` if
    /// `v_j` is numerically dependent on the earlier columns.
    fn orthonormalize(&mut self, j: usize, m: &Symmetric) -> bool {
        let mut removed = 0.0;
        for _ in 0..2 {
            let coef: Col<f64> = self.mv.subcols(0, j).transpose() * self.v.col(j);
            let proj: Col<f64> = self.v.subcols(0, j) * &coef;
            for (x, p) in self.v.col_as_slice_mut(j).iter_mut().zip(proj.iter()) {
                *x -= p;
            }
            removed += coef.iter().map(|c| c * c).sum::<f64>();
        }
        let (vj, mvj) = (self.v.col_as_slice(j).to_vec(), self.mv.col_as_slice_mut(j));
        m.mul_vec(&vj, mvj);
        let left = vj.iter().zip(mvj.iter()).map(|(a, b)| a * b).sum::<f64>();
        // ||v_j||_M^2 before = removed + left (Pythagoras, V M-orthonormal).
        if !(left.is_finite() && left > 0.0 && left > 1e-20 * (removed + left)) {
            return false;
        }
        let norm = left.sqrt();
        self.v.col_as_slice_mut(j).iter_mut().for_each(|x| *x /= norm);
        self.mv.col_as_slice_mut(j).iter_mut().for_each(|x| *x /= norm);
        true
    }

    /// `w_j = A_sigma^-1 (M v_j)` for the columns `start..start + count`.
    fn images(&mut self, op: &mut dyn ShiftedSolve, start: usize, count: usize) -> Result<(), ModalError> {
        let mut rhs = self.mv.subcols(start, count).to_owned();
        op.solve(&mut rhs)?;
        self.w.subcols_mut(start, count).copy_from(&rhs);
        Ok(())
    }

    /// Fill column `j` of `v` with a random vector in the operator's range:
    /// random entries, mapped by `A_sigma^-1 M` when the range is the joints'
    /// motions (so that the basis stays in it); the solves spent.
    fn random(
        &mut self,
        j: usize,
        rng: &mut Rng,
        m: &Symmetric,
        op: &mut dyn ShiftedSolve,
    ) -> Result<usize, ModalError> {
        rng.fill(self.v.col_as_slice_mut(j));
        if !op.constrained() {
            return Ok(0);
        }
        let n = self.v.nrows();
        let mut mv = Mat::<f64>::zeros(n, 1);
        m.mul_vec(self.v.col_as_slice(j), mv.col_as_slice_mut(0));
        op.solve(&mut mv)?;
        self.v.col_mut(j).copy_from(mv.col(0));
        Ok(1)
    }
}

/// The linear solve of the shift-invert iteration, `y <- A_sigma^-1 y`: with
/// `A_sigma = K - sigma M` on a plate without joints ([`Shifted`]), and the
/// constrained inverse (the `x` block of the inverse of the saddle-point
/// matrix) with them ([`Constrained`]).
trait ShiftedSolve {
    /// Factorize for the shift `sigma` [rad^2/s^2].
    fn factor(&mut self, sigma: f64) -> Result<(), ModalError>;
    /// `rhs <- A_sigma^-1 rhs`, column by column, with the last factorization.
    fn solve(&mut self, rhs: &mut Mat<f64>) -> Result<(), ModalError>;
    /// `true` if the operator's range is a subspace (the motions the joints
    /// allow), into which start vectors must be mapped.
    fn constrained(&self) -> bool;
}

/// `K - sigma M` of one sparsity pattern, by the sparse symmetric solver.
struct Shifted<'a> {
    k: &'a SparseTangent,
    m: &'a SparseTangent,
    solver: SparseSolver,
    factor: Option<Factor>,
}

impl ShiftedSolve for Shifted<'_> {
    fn factor(&mut self, sigma: f64) -> Result<(), ModalError> {
        let mut shifted = self.k.clone();
        for (a, mv) in shifted.values.iter_mut().zip(&self.m.values) {
            *a -= sigma * mv;
        }
        self.factor = Some(self.solver.factor(&shifted, true)?);
        Ok(())
    }

    fn solve(&mut self, rhs: &mut Mat<f64>) -> Result<(), ModalError> {
        Ok(self.factor.as_ref().expect("factorized before solving").solve_columns(rhs.as_mut())?)
    }

    fn constrained(&self) -> bool {
        false
    }
}

/// The constrained eigenproblem's shifted solve,
///
/// ```text
/// [ K - sigma M   G^T ] [ x  ]   [ y ]
/// [ G             0   ] [ nu ] = [ 0 ]
/// ```
///
/// by [`Saddle`] with [`Scaling::Jacobi`]: `x` is the constrained inverse
/// applied to `y`, with `G x = 0`.
struct Constrained<'a> {
    n: usize,
    k: &'a [(usize, usize, f64)],
    m: &'a [(usize, usize, f64)],
    rows: &'a [Vec<(usize, f64)>],
    saddle: Saddle,
}

impl<'a> Constrained<'a> {
    fn new(
        n: usize,
        k: &'a [(usize, usize, f64)],
        m: &'a [(usize, usize, f64)],
        rows: &'a [Vec<(usize, f64)>],
    ) -> Self {
        Self { n, k, m, rows, saddle: Saddle::new(Scaling::Jacobi) }
    }
}

impl ShiftedSolve for Constrained<'_> {
    fn factor(&mut self, sigma: f64) -> Result<(), ModalError> {
        let mut entries: Vec<(usize, usize, f64)> = Vec::with_capacity(self.k.len() + self.m.len());
        entries.extend(self.k.iter().copied());
        entries.extend(self.m.iter().map(|&(i, j, v)| (i, j, -sigma * v)));
        self.saddle.factor(self.n, entries, self.rows).map_err(|e| {
            ModalError::Numerical(format!(
                "shift-invert: the saddle-point matrix of K - sigma M and the joints: {e}; \
                 if the shift is an eigenvalue, choose another"
            ))
        })
    }

    fn solve(&mut self, rhs: &mut Mat<f64>) -> Result<(), ModalError> {
        let mut col = vec![0.0; self.n];
        let mut nu = vec![0.0; self.rows.len()];
        for j in 0..rhs.ncols() {
            for (i, c) in col.iter_mut().enumerate() {
                *c = rhs[(i, j)];
            }
            self.saddle.solve(&mut col, None, 1.0, &mut nu)?;
            for (i, c) in col.iter().enumerate() {
                rhs[(i, j)] = *c;
            }
        }
        Ok(())
    }

    fn constrained(&self) -> bool {
        true
    }
}

/// The shift-invert block Krylov iteration (module docs); the `modes`
/// eigenpairs nearest `sigma` (re-placed once when it is the default), the
/// shift used, the cycles and the solves spent.
///
/// `op` is the shifted solve, `m` the mass matrix (of `n` rows) and `dim` the
/// dimension of the space the modes live in (`n`, or `n` less the
/// constraints).
fn shift_invert(
    op: &mut dyn ShiftedSolve,
    m: &Symmetric,
    dim: usize,
    sigma: f64,
    opts: &ModalOptions,
) -> Result<ShiftInvertResult, ModalError> {
    let n = m.col_ptr.len() - 1;
    let nev = opts.modes;
    let b = block_size(nev, dim);
    let kmax = (BLOCKS * b).min(dim);
    let mut sigma = sigma;
    op.factor(sigma)?;
    // The default shift may be re-placed once, closer to the wanted spectrum.
    let mut may_reshift = opts.shift.is_none();
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut solves = 0;
    let mut basis = Basis::new(n, kmax);
    // The start block: random, M-orthonormal.
    for j in 0..b {
        let mut tries = 0;
        loop {
            solves += basis.random(j, &mut rng, m, op)?;
            if basis.orthonormalize(j, m) {
                break;
            }
            tries += 1;
            if tries > 10 {
                return Err(ModalError::Numerical("could not build an M-orthonormal start block".to_string()));
            }
        }
    }
    basis.images(op, 0, b)?;
    solves += b;
    let mut last_residual = f64::INFINITY;
    let mut last_converged = 0;
    let mut mx = vec![0.0; n];
    for cycle in 1..=opts.max_cycles {
        let mut filled = b;
        // Grow the block Krylov basis: each new block is the M-orthonormalized
        // image of the previous one.
        while filled < kmax {
            let blk = b.min(kmax - filled);
            let src = filled - b;
            let mut added = 0;
            for t in 0..blk {
                let col = filled + added;
                let image = basis.w.col(src + t).to_owned();
                basis.v.col_mut(col).copy_from(&image);
                let mut tries = 0;
                while !basis.orthonormalize(col, m) {
                    // A dependent image (an invariant subspace was found):
                    // replace it by a fresh random direction.
                    tries += 1;
                    if tries > 10 {
                        break;
                    }
                    solves += basis.random(col, &mut rng, m, op)?;
                }
                if tries <= 10 {
                    added += 1;
                }
            }
            if added == 0 {
                break;
            }
            basis.images(op, filled, added)?;
            solves += added;
            filled += added;
        }
        let v = basis.v.subcols(0, filled);
        let mv = basis.mv.subcols(0, filled);
        let w = basis.w.subcols(0, filled);
        // Rayleigh–Ritz: T = V^T M A V = (M V)^T W, symmetrized.
        let mut t: Mat<f64> = mv.transpose() * w;
        for j in 0..filled {
            for i in j + 1..filled {
                let s = 0.5 * (t[(i, j)] + t[(j, i)]);
                t[(i, j)] = s;
                t[(j, i)] = s;
            }
        }
        let (s, u) = symmetric_eigen(t.as_ref())?;
        let mut order: Vec<usize> = (0..filled).collect();
        order.sort_by(|&a, &c| s[c].abs().total_cmp(&s[a].abs()));
        order.truncate(b);
        let theta: Vec<f64> = order.iter().map(|&i| s[i]).collect();
        let mut y = Mat::zeros(filled, b);
        for (j, &i) in order.iter().enumerate() {
            y.col_mut(j).copy_from(u.col(i));
        }
        let x: Mat<f64> = v * &y;
        let ax: Mat<f64> = w * &y;
        // Residuals of the wanted pairs: ||A x - theta x||_M / |theta|.
        let mut r = vec![0.0; n];
        let mut worst = 0.0f64;
        let mut converged = 0;
        for j in 0..nev {
            for ((ri, a), xi) in r.iter_mut().zip(ax.col_as_slice(j)).zip(x.col_as_slice(j)) {
                *ri = a - theta[j] * xi;
            }
            let res = m_norm(m, &r, &mut mx) / theta[j].abs();
            worst = worst.max(res);
            if res <= opts.tolerance {
                converged += 1;
            }
        }
        if opts.verbose {
            eprintln!(
                "  modal cycle {cycle}: basis {filled}, {converged} of {nev} converged, largest residual {worst:.3e}"
            );
        }
        if converged == nev || filled == dim {
            let pairs = (0..nev).map(|j| (sigma + 1.0 / theta[j], x.col_as_slice(j).to_vec())).collect();
            return Ok(ShiftInvertResult { pairs, sigma, cycles: cycle, solves });
        }
        last_residual = worst;
        last_converged = converged;
        let mut mxb: Mat<f64> = mv * &y;
        let (mut x, mut ax) = (x, ax);
        // Restart from the Ritz vectors, re-M-orthonormalized by Cholesky QR
        // (X <- X R^-1, and the same for M X and A X, keeps the images exact).
        let g: Mat<f64> = x.transpose() * &mxb;
        if let Ok(llt) = g.llt(Side::Lower) {
            let l = llt.L();
            for a in [&mut x, &mut mxb, &mut ax] {
                let mut at = a.transpose().to_owned();
                solve_lower_triangular_in_place(l, at.as_mut(), Par::Seq);
                *a = at.transpose().to_owned();
            }
        }
        basis.v.subcols_mut(0, b).copy_from(&x);
        basis.mv.subcols_mut(0, b).copy_from(&mxb);
        basis.w.subcols_mut(0, b).copy_from(&ax);
        // The images are accurate to about eps max|theta| = eps / |sigma - lambda_nearest|,
        // so relative to the farthest wanted theta the residual cannot fall below
        // about eps |lambda_w - sigma| / |sigma|: far too high when the default shift
        // (1e-9 of the eigenvalue scale) lies very close to zero compared with the
        // wanted eigenvalues. Once they are known roughly, the default shift moves
        // once to -1e-3 max |lambda_wanted| (that floor becomes about 1e3 eps).
        if may_reshift && worst <= RESHIFT_RESIDUAL {
            may_reshift = false;
            let farthest = theta[..nev].iter().map(|t| (sigma + 1.0 / t).abs()).fold(0.0f64, f64::max);
            if sigma.abs() < 1e-4 * farthest {
                sigma = -1e-3 * farthest;
                op.factor(sigma)?;
                if opts.verbose {
                    eprintln!("  modal: shift moved to {sigma:.6e} (1e-3 of the farthest wanted eigenvalue)");
                }
                basis.images(op, 0, b)?;
                solves += b;
            }
        }
    }
    Err(ModalError::NoConvergence {
        cycles: opts.max_cycles,
        converged: last_converged,
        modes: nev,
        residual: last_residual,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    /// The M2 plate (clamped square) on `n x n` elements with extra TOML lines.
    fn clamped(n: usize, extra: &str) -> Model {
        let src =
            crate::scenario::builtin("m2").unwrap().replace("elements = [10, 10]", &format!("elements = [{n}, {n}]"));
        Scenario::parse(&format!("{src}\n{extra}"), "m2").unwrap().build_model()
    }

    #[test]
    fn frequencies_and_shifts_convert_both_ways() {
        for f in [-3.0, 0.0, 1e-3, 47.98] {
            assert!((frequency_hz(shift_of_frequency(f)) - f).abs() <= 1e-12 * f.abs());
        }
        assert!(frequency_hz(-4.0 * std::f64::consts::PI.powi(2)) == -1.0);
        for name in Method::NAMES {
            assert_eq!(Method::parse(name).unwrap().name(), name);
        }
        assert_eq!(Method::Auto.resolve(DENSE_AUTO_LIMIT, 10), Method::Dense);
        assert_eq!(Method::Auto.resolve(DENSE_AUTO_LIMIT + 1, 10), Method::ShiftInvert);
        // Modes close to n: the Krylov basis would be the whole space.
        assert_eq!(Method::Auto.resolve(2000, 400), Method::Dense);
        assert_eq!(Method::Dense.resolve(1_000_000, 1), Method::Dense);
    }

    #[test]
    fn every_mode_of_a_small_model_by_both_methods() {
        // 2 x 2 clamped: only the centre node is free (12 coordinates); all 12
        // modes, so shift-invert's basis is the whole space.
        let model = clamped(2, "");
        assert_eq!(model.n_free(), 12);
        let u = vec![0.0; model.n_coords()];
        let opts = |method| ModalOptions { modes: 12, method, ..Default::default() };
        let d = solve(&model, &u, 0.0, &opts(Method::Dense)).unwrap();
        let s = solve(&model, &u, 0.0, &opts(Method::ShiftInvert)).unwrap();
        for (a, b) in d.eigenvalues.iter().zip(&s.eigenvalues) {
            assert!((a / b - 1.0).abs() < 1e-9, "{a} {b}");
        }
        assert!(d.max_residual < 1e-12 && s.max_residual < 1e-9, "{} {}", d.max_residual, s.max_residual);
        let e = solve(&model, &u, 0.0, &ModalOptions { modes: 13, ..Default::default() }).unwrap_err();
        assert!(e.to_string().contains("12 free coordinates"), "{e}");
    }

    #[test]
    fn an_explicit_shift_finds_the_modes_nearest_it() {
        let model = clamped(6, "");
        let u = vec![0.0; model.n_coords()];
        let low = solve(&model, &u, 0.0, &ModalOptions { modes: 10, ..Default::default() }).unwrap();
        // Between modes 5 and 6 (0-based 4 and 5): the four nearest are 3..6.
        let f = 0.5 * (low.frequencies_hz[4] + low.frequencies_hz[5]);
        for method in [Method::Dense, Method::ShiftInvert] {
            let opts = ModalOptions { modes: 4, shift: Some(shift_of_frequency(f)), method, ..Default::default() };
            let near = solve(&model, &u, 0.0, &opts).unwrap();
            for (a, b) in near.eigenvalues.iter().zip(&low.eigenvalues[3..7]) {
                assert!((a / b - 1.0).abs() < 1e-9, "{method:?}: {a} {b}");
            }
        }
    }

    #[test]
    fn a_plate_on_a_sprung_hub_by_both_methods_with_the_joints_kept() {
        // A 4 x 4 plate clamped at x0 to a hub on a revolute joint with a
        // torsion spring, about the reference: dense on the joints' null space
        // and shift-invert on the saddle-point matrix give the same pairs, and
        // every shape moves as the joints allow. (Measured: the eigenvalues agree
        // to 6e-10; shift-invert's match their Rayleigh quotients to 2e-12,
        // the dense ones to 6e-10: its null-space basis mixes the scales of
        // positions and slopes.)
        let src = r#"[plate]
size = [0.3, 0.2]
thickness = 0.01
elements = [4, 4]

[material]
youngs_modulus = 2.0e9
poisson_ratio = 0.3
density = 2700.0

[[body]]
name = "hub"
mass = 2.0
inertia = [0.01, 0.02, 0.03]
position = [-0.05, 0.1, 0.0]

[[joint]]
name = "axle"
kind = "revolute"
a = { body = "hub" }
at = [-0.05, 0.1, 0.0]
axis = [0.0, 1.0, 0.0]
stiffness = 50.0

[[joint]]
name = "root"
kind = "clamp"
a = { plate = "plate", edge = "x0" }
b = { body = "hub" }

[analysis]
kind = "modal"
modes = 8
"#;
        let model = Scenario::parse(src, "hub.toml").unwrap().build_model();
        let n = model.n_system();
        let (x, mu) = (vec![0.0; n], vec![0.0; model.constraint_equations().0.len()]);
        let opts = |method| ModalOptions { modes: 8, method, ..Default::default() };
        let d = solve_system(&model, &x, &mu, 0.0, &opts(Method::Dense)).unwrap();
        let s = solve_system(&model, &x, &mu, 0.0, &opts(Method::ShiftInvert)).unwrap();
        assert_eq!((d.method, s.method), (Method::Dense, Method::ShiftInvert));
        println!(
            "hub: dense {:?} Hz (residual {:.1e})\n     shift-invert {:?} Hz (residual {:.1e})",
            d.frequencies_hz, d.max_residual, s.frequencies_hz, s.max_residual
        );
        assert!(d.max_residual < 1e-10 && s.max_residual < 1e-9, "{} {}", d.max_residual, s.max_residual);
        // The hub turns on its spring (the lowest mode, well above zero).
        assert!(d.frequencies_hz[0] > 0.1, "{}", d.frequencies_hz[0]);
        for (a, b) in d.eigenvalues.iter().zip(&s.eigenvalues) {
            assert!((a / b - 1.0).abs() < 1e-9, "{a} against {b}");
        }
        // G phi = 0 (relative to the shape's size), Phi^T M Phi = I, and the
        // Rayleigh quotient phi^T K phi / phi^T M phi (K: the plate's and the
        // spring's stiffness; no prestress about the reference) is the eigenvalue.
        let (equations, _) = model.constraint_equations();
        let z = model.reference().0;
        let nf = model.n_free();
        let mut m = model.mass_matrix().entries().collect::<Vec<_>>();
        m.extend(model.multibody.mass_entries(nf));
        let m = Symmetric::from_entries(n, &m);
        let mut k: Vec<_> = stiffness_about(&model, &vec![0.0; model.n_coords()], 0.0).entries().collect();
        k.extend(model.multibody.tangent_entries(nf, 0.0, 0.0, &z));
        let k = Symmetric::from_entries(n, &k);
        let (mut mphi, mut kphi) = (vec![0.0; n], vec![0.0; n]);
        for (i, phi) in s.shapes.iter().enumerate() {
            k.mul_vec(phi, &mut kphi);
            let rq: f64 = phi.iter().zip(&kphi).map(|(a, b)| a * b).sum();
            assert!((rq / s.eigenvalues[i] - 1.0).abs() < 1e-10, "mode {i}: {rq} against {}", s.eigenvalues[i]);
            let size = phi.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let mut grad = Vec::new();
            for e in &equations {
                grad.clear();
                e.gradient(&z, &mut grad);
                let g: f64 = grad.iter().map(|&(k, gk)| gk * phi[k]).sum();
                assert!(g.abs() < 1e-10 * size, "mode {i}: G phi = {g:e}");
            }
            m.mul_vec(phi, &mut mphi);
            for (j, psi) in s.shapes.iter().enumerate() {
                let p: f64 = psi.iter().zip(&mphi).map(|(a, b)| a * b).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((p - want).abs() < 1e-9, "phi_{j}^T M phi_{i} = {p}");
            }
        }
    }

    #[test]
    fn a_follower_load_about_a_static_state_is_solved_for_the_symmetric_part() {
        // A small follower pressure on the clamped plate: the tangent is not
        // symmetric, and the frequencies stay close to the dead-load ones.
        let follower = clamped(4, "[[load]]\nkind = \"pressure\"\nvalue = 100.0\nfollower = true\n");
        let dead = clamped(4, "[[load]]\nkind = \"pressure\"\nvalue = 100.0\n");
        let sopts = StaticOptions { load_steps: 1, ..Default::default() };
        let opts = ModalOptions { modes: 4, ..Default::default() };
        let f = solve(&follower, &static_state(&follower, &sopts).unwrap().u, 1.0, &opts).unwrap();
        let d = solve(&dead, &static_state(&dead, &sopts).unwrap().u, 1.0, &opts).unwrap();
        assert!(f.stiffness_asymmetry > 0.0 && d.stiffness_asymmetry == 0.0, "{}", f.stiffness_asymmetry);
        for (a, b) in f.frequencies_hz.iter().zip(&d.frequencies_hz) {
            assert!((a / b - 1.0).abs() < 1e-3, "{a} {b}");
        }
    }
}
