//! Bad input gives a typed error naming file, line and key — never a panic —
//! and the command exits non-zero with a one-line reason.

use lamina::scenario::{Scenario, ScenarioError};
use std::process::Command;

const BASE: &str = r#"[plate]
size = [0.3, 0.3]
thickness = 0.01
elements = [4, 4]

[material]
youngs_modulus = 1.0e5
poisson_ratio = 0.3
density = 7810.0

[[support]]
kind = "hinged"
edge = "x0"

[[load]]
kind = "gravity"
acceleration = [0.0, 0.0, -9.81]

[analysis]
kind = "static"
load_steps = 2

[[sensor]]
name = "corner"
point = [0.3, 0.3]
"#;

/// Replace the first occurrence of `from` in the base file, parse, expect an
/// error.
fn broken(from: &str, to: &str) -> ScenarioError {
    assert!(BASE.contains(from), "{from}");
    let src = BASE.replacen(from, to, 1);
    Scenario::parse(&src, "case.toml").expect_err("must be rejected")
}

fn check(e: &ScenarioError, line: usize, key: &str, says: &str) {
    assert_eq!(e.file, "case.toml");
    assert_eq!(e.line, Some(line), "{e}");
    assert_eq!(e.key, key, "{e}");
    assert!(e.message.contains(says), "{e}");
    let text = e.to_string();
    assert!(text.starts_with(&format!("case.toml:{line}: {key}: ")), "{text}");
    assert!(!text.contains('\n'), "one line: {text}");
}

#[test]
fn the_base_file_is_valid() {
    Scenario::parse(BASE, "case.toml").unwrap();
}

#[test]
fn non_physical_values_name_their_line_and_key() {
    check(&broken("size = [0.3, 0.3]", "size = [0.0, 0.3]"), 2, "plate.size", "positive");
    check(&broken("size = [0.3, 0.3]", "size = [0.3, -1.0]"), 2, "plate.size", "positive");
    check(&broken("thickness = 0.01", "thickness = -0.01"), 3, "plate.thickness", "positive");
    check(&broken("elements = [4, 4]", "elements = [0, 4]"), 4, "plate.elements", "from 1");
    check(&broken("youngs_modulus = 1.0e5", "youngs_modulus = 0.0"), 7, "material.youngs_modulus", "positive");
    check(&broken("density = 7810.0", "density = -1.0"), 9, "material.density", "positive");
    check(&broken("poisson_ratio = 0.3", "poisson_ratio = 0.5"), 8, "material.poisson_ratio", "(-1, 0.5)");
    check(&broken("poisson_ratio = 0.3", "poisson_ratio = -1.0"), 8, "material.poisson_ratio", "(-1, 0.5)");
    check(&broken("load_steps = 2", "load_steps = 0"), 21, "analysis.load_steps", "from 1");
    check(
        &broken("acceleration = [0.0, 0.0, -9.81]", "acceleration = [0.0, nan, -9.81]"),
        17,
        "load[0].acceleration",
        "finite",
    );
}

#[test]
fn supports_and_sensors_off_the_plate_are_rejected() {
    let src = BASE.replacen("kind = \"hinged\"\nedge = \"x0\"", "kind = \"pinned\"\npoint = [0.4, 0.0]", 1);
    let e = Scenario::parse(&src, "case.toml").unwrap_err();
    check(&e, 13, "support[0].point", "off the plate");
    let src = BASE.replacen("kind = \"hinged\"\nedge = \"x0\"", "kind = \"pinned\"\npoint = [0.1, 0.0]", 1);
    let e = Scenario::parse(&src, "case.toml").unwrap_err();
    check(&e, 13, "support[0].point", "no node at");
    check(&broken("point = [0.3, 0.3]", "point = [0.3, 0.31]"), 25, "sensor[0].point", "off the plate");
    check(&broken("edge = \"x0\"", "edge = \"x2\""), 13, "support[0].edge", "unknown edge");
}

