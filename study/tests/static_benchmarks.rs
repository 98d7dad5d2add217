//! The static benchmarks of BENCHMARKS.md (S1–S5), run from the scenario
//! files shipped in `examples/`, against plate theory and the literature.

use lamina::formulation::FormulationKind;
use lamina::run::read_sensors;
use lamina::scenario::{builtin, Overrides, Scenario};
use lamina::solver::statics::{solve, StaticOptions};
use lamina_study::benchmarks::{self, S4_MINUS_U, S4_W};

/// Run built-in scenario `name` (optionally on another mesh) and return, per
/// load step, the displacement of its first sensor.
fn run(name: &str, elements: Option<(i64, i64)>, quadrature: Option<usize>) -> (Scenario, Vec<[f64; 3]>) {
    run_with(name, FormulationKind::Continuum, elements, quadrature)
}

/// As [`run`], with another formulation.
fn run_with(
    name: &str,
    kind: FormulationKind,
    elements: Option<(i64, i64)>,
    quadrature: Option<usize>,
) -> (Scenario, Vec<[f64; 3]>) {
    let overrides = Overrides { elements, formulation: Some(kind.name().to_string()), ..Default::default() };
    let mut s = Scenario::parse_with(builtin(name).unwrap(), name, &overrides).unwrap();
    if let Some(q) = quadrature {
        s.quadrature = q;
    }
    let model = s.build_model();
    let lamina::scenario::Analysis::Static { load_steps } = s.analysis else { panic!("static") };
    let sol = solve(&model, &StaticOptions { load_steps, ..Default::default() }).unwrap();
    let d = sol
        .steps
        .iter()
        .map(|st| read_sensors(&model, &s.sensors, &st.u, &[]).into_values().next().unwrap().displacement)
        .collect();
    (s, d)
}

fn rel(a: f64, b: f64) -> f64 {
    (a / b - 1.0).abs()
}

#[test]
fn s1_simply_supported_uniform_load_within_0_1_percent_on_8x8() {
    let (s, d) = run("s1", Some((8, 8)), None);
    let reference = benchmarks::linear_reference("s1", &s).unwrap();
    let err = rel(d[0][2], reference);
    println!("S1 8x8: w = {:.6e}, reference {reference:.6e}, error {:.4} %", d[0][2], 100.0 * err);
    assert!(err < 1e-3);
}

#[test]
fn s1p_simply_supported_point_load_within_0_1_percent_on_16x16() {
    // Under a concentrated load the conforming element converges as h^2:
    // 8 x 8 is 0.28 % low (shown below), 16 x 16 meets 0.1 %.
    let (s, d8) = run("s1p", Some((8, 8)), None);
    let reference = benchmarks::linear_reference("s1p", &s).unwrap();
    let e8 = rel(d8[0][2], reference);
    let (_, d16) = run("s1p", Some((16, 16)), None);
    let e16 = rel(d16[0][2], reference);
    println!("S1p: error 8x8 {:.4} %, 16x16 {:.4} %", 100.0 * e8, 100.0 * e16);
    assert!(e16 < 1e-3);
    // Second-order convergence from below.
    assert!(d8[0][2] < d16[0][2] && d16[0][2] < reference);
    assert!((e8 / e16 - 4.0).abs() < 0.5, "convergence ratio {}", e8 / e16);
}

#[test]
fn s2_clamped_uniform_load_within_0_1_percent_on_8x8() {
    let (s, d) = run("s2", Some((8, 8)), None);
    let reference = benchmarks::linear_reference("s2", &s).unwrap();
    let err = rel(d[0][2], reference);
    println!("S2 8x8: error {:.4} %", 100.0 * err);
    assert!(err < 1e-3);
}

#[test]
fn s3_cantilever_tip_load_within_0_5_percent() {
    let (s, d) = run("s3", None, None);
    let reference = benchmarks::linear_reference("s3", &s).unwrap();
    let err = rel(d[0][2], reference);
    println!("S3 8x1: error {:.5} %", 100.0 * err);
    assert!(err < 5e-3);
}

#[test]
fn s4_cantilever_end_shear_within_1_percent_at_all_load_levels() {
    let (_, d) = run("s4", None, None);
    assert_eq!(d.len(), 10);
    for (k, dk) in d.iter().enumerate() {
        let (eu, ew) = (rel(-dk[0], S4_MINUS_U[k]), rel(dk[2], S4_W[k]));
        println!(
            "S4 P/Pmax {:.1}: -u {:.4} ({:.3}), w {:.4} ({:.3})",
            0.1 * (k + 1) as f64,
            -dk[0],
            S4_MINUS_U[k],
            dk[2],
            S4_W[k]
        );
        assert!(eu < 0.01 && ew < 0.01, "level {k}: errors {eu} {ew}");
    }
}

#[test]
fn s4_quadrature_order_5_is_converged() {
    // The default continuum quadrature (5 x 5) against 7 x 7 on the largest
    // deflection of S4: the tip moves by less than 1e-4 relative.
    let (_, d5) = run("s4", None, None);
    let (_, d7) = run("s4", None, Some(7));
    let (a, b) = (d5[9], d7[9]);
    assert!(rel(a[0], b[0]) < 1e-4 && rel(a[2], b[2]) < 1e-4, "{a:?} vs {b:?}");
}

