//! `lamina validate`: every reference problem of BENCHMARKS.md with every
//! formulation — the static and modal ones on a mesh-convergence sequence,
//! the dynamic ones (B1, B2) through their energy and convergence checks —
//! against the reference values of [`crate::benchmarks`], with the
//! tolerances that the tests assert. `docs/VALIDATION.md` and its
//! convergence plots are the output of the full run; `--quick` is the
//! subset that CI runs (each case on its checked mesh only, no mesh study
//! of B1, of B2 only the energy balance).
//!
//! A case is one reference problem with one formulation: a sequence of
//! meshes, the mesh at which the tolerance is checked, and the tolerance. A
//! mesh-sequence case passes if the error is within the tolerance on the
//! checked mesh and on every finer mesh of its sequence. A case whose solver
//! fails is reported as failing, with the solver's message.

use crate::benchmarks::{self, plate_frequency_hz, S4_MINUS_U, S4_W};
use crate::convergence::{s4_error, s5_errors, s5_half_moment_tip, solve_static};
use lamina::formulation::FormulationKind;
use lamina::model::Load;
use lamina::output::plots;
use lamina::run::read_sensors;
use lamina::scenario::{builtin, Analysis, Overrides, Scenario};
use lamina::solver::dynamics::{Damping, DynamicOptions, Energies, Observer, System};
use lamina::solver::modal::{self, ModalOptions};
use lamina::solver::{generalized_alpha, verlet};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// What a case measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Check {
    /// S1, S1p, S2, S3 (the built-in scenario): the deflection at the
    /// scenario's sensor against plate or beam theory.
    Linear(&'static str),
    /// S4: the tip `-u`, `w` at the ten load levels against Sze et al.
    S4,
    /// S5: the tip at half the end moment against the exact elastica, and
    /// the closure of the circle at the full moment.
    S5,
    /// M1, M2 (the built-in scenario): the six lowest frequencies.
    Modal(&'static str),
    /// B1, B2 (the built-in scenario), Verlet with `dt = auto`: the largest
    /// drift of the energy balance relative to the energy exchanged.
    EnergyBalance(&'static str),
    /// B1, B2, Verlet: the ratio of the largest energy drifts at the fixed
    /// steps `dt_min/2` and `dt_min/4` (`dt_min` the smallest step of the
    /// automatic run): 4 for a second-order method whose forces are the
    /// gradient of the energy.
    EnergyOrder(&'static str),
    /// B1, B2, Verlet: the order of convergence of the corner position at
    /// the end, from the fixed steps `dt`, `dt/2` and `dt/4` (`dt` the
    /// automatic step at the start; 4 x 4 elements, 0.1 s).
    TimeOrder(&'static str),
    /// B1, generalized-alpha with `rho_inf = 1`: the ratios of the energy
    /// errors for `dt` = 4, 2, 1 ms.
    AlphaEnergyOrder,
    /// MB1, MB3 (the built-in scenario): the pendulum's period against the
    /// elliptic-integral one; MB2: the largest gap between B1's corner on
    /// 8 x 8 hinged by the support and by a hinge joint to the ground.
    Multibody(&'static str),
    /// B1, Verlet with `dt = auto`: the corner position at the end on 4 x 4,
    /// 8 x 8 and 16 x 16 elements; the error of the finest mesh estimated
    /// from the changes (Richardson), relative to the side.
    MeshConvergence(&'static str),
}

impl Check {
    /// The problem's id in BENCHMARKS.md.
    pub fn problem(self) -> &'static str {
        match self {
            Self::Linear(n) | Self::Modal(n) => match n {
                "s1" => "S1",
                "s1p" => "S1p",
                "s2" => "S2",
                "s3" => "S3",
                "m1" => "M1",
                _ => "M2",
            },
            Self::S4 => "S4",
            Self::S5 => "S5",
            Self::EnergyBalance(n) | Self::EnergyOrder(n) | Self::TimeOrder(n) | Self::MeshConvergence(n) => {
                if n == "b1" {
                    "B1"
                } else {
                    "B2"
                }
            }
            Self::AlphaEnergyOrder => "B1",
            Self::Multibody(n) => match n {
                "mb1" => "MB1",
                "mb2" => "MB2",
                "mb4" => "MB4",
                "mb5" => "MB5",
                "mb6" => "MB6",
                "mb7" => "MB7",
                _ => "MB3",
            },
        }
    }

    /// What is compared, in a few words.
    pub fn quantity(self) -> &'static str {
        match self {
            Self::Linear("s3") => "tip deflection",
            Self::Linear(_) => "centre deflection",
            Self::S4 => "tip -u, w at P/P_max = 0.1 .. 1",
            Self::S5 => "tip at M_max/2; closure at M_max",
            Self::Modal(_) => "lambda of the six lowest modes",
            Self::EnergyBalance(_) => "energy balance, Verlet, dt = auto",
            Self::EnergyOrder(_) => "energy error order, Verlet, dt_min/2 -> dt_min/4",
            Self::TimeOrder(_) => "order in dt of the corner position, Verlet",
            Self::AlphaEnergyOrder => "energy error order, generalized-alpha rho = 1",
            Self::MeshConvergence(_) => "mesh convergence of the corner position",
            Self::Multibody("mb2") => "corner with a hinge joint against the hinged support, 8 x 8, 0.3 s, Verlet [m]",
            Self::Multibody("mb1") => "period of the rigid pendulum, Verlet, dt = 1 ms",
            Self::Multibody("mb5") => {
                "tip lag in the hub frame against a beam solution, 0-20 s, generalized-alpha, dt = 5 ms"
            }
            Self::Multibody("mb6") => "clamp force against the plate's weight, static",
            Self::Multibody("mb4") => "largest momentum drift of two hinged plates and a body in free flight, Verlet",
            Self::Multibody("mb7") => "largest hinge angle at t = 20 s of three panels deployed from +-170 deg [deg]",
            Self::Multibody(_) => "period of the plate pendulum, generalized-alpha, dt = 2 ms",
        }
    }

    /// The reference of a dynamic check (those of the static and modal
    /// problems come from the scenario: see [`Outcome::reference`]).
    pub fn dynamic_reference(self) -> &'static str {
        match self {
            Self::EnergyBalance(_) => "drift 0",
            Self::EnergyOrder(_) | Self::AlphaEnergyOrder => "ratio 4 (second order)",
            Self::TimeOrder(_) => "order 2",
            Self::MeshConvergence(_) => "self-convergence",
            Self::Multibody("mb2") => "gap 0",
            Self::Multibody("mb5") => "linear beam with centrifugal stiffening (20 elements)",
            Self::Multibody("mb6") => "weight 77.0085 N",
            Self::Multibody("mb4") => "conserved",
            Self::Multibody("mb7") => "flat",
            Self::Multibody(_) => "elliptic integral",
            _ => "",
        }
    }

    /// Whether the meshes are strips `n x 1` (else squares `n x n`).
    pub fn strip(self) -> bool {
        matches!(self, Self::Linear("s3") | Self::S4 | Self::S5)
    }

    /// Whether the case runs a mesh sequence with an error per mesh (the
    /// static and modal problems): these have convergence plots.
    pub fn has_sequence(self) -> bool {
        matches!(self, Self::Linear(_) | Self::S4 | Self::S5 | Self::Modal(_))
    }
}

/// What the checked values must meet.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Tolerance {
    /// The magnitude of the (relative) error below this.
    Below(f64),
    /// The value within `[lo, hi)`.
    Range(f64, f64),
    /// A length [m] whose magnitude is below this.
    Length(f64),
    /// An angle [deg] whose magnitude is below this.
    Degrees(f64),
}

impl Tolerance {
    /// Whether `v` meets it (never for a value that is not finite).
    pub fn admits(self, v: f64) -> bool {
        match self {
            Self::Below(t) | Self::Length(t) | Self::Degrees(t) => v.abs() < t,
            Self::Range(lo, hi) => (lo..hi).contains(&v),
        }
    }

    /// As the report shows it.
    pub fn describe(self) -> String {
        match self {
            Self::Below(t) if t < 1e-6 => format!("< {t:e}"),
            Self::Below(t) => {
                let p = format!("{:.4}", 100.0 * t);
                format!("< {} %", p.trim_end_matches('0').trim_end_matches('.'))
            }
            Self::Range(lo, hi) => format!("{lo} to {hi}"),
            Self::Length(t) => format!("< {t:e} m"),
            Self::Degrees(t) => format!("< {t} deg"),
        }
    }
}

/// Where a tolerance comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    /// The tolerance that a test in `tests/` asserts on the same problem.
    Test(&'static str),
    /// Chosen here: no test states one.
    Here,
}

/// One reference problem with one formulation.
#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    /// What is measured.
    pub check: Check,
    /// The formulation.
    pub formulation: FormulationKind,
    /// Elements per side (or along the strip), coarsest first.
    pub meshes: Vec<usize>,
    /// The mesh from which on the tolerance is checked.
    pub checked_mesh: usize,
    /// The tolerance.
    pub tolerance: Tolerance,
    /// Where it comes from.
    pub source: Source,
}

impl Case {
    /// `"8 x 8"` or `"8 x 1"`.
    pub fn mesh_name(&self, n: usize) -> String {
        if n == 0 {
            "no plate".to_string()
        } else if self.check == Check::Multibody("mb5") {
            format!("{n} x 1")
        } else if self.check == Check::Multibody("mb6") {
            format!("{n} x 4")
        } else if self.check == Check::Multibody("mb4") {
            "3 x 2 and 2 x 2".to_string()
        } else if self.check == Check::Multibody("mb7") {
            format!("3 panels of {n} x {n}")
        } else if self.check.strip() {
            format!("{n} x 1")
        } else {
            format!("{n} x {n}")
        }
    }
}

/// B1 and B2 are run on this mesh.
pub const DYNAMIC_MESH: usize = 6;
/// Simulated time of the B1 checks [s] (as tests/dynamics.rs).
pub const B1_T_END: f64 = 0.5;
/// Simulated time of the B2 checks [s] (BENCHMARKS.md: `t in [0, 0.3] s`).
pub const B2_T_END: f64 = 0.3;
/// Output interval of the dynamic runs [s]: the energy balance is sampled there.
pub const EVERY: f64 = 0.005;
/// Meshes of the B1 mesh study.
pub const B1_MESHES: [usize; 3] = [4, 8, 16];

/// Every case of the study; with `quick`, the subset that CI runs: each
/// mesh-sequence case on its checked mesh only, neither the B1 mesh study
/// nor B2's order checks (whose fixed-step runs take long; the energy order
/// of B2 with local von Karman fails, see the report).
pub fn cases(quick: bool) -> Vec<Case> {
    use FormulationKind as F;
    let mut out = Vec::new();
    let statics = "study/tests/static_benchmarks.rs";
    let dynamics = "tests/dynamics.rs";
    for f in F::ALL {
        let mut add = |check, meshes: &[usize], checked_mesh, tolerance, source| {
            out.push(Case { check, formulation: f, meshes: meshes.to_vec(), checked_mesh, tolerance, source })
        };
        add(Check::Linear("s1"), &[2, 4, 8, 16], 8, Tolerance::Below(1e-3), Source::Test(statics));
        add(Check::Linear("s1p"), &[2, 4, 8, 16, 32], 16, Tolerance::Below(1e-3), Source::Test(statics));
        add(Check::Linear("s2"), &[2, 4, 8, 16], 8, Tolerance::Below(1e-3), Source::Test(statics));
        add(Check::Linear("s3"), &[1, 2, 4, 8, 16], 8, Tolerance::Below(5e-3), Source::Test(statics));
        // The meshes on which the tests check S4 and S5 (docs/CONVERGENCE.md).
        let s4_mesh = if f == F::LocalCauchy { 16 } else { 8 };
        add(Check::S4, &crate::convergence::S4_MESHES, s4_mesh, Tolerance::Below(0.01), Source::Test(statics));
        let s5_mesh = if f == F::Continuum { 16 } else { 64 };
        add(Check::S5, &crate::convergence::S5_MESHES, s5_mesh, Tolerance::Below(0.01), Source::Test(statics));
        for m in ["m1", "m2"] {
            add(Check::Modal(m), &[4, 6, 8, 10, 12], 10, Tolerance::Below(5e-3), Source::Test("cli/tests/modal.rs"));
        }
        let d = DYNAMIC_MESH;
        add(Check::EnergyBalance("b1"), &[d], d, Tolerance::Below(1e-3), Source::Test(dynamics));
        add(Check::EnergyOrder("b1"), &[d], d, Tolerance::Range(3.0, 6.0), Source::Test(dynamics));
        add(
            Check::TimeOrder("b1"),
            &[TIME_ORDER_MESH],
            TIME_ORDER_MESH,
            Tolerance::Range(1.8, 2.3),
            Source::Test(dynamics),
        );
        add(Check::AlphaEnergyOrder, &[4], 4, Tolerance::Range(3.0, 6.0), Source::Test(dynamics));
        add(Check::EnergyBalance("b2"), &[d], d, Tolerance::Below(1e-3), Source::Test(dynamics));
        if !quick {
            add(Check::MeshConvergence("b1"), &B1_MESHES, 16, Tolerance::Below(0.01), Source::Here);
            add(Check::EnergyOrder("b2"), &[d], d, Tolerance::Range(3.0, 6.0), Source::Test(dynamics));
            add(
                Check::TimeOrder("b2"),
                &[TIME_ORDER_MESH],
                TIME_ORDER_MESH,
                Tolerance::Range(1.8, 2.3),
                Source::Test(dynamics),
            );
        }
    }
    // MULTIBODY.md's problems, each with the formulation of its file (MB1
    // has no plate).
    let mb = "study/tests/multibody";
    for (name, f, mesh, tolerance) in [
        ("mb1", F::Continuum, 0, Tolerance::Below(1e-4)),
        ("mb2", F::LocalCauchy, 8, Tolerance::Length(1e-6)),
        ("mb3", F::Continuum, 2, Tolerance::Below(5e-3)),
        ("mb4", F::Continuum, 3, Tolerance::Below(1e-9)),
        ("mb5", F::LocalCauchy, 10, Tolerance::Below(1e-2)),
        ("mb6", F::Continuum, 10, Tolerance::Below(1e-8)),
        ("mb7", F::LocalCauchy, 4, Tolerance::Degrees(1.0)),
    ] {
        out.push(Case {
            check: Check::Multibody(name),
            formulation: f,
            meshes: vec![mesh],
            checked_mesh: mesh,
            tolerance,
            source: Source::Test(if matches!(name, "mb4" | "mb7") { "tests/plates.rs" } else { mb }),
        });
    }
    // Grouped by problem, in the order of BENCHMARKS.md's tables.
    let rank = |c: &Case| {
        let problems = [
            "S1", "S1p", "S2", "S3", "S4", "S5", "M1", "M2", "B1", "B2", "MB1", "MB2", "MB3", "MB4", "MB5", "MB6",
            "MB7",
        ];
        problems.iter().position(|p| *p == c.check.problem()).unwrap_or(problems.len())
    };
    out.sort_by_key(|c| rank(c));
    if quick {
        for c in &mut out {
            if c.check.has_sequence() {
                c.meshes = vec![c.checked_mesh];
            }
        }
    }
    out
}

/// The result on one mesh of a sequence.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshResult {
    /// Elements per side (or along the strip).
    pub elements: usize,
    /// The result, as the report shows it.
    pub result: String,
    /// The relative error (the largest of the case's errors); NaN if the
    /// solver failed.
    pub error: f64,
    /// The solver's message if it failed.
    pub failure: Option<String>,
}

