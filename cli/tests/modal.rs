//! Modal analysis (`solver::modal`): the natural frequencies of BENCHMARKS.md
//! M1 and M2 with every formulation, the rigid-body modes of a free plate,
//! the agreement of the dense and shift-invert methods, orthonormal mode
//! shapes, the effect of membrane prestress, and what a modal run writes.
//!
//! `cargo test --release --test modal -- --nocapture` prints the measured
//! errors quoted in the README.

// Index loops mirror the index notation of the products they check.
#![allow(clippy::needless_range_loop)]

#[path = "../../tests/common/mod.rs"]
mod common;

use lamina::formulation::FormulationKind;
use lamina::model::{Model, SparseTangent};
use lamina::run::{run, RunOptions, Silent};
use lamina::scenario::{builtin, Overrides, Scenario};
use lamina::solver::modal::{self, Method, ModalOptions, ModalSolution};
use lamina::solver::statics::StaticOptions;
use lamina_study::benchmarks::{plate_frequency_hz, M1_LAMBDA, M2_LAMBDA};

const FORMULATIONS: [FormulationKind; 3] =
    [FormulationKind::LocalCauchy, FormulationKind::LocalVonKarman, FormulationKind::Continuum];

/// Built-in scenario `name` with another formulation and mesh.
fn builtin_with(name: &str, kind: FormulationKind, n: i64) -> Scenario {
    let o = Overrides { formulation: Some(kind.name().to_string()), elements: Some((n, n)), ..Default::default() };
    Scenario::parse_with(builtin(name).unwrap(), name, &o).unwrap()
}

/// The modes of `model` about the flat reference.
fn about_reference(model: &Model, method: Method, modes: usize) -> ModalSolution {
    let u = vec![0.0; model.n_coords()];
    modal::solve(model, &u, 0.0, &ModalOptions { modes, method, ..Default::default() }).unwrap()
}

/// Relative errors of the first six frequencies against `lambda` (BENCHMARKS.md).
fn errors(s: &Scenario, sol: &ModalSolution, lambda: &[f64; 6]) -> Vec<f64> {
    lambda
        .iter()
        .zip(&sol.frequencies_hz)
        .map(|(l, f)| f / plate_frequency_hz(*l, s.first_plate().size.0, &s.first_plate().material) - 1.0)
        .collect()
}

fn percent(e: &[f64]) -> String {
    e.iter().map(|v| format!("{:+.4}", 100.0 * v)).collect::<Vec<_>>().join(", ")
}