#[test]
fn s5_roll_up_under_end_moment() {
    let (s, d) = run("s5", None, None);
    let (l, _) = s.first_plate().size;
    let ei =
        s.first_plate().material.youngs_modulus * s.first_plate().size.1 * s.first_plate().material.thickness.powi(3)
            / 12.0;
    let lamina::model::Load::EdgeMoment { per_length, .. } = s.first_plate().loads[0] else { panic!("edge moment") };
    let m_max = per_length * s.first_plate().size.1;
    assert!(rel(m_max, 2.0 * std::f64::consts::PI * ei / l) < 1e-12);
    // Step 10 of 20 is half the moment.
    let (u_ex, w_ex) = benchmarks::s5_tip(0.5 * m_max, l, ei);
    let half = d[9];
    println!("S5 M/Mmax 0.5: -u {:.5} (exact {u_ex:.5}), w {:.5} (exact {w_ex:.5})", -half[0], half[2]);
    assert!(rel(-half[0], u_ex) < 0.01 && rel(half[2], w_ex) < 0.01);
    // At M_max the strip is a full circle: the tip is back at the clamp.
    let full = d[19];
    let gap = ((l + full[0]).powi(2) + full[2].powi(2)).sqrt();
    println!("S5 M/Mmax 1.0: tip {:.2e} m from the clamp ({:.3} % of L)", gap, 100.0 * gap / l);
    assert!(gap < 0.01 * l);
}

#[test]
fn cut_back_recovers_a_load_step_too_large_for_newton() {
    // S5 in a single load step: Newton from the flat strip to the closed
    // circle fails, the increment is cut back, and the end state is right.
    let mut s = Scenario::parse(builtin("s5").unwrap(), "s5").unwrap();
    s.analysis = lamina::scenario::Analysis::Static { load_steps: 1 };
    let model = s.build_model();
    let sol = solve(&model, &StaticOptions { load_steps: 1, max_iterations: 15, ..Default::default() }).unwrap();
    assert!(sol.cutbacks > 0, "expected cut-backs");
    let d = read_sensors(&model, &s.sensors, &sol.steps[0].u, &[]).into_values().next().unwrap().displacement;
    let gap = ((s.first_plate().size.0 + d[0]).powi(2) + d[2].powi(2)).sqrt();
    println!("S5 in one step: {} cut-backs, tip {gap:.2e} m from the clamp", sol.cutbacks);
    assert!(gap < 0.01 * s.first_plate().size.0);
}

const LOCAL: [FormulationKind; 2] = [FormulationKind::LocalCauchy, FormulationKind::LocalVonKarman];

#[test]
fn local_formulations_meet_the_linear_references_as_tightly_as_the_continuum() {
    for (name, mesh, tol) in [("s1", (8, 8), 1e-3), ("s2", (8, 8), 1e-3), ("s3", (8, 1), 5e-3)] {
        let (s, dc) = run(name, Some(mesh), None);
        let reference = benchmarks::linear_reference(name, &s).unwrap();
        let ec = dc[0][2] / reference - 1.0;
        for kind in LOCAL {
            let (_, d) = run_with(name, kind, Some(mesh), None);
            let e = d[0][2] / reference - 1.0;
            println!("{name} {kind:?}: error {:+.5} % (continuum {:+.5} %)", 100.0 * e, 100.0 * ec);
            assert!(e.abs() < tol);
            // Same discretization, same linear limit: the errors agree.
            assert!((e - ec).abs() < 1e-5, "{name} {kind:?}: {e} vs continuum {ec}");
        }
    }
}

#[test]
fn s4_with_the_local_formulations() {
    // Meshes that reach 1 % at all ten load levels (docs/CONVERGENCE.md).
    for (kind, n) in [(FormulationKind::LocalCauchy, 16), (FormulationKind::LocalVonKarman, 8)] {
        let (_, d) = run_with("s4", kind, Some((n, 1)), None);
        for (k, dk) in d.iter().enumerate() {
            let (eu, ew) = (rel(-dk[0], S4_MINUS_U[k]), rel(dk[2], S4_W[k]));
            assert!(eu < 0.01 && ew < 0.01, "{kind:?} {n} x 1, level {k}: errors {eu} {ew}");
        }
    }
}

#[test]
fn s5_with_the_local_formulations() {
    for kind in LOCAL {
        let (s, d) = run_with("s5", kind, Some((64, 1)), None);
        let (l, b) = s.first_plate().size;
        let ei = s.first_plate().material.youngs_modulus * b * s.first_plate().material.thickness.powi(3) / 12.0;
        let (u_ex, w_ex) = benchmarks::s5_tip(0.5 * 2.0 * std::f64::consts::PI * ei / l, l, ei);
        let half = d[9];
        assert!(rel(-half[0], u_ex) < 0.01 && rel(half[2], w_ex) < 0.01, "{kind:?}: {half:?}");
        let full = d[19];
        let gap = ((l + full[0]).powi(2) + full[2].powi(2)).sqrt();
        println!(
            "S5 {kind:?} 64 x 1: half-moment tip ({:.4}, {:.4}), full-circle gap {:.3} % of L",
            -half[0],
            half[2],
            100.0 * gap / l
        );
        assert!(gap < 0.01 * l, "{kind:?}: gap {gap}");
    }
}
