//! Several plates in one scenario (MULTIBODY.md `[[plate]]`): plates that
//! do not touch move as each would alone, an edge-to-edge hinge to a held
//! plate is the hinged support, an edge-to-edge clamp splices a cantilever
//! as one plate and keeps a fold in free flight, MB4's free flight of two
//! hinged plates and a body, MB7's deployment, and the bad input several
//! plates bring.

mod common;

use lamina::run::Silent;
use lamina::scenario::Scenario;

fn out_dir(name: &str) -> std::path::PathBuf {
    common::out_dir("plates", name)
}

use common::run_file;

/// B1's plate (hinged at x0, gravity) and a smaller continuum plate of
/// another material, clamped at y0 and placed elsewhere: `[plate]` tables
/// for each, then the loads, sensors and analysis.
const PAIR_PLATES: [&str; 2] = [
    r#"size = [0.3, 0.3]
thickness = 0.01
elements = [6, 6]
formulation = "local-cauchy"
"#,
    r#"size = [0.2, 0.1]
thickness = 0.004
elements = [4, 2]
origin = [1.0, 0.5, 0.2]
x_axis = [0.0, 1.0, 0.0]
y_axis = [-1.0, 0.0, 1.0]
material = { youngs_modulus = 3.0e5, poisson_ratio = 0.25, density = 1200.0 }
formulation = "continuum"
"#,
];
const PAIR_SUPPORTS: [&str; 2] = ["kind = \"hinged\"\nedge = \"x0\"\n", "kind = \"clamped\"\nedge = \"y0\"\n"];
const PAIR_REST: &str = r#"
[material]
youngs_modulus = 1.0e5
poisson_ratio = 0.3
density = 7810.0

[[load]]
kind = "gravity"
acceleration = [0.0, 0.0, -9.81]

[analysis]
kind = "dynamic"
integrator = "INTEGRATOR"
t_end = 0.2
dt = 2.0e-4

[output]
dir = "OUT"
every = 0.01
vtk = true
"#;

/// Plate `k` of the pair alone, as a single `[plate]`, with its sensor.
fn alone(k: usize, integrator: &str) -> String {
    let corner = ["[0.3, 0.3]", "[0.2, 0.1]"][k];
    format!(
        "[plate]\n{}\n[[support]]\n{}\n[[sensor]]\nname = \"corner\"\npoint = {corner}\n{}",
        PAIR_PLATES[k],
        PAIR_SUPPORTS[k],
        PAIR_REST.replace("INTEGRATOR", integrator)
    )
}