/// A case and how it came out.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// The case.
    pub case: Case,
    /// The reference, as the report shows it.
    pub reference: String,
    /// The result on the checked mesh.
    pub result: String,
    /// The error on the checked mesh, as the report shows it.
    pub error: String,
    /// Per mesh of a mesh-sequence case.
    pub sequence: Vec<MeshResult>,
    /// The coarsest mesh of the sequence from which on the error stays
    /// within the tolerance (mesh-sequence cases).
    pub within_from: Option<usize>,
    /// Whether the case passes.
    pub pass: bool,
    /// Why it failed, if a solver failed.
    pub failure: Option<String>,
}

/// The study: its outcomes, and whether it is the quick subset.
#[derive(Clone, Debug, PartialEq)]
pub struct Report {
    /// `--quick`.
    pub quick: bool,
    /// One per case.
    pub outcomes: Vec<Outcome>,
}

impl Report {
    /// How many cases pass and fail.
    pub fn counts(&self) -> (usize, usize) {
        let pass = self.outcomes.iter().filter(|o| o.pass).count();
        (pass, self.outcomes.len() - pass)
    }
}

/// Run [`cases`]`(quick)`, calling `progress` after each case.
pub fn run(quick: bool, progress: &mut dyn FnMut(&Outcome)) -> Report {
    let mut runs = DynamicRuns::default();
    let outcomes = cases(quick)
        .into_iter()
        .map(|c| {
            let o = evaluate(c, &mut runs);
            progress(&o);
            o
        })
        .collect();
    Report { quick, outcomes }
}

