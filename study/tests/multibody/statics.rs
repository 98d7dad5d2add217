//! Static analyses with joints, springs and body loads: reactions and
//! equilibria.

use crate::common::run_file;
use crate::fixtures::*;
use lamina::run::{run, RunOptions, Silent};
use lamina::scenario::Scenario;

#[test]
fn mb6_reactions_of_a_clamped_plate_in_statics() {
    let dir = out_dir("mb6");
    let s = Scenario::parse(&mb6_file(&dir), "mb6.toml").unwrap_or_else(|e| panic!("{e}"));
    run(&s, &RunOptions::default(), &mut Silent).unwrap_or_else(|e| panic!("{e}"));
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("summary.json")).expect("summary")).expect("json");
    let weight = 7850.0 * 0.01 * 0.5 * 0.2 * 9.81;
    let f = |j: &str, k: &str, c: usize| summary["joints"][j][k][c].as_f64().expect("reaction");
    // The clamp (the body on the plate) carries the plate's weight, and its
    // moment about the edge midpoint (0, 0.1, 0) is the weight times the
    // lever arm L/2 of the undeformed plate, about -Y.
    let (fz, my) = (f("root", "force", 2), f("root", "moment", 1));
    let (force_err, moment_err) = ((fz / weight - 1.0).abs(), (my / (-0.25 * weight) - 1.0).abs());
    println!("MB6: clamp force {fz:.10} N against {weight:.10} N ({force_err:.1e}); moment {my:.8} N m against {:.8} N m ({moment_err:.1e})", -0.25 * weight);
    assert!(force_err < 1e-8, "force {fz} against {weight}");
    assert!(moment_err < 1e-4, "moment {my}");
    for c in [0, 1] {
        assert!(f("root", "force", c).abs() < 1e-8 * weight, "no horizontal force: {}", f("root", "force", c));
    }
    // The fixed joint (the ground on the body) carries both weights; its
    // moment about the body's centre is that of the plate's weight at
    // 0.3 m from it.
    let total = weight + 3.0 * 9.81;
    let (fz, my) = (f("mount", "force", 2), f("mount", "moment", 1));
    assert!((fz / total - 1.0).abs() < 1e-8, "mount force {fz} against {total}");
    assert!((my / (-0.3 * weight) - 1.0).abs() < 1e-4, "mount moment {my} against {}", -0.3 * weight);
    let held = summary["constraints"]["max_position_violation"].as_f64().expect("violation");
    assert!(held < 1e-11, "violation {held}");
    let iterations = |s: &serde_json::Value| -> u64 {
        s["load_steps"].as_array().expect("steps").iter().map(|l| l["iterations"].as_u64().expect("it")).sum()
    };
    assert!(iterations(&summary) <= 8, "Newton's quadratic convergence: {} iterations", iterations(&summary));
    // A thin plate on a finer mesh converges as fast with the joints as on
    // the clamped support.
    let thin = |how: &str, name: &str| {
        let dir = out_dir(name);
        let src = mb6_file(&dir)
            .replace("thickness = 0.01", "thickness = 0.001")
            .replace("elements = [10, 4]", "elements = [20, 8]");
        let src = if how == "support" {
            let start = src.find("[[body]]").expect("body");
            let end = src.find("[[sensor]]").expect("sensor");
            format!("{}[[support]]\nkind = \"clamped\"\nedge = \"x0\"\n\n{}", &src[..start], &src[end..])
        } else {
            src
        };
        run_file(&src, &dir)
    };
    let (joint, support) = (thin("joint", "mb6-thin-joint"), thin("support", "mb6-thin-support"));
    println!(
        "MB6 thin, 20 x 8: {} Newton iterations with the joints, {} on the clamped support",
        iterations(&joint),
        iterations(&support)
    );
    assert!(iterations(&joint) <= iterations(&support) + 4, "{} against {}", iterations(&joint), iterations(&support));
    // The tip sags as a cantilever: between the beam's q L^4 / (8 E h^3 / 12)
    // and the plate strip's q L^4 / (8 D), D = E h^3 / (12 (1 - nu^2)).
    let q = 7850.0 * 0.01 * 9.81;
    let beam = q * 0.5f64.powi(4) / (8.0 * 2.1e11 * 0.01f64.powi(3) / 12.0);
    let strip = beam * (1.0 - 0.3 * 0.3);
    let w = -summary["sensors"]["tip"]["displacement"][2].as_f64().expect("tip");
    println!("MB6: tip sag {w:.4e} m, between the plate strip's {strip:.4e} m and the beam's {beam:.4e} m");
    assert!(w > 0.99 * strip && w < 1.01 * beam, "tip sag {w}");
}