#[test]
fn plates_that_do_not_touch_move_as_each_alone() {
    for integrator in ["verlet", "generalized-alpha"] {
        let both = format!(
            "[[plate]]\nname = \"big\"\n{}\n[[plate]]\nname = \"small\"\n{}\n\
             [[support]]\nplate = \"big\"\n{}\n[[support]]\nplate = \"small\"\n{}\n\
             [[sensor]]\nname = \"a\"\nplate = \"big\"\npoint = [0.3, 0.3]\n\n\
             [[sensor]]\nname = \"b\"\nplate = \"small\"\npoint = [0.2, 0.1]\n{}",
            PAIR_PLATES[0],
            PAIR_PLATES[1],
            PAIR_SUPPORTS[0],
            PAIR_SUPPORTS[1],
            PAIR_REST.replace("INTEGRATOR", integrator)
        );
        let dir = out_dir(&format!("pair-{integrator}"));
        let summary = run_file(&both, &dir);
        let rows = common::csv_rows(&dir.join("sensors.csv"), "t,a.x,a.y,a.z,b.x,b.y,b.z");
        let mut worst = 0.0f64;
        for k in 0..2 {
            let d = out_dir(&format!("alone-{k}-{integrator}"));
            run_file(&alone(k, integrator), &d);
            let single = common::csv_rows(&d.join("sensors.csv"), "t,corner.x,corner.y,corner.z");
            assert_eq!(single.len(), rows.len());
            for (r, s) in rows.iter().zip(&single) {
                for c in 0..3 {
                    worst = worst.max((r[1 + 3 * k + c] - s[1 + c]).abs());
                }
            }
            let fall = (single.last().expect("rows")[3] - single[0][3]).abs();
            assert!(fall > 1e-3, "plate {k} moves: {fall}");
        }
        println!("two plates ({integrator}): each corner within {worst:.2e} m of its plate alone");
        // Verlet's step is the same arithmetic plate by plate; an implicit
        // step's Newton stops at its tolerance relative to the force scale
        // of what it solves (both plates, or one).
        let tolerance = if integrator == "verlet" { 1e-12 } else { 1e-7 };
        assert!(worst < tolerance, "{integrator}: {worst}");
        // One VTK series per plate, named after it; the summary lists both.
        for name in ["big", "small"] {
            let pvd = std::fs::read_to_string(dir.join(format!("{name}.pvd"))).expect("pvd");
            assert!(pvd.contains(&format!("{name}_000000.vtu")), "{pvd}");
        }
        assert!(!dir.join("plate.pvd").exists());
        let plates = &summary["plates"];
        assert_eq!(plates["big"]["formulation"], "local-cauchy");
        assert_eq!(plates["small"]["elements"], serde_json::json!([4, 2]));
        let free =
            plates["big"]["coordinates"].as_u64().expect("n") + plates["small"]["coordinates"].as_u64().expect("n");
        assert_eq!(summary["coordinates"].as_u64(), Some(free));
    }
}

/// A plate hinged edge to edge to a plate that its supports hold still
/// moves as on the hinged support (MB2 with a plate for the ground).
#[test]
fn an_edge_hinge_to_a_held_plate_is_the_hinged_support() {
    let body = |how: &str| {
        format!(
            r#"{how}
[[plate]]
name = "panel"
size = [0.3, 0.3]
thickness = 0.01
elements = [6, 6]
origin = [0.0, 0.0, 0.0]

[material]
youngs_modulus = 1.0e5
poisson_ratio = 0.3
density = 7810.0

[model]
formulation = "local-cauchy"

[[load]]
kind = "gravity"
acceleration = [0.0, 0.0, -9.81]

[[sensor]]
name = "corner"
plate = "panel"
point = [0.3, 0.3]

[analysis]
kind = "dynamic"
integrator = "INTEGRATOR"
t_end = 0.2
dt = DT

[output]
dir = "OUT"
every = 0.01
"#
        )
    };
    // The held plate: one element across, clamped on both edges (every
    // coordinate held), its edge x1 on the panel's edge x0 (its Y axis
    // along -Y: the edges run opposite ways).
    let held = r#"[[plate]]
name = "frame"
size = [0.05, 0.3]
thickness = 0.01
elements = [1, 6]
origin = [-0.05, 0.3, 0.0]
x_axis = [1.0, 0.0, 0.0]
y_axis = [0.0, -1.0, 0.0]

[[support]]
plate = "frame"
kind = "clamped"
edge = "x0"

[[support]]
plate = "frame"
kind = "clamped"
edge = "x1"

[[joint]]
name = "hinge"
kind = "hinge"
a = { plate = "panel", edge = "x0" }
b = { plate = "frame", edge = "x1" }
"#;
    let supported = "[[support]]\nplate = \"panel\"\nkind = \"hinged\"\nedge = \"x0\"\n";
    for (integrator, dt) in [("verlet", "2.0e-4"), ("generalized-alpha", "1.0e-3")] {
        let set = |s: String| s.replace("INTEGRATOR", integrator).replace("DT", dt);
        let (d1, d2) = (out_dir(&format!("held-{integrator}")), out_dir(&format!("support-{integrator}")));
        let summary = run_file(&set(body(held)), &d1);
        run_file(&set(body(supported)), &d2);
        let header = "t,corner.x,corner.y,corner.z";
        let (a, b) =
            (common::csv_rows(&d1.join("sensors.csv"), header), common::csv_rows(&d2.join("sensors.csv"), header));
        assert_eq!(a.len(), b.len());
        let worst = a.iter().zip(&b).flat_map(|(x, y)| (1..4).map(move |c| (x[c] - y[c]).abs())).fold(0.0, f64::max);
        let fall = (b.last().expect("rows")[3] - b[0][3]).abs();
        println!("edge hinge to a held plate ({integrator}): corners within {worst:.2e} m of the hinged support (fall {fall:.3} m)");
        assert!(fall > 0.05, "the panel falls: {fall}");
        assert!(worst < 1e-6, "{integrator}: {worst}");
        // The hinge angle: 0 at the start (the plates continue each other)
        // and the panel's turn after.
        let joints = common::csv_rows(
            &d1.join("joints.csv"),
            "t,hinge.fx,hinge.fy,hinge.fz,hinge.mx,hinge.my,hinge.mz,hinge.angle,hinge.rate,hinge.spring",
        );
        assert!(joints[0][7].abs() < 1e-12, "{:?}", joints[0]);
        assert!(joints.last().expect("rows")[7].abs() > 0.1, "the panel turns about the hinge");
        assert!(summary["constraints"]["max_position_violation"].as_f64().expect("v") < 1e-9);
    }
}