/// Run one case (dynamic runs shared between cases come from `runs`).
fn evaluate(case: Case, runs: &mut DynamicRuns) -> Outcome {
    if case.check.has_sequence() {
        return sequence_case(case);
    }
    let r = match case.check {
        Check::EnergyBalance(name) => energy_balance(name, case.formulation, runs),
        Check::EnergyOrder(name) => energy_order(name, case.formulation, runs),
        Check::TimeOrder(name) => time_order(name, case.formulation, runs),
        Check::AlphaEnergyOrder => alpha_energy_order(case.formulation, runs),
        Check::MeshConvergence(name) => mesh_convergence(name, case.formulation, runs),
        Check::Multibody(name) => multibody(name),
        _ => unreachable!("mesh-sequence cases are handled above"),
    };
    match r {
        Ok(d) => {
            let pass = !d.values.is_empty() && d.values.iter().all(|v| case.tolerance.admits(*v));
            Outcome {
                reference: case.check.dynamic_reference().to_string(),
                result: d.result,
                error: d.error,
                sequence: d.sequence,
                within_from: None,
                pass,
                failure: None,
                case,
            }
        }
        Err(e) => Outcome {
            reference: case.check.dynamic_reference().to_string(),
            result: "failed".into(),
            error: "-".into(),
            sequence: Vec::new(),
            within_from: None,
            pass: false,
            failure: Some(e),
            case,
        },
    }
}

/// The outcome of a dynamic check.
struct Measured {
    result: String,
    error: String,
    /// The values the tolerance applies to.
    values: Vec<f64>,
    sequence: Vec<MeshResult>,
}

