//! The catalogue of the study: what a case measures ([`Check`]), what it
//! must meet ([`Tolerance`]) and where that comes from ([`Source`]), the
//! settings of the dynamic runs, and every case ([`cases`]).

use lamina::formulation::FormulationKind;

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
    /// problems come from the scenario: see [`Outcome::reference`](super::Outcome::reference)).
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
    /// A length \[m\] whose magnitude is below this.
    Length(f64),
    /// An angle \[deg\] whose magnitude is below this.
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
/// Simulated time of the B1 checks \[s\] (as tests/dynamics.rs).
pub const B1_T_END: f64 = 0.5;
/// Simulated time of the B2 checks \[s\] (BENCHMARKS.md: `t in [0, 0.3] s`).
pub const B2_T_END: f64 = 0.3;
/// Output interval of the dynamic runs \[s\]: the energy balance is sampled there.
pub const EVERY: f64 = 0.005;
/// Meshes of the B1 mesh study.
pub const B1_MESHES: [usize; 3] = [4, 8, 16];
/// The check of the order in dt (as tests/dynamics.rs): 4 x 4 elements, 0.1 s.
pub const TIME_ORDER_MESH: usize = 4;
/// Its simulated time \[s\].
pub const TIME_ORDER_T_END: f64 = 0.1;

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