/// A cantilever 0.6 m x 0.1 m (h = 5 mm, continuum), clamped at x0: whole
/// (12 x 2 elements), or as two plates 0.3 m long (6 x 2 each) joined by an
/// edge-to-edge clamp at mid-length (the tip plate's x0 to the root plate's
/// x1), with the `load` and the `analysis` and `[output]` tables.
fn cantilever(spliced: bool, load: &str, analysis: &str) -> String {
    let plates = if spliced {
        r#"[[plate]]
name = "root"
size = [0.3, 0.1]
thickness = 0.005
elements = [6, 2]

[[plate]]
name = "tip"
size = [0.3, 0.1]
thickness = 0.005
elements = [6, 2]
origin = [0.3, 0.0, 0.0]

[[support]]
plate = "root"
kind = "clamped"
edge = "x0"

[[joint]]
name = "splice"
kind = "clamp"
a = { plate = "tip", edge = "x0" }
b = { plate = "root", edge = "x1" }

[[sensor]]
name = "end"
plate = "tip"
point = [0.3, 0.05]
"#
    } else {
        r#"[[plate]]
name = "tip"
size = [0.6, 0.1]
thickness = 0.005
elements = [12, 2]

[[support]]
kind = "clamped"
edge = "x0"

[[sensor]]
name = "end"
point = [0.6, 0.05]
"#
    };
    format!(
        r#"{plates}
[material]
youngs_modulus = 2.0e9
poisson_ratio = 0.3
density = 1000.0

[model]
formulation = "continuum"

{load}

{analysis}
"#
    )
}

