//! Resumed multibody runs equal uninterrupted ones, and the automatic step
//! with joints.

use crate::common::{self, run_file, StopAt};
use crate::fixtures::*;
use lamina::run::{run, RunOptions, Silent};
use lamina::scenario::Scenario;
use lamina_study::benchmarks::mean_period;

/// A plate clamped to a body on a revolute joint to ground (bilinear
/// constraints: no cached projection), a body on a driven revolute
/// (time-dependent equations) tied to the plate by a spring, and a torque
/// on the hub ramped by a table (written here: a ramp over 0.1 s), with
/// checkpoints.
fn resume_case() -> String {
    let dir = std::env::temp_dir().join(format!("lamina-mb-tables-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let table = dir.join("torque.csv");
    std::fs::write(&table, "t,fx,fy,fz,mx,my,mz\n0,1,1,1,0,0,0\n0.1,1,1,1,1,1,1\n").expect("table");
    format!(
        r#"{SOFT_STRIP}
{GRAVITY}
[[body]]
name = "hub"
mass = 0.2
inertia = [1.0e-4, 1.0e-4, 1.5e-4]
position = [0.0, 0.05, 0.0]

[[joint]]
name = "root"
kind = "clamp"
a = {{ plate = "plate", edge = "x0" }}
b = {{ body = "hub" }}

[[joint]]
name = "axle"
kind = "revolute"
a = {{ body = "hub" }}
at = [0.0, 0.05, 0.0]
axis = [0.0, 1.0, 0.0]

[[joint]]
name = "motor"
kind = "revolute"
a = {{ body = "shaker" }}
at = [0.5, 0.0, 0.0]
axis = [0.0, 0.0, 1.0]
drive = {{ law = "harmonic", amplitude = 0.3, frequency = 4.0 }}

[[body]]
name = "shaker"
mass = 0.3
inertia = [1.0e-3, 1.2e-3, 2.0e-3]
position = [0.5, 0.0, 0.0]

[[spring]]
name = "tether"
a = {{ body = "shaker", point = [0.05, 0.0, 0.0] }}
b = {{ plate = "plate", point = [0.2, 0.1] }}
stiffness = 20.0
damping = 0.05

[[load]]
kind = "body-force"
body = "hub"
torque = [0.0, 0.002, 0.0]
table = "{table}"

{analysis}checkpoint_every = 0.05
"#,
        analysis = dynamic("verlet", "0.2", "5.0e-5", "0.01"),
        table = table.display()
    )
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
    let mb3 = quiet_builtin("mb3").replace("dt = 2.0e-3", "dt = \"auto\"").replace("every = 0.01", "every = 0.002");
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
            .replace(HINGED_X0, how);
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
    let (support, n_support) = b1_auto(HINGED_X0, "b1-auto-support");
    let (joint, n_joint) = b1_auto(HINGE_JOINT_X0, "b1-auto-joint");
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
