//! Joints on plate points: fixed and revolute joints carrying a plate,
//! directions out of the plane.

use crate::common::{self, run_file};
use crate::fixtures::*;
use lamina_study::benchmarks::{mean_period, pendulum_period};

#[test]
fn fixed_and_revolute_joints_on_a_plate_point_carry_the_plate() {
    // MB6's plate held at the midpoint of its edge x0 by a fixed joint to
    // the ground (and once to the body of MB6, fixed to the ground): the
    // joint carries the weight and the moment weight x L/2.
    let weight = 7850.0 * 0.01 * 0.5 * 0.2 * 9.81;
    for (case, joints) in [
        ("ground", "[[joint]]\nname = \"root\"\nkind = \"fixed\"\na = { plate = \"plate\", point = [0.0, 0.1] }\nat = [0.0, 0.1, 0.0]\n"),
        (
            "body",
            "[[joint]]\nname = \"root\"\nkind = \"fixed\"\na = { body = \"base\" }\nb = { plate = \"plate\", point = [0.0, 0.1] }\nat = [0.0, 0.1, 0.0]\n\n\
             [[joint]]\nname = \"mount\"\nkind = \"fixed\"\na = { body = \"base\" }\nat = [-0.05, 0.1, 0.0]\n",
        ),
    ] {
        let dir = out_dir(&format!("fixed-point-{case}"));
        let src = mb6_file(&dir);
        let start = src.find("[[joint]]").expect("joints");
        let end = src.find("[[sensor]]").expect("sensor");
        let mut src = format!("{}{joints}\n{}", &src[..start], &src[end..]);
        if case == "ground" {
            let b0 = src.find("[[body]]").expect("body");
            let b1 = src[b0..].find("\n\n").expect("end") + b0;
            src.replace_range(b0..b1, "");
        }
        let summary = run_file(&src, &dir);
        let f = |k: &str, c: usize| summary["joints"]["root"][k][c].as_f64().expect("reaction");
        // Side b on side a: with the plate on side b the signs turn.
        let sign = if case == "body" { -1.0 } else { 1.0 };
        let (fz, my) = (sign * f("force", 2), sign * f("moment", 1));
        println!("fixed on a plate point ({case}): force {fz:.8} N of {weight:.8} N, moment {my:.8} N m of {:.8}", -0.25 * weight);
        assert!((fz / weight - 1.0).abs() < 1e-12, "{case}: {fz}");
        assert!((my / (-0.25 * weight) - 1.0).abs() < 1e-5, "{case}: moment {my}");
    }
    // MB3's plate on a revolute at the midpoint of its edge (no shaft): the
    // compound pendulum with I_o = m L^2 / 3.
    let mb3 = quiet_builtin("mb3");
    let start = mb3.find("[[body]]").expect("body");
    let end = mb3.find("[analysis]").expect("analysis");
    let src = format!(
        "{}[[joint]]\nname = \"axle\"\nkind = \"revolute\"\na = {{ plate = \"plate\", point = [0.0, 0.15] }}\nat = [0.0, 0.15, 0.0]\naxis = [0.0, 1.0, 0.0]\n\n{}",
        &mb3[..start],
        &mb3[end..]
    )
    .replace("every = 0.01", "every = 0.002");
    let dir = out_dir("revolute-point");
    run_file(&src, &dir);
    let rows = common::csv_rows(&dir.join("joints.csv"), &joint_header(&[], &["axle"]));
    let series: Vec<(f64, f64)> = rows.iter().map(|r| (r[0], r[7])).collect();
    let period = mean_period(&series).expect("two periods");
    let (l, mp) = (0.3, 7850.0 * 0.3 * 0.3 * 0.01);
    let exact = pendulum_period(mp * l * l / 3.0, mp, 9.81, 0.5 * l, 5f64.to_radians());
    println!("revolute on a plate point: period {period:.6} s against {exact:.6} s ({:.2e})", period / exact - 1.0);
    assert!((period / exact - 1.0).abs() < 2e-4, "{period} against {exact}");
}

/// A stiff steel plate 0.2 m square on 2 x 2 elements, its `extra` tables
/// and a dynamic analysis to `t_end` with the integrator setting `how`.
fn steel_square(extra: &str, how: &str, t_end: f64) -> String {
    format!(
        r#"[plate]
size = [0.2, 0.2]
thickness = 0.01
elements = [2, 2]

[material]
youngs_modulus = 2.0e11
poisson_ratio = 0.3
density = 7850.0

{extra}

[analysis]
kind = "dynamic"
{how}
t_end = {t_end}

[output]
dir = "OUT"
every = 0.01
"#
    )
}