/// One mesh of a static or modal case: `(reference, result, error)`, the
/// error the largest relative one of the case.
fn one_mesh(check: Check, f: FormulationKind, n: usize) -> Result<(String, String, f64), String> {
    match check {
        Check::Linear(name) => {
            let mesh = if check.strip() { (n, 1) } else { (n, n) };
            let (s, d) = solve_static(name, f, mesh)?;
            let reference = benchmarks::linear_reference(name, &s).ok_or("no reference")?;
            let w = d.last().ok_or("no load step")?[2];
            Ok((format!("w = {reference:.6e} m"), format!("w = {w:.6e} m"), w / reference - 1.0))
        }
        Check::S4 => {
            let (_, d) = solve_static("s4", f, (n, 1))?;
            let last = d.last().ok_or("no load step")?;
            let reference = format!("Sze et al.; at P_max -u = {}, w = {}", S4_MINUS_U[9], S4_W[9]);
            Ok((reference, format!("at P_max -u = {:.4}, w = {:.4}", -last[0], last[2]), s4_error(&d)))
        }
        Check::S5 => {
            let (s, d) = solve_static("s5", f, (n, 1))?;
            let (e_half, gap) = s5_errors(&s, &d)?;
            let Load::EdgeMoment { per_length, .. } = s.first_plate().loads[0] else {
                return Err("S5 has an edge moment".into());
            };
            let (u, w) = s5_half_moment_tip(&s, per_length);
            let half = d[d.len() / 2 - 1];
            let reference = format!("M_max/2: -u = {u:.4}, w = {w:.4}; M_max: tip at the clamp");
            let result =
                format!("M_max/2: -u = {:.4}, w = {:.4}; M_max: tip {:.4} L from the clamp", -half[0], half[2], gap);
            Ok((reference, result, e_half.max(gap)))
        }
        Check::Modal(name) => {
            let lambda = if name == "m1" { &benchmarks::M1_LAMBDA } else { &benchmarks::M2_LAMBDA };
            let o = Overrides {
                formulation: Some(f.name().into()),
                elements: Some((n as i64, n as i64)),
                ..Default::default()
            };
            let src = builtin(name).ok_or("not built in")?;
            let s = Scenario::parse_with(src, name, &o).map_err(|e| e.to_string())?;
            let model = s.build_model();
            let u = vec![0.0; model.n_coords()];
            let sol = modal::solve(&model, &u, 0.0, &ModalOptions { modes: lambda.len(), ..Default::default() })
                .map_err(|e| e.to_string())?;
            if sol.frequencies_hz.len() < lambda.len() {
                return Err(format!("{} modes found", sol.frequencies_hz.len()));
            }
            let computed: Vec<f64> = lambda
                .iter()
                .zip(&sol.frequencies_hz)
                .map(|(l, f)| l * f / plate_frequency_hz(*l, s.first_plate().size.0, &s.first_plate().material))
                .collect();
            let worst =
                lambda.iter().zip(&computed).map(|(l, c)| c / l - 1.0).fold(
                    0.0,
                    |m: f64, e| {
                        if e.abs() > m.abs() {
                            e
                        } else {
                            m
                        }
                    },
                );
            let list = |v: &[f64]| v.iter().map(|x| format!("{x:.3}")).collect::<Vec<_>>().join(", ");
            Ok((list(lambda), list(&computed), worst))
        }
        _ => Err("not a mesh-sequence case".into()),
    }
}

/// A static or modal case on its mesh sequence.
fn sequence_case(case: Case) -> Outcome {
    let mut reference = String::new();
    let mut sequence = Vec::new();
    for &n in &case.meshes {
        let r = one_mesh(case.check, case.formulation, n);
        sequence.push(match r {
            Ok((reference_n, result, error)) => {
                reference = reference_n;
                MeshResult { elements: n, result, error, failure: None }
            }
            Err(e) => MeshResult { elements: n, result: "failed".into(), error: f64::NAN, failure: Some(e) },
        });
    }
    let checked: Vec<&MeshResult> = sequence.iter().filter(|m| m.elements >= case.checked_mesh).collect();
    let pass = !checked.is_empty() && checked.iter().all(|m| case.tolerance.admits(m.error));
    let mut within_from = None;
    for m in sequence.iter().rev() {
        if !case.tolerance.admits(m.error) {
            break;
        }
        within_from = Some(m.elements);
    }
    let at = sequence.iter().find(|m| m.elements == case.checked_mesh);
    let failure =
        sequence.iter().find_map(|m| m.failure.as_ref().map(|f| format!("{}: {f}", case.mesh_name(m.elements))));
    Outcome {
        reference,
        result: at.map_or_else(|| "not run".to_string(), |m| m.result.clone()),
        error: at.map_or_else(|| "-".to_string(), |m| signed_percent(m.error)),
        within_from,
        pass,
        failure,
        sequence,
        case,
    }
}

/// The step of a Verlet run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Step {
    /// `dt = "auto"`: the step controller of `solver::verlet`.
    Auto,
    /// Fixed: the automatic step at the start divided by this.
    Initial(u32),
    /// Fixed: the smallest step of the automatic run of the same case
    /// divided by this (so that a fixed step stays within the stability
    /// limit through the whole run, as the controller's did).
    Smallest(u32),
}

/// How a dynamic run is asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct RunKey {
    name: &'static str,
    /// The formulation's name.
    formulation: &'static str,
    elements: usize,
    /// `t_end` in microseconds.
    t_end_us: u64,
    /// Verlet: its step; `None` for generalized-alpha.
    step: Option<Step>,
    /// Generalized-alpha step in microseconds.
    dt_us: u64,
}

/// What a dynamic run gives the checks.
#[derive(Clone, Copy, Debug, PartialEq)]
struct DynamicRun {
    /// The step [s] (the step at the start for `dt = auto`).
    dt: f64,
    /// The smallest step [s].
    dt_min: f64,
    /// Steps rejected by the controller of `dt = auto`.
    rejected: usize,
    /// Steps taken.
    steps: usize,
    /// Largest `|balance - initial balance|` over the outputs [J].
    drift: f64,
    /// Largest `|potential|` over the outputs: the energy exchanged [J].
    exchanged: f64,
    /// The first sensor (the free corner) at the end.
    corner: [f64; 3],
}

/// Dynamic runs made so far: the checks of one problem share them.
#[derive(Default)]
struct DynamicRuns(HashMap<RunKey, Result<DynamicRun, String>>);

/// Energy bookkeeping and the last state of a run.
struct Track {
    first: Option<f64>,
    drift: f64,
    exchanged: f64,
    last_x: Vec<f64>,
}

impl<S> Observer<S> for Track {
    fn output(&mut self, _t: f64, x: &[f64], _v: &[f64], e: &Energies) -> Result<(), String> {
        let first = *self.first.get_or_insert(e.balance());
        self.drift = self.drift.max((e.balance() - first).abs());
        self.exchanged = self.exchanged.max(e.potential.abs());
        self.last_x.clear();
        self.last_x.extend_from_slice(x);
        Ok(())
    }
}

impl DynamicRuns {
    /// Verlet on built-in `name` with `step`.
    fn verlet(
        &mut self,
        name: &'static str,
        f: FormulationKind,
        n: usize,
        t_end: f64,
        step: Step,
    ) -> Result<DynamicRun, String> {
        let dt = match step {
            Step::Auto => None,
            Step::Initial(k) => Some(self.verlet(name, f, n, EVERY, Step::Auto)?.dt / f64::from(k)),
            Step::Smallest(k) => Some(self.verlet(name, f, n, t_end, Step::Auto)?.dt_min / f64::from(k)),
        };
        let key =
            RunKey { name, formulation: f.name(), elements: n, t_end_us: micro(t_end), step: Some(step), dt_us: 0 };
        self.get(key, |s| s.run_verlet(dt))
    }

