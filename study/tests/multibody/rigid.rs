//! Bodies alone: pendulums, springs, loads, sensors and boxes on rigid
//! bodies against their closed-form motion.

use crate::common::{self, run_file};
use crate::fixtures::*;
use lamina::run::{run, RunOptions, Silent};
use lamina::scenario::Scenario;
use lamina_study::benchmarks::{mean_period, pendulum_period};

#[test]
fn mb1_rigid_pendulum_period_energy_and_joint() {
    // m = 2 kg, a 0.1 m cube (I = m s^2 / 6), on a spherical joint 0.5 m
    // from its centre of mass, released at rest with the arm horizontal.
    let (m, s, d, g): (f64, f64, f64, f64) = (2.0, 0.1, 0.5, 9.81);
    let i = m * s * s / 6.0;
    let src = format!(
        r#"{GRAVITY}
[[body]]
name = "bob"
mass = {m}
inertia = [{i}, {i}, {i}]
position = [{d}, 0.0, 0.0]
box = [0.1, 0.1, 0.1]

{PIVOT}
{}"#,
        dynamic("verlet", "3.5", "1.0e-3", "1.0e-3")
    );
    let dir = out_dir("mb1");
    let summary = run_file(&src, &dir);
    let rows = common::csv_rows(&dir.join("bodies.csv"), &bodies_header("bob"));
    // The period: between crossings of the middle of x's range (the arm
    // swings from +90 deg through the bottom to -90 deg and back).
    let series: Vec<(f64, f64)> = rows.iter().map(|r| (r[0], r[1])).collect();
    let period = mean_period(&series).expect("two periods");
    let io = i + m * d * d;
    let exact = pendulum_period(io, m, g, d, std::f64::consts::FRAC_PI_2);
    let err = (period / exact - 1.0).abs();
    println!("MB1: period {period:.6} s, exact {exact:.6} s, relative error {err:.2e}");
    assert!(err < 1e-4, "period {period} against {exact}: {err:.2e}");
    // Energy drift against m g d, and the joint held.
    let drift = summary["energy"]["max_abs_drift"].as_f64().expect("drift");
    println!("MB1: energy drift {:.2e} of m g d", drift / (m * g * d));
    assert!(drift < 1e-4 * m * g * d, "energy drift {drift} J");
    let violation = summary["constraints"]["max_position_violation"].as_f64().expect("violation");
    assert!(violation < 1e-9, "position violation {violation} m");
    // The body stays a rigid body: its quaternion is a unit one.
    for r in &rows {
        let q2: f64 = r[4..8].iter().map(|v| v * v).sum();
        assert!((q2 - 1.0).abs() < 1e-9, "quaternion norm^2 {q2}");
    }
    // At the bottom the joint carries the weight and the centripetal force:
    // released from rest at 90 deg, m w^2 d = 2 m g d (I_o terms: m g (1 + 2 m d^2 / I_o)).
    let joints = common::csv_rows(&dir.join("joints.csv"), "t,pivot.fx,pivot.fy,pivot.fz,pivot.mx,pivot.my,pivot.mz");
    let bottom = rows
        .iter()
        .zip(&joints)
        .take_while(|(r, _)| r[0] <= 0.5 * period)
        .min_by(|a, b| a.0[1].abs().total_cmp(&b.0[1].abs()))
        .expect("a row");
    // The force on the body at the bottom is upward: weight plus m w^2 d,
    // with w^2 = 2 m g d / I_o from the energy.
    let w2 = 2.0 * m * g * d / io;
    let expect_fz = m * g + m * w2 * d;
    let fz = bottom.1[3];
    println!("MB1: joint force at the bottom {fz:.4} N, expected {expect_fz:.4} N");
    assert!((fz / expect_fz - 1.0).abs() < 1e-2, "{fz} against {expect_fz}");
}

