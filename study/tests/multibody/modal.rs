//! Modal analyses with joints: pendulums, supported plates, redundant
//! joints, the sparse method.

use crate::common::run_file;
use crate::fixtures::*;
use lamina::run::{RunOptions, Silent};
use lamina::scenario::Scenario;

/// B1's plate on `n x n` elements held by `how` (TOML), six modes about the
/// reference.
fn b1_modal(n: usize, how: &str) -> String {
    format!("{}\n{how}\n\n{}", b1_plate(n), modal("modes = 6"))
}

#[test]
fn modal_analyses_with_joints_give_the_pendulum_and_the_supported_plate() {
    // A bob hanging 0.5 m under a spherical joint, linearized about its
    // static equilibrium: the joint's prestress (mu . g'') gives the two
    // pendulum modes, omega^2 = m g d / I_o, and the spin about the arm is
    // free (0 Hz).
    let (m, d, i, g): (f64, f64, f64, f64) = (2.0, 0.5, 0.01, 9.81);
    let src = format!(
        r#"{GRAVITY}
[[body]]
name = "bob"
mass = {m}
inertia = [{i}, {i}, {i}]
position = [0.0, 0.0, -{d}]

{PIVOT}
{}"#,
        modal("about = \"static\"\nmodes = 3")
    );
    let exact = (m * g * d / (i + m * d * d)).sqrt() / std::f64::consts::TAU;
    for method in ["dense", "shift-invert"] {
        let src = src.replace("modes = 3", &format!("modes = 3\nmethod = \"{method}\""));
        let summary = run_file(&src, &out_dir(&format!("modal-pendulum-{method}")));
        assert_eq!(summary["modal"]["method"], method);
        let f = frequencies(&summary);
        println!("modal pendulum ({method}): {f:?} Hz, the pendulum's {exact:.10} Hz");
        assert!(f[0].abs() < 1e-6 * exact, "the spin about the arm is free: {}", f[0]);
        for fi in &f[1..] {
            assert!((fi / exact - 1.0).abs() < 1e-9, "{fi} against {exact}");
        }
    }
    // B1's plate hinged at x0 by the support and by a hinge joint to the
    // ground: the same lowest frequencies.
    let freqs = |how: &str, name: &str| frequencies(&run_file(&b1_modal(4, how), &out_dir(name)));
    let support = freqs(HINGED_X0, "modal-support");
    let joint = freqs(HINGE_JOINT_X0, "modal-joint");
    println!("hinged support: {support:?} Hz\nhinge joint:    {joint:?} Hz");
    // The first is the plate's rigid turn about the hinge (0 Hz up to
    // round-off either way).
    assert!(support[0].abs() < 1e-5 && joint[0].abs() < 1e-5);
    for (a, b) in support.iter().zip(&joint).skip(1) {
        assert!((a / b - 1.0).abs() < 1e-10, "{a} against {b}");
    }
    // A wheel on a revolute with a torsion spring: sqrt(k / I) / 2 pi about
    // the reference.
    let src = format!("{}\n{}", wheel("0.0", ""), modal("modes = 1"));
    let s = run_file(&src, &out_dir("modal-wheel"));
    let f = s["frequencies_hz"][0].as_f64().expect("f");
    let exact = 10.0 / std::f64::consts::TAU;
    println!("torsion spring: {f:.10} Hz against {exact:.10} Hz");
    assert!((f / exact - 1.0).abs() < 1e-12, "{f} against {exact}");
}