    /// Generalized-alpha (`rho_inf = 1`) on built-in `name` with step `dt`.
    fn alpha(
        &mut self,
        name: &'static str,
        f: FormulationKind,
        n: usize,
        t_end: f64,
        dt: f64,
    ) -> Result<DynamicRun, String> {
        let key =
            RunKey { name, formulation: f.name(), elements: n, t_end_us: micro(t_end), step: None, dt_us: micro(dt) };
        self.get(key, |s| s.run_alpha(dt))
    }

    fn get(
        &mut self,
        key: RunKey,
        go: impl FnOnce(&Dynamic) -> Result<DynamicRun, String>,
    ) -> Result<DynamicRun, String> {
        self.0
            .entry(key)
            .or_insert_with(|| {
                Dynamic::new(key.name, key.formulation, key.elements, key.t_end_us as f64 * 1e-6).and_then(|s| go(&s))
            })
            .clone()
    }
}

fn micro(t: f64) -> u64 {
    (t * 1e6).round() as u64
}

/// A built-in dynamic scenario with another formulation, mesh and end time.
struct Dynamic {
    scenario: Scenario,
    t_end: f64,
}

impl Dynamic {
    fn new(name: &str, formulation: &str, n: usize, t_end: f64) -> Result<Self, String> {
        let o = Overrides {
            formulation: Some(formulation.into()),
            elements: Some((n as i64, n as i64)),
            t_end: Some(t_end),
            ..Default::default()
        };
        let src = builtin(name).ok_or_else(|| format!("{name} is not built in"))?;
        let scenario = Scenario::parse_with(src, name, &o).map_err(|e| e.to_string())?;
        if !matches!(scenario.analysis, Analysis::Dynamic { .. }) {
            return Err(format!("{name} is not dynamic"));
        }
        Ok(Self { scenario, t_end })
    }

    fn run_verlet(&self, dt: Option<f64>) -> Result<DynamicRun, String> {
        self.integrate(DynamicOptions { t_end: self.t_end, dt, every: Some(EVERY), ..Default::default() }, false)
    }

    fn run_alpha(&self, dt: f64) -> Result<DynamicRun, String> {
        let opts =
            DynamicOptions { t_end: self.t_end, dt: Some(dt), every: Some(0.02), rho_inf: 1.0, ..Default::default() };
        self.integrate(opts, true)
    }

    fn integrate(&self, opts: DynamicOptions, implicit: bool) -> Result<DynamicRun, String> {
        let s = &self.scenario;
        let model = s.build_model();
        let damping = Damping { mass: s.damping_mass, stiffness: s.damping_stiffness };
        let mut sys = System::new(&model, damping).map_err(|e| e.to_string())?;
        let n = model.n_free();
        let (mut x, mut v) = (vec![0.0; n], vec![0.0; n]);
        model.dofs.restrict(&s.initial.model_coordinates(&model), &mut v);
        let mut track = Track { first: None, drift: 0.0, exchanged: 0.0, last_x: Vec::new() };
        let stats = if implicit {
            generalized_alpha::integrate(&mut sys, &mut x, &mut v, &opts, &mut track)
        } else {
            verlet::integrate(&mut sys, &mut x, &mut v, &opts, &mut track)
        }
        .map_err(|e| e.to_string())?;
        let corner = read_sensors(&model, &s.sensors, &model.expand(&track.last_x), &[])
            .into_values()
            .next()
            .map_or([f64::NAN; 3], |r| r.position);
        Ok(DynamicRun {
            dt: stats.dt,
            dt_min: stats.dt_min,
            rejected: stats.rejected_steps,
            steps: stats.steps,
            drift: track.drift,
            exchanged: track.exchanged,
            corner,
        })
    }
}

fn t_end_of(name: &str) -> f64 {
    if name == "b1" {
        B1_T_END
    } else {
        B2_T_END
    }
}

fn energy_balance(name: &'static str, f: FormulationKind, runs: &mut DynamicRuns) -> Result<Measured, String> {
    let r = runs.verlet(name, f, DYNAMIC_MESH, t_end_of(name), Step::Auto)?;
    let rel = r.drift / r.exchanged;
    Ok(Measured {
        result: format!(
            "dt = {:.3e} s at the start, {:.3e} s at the smallest ({} steps, {} rejected): drift {:.2e} J of {:.3} J exchanged",
            r.dt, r.dt_min, r.steps, r.rejected, r.drift, r.exchanged
        ),
        error: percent(rel),
        values: vec![rel],
        sequence: Vec::new(),
    })
}

fn energy_order(name: &'static str, f: FormulationKind, runs: &mut DynamicRuns) -> Result<Measured, String> {
    let t_end = t_end_of(name);
    let (a, b) = (
        runs.verlet(name, f, DYNAMIC_MESH, t_end, Step::Smallest(2))?,
        runs.verlet(name, f, DYNAMIC_MESH, t_end, Step::Smallest(4))?,
    );
    let ratio = a.drift / b.drift;
    // A drift that does not fall when the step is halved is not the error of
    // a second-order integrator (nor an instability: both steps are below
    // the smallest one the stability estimate asked for).
    let diagnosis = if ratio <= 1.0 {
        ": the drift does not fall as the step halves: not the error of a second-order step"
    } else {
        ""
    };
    Ok(Measured {
        result: format!(
            "fixed dt {:.3e} s -> {:.3e} s: drift {:.2e} J -> {:.2e} J: ratio {ratio:.2}{diagnosis}",
            a.dt, b.dt, a.drift, b.drift
        ),
        error: signed_percent(ratio / 4.0 - 1.0),
        values: vec![ratio],
        sequence: Vec::new(),
    })
}

fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The check of the order in dt (as tests/dynamics.rs): 4 x 4 elements, 0.1 s.
pub const TIME_ORDER_MESH: usize = 4;
/// Its simulated time [s].
pub const TIME_ORDER_T_END: f64 = 0.1;

fn time_order(name: &'static str, f: FormulationKind, runs: &mut DynamicRuns) -> Result<Measured, String> {
    let mut c = Vec::new();
    for k in [1, 2, 4] {
        c.push(runs.verlet(name, f, TIME_ORDER_MESH, TIME_ORDER_T_END, Step::Initial(k))?.corner);
    }
    let (d1, d2) = (distance(&c[0], &c[1]), distance(&c[1], &c[2]));
    let p = (d1 / d2).log2();
    Ok(Measured {
        result: format!("dt, dt/2, dt/4 over {TIME_ORDER_T_END} s: changes {d1:.2e} m, {d2:.2e} m: order {p:.2}"),
        error: signed_percent(p / 2.0 - 1.0),
        values: vec![p],
        sequence: Vec::new(),
    })
}