#[test]
fn a_torsion_spring_on_a_revolute_is_a_torsional_oscillator() {
    // A body (I = 0.02 kg m^2 about the axis) on a revolute with a spring of
    // k = 2 N m/rad, spun at 1 rad/s about the axis from the unstressed
    // angle: theta = (w0 / w) sin(w t), w = sqrt(k / I) = 10 rad/s. With a
    // damper the energy it took is the dissipated energy.
    for integrator in ["verlet", "generalized-alpha"] {
        let src = format!(
            "{}DAMPING\n\n{}",
            wheel("0.0", "angular_velocity = [0.0, 0.0, 1.0]\n"),
            dynamic(integrator, "1.3", "1.0e-3", "1.0e-3")
        );
        let dir = out_dir(&format!("spring-{integrator}"));
        let summary = run_file(&src.replace("DAMPING", ""), &dir);
        let rows = common::csv_rows(&dir.join("joints.csv"), &joint_header(&[], &["axle"]));
        let w: f64 = 10.0;
        let mut worst = 0.0f64;
        for r in &rows {
            let (t, angle, spring) = (r[0], r[7], r[9]);
            worst = worst.max((angle - 0.1 * (w * t).sin()).abs());
            assert!((spring + 2.0 * angle).abs() < 1e-12, "spring moment {spring} at angle {angle}");
        }
        let drift = summary["energy"]["max_abs_drift"].as_f64().expect("drift");
        println!("torsional oscillator ({integrator}): angle off by at most {worst:.2e} rad of 0.1, energy drift {drift:.2e} J of 0.01 J");
        // Second order in w dt = 0.01 over 2 periods.
        assert!(worst < 2e-4, "{integrator}: {worst}");
        assert!(drift < 1e-5 * 0.01 * 10.0, "{integrator}: {drift}");
        // Damped: the balance holds with the dissipated energy.
        let dir = out_dir(&format!("damper-{integrator}"));
        let summary = run_file(&src.replace("DAMPING", "damping = 0.05"), &dir);
        let e = &summary["energy"];
        let (drift, dissipated) = (e["max_abs_drift"].as_f64().expect("drift"), e["dissipated"].as_f64().expect("d"));
        println!("damped ({integrator}): dissipated {dissipated:.4e} J, balance off by {drift:.2e} J");
        assert!(dissipated > 0.3 * 0.01, "{integrator}: the damper takes energy: {dissipated}");
        // The dissipated power is integrated with the step's velocities: its
        // quadrature error is first order, about zeta w h of the energy
        // dissipated (zeta = c / (2 sqrt(k I)) = 0.125, w h = 0.01).
        let zeta_w_h = 0.05 / (2.0 * (2.0f64 * 0.02).sqrt()) * w * 1.0e-3;
        assert!(drift < 2.0 * zeta_w_h * dissipated, "{integrator}: {drift} against {dissipated}");
    }
}

#[test]
fn bodies_are_drawn_as_their_boxes_in_vtk() {
    // MB1's pendulum for 0.1 s with VTK: bodies.pvd lists one box per
    // output step, and an independent reader (meshio) finds the box around
    // the centre of mass that bodies.csv gives.
    let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/mb1.toml")).expect("mb1");
    let dir = out_dir("vtk");
    let src =
        src.replace("t_end = 3.5", "t_end = 0.1").replace("dir = \"out/mb1\"", &format!("dir = \"{}\"", dir.display()));
    let s = Scenario::parse(&src, "mb1.toml").expect("mb1");
    run(&s, &RunOptions::default(), &mut Silent).expect("run");
    let pvd = std::fs::read_to_string(dir.join("bodies.pvd")).expect("bodies.pvd");
    assert_eq!(pvd.matches("<DataSet").count(), 11, "{pvd}");
    let rows = common::csv_rows(&dir.join("bodies.csv"), &bodies_header("bob"));
    let last = rows.last().expect("rows");
    let vtu = common::read_vtu(&dir.join("bodies_000010.vtu"));
    assert_eq!(vtu.points.len(), 8 * 3);
    assert_eq!(vtu.cells[0].kind, "hexahedron");
    for c in 0..3 {
        let mean: f64 = (0..8).map(|k| vtu.points[3 * k + c]).sum::<f64>() / 8.0;
        assert!((mean - last[1 + c]).abs() < 1e-8, "box centre {mean} against {}", last[1 + c]);
    }
    for k in 0..8 {
        let d: f64 = (0..3).map(|c| (vtu.points[3 * k + c] - last[1 + c]).powi(2)).sum::<f64>().sqrt();
        assert!((d - 0.05 * 3f64.sqrt()).abs() < 1e-8, "corner {k} at {d} m from the centre");
    }
}

