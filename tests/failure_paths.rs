//! Every way a run can fail (issue 6): Newton failing after cut-backs
//! (static and implicit dynamic), a state that turns non-finite (explicit,
//! step far too large) and an energy blow-up (explicit, step a little too
//! large). Each stops with a reason that says what happened, writes
//! `summary.json` with the failure as its status, and leaves the outputs
//! written so far valid and complete up to the last good output step.

use lamina::run::{run, RunOptions, Silent};
use lamina::scenario::Scenario;
use std::path::{Path, PathBuf};

mod common;
use common::check_dynamic_outputs;

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("lamina-fail-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A 0.3 x 0.2 m plate hinged at `x0`, with `analysis` and `load` blocks,
/// output every step into `dir` with VTK.
fn scenario(dir: &Path, elements: &str, load: &str, analysis: &str) -> String {
    format!(
        r#"[plate]
size = [0.3, 0.2]
thickness = 0.01
elements = {elements}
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
{load}
[analysis]
{analysis}
[[sensor]]
name = "tip"
point = [0.3, 0.1]
[output]
dir = "{}"
vtk = true
"#,
        dir.display()
    )
}

/// Run `src`, expect a failure, and return its message and the summary.
fn failing(src: &str, dir: &Path) -> (String, serde_json::Value) {
    let s = Scenario::parse(src, "case.toml").unwrap();
    let err = run(&s, &RunOptions::default(), &mut Silent).expect_err("the run must fail").to_string();
    assert!(!err.is_empty() && !err.contains('\n'), "one line: {err}");
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json is written on failure");
    let summary: serde_json::Value = serde_json::from_str(&text).expect("summary.json is valid JSON");
    assert_eq!(summary["status"].as_str().unwrap(), format!("error: {err}"), "{summary}");
    (err, summary)
}

#[test]
fn static_newton_failure_after_cut_backs() {
    // A point force far beyond what the coarse von Kármán model can follow:
    // the increments are halved until they are too small, then the solve
    // gives up and says where.
    let dir = temp_dir("static");
    let load = "kind = \"point\"\npoint = [0.3, 0.1]\nforce = [0.0, 0.0, -1.0e4]";
    let src = scenario(&dir, "[3, 2]", load, "kind = \"static\"\nload_steps = 4")
        .replace("kind = \"hinged\"", "kind = \"clamped\"");
    let (err, summary) = failing(&src, &dir);
    assert!(err.contains("did not converge at load factor") && err.contains("cut-backs"), "{err}");
    assert_eq!(summary["analysis"], "static");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_failed_static_run_keeps_its_converged_load_steps() {
    // The force of the test above in 400 steps: the first ones converge, a
    // later one does not. The summary keeps the converged steps, each with
    // its sensors, up to the last converged factor the message names.
    let dir = temp_dir("static-partial");
    let load = "kind = \"point\"\npoint = [0.3, 0.1]\nforce = [0.0, 0.0, -1.0e4]";
    let src = scenario(&dir, "[3, 2]", load, "kind = \"static\"\nload_steps = 400")
        .replace("kind = \"hinged\"", "kind = \"clamped\"");
    let (err, summary) = failing(&src, &dir);
    let last: f64 = err.split("last converged ").nth(1).and_then(|r| r.split(')').next()).unwrap().parse().unwrap();
    let steps = summary["load_steps"].as_array().expect("load_steps kept on failure");
    assert!(!steps.is_empty(), "{err}: some steps converge");
    for (k, s) in steps.iter().enumerate() {
        let f = s["factor"].as_f64().unwrap();
        assert!((f - (k + 1) as f64 / 400.0).abs() < 1e-12, "step {k}: factor {f}");
        let w = s["sensors"]["tip"]["displacement"][2].as_f64().unwrap();
        assert!(w.is_finite() && w < 0.0, "step {k}: the tip moves down, w = {w}");
    }
    let f_last = steps.last().unwrap()["factor"].as_f64().unwrap();
    assert!(f_last <= last + 1e-9 && last - f_last < 1.0 / 400.0, "last reported {f_last}, last converged {last}");
    assert_eq!(summary["sensors"], steps.last().unwrap()["sensors"], "the summary's sensors are the last step's");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn implicit_newton_failure_after_cut_backs() {
    // The same kind of force, ten times larger, with generalized-alpha:
    // the first step fails even halved ten times. Which step of a milder
    // case fails first depends on the rounding of every solve (it moved
    // when the factorization order and the tangents changed), so the case
    // fails at once, and what was written (the initial state) must be
    // complete and the summary must say why.
    let dir = temp_dir("implicit");
    let load = "kind = \"point\"\npoint = [0.3, 0.1]\nforce = [0.0, 0.0, -1.0e5]";
    let analysis = "kind = \"dynamic\"\nintegrator = \"generalized-alpha\"\nt_end = 1.0\ndt = 0.02";
    let (err, summary) = failing(&scenario(&dir, "[2, 1]", load, analysis), &dir);
    assert!(err.contains("did not converge, even with the step halved"), "{err}");
    let n = check_dynamic_outputs(&dir, &summary, "t,tip.x,tip.y,tip.z", true);
    assert!(n >= 1, "the initial state was written: {n}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn non_finite_state_with_a_far_too_large_explicit_step() {
    // Ten times the stable step and outputs far apart: the forces overflow
    // between two outputs.
    let dir = temp_dir("nan");
    let load = "kind = \"gravity\"\nacceleration = [0.0, 0.0, -9.81]";
    let analysis = "kind = \"dynamic\"\nintegrator = \"verlet\"\nt_end = 20.0\ndt = 0.01";
    let src = scenario(&dir, "[3, 2]", load, analysis) + "every = 10.0\n";
    let (err, summary) = failing(&src, &dir);
    assert!(err.contains("diverged") && err.contains("not finite"), "{err}");
    assert_eq!(check_dynamic_outputs(&dir, &summary, "t,tip.x,tip.y,tip.z", true), 1);
    // The energy summary holds numbers, not NaN turned into null.
    for key in ["initial", "final", "max_abs_drift"] {
        assert!(summary["energy"][key].is_f64(), "{summary}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn energy_blow_up_with_a_slightly_too_large_explicit_step() {
    // A step a little over the stability limit: the state stays finite for
    // a while but the energy grows out of nothing; the run stops at the
    // first output where the balance has gained more than the energy there.
    let dir = temp_dir("energy");
    let load = "kind = \"gravity\"\nacceleration = [0.0, 0.0, -9.81]";
    let analysis = "kind = \"dynamic\"\nintegrator = \"verlet\"\nt_end = 2.0\ndt = 0.005";
    let (err, summary) = failing(&scenario(&dir, "[3, 2]", load, analysis), &dir);
    assert!(err.contains("diverged") && err.contains("energy"), "{err}");
    let n = check_dynamic_outputs(&dir, &summary, "t,tip.x,tip.y,tip.z", true);
    assert!(n >= 3, "steps before the blow-up were written: {n}");
    for key in ["initial", "final", "max_abs_drift"] {
        assert!(summary["energy"][key].as_f64().is_some_and(f64::is_finite), "{summary}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_huge_explicit_step_is_caught_even_when_the_state_stays_finite() {
    // dt = t_end / 2: two steps, both finite, the energy up by 1e10 J.
    // Before issue 6 this ended with "ok".
    let dir = temp_dir("huge");
    let load = "kind = \"gravity\"\nacceleration = [0.0, 0.0, -9.81]";
    let analysis = "kind = \"dynamic\"\nintegrator = \"verlet\"\nt_end = 2.0\ndt = 1.0";
    let (err, summary) = failing(&scenario(&dir, "[3, 2]", load, analysis), &dir);
    assert!(err.contains("diverged") && err.contains("energy"), "{err}");
    assert_eq!(check_dynamic_outputs(&dir, &summary, "t,tip.x,tip.y,tip.z", true), 1);
    std::fs::remove_dir_all(&dir).ok();
}
