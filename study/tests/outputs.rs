//! What a dynamic run writes (SCENARIO.md): VTK files that read back (with
//! meshio) with the expected sizes, types and values, CSV files with the
//! specified headers, a summary written last; and dynamic-analysis values
//! that are rejected.

#[path = "../../tests/common/mod.rs"]
mod common;

use common::{csv_rows, read_vtu, Vtu};
use lamina::run::{run, RunOptions, Silent};
use lamina::scenario::Scenario;

fn scenario(dir: &std::path::Path, extra: &str) -> String {
    format!(
        r#"
[plate]
size = [0.3, 0.2]
thickness = 0.01
elements = [3, 2]
[material]
youngs_modulus = 1.0e5
poisson_ratio = 0.3
density = 7810.0
[model]
formulation = "local-von-karman"
[[support]]
kind = "hinged"
edge = "x0"
[[load]]
kind = "gravity"
acceleration = [0.0, 0.0, -9.81]
[analysis]
kind = "dynamic"
integrator = "verlet"
t_end = 0.05
dt = "auto"
[[sensor]]
name = "tip"
point = [0.3, 0.1]
[output]
dir = "{}"
every = 0.01
vtk = true
plots = true
{extra}"#,
        dir.display()
    )
}

#[test]
fn vtk_files_read_back_with_the_expected_points_cells_and_fields() {
    let dir = std::env::temp_dir().join(format!("lamina-vtk-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let s = Scenario::parse(&scenario(&dir, ""), "vtk.toml").unwrap();
    let summary = run(&s, &RunOptions::default(), &mut Silent).unwrap();
    assert_eq!(summary.status, "ok");
    // 3 x 2 elements, 3 x 3 quads each: 10 x 7 points, 9 x 6 cells.
    for step in 0..=5 {
        let vtu = read_vtu(&dir.join(format!("plate_{step:06}.vtu")));
        assert_eq!(vtu.points.len(), 3 * 70);
        assert_eq!(vtu.cells.len(), 1, "one block of quads");
        let quads = &vtu.cells[0];
        assert_eq!((quads.kind.as_str(), quads.nodes, quads.connectivity.len()), ("quad", 4, 4 * 54));
        assert_eq!(quads.connectivity[..4], [0, 1, 11, 10], "counter-clockwise, rows of 10 points");
        let names: Vec<&str> = vtu.point_data.iter().map(|a| a.name.as_str()).collect();
        assert_eq!(names, ["displacement", "velocity", "membrane_strain", "curvature"]);
        assert!(vtu.point_data.iter().all(|a| a.components == 3 && a.values.len() == 3 * 70));
    }
    let pvd = std::fs::read_to_string(dir.join("plate.pvd")).unwrap();
    assert_eq!(pvd.matches("<DataSet ").count(), 6);
    let sensors = std::fs::read_to_string(dir.join("sensors.csv")).unwrap();
    assert_eq!(sensors.lines().next(), Some("t,tip.x,tip.y,tip.z"));
    assert_eq!(sensors.lines().count(), 7);
    let energy = std::fs::read_to_string(dir.join("energy.csv")).unwrap();
    assert_eq!(energy.lines().next(), Some("t,kinetic,elastic,potential,total,dissipated"));
    for png in ["sensors.png", "energy.png", "plate.png"] {
        let bytes = std::fs::read(dir.join(png)).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{png}");
    }
    // No leftovers of the atomic writes.
    assert!(std::fs::read_dir(&dir).unwrap().all(|e| !e.unwrap().file_name().to_string_lossy().contains("partial")));
    std::fs::remove_dir_all(&dir).ok();
}

/// Run the test scenario with `extra` under `[output]`: the last VTK step
/// read back and the rows of `sensors.csv`.
fn last_vtk_step(extra: &str, tag: &str) -> (Vtu, Vec<Vec<f64>>) {
    let dir = std::env::temp_dir().join(format!("lamina-vtk-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let s = Scenario::parse(&scenario(&dir, extra), "vtk.toml").unwrap();
    assert_eq!(run(&s, &RunOptions::default(), &mut Silent).unwrap().status, "ok");
    let vtu = read_vtu(&dir.join("plate_000005.vtu"));
    let sensors = csv_rows(&dir.join("sensors.csv"), "t,tip.x,tip.y,tip.z");
    std::fs::remove_dir_all(&dir).ok();
    (vtu, sensors)
}

#[test]
fn vtk_arrays_are_float32_by_default_float64_with_double_and_hold_the_plate_state() {
    let (single, sensors) = last_vtk_step("", "single");
    let (double, _) = last_vtk_step("vtk_precision = \"double\"\n", "double");
    for (vtu, dtype, tol) in [(&single, "float32", 1e-7), (&double, "float64", 1e-13)] {
        assert_eq!(vtu.points_dtype, dtype);
        assert!(vtu.point_data.iter().all(|a| a.dtype == dtype), "{:?}", vtu.point_data.iter().map(|a| &a.dtype));
        // Reference point (the sample grid: 3 x 3 quads in each 0.1 m
        // element, the plate in the X-Y plane) + displacement = point.
        let disp = &vtu.array("displacement").values;
        for (p, (x, d)) in vtu.points.chunks(3).zip(disp.chunks(3)).enumerate() {
            let (i, j) = (p % 10, p / 10);
            let reference = [i as f64 * 0.1 / 3.0, j as f64 * 0.1 / 3.0, 0.0];
            for c in 0..3 {
                assert!((reference[c] + d[c] - x[c]).abs() < tol, "{dtype} point {p}: {x:?} {d:?}");
            }
        }
        // The sample point at the tip sensor (0.3, 0.1) is where the
        // sensor was at the same step, and the plate has moved.
        let tip = &vtu.points[3 * 39..3 * 39 + 3];
        let last = sensors.last().unwrap();
        assert!((last[0] - 0.05).abs() < 1e-9, "the last step is t = 0.05 s");
        for c in 0..3 {
            assert!((tip[c] - last[1 + c]).abs() < tol.max(1e-12), "{dtype}: {tip:?} against {last:?}");
        }
        assert!(tip[2] < -1e-3, "{tip:?}");
    }
    // The same run: the single-precision values are the double ones rounded.
    let rounded = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(s, d)| *s == f64::from(*d as f32));
    assert!(rounded(&single.points, &double.points));
    for (s, d) in single.point_data.iter().zip(&double.point_data) {
        assert_eq!(s.name, d.name);
        assert!(rounded(&s.values, &d.values), "{}", s.name);
    }
}

#[test]
fn a_diverging_run_keeps_its_outputs_valid_and_says_why() {
    // A time step far beyond the explicit stability limit: the run stops
    // with a reason, the series written so far stays readable, and the
    // summary records the failure.
    let dir = std::env::temp_dir().join(format!("lamina-diverge-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let src = scenario(&dir, "").replace("dt = \"auto\"", "dt = 0.005").replace("t_end = 0.05", "t_end = 2.0");
    let s = Scenario::parse(&src, "diverge.toml").unwrap();
    let err = run(&s, &RunOptions::default(), &mut Silent).unwrap_err().to_string();
    assert!(err.contains("diverged"), "{err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert!(summary["status"].as_str().unwrap().starts_with("error"), "{summary}");
    let energy = std::fs::read_to_string(dir.join("energy.csv")).unwrap();
    assert!(
        energy.lines().skip(1).all(|l| l.split(',').all(|v| v.parse::<f64>().is_ok_and(f64::is_finite))),
        "{energy}"
    );
    let pvd = std::fs::read_to_string(dir.join("plate.pvd")).unwrap();
    assert_eq!(pvd.matches("<DataSet ").count(), energy.lines().count() - 1);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_dynamic_values_are_rejected() {
    let dir = std::env::temp_dir();
    let base = scenario(&dir, "");
    let cases = [
        ("t_end = 0.05", "t_end = 0.0", "analysis.t_end"),
        ("t_end = 0.05", "t_end = -1.0", "analysis.t_end"),
        ("dt = \"auto\"", "dt = -0.001", "analysis.dt"),
        ("dt = \"auto\"", "dt = \"fast\"", "analysis.dt"),
        ("dt = \"auto\"", "dt = 0.5", "analysis.dt"),
        ("integrator = \"verlet\"", "integrator = \"euler\"", "analysis.integrator"),
        ("dt = \"auto\"", "dt = \"auto\"\ntolerance = 1e-4", "analysis.tolerance"),
        ("dt = \"auto\"", "dt = 0.001\nrho_inf = 1.5", "analysis.rho_inf"),
        ("every = 0.01", "every = 0.0", "output.every"),
        ("density = 7810.0", "density = 7810.0\ndamping_mass = -1.0", "material.damping_mass"),
        ("density = 7810.0", "density = 7810.0\ndamping_stiffness = -0.1", "material.damping_stiffness"),
    ];
    for (from, to, key) in cases {
        assert!(base.contains(from), "{from}");
        let e = Scenario::parse(&base.replacen(from, to, 1), "dyn.toml").expect_err(to);
        assert_eq!(e.key, key, "{to}: {e}");
        assert!(e.line.is_some(), "{e}");
    }
    // An output interval shorter than the time step.
    let e = Scenario::parse(&base.replacen("dt = \"auto\"", "dt = 0.02", 1), "dyn.toml").unwrap_err();
    assert_eq!(e.key, "output.every", "{e}");
    // An initial velocity that would move the hinge.
    let e = Scenario::parse(&scenario(&dir, "[initial]\nvelocity = [0.0, 0.0, 1.0]\n"), "dyn.toml").unwrap_err();
    assert_eq!(e.key, "initial", "{e}");
    assert!(e.message.contains("supports at rest"), "{e}");
    // A rotation about the hinge line leaves it at rest: accepted.
    Scenario::parse(
        &scenario(&dir, "[initial]\nangular_velocity = [0.0, 2.0, 0.0]\ncenter = [0.0, 0.0, 0.0]\n"),
        "dyn.toml",
    )
    .unwrap();
}

#[test]
fn raw_and_compressed_vtk_files_read_back_the_same() {
    use lamina::output::vtk::{Compression, VtkWriter};
    let dir = std::env::temp_dir().join(format!("lamina-vtk-compression-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = Scenario::parse(&scenario(&dir, ""), "vtk.toml").unwrap().build_model();
    let u = lamina_study::bench::deformed_state(&model);
    let q = model.positions(&u);
    let read = |compression: Compression, name: &str| {
        let mut w = VtkWriter::new(&model.plates[0].mesh, &dir).named(name, name).compression(compression);
        w.write(&model.plates[0].mesh, 1, 0.5, &q, &u).unwrap();
        read_vtu(&dir.join(format!("{name}_000001.vtu")))
    };
    let raw = read(Compression::None, "raw");
    assert!(raw.points.iter().any(|x| *x != 0.0) && raw.array("curvature").values.iter().any(|x| *x != 0.0));
    for (compression, name) in [(Compression::Zlib(0), "stored"), (Compression::Zlib(6), "deflated")] {
        let vtu = read(compression, name);
        assert_eq!(vtu.points, raw.points, "{name}");
        assert_eq!(vtu.cells[0].connectivity, raw.cells[0].connectivity, "{name}");
        for (a, b) in vtu.point_data.iter().zip(&raw.point_data) {
            assert_eq!((&a.name, &a.values), (&b.name, &b.values), "{name}");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}