#[test]
fn unknown_keys_and_wrong_types_are_rejected() {
    check(&broken("thickness = 0.01", "thicknes = 0.01"), 3, "plate.thicknes", "unknown field");
    check(&broken("thickness = 0.01", "thickness = \"thin\""), 3, "plate.thickness", "invalid type");
    check(&broken("edge = \"x0\"", "edge = \"x0\"\nedgee = 1"), 14, "support[0].edgee", "unknown field");
    check(&broken("[analysis]", "[analysiss]"), 19, "analysiss", "unknown field");
    check(&broken("kind = \"static\"", "kind = \"statics\""), 20, "analysis.kind", "unknown analysis kind");
    let e = broken("[analysis]", "[model]\nformulation = \"shell\"\n\n[analysis]");
    check(&e, 20, "model.formulation", "unknown formulation");
    // A key that belongs to another kind.
    check(&broken("load_steps = 2", "load_steps = 2\nt_end = 1.0"), 22, "analysis.t_end", "does not apply");
    // Too few Gauss points, too many elements.
    let e = broken("[analysis]", "[model]\nquadrature = 2\n\n[analysis]");
    check(&e, 20, "model.quadrature", "from 4 to 10");
    check(&broken("elements = [4, 4]", "elements = [300, 300]"), 4, "plate.elements", "more than");
    // A static analysis without supports.
    let e = broken("[[support]]\nkind = \"hinged\"\nedge = \"x0\"\n", "");
    assert_eq!(e.key, "analysis.kind", "{e}");
    assert!(e.message.contains("support"), "{e}");
    // A missing required key.
    let e = broken("thickness = 0.01\n", "");
    assert!(e.message.contains("thickness"), "{e}");
}

#[test]
fn modal_analyses_are_accepted_and_their_bad_values_rejected() {
    let modal = |lines: &str| broken("kind = \"static\"\nload_steps = 2", &format!("kind = \"modal\"\n{lines}"));
    let ok = |lines: &str| {
        let src = BASE.replacen("kind = \"static\"\nload_steps = 2", &format!("kind = \"modal\"\n{lines}"), 1);
        Scenario::parse(&src, "case.toml").unwrap_or_else(|e| panic!("{lines}: {e}"))
    };
    // Accepted: the defaults, and every documented key.
    let s = ok("");
    assert_eq!(s.analysis.name(), "modal");
    ok("modes = 6\nabout = \"static\"\nload_steps = 3\nmethod = \"shift-invert\"\nshift = -1.0");
    ok("method = \"dense\"\nabout = \"reference\"\nshift = 12.5");
    // Lines: 20 kind, 21 the first modal key, 22 the second.
    check(&modal("modes = 0"), 21, "analysis.modes", "from 1");
    check(&modal("modes = 100000"), 21, "analysis.modes", "from 1");
    // 4 x 4 elements, hinged at x0: 300 - 5 x 6 = 270 free coordinates.
    check(&modal("modes = 271"), 21, "analysis.modes", "only 270 free coordinates");
    check(&modal("method = \"lanczos\""), 21, "analysis.method", "unknown method 'lanczos'");
    check(&modal("about = \"deformed\""), 21, "analysis.about", "unknown state 'deformed'");
    check(&modal("shift = nan"), 21, "analysis.shift", "finite");
    check(&modal("shift = \"low\""), 21, "analysis.shift", "invalid type");
    check(&modal("load_steps = 2"), 21, "analysis.load_steps", "about = \"static\"");
    check(&modal("modes = 4\nt_end = 1.0"), 22, "analysis.t_end", "does not apply");
    // Modal keys in other analyses.
    check(&broken("load_steps = 2", "load_steps = 2\nmodes = 3"), 22, "analysis.modes", "does not apply");
    check(&broken("load_steps = 2", "load_steps = 2\nmethod = \"dense\""), 22, "analysis.method", "does not apply");
    // The dense method on a model beyond its size limit (25 x 25: 8112 - 26 x 6 free).
    let src = BASE.replacen("elements = [4, 4]", "elements = [25, 25]", 1).replacen(
        "kind = \"static\"\nload_steps = 2",
        "kind = \"modal\"\nmethod = \"dense\"",
        1,
    );
    check(&Scenario::parse(&src, "case.toml").unwrap_err(), 21, "analysis.method", "at most 5000");
    // A static state needs supports; a modal analysis about the reference does not.
    let free = BASE.replacen("[[support]]\nkind = \"hinged\"\nedge = \"x0\"\n", "", 1).replacen(
        "kind = \"static\"\nload_steps = 2",
        "kind = \"modal\"\nabout = \"static\"",
        1,
    );
    check(&Scenario::parse(&free, "case.toml").unwrap_err(), 18, "analysis.about", "support");
    Scenario::parse(&free.replacen("about = \"static\"", "modes = 12", 1), "case.toml").unwrap();
}

#[test]
fn a_point_load_off_the_plate_is_rejected() {
    let e = broken(
        "kind = \"gravity\"\nacceleration = [0.0, 0.0, -9.81]",
        "kind = \"point\"\npoint = [0.5, 0.1]\nforce = [0.0, 0.0, -1.0]",
    );
    check(&e, 17, "load[0].point", "off the plate");
    let e = broken(
        "kind = \"gravity\"\nacceleration = [0.0, 0.0, -9.81]",
        "kind = \"point\"\npoint = [0.1, -0.01]\nforce = [0.0, 0.0, -1.0]",
    );
    check(&e, 17, "load[0].point", "off the plate");
}

