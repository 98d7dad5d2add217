//! Bodies and joints on a plate: a joint in place of a support, momentum
//! of free systems, the rigid limit, the spin-up of a strip.

use crate::common::{self, run_file};
use crate::fixtures::*;
use lamina_study::benchmarks::{mean_period, pendulum_period};
use std::path::Path;

/// B1's plate on 8 x 8, the edge x0 hinged `how`, with `integrator`.
fn b1_hinged(how: &str, integrator: &str, dir: &Path) -> Vec<Vec<f64>> {
    let dt = if integrator == "verlet" { "2.0e-4" } else { "1.0e-3" };
    let src = format!(
        r#"{plate}
[model]
formulation = "local-cauchy"

{how}
{GRAVITY}
[[sensor]]
name = "corner"
point = [0.3, 0.3]

{analysis}"#,
        plate = b1_plate(8),
        analysis = dynamic(integrator, "0.3", dt, "0.01")
    );
    run_file(&src, dir);
    common::csv_rows(&dir.join("sensors.csv"), "t,corner.x,corner.y,corner.z")
}

#[test]
fn mb2_same_support_two_ways() {
    for integrator in ["verlet", "generalized-alpha"] {
        let (d1, d2) = (out_dir(&format!("mb2-support-{integrator}")), out_dir(&format!("mb2-joint-{integrator}")));
        let support = b1_hinged(HINGED_X0, integrator, &d1);
        let joint = b1_hinged(HINGE_JOINT_X0, integrator, &d2);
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

/// MB5, the spin-up of Simo & Vu-Quoc (1986): a strip (L = 10 m, EA = 2.8e7 N,
/// EI = 1.4e4 N m^2, rho A = 1.2 kg/m) clamped to a hub on a revolute about
/// Z driven by the spin-up law (6 rad/s after a 15 s ramp). After the ramp
/// the tip's mean radial stretch is rho A w^2 L^3 / (3 EA) = 5.14e-4 m
/// (within 5 %), and the energy balance with the drive's work closes within
/// 1e-3 of the final kinetic energy (about 7200 J). (MB5's comparison of the
/// tip lag with an independent beam solution is not made here.)
#[test]
fn mb5_spin_up_stretch_and_energy_with_the_drive() {
    let src = quiet_builtin("mb5");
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
    let src = format!(
        r#"{SOFT_STRIP}
[[support]]
kind = "clamped"
edge = "x0"

{GRAVITY}
[[joint]]
name = "again"
kind = "clamp"
a = {{ plate = "plate", edge = "x0" }}

{}"#,
        dynamic("verlet", "0.01", "1.0e-4", "0.005")
    );
    let dir = out_dir("repeat");
    let summary = run_file(&src, &dir);
    assert_eq!(summary["status"], "ok");
    let j = &summary["joints"]["again"]["force"];
    assert_eq!(j[0].as_f64(), Some(0.0), "{j}");
}

#[test]
fn a_spring_between_a_body_and_the_plate_keeps_the_momentum_of_the_free_pair() {
    // A free plate and a body tied by a stretched spring, spinning and
    // drifting with no gravity: an internal central force keeps both
    // momenta (constrained Verlet conserves them to round-off).
    let src = format!(
        r#"[plate]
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
a = {{ body = "tip", point = [-0.02, 0.0, 0.0] }}
b = {{ plate = "plate", point = [0.4, 0.1] }}
stiffness = 500.0
damping = 0.5
length = 0.2

[initial]
velocity = [0.1, 0.0, 0.0]
angular_velocity = [0.0, 0.0, 1.0]

{}"#,
        dynamic("verlet", "0.2", "2.0e-5", "0.01")
    );
    let dir = out_dir("spring-momentum");
    let summary = run_file(&src, &dir);
    let (lin, ang) = momentum_drifts(&summary);
    println!("spring between body and plate: momentum drifts {lin:.2e} (linear), {ang:.2e} (angular)");
    assert!(lin < 1e-9 && ang < 1e-9, "{lin} {ang}");
    let springs = common::csv_rows(&dir.join("joints.csv"), "t,tether.length,tether.force");
    assert!(springs.iter().any(|r| (r[1] - springs[0][1]).abs() > 1e-3), "the spring pulls the pair together");
    let dissipated = summary["energy"]["dissipated"].as_f64().expect("dissipated");
    assert!(dissipated > 0.0);
}
