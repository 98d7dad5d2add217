//! The scenario text and the output columns the tests share. Numbers are
//! passed as TOML text, so that a test can still replace them in the file.

use crate::common;
use std::path::{Path, PathBuf};

/// A fresh scratch directory for the case `name`.
pub fn out_dir(name: &str) -> PathBuf {
    common::out_dir("mb", name)
}

/// Gravity along -Z: a file of bodies alone starts with it (no [plate], no
/// [material]).
pub const GRAVITY: &str = r#"[[load]]
kind = "gravity"
acceleration = [0.0, 0.0, -9.81]
"#;

/// B1's plate (BENCHMARKS.md: 0.3 m square, h = 0.01 m) on `n x n`
/// elements, and its material.
pub fn b1_plate(n: usize) -> String {
    format!(
        r#"[plate]
size = [0.3, 0.3]
thickness = 0.01
elements = [{n}, {n}]

[material]
youngs_modulus = 1.0e5
poisson_ratio = 0.3
density = 7810.0
"#
    )
}

/// A soft strip 0.2 x 0.1 m (h = 2 mm) on 2 x 1 elements, and its material.
pub const SOFT_STRIP: &str = r#"[plate]
size = [0.2, 0.1]
thickness = 0.002
elements = [2, 1]

[material]
youngs_modulus = 1.0e6
poisson_ratio = 0.3
density = 1000.0
"#;

/// The edge x0 hinged by a support.
pub const HINGED_X0: &str = "[[support]]\nkind = \"hinged\"\nedge = \"x0\"\n";

/// The edge x0 hinged by a hinge joint to the ground.
pub const HINGE_JOINT_X0: &str =
    "[[joint]]\nname = \"hinge\"\nkind = \"hinge\"\na = { plate = \"plate\", edge = \"x0\" }\n";

/// A spherical joint `pivot` holding the body `bob` at the origin.
pub const PIVOT: &str =
    "[[joint]]\nname = \"pivot\"\nkind = \"spherical\"\na = { body = \"bob\" }\nat = [0.0, 0.0, 0.0]\n";

/// A dynamic analysis with `integrator` to `t_end` in steps of `dt`, the
/// outputs written to `OUT` every `every`.
pub fn dynamic(integrator: &str, t_end: &str, dt: &str, every: &str) -> String {
    format!(
        r#"[analysis]
kind = "dynamic"
integrator = "{integrator}"
t_end = {t_end}
dt = {dt}

[output]
dir = "OUT"
every = {every}
"#
    )
}

/// A modal analysis with `settings` (at least `modes = N`), the outputs
/// written to `OUT`.
pub fn modal(settings: &str) -> String {
    format!("[analysis]\nkind = \"modal\"\n{settings}\n\n[output]\ndir = \"OUT\"\n")
}

/// A wheel (I = 0.02 kg m^2 about Z) at `(x, 0, 0)` on a revolute about Z
/// with a torsion spring of 2 N m/rad; `spin` is more of the body's table.
pub fn wheel(x: &str, spin: &str) -> String {
    format!(
        r#"[[body]]
name = "wheel"
mass = 1.0
inertia = [0.011, 0.012, 0.02]
position = [{x}, 0.0, 0.0]
{spin}
[[joint]]
name = "axle"
kind = "revolute"
a = {{ body = "wheel" }}
at = [{x}, 0.0, 0.0]
axis = [0.0, 0.0, 1.0]
stiffness = 2.0
"#
    )
}

/// A pendulum file with `joint` as its joint table (line 1 of the table is
/// the `[[joint]]` header).
pub fn pendulum_with(joint: &str) -> String {
    format!(
        r#"{GRAVITY}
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

/// The shipped scenario `name` (`examples/{name}.toml`) writing to `OUT`
/// without VTK and plots.
pub fn quiet_builtin(name: &str) -> String {
    lamina::scenario::builtin(name)
        .expect("built in")
        .replace(&format!("dir = \"out/{name}\""), "dir = \"OUT\"")
        .replace("vtk = true", "vtk = false")
        .replace("plots = true", "plots = false")
}

/// MB6 (`examples/mb6.toml`): a steel plate 0.5 x 0.2 m (h = 0.01 m) in
/// the XY plane, clamped at x0 to a body held by a fixed joint to the
/// ground, static, gravity -Z.
pub fn mb6_file(dir: &Path) -> String {
    lamina::scenario::builtin("mb6")
        .expect("built in")
        .replace("dir = \"out/mb6\"", &format!("dir = {:?}", dir.display().to_string()))
}

/// The header of `bodies.csv` for the one body `name`.
pub fn bodies_header(name: &str) -> String {
    ["t", "x", "y", "z", "qw", "qx", "qy", "qz", "wx", "wy", "wz"]
        .iter()
        .enumerate()
        .map(|(i, k)| if i == 0 { k.to_string() } else { format!("{name}.{k}") })
        .collect::<Vec<_>>()
        .join(",")
}

/// The header of `joints.csv` for joints without and with an angle.
pub fn joint_header(plain: &[&str], turning: &[&str]) -> String {
    let mut h = vec!["t".to_string()];
    for n in plain {
        h.extend(["fx", "fy", "fz", "mx", "my", "mz"].iter().map(|k| format!("{n}.{k}")));
    }
    for n in turning {
        h.extend(["fx", "fy", "fz", "mx", "my", "mz", "angle", "rate", "spring"].iter().map(|k| format!("{n}.{k}")));
    }
    h.join(",")
}

/// The summary's largest linear and angular momentum drifts.
pub fn momentum_drifts(summary: &serde_json::Value) -> (f64, f64) {
    let mom = &summary["momentum"];
    (mom["max_linear_drift"].as_f64().expect("linear"), mom["max_angular_drift"].as_f64().expect("angular"))
}

/// The summary's natural frequencies [Hz].
pub fn frequencies(summary: &serde_json::Value) -> Vec<f64> {
    summary["frequencies_hz"].as_array().expect("f").iter().map(|v| v.as_f64().expect("f")).collect()
}