#[test]
fn an_edge_clamp_between_plates_carries_the_cantilever_as_one_plate() {
    // The spliced cantilever against the whole one: statics under a tip line
    // load (small, and large: the tip drops 0.38 m of 0.6), and dynamics
    // under gravity with both integrators. The splice is not the same
    // discretization (the stretch across the edge is free at the splice, and
    // the clamp's second equation leaves out b's curvature along the edge),
    // hence not equal to round-off.
    let tip = |force: f64| {
        format!(
            "[[load]]\nplate = \"tip\"\nkind = \"edge-force\"\nedge = \"x1\"\nforce_per_length = [0.0, 0.0, {force}]"
        )
    };
    let header = "t,end.x,end.y,end.z";
    let statics =
        |steps: usize| format!("[analysis]\nkind = \"static\"\nload_steps = {steps}\n\n[output]\ndir = \"OUT\"");
    let dynamics = |integrator: &str, dt: &str| {
        format!(
            "[analysis]\nkind = \"dynamic\"\nintegrator = \"{integrator}\"\nt_end = 0.05\ndt = {dt}\n\n\
             [output]\ndir = \"OUT\"\nevery = 0.005"
        )
    };
    let gravity = "[[load]]\nkind = \"gravity\"\nacceleration = [0.0, 0.0, -9.81]".to_string();
    for (name, load, analysis, tol) in [
        ("small", tip(-10.0), statics(1), 1e-6),
        ("large", tip(-200.0), statics(10), 1e-5),
        ("verlet", gravity.clone(), dynamics("verlet", "4.0e-6"), 1e-5),
        ("generalized-alpha", gravity.clone(), dynamics("generalized-alpha", "1.0e-3"), 1e-5),
    ] {
        let (d1, d2) = (out_dir(&format!("splice-{name}")), out_dir(&format!("whole-{name}")));
        let summary = run_file(&cantilever(true, &load, &analysis), &d1);
        run_file(&cantilever(false, &load, &analysis), &d2);
        let (a, b) = if name == "small" || name == "large" {
            let end = |s: &serde_json::Value| -> Vec<f64> {
                let p = &s["sensors"]["end"]["position"];
                vec![0.0, p[0].as_f64().expect("x"), p[1].as_f64().expect("y"), p[2].as_f64().expect("z")]
            };
            let whole: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(d2.join("summary.json")).expect("summary"))
                    .expect("json");
            (vec![end(&summary)], vec![end(&whole)])
        } else {
            (common::csv_rows(&d1.join("sensors.csv"), header), common::csv_rows(&d2.join("sensors.csv"), header))
        };
        assert_eq!(a.len(), b.len());
        let worst = a.iter().zip(&b).flat_map(|(x, y)| (1..4).map(move |c| (x[c] - y[c]).abs())).fold(0.0, f64::max);
        let drop = b.iter().map(|r| (r[3]).abs()).fold(0.0, f64::max);
        println!(
            "spliced cantilever ({name}): the end within {worst:.2e} m of the whole plate's (largest drop {drop:.4} m)"
        );
        assert!(drop > 0.005, "{name}: the cantilever bends: {drop}");
        assert!(worst < tol * drop, "{name}: {worst:e} m against a drop of {drop} m");
        assert!(summary["constraints"]["max_position_violation"].as_f64().expect("v") < 1e-9);
    }
}

