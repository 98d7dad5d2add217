//! Bodies and joints (MULTIBODY.md) with the constrained explicit step
//! (RATTLE): the reference problems that need only it, against their
//! closed-form values, and the bad input the joints bring.

#[path = "../../tests/common/mod.rs"]
mod common;

use lamina::run::{run, RunOptions, Silent};
use lamina::scenario::Scenario;
use lamina_study::benchmarks::{mean_period, pendulum_period};
use std::path::Path;

fn out_dir(name: &str) -> std::path::PathBuf {
    common::out_dir("mb", name)
}

use common::run_file;

/// A file of bodies alone starts with gravity (no [plate], no [material]).
const HELD_PLATE: &str = r#"[[load]]
kind = "gravity"
acceleration = [0.0, 0.0, -9.81]
"#;

#[test]
fn mb1_rigid_pendulum_period_energy_and_joint() {
    // m = 2 kg, a 0.1 m cube (I = m s^2 / 6), on a spherical joint 0.5 m
    // from its centre of mass, released at rest with the arm horizontal.
    let (m, s, d, g): (f64, f64, f64, f64) = (2.0, 0.1, 0.5, 9.81);
    let i = m * s * s / 6.0;
    let src = format!(
        r#"{HELD_PLATE}
[[body]]
name = "bob"
mass = {m}
inertia = [{i}, {i}, {i}]
position = [{d}, 0.0, 0.0]
box = [0.1, 0.1, 0.1]

[[joint]]
name = "pivot"
kind = "spherical"
a = {{ body = "bob" }}
at = [0.0, 0.0, 0.0]

[analysis]
kind = "dynamic"
integrator = "verlet"
t_end = 3.5
dt = 1.0e-3

[output]
dir = "OUT"
every = 1.0e-3
"#
    );
    let dir = out_dir("mb1");
    let summary = run_file(&src, &dir);
    let header = "t,bob.x,bob.y,bob.z,bob.qw,bob.qx,bob.qy,bob.qz,bob.wx,bob.wy,bob.wz";
    let rows = common::csv_rows(&dir.join("bodies.csv"), header);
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

/// B1's plate on 8 x 8, the edge x0 hinged `how`, with `integrator`.
fn b1_hinged(how: &str, integrator: &str, dir: &Path) -> Vec<Vec<f64>> {
    let dt = if integrator == "verlet" { 2.0e-4 } else { 1.0e-3 };
    let src = format!(
        r#"[plate]
size = [0.3, 0.3]
thickness = 0.01
elements = [8, 8]

[material]
youngs_modulus = 1.0e5
poisson_ratio = 0.3
density = 7810.0

[model]
formulation = "local-cauchy"

{how}

[[load]]
kind = "gravity"
acceleration = [0.0, 0.0, -9.81]

[analysis]
kind = "dynamic"
integrator = "{integrator}"
t_end = 0.3
dt = {dt}

[[sensor]]
name = "corner"
point = [0.3, 0.3]

[output]
dir = "{}"
every = 0.01
"#,
        dir.display()
    );
    let s = Scenario::parse(&src, "case.toml").unwrap_or_else(|e| panic!("{e}"));
    run(&s, &RunOptions::default(), &mut Silent).unwrap_or_else(|e| panic!("{e}"));
    common::csv_rows(&dir.join("sensors.csv"), "t,corner.x,corner.y,corner.z")
}

#[test]
fn mb2_same_support_two_ways() {
    for integrator in ["verlet", "generalized-alpha"] {
        let (d1, d2) = (out_dir(&format!("mb2-support-{integrator}")), out_dir(&format!("mb2-joint-{integrator}")));
        let support = b1_hinged("[[support]]\nkind = \"hinged\"\nedge = \"x0\"", integrator, &d1);
        let joint = b1_hinged(
            "[[joint]]\nname = \"hinge\"\nkind = \"hinge\"\na = { plate = \"plate\", edge = \"x0\" }",
            integrator,
            &d2,
        );
        assert_eq!(support.len(), joint.len());
        let mut worst = 0.0f64;
        for (a, b) in support.iter().zip(&joint) {
            for c in 1..4 {
                worst = worst.max((a[c] - b[c]).abs());
            }
        }
        let fall = support.last().expect("rows")[3].abs();
        println!("MB2 ({integrator}): corners differ by at most {worst:.2e} m (the corner fell {fall:.3} m)");
        assert!(fall > 0.05, "the plate falls");
        assert!(worst < 1e-6, "{integrator}: corners differ by {worst} m");
    }
}

/// MB4's claims on a plate with a body clamped to its edge x0, no gravity,
/// no support, given a drift and a spin: momentum conserved (RATTLE exactly;
/// generalized-alpha with rho_inf = 1 to its tolerances), joints held.
#[test]
fn a_body_clamped_to_the_plate_keeps_the_momentum_of_a_free_system() {
    let src = r#"[plate]
size = [0.3, 0.2]
thickness = 0.002
elements = [3, 2]

[material]
youngs_modulus = 1.0e7
poisson_ratio = 0.3
density = 2700.0

[initial]
velocity = [0.2, -0.1, 0.05]
angular_velocity = [0.3, 0.5, 1.0]
center = [0.0, 0.1, 0.0]

[[body]]
name = "bus"
mass = 0.5
inertia = [0.002, 0.003, 0.004]
position = [-0.05, 0.1, 0.0]

[[joint]]
name = "root"
kind = "clamp"
a = { plate = "plate", edge = "x0" }
b = { body = "bus" }

[analysis]
kind = "dynamic"
INTEGRATOR
t_end = 0.5

[output]
dir = "OUT"
every = 0.01
"#;
    for (integrator, setting, lin_tol, ang_tol) in [
        ("verlet", "integrator = \"verlet\"\ndt = 2.0e-5", 1e-9, 1e-9),
        ("generalized-alpha", "integrator = \"generalized-alpha\"\nrho_inf = 1.0\ndt = 1.0e-3", 1e-7, 1e-4),
    ] {
        let dir = out_dir(&format!("mb4-{integrator}"));
        let summary = run_file(&src.replace("INTEGRATOR", setting), &dir);
        let (lin, ang) = momentum_drifts(&summary);
        let pos = summary["constraints"]["max_position_violation"].as_f64().expect("violation");
        let e = &summary["energy"];
        let drift = e["max_abs_drift"].as_f64().expect("drift");
        let kinetic0 = {
            let rows = common::csv_rows(&dir.join("energy.csv"), "t,kinetic,elastic,potential,total,dissipated");
            rows[0][1]
        };
        println!(
            "free flight ({integrator}): linear drift {lin:.2e}, angular drift {ang:.2e}, energy drift {:.2e} of the kinetic energy, position violation {pos:.2e} m",
            drift / kinetic0
        );
        assert!(lin < lin_tol, "{integrator}: linear momentum drifts by {lin:e}");
        assert!(ang < ang_tol, "{integrator}: angular momentum drifts by {ang:e}");
        assert!(drift < 1e-4 * kinetic0, "{integrator}: energy drifts by {drift:e} J of {kinetic0:e} J");
        assert!(pos < 1e-8, "{integrator}: {pos}");
        // The body turns with the plate.
        let w = &summary["bodies"]["bus"]["angular_velocity"];
        assert!(w[2].as_f64().expect("wz").abs() > 0.1, "{w}");
    }
}

/// MB3, the rigid limit: a stiff steel plate clamped at x0 to a body whose
/// centre of mass is on the edge line, the body on a revolute joint to
/// ground about that line (global Y), hanging 5 deg from straight down:
/// the period of the compound pendulum within 0.5 %.
#[test]
fn mb3_rigid_limit_is_a_compound_pendulum() {
    let (l, h, rho, g): (f64, f64, f64, f64) = (0.3, 0.01, 7850.0, 9.81);
    let theta0 = 5f64.to_radians();
    let mp = rho * l * l * h;
    // The plate hangs down from the edge line along Y through the origin:
    // x_axis along (sin th0, 0, -cos th0).
    let (s0, c0) = (theta0.sin(), theta0.cos());
    let src = format!(
        r#"[plate]
size = [{l}, {l}]
thickness = {h}
elements = [2, 2]
x_axis = [{s0}, 0.0, {mc0}]
y_axis = [0.0, 1.0, 0.0]

[material]
youngs_modulus = 2.1e11
poisson_ratio = 0.3
density = {rho}

[[load]]
kind = "gravity"
acceleration = [0.0, 0.0, -{g}]

[[body]]
name = "shaft"
mass = 1.0
inertia = [0.01, 0.01, 0.01]
position = [0.0, {half}, 0.0]

[[joint]]
name = "root"
kind = "clamp"
a = {{ plate = "plate", edge = "x0" }}
b = {{ body = "shaft" }}

[[joint]]
name = "axle"
kind = "revolute"
a = {{ body = "shaft" }}
at = [0.0, {half}, 0.0]
axis = [0.0, 1.0, 0.0]

[analysis]
kind = "dynamic"
integrator = "generalized-alpha"
rho_inf = 1.0
t_end = 2.5
dt = 2.0e-3

[output]
dir = "OUT"
every = 2.0e-3
"#,
        mc0 = -c0,
        half = 0.5 * l
    );
    let dir = out_dir("mb3");
    run_file(&src, &dir);
    let rows = common::csv_rows(&dir.join("joints.csv"), &joint_header(&["root"], &["axle"]));
    // The angle is 0 at the start and swings to about -2 theta0 and back:
    // the period between crossings of the middle of its range.
    let angle: Vec<(f64, f64)> = rows.iter().map(|r| (r[0], r[r.len() - 3])).collect();
    let (lo, hi) = angle.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
    println!("MB3: the revolute angle swings over [{lo:.5}, {hi:.5}] rad (2 theta0 = {:.5})", 2.0 * theta0);
    assert!(((hi - lo) / (2.0 * theta0) - 1.0).abs() < 0.02, "swing {lo}..{hi}");
    let period = mean_period(&angle).expect("two periods");
    let io = mp * l * l / 3.0 + 0.01;
    let exact = pendulum_period(io, mp, g, l / 2.0, theta0);
    let err = (period / exact - 1.0).abs();
    println!("MB3: period {period:.5} s, compound pendulum {exact:.5} s, error {:.3} %", 100.0 * err);
    assert!(err < 5e-3, "period {period} against {exact}");
}

/// A pendulum file with `joint` as its joint table (line 1 of the table is
/// the `[[joint]]` header).
fn pendulum_with(joint: &str) -> String {
    format!(
        r#"{HELD_PLATE}
[[body]]
name = "bob"
mass = 2.0
inertia = [0.01, 0.01, 0.01]
position = [0.5, 0.0, 0.0]

{joint}

[analysis]
kind = "dynamic"
integrator = "verlet"
t_end = 0.01
dt = 1.0e-3
"#
    )
}

#[test]
fn bad_joints_are_named_with_their_line() {
    let cases = [
        // The sides do not meet at t = 0: the body point `at` is not where
        // the plate point is.
        (
            "[[joint]]\nname = \"j\"\nkind = \"spherical\"\na = { plate = \"plate\", point = [0.1, 0.1] }\nb = { body = \"bob\" }\nat = [0.5, 0.0, 0.0]",
            "joint[0]",
            "do not meet",
        ),
        ("[[joint]]\nname = \"j\"\nkind = \"spherical\"\na = { body = \"rob\" }\nat = [0.0, 0.0, 0.0]", "joint[0].a.body", "unknown body 'rob'"),
        (
            "[[joint]]\nname = \"j\"\nkind = \"hinge\"\na = { plate = \"panel\", edge = \"x0\" }\nb = { body = \"bob\" }",
            "joint[0].a.plate",
            "unknown plate 'panel'",
        ),
        ("[[joint]]\nname = \"j\"\nkind = \"spherical\"\na = { body = \"bob\" }", "joint[0]", "`at` is needed"),
        (
            "[[joint]]\nname = \"j\"\nkind = \"revolute\"\na = { body = \"bob\" }\nat = [0.0, 0.0, 0.0]",
            "joint[0]",
            "`axis` is needed",
        ),
        (
            "[[joint]]\nname = \"j\"\nkind = \"spherical\"\na = { body = \"bob\" }\nat = [0.0, 0.0, 0.0]\ndrive = { law = \"constant-rate\", rate = 1.0 }",
            "joint[0].drive",
            "prescribes the angle of a revolute",
        ),
        ("[[joint]]\nname = \"j\"\nkind = \"weld\"\na = { body = \"bob\" }", "joint[0].kind", "unknown joint kind"),
        (
            "[[joint]]\nname = \"j\"\nkind = \"spherical\"\na = { body = \"bob\", edge = \"x0\" }\nat = [0.0, 0.0, 0.0]",
            "joint[0].a",
            "must be { body = NAME }",
        ),
    ];
    // A plate for the cases that name one (0.3 x 0.3 at the origin).
    let plate = "[plate]\nsize = [0.3, 0.3]\nthickness = 0.01\nelements = [2, 2]\n\n\
                 [material]\nyoungs_modulus = 1.0e5\npoisson_ratio = 0.3\ndensity = 7810.0\n\n";
    for (joint, key, message) in cases {
        let src = pendulum_with(joint);
        let src = if joint.contains("plate =") || joint.contains("edge =") { format!("{plate}{src}") } else { src };
        let e = Scenario::parse(&src, "case.toml").expect_err(joint);
        let line = src.lines().position(|l| l.starts_with("[[joint]]")).expect("joint") + 1;
        assert_eq!(e.key, key, "{joint}: {e}");
        assert!(e.message.contains(message), "{joint}: {e}");
        let at = e.line.expect("a line");
        assert!(at >= line && at <= line + 6, "{joint}: line {at}, the table starts at {line}: {e}");
    }
    // Without a [plate], a side that names one is refused.
    let src = pendulum_with("[[joint]]\nname = \"j\"\nkind = \"hinge\"\na = { plate = \"plate\", edge = \"x0\" }");
    let e = Scenario::parse(&src, "case.toml").expect_err("no plate");
    assert!(e.key == "joint[0].a" && e.message.contains("no [plate]"), "{e}");
    // An unphysical body is refused with its reason.
    let bad = pendulum_with("").replace("inertia = [0.01, 0.01, 0.01]", "inertia = [0.01, 0.01, 0.03]");
    let e = Scenario::parse(&bad, "case.toml").expect_err("unphysical");
    assert!(e.key == "body[0].inertia" && e.message.contains("not a physical"), "{e}");
    // More modes than the system has coordinates.
    let modal = pendulum_with("").replace(
        "kind = \"dynamic\"\nintegrator = \"verlet\"\nt_end = 0.01\ndt = 1.0e-3",
        "kind = \"modal\"\nmodes = 5000\nmethod = \"shift-invert\"",
    );
    let e = Scenario::parse(&modal, "case.toml").expect_err("modal");
    assert!(e.key == "analysis.modes" && e.message.contains("free coordinates"), "{e}");
}

#[test]
fn redundant_joints_are_refused_before_the_run_naming_the_joint() {
    let two = "[[joint]]\nname = \"pivot\"\nkind = \"spherical\"\na = { body = \"bob\" }\nat = [0.0, 0.0, 0.0]\n\n\
               [[joint]]\nname = \"again\"\nkind = \"spherical\"\na = { body = \"bob\" }\nat = [0.0, 0.0, 0.0]";
    let dir = out_dir("redundant");
    let src = format!("{}\n[output]\ndir = \"{}\"\n", pendulum_with(two), dir.display());
    let s = Scenario::parse(&src, "case.toml").expect("each joint is fine on its own");
    let e = run(&s, &RunOptions::default(), &mut Silent).expect_err("redundant");
    let text = e.to_string();
    assert!(text.contains("again") && text.contains("singular") && !text.contains("pivot,"), "{text}");
}

use common::StopAt;

/// A plate clamped to a body on a revolute joint to ground (bilinear
/// constraints: no cached projection), a body on a driven revolute
/// (time-dependent equations) tied to the plate by a spring, and a torque
/// on the hub ramped by a table, with checkpoints.
const RESUME_CASE: &str = r#"[plate]
size = [0.2, 0.1]
thickness = 0.002
elements = [2, 1]

[material]
youngs_modulus = 1.0e6
poisson_ratio = 0.3
density = 1000.0

[[load]]
kind = "gravity"
acceleration = [0.0, 0.0, -9.81]

[[body]]
name = "hub"
mass = 0.2
inertia = [1.0e-4, 1.0e-4, 1.5e-4]
position = [0.0, 0.05, 0.0]

[[joint]]
name = "root"
kind = "clamp"
a = { plate = "plate", edge = "x0" }
b = { body = "hub" }

[[joint]]
name = "axle"
kind = "revolute"
a = { body = "hub" }
at = [0.0, 0.05, 0.0]
axis = [0.0, 1.0, 0.0]

[[joint]]
name = "motor"
kind = "revolute"
a = { body = "shaker" }
at = [0.5, 0.0, 0.0]
axis = [0.0, 0.0, 1.0]
drive = { law = "harmonic", amplitude = 0.3, frequency = 4.0 }

[[body]]
name = "shaker"
mass = 0.3
inertia = [1.0e-3, 1.2e-3, 2.0e-3]
position = [0.5, 0.0, 0.0]

[[spring]]
name = "tether"
a = { body = "shaker", point = [0.05, 0.0, 0.0] }
b = { plate = "plate", point = [0.2, 0.1] }
stiffness = 20.0
damping = 0.05

[[load]]
kind = "body-force"
body = "hub"
torque = [0.0, 0.002, 0.0]
table = "TABLE"

[analysis]
kind = "dynamic"
integrator = "verlet"
t_end = 0.2
dt = 5.0e-5

[output]
dir = "OUT"
every = 0.01
checkpoint_every = 0.05
"#;

/// [`RESUME_CASE`] with its body load's table written (a ramp over 0.1 s).
fn resume_case() -> String {
    let dir = std::env::temp_dir().join(format!("lamina-mb-tables-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let table = dir.join("torque.csv");
    std::fs::write(&table, "t,fx,fy,fz,mx,my,mz\n0,1,1,1,0,0,0\n0.1,1,1,1,1,1,1\n").expect("table");
    RESUME_CASE.replace("TABLE", &table.display().to_string())
}

/// Run `src` whole, and stopped at t = 0.123 s then resumed: the CSV files
/// must be the same bits. Returns the whole run's summary and directory.
fn resumed_equals_whole(src: &str, name: &str) -> (serde_json::Value, std::path::PathBuf) {
    let (whole, parted) = (out_dir(&format!("{name}-whole")), out_dir(&format!("{name}-parted")));
    let summary = run_file(src, &whole);
    let s = Scenario::parse(&src.replace("OUT", &parted.display().to_string()), "case.toml").expect("scenario");
    let stopped = run(&s, &RunOptions::default(), &mut StopAt(0.123));
    assert!(stopped.is_err(), "the run stops");
    lamina::run::resume(&parted, &RunOptions::default(), &mut Silent).unwrap_or_else(|e| panic!("{e}"));
    for file in ["bodies.csv", "joints.csv", "sensors.csv", "energy.csv"] {
        let (a, b) = (std::fs::read(whole.join(file)).expect(file), std::fs::read(parted.join(file)).expect(file));
        assert!(a == b, "{name}: {file} differs after the resume");
    }
    (summary, whole)
}

#[test]
fn a_resumed_multibody_run_equals_an_uninterrupted_one() {
    let (summary, whole) = resumed_equals_whole(&resume_case(), "resume");
    // The hinge angle of the revolute follows the fall: the plate swings
    // down about the axle (positive about +Y: +X turns towards -Z).
    let header =
        format!("{},{}", joint_header(&["root"], &["axle"]), joint_header(&[], &["motor"]).replacen("t,", "", 1));
    let rows =
        common::csv_rows(&whole.join("joints.csv"), &format!("{header},motor.drive_torque,tether.length,tether.force"));
    let angle = rows.last().map(|r| r[1 + 6 + 6]).expect("rows");
    // The driven one follows its law: 0.3 sin(2 pi 4 t).
    for r in &rows {
        let driven = r[r.len() - 6];
        assert!(
            (driven - 0.3 * (std::f64::consts::TAU * 4.0 * r[0]).sin()).abs() < 1e-9,
            "driven angle {driven} at {}",
            r[0]
        );
    }
    println!("revolute angle at t = 0.2 s: {angle:.4} rad");
    assert!(angle > 0.05, "the plate swings down about +Y: angle {angle}");
    assert!(summary["constraints"]["max_position_violation"].as_f64().expect("violation") < 1e-9);
}

/// The summary's largest linear and angular momentum drifts.
fn momentum_drifts(summary: &serde_json::Value) -> (f64, f64) {
    let mom = &summary["momentum"];
    (mom["max_linear_drift"].as_f64().expect("linear"), mom["max_angular_drift"].as_f64().expect("angular"))
}

/// The header of `joints.csv` for joints without and with an angle.
fn joint_header(plain: &[&str], turning: &[&str]) -> String {
    let mut h = vec!["t".to_string()];
    for n in plain {
        h.extend(["fx", "fy", "fz", "mx", "my", "mz"].iter().map(|k| format!("{n}.{k}")));
    }
    for n in turning {
        h.extend(["fx", "fy", "fz", "mx", "my", "mz", "angle", "rate", "spring"].iter().map(|k| format!("{n}.{k}")));
    }
    h.join(",")
}

#[test]
fn a_torsion_spring_on_a_revolute_is_a_torsional_oscillator() {
    // A body (I = 0.02 kg m^2 about the axis) on a revolute with a spring of
    // k = 2 N m/rad, spun at 1 rad/s about the axis from the unstressed
    // angle: theta = (w0 / w) sin(w t), w = sqrt(k / I) = 10 rad/s. With a
    // damper the energy it took is the dissipated energy.
    for integrator in ["verlet", "generalized-alpha"] {
        let src = format!(
            r#"[[body]]
name = "wheel"
mass = 1.0
inertia = [0.011, 0.012, 0.02]
position = [0.0, 0.0, 0.0]
angular_velocity = [0.0, 0.0, 1.0]

[[joint]]
name = "axle"
kind = "revolute"
a = {{ body = "wheel" }}
at = [0.0, 0.0, 0.0]
axis = [0.0, 0.0, 1.0]
stiffness = 2.0
DAMPING

[analysis]
kind = "dynamic"
integrator = "{integrator}"
t_end = 1.3
dt = 1.0e-3

[output]
dir = "OUT"
every = 1.0e-3
"#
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
    let rows = common::csv_rows(
        &dir.join("bodies.csv"),
        "t,bob.x,bob.y,bob.z,bob.qw,bob.qx,bob.qy,bob.qz,bob.wx,bob.wy,bob.wz",
    );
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

/// MB5, the spin-up of Simo & Vu-Quoc (1986): a strip (L = 10 m, EA = 2.8e7 N,
/// EI = 1.4e4 N m^2, rho A = 1.2 kg/m) clamped to a hub on a revolute about
/// Z driven by the spin-up law (6 rad/s after a 15 s ramp). After the ramp
/// the tip's mean radial stretch is rho A w^2 L^3 / (3 EA) = 5.14e-4 m
/// (within 5 %), and the energy balance with the drive's work closes within
/// 1e-3 of the final kinetic energy (about 7200 J). (MB5's comparison of the
/// tip lag with an independent beam solution is not made here.)
#[test]
fn mb5_spin_up_stretch_and_energy_with_the_drive() {
    let src = lamina::scenario::builtin("mb5")
        .expect("built in")
        .replace("dir = \"out/mb5\"", "dir = \"OUT\"")
        .replace("vtk = true", "vtk = false")
        .replace("plots = true", "plots = false");
    let dir = out_dir("mb5");
    let summary = run_file(&src, &dir);
    let rows = common::csv_rows(&dir.join("sensors.csv"), "t,tip.x,tip.y,tip.z");
    let after: Vec<f64> =
        rows.iter().filter(|r| r[0] >= 15.0).map(|r| (r[1] * r[1] + r[2] * r[2]).sqrt() - 10.0).collect();
    let mean = after.iter().sum::<f64>() / after.len() as f64;
    let exact = 1.2 * 36.0 * 1000.0 / (3.0 * 2.8e7);
    println!("MB5: mean radial stretch of the tip after the ramp {mean:.4e} m, reference {exact:.4e} m");
    assert!((mean / exact - 1.0).abs() < 0.05, "{mean} against {exact}");
    // The energy balance with the driver's work.
    let energy = common::csv_rows(&dir.join("energy.csv"), "t,kinetic,elastic,potential,total,dissipated,driver_work");
    let last = energy.last().expect("rows");
    let drift = summary["energy"]["max_abs_drift"].as_f64().expect("drift");
    println!("MB5: final kinetic energy {:.1} J, driver work {:.1} J, balance off by {drift:.3e} J", last[1], last[6]);
    assert!((last[1] - 7200.0).abs() < 0.01 * 7200.0, "kinetic {}", last[1]);
    assert!(drift < 1e-3 * last[1], "balance {drift}");
    // The drive's torque: it does the driver's work (and spins up the hub too).
    let joints = common::csv_rows(
        &dir.join("joints.csv"),
        &format!("{},motor.drive_torque", joint_header(&["root"], &["motor"])),
    );
    assert!(joints.iter().any(|r| r[r.len() - 1].abs() > 10.0), "the drive torque is felt");
    // The tip's transverse displacement in the hub frame against the
    // independent beam solution (20 Hermite beam elements, Newmark, dt = 1
    // ms), within 1 % of its peak over 0-20 s.
    let law = lamina::model::joint::DriveLaw::SpinUp { rate: 6.0, ramp: 15.0 };
    let beam = lamina_study::benchmarks::spin_up_beam_tip(&law, 10.0, 1.4e4, 1.2, 20, 1.0e-3, 0.05, 20.0);
    assert_eq!(beam.len(), rows.len());
    let peak = beam.iter().fold(0.0f64, |m, p| m.max(p.1.abs()));
    let t_peak = beam.iter().max_by(|a, b| a.1.abs().total_cmp(&b.1.abs())).expect("rows").0;
    let mut worst = 0.0f64;
    for (r, (t, vb)) in rows.iter().zip(&beam) {
        assert!((r[0] - t).abs() < 1e-9, "times {} and {t}", r[0]);
        let (theta, _, _) = law.at(*t);
        let v = -theta.sin() * r[1] + theta.cos() * r[2];
        worst = worst.max((v - vb).abs());
    }
    // The reference itself: MULTIBODY.md quotes a peak lag of about 0.57 m
    // near t = 7 s.
    assert!((0.55..0.6).contains(&peak) && (6.0..8.0).contains(&t_peak), "beam peak {peak} m at {t_peak} s");
    println!("MB5: beam solution's peak lag {peak:.4} m at t = {t_peak:.2} s; the plate's tip differs by at most {worst:.2e} m ({:.2} % of the peak)", 100.0 * worst / peak);
    assert!(worst < 0.01 * peak, "{worst} m against the peak {peak} m");
}

#[test]
fn a_joint_that_repeats_a_support_adds_nothing_and_runs() {
    // A clamp joint to ground on an edge the supports clamp already: all its
    // equations hold trivially and are dropped; the run is the plain one.
    let src = r#"[plate]
size = [0.2, 0.1]
thickness = 0.002
elements = [2, 1]

[material]
youngs_modulus = 1.0e6
poisson_ratio = 0.3
density = 1000.0

[[support]]
kind = "clamped"
edge = "x0"

[[load]]
kind = "gravity"
acceleration = [0.0, 0.0, -9.81]

[[joint]]
name = "again"
kind = "clamp"
a = { plate = "plate", edge = "x0" }

[analysis]
kind = "dynamic"
integrator = "verlet"
t_end = 0.01
dt = 1.0e-4

[output]
dir = "OUT"
every = 0.005
"#;
    let dir = out_dir("repeat");
    let summary = run_file(src, &dir);
    assert_eq!(summary["status"], "ok");
    let j = &summary["joints"]["again"]["force"];
    assert_eq!(j[0].as_f64(), Some(0.0), "{j}");
}

#[test]
fn a_body_on_a_linear_spring_bobs_about_its_static_stretch() {
    // m = 0.5 kg hangs from a ground spring (k = 200 N/m) released at the
    // unstressed length: z(t) = z0 - (m g / k)(1 - cos w t), w = sqrt(k / m)
    // = 20 rad/s; joints.csv carries the length and the tension k (l - l0).
    let (m, k, g): (f64, f64, f64) = (0.5, 200.0, 9.81);
    for integrator in ["verlet", "generalized-alpha"] {
        let src = format!(
            r#"{HELD_PLATE}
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

[analysis]
kind = "dynamic"
integrator = "{integrator}"
t_end = 0.7
dt = 1.0e-4

[output]
dir = "OUT"
every = 1.0e-3
"#
        );
        let dir = out_dir(&format!("linear-spring-{integrator}"));
        let summary = run_file(&src.replace("DAMPING", ""), &dir);
        let bodies = common::csv_rows(
            &dir.join("bodies.csv"),
            "t,bob.x,bob.y,bob.z,bob.qw,bob.qx,bob.qy,bob.qz,bob.wx,bob.wy,bob.wz",
        );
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
fn a_spring_between_a_body_and_the_plate_keeps_the_momentum_of_the_free_pair() {
    // A free plate and a body tied by a stretched spring, spinning and
    // drifting with no gravity: an internal central force keeps both
    // momenta (constrained Verlet conserves them to round-off).
    let src = r#"[plate]
size = [0.4, 0.2]
thickness = 0.002
elements = [4, 2]

[material]
youngs_modulus = 1.0e7
poisson_ratio = 0.33
density = 2700.0

[[body]]
name = "tip"
mass = 0.3
inertia = [0.001, 0.002, 0.002]
position = [0.7, 0.1, 0.05]
velocity = [0.0, 0.5, 0.0]

[[spring]]
name = "tether"
a = { body = "tip", point = [-0.02, 0.0, 0.0] }
b = { plate = "plate", point = [0.4, 0.1] }
stiffness = 500.0
damping = 0.5
length = 0.2

[initial]
velocity = [0.1, 0.0, 0.0]
angular_velocity = [0.0, 0.0, 1.0]

[analysis]
kind = "dynamic"
integrator = "verlet"
t_end = 0.2
dt = 2.0e-5

[output]
dir = "OUT"
every = 0.01
"#;
    let dir = out_dir("spring-momentum");
    let summary = run_file(src, &dir);
    let (lin, ang) = momentum_drifts(&summary);
    println!("spring between body and plate: momentum drifts {lin:.2e} (linear), {ang:.2e} (angular)");
    assert!(lin < 1e-9 && ang < 1e-9, "{lin} {ang}");
    let springs = common::csv_rows(&dir.join("joints.csv"), "t,tether.length,tether.force");
    assert!(springs.iter().any(|r| (r[1] - springs[0][1]).abs() > 1e-3), "the spring pulls the pair together");
    let dissipated = summary["energy"]["dissipated"].as_f64().expect("dissipated");
    assert!(dissipated > 0.0);
}

#[test]
fn bad_springs_are_named_with_their_line() {
    let cases = [
        ("[[spring]]\nname = \"s\"\na = { body = \"bob\" }\nat = [0.5, 0.0, 0.0]\nstiffness = 1.0", "spring[0]", "ends meet"),
        ("[[spring]]\nname = \"s\"\na = { body = \"rob\" }\nat = [0.0, 0.0, 0.0]\nstiffness = 1.0", "spring[0].a.body", "unknown body 'rob'"),
        ("[[spring]]\nname = \"s\"\na = { body = \"bob\" }\nstiffness = 1.0", "spring[0]", "give its point as at"),
        (
            "[[spring]]\nname = \"s\"\na = { body = \"bob\" }\nb = { body = \"bob\", point = [0.1, 0.0, 0.0] }\nat = [0.0, 0.0, 0.0]\nstiffness = 1.0",
            "spring[0]",
            "not both",
        ),
        ("[[spring]]\nname = \"s\"\na = { body = \"bob\" }\nat = [0.0, 0.0, 0.0]\nstiffness = -1.0", "spring[0].stiffness", "N/m"),
        (
            "[[spring]]\nname = \"s\"\na = { body = \"bob\", point = [0.1, 0.0] }\nat = [0.0, 0.0, 0.0]\nstiffness = 1.0",
            "spring[0].a.point",
            "3 finite numbers",
        ),
        (
            "[[spring]]\nname = \"s\"\na = { body = \"bob\" }\nat = [0.0, 0.0, 0.0]\nstiffness = 1.0\nlength = -0.1",
            "spring[0].length",
            "zero or positive",
        ),
        (
            "[[spring]]\nname = \"s\"\na = { plate = \"plate\", point = [0.1, 0.1] }\nat = [0.0, 0.0, 1.0]\nstiffness = 1.0",
            "spring[0].a.plate",
            "no [plate]",
        ),
    ];
    for (spring, key, message) in cases {
        let src = pendulum_with(spring);
        let e = Scenario::parse(&src, "case.toml").expect_err(spring);
        let line = src.lines().position(|l| l.starts_with("[[spring]]")).expect("spring") + 1;
        assert_eq!(e.key, key, "{spring}: {e}");
        assert!(e.message.contains(message), "{spring}: {e}");
        let at = e.line.expect("a line");
        assert!(at >= line && at <= line + 6, "{spring}: line {at}, the table starts at {line}: {e}");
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

[analysis]
kind = "dynamic"
integrator = "{integrator}"
t_end = 1.0
dt = 1.0e-3

[output]
dir = "OUT"
every = 0.01
"#,
                table = if ramp { format!("table = {:?}", table.display().to_string()) } else { String::new() }
            );
            let dir = out_dir(&format!("body-force-{integrator}-{ramp}"));
            let summary = run_file(&src, &dir);
            let rows = common::csv_rows(
                &dir.join("bodies.csv"),
                "t,block.x,block.y,block.z,block.qw,block.qx,block.qy,block.qz,block.wx,block.wy,block.wz",
            );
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
fn bad_body_loads_are_named_with_their_line() {
    let cases = [
        ("[[load]]\nkind = \"body-force\"\nforce = [1.0, 0.0, 0.0]", "load[1].body", "is required"),
        (
            "[[load]]\nkind = \"body-force\"\nbody = \"rob\"\nforce = [1.0, 0.0, 0.0]",
            "load[1].body",
            "unknown body 'rob'",
        ),
        ("[[load]]\nkind = \"body-force\"\nbody = \"bob\"", "load[1]", "needs force"),
        (
            "[[load]]\nkind = \"body-force\"\nbody = \"bob\"\nforce = [1.0, 0.0, 0.0]\ntable = \"nowhere.csv\"",
            "load[1].table",
            "cannot read",
        ),
        (
            "[[load]]\nkind = \"body-force\"\nbody = \"bob\"\nforce = [1.0, 0.0, 0.0]\nedge = \"x0\"",
            "load[1].edge",
            "body-force",
        ),
        ("[[load]]\nkind = \"point\"\nbody = \"bob\"\nforce = [1.0, 0.0, 0.0]", "load[1].body", "point"),
    ];
    for (load, key, message) in cases {
        let plate = "[plate]\nsize = [0.3, 0.3]\nthickness = 0.01\nelements = [2, 2]\n\n\
                     [material]\nyoungs_modulus = 1.0e5\npoisson_ratio = 0.3\ndensity = 7810.0\n\n";
        let src = pendulum_with(load);
        let src = if load.contains("\"point\"") { format!("{plate}{src}") } else { src };
        let e = Scenario::parse(&src, "case.toml").expect_err(load);
        assert_eq!(e.key, key, "{load}: {e}");
        assert!(e.message.contains(message), "{load}: {e}");
        let line = src.lines().collect::<Vec<_>>().iter().rposition(|l| l.starts_with("[[load]]")).expect("load") + 1;
        let at = e.line.expect("a line");
        assert!(at >= line && at <= line + 5, "{load}: line {at}, the table starts at {line}: {e}");
    }
}

#[test]
fn a_sensor_on_a_body_follows_its_point() {
    // MB1's pendulum with a sensor at the body point (0.05, 0, 0), body axes:
    // it reads the centre plus 0.05 times the first body axis, the axis
    // taken from the quaternion of bodies.csv.
    let src = pendulum_with(
        "[[joint]]\nname = \"pivot\"\nkind = \"spherical\"\na = { body = \"bob\" }\nat = [0.0, 0.0, 0.0]\n\n\
         [[sensor]]\nname = \"rim\"\nbody = \"bob\"\npoint = [0.05, 0.0, 0.0]\n\n[output]\ndir = \"OUT\"\nevery = 1.0e-3",
    )
    .replace("t_end = 0.01", "t_end = 0.3");
    let dir = out_dir("body-sensor");
    run_file(&src, &dir);
    let sensors = common::csv_rows(&dir.join("sensors.csv"), "t,rim.x,rim.y,rim.z");
    let bodies = common::csv_rows(
        &dir.join("bodies.csv"),
        "t,bob.x,bob.y,bob.z,bob.qw,bob.qx,bob.qy,bob.qz,bob.wx,bob.wy,bob.wz",
    );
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

/// MB6 (`examples/mb6.toml`): a steel plate 0.5 x 0.2 m (h = 0.01 m) in
/// the XY plane, clamped at x0 to a body held by a fixed joint to the
/// ground, static, gravity -Z.
fn mb6_file(dir: &Path) -> String {
    lamina::scenario::builtin("mb6")
        .expect("built in")
        .replace("dir = \"out/mb6\"", &format!("dir = {:?}", dir.display().to_string()))
}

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
    let src = r#"[[load]]
kind = "gravity"
acceleration = [0.0, 0.0, -9.81]

[[body]]
name = "bob"
mass = 0.5
inertia = [0.001, 0.001, 0.001]
position = [0.5, 0.0, 0.0]

[[joint]]
name = "arm"
kind = "revolute"
a = { body = "bob" }
at = [0.0, 0.0, 0.0]
axis = [0.0, 1.0, 0.0]

[[spring]]
name = "cord"
a = { body = "bob" }
at = [0.5, 0.0, 0.3]
stiffness = 200.0

[[body]]
name = "wheel"
mass = 1.0
inertia = [0.011, 0.012, 0.02]
position = [1.0, 0.0, 0.0]

[[joint]]
name = "axle"
kind = "revolute"
a = { body = "wheel" }
at = [1.0, 0.0, 0.0]
axis = [0.0, 0.0, 1.0]
stiffness = 2.0

[[load]]
kind = "body-force"
body = "wheel"
torque = [0.0, 0.0, 0.5]

[analysis]
kind = "static"
load_steps = 4

[output]
dir = "OUT"
"#;
    let dir = out_dir("static-springs");
    let summary = run_file(src, &dir);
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

/// B1's plate on `n x n` elements held by `how` (TOML), six modes about the
/// reference.
fn b1_modal(n: usize, how: &str) -> String {
    format!(
        r#"[plate]
size = [0.3, 0.3]
thickness = 0.01
elements = [{n}, {n}]

[material]
youngs_modulus = 1.0e5
poisson_ratio = 0.3
density = 7810.0

{how}

[analysis]
kind = "modal"
modes = 6

[output]
dir = "OUT"
"#
    )
}

#[test]
fn modal_analyses_with_joints_give_the_pendulum_and_the_supported_plate() {
    // A bob hanging 0.5 m under a spherical joint, linearized about its
    // static equilibrium: the joint's prestress (mu . g'') gives the two
    // pendulum modes, omega^2 = m g d / I_o, and the spin about the arm is
    // free (0 Hz).
    let (m, d, i, g): (f64, f64, f64, f64) = (2.0, 0.5, 0.01, 9.81);
    let src = format!(
        r#"{HELD_PLATE}
[[body]]
name = "bob"
mass = {m}
inertia = [{i}, {i}, {i}]
position = [0.0, 0.0, -{d}]

[[joint]]
name = "pivot"
kind = "spherical"
a = {{ body = "bob" }}
at = [0.0, 0.0, 0.0]

[analysis]
kind = "modal"
about = "static"
modes = 3

[output]
dir = "OUT"
"#
    );
    let exact = (m * g * d / (i + m * d * d)).sqrt() / std::f64::consts::TAU;
    for method in ["dense", "shift-invert"] {
        let src = src.replace("modes = 3", &format!("modes = 3\nmethod = \"{method}\""));
        let summary = run_file(&src, &out_dir(&format!("modal-pendulum-{method}")));
        assert_eq!(summary["modal"]["method"], method);
        let f: Vec<f64> =
            summary["frequencies_hz"].as_array().expect("f").iter().map(|v| v.as_f64().expect("f")).collect();
        println!("modal pendulum ({method}): {f:?} Hz, the pendulum's {exact:.10} Hz");
        assert!(f[0].abs() < 1e-6 * exact, "the spin about the arm is free: {}", f[0]);
        for fi in &f[1..] {
            assert!((fi / exact - 1.0).abs() < 1e-9, "{fi} against {exact}");
        }
    }
    // B1's plate hinged at x0 by the support and by a hinge joint to the
    // ground: the same lowest frequencies.
    let freqs = |how: &str, name: &str| -> Vec<f64> {
        let s = run_file(&b1_modal(4, how), &out_dir(name));
        s["frequencies_hz"].as_array().expect("f").iter().map(|v| v.as_f64().expect("f")).collect()
    };
    let support = freqs("[[support]]\nkind = \"hinged\"\nedge = \"x0\"", "modal-support");
    let joint =
        freqs("[[joint]]\nname = \"edge\"\nkind = \"hinge\"\na = { plate = \"plate\", edge = \"x0\" }", "modal-joint");
    println!("hinged support: {support:?} Hz\nhinge joint:    {joint:?} Hz");
    // The first is the plate's rigid turn about the hinge (0 Hz up to
    // round-off either way).
    assert!(support[0].abs() < 1e-5 && joint[0].abs() < 1e-5);
    for (a, b) in support.iter().zip(&joint).skip(1) {
        assert!((a / b - 1.0).abs() < 1e-10, "{a} against {b}");
    }
    // A wheel on a revolute with a torsion spring: sqrt(k / I) / 2 pi about
    // the reference.
    let src = r#"[[body]]
name = "wheel"
mass = 1.0
inertia = [0.011, 0.012, 0.02]
position = [0.0, 0.0, 0.0]

[[joint]]
name = "axle"
kind = "revolute"
a = { body = "wheel" }
at = [0.0, 0.0, 0.0]
axis = [0.0, 0.0, 1.0]
stiffness = 2.0

[analysis]
kind = "modal"
modes = 1

[output]
dir = "OUT"
"#;
    let s = run_file(src, &out_dir("modal-wheel"));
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
    let freqs = |s: &serde_json::Value| -> Vec<f64> {
        s["frequencies_hz"].as_array().expect("f").iter().map(|v| v.as_f64().expect("f")).collect()
    };
    let held = freqs(&run_file(&b1_modal(4, supports), &out_dir("redundant-supports")));
    // Statics refuses them, as dynamics does, naming the later joint.
    let statics = b1_modal(4, joints).replace("kind = \"modal\"\nmodes = 6", "kind = \"static\"")
        + "\n[[load]]\nkind = \"pressure\"\nvalue = 1.0\n";
    let s = Scenario::parse(&statics, "case.toml").expect("each joint is fine on its own");
    let err = lamina::run::run(&s, &RunOptions { in_memory: true, ..Default::default() }, &mut Silent)
        .expect_err("redundant");
    assert!(err.to_string().contains("singular: y adds"), "{err}");
    for method in ["dense", "shift-invert"] {
        let src = b1_modal(4, joints).replace("modes = 6", &format!("modes = 6\nmethod = \"{method}\""));
        let f = freqs(&run_file(&src, &out_dir(&format!("redundant-{method}"))));
        println!("hinged on two edges by joints ({method}): {f:?} Hz\n                by supports: {held:?} Hz");
        for (a, b) in f.iter().zip(&held) {
            assert!((a / b - 1.0).abs() < 1e-10, "{method}: {a} against {b}");
        }
        let wheel = format!(
            "[[body]]\nname = \"wheel\"\nmass = 1.0\ninertia = [0.011, 0.012, 0.02]\nposition = [0.0, 0.0, 0.0]\n\n\
             [[joint]]\nname = \"axle\"\nkind = \"revolute\"\na = {{ body = \"wheel\" }}\nat = [0.0, 0.0, 0.0]\n\
             axis = [0.0, 0.0, 1.0]\nstiffness = 2.0\n\n\
             [[joint]]\nname = \"axle2\"\nkind = \"revolute\"\na = {{ body = \"wheel\" }}\nat = [0.0, 0.0, 0.1]\n\
             axis = [0.0, 0.0, 1.0]\n\n[analysis]\nkind = \"modal\"\nmodes = 1\nmethod = \"{method}\"\n\n[output]\ndir = \"OUT\"\n"
        );
        let s = run_file(&wheel, &out_dir(&format!("two-axles-{method}")));
        let (f, exact) = (s["frequencies_hz"][0].as_f64().expect("f"), 10.0 / std::f64::consts::TAU);
        assert!((f / exact - 1.0).abs() < 1e-12, "{method}: {f} against {exact}");
        // The one motion left is all there is.
        let e = Scenario::parse(&wheel.replace("modes = 1", "modes = 2"), "case.toml").expect("parses");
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
    let support = run("[[support]]\nkind = \"hinged\"\nedge = \"x0\"", "modal-large-support");
    let joint = run(
        "[[joint]]\nname = \"edge\"\nkind = \"hinge\"\na = { plate = \"plate\", edge = \"x0\" }",
        "modal-large-joint",
    );
    let freqs = |s: &serde_json::Value| -> Vec<f64> {
        s["frequencies_hz"].as_array().expect("f").iter().map(|v| v.as_f64().expect("f")).collect()
    };
    let (a, b) = (freqs(&support), freqs(&joint));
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
    let mb3 = lamina::scenario::builtin("mb3").expect("built in");
    let start = mb3.find("[[body]]").expect("body");
    let end = mb3.find("[analysis]").expect("analysis");
    let src = format!(
        "{}[[joint]]\nname = \"axle\"\nkind = \"revolute\"\na = {{ plate = \"plate\", point = [0.0, 0.15] }}\nat = [0.0, 0.15, 0.0]\naxis = [0.0, 1.0, 0.0]\n\n{}",
        &mb3[..start],
        &mb3[end..]
    )
    .replace("dir = \"out/mb3\"", "dir = \"OUT\"")
    .replace("vtk = true", "vtk = false")
    .replace("plots = true", "plots = false")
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

#[test]
fn dt_auto_takes_joints_with_either_integrator() {
    // The resume case with the automatic step: bit-exact after a resume.
    let case = resume_case();
    let auto = case.replace(
        "integrator = \"verlet\"\nt_end = 0.2\ndt = 5.0e-5",
        "integrator = \"generalized-alpha\"\nt_end = 0.2\ndt = \"auto\"",
    );
    assert_ne!(auto, case);
    let (summary, _) = resumed_equals_whole(&auto, "resume-auto");
    assert!(summary["constraints"]["max_position_violation"].as_f64().expect("violation") < 1e-9);
    // MB3 with the automatic step: the compound pendulum's period.
    let mb3 = lamina::scenario::builtin("mb3")
        .expect("built in")
        .replace("dt = 2.0e-3", "dt = \"auto\"")
        .replace("dir = \"out/mb3\"", "dir = \"OUT\"")
        .replace("vtk = true", "vtk = false")
        .replace("plots = true", "plots = false")
        .replace("every = 0.01", "every = 0.002");
    let dir = out_dir("mb3-auto");
    let summary = run_file(&mb3, &dir);
    let header = format!("{},{}", joint_header(&["root"], &[]), joint_header(&[], &["axle"]).replacen("t,", "", 1));
    let rows = common::csv_rows(&dir.join("joints.csv"), &header);
    let series: Vec<(f64, f64)> = rows.iter().map(|r| (r[0], r[13])).collect();
    let period = mean_period(&series).expect("two periods");
    let exact = lamina_study::benchmarks::mb3_period();
    let steps = summary["steps"].as_u64().expect("steps");
    println!("MB3, dt = auto: period {period:.6} s against {exact:.6} s, {steps} steps");
    assert!((period / exact - 1.0).abs() < 5e-3, "{period} against {exact}");
    // Verlet's automatic step (its controller takes the kinetic energy whole
    // after the velocity projection): bit-exact after a resume, and MB2's
    // hinge joint against the hinged support.
    let verlet = case.replace("dt = 5.0e-5", "dt = \"auto\"");
    assert_ne!(verlet, case);
    let (summary, _) = resumed_equals_whole(&verlet, "resume-verlet-auto");
    let held = summary["constraints"]["max_position_violation"].as_f64().expect("violation");
    let drift = summary["energy"]["max_abs_drift"].as_f64().expect("drift");
    println!(
        "Verlet, dt = auto, with joints: {} steps, {} rejected, violation {held:.1e} m, drift {drift:.1e} J",
        summary["steps"], summary["rejected_steps"]
    );
    assert!(held < 1e-9, "{held}");
    let b1_auto = |how: &str, name: &str| {
        let dir = out_dir(name);
        let src = lamina::scenario::builtin("b1")
            .expect("built in")
            .replace("t_end = 1.0", "t_end = 0.3")
            .replace("elements = [25, 25]", "elements = [8, 8]")
            .replace("[[support]]\nkind = \"hinged\"\nedge = \"x0\"\n", how);
        let s = Scenario::parse_with(
            &src,
            "b1.toml",
            &lamina::scenario::Overrides { out: Some(dir.clone()), ..Default::default() },
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let summary = run(&s, &RunOptions::default(), &mut Silent).unwrap_or_else(|e| panic!("{e}"));
        (
            common::csv_rows(&dir.join("sensors.csv"), "t,corner.x,corner.y,corner.z,edge_mid.x,edge_mid.y,edge_mid.z"),
            summary.steps,
        )
    };
    let (support, n_support) = b1_auto("[[support]]\nkind = \"hinged\"\nedge = \"x0\"\n", "b1-auto-support");
    let (joint, n_joint) = b1_auto(
        "[[joint]]\nname = \"hinge\"\nkind = \"hinge\"\na = { plate = \"plate\", edge = \"x0\" }\n",
        "b1-auto-joint",
    );
    let last = |rows: &[Vec<f64>]| rows.last().expect("rows")[3];
    let gap = (last(&support) - last(&joint)).abs();
    println!("B1 8 x 8, 0.3 s, Verlet, dt = auto: corner z {:.6} m (support, {n_support:?} steps) and {:.6} m (joint, {n_joint:?} steps), gap {gap:.1e} m", last(&support), last(&joint));
    assert!(gap < 1e-9, "{gap}");
    let bodies = pendulum_with("")
        .replace("integrator = \"verlet\"", "integrator = \"generalized-alpha\"")
        .replace("dt = 1.0e-3", "dt = \"auto\"");
    let e = Scenario::parse(&bodies, "case.toml").expect_err("no plate");
    assert!(e.key == "analysis.dt" && e.message.contains("no plate"), "{e}");
}

#[test]
fn a_flat_body_swings_and_spins_as_its_inertia_says() {
    // A flat square (m = 2 kg, side 0.2 m: I = m a^2/12 (1, 1, 2)) on a
    // spherical joint 0.5 m from its centre, released at 90 deg, swinging
    // about its in-plane axis y: MB1's period with I = m a^2 / 12.
    let (m, a, d, g): (f64, f64, f64, f64) = (2.0, 0.2, 0.5, 9.81);
    let i = m * a * a / 12.0;
    let src = pendulum_with("[[joint]]\nname = \"pivot\"\nkind = \"spherical\"\na = { body = \"bob\" }\nat = [0.0, 0.0, 0.0]\n\n[output]\ndir = \"OUT\"\nevery = 1.0e-3")
        .replace("mass = 2.0\ninertia = [0.01, 0.01, 0.01]", &format!("mass = {m}\ninertia = [{i}, {i}, {}]", 2.0 * i))
        .replace("t_end = 0.01", "t_end = 3.5");
    let dir = out_dir("flat-pendulum");
    let summary = run_file(&src, &dir);
    let rows = common::csv_rows(
        &dir.join("bodies.csv"),
        "t,bob.x,bob.y,bob.z,bob.qw,bob.qx,bob.qy,bob.qz,bob.wx,bob.wy,bob.wz",
    );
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
    let src = r#"[[body]]
name = "disk"
mass = 2.0
inertia = [0.005, 0.005, 0.01]
position = [0.0, 0.0, 0.0]
velocity = [0.1, 0.0, 0.0]
angular_velocity = [0.2, 0.0, 10.0]

[analysis]
kind = "dynamic"
integrator = "verlet"
t_end = 2.0
dt = 1.0e-4

[output]
dir = "OUT"
every = 0.01
"#;
    let dir = out_dir("flat-spin");
    let summary = run_file(src, &dir);
    let (lin, ang) = momentum_drifts(&summary);
    let drift = summary["energy"]["max_abs_drift"].as_f64().expect("drift");
    let kinetic = summary["energy"]["initial"].as_f64().expect("e");
    println!(
        "flat disk spinning: momentum drifts {lin:.1e} / {ang:.1e}, energy {:.1e} of {kinetic:.3} J",
        drift / kinetic
    );
    assert!(lin < 1e-9 && ang < 1e-9, "{lin} {ang}");
    assert!(drift < 1e-6 * kinetic, "{drift}");
    let rows = common::csv_rows(
        &dir.join("bodies.csv"),
        "t,disk.x,disk.y,disk.z,disk.qw,disk.qx,disk.qy,disk.qz,disk.wx,disk.wy,disk.wz",
    );
    for r in &rows {
        // The angular velocity's component along the momentum stays near
        // 10 rad/s (|w| barely changes for a symmetric top).
        let w = (r[8] * r[8] + r[9] * r[9] + r[10] * r[10]).sqrt();
        assert!((w - (10.0f64 * 10.0 + 0.04).sqrt()).abs() < 1e-3, "|w| = {w} at t = {}", r[0]);
    }
}
