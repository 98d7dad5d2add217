//! Ctrl-C (SIGINT) on a running `lamina run`: the run stops like a diverging
//! one — exit status 130, a one-line message, `summary.json` with status
//! `"interrupted"`, and the outputs complete up to the last output step.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

#[path = "../../tests/common/mod.rs"]
mod common;
use common::check_dynamic_outputs;

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("lamina-int-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn sigint(child: &Child) {
    let ok = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap().success();
    assert!(ok, "kill -INT");
}

/// Wait for the child to end (at most a minute), killing it if it does not.
fn finish(mut child: Child) -> (Option<i32>, String) {
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut err = String::new();
            std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
            return (status.code(), err);
        }
        if Instant::now() > deadline {
            child.kill().ok();
            panic!("lamina did not stop within a minute of SIGINT");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn lines(path: &Path) -> usize {
    std::fs::read_to_string(path).map(|s| s.lines().count()).unwrap_or(0)
}

/// Send SIGINT to the run writing into `res` once a few output steps are on
/// disk, and wait for it to end.
fn interrupt_after_outputs(child: Child, res: &Path) -> (Option<i32>, String) {
    let deadline = Instant::now() + Duration::from_secs(60);
    while lines(&res.join("sensors.csv")) < 4 {
        assert!(Instant::now() < deadline, "no outputs after a minute");
        std::thread::sleep(Duration::from_millis(5));
    }
    sigint(&child);
    finish(child)
}

#[test]
fn ctrl_c_stops_a_dynamic_run_with_valid_outputs() {
    // B1 (25 x 25, VTK and plots on) for 100 s: far longer than the test.
    let dir = temp_dir("dynamic");
    let child = Command::new(env!("CARGO_BIN_EXE_lamina"))
        .args(["run", "--t-end", "100"])
        .current_dir(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let res = dir.join("out/b1");
    let (code, err) = interrupt_after_outputs(child, &res);
    assert_eq!(code, Some(130), "{err}");
    // One line says what happened (progress lines come every 5 s at most).
    let last = err.lines().last().unwrap_or("");
    assert!(last.starts_with("interrupted: stopped at t = "), "{err}");
    assert!(last.contains("lamina run --resume out/b1"), "says how to go on: {err}");
    assert!(res.join("checkpoint.json").exists(), "the first Ctrl-C leaves a checkpoint");
    assert_eq!(err.matches("interrupted").count(), 1, "{err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(res.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "interrupted", "{summary}");
    assert_eq!(summary["analysis"], "dynamic");
    let t = summary["t"].as_f64().unwrap();
    assert!(t > 0.0 && t < 100.0, "{t}");
    let header = "t,corner.x,corner.y,corner.z,edge_mid.x,edge_mid.y,edge_mid.z";
    let n = check_dynamic_outputs(&res, &summary, header, true);
    assert!(n >= 3, "{n}");
    // The plots of what was computed are there too.
    for png in ["sensors.png", "energy.png"] {
        assert_eq!(&std::fs::read(res.join(png)).unwrap()[1..4], b"PNG", "{png}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Every file of a dynamic run's outputs that must be the same, with its bytes.
fn outputs(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".csv") || n.ends_with(".vtu") || n.ends_with(".pvd"))
        .map(|n| (n.clone(), std::fs::read(dir.join(&n)).unwrap()))
        .collect();
    files.sort();
    files
}

#[test]
fn ctrl_c_without_checkpoints_resumes_to_the_same_bits() {
    // B1 as it comes (no output.checkpoint_every): interrupted by Ctrl-C,
    // then `--resume`, it writes the same files as a run never stopped.
    let dir = temp_dir("resume");
    let lamina = || {
        let mut c = Command::new(env!("CARGO_BIN_EXE_lamina"));
        c.current_dir(&dir).stdout(Stdio::null()).stderr(Stdio::piped());
        c
    };
    let whole = lamina().args(["run", "--t-end", "0.6", "--out", "whole"]).output().unwrap();
    assert!(whole.status.success(), "{}", String::from_utf8_lossy(&whole.stderr));
    let child = lamina().args(["run", "--t-end", "0.6", "--out", "parts"]).spawn().unwrap();
    let parts = dir.join("parts");
    let (code, err) = interrupt_after_outputs(child, &parts);
    assert_eq!(code, Some(130), "interrupted before the end: {err}");
    let ck: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(parts.join("checkpoint.json")).unwrap()).unwrap();
    let t_ck = ck["integrator"]["Verlet"]["t"].as_f64().unwrap();
    assert!(t_ck > 0.0 && t_ck < 0.6, "{t_ck}");
    let resumed = lamina().args(["run", "--resume", "parts"]).output().unwrap();
    assert!(resumed.status.success(), "{}", String::from_utf8_lossy(&resumed.stderr));
    let (a, b) = (outputs(&dir.join("whole")), outputs(&parts));
    assert_eq!(a.iter().map(|f| &f.0).collect::<Vec<_>>(), b.iter().map(|f| &f.0).collect::<Vec<_>>());
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert!(x == y, "{name} differs after Ctrl-C at t = {t_ck} and --resume");
    }
    // A finished run has nothing left to resume.
    let again = lamina().args(["run", "--resume", "parts"]).output().unwrap();
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(!again.status.success() && err.lines().count() == 1 && err.contains("complete"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn ctrl_c_stops_a_static_run_at_once_with_a_summary() {
    // S1 on 30 x 30 elements in 200 load steps: a minute or so of work,
    // without a step hook to stop at; the run ends at once.
    let dir = temp_dir("static");
    let s1 = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/s1.toml");
    let src = std::fs::read_to_string(s1).unwrap().replace("load_steps = 1", "load_steps = 200");
    assert!(src.contains("load_steps = 200"));
    std::fs::write(dir.join("s1.toml"), src).unwrap();
    // A stale summary from an earlier run must not survive.
    std::fs::create_dir_all(dir.join("res")).unwrap();
    std::fs::write(dir.join("res/summary.json"), "{\"status\": \"ok\"}").unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_lamina"))
        .args(["run", "s1.toml", "--elements", "30,30", "--out", "res"])
        .current_dir(&dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The model's description is printed just before the solve starts.
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut first).unwrap();
    assert!(first.contains("static analysis"), "{first}");
    std::thread::sleep(Duration::from_millis(300));
    sigint(&child);
    let (code, err) = finish(child);
    assert_eq!(code, Some(130), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("interrupted"), "{err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("res/summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "interrupted", "{summary}");
    assert_eq!(summary["analysis"], "static");
    assert_eq!(summary["elements"], serde_json::json!([30, 30]));
    std::fs::remove_dir_all(&dir).ok();
}
