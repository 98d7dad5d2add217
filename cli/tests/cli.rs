//! The command line as a user meets it: the default run, `check` and a
//! short run of every shipped example, and a failing run that says so in
//! `summary.json`.

use std::path::PathBuf;
use std::process::Command;

fn lamina() -> Command {
    Command::new(env!("CARGO_BIN_EXE_lamina"))
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("lamina-cli-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn the_default_run_is_b1_and_writes_every_output() {
    // B1 as shipped, shortened to 20 ms of simulated time.
    let dir = temp_dir("default");
    let out = lamina().args(["run", "--t-end", "0.02"]).current_dir(&dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("dynamic analysis, formulation local-cauchy, 25 x 25 elements"), "{text}");
    assert!(text.contains("sensor corner:"), "{text}");
    let res = dir.join("out/b1");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(res.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "ok");
    assert_eq!(summary["analysis"], "dynamic");
    assert_eq!(summary["elements"], serde_json::json!([25, 25]));
    assert_eq!(summary["coordinates"], 8112 - 26 * 6);
    assert!(summary["steps"].as_u64().unwrap() > 0);
    assert!(summary["dt"].as_f64().unwrap() > 0.0);
    for key in ["initial", "final", "max_abs_drift"] {
        assert!(summary["energy"][key].is_f64(), "{key}");
    }
    // The corner has started to fall: z < 0 after 20 ms (free fall: -2 mm).
    let z = summary["sensors"]["corner"]["position"][2].as_f64().unwrap();
    assert!(z < -1e-3 && z > -3e-3, "{z}");
    let sensors = std::fs::read_to_string(res.join("sensors.csv")).unwrap();
    assert_eq!(sensors.lines().next().unwrap(), "t,corner.x,corner.y,corner.z,edge_mid.x,edge_mid.y,edge_mid.z");
    let energy = std::fs::read_to_string(res.join("energy.csv")).unwrap();
    assert_eq!(energy.lines().next().unwrap(), "t,kinetic,elastic,potential,total,dissipated");
    // Output every 0.01 s: t = 0, 0.01, 0.02.
    assert_eq!(energy.lines().count(), 1 + 3);
    for f in ["plate.pvd", "plate_000000.vtu", "plate_000002.vtu", "sensors.png", "energy.png", "plate.png"] {
        assert!(res.join(f).exists(), "{f} missing");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn every_example_passes_check() {
    let examples = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples");
    let mut n = 0;
    for entry in std::fs::read_dir(examples).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let out = lamina().arg("check").arg(&path).output().unwrap();
            assert!(out.status.success(), "{}: {}", path.display(), String::from_utf8_lossy(&out.stderr));
            assert!(String::from_utf8(out.stdout).unwrap().contains("coordinates"));
            n += 1;
        }
    }
    assert!(n >= 6);
}

#[test]
fn every_example_runs() {
    // Each shipped scenario as a user runs it, dynamic ones shortened to
    // 5 ms of simulated time, without VTK and plots (their writers have
    // tests of their own): it ends with status ok.
    let examples = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples");
    let dir = temp_dir("examples");
    let mut names = Vec::new();
    for entry in std::fs::read_dir(examples).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let name = path.file_stem().unwrap().to_string_lossy().to_string();
        let src = std::fs::read_to_string(&path).unwrap();
        let scenario = lamina::scenario::Scenario::parse(&src, &name).unwrap_or_else(|e| panic!("{e}"));
        let mut cmd = lamina();
        cmd.arg("run").arg(&path).arg("--out").arg(dir.join(&name));
        cmd.args(["--set", "output.vtk=false", "--set", "output.plots=false"]);
        if matches!(scenario.analysis, lamina::scenario::Analysis::Dynamic { .. }) {
            cmd.args(["--t-end", "0.005"]);
        }
        let out = cmd.current_dir(&dir).output().unwrap();
        assert!(out.status.success(), "{name}: {}", String::from_utf8_lossy(&out.stderr));
        let text = std::fs::read_to_string(dir.join(&name).join("summary.json")).unwrap();
        let summary: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(summary["status"], "ok", "{name}: {summary}");
        names.push(name);
    }
    names.sort();
    println!("ran {}", names.join(", "));
    assert!(names.len() >= 17, "{names:?}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn overrides_change_the_run() {
    let dir = temp_dir("overrides");
    let s1 = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/s1.toml");
    let out =
        lamina().arg("run").arg(&s1).args(["--elements", "4,4", "--out", "mine"]).current_dir(&dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("mine/summary.json")).unwrap()).unwrap();
    assert_eq!(summary["elements"], serde_json::json!([4, 4]));
    let bad = lamina().arg("run").arg(&s1).args(["--elements", "4"]).current_dir(&dir).output().unwrap();
    assert!(!bad.status.success());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_failing_solve_leaves_a_summary_that_says_so() {
    // Only one pinned corner: the plate can still turn rigidly, the tangent
    // is singular, Newton cannot converge, and the run must say so rather
    // than report a result.
    let dir = temp_dir("failing");
    let src = r#"
[plate]
size = [1.0, 1.0]
thickness = 0.01
elements = [2, 2]
[material]
youngs_modulus = 2.0e11
poisson_ratio = 0.3
density = 7850.0
[[support]]
kind = "pinned"
point = [0.0, 0.0]
[[load]]
kind = "pressure"
value = 10.0
[analysis]
kind = "static"
load_steps = 1
[output]
dir = "res"
"#;
    std::fs::write(dir.join("free.toml"), src).unwrap();
    // A stale "ok" summary from an earlier run must not survive.
    std::fs::create_dir_all(dir.join("res")).unwrap();
    std::fs::write(dir.join("res/summary.json"), "{\"status\": \"ok\"}").unwrap();
    let out = lamina().args(["run", "free.toml"]).current_dir(&dir).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("did not converge") || err.contains("factorized"), "{err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("res/summary.json")).unwrap()).unwrap();
    assert!(summary["status"].as_str().unwrap().starts_with("error"), "{summary}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_run_resumes_from_its_directory() {
    let dir = temp_dir("resume");
    let b1 = std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/b1.toml")).unwrap();
    let src = b1.replace("[output]\n", "[output]\ncheckpoint_every = 0.02\n").replace("plots = true", "plots = false");
    std::fs::write(dir.join("case.toml"), src).unwrap();
    let args = ["--elements", "4,4", "--t-end", "0.05", "--out", "res"];
    let out = lamina().arg("run").arg("case.toml").args(args).current_dir(&dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let whole = std::fs::read_to_string(dir.join("res/sensors.csv")).unwrap();
    // As if the process had been killed before it finished: no summary.
    std::fs::remove_file(dir.join("res/summary.json")).unwrap();
    let out = lamina().args(["run", "--resume", "res"]).current_dir(&dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("resuming from t = 0.03"));
    assert_eq!(std::fs::read_to_string(dir.join("res/sensors.csv")).unwrap(), whole);
    // A scenario and --resume together is a usage error.
    let bad = lamina().args(["run", "case.toml", "--resume", "res"]).current_dir(&dir).output().unwrap();
    assert!(!bad.status.success());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_small_strain_formulation_past_its_range_is_warned_about() {
    // B1 on 6 x 6 over 0.3 s: the soft membrane stretches by tens of percent
    // near the hinge (BENCHMARKS.md), far beyond the 2 % of the local models.
    let dir = temp_dir("range");
    let run = |formulation: &str| {
        let out_dir = format!("out-{formulation}");
        let args = ["run", "--elements", "6,6", "--t-end", "0.3", "--formulation", formulation, "--out", &out_dir];
        let out = lamina().args(args).current_dir(&dir).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join(&out_dir).join("summary.json")).unwrap()).unwrap();
        (String::from_utf8_lossy(&out.stderr).into_owned(), summary)
    };
    for formulation in ["local-cauchy", "local-von-karman"] {
        let (err, summary) = run(formulation);
        let strain = summary["max_membrane_strain"].as_f64().unwrap();
        assert!(strain > 0.1, "{formulation}: {strain}");
        let warnings = summary["warnings"].as_array().unwrap();
        assert!(!warnings.is_empty(), "{formulation}");
        let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("warning: ")).collect();
        assert_eq!(lines.len(), warnings.len(), "{err}");
        assert!(
            lines[0].contains(formulation) && lines[0].contains("\"continuum\"") && lines[0].contains("2 %"),
            "{err}"
        );
        assert!(lines[0].contains(&format!("{:.1} %", 100.0 * strain)), "the value of the summary: {err}");
    }
    let (err, summary) = run("continuum");
    assert!(summary["max_membrane_strain"].as_f64().unwrap() > 0.02);
    assert_eq!(summary["warnings"], serde_json::json!([]), "the continuum model is made for large strain");
    assert!(!err.contains("warning"), "{err}");
    // S1 (a small load): strain far below the range, no warning.
    let s1 = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/s1.toml");
    let out = lamina().args(["run", s1.to_str().unwrap(), "--out", "s1"]).current_dir(&dir).output().unwrap();
    assert!(out.status.success());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("s1/summary.json")).unwrap()).unwrap();
    assert!(summary["max_membrane_strain"].as_f64().unwrap() < 1e-3, "{summary}");
    assert_eq!(summary["warnings"], serde_json::json!([]));
    std::fs::remove_dir_all(&dir).ok();
}