#[test]
fn statics_with_springs_and_body_loads_find_their_equilibria() {
    // A 0.5 kg bob on an arm (a revolute about Y at the origin, the centre
    // of mass 0.5 m out along X) hangs from a vertical ground spring
    // (k = 200 N/m) above it: at equilibrium the moments of the weight and
    // of the spring's tension about the axis cancel. A wheel on a revolute
    // with a torsion spring (k = 2 N m/rad) under a torque of 0.5 N m about
    // the axis turns by 0.25 rad, and the revolute carries no moment about
    // its axis.
    let src = format!(
        r#"{GRAVITY}
[[body]]
name = "bob"
mass = 0.5
inertia = [0.001, 0.001, 0.001]
position = [0.5, 0.0, 0.0]

[[joint]]
name = "arm"
kind = "revolute"
a = {{ body = "bob" }}
at = [0.0, 0.0, 0.0]
axis = [0.0, 1.0, 0.0]

[[spring]]
name = "cord"
a = {{ body = "bob" }}
at = [0.5, 0.0, 0.3]
stiffness = 200.0

{wheel}
[[load]]
kind = "body-force"
body = "wheel"
torque = [0.0, 0.0, 0.5]

[analysis]
kind = "static"
load_steps = 4

[output]
dir = "OUT"
"#,
        wheel = wheel("1.0", "")
    );
    let dir = out_dir("static-springs");
    let summary = run_file(&src, &dir);
    let p: Vec<f64> = (0..3).map(|c| summary["bodies"]["bob"]["position"][c].as_f64().expect("p")).collect();
    let d = [p[0] - 0.5, p[1], p[2] - 0.3];
    let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let tension = 200.0 * (l - 0.3);
    let force = [-tension * d[0] / l, -tension * d[1] / l, -tension * d[2] / l - 0.5 * 9.81];
    let moment_y = p[2] * force[0] - p[0] * force[2];
    println!("statics: bob at {p:?}, spring tension {tension:.4} N, moment about the axis {moment_y:.1e} N m");
    assert!(p[2] < -1e-3, "the bob sags: {p:?}");
    assert!(moment_y.abs() < 1e-9 * 0.5 * 9.81 * 0.5, "moments do not balance: {moment_y}");
    let q = &summary["bodies"]["wheel"]["rotation"];
    let angle = 2.0 * q[3].as_f64().expect("qz").atan2(q[0].as_f64().expect("qw"));
    assert!((angle - 0.25).abs() < 1e-9, "wheel turned by {angle} rad, expected 0.25");
    let mz = summary["joints"]["axle"]["moment"][2].as_f64().expect("mz");
    assert!(mz.abs() < 1e-9, "the revolute carries no moment about its axis: {mz}");
    let fz = summary["joints"]["axle"]["force"][2].as_f64().expect("fz");
    assert!((fz - 9.81).abs() < 1e-9, "the axle carries the wheel's weight: {fz}");
    // Without the spring the arm swings down (Newton from the horizontal
    // start, load stepped) to hang straight under the pivot, the joint
    // carrying the weight.
    let free = src
        .replace("[[spring]]\nname = \"cord\"\na = { body = \"bob\" }\nat = [0.5, 0.0, 0.3]\nstiffness = 200.0\n", "");
    assert_ne!(free, src);
    let summary = run_file(&free, &out_dir("static-free"));
    let p: Vec<f64> = (0..3).map(|c| summary["bodies"]["bob"]["position"][c].as_f64().expect("p")).collect();
    println!("statics without the spring: bob at {p:?}");
    assert!(p[0].abs() < 1e-9 && (p[2] + 0.5).abs() < 1e-9, "hangs under the pivot: {p:?}");
    let fz = summary["joints"]["arm"]["force"][2].as_f64().expect("fz");
    assert!((fz - 0.5 * 9.81).abs() < 1e-9, "{fz}");
}
