//! Checkpoints and `lamina run --resume`: a run stopped after a checkpoint
//! and resumed from it gives the same outputs, to the bit, as a run never
//! stopped (Verlet with dt = auto through rollbacks and step changes, and
//! generalized-alpha with its reused factorizations).

use lamina::run::{resume, run, Progress, RunOptions};
use lamina::scenario::{builtin, Overrides, Scenario};
use std::path::{Path, PathBuf};

/// Stops the run at the first step at or after `at` [s].
struct StopAt(f64);

impl Progress for StopAt {
    fn update(&mut self, t: f64, _steps: usize) -> bool {
        t < self.0
    }
}

/// Runs to the end.
struct Never;

impl Progress for Never {}

/// Verlet: B2 with von Karman, whose step controller rejects steps and
/// changes the step from t = 0.2 s on, before and after the checkpoint kept
/// (t = 0.25 s); generalized-alpha: B1.
fn scenario(dir: &Path, integrator: &str) -> Scenario {
    let verlet = integrator == "verlet";
    let src = builtin(if verlet { "b2" } else { "b1" })
        .unwrap()
        .replace("plots = true", "plots = false")
        .replace("[output]\n", "[output]\ncheckpoint_every = 0.05\n");
    let o = Overrides {
        formulation: verlet.then(|| "local-von-karman".into()),
        elements: Some((6, 6)),
        t_end: Some(0.3),
        integrator: Some(integrator.into()),
        dt: (integrator == "generalized-alpha").then_some(2e-3),
        out: Some(dir.to_path_buf()),
    };
    Scenario::parse_with(&src, "b1", &o).unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("lamina-resume-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn a_resumed_run_equals_an_uninterrupted_one() {
    for integrator in ["verlet", "generalized-alpha"] {
        let (a, b) = (scratch(&format!("{integrator}-a")), scratch(&format!("{integrator}-b")));
        let whole = run(&scenario(&a, integrator), &RunOptions::default(), &mut Never).unwrap();
        // Stopped between two checkpoints: the one before stays.
        let stop = if integrator == "verlet" { 0.27 } else { 0.17 };
        let stopped = run(&scenario(&b, integrator), &RunOptions::default(), &mut StopAt(stop));
        assert!(stopped.is_err(), "{integrator}: the run should have stopped");
        let ck: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(b.join("checkpoint.json")).unwrap()).unwrap();
        let (_, state) = ck["integrator"].as_object().unwrap().iter().next().unwrap();
        let t_ck = state["t"].as_f64().unwrap();
        assert!((stop - 0.03..stop).contains(&t_ck), "{integrator}: checkpoint at {t_ck}");
        let resumed = resume(&b, &RunOptions::default(), &mut Never).unwrap();
        assert_eq!(resumed.status, "ok");
        for file in ["energy.csv", "sensors.csv", "plate.pvd"] {
            let (x, y) =
                (std::fs::read_to_string(a.join(file)).unwrap(), std::fs::read_to_string(b.join(file)).unwrap());
            assert!(x == y, "{integrator}: {file} differs after resuming");
        }
        assert!(std::fs::read_to_string(a.join("sensors.csv")).unwrap().lines().count() > 10);
        assert_eq!(whole.sensors, resumed.sensors, "{integrator}");
        assert_eq!(whole.steps, resumed.steps, "{integrator}");
        assert_eq!(whole.newton_iterations, resumed.newton_iterations, "{integrator}");
        assert_eq!(whole.factorizations, resumed.factorizations, "{integrator}");
        assert_eq!(
            (whole.rejected_steps, whole.dt_min, whole.dt_max),
            (resumed.rejected_steps, resumed.dt_min, resumed.dt_max),
            "{integrator}"
        );
        if integrator == "verlet" {
            // The step changed before the checkpoint and after it.
            let h = state["h"].as_f64().unwrap();
            let (lo, hi) = (whole.dt_min.unwrap(), whole.dt_max.unwrap());
            assert!(whole.rejected_steps > Some(0) && h < hi && lo < h, "{h} in {lo} .. {hi}");
        }
        let (ea, eb) = (whole.energy.unwrap(), resumed.energy.unwrap());
        assert_eq!((ea.r#final, ea.max_abs_drift), (eb.r#final, eb.max_abs_drift), "{integrator}");
        for d in [a, b] {
            std::fs::remove_dir_all(d).ok();
        }
    }
}

#[test]
fn resuming_without_a_checkpoint_says_so() {
    let d = scratch("none");
    std::fs::create_dir_all(&d).unwrap();
    let e = resume(&d, &RunOptions::default(), &mut Never).unwrap_err().to_string();
    assert!(e.contains("checkpoint.json"), "{e}");
    std::fs::remove_dir_all(d).ok();
}