#[test]
fn a_body_on_a_linear_spring_bobs_about_its_static_stretch() {
    // m = 0.5 kg hangs from a ground spring (k = 200 N/m) released at the
    // unstressed length: z(t) = z0 - (m g / k)(1 - cos w t), w = sqrt(k / m)
    // = 20 rad/s; joints.csv carries the length and the tension k (l - l0).
    let (m, k, g): (f64, f64, f64) = (0.5, 200.0, 9.81);
    for integrator in ["verlet", "generalized-alpha"] {
        let src = format!(
            r#"{GRAVITY}
[[body]]
name = "bob"
mass = {m}
inertia = [0.001, 0.001, 0.001]
position = [0.0, 0.0, -0.3]

[[spring]]
name = "cord"
a = {{ body = "bob" }}
at = [0.0, 0.0, 0.0]
stiffness = {k}
DAMPING

{}"#,
            dynamic(integrator, "0.7", "1.0e-4", "1.0e-3")
        );
        let dir = out_dir(&format!("linear-spring-{integrator}"));
        let summary = run_file(&src.replace("DAMPING", ""), &dir);
        let bodies = common::csv_rows(&dir.join("bodies.csv"), &bodies_header("bob"));
        let springs = common::csv_rows(&dir.join("joints.csv"), "t,cord.length,cord.force");
        let (w, s) = ((k / m).sqrt(), m * g / k);
        let mut worst = 0.0f64;
        for (b, sp) in bodies.iter().zip(&springs) {
            let t = b[0];
            worst = worst.max((b[3] - (-0.3 - s * (1.0 - (w * t).cos()))).abs());
            assert!((sp[1] + b[3]).abs() < 1e-12, "length {} at z {}", sp[1], b[3]);
            assert!((sp[2] - k * (sp[1] - 0.3)).abs() < 1e-9, "tension {} at length {}", sp[2], sp[1]);
        }
        let drift = summary["energy"]["max_abs_drift"].as_f64().expect("drift");
        println!(
            "linear spring ({integrator}): z off by at most {worst:.2e} m of {s:.4} m, energy drift {drift:.2e} J"
        );
        // Second order in w dt = 2e-3 over 2.2 periods.
        assert!(worst < 1e-4 * s, "{integrator}: {worst}");
        assert!(drift < 1e-5 * m * g * s, "{integrator}: {drift}");
        // Damped: the balance holds with the dissipated energy.
        let dir = out_dir(&format!("linear-damper-{integrator}"));
        let summary = run_file(&src.replace("DAMPING", "damping = 2.0"), &dir);
        let e = &summary["energy"];
        let (drift, dissipated) = (e["max_abs_drift"].as_f64().expect("drift"), e["dissipated"].as_f64().expect("d"));
        println!("linear damper ({integrator}): dissipated {dissipated:.4e} J, balance off by {drift:.2e} J");
        assert!(dissipated > 0.1 * m * g * s, "{integrator}: the damper takes energy: {dissipated}");
        assert!(drift < 1e-2 * dissipated, "{integrator}: {drift} against {dissipated}");
    }
}