/// The B1 check of generalized-alpha (as tests/dynamics.rs): 4 x 4, 0.2 s.
const ALPHA_T_END: f64 = 0.2;
/// Its steps [s].
const ALPHA_DT: [f64; 3] = [4e-3, 2e-3, 1e-3];

fn alpha_energy_order(f: FormulationKind, runs: &mut DynamicRuns) -> Result<Measured, String> {
    let mut e = Vec::new();
    for dt in ALPHA_DT {
        let r = runs.alpha("b1", f, 4, ALPHA_T_END, dt)?;
        e.push(r.drift / r.exchanged);
    }
    let ratios = vec![e[0] / e[1], e[1] / e[2]];
    let worst =
        ratios.iter().copied().fold(4.0, |w: f64, r| if (r / 4.0).ln().abs() > (w / 4.0).ln().abs() { r } else { w });
    Ok(Measured {
        result: format!(
            "dt 4, 2, 1 ms, 0.2 s: drift / exchanged {:.2e}, {:.2e}, {:.2e}: ratios {:.2}, {:.2}",
            e[0], e[1], e[2], ratios[0], ratios[1]
        ),
        error: signed_percent(worst / 4.0 - 1.0),
        values: ratios,
        sequence: Vec::new(),
    })
}

fn mesh_convergence(name: &'static str, f: FormulationKind, runs: &mut DynamicRuns) -> Result<Measured, String> {
    let t_end = t_end_of(name);
    let side = 0.3;
    let mut corners = Vec::new();
    for n in B1_MESHES {
        corners.push((n, runs.verlet(name, f, n, t_end, Step::Auto)?.corner));
    }
    let (c1, c2) = (distance(&corners[0].1, &corners[1].1) / side, distance(&corners[1].1, &corners[2].1) / side);
    // Richardson: the changes shrink by r per halving, so the limit is
    // x_16 + (x_16 - x_8) / (r - 1), and the error of the finest mesh is the
    // sum of the changes still to come, c2 / (r - 1).
    let r = c1 / c2;
    let (x8, x16) = (corners[1].1, corners[2].1);
    let limit: [f64; 3] =
        std::array::from_fn(|i| if r > 1.0 { x16[i] + (x16[i] - x8[i]) / (r - 1.0) } else { f64::NAN });
    let sequence: Vec<MeshResult> = corners
        .iter()
        .map(|(n, p)| MeshResult {
            elements: *n,
            result: format!("corner ({:.4}, {:.4}, {:.4}) m", p[0], p[1], p[2]),
            error: distance(p, &limit) / side,
            failure: None,
        })
        .collect();
    let estimate = sequence[2].error;
    let finest = corners[corners.len() - 1].1;
    Ok(Measured {
        result: format!(
            "corner at {t_end} s on 16 x 16: ({:.4}, {:.4}, {:.4}) m; changes 4 -> 8: {}, 8 -> 16: {} of the side (order {:.2})",
            finest[0],
            finest[1],
            finest[2],
            percent(c1),
            percent(c2),
            r.log2()
        ),
        error: percent(estimate),
        values: vec![estimate],
        sequence,
    })
}