#[test]
fn mistakes_in_the_structure_name_their_table_and_key() {
    // A key missing from an array-of-tables entry: the entry's header line.
    check(&broken("point = [0.3, 0.3]\n", ""), 23, "sensor[0].point", "missing field `point`");
    // A whole table missing.
    let e = Scenario::parse(&BASE.replacen("[analysis]\nkind = \"static\"\nload_steps = 2\n", "", 1), "case.toml");
    check(&e.unwrap_err(), 1, "analysis", "missing field `analysis`");
    // A table where an array of tables belongs, and the other way round.
    check(&broken("[[sensor]]", "[sensor]"), 23, "sensor", "expected a sequence");
    check(&broken("[[support]]", "[support]"), 11, "support", "expected a sequence");
    check(&broken("[analysis]", "[[analysis]]"), 19, "analysis", "invalid type");
    // A table or a key given twice.
    check(&broken("[material]", "[plate]\nsize = [1.0, 1.0]\n[material]"), 6, "plate", "duplicate");
    check(&broken("thickness = 0.01", "thickness = 0.01\nthickness = 0.02"), 4, "plate.thickness", "duplicate");
    // A dotted key where a number belongs.
    check(&broken("thickness = 0.01", "thickness.value = 0.01"), 3, "plate.thickness", "invalid type");
    // Wrong types and lengths inside arrays, booleans, time steps.
    check(&broken("size = [0.3, 0.3]", "size = [0.3]"), 2, "plate.size", "invalid length 1");
    check(&broken("size = [0.3, 0.3]", "size = [\"a\", 0.3]"), 2, "plate.size", "invalid type");
    check(&broken("elements = [4, 4]", "elements = [4.5, 4]"), 4, "plate.elements", "invalid type");
    let e = broken(
        "kind = \"gravity\"\nacceleration = [0.0, 0.0, -9.81]",
        "kind = \"pressure\"\nvalue = 1.0\nfollower = 1",
    );
    check(&e, 18, "load[0].follower", "expected a boolean");
    let e = broken("kind = \"static\"\nload_steps = 2", "kind = \"dynamic\"\nt_end = 1.0\ndt = true");
    check(&e, 22, "analysis.dt", "expected a time step [s] or \"auto\"");
    let e = Scenario::parse(&format!("{BASE}\n[output]\nvtk = \"yes\"\n"), "case.toml").unwrap_err();
    check(&e, 28, "output.vtk", "expected a boolean");
    let e = Scenario::parse(&format!("{BASE}\n[output]\nvtk = true\nvtk_precision = \"half\"\n"), "case.toml");
    let e = e.unwrap_err();
    check(&e, 29, "output.vtk_precision", "unknown precision 'half'; expected one of single, double");
    let e = Scenario::parse(&format!("{BASE}\n[output]\nvtk_precision = 64\n"), "case.toml").unwrap_err();
    check(&e, 28, "output.vtk_precision", "invalid type");
    // A control character in a value stays escaped: the message is one line.
    check(&broken("edge = \"x0\"", "edge = \"x\\r0\""), 13, "support[0].edge", "unknown edge 'x\\r0'");
    // Truncated text and broken syntax.
    let e = Scenario::parse(&BASE[..BASE.len() - 6], "case.toml").unwrap_err();
    check(&e, 25, "sensor[0].point", "");
    check(&broken("thickness = 0.01", "thickness = = 0.01"), 3, "plate.thickness", "");
}