#[test]
fn a_free_body_under_a_force_and_a_torque_follows_newton_and_euler() {
    // No gravity. A force F = (0.6, 0, 0) N and a torque tau = (0, 0, 0.02)
    // N m about the principal axis z (I_z = 0.04 kg m^2) of a 2 kg body at
    // rest: x = F t^2 / (2 m), angle = tau t^2 / (2 I). With a table that
    // ramps the force's x factor from 0 to 1 over 1 s, x = F t^3 / (6 m).
    // The loads' work enters the energy balance as external work.
    let (m, f, tau, iz): (f64, f64, f64, f64) = (2.0, 0.6, 0.02, 0.04);
    let dir0 = out_dir("body-force-table");
    std::fs::create_dir_all(&dir0).expect("dir");
    let table = dir0.join("ramp.csv");
    std::fs::write(&table, "t,fx,fy,fz,mx,my,mz\n0,0,1,1,1,1,1\n1,1,1,1,1,1,1\n").expect("table");
    for integrator in ["verlet", "generalized-alpha"] {
        for ramp in [false, true] {
            let src = format!(
                r#"[[body]]
name = "block"
mass = {m}
inertia = [0.03, 0.035, {iz}]
position = [0.0, 0.0, 0.0]

[[load]]
kind = "body-force"
body = "block"
force = [{f}, 0.0, 0.0]
torque = [0.0, 0.0, {tau}]
{table}

{analysis}"#,
                analysis = dynamic(integrator, "1.0", "1.0e-3", "0.01"),
                table = if ramp { format!("table = {:?}", table.display().to_string()) } else { String::new() }
            );
            let dir = out_dir(&format!("body-force-{integrator}-{ramp}"));
            let summary = run_file(&src, &dir);
            let rows = common::csv_rows(&dir.join("bodies.csv"), &bodies_header("block"));
            let (mut dx, mut da) = (0.0f64, 0.0f64);
            for r in &rows {
                let t = r[0];
                let x = if ramp { f * t.powi(3) / (6.0 * m) } else { f * t * t / (2.0 * m) };
                dx = dx.max((r[1] - x).abs());
                let angle = 2.0 * r[7].atan2(r[4]);
                da = da.max((angle - tau * t * t / (2.0 * iz)).abs());
            }
            let drift = summary["energy"]["max_abs_drift"].as_f64().expect("drift");
            let work = summary["energy"]["follower_work"].as_f64().expect("work");
            println!("body force ({integrator}, ramp {ramp}): x off by {dx:.2e} m, angle by {da:.2e} rad, work {work:.4e} J, balance off by {drift:.2e} J");
            assert!(dx < 1e-6 && da < 1e-7, "{integrator} {ramp}: {dx} {da}");
            let kinetic = if ramp { 0.5 * m * (f / (2.0 * m)).powi(2) } else { 0.5 * m * (f / m).powi(2) }
                + 0.5 * iz * (tau / iz).powi(2);
            assert!(
                (work / kinetic - 1.0).abs() < 1e-3,
                "{integrator} {ramp}: work {work} against the kinetic energy {kinetic}"
            );
            assert!(drift < 1e-3 * kinetic, "{integrator} {ramp}: {drift}");
        }
    }
}

#[test]
fn a_sensor_on_a_body_follows_its_point() {
    // MB1's pendulum with a sensor at the body point (0.05, 0, 0), body axes:
    // it reads the centre plus 0.05 times the first body axis, the axis
    // taken from the quaternion of bodies.csv.
    let src = pendulum_with(&format!(
        "{PIVOT}\n[[sensor]]\nname = \"rim\"\nbody = \"bob\"\npoint = [0.05, 0.0, 0.0]\n\n[output]\ndir = \"OUT\"\nevery = 1.0e-3"
    ))
    .replace("t_end = 0.01", "t_end = 0.3");
    let dir = out_dir("body-sensor");
    run_file(&src, &dir);
    let sensors = common::csv_rows(&dir.join("sensors.csv"), "t,rim.x,rim.y,rim.z");
    let bodies = common::csv_rows(&dir.join("bodies.csv"), &bodies_header("bob"));
    assert_eq!(sensors.len(), bodies.len());
    let mut moved = 0.0f64;
    for (s, b) in sensors.iter().zip(&bodies) {
        let (w, x, y, z) = (b[4], b[5], b[6], b[7]);
        // The first column of the rotation matrix of (w, x, y, z).
        let e1 = [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)];
        for c in 0..3 {
            assert!((s[1 + c] - (b[1 + c] + 0.05 * e1[c])).abs() < 1e-12, "t = {}: {s:?} against {b:?}", s[0]);
        }
        moved = moved.max((s[3] - sensors[0][3]).abs());
    }
    assert!(moved > 0.1, "the pendulum swings: {moved}");
    // A sensor that names an unknown body, or none in a file without a plate.
    let bad = src.replace("body = \"bob\"\npoint = [0.05", "body = \"rob\"\npoint = [0.05");
    let e = Scenario::parse(&bad, "case.toml").expect_err("unknown body");
    assert!(e.key == "sensor[0].body" && e.message.contains("unknown body 'rob'"), "{e}");
    let bad = src.replace("body = \"bob\"\npoint = [0.05, 0.0, 0.0]", "point = [0.05, 0.0]");
    let e = Scenario::parse(&bad, "case.toml").expect_err("no plate");
    assert!(e.key == "sensor[0]" && e.message.contains("no [plate]"), "{e}");
}

