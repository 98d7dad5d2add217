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
//!   (1.0 s at n = 1200 on this project's machine) and about `4 n^2` doubles of
//!   memory. `auto` uses it up to [`DENSE_AUTO_LIMIT`] free coordinates (see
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
//! - shift-invert: any size the sparse factorization handles; M1 (ten modes,
//!   four cycles, about 220 solves) took 0.09 s on 10 x 10 (1200 free
//!   coordinates), 0.86 s on 25 x 25 (7500) and 3.5 s on 50 x 50 (30 000, 0.43 GB)
//!   on this project's machine. It finds the modes nearest the shift; a mode far
//!   from it, or a shift on an eigenvalue (singular `K - sigma M`), is the user's
//!   choice to avoid.
//! - `tests/modal.rs`: M1 and M2 (BENCHMARKS.md) on 10 x 10 within 0.044 % and
//!   0.093 % for the first six frequencies with every formulation (identical
//!   numbers: about the unstressed flat plate they share the linear stiffness);
//!   dense and shift-invert agree to 4e-11 (eigenvalues, rigid-body modes
//!   included) and 1e-14 (mode subspaces); `Phi^T M Phi = I` to 6e-15; in-plane
//!   tension raises and compression lowers the bending frequencies as plate
//!   theory says (within 0.02 % for continuum and von Kármán on 8 x 8; local
//!   Cauchy carries the membrane-bending coupling only through its element
//!   rotations and is within 0.75 %, its frequency shift 2.5 to 6.5 % short, O(h^2)).
//!   The README's "Modal analysis" section has the tables.