/// Run `src` (a scenario text, no VTK or plots) into a scratch directory;
/// `read` takes the run's summary and directory before it is removed.
fn run_scratch<T>(
    src: &str,
    name: &str,
    read: impl FnOnce(&lamina::output::Summary, &Path) -> Result<T, String>,
) -> Result<T, String> {
    let dir = std::env::temp_dir().join(format!("lamina-validate-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let o = Overrides { out: Some(dir.clone()), ..Default::default() };
    let mut s = Scenario::parse_with(src, name, &o).map_err(|e| e.to_string())?;
    s.output.vtk = false;
    s.output.plots = false;
    let summary = lamina::run::run(&s, &lamina::run::RunOptions::default(), &mut lamina::run::Silent)
        .map_err(|e| e.to_string())?;
    let out = read(&summary, &dir);
    let _ = std::fs::remove_dir_all(&dir);
    out
}

/// Run `src` into a scratch directory and read back the CSV file `file` of
/// its outputs.
fn run_and_read(src: &str, name: &str, file: &str) -> Result<(Vec<String>, Vec<Vec<f64>>), String> {
    run_scratch(src, name, |_, dir| lamina::output::csv::read(&dir.join(file)).map_err(|e| format!("{file}: {e}")))
}

/// MB1 to MB7 (see [`Check::Multibody`]).
fn multibody(name: &'static str) -> Result<Measured, String> {
    let column = |h: &[String], key: &str| h.iter().position(|c| c == key).ok_or(format!("no column {key}"));
    let measured =
        |result: String, v: f64, error: String| Measured { result, error, values: vec![v], sequence: Vec::new() };
    match name {
        "mb2" => {
            let b1 = builtin("b1")
                .expect("built in")
                .replace("dt = \"auto\"", "dt = 2.0e-4")
                .replace("t_end = 1.0", "t_end = 0.3")
                .replace("elements = [25, 25]", "elements = [8, 8]");
            let support = "[[support]]\nkind = \"hinged\"\nedge = \"x0\"\n";
            let joint = "[[joint]]\nname = \"hinge\"\nkind = \"hinge\"\na = { plate = \"plate\", edge = \"x0\" }\n";
            let (h1, a) = run_and_read(&b1, "mb2-support", "sensors.csv")?;
            let (_, b) = run_and_read(&b1.replace(support, joint), "mb2-joint", "sensors.csv")?;
            let cols: Vec<usize> = (1..h1.len()).collect();
            let gap = a
                .iter()
                .zip(&b)
                .flat_map(|(p, q)| cols.iter().map(move |&c| (p[c] - q[c]).abs()))
                .fold(0.0f64, f64::max);
            Ok(measured(format!("{gap:.2e} m"), gap, format!("{gap:.2e} m")))
        }
        "mb5" => {
            let (h, rows) = run_and_read(builtin("mb5").expect("built in"), name, "sensors.csv")?;
            let (cx, cy) = (column(&h, "tip.x")?, column(&h, "tip.y")?);
            let law = lamina::model::joint::DriveLaw::SpinUp { rate: 6.0, ramp: 15.0 };
            let beam = crate::benchmarks::spin_up_beam_tip(&law, 10.0, 1.4e4, 1.2, 20, 1.0e-3, 0.05, 20.0);
            if beam.len() != rows.len() {
                return Err(format!("{} outputs against the beam's {}", rows.len(), beam.len()));
            }
            let peak = beam.iter().fold(0.0f64, |m, p| m.max(p.1.abs()));
            let worst = rows
                .iter()
                .zip(&beam)
                .map(|(r, (t, vb))| {
                    let (theta, _, _) = law.at(*t);
                    (-theta.sin() * r[cx] + theta.cos() * r[cy] - vb).abs()
                })
                .fold(0.0f64, f64::max);
            let err = worst / peak;
            Ok(measured(format!("off by {worst:.2e} m at most (peak lag {peak:.4} m)"), err, percent(err)))
        }
        "mb4" => {
            let drift = run_scratch(builtin("mb4").expect("built in"), name, |summary, _| {
                let m = summary.momentum.as_ref().ok_or("no momentum in the summary")?;
                Ok(m.max_linear_drift.max(m.max_angular_drift))
            })?;
            Ok(measured(format!("{drift:.2e} (linear or angular)"), drift, format!("{drift:.2e}")))
        }
        "mb7" => {
            let (h, rows) = run_and_read(builtin("mb7").expect("built in"), name, "joints.csv")?;
            let last = rows.last().ok_or("no output")?;
            let worst = ["hinge12.angle", "hinge23.angle"]
                .iter()
                .map(|k| column(&h, k).map(|c| last[c].abs().to_degrees()))
                .collect::<Result<Vec<f64>, String>>()?
                .into_iter()
                .fold(0.0f64, f64::max);
            Ok(measured(format!("{worst:.3} deg (from 170 deg)"), worst, format!("{worst:.3} deg")))
        }
        "mb6" => {
            let force = run_scratch(builtin("mb6").expect("built in"), name, |summary, _| {
                Ok(summary.joints.as_ref().and_then(|j| j.get("root")).ok_or("no reaction of the joint root")?.force)
            })?;
            let weight = 7850.0 * 0.01 * 0.5 * 0.2 * 9.81;
            let err = force[2] / weight - 1.0;
            Ok(measured(format!("{:.10} N (weight {weight:.10} N)", force[2]), err, format!("{err:+.2e}")))
        }
        _ => {
            let (src, file, key, exact) = if name == "mb1" {
                (builtin("mb1").expect("built in"), "bodies.csv", "bob.x", crate::benchmarks::mb1_period())
            } else {
                (builtin("mb3").expect("built in"), "joints.csv", "axle.angle", crate::benchmarks::mb3_period())
            };
            let src = src.replace("every = 0.01", "every = 0.002");
            let (h, rows) = run_and_read(&src, name, file)?;
            let c = column(&h, key)?;
            let series: Vec<(f64, f64)> = rows.iter().map(|r| (r[0], r[c])).collect();
            let period = crate::benchmarks::mean_period(&series).ok_or("fewer than two periods")?;
            let err = period / exact - 1.0;
            Ok(measured(format!("{period:.6} s (reference {exact:.6} s)"), err, signed_percent(err)))
        }
    }
}

fn percent(v: f64) -> String {
    let p = 100.0 * v;
    if (0.1..1e4).contains(&p.abs()) || p == 0.0 {
        format!("{p:.3} %")
    } else {
        format!("{p:.2e} %")
    }
}

fn signed_percent(v: f64) -> String {
    if v.is_nan() {
        return "-".into();
    }
    let p = 100.0 * v;
    if (0.1..1e4).contains(&p.abs()) || p == 0.0 {
        format!("{p:+.3} %")
    } else {
        format!("{p:+.2e} %")
    }
}

/// The problems with a mesh sequence in `report` (each has a table and a
/// convergence plot), in the order of the report.
fn sequence_problems(report: &Report) -> Vec<&'static str> {
    let mut out: Vec<&'static str> = Vec::new();
    for o in report.outcomes.iter().filter(|o| o.sequence.len() > 1) {
        if !out.contains(&o.case.check.problem()) {
            out.push(o.case.check.problem());
        }
    }
    out
}

/// The cases of `problem` that have a mesh sequence.
fn sequences<'a>(report: &'a Report, problem: &str) -> Vec<&'a Outcome> {
    report.outcomes.iter().filter(|o| o.case.check.problem() == problem && o.sequence.len() > 1).collect()
}

/// The file name of the convergence plot of `problem`.
pub fn plot_file(problem: &str) -> String {
    format!("{}.png", problem.to_lowercase())
}

/// Draw the convergence plot of every problem with a mesh sequence into
/// `dir` (named by [`plot_file`]).
pub fn write_plots(report: &Report, dir: &Path) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    for id in sequence_problems(report) {
        let rows = sequences(report, id);
        let first = rows[0];
        let series: Vec<plots::Series> = rows
            .iter()
            .map(|o| {
                let pts = o.sequence.iter().map(|m| (m.elements as f64, m.error.abs())).collect();
                (o.case.formulation.name().to_string(), pts)
            })
            .collect();
        let tolerance = match first.case.tolerance {
            Tolerance::Below(t) => Some(t),
            Tolerance::Range(..) | Tolerance::Length(_) | Tolerance::Degrees(_) => None,
        };
        let (title, y) = match first.case.check {
            Check::MeshConvergence(_) => {
                (format!("{id}: corner position at {B1_T_END} s against its Richardson limit"), "|error| / side")
            }
            check => (format!("{id}: {}", check.quantity()), "|relative error|"),
        };
        let x = if first.case.check.strip() { "elements along the strip" } else { "elements per side" };
        plots::convergence(&dir.join(plot_file(id)), &title, x, y, &series, tolerance)?;
    }
    Ok(())
}