/// MB4, free flight: two plates joined by an edge hinge and a body clamped
/// to one of them, no gravity, given a spin and a drift: momentum conserved
/// (RATTLE exactly; generalized-alpha with rho_inf = 1 to its tolerances),
/// energy kept, joints held.
#[test]
fn mb4_free_flight_of_two_hinged_plates_and_a_body() {
    let src = lamina::scenario::builtin("mb4").expect("built in");
    let fixed = "integrator = \"verlet\"\ndt = 2.0e-5";
    for (integrator, setting, lin_tol, ang_tol) in [
        ("verlet", "integrator = \"verlet\"\ndt = 2.0e-5", 1e-9, 1e-9),
        ("generalized-alpha", "integrator = \"generalized-alpha\"\nrho_inf = 1.0\ndt = 1.0e-3", 1e-7, 1e-4),
    ] {
        let dir = out_dir(&format!("mb4-{integrator}"));
        let summary = run_file(&src.replace(fixed, setting).replace("out/mb4", "OUT"), &dir);
        let mom = &summary["momentum"];
        let (lin, ang) = (mom["max_linear_drift"].as_f64().expect("l"), mom["max_angular_drift"].as_f64().expect("a"));
        let pos = summary["constraints"]["max_position_violation"].as_f64().expect("violation");
        let drift = summary["energy"]["max_abs_drift"].as_f64().expect("drift");
        let rows = common::csv_rows(&dir.join("energy.csv"), "t,kinetic,elastic,potential,total,dissipated");
        let kinetic0 = rows[0][1];
        let angles = common::csv_rows(
            &dir.join("joints.csv"),
            "t,root.fx,root.fy,root.fz,root.mx,root.my,root.mz,fold.fx,fold.fy,fold.fz,fold.mx,fold.my,fold.mz,fold.angle,fold.rate,fold.spring",
        );
        let turn = angles.iter().map(|r| r[13].abs()).fold(0.0, f64::max);
        println!(
            "MB4 ({integrator}): linear drift {lin:.2e}, angular drift {ang:.2e}, energy drift {:.2e} of the kinetic energy, position violation {pos:.2e} m, largest fold angle {turn:.3e} rad",
            drift / kinetic0
        );
        assert!(lin < lin_tol, "{integrator}: linear momentum drifts by {lin:e}");
        assert!(ang < ang_tol, "{integrator}: angular momentum drifts by {ang:e}");
        assert!(drift < 1e-4 * kinetic0, "{integrator}: energy drifts by {drift:e} J of {kinetic0:e} J");
        assert!(pos < 1e-8, "{integrator}: {pos}");
        assert!(turn > 1e-4, "the plates fold about the hinge: {turn}");
        let w = &summary["bodies"]["bus"]["angular_velocity"];
        assert!(w[2].as_f64().expect("wz").abs() > 0.1, "{w}");
    }
}

/// The unit normal of plate `name` at the material point `(x, y)`, from
/// positions (the plane through four points `d` [m] about it).
fn normal(sim: &lamina::run::Simulation, name: &str, (x, y): (f64, f64), d: f64) -> [f64; 3] {
    let p = |x: f64, y: f64| sim.position(Some(name), x, y).expect("plate").expect("on it");
    let (a, b, c, d) = (p(x - d, y), p(x + d, y), p(x, y - d), p(x, y + d));
    let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let v = [d[0] - c[0], d[1] - c[1], d[2] - c[2]];
    let n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
    let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    [n[0] / l, n[1] / l, n[2] / l]
}

/// MB4 with the right plate folded up 90 deg and clamped, not hinged, to
/// the left one (the clamp's cubic equations): free flight conserves
/// momentum and energy, and the fold stays at 90 deg where a hinge lets it
/// open.
#[test]
fn a_folded_pair_clamped_edge_to_edge_flies_free_and_keeps_its_fold() {
    let src = lamina::scenario::builtin("mb4").expect("built in").replace(
        "origin = [0.3, 0.0, 0.0]\n",
        "origin = [0.3, 0.0, 0.0]\nx_axis = [0.0, 0.0, 1.0]\ny_axis = [0.0, 1.0, 0.0]\n",
    );
    let fixed = "integrator = \"verlet\"\ndt = 2.0e-5";
    let mut folds = Vec::new();
    for (kind, integrator, setting, lin_tol, ang_tol) in [
        ("clamp", "verlet", fixed, 1e-12, 1e-12),
        ("clamp", "generalized-alpha", "integrator = \"generalized-alpha\"\nrho_inf = 1.0\ndt = 1.0e-3", 1e-12, 1e-5),
        ("hinge", "verlet", fixed, 1e-12, 1e-12),
    ] {
        let src = src
            .replace(fixed, setting)
            .replace("name = \"fold\"\nkind = \"hinge\"", &format!("name = \"fold\"\nkind = \"{kind}\""));
        let s = Scenario::parse(&src, "fold.toml").unwrap_or_else(|e| panic!("{e}"));
        let opts = lamina::run::RunOptions { in_memory: true, ..Default::default() };
        let mut sim = lamina::run::Simulation::new(s, opts).unwrap_or_else(|e| panic!("{e}"));
        sim.advance_to(0.5, &mut Silent).unwrap_or_else(|e| panic!("{e}"));
        // At the fold: 2 mm from the common edge on either side.
        let (left, right) = (normal(&sim, "left", (0.298, 0.1), 0.002), normal(&sim, "right", (0.002, 0.1), 0.002));
        let fold = (0..3).map(|k| left[k] * right[k]).sum::<f64>().clamp(-1.0, 1.0).acos().to_degrees();
        let summary = sim.summary();
        let m = summary.momentum.as_ref().expect("momentum");
        let drift = summary.energy.as_ref().expect("energy").max_abs_drift;
        let c = summary.constraints.as_ref().expect("constraints");
        println!(
            "folded pair, {kind} ({integrator}): fold {fold:.4} deg at t = 0.5 s; momentum drifts {:.2e} and {:.2e}, \
             energy {drift:.2e} J, position violation {:.2e} m",
            m.max_linear_drift, m.max_angular_drift, c.max_position_violation
        );
        assert!(m.max_linear_drift < lin_tol && m.max_angular_drift < ang_tol, "{kind} ({integrator})");
        assert!(drift < 1e-6 * 3.7e-2, "{kind} ({integrator}): energy drifts by {drift:e} J of 3.7e-2 J");
        assert!(c.max_position_violation < 1e-12, "{}", c.max_position_violation);
        folds.push(fold);
    }
    assert!((folds[0] - 90.0).abs() < 0.5 && (folds[1] - 90.0).abs() < 0.5, "the clamp keeps the fold: {folds:?}");
    assert!((folds[2] - 90.0).abs() > 5.0, "a hinge lets it open: {folds:?}");
}