use super::linear::{Factor, LinearError, SparseSolver};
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
/// linearized about the system displacements `x` (the plate's free
/// coordinates, then the bodies') with the multipliers `mu` at load factor
/// `factor` (`x = 0`, `mu = 0`, `factor = 0` at the reference; a static
/// solution's at a static equilibrium).
///
/// The motions the joints allow are those with `G phi = 0` (`G` the
/// constraints' Jacobian at `x`), spanned by the columns of `N`, an
/// orthonormal basis of the null space of `G` from a column-pivoted QR of
/// `G^T` (a column counts when its `|R_kk|` exceeds 1e-10 of the largest). On it
///
/// ```text
/// N^T (K + mu . g'' + K_mb) N y = lambda N^T M N y,     phi = N y,
/// ```
///
/// with `K` the plate's tangent ([`stiffness_about`]), `mu . g''` the
/// constraints' Hessian weighted by the multipliers (the prestress of the
/// joints: a pendulum's `m g / d`), `K_mb` the springs' and body torques'
/// tangent ([`crate::model::Multibody::tangent_entries`]) and `M` the plate's
/// and the bodies' constant mass (`K` is symmetrized, as in [`eigen`]; its
/// asymmetry is reported as the plate's tangent's). The basis `N` is dense, so this is the
/// dense method ([`Method::Dense`]) whatever `opts.method` says, for at most
/// [`DENSE_MAX`] system coordinates.
pub fn solve_system(
    model: &Model,
    x: &[f64],
    mu: &[f64],
    factor: f64,
    opts: &ModalOptions,
) -> Result<ModalSolution, ModalError> {
    let nf = model.n_free();
    let n = model.n_system();
    if n > DENSE_MAX {
        return Err(ModalError::TooLargeForDense(n));
    }
    let u = model.expand_at(&x[..nf], factor);
    let reference = crate::model::joint::reference(&model.layout(), &model.multibody.bodies);
    let z: Vec<f64> = reference.iter().zip(x).map(|(r, xi)| r + xi).collect();
    // K and M over the system's coordinates.
    let plate_tangent = stiffness_about(model, &u, factor);
    let stiffness_asymmetry = plate_tangent.asymmetry();
    let kp = to_dense(&symmetric_part(&plate_tangent));
    let mp = to_dense(&model.mass_matrix());
    let mut k = Mat::<f64>::zeros(n, n);
    let mut m = Mat::<f64>::zeros(n, n);
    k.as_mut().submatrix_mut(0, 0, nf, nf).copy_from(&kp);
    m.as_mut().submatrix_mut(0, 0, nf, nf).copy_from(&mp);
    for (b, body) in model.multibody.bodies.iter().enumerate() {
        let o = nf + 12 * b;
        let mut e = [0.0; 12];
        let mut col = [0.0; 12];
        for j in 0..12 {
            e.fill(0.0);
            e[j] = 1.0;
            body.mul_mass(&e, &mut col);
            for (i, v) in col.iter().enumerate() {
                m[(o + i, o + j)] = *v;
            }
        }
    }
    let (equations, _) = model.constraint_equations();
    for (e, l) in equations.iter().zip(mu) {
        for &(i, j, h) in &e.bilinear {
            k[(i, j)] += l * h;
            k[(j, i)] += l * h;
        }
    }
    for (i, j, kij) in model.multibody.tangent_entries(nf, 0.0, factor, &z) {
        k[(i, j)] += 0.5 * kij;
        k[(j, i)] += 0.5 * kij;
    }
    // The null space of G.
    let nc = equations.len();
    let basis = if nc == 0 {
        Mat::<f64>::identity(n, n)
    } else {
        let mut gt = Mat::<f64>::zeros(n, nc);
        let mut grad = Vec::new();
        for (c, e) in equations.iter().enumerate() {
            grad.clear();
            e.gradient(&z, &mut grad);
            for &(i, g) in &grad {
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
    if opts.modes == 0 || opts.modes > nr {
        return Err(ModalError::Modes { modes: opts.modes, n: nr });
    }
    let kr = basis.transpose() * &k * &basis;
    let mr = basis.transpose() * &m * &basis;
    let kr = Mat::<f64>::from_fn(nr, nr, |i, j| 0.5 * (kr[(i, j)] + kr[(j, i)]));
    let mr = Mat::<f64>::from_fn(nr, nr, |i, j| 0.5 * (mr[(i, j)] + mr[(j, i)]));
    let scale = (0..nr).map(|i| kr[(i, i)].abs() / mr[(i, i)]).fold(0.0f64, f64::max);
    let sigma = opts.shift.unwrap_or(-DEFAULT_SHIFT_FRACTION * scale);
    let mut pairs = dense_pencil(kr.clone(), mr.clone(), sigma, opts.modes)?;
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut max_residual = 0.0f64;
    let mut out = Vec::with_capacity(pairs.len());
    for (lambda, y) in pairs {
        let yc = Mat::<f64>::from_fn(nr, 1, |i, _| y[i]);
        let (ky, my) = (&kr * &yc, &mr * &yc);
        let res = (0..nr).map(|i| (ky[(i, 0)] - lambda * my[(i, 0)]).powi(2)).sum::<f64>().sqrt();
        let d = (0..nr).map(|i| my[(i, 0)].powi(2)).sum::<f64>().sqrt() * scale;
        max_residual = max_residual.max(if d > 0.0 { res / d } else { res });
        let phi = &basis * &yc;
        let mut phi: Vec<f64> = (0..n).map(|i| phi[(i, 0)]).collect();
        let big = phi.iter().fold(0.0f64, |b, v| if v.abs() > b.abs() { *v } else { b });
        if big < 0.0 {
            phi.iter_mut().for_each(|v| *v = -*v);
        }
        out.push((lambda, phi));
    }
    if out.iter().any(|(l, p)| !l.is_finite() || p.iter().any(|v| !v.is_finite())) {
        return Err(ModalError::Numerical("the eigenpairs hold non-finite values".to_string()));
    }
    let eigenvalues: Vec<f64> = out.iter().map(|p| p.0).collect();
    Ok(ModalSolution {
        frequencies_hz: eigenvalues.iter().map(|&l| frequency_hz(l)).collect(),
        eigenvalues,
        shapes: out.into_iter().map(|p| p.1).collect(),
        method: Method::Dense,
        shift: sigma,
        cycles: 0,
        solves: 0,
        max_residual,
        stiffness_asymmetry,
    })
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
            let r = shift_invert(&k, m, sigma, opts)?;
            sigma = r.sigma;
            (r.pairs, r.cycles, r.solves)
        }
    };
    let mut pairs = pairs;
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut max_residual = 0.0f64;
    let (mut kx, mut mx) = (vec![0.0; n], vec![0.0; n]);
    for (lambda, phi) in &mut pairs {
        // Deterministic sign: the largest entry positive.
        let big = phi.iter().fold(0.0f64, |b, v| if v.abs() > b.abs() { *v } else { b });
        if big < 0.0 {
            phi.iter_mut().for_each(|v| *v = -*v);
        }
        k.mul_vec(phi, &mut kx);
        m.mul_vec(phi, &mut mx);
        let r = kx.iter().zip(&mx).map(|(a, b)| (a - *lambda * b).powi(2)).sum::<f64>().sqrt();
        let d = mx.iter().map(|v| v * v).sum::<f64>().sqrt() * scale;
        max_residual = max_residual.max(if d > 0.0 { r / d } else { r });
    }
    if pairs.iter().any(|(l, p)| !l.is_finite() || p.iter().any(|v| !v.is_finite())) {
        return Err(ModalError::Numerical("the eigenpairs hold non-finite values".to_string()));
    }
    let eigenvalues: Vec<f64> = pairs.iter().map(|p| p.0).collect();
    Ok(ModalSolution {
        frequencies_hz: eigenvalues.iter().map(|&l| frequency_hz(l)).collect(),
        eigenvalues,
        shapes: pairs.into_iter().map(|p| p.1).collect(),
        method,
        shift: sigma,
        cycles,
        solves,
        max_residual,
        stiffness_asymmetry,
    })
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
    let diag = |a: &SparseTangent, c: usize| {
        let rows = &a.row_idx[a.col_ptr[c]..a.col_ptr[c + 1]];
        rows.binary_search(&c).map(|q| a.values[a.col_ptr[c] + q]).unwrap_or(0.0)
    };
    let s = (0..k.n).map(|c| diag(k, c).abs() / diag(m, c)).filter(|v| v.is_finite()).fold(0.0f64, f64::max);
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
    let mut d = Mat::zeros(a.n, a.n);
    for c in 0..a.n {
        for p in a.col_ptr[c]..a.col_ptr[c + 1] {
            d[(a.row_idx[p], c)] = a.values[p];
        }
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

    /// `w_j = (K - sigma M)^-1 (M v_j)` for the columns `start..start + count`.
    fn images(&mut self, factor: &Factor, start: usize, count: usize) -> Result<(), ModalError> {
        let mut rhs = self.mv.subcols(start, count).to_owned();
        solve_in_place(factor, &mut rhs)?;
        self.w.subcols_mut(start, count).copy_from(&rhs);
        Ok(())
    }
}

/// `rhs <- (K - sigma M)^-1 rhs` with the factorization of `K - sigma M`.
fn solve_in_place(factor: &Factor, rhs: &mut Mat<f64>) -> Result<(), ModalError> {
    Ok(factor.solve_columns(rhs.as_mut())?)
}

/// The shift-invert block Krylov iteration (module docs); the `modes`
/// eigenpairs nearest `sigma` (re-placed once when it is the default), the
/// shift used, the cycles and the solves spent.
fn shift_invert(
    k: &SparseTangent,
    m: &SparseTangent,
    sigma: f64,
    opts: &ModalOptions,
) -> Result<ShiftInvertResult, ModalError> {
    let n = k.n;
    let nev = opts.modes;
    let b = block_size(nev, n);
    let kmax = (BLOCKS * b).min(n);
    let m_full = m;
    let m = &Symmetric::new(m_full);
    let mut solver = SparseSolver::new();
    let mut factorize = |sigma: f64| {
        let mut shifted = k.clone();
        for (a, mv) in shifted.values.iter_mut().zip(&m_full.values) {
            *a -= sigma * mv;
        }
        solver.factor(&shifted, true)
    };
    let mut sigma = sigma;
    let mut factor = factorize(sigma)?;
    // The default shift may be re-placed once, closer to the wanted spectrum.
    let mut may_reshift = opts.shift.is_none();
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut solves = 0;
    let mut basis = Basis::new(n, kmax);
    // The start block: random, M-orthonormal.
    for j in 0..b {
        let mut tries = 0;
        loop {
            rng.fill(basis.v.col_as_slice_mut(j));
            if basis.orthonormalize(j, m) {
                break;
            }
            tries += 1;
            if tries > 10 {
                return Err(ModalError::Numerical("could not build an M-orthonormal start block".to_string()));
            }
        }
    }
    basis.images(&factor, 0, b)?;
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
                    rng.fill(basis.v.col_as_slice_mut(col));
                }
                if tries <= 10 {
                    added += 1;
                }
            }
            if added == 0 {
                break;
            }
            basis.images(&factor, filled, added)?;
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
        if converged == nev || filled == n {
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
                factor = factorize(sigma)?;
                if opts.verbose {
                    eprintln!("  modal: shift moved to {sigma:.6e} (1e-3 of the farthest wanted eigenvalue)");
                }
                basis.images(&factor, 0, b)?;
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