#[test]
fn a_modal_analysis_takes_redundant_joints() {
    // B1's plate hinged at x0 and y0 by hinge joints (their corner node's R
    // held twice: 3 redundant equations) against the hinged supports, and a
    // sprung wheel on two coaxial revolutes (5 redundant), by both methods:
    // modal analyses keep the independent equations.
    let joints = "[[joint]]\nname = \"x\"\nkind = \"hinge\"\na = { plate = \"plate\", edge = \"x0\" }\n\n\
                  [[joint]]\nname = \"y\"\nkind = \"hinge\"\na = { plate = \"plate\", edge = \"y0\" }";
    let supports = "[[support]]\nkind = \"hinged\"\nedge = \"x0\"\n\n[[support]]\nkind = \"hinged\"\nedge = \"y0\"";
    let held = frequencies(&run_file(&b1_modal(4, supports), &out_dir("redundant-supports")));
    // Statics refuses them, as dynamics does, naming the later joint.
    let statics = b1_modal(4, joints).replace("kind = \"modal\"\nmodes = 6", "kind = \"static\"")
        + "\n[[load]]\nkind = \"pressure\"\nvalue = 1.0\n";
    let s = Scenario::parse(&statics, "case.toml").expect("each joint is fine on its own");
    let err = lamina::run::run(&s, &RunOptions { in_memory: true, ..Default::default() }, &mut Silent)
        .expect_err("redundant");
    assert!(err.to_string().contains("singular: y adds"), "{err}");
    for method in ["dense", "shift-invert"] {
        let src = b1_modal(4, joints).replace("modes = 6", &format!("modes = 6\nmethod = \"{method}\""));
        let f = frequencies(&run_file(&src, &out_dir(&format!("redundant-{method}"))));
        println!("hinged on two edges by joints ({method}): {f:?} Hz\n                by supports: {held:?} Hz");
        for (a, b) in f.iter().zip(&held) {
            assert!((a / b - 1.0).abs() < 1e-10, "{method}: {a} against {b}");
        }
        let two_axles = format!(
            "{}\n[[joint]]\nname = \"axle2\"\nkind = \"revolute\"\na = {{ body = \"wheel\" }}\nat = [0.0, 0.0, 0.1]\n\
             axis = [0.0, 0.0, 1.0]\n\n{}",
            wheel("0.0", ""),
            modal(&format!("modes = 1\nmethod = \"{method}\""))
        );
        let s = run_file(&two_axles, &out_dir(&format!("two-axles-{method}")));
        let (f, exact) = (s["frequencies_hz"][0].as_f64().expect("f"), 10.0 / std::f64::consts::TAU);
        assert!((f / exact - 1.0).abs() < 1e-12, "{method}: {f} against {exact}");
        // The one motion left is all there is.
        let e = Scenario::parse(&two_axles.replace("modes = 1", "modes = 2"), "case.toml").expect("parses");
        let err = lamina::run::run(&e, &RunOptions { in_memory: true, ..Default::default() }, &mut Silent)
            .expect_err("one motion");
        assert!(err.to_string().contains("the joints leave 1 motions"), "{err}");
    }
}

#[test]
fn a_modal_analysis_with_joints_beyond_the_dense_limit_is_sparse() {
    // B1's plate on 20 x 20 elements (5292 coordinates, more than the dense
    // method takes) hinged at x0 by the support (eliminated) and by a hinge
    // joint to the ground (126 equations): `auto` takes shift-invert for both,
    // the second on the saddle-point matrix, and the frequencies agree.
    let run = |how: &str, name: &str| -> serde_json::Value { run_file(&b1_modal(20, how), &out_dir(name)) };
    let support = run(HINGED_X0, "modal-large-support");
    let joint = run(HINGE_JOINT_X0, "modal-large-joint");
    let (a, b) = (frequencies(&support), frequencies(&joint));
    println!(
        "20 x 20 hinged support: {a:?} Hz ({} solves)\nhinge joint:            {b:?} Hz ({} solves, residual {:.2e})",
        support["modal"]["solves"],
        joint["modal"]["solves"],
        joint["modal"]["max_residual"].as_f64().unwrap_or(f64::NAN)
    );
    assert_eq!(joint["modal"]["method"], "shift-invert");
    assert!(joint["modal"]["max_residual"].as_f64().expect("residual") < 1e-9);
    assert!(a[0].abs() < 1e-5 && b[0].abs() < 1e-5, "the turn about the hinge: {} {}", a[0], b[0]);
    for (x, y) in a.iter().zip(&b).skip(1) {
        assert!((x / y - 1.0).abs() < 1e-9, "{x} against {y}");
    }
}