/// MB7 (`examples/mb7.toml`): three panels folded at -170 and +170 deg,
/// hinged edge to edge, the first clamped to a 500 kg body; torsion springs
/// and dampers unfold them and they settle flat.
#[test]
fn mb7_three_panels_deploy_and_settle_flat() {
    let src = lamina::scenario::builtin("mb7").expect("built in");
    let s = Scenario::parse(src, "mb7.toml").unwrap_or_else(|e| panic!("{e}"));
    let opts = lamina::run::RunOptions { in_memory: true, ..Default::default() };
    let mut sim = lamina::run::Simulation::new(s, opts).unwrap_or_else(|e| panic!("{e}"));
    sim.advance_to(20.0, &mut Silent).unwrap_or_else(|e| panic!("{e}"));
    let angles = sim.record().joints.as_ref().expect("joints");
    let column = |name: &str| angles.columns.iter().position(|c| c == name).expect(name);
    let (h12, h23) = (column("hinge12.angle"), column("hinge23.angle"));
    let first = &angles.rows[0];
    let last = angles.rows.last().expect("rows");
    println!(
        "MB7: hinge angles {:.4} and {:.4} deg at t = 0, {:.2e} and {:.2e} deg at t = 20 s",
        first[h12].to_degrees(),
        first[h23].to_degrees(),
        last[h12].to_degrees(),
        last[h23].to_degrees()
    );
    assert!((first[h12].to_degrees() + 170.0).abs() < 1e-6, "{}", first[h12].to_degrees());
    assert!((first[h23].to_degrees() - 170.0).abs() < 1e-6, "{}", first[h23].to_degrees());
    assert!(last[h12].to_degrees().abs() < 1.0 && last[h23].to_degrees().abs() < 1.0, "{last:?}");
    // The normals agree within 1 deg.
    let n: Vec<[f64; 3]> = ["panel1", "panel2", "panel3"].iter().map(|p| normal(&sim, p, (0.5, 0.5), 0.1)).collect();
    for (i, j) in [(0, 1), (1, 2), (0, 2)] {
        let c: f64 = (0..3).map(|k| n[i][k] * n[j][k]).sum();
        let deg = c.clamp(-1.0, 1.0).acos().to_degrees();
        println!("MB7: panel normals {} and {} differ by {deg:.3e} deg", i + 1, j + 1);
        assert!(deg < 1.0, "panels {} and {}: {deg} deg", i + 1, j + 1);
    }
    let summary = sim.summary();
    let c = summary.constraints.as_ref().expect("constraints");
    assert!(c.max_position_violation < 1e-8, "{}", c.max_position_violation);
}