#[test]
fn a_flat_body_swings_and_spins_as_its_inertia_says() {
    // A flat square (m = 2 kg, side 0.2 m: I = m a^2/12 (1, 1, 2)) on a
    // spherical joint 0.5 m from its centre, released at 90 deg, swinging
    // about its in-plane axis y: MB1's period with I = m a^2 / 12.
    let (m, a, d, g): (f64, f64, f64, f64) = (2.0, 0.2, 0.5, 9.81);
    let i = m * a * a / 12.0;
    let src = pendulum_with(&format!("{PIVOT}\n[output]\ndir = \"OUT\"\nevery = 1.0e-3"))
        .replace("mass = 2.0\ninertia = [0.01, 0.01, 0.01]", &format!("mass = {m}\ninertia = [{i}, {i}, {}]", 2.0 * i))
        .replace("t_end = 0.01", "t_end = 3.5");
    let dir = out_dir("flat-pendulum");
    let summary = run_file(&src, &dir);
    let rows = common::csv_rows(&dir.join("bodies.csv"), &bodies_header("bob"));
    let series: Vec<(f64, f64)> = rows.iter().map(|r| (r[0], r[1])).collect();
    let period = mean_period(&series).expect("two periods");
    let exact = pendulum_period(i + m * d * d, m, g, d, std::f64::consts::FRAC_PI_2);
    let drift = summary["energy"]["max_abs_drift"].as_f64().expect("drift");
    println!(
        "flat pendulum: period {period:.6} s against {exact:.6} s ({:.1e}), energy drift {:.1e} of m g d",
        period / exact - 1.0,
        drift / (m * g * d)
    );
    assert!((period / exact - 1.0).abs() < 1e-4, "{period} against {exact}");
    assert!(drift < 1e-4 * m * g * d, "{drift}");
    // Free, no gravity, spinning about its normal with a wobble: momentum
    // and energy kept, the spin about the normal steady (the largest
    // moment: stable).
    let src = format!(
        r#"[[body]]
name = "disk"
mass = 2.0
inertia = [0.005, 0.005, 0.01]
position = [0.0, 0.0, 0.0]
velocity = [0.1, 0.0, 0.0]
angular_velocity = [0.2, 0.0, 10.0]

{}"#,
        dynamic("verlet", "2.0", "1.0e-4", "0.01")
    );
    let dir = out_dir("flat-spin");
    let summary = run_file(&src, &dir);
    let (lin, ang) = momentum_drifts(&summary);
    let drift = summary["energy"]["max_abs_drift"].as_f64().expect("drift");
    let kinetic = summary["energy"]["initial"].as_f64().expect("e");
    println!(
        "flat disk spinning: momentum drifts {lin:.1e} / {ang:.1e}, energy {:.1e} of {kinetic:.3} J",
        drift / kinetic
    );
    assert!(lin < 1e-9 && ang < 1e-9, "{lin} {ang}");
    assert!(drift < 1e-6 * kinetic, "{drift}");
    let rows = common::csv_rows(&dir.join("bodies.csv"), &bodies_header("disk"));
    for r in &rows {
        // The angular velocity's component along the momentum stays near
        // 10 rad/s (|w| barely changes for a symmetric top).
        let w = (r[8] * r[8] + r[9] * r[9] + r[10] * r[10]).sqrt();
        assert!((w - (10.0f64 * 10.0 + 0.04).sqrt()).abs() < 1e-3, "|w| = {w} at t = {}", r[0]);
    }
}
