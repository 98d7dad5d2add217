//! Tests of modal analysis against closed forms and between the methods.

use super::*;
use crate::scenario::Scenario;

/// The M2 plate (clamped square) on `n x n` elements with extra TOML lines.
fn clamped(n: usize, extra: &str) -> Model {
    let src = crate::scenario::builtin("m2").unwrap().replace("elements = [10, 10]", &format!("elements = [{n}, {n}]"));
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
    k.extend(crate::model::System::new(&model).stiffness_entries(0.0, 0.0, &vec![0.0; n]));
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