#[test]
fn bad_plates_are_named_with_their_line() {
    let two = |first: &str, second: &str, rest: &str| {
        format!(
            "[material]\nyoungs_modulus = 1.0e7\npoisson_ratio = 0.3\ndensity = 2700.0\n\n\
             [[plate]]\n{first}\n\n[[plate]]\n{second}\n\n{rest}\n\
             [analysis]\nkind = \"dynamic\"\nt_end = 0.01\ndt = 1.0e-4\n"
        )
    };
    let a = "name = \"a\"\nsize = [0.3, 0.2]\nthickness = 0.002\nelements = [3, 2]";
    let b = "name = \"b\"\nsize = [0.2, 0.2]\nthickness = 0.002\nelements = [2, 2]\norigin = [0.3, 0.0, 0.0]";
    let hinge = |sides: &str| format!("[[joint]]\nname = \"fold\"\nkind = \"hinge\"\n{sides}\n");
    let cases = [
        // Edges of different node count, of different length, that do not meet.
        (
            two(a, &b.replace("[2, 2]", "[2, 3]"), &hinge("a = { plate = \"b\", edge = \"x0\" }\nb = { plate = \"a\", edge = \"x1\" }")),
            "joint[0]",
            "same length and node count",
        ),
        (
            two(a, b, &hinge("a = { plate = \"b\", edge = \"y0\" }\nb = { plate = \"a\", edge = \"x1\" }")),
            "joint[0]",
            "do not meet",
        ),
        (
            two(a, &b.replace("size = [0.2, 0.2]", "size = [0.2, 0.3]"), &hinge("a = { plate = \"b\", edge = \"x0\" }\nb = { plate = \"a\", edge = \"x1\" }")),
            "joint[0]",
            "same length",
        ),
        (
            two(a, &b.replace("origin = [0.3, 0.0, 0.0]", "origin = [0.31, 0.0, 0.0]"), &hinge("a = { plate = \"b\", edge = \"x0\" }\nb = { plate = \"a\", edge = \"x1\" }")),
            "joint[0]",
            "do not meet",
        ),
        // A clamp of a plate's edge to its own, an unknown plate, a plate not named.
        (
            two(a, b, &hinge("a = { plate = \"b\", edge = \"x0\" }\nb = { plate = \"b\", edge = \"x1\" }").replace("\"hinge\"", "\"clamp\"")),
            "joint[0]",
            "joins two different plates",
        ),
        (
            two(a, b, &hinge("a = { plate = \"c\", edge = \"x0\" }")),
            "joint[0].a.plate",
            "unknown plate 'c'; this file has the plates \"a\", \"b\"",
        ),
        (two(a, b, &hinge("a = { edge = \"x0\" }")), "joint[0].a", "name this one's with plate = NAME"),
        (two(a, b, "[[support]]\nkind = \"hinged\"\nedge = \"x0\"\n"), "support[0]", "2 plates (a, b)"),
        (
            two(a, b, "[[load]]\nkind = \"point\"\npoint = [0.1, 0.1]\nforce = [0.0, 0.0, 1.0]\n"),
            "load[0]",
            "name this one's with plate = NAME",
        ),
        (two(a, b, "[[sensor]]\nname = \"s\"\npoint = [0.1, 0.1]\n"), "sensor[0]", "name the sensor's with plate = NAME"),
        (
            two(a, b, "[[load]]\nkind = \"gravity\"\nplate = \"a\"\nacceleration = [0.0, 0.0, -9.81]\n"),
            "load[0].plate",
            "does not apply to kind 'gravity'",
        ),
        // Names: left out, given twice, the bodies' file name.
        (two(a, &b.replace("name = \"b\"\n", ""), ""), "plate[1]", "give each a name"),
        (two(a, &b.replace("name = \"b\"", "name = \"a\""), ""), "plate[1].name", "used twice"),
        (two(a, &b.replace("name = \"b\"", "name = \"bodies\""), ""), "plate[1].name", "bodies.pvd"),
        // A point off the named plate; a plate's material of its own without
        // [material] elsewhere is fine, but damping belongs to [material].
        (
            two(a, b, "[[load]]\nkind = \"point\"\nplate = \"b\"\npoint = [0.25, 0.1]\nforce = [0.0, 0.0, 1.0]\n"),
            "load[0].point",
            "off the plate [0, 0.2]",
        ),
        (
            two(a, &format!("{b}\nmaterial = {{ youngs_modulus = 1.0e7, poisson_ratio = 0.3, density = 2700.0, damping_mass = 1.0 }}"), ""),
            "plate[1].material",
            "damping is set once",
        ),
    ];
    for (src, key, message) in &cases {
        let e = Scenario::parse(src, "case.toml").expect_err(src);
        assert_eq!(e.key, *key, "{src}\n{e}");
        assert!(e.message.contains(message), "{src}\n{e}");
        assert!(e.line.is_some(), "{e}");
    }
    // Without [material], each plate needs its own.
    let bare = two(a, b, "").replace("[material]\nyoungs_modulus = 1.0e7\npoisson_ratio = 0.3\ndensity = 2700.0\n", "");
    let e = Scenario::parse(&bare, "case.toml").expect_err("no material");
    assert!(e.key == "plate[0].material" && e.message.contains("needs material"), "{e}");
    // Mass-proportional damping takes one plate.
    let damped = two(a, b, "").replacen("density = 2700.0\n", "density = 2700.0\ndamping_mass = 1.0\n", 1);
    let e = Scenario::parse(&damped, "case.toml").expect_err("mass damping");
    assert!(e.key == "material.damping_mass" && e.message.contains("one plate"), "{e}");
}