/// M1 or M2: the first six frequencies within 0.5 % on 10 x 10 for every
/// formulation (and the same numbers from all three: about the flat,
/// unstressed plate they share the linear stiffness); the coarser meshes
/// are printed for the record.
fn benchmark(name: &str, lambda: &[f64; 6]) {
    let mut first: Option<Vec<f64>> = None;
    for kind in FORMULATIONS {
        for n in [4, 6, 8, 10] {
            let s = builtin_with(name, kind, n as i64);
            let model = s.build_model();
            let sol = about_reference(&model, Method::Auto, 10);
            let e = errors(&s, &sol, lambda);
            let worst = e.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            println!(
                "{} {:<16} {n:>2} x {n:<2} ({:>4} free, {:?}): errors [%] {}  (largest {:.4} %)",
                name.to_uppercase(),
                kind.name(),
                model.n_free(),
                sol.method,
                percent(&e),
                100.0 * worst
            );
            if n == 10 {
                assert!(worst < 5e-3, "{name} {}: {}", kind.name(), percent(&e));
                match &first {
                    None => first = Some(sol.frequencies_hz.clone()),
                    Some(f) => {
                        for (a, b) in f.iter().zip(&sol.frequencies_hz) {
                            assert!((a / b - 1.0).abs() < 1e-9, "{name} {}: {a} vs {b}", kind.name());
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn m1_simply_supported_first_six_within_half_a_percent_on_10x10_for_every_formulation() {
    benchmark("m1", &M1_LAMBDA);
}

#[test]
fn m2_clamped_first_six_within_half_a_percent_on_10x10_for_every_formulation() {
    benchmark("m2", &M2_LAMBDA);
}

/// The M1 plate with its supports taken away.
fn free_plate(kind: FormulationKind, n: usize) -> Model {
    let src = builtin("m1").unwrap();
    let start = src.find("[[support]]").unwrap();
    let end = src.find("[analysis]").unwrap();
    let free = format!("{}{}", &src[..start], &src[end..])
        .replace("elements = [10, 10]", &format!("elements = [{n}, {n}]"))
        .replace("formulation = \"local-cauchy\"", &format!("formulation = \"{}\"", kind.name()));
    Scenario::parse(&free, "free.toml").unwrap().build_model()
}

#[test]
fn a_free_plate_has_six_rigid_body_modes_at_zero() {
    for kind in FORMULATIONS {
        for method in [Method::Dense, Method::ShiftInvert] {
            let model = free_plate(kind, 6);
            let sol = about_reference(&model, method, 10);
            let l = &sol.eigenvalues;
            let rigid = l[..6].iter().fold(0.0f64, |m, v| m.max(v.abs())) / l[6];
            println!(
                "free plate 6 x 6, {:<16} {method:?}: max |omega^2| of the six rigid modes / first elastic = {rigid:.1e}; \
                 f = {:.3e} .. {:.3e} Hz, then {:.4} Hz",
                kind.name(),
                sol.frequencies_hz[0],
                sol.frequencies_hz[5],
                sol.frequencies_hz[6]
            );
            assert!(rigid < 1e-8, "{} {method:?}: {rigid:e}", kind.name());
            // The first elastic mode (lambda = 13.47 for a free square plate,
            // nu = 0.3) is well separated from them.
            assert!(sol.frequencies_hz[6] > 30.0 && sol.frequencies_hz[6] < 35.0, "{}", sol.frequencies_hz[6]);
        }
    }
}

/// `A^T B` in the `M` inner product of the columns of two mode sets.
fn m_products(m: &SparseTangent, a: &[Vec<f64>], b: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let mut mb = vec![0.0; m.n];
    let mut out = vec![vec![0.0; b.len()]; a.len()];
    for (j, bj) in b.iter().enumerate() {
        m.mul_vec(bj, &mut mb);
        for (i, ai) in a.iter().enumerate() {
            out[i][j] = ai.iter().zip(&mb).map(|(x, y)| x * y).sum();
        }
    }
    out
}

#[test]
fn dense_and_shift_invert_agree() {
    // M1 on 4 x 4 (only elastic modes) and the free plate on 4 x 4 (six
    // rigid-body modes, then elastic ones), 12 modes each.
    for (label, model) in [
        ("M1 4 x 4", builtin_with("m1", FormulationKind::LocalCauchy, 4).build_model()),
        ("free 4 x 4", free_plate(FormulationKind::Continuum, 4)),
    ] {
        let d = about_reference(&model, Method::Dense, 12);
        let s = about_reference(&model, Method::ShiftInvert, 12);
        assert_eq!((d.method, s.method), (Method::Dense, Method::ShiftInvert));
        let first_elastic = d.eigenvalues.iter().copied().find(|l| *l > 1e-6 * d.eigenvalues[11]).unwrap();
        let mut worst = 0.0f64;
        for (a, b) in d.eigenvalues.iter().zip(&s.eigenvalues) {
            // Relative to the eigenvalue, or to the first elastic one for the
            // rigid-body modes (whose exact value is 0).
            worst = worst.max((a - b).abs() / a.abs().max(first_elastic));
        }
        // Mode shapes: each shift-invert mode lies in the span of the dense
        // modes of its (possibly multiple) eigenvalue. The eigenvalue of the
        // last mode may be multiple with its partner beyond the 12 (M1: the
        // pair (2,4), (4,2)): there is no common span to compare, it is left out.
        let p = m_products(&model.mass_matrix(), &d.shapes, &s.shapes);
        let mut worst_shape = 0.0f64;
        let mut compared = 0;
        for j in 0..12 {
            let lj = s.eigenvalues[j];
            let cluster = |l: f64| (l - lj).abs() <= 1e-6 * lj.abs().max(first_elastic);
            if cluster(d.eigenvalues[11]) {
                continue;
            }
            let inside: f64 = (0..12).filter(|&i| cluster(d.eigenvalues[i])).map(|i| p[i][j] * p[i][j]).sum();
            worst_shape = worst_shape.max((inside.sqrt() - 1.0).abs());
            compared += 1;
        }
        assert!(compared >= 10, "{label}: {compared}");
        println!(
            "{label}: dense vs shift-invert: eigenvalues within {worst:.1e} relative, shapes ({compared} modes) within {worst_shape:.1e} \
             (dense residual {:.1e}, shift-invert {:.1e} after {} cycles)",
            d.max_residual, s.max_residual, s.cycles
        );
        assert!(worst < 1e-8, "{label}: {worst:e}");
        assert!(worst_shape < 1e-6, "{label}: {worst_shape:e}");
    }
}

#[test]
fn mode_shapes_are_mass_orthonormal_and_stiffness_orthogonal() {
    let model = builtin_with("m2", FormulationKind::LocalVonKarman, 6).build_model();
    let m = model.mass_matrix();
    let k = modal::stiffness_about(&model, &vec![0.0; model.n_coords()], 0.0);
    for method in [Method::Dense, Method::ShiftInvert] {
        let sol = about_reference(&model, method, 10);
        let pm = m_products(&m, &sol.shapes, &sol.shapes);
        let pk = m_products(&k, &sol.shapes, &sol.shapes);
        let lmax = sol.eigenvalues[9];
        let (mut em, mut ek) = (0.0f64, 0.0f64);
        for i in 0..10 {
            for j in 0..10 {
                let delta = if i == j { 1.0 } else { 0.0 };
                em = em.max((pm[i][j] - delta).abs());
                ek = ek.max((pk[i][j] - delta * sol.eigenvalues[i]).abs() / lmax);
            }
        }
        println!("M2 6 x 6 {method:?}: |Phi^T M Phi - I| = {em:.1e}, |Phi^T K Phi - Lambda| / lambda_10 = {ek:.1e}");
        assert!(em < 1e-10 && ek < 1e-10, "{method:?}: {em:e} {ek:e}");
        assert!(sol.eigenvalues.windows(2).all(|w| w[0] <= w[1]));
    }
}

/// A square plate, `w = 0` on all edges (simply supported for bending), the
/// edge `x0` held in X, one corner in Y, under a uniform in-plane edge force
/// `n_x` [N/m] on `x1`: a uniform membrane stress `N_x` (tension if positive).
fn prestressed(kind: FormulationKind, n: usize, n_x: f64) -> String {
    format!(
        r#"
[plate]
size = [1.0, 1.0]
thickness = 0.01
elements = [{n}, {n}]
[material]
youngs_modulus = 2.0e11
poisson_ratio = 0.3
density = 7850.0
[model]
formulation = "{}"
[[support]]
kind = "coordinates"
edge = "x0"
slots = ["position", "slope-y"]
components = ["x", "z"]
[[support]]
kind = "coordinates"
edge = "x1"
slots = ["position", "slope-y"]
components = ["z"]
[[support]]
kind = "coordinates"
edge = "y0"
slots = ["position", "slope-x"]
components = ["z"]
[[support]]
kind = "coordinates"
edge = "y1"
slots = ["position", "slope-x"]
components = ["z"]
[[support]]
kind = "coordinates"
point = [0.0, 0.0]
slots = ["position"]
components = ["y"]
[[load]]
kind = "edge-force"
edge = "x1"
force_per_length = [{n_x:e}, 0.0, 0.0]
[analysis]
kind = "modal"
modes = 6
about = "static"
load_steps = 1
"#,
        kind.name()
    )
}

#[test]
fn membrane_tension_raises_and_compression_lowers_the_bending_frequencies() {
    // Simply supported plate under uniform N_x (plate theory):
    //   rho h omega_mn^2 = D pi^4 (m^2 + n^2)^2 / a^4 + N_x pi^2 m^2 / a^2.
    // N_x = 2 pi^2 D / a^2 (tension: mode (1,1) up by sqrt(1.5)) and
    // -pi^2 D / a^2 (compression, a quarter of the buckling load 4 pi^2 D / a^2).
    let n = 8;
    for kind in FORMULATIONS {
        let unstressed = Scenario::parse(&prestressed(kind, n, 0.0), "n0.toml").unwrap();
        let m = unstressed.first_plate().material;
        let (d, rho_h, pi2) = (m.bending_stiffness(), m.areal_density(), std::f64::consts::PI.powi(2));
        let exact = |n_x: f64, mm: f64, nn: f64| {
            ((d * pi2 * pi2 * (mm * mm + nn * nn).powi(2) + n_x * pi2 * mm * mm) / rho_h).sqrt()
                / (2.0 * std::f64::consts::PI)
        };
        let solve = |n_x: f64| {
            let s = Scenario::parse(&prestressed(kind, n, n_x), "prestress.toml").unwrap();
            let model = s.build_model();
            let u = modal::static_state(&model, &StaticOptions { load_steps: 1, ..Default::default() }).unwrap().u;
            modal::solve(&model, &u, 1.0, &ModalOptions { modes: 6, ..Default::default() }).unwrap()
        };
        let f0 = solve(0.0).frequencies_hz;
        // Modes (1,1), (1,2), (2,1) (split by N_x: m counts half-waves along X).
        let modes = |n_x: f64| {
            let mut e = [exact(n_x, 1.0, 1.0), exact(n_x, 1.0, 2.0), exact(n_x, 2.0, 1.0)];
            e.sort_by(f64::total_cmp);
            e
        };
        for (label, n_x) in [("tension", 2.0 * pi2 * d), ("compression", -pi2 * d)] {
            let f = solve(n_x).frequencies_hz;
            let e = modes(n_x);
            let err: Vec<f64> = (0..3).map(|i| f[i] / e[i] - 1.0).collect();
            // The shift itself, measured against the exact one.
            let shift: Vec<f64> =
                (0..3).map(|i| (f[i] * f[i] - f0[i] * f0[i]) / (e[i] * e[i] - modes(0.0)[i].powi(2)) - 1.0).collect();
            println!(
                "prestress {label:<11} {:<16} {n} x {n}: f = {:.3}, {:.3}, {:.3} Hz (unstressed {:.3}, {:.3}, {:.3}); \
                 error vs plate theory [%] {}; error of the shift omega^2 - omega_0^2 [%] {}",
                kind.name(),
                f[0],
                f[1],
                f[2],
                f0[0],
                f0[1],
                f0[2],
                percent(&err),
                percent(&shift)
            );
            for i in 0..3 {
                if n_x > 0.0 {
                    assert!(f[i] > f0[i] * 1.01, "{label} {}: mode {i}: {} vs {}", kind.name(), f[i], f0[i]);
                } else {
                    assert!(f[i] < f0[i] * 0.99, "{label} {}: mode {i}: {} vs {}", kind.name(), f[i], f0[i]);
                }
            }
            // The continuum and von Kármán strains hold the membrane-bending
            // coupling exactly; the local Cauchy one only through the element
            // rotations (its error falls as h^2 with the mesh).
            let tolerance = if kind == FormulationKind::LocalCauchy { 0.02 } else { 1e-3 };
            assert!(err.iter().all(|e| e.abs() < tolerance), "{label} {}: {}", kind.name(), percent(&err));
        }
    }
    // Local Cauchy in tension, mode (1,1), on 6, 8, 10 elements: its error
    // falls as h^2.
    let kind = FormulationKind::LocalCauchy;
    let m = Scenario::parse(&prestressed(kind, 4, 0.0), "n0.toml").unwrap().first_plate().material;
    let (d, rho_h, pi2) = (m.bending_stiffness(), m.areal_density(), std::f64::consts::PI.powi(2));
    let n_x = 2.0 * pi2 * d;
    let exact = ((d * pi2 * pi2 * 4.0 + n_x * pi2) / rho_h).sqrt() / (2.0 * std::f64::consts::PI);
    let err: Vec<f64> = [6, 8, 10]
        .iter()
        .map(|&n| {
            let model = Scenario::parse(&prestressed(kind, n, n_x), "prestress.toml").unwrap().build_model();
            let u = modal::static_state(&model, &StaticOptions { load_steps: 1, ..Default::default() }).unwrap().u;
            let sol = modal::solve(&model, &u, 1.0, &ModalOptions { modes: 1, ..Default::default() }).unwrap();
            sol.frequencies_hz[0] / exact - 1.0
        })
        .collect();
    println!("prestress tension local-cauchy, mode (1,1), 6 / 8 / 10 elements: errors [%] {}", percent(&err));
    let order = |a: f64, b: f64, ha: f64, hb: f64| (a / b).ln() / (ha / hb).ln();
    let (p1, p2) = (order(err[0], err[1], 8.0, 6.0), order(err[1], err[2], 10.0, 8.0));
    println!("  observed order {p1:.2}, {p2:.2}");
    assert!(err.iter().all(|e| *e < 0.0) && (p1 - 2.0).abs() < 0.3 && (p2 - 2.0).abs() < 0.3, "{p1} {p2}");
}

#[test]
fn a_modal_run_writes_frequencies_and_mode_shapes() {
    let dir = std::env::temp_dir().join(format!("lamina-modal-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let o = Overrides { elements: Some((4, 4)), out: Some(dir.clone()), ..Default::default() };
    let s = Scenario::parse_with(builtin("m1").unwrap(), "m1", &o).unwrap();
    let summary = run(&s, &RunOptions::default(), &mut Silent).unwrap();
    assert_eq!(summary.status, "ok");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["analysis"], "modal");
    let f: Vec<f64> = json["frequencies_hz"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert_eq!(f.len(), 10);
    assert!(f.windows(2).all(|w| w[0] <= w[1]), "{f:?}");
    assert!((f[0] / plate_frequency_hz(M1_LAMBDA[0], 1.0, &s.first_plate().material) - 1.0).abs() < 5e-3, "{}", f[0]);
    assert_eq!(json["modal"]["about"], "reference");
    let csv = std::fs::read_to_string(dir.join("frequencies.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("mode,frequency_hz"));
    for (i, line) in lines.enumerate() {
        let (mode, value) = line.split_once(',').unwrap();
        assert_eq!(mode.parse::<usize>().unwrap(), i + 1);
        assert!((value.parse::<f64>().unwrap() / f[i] - 1.0).abs() < 1e-10);
    }
    let pvd = std::fs::read_to_string(dir.join("modes.pvd")).unwrap();
    assert_eq!(pvd.matches("<DataSet ").count(), 10);
    assert!(pvd.contains("file=\"mode_000001.vtu\"") && pvd.contains("file=\"mode_000010.vtu\""));
    // Mode 1 of the simply supported plate, drawn with its largest nodal
    // displacement at 10 % of the side: the centre moves 0.1 m along Z.
    let vtu = common::read_vtu(&dir.join("mode_000001.vtu"));
    assert_eq!(vtu.point_data[0].name, "displacement");
    let disp = &vtu.point_data[0].values;
    let largest = disp.chunks(3).map(|d| (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()).fold(0.0f64, f64::max);
    let z = disp.chunks(3).map(|d| d[2].abs()).fold(0.0f64, f64::max);
    assert!((largest - 0.1).abs() < 1e-3 && (z - 0.1).abs() < 1e-3, "{largest} {z}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn lamina_run_on_the_m1_example_prints_the_frequencies() {
    let dir = std::env::temp_dir().join(format!("lamina-modal-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let example = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/m1.toml");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_lamina"))
        .arg("run")
        .arg(&example)
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("modal analysis, formulation local-cauchy, 10 x 10 elements"), "{text}");
    assert!(text.contains("10 modes about the reference state") && text.contains("47.98"), "{text}");
    assert!(dir.join("out/m1/modes.pvd").exists() && dir.join("out/m1/frequencies.csv").exists());
    std::fs::remove_dir_all(&dir).ok();
}