/// The report as Markdown; `plots` is the folder of the plots relative to
/// the Markdown file (`None`: no plots linked).
pub fn markdown(report: &Report, plots: Option<&str>) -> String {
    let (pass, fail) = report.counts();
    let mut out = String::from("# Validation\n\n");
    out += if report.quick {
        "Generated by `lamina validate --quick`: the subset that CI runs (each static and modal case on its\n\
         checked mesh only; no mesh study of B1, of B2 only the energy balance). The full report is `docs/VALIDATION.md`, from\n\
         `lamina validate`.\n\n"
    } else {
        "Generated by `lamina validate` (the full study; `lamina validate --quick` is the subset that CI\n\
         runs). Every reference problem of BENCHMARKS.md with every formulation; reference values from\n\
         `study/src/benchmarks.rs`, which codes those of BENCHMARKS.md.\n\n"
    };
    out += &format!("**{pass} of {} cases pass, {fail} fail.**\n\n", report.outcomes.len());
    out += NOTES;
    out += "\n## Cases\n\n\
            | # | case | formulation | compared | reference | result (checked mesh) | error | tolerance | mesh | within tolerance from | status |\n\
            |---:|---|---|---|---|---|---:|---|---|---|---|\n";
    for (i, o) in report.outcomes.iter().enumerate() {
        let c = &o.case;
        let tol = match c.source {
            Source::Test(t) => format!("{} ({t})", c.tolerance.describe()),
            Source::Here => format!("{} (set here)", c.tolerance.describe()),
        };
        let mesh = if c.meshes.len() > 1 {
            let all: Vec<String> = c.meshes.iter().map(|n| n.to_string()).collect();
            format!("{} (of {})", c.mesh_name(c.checked_mesh), all.join(", "))
        } else {
            c.mesh_name(c.checked_mesh)
        };
        let within = match (c.check.has_sequence(), o.within_from) {
            (true, Some(n)) => c.mesh_name(n),
            (true, None) => "not reached".to_string(),
            (false, _) => "-".to_string(),
        };
        out += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            i + 1,
            c.check.problem(),
            c.formulation.name(),
            c.check.quantity(),
            o.reference,
            cell(&result_text(o)),
            o.error,
            tol,
            mesh,
            within,
            if o.pass { "pass" } else { "**fail**" }
        );
    }
    if fail > 0 {
        out += "\n## Failing cases\n\n";
        for (i, o) in report.outcomes.iter().enumerate().filter(|(_, o)| !o.pass) {
            let c = &o.case;
            out += &format!(
                "- #{} {} {}, {} ({}): {}; error {}, tolerance {}.\n",
                i + 1,
                c.check.problem(),
                c.formulation.name(),
                c.check.quantity(),
                c.mesh_name(c.checked_mesh),
                result_text(o),
                o.error,
                c.tolerance.describe()
            );
        }
    }
    let problems = sequence_problems(report);
    if !problems.is_empty() {
        out += "\n## Mesh convergence\n\n\
                The error on every mesh of the sequence (the largest relative error of the case; for the B1 mesh\n\
                study, the distance of the corner from its Richardson limit, relative to the side).\n";
    }
    for id in problems {
        let rows = sequences(report, id);
        let first = rows[0];
        out += &format!("\n### {id}: {}\n\n", first.case.check.quantity());
        if let Some(dir) = plots {
            out += &format!("![{id}: convergence]({dir}/{})\n\n", plot_file(id));
        }
        let headings: Vec<String> = first.sequence.iter().map(|m| first.case.mesh_name(m.elements)).collect();
        out += &format!("| formulation | {} |\n|---|{}\n", headings.join(" | "), "---:|".repeat(headings.len()));
        for o in rows {
            let cells: Vec<String> = o
                .sequence
                .iter()
                .map(|m| match (&m.failure, o.case.check) {
                    (Some(_), _) => "failed".to_string(),
                    (None, Check::MeshConvergence(_)) => percent(m.error),
                    (None, _) => signed_percent(m.error),
                })
                .collect();
            out += &format!("| {} | {} |\n", o.case.formulation.name(), cells.join(" | "));
        }
    }
    out
}

/// The result of `o` with the solver's message if it failed.
fn result_text(o: &Outcome) -> String {
    match &o.failure {
        Some(f) if !o.pass => format!("{} (solver: {f})", o.result),
        _ => o.result.clone(),
    }
}

/// Text made safe for a Markdown table cell.
fn cell(s: &str) -> String {
    s.replace('|', "/").replace('\n', " ")
}

/// What the report's numbers mean.
const NOTES: &str = "\
- **Tolerances.** BENCHMARKS.md gives the reference values; the tolerances are those that the tests
  assert on the same problem (the file is named in the tolerance column), except where marked *set here*.
  A mesh-sequence case passes if its error is within the tolerance on the checked mesh (the one the
  tests use) and on every finer mesh of its sequence; *within tolerance from* is the coarsest mesh from
  which on that holds.
- **Errors** are relative to the reference: S1–S3 the deflection; S4 the largest error of -u and w over
  the ten load levels (the reference has three figures: its floor is about 0.5 %, see
  docs/CONVERGENCE.md); S5 the larger of the error at half the moment and the distance of the tip from
  the clamp at the full moment relative to L; M1, M2 the largest error of the six lambda
  (`lambda = omega a^2 sqrt(rho h / D)`).
- **B1, B2** have no reference history (BENCHMARKS.md): their checks are the energy balance and the
  convergence in dt and mesh. Verlet on 6 x 6 elements (B1 over 0.5 s, B2 over 0.3 s), energy sampled
  every 5 ms. The energy balance is the largest drift of kinetic + elastic + potential relative to
  the largest potential energy (the energy exchanged), with the automatic step (`dt = \"auto\"`, as
  in `examples/b1.toml` and `examples/b2.toml`: the controller of `src/solver/verlet.rs`, which
  shortens the step, rolling back, where the plate stiffens); the energy order is the ratio of the
  drifts at the fixed steps `dt_min/2` and `dt_min/4`, `dt_min` the smallest step of that automatic
  run (4 for a second-order method whose forces are the gradient of its energy; a fixed step must
  stay stable through the whole run); the order in dt is that of the corner position at the end
  from the fixed steps `dt`, `dt/2`, `dt/4`, `dt` the automatic step at the start, on 4 x 4
  elements over 0.1 s (the setting of tests/dynamics.rs). The
  generalized-alpha check is that of tests/dynamics.rs (4 x 4, 0.2 s, dt = 4, 2, 1 ms). The mesh
  study of B1 compares the corner position at 0.5 s on 4 x 4, 8 x 8 and 16 x 16: the changes c1
  (4 -> 8) and c2 (8 -> 16) shrink by r = c1 / c2 per halving, so the limit is estimated as
  x_16 + (x_16 - x_8) / (r - 1) (Richardson) and the error of 16 x 16 as c2 / (r - 1), relative to
  the side.
- On B1 the formulations legitimately differ (BENCHMARKS.md: its membrane strain reaches tens of
  percent), so agreement between them is not checked here; on B3 it is (tests/dynamics.rs).
";

/// Write the report of `report` to `out` and its plots into `plots`.
pub fn write(report: &Report, out: &Path, plots: &Path) -> Result<(), String> {
    write_plots(report, plots)?;
    let base = out.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let link = relative(plots, base);
    let text = markdown(report, Some(&link));
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| format!("cannot create {}: {e}", parent.display()))?;
    }
    lamina::output::write_atomic(out, text.as_bytes()).map_err(|e| format!("cannot write {}: {e}", out.display()))
}

/// `path` relative to `base` if it lies below it, else `path` as given
/// (as a link in Markdown, with forward slashes).
fn relative(path: &Path, base: &Path) -> String {
    let p: PathBuf = path.strip_prefix(base).map(Path::to_path_buf).unwrap_or_else(|_| path.to_path_buf());
    let s = p.to_string_lossy().replace('\\', "/");
    if s.is_empty() {
        ".".into()
    } else {
        s
    }
}