use common::StopAt;

/// MB7's first 0.3 s with checkpoints, stopped at 0.123 s and resumed:
/// the same CSV rows and the same VTK series of every plate and the body
/// as the run in one go.
#[test]
fn a_resumed_run_of_several_plates_equals_the_whole_one() {
    let src = lamina::scenario::builtin("mb7")
        .expect("built in")
        .replace("t_end = 20.0", "t_end = 0.3")
        .replace("every = 0.2", "every = 0.05\ncheckpoint_every = 0.05")
        .replace("plots = true", "plots = false")
        .replace("out/mb7", "OUT");
    let (whole, parted) = (out_dir("resume-whole"), out_dir("resume-parted"));
    run_file(&src, &whole);
    let s = Scenario::parse(&src.replace("OUT", &parted.display().to_string()), "mb7.toml").expect("scenario");
    let stopped = lamina::run::run(&s, &lamina::run::RunOptions::default(), &mut StopAt(0.123));
    assert!(stopped.is_err(), "the run stops");
    lamina::run::resume(&parted, &lamina::run::RunOptions::default(), &mut Silent).unwrap_or_else(|e| panic!("{e}"));
    let mut files = vec!["bodies.csv".to_string(), "joints.csv".into(), "sensors.csv".into(), "energy.csv".into()];
    for series in ["panel1", "panel2", "panel3", "bodies"] {
        files.push(format!("{series}.pvd"));
        files.push(format!("{series}_000006.vtu"));
    }
    for file in &files {
        let (a, b) = (std::fs::read(whole.join(file)).expect(file), std::fs::read(parted.join(file)).expect(file));
        assert!(a == b, "{file} differs after the resume");
    }
    assert!(!parted.join("panel1_000007.vtu").exists(), "no step after the end");
}