#[test]
fn options_that_contradict_each_other_are_rejected() {
    let with = |extra: &str| Scenario::parse(&format!("{BASE}\n{extra}"), "case.toml");
    // An output interval for a static analysis, which has no time.
    check(&with("[output]\nevery = 0.1\n").unwrap_err(), 28, "output.every", "dynamic analyses only");
    // An empty output directory.
    check(&with("[output]\ndir = \"\"\n").unwrap_err(), 28, "output.dir", "empty");
    // Gauss points for the formulation that has none...
    let e = broken("[analysis]", "[model]\nformulation = \"local-cauchy\"\nquadrature = 6\n\n[analysis]");
    check(&e, 21, "model.quadrature", "not to local-cauchy");
    // ... unless the formulation was switched on the command line.
    let src = BASE.replacen("[analysis]", "[model]\nquadrature = 6\n\n[analysis]", 1);
    let o = lamina::scenario::Overrides { formulation: Some("local-cauchy".into()), ..Default::default() };
    Scenario::parse_with(&src, "case.toml", &o).unwrap();
    // A "thin" plate thicker than it is wide (mm written for m).
    check(&broken("thickness = 0.01", "thickness = 10.0"), 3, "plate.thickness", "not thin");
    // Supports that leave nothing to move: a single element clamped on two
    // opposite edges has every node on a clamped edge.
    let src = BASE.replacen("elements = [4, 4]", "elements = [1, 1]", 1).replacen(
        "kind = \"hinged\"\nedge = \"x0\"",
        "kind = \"clamped\"\nedge = \"x0\"\n\n[[support]]\nkind = \"clamped\"\nedge = \"x1\"",
        1,
    );
    check(&Scenario::parse(&src, "case.toml").unwrap_err(), 16, "support[1]", "nothing is left to move");
    // One coordinate held at two values: the hinge holds z = 0 on x0, a
    // second support lifts it.
    let lift = "[[support]]\nkind = \"coordinates\"\nedge = \"x0\"\nslots = [\"position\"]\ncomponents = [\"z\"]\noffsets = [0.01]\n\n[[load]]";
    let e = broken("[[load]]", lift);
    check(&e, 20, "support[1].offsets", "contradicts support[0]");
    // The same lift of the free edge is fine, and so is holding x0 at zero twice.
    Scenario::parse(&BASE.replacen("[[load]]", &lift.replacen("\"x0\"", "\"x1\"", 1), 1), "case.toml").unwrap();
    Scenario::parse(&BASE.replacen("[[load]]", &lift.replacen("0.01", "0.0", 1), 1), "case.toml").unwrap();
    // The error tolerance of the implicit automatic step: accepted there,
    // rejected where it would be ignored (verlet, a fixed step) and when
    // not a positive length.
    let dynamic = |rest: &str| {
        BASE.replacen("kind = \"static\"\nload_steps = 2", &format!("kind = \"dynamic\"\nt_end = 0.1\n{rest}"), 1)
    };
    let ga = "integrator = \"generalized-alpha\"\n";
    Scenario::parse(&dynamic(&format!("{ga}dt = \"auto\"\ntolerance = 1e-4")), "case.toml").unwrap();
    Scenario::parse(&dynamic(&format!("{ga}dt = \"auto\"")), "case.toml").unwrap();
    let e = Scenario::parse(&dynamic("integrator = \"verlet\"\ntolerance = 1e-4"), "case.toml").unwrap_err();
    check(&e, 23, "analysis.tolerance", "not to verlet");
    let e = Scenario::parse(&dynamic(&format!("{ga}dt = 1e-3\ntolerance = 1e-4")), "case.toml").unwrap_err();
    check(&e, 24, "analysis.tolerance", "no effect");
    let e = Scenario::parse(&dynamic(&format!("{ga}dt = \"auto\"\ntolerance = -1.0")), "case.toml").unwrap_err();
    check(&e, 24, "analysis.tolerance", "positive length");
}

#[test]
fn command_line_overrides_are_checked_too() {
    let o = lamina::scenario::Overrides { elements: Some((0, 3)), ..Default::default() };
    let e = Scenario::parse_with(BASE, "case.toml", &o).unwrap_err();
    assert_eq!(e.file, "command line");
    assert!(e.key.starts_with("plate.elements"), "{e}");
    // A support point that is a node on 4 x 4 but not on 3 x 3.
    let src = BASE.replacen("kind = \"hinged\"\nedge = \"x0\"", "kind = \"pinned\"\npoint = [0.075, 0.0]", 1);
    Scenario::parse(&src, "case.toml").unwrap();
    let o = lamina::scenario::Overrides { elements: Some((3, 3)), ..Default::default() };
    let e = Scenario::parse_with(&src, "case.toml", &o).unwrap_err();
    check(&e, 13, "support[0].point", "no node at");
}

#[test]
fn the_command_exits_non_zero_with_a_one_line_reason() {
    let dir = std::env::temp_dir().join(format!("lamina-bad-input-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.toml");
    std::fs::write(&path, BASE.replacen("poisson_ratio = 0.3", "poisson_ratio = 0.7", 1)).unwrap();
    for sub in ["check", "run"] {
        let out = Command::new(env!("CARGO_BIN_EXE_lamina")).arg(sub).arg(&path).output().unwrap();
        assert!(!out.status.success());
        let err = String::from_utf8(out.stderr).unwrap();
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains("bad.toml:8: material.poisson_ratio:"), "{err}");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_lamina")).args(["check", "/nonexistent/file.toml"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8(out.stderr).unwrap().contains("cannot read"));
    std::fs::remove_dir_all(&dir).ok();
}