#[test]
fn joints_on_plate_points_take_directions_out_of_the_plane() {
    // A plate point's normal is the product of its slopes: a revolute about
    // a plate's normal, on either side, and a fixed joint between two plate
    // points have equations of degree 3 or 4.
    let verlet = ("verlet", "integrator = \"verlet\"\ndt = \"auto\"");
    let alpha = ("generalized-alpha", "integrator = \"generalized-alpha\"\nrho_inf = 1.0\ndt = 1.0e-3");
    // A plate spinning at 1 rad/s about its normal on a revolute to the
    // ground at its centre: no torque about the axis, the angle is t.
    let spin = "[initial]\nangular_velocity = [0.0, 0.0, 1.0]\ncenter = [0.1, 0.1, 0.0]\n\n\
                [[joint]]\nname = \"spin\"\nkind = \"revolute\"\na = { plate = \"plate\", point = [0.1, 0.1] }\n\
                at = [0.1, 0.1, 0.0]\naxis = [0.0, 0.0, 1.0]";
    for ((integrator, how), tol) in [(verlet, 1e-9), (alpha, 1e-5)] {
        let dir = out_dir(&format!("spin-{integrator}"));
        run_file(&steel_square(spin, how, 0.1), &dir);
        let rows = common::csv_rows(&dir.join("joints.csv"), &joint_header(&[], &["spin"]));
        let worst = rows.iter().map(|r| (r[7] - r[0]).abs()).fold(0.0, f64::max);
        println!("plate spinning about its normal on a revolute ({integrator}): angle within {worst:.2e} rad of t");
        assert!(rows.last().expect("rows")[0] > 0.099 && worst < tol, "{worst}");
    }
    // A rotor spinning at 20 rad/s on a revolute along the normal of a free
    // plate (the plate on side b), and two free plates welded corner to
    // corner by a fixed joint, given a spin: momentum conserved, the rotor's
    // rate kept.
    let rotor = "[[body]]\nname = \"rotor\"\nmass = 0.5\ninertia = [1.0e-3, 1.0e-3, 2.0e-3]\n\
                 position = [0.1, 0.1, 0.02]\nangular_velocity = [0.0, 0.0, 20.0]\n\n\
                 [[joint]]\nname = \"bearing\"\nkind = \"revolute\"\na = { body = \"rotor\" }\n\
                 b = { plate = \"plate\", point = [0.1, 0.1] }\nat = [0.1, 0.1, 0.0]\naxis = [0.0, 0.0, 1.0]";
    let weld = "[initial]\nvelocity = [0.1, 0.0, 0.0]\nangular_velocity = [0.3, 0.2, 1.0]\n\n\
                [[joint]]\nname = \"weld\"\nkind = \"fixed\"\na = { plate = \"right\", point = [0.0, 0.0] }\n\
                b = { plate = \"left\", point = [0.2, 0.0] }\nat = [0.2, 0.0, 0.0]";
    // Or pinned there by a revolute along their common normal (scissors:
    // the axis in a normal to a, the equations take it in b).
    let scissors = weld.replace("name = \"weld\"\nkind = \"fixed\"", "name = \"pin\"\nkind = \"revolute\"")
        + "\naxis = [0.0, 0.0, 1.0]";
    let two = |src: String| {
        src.replace("[plate]\n", "[[plate]]\nname = \"left\"\n").replace(
            "[material]",
            "[[plate]]\nname = \"right\"\nsize = [0.2, 0.2]\nthickness = 0.01\nelements = [2, 2]\norigin = [0.2, 0.0, 0.0]\n\n[material]",
        )
    };
    for (name, (integrator, how), lin_tol, ang_tol) in [
        ("rotor", verlet, 1e-12, 1e-12),
        ("weld", verlet, 1e-12, 1e-12),
        ("weld", alpha, 1e-12, 1e-5),
        ("scissors", verlet, 1e-12, 1e-12),
    ] {
        let src = match name {
            "rotor" => steel_square(rotor, how, 0.05),
            "weld" => two(steel_square(weld, how, 0.05)),
            _ => two(steel_square(&scissors, how, 0.05)),
        };
        let dir = out_dir(&format!("{name}-{integrator}"));
        let summary = run_file(&src, &dir);
        let (lin, ang) = momentum_drifts(&summary);
        let pos = summary["constraints"]["max_position_violation"].as_f64().expect("violation");
        println!("{name} ({integrator}): momentum drifts {lin:.2e} and {ang:.2e}, position violation {pos:.2e} m");
        assert!(lin < lin_tol && ang < ang_tol && pos < 1e-10, "{name}: {lin} {ang} {pos}");
        if name == "rotor" {
            let rows = common::csv_rows(&dir.join("joints.csv"), &joint_header(&[], &["bearing"]));
            let worst = rows.iter().map(|r| (r[8] - 20.0).abs()).fold(0.0, f64::max);
            assert!(worst < 1e-9, "the rotor keeps its rate: off by {worst}");
        }
    }
}
