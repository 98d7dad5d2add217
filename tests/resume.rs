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
/// (t = 0.25 s); generalized-alpha: B1 at a fixed step, and
/// "generalized-alpha-auto": B1 with dt = auto, whose step changes all along.
fn scenario(dir: &Path, integrator: &str) -> Scenario {
    let verlet = integrator == "verlet";
    let auto = integrator == "generalized-alpha-auto";
    let mut src = builtin(if verlet { "b2" } else { "b1" })
        .unwrap()
        .replace("plots = true", "plots = false")
        .replace("[output]\n", "[output]\ncheckpoint_every = 0.05\n");
    if auto {
        src = src.replace("[analysis]\n", "[analysis]\ntolerance = 1e-6\n");
    }
    let o = Overrides {
        formulation: verlet.then(|| "local-von-karman".into()),
        elements: Some((6, 6)),
        t_end: Some(0.3),
        integrator: Some(if verlet { "verlet" } else { "generalized-alpha" }.into()),
        dt: (integrator == "generalized-alpha").then_some(2e-3),
        out: Some(dir.to_path_buf()),
        ..Default::default()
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
    // With periodic checkpoints or without: the stop writes its own, at the
    // step where the run stopped (between two output steps), for Verlet
    // while its controller is rejecting and changing steps.
    for (integrator, periodic) in [
        ("verlet", true),
        ("generalized-alpha", true),
        ("generalized-alpha-auto", true),
        ("verlet", false),
        ("generalized-alpha", false),
        ("generalized-alpha-auto", false),
    ] {
        let case = |dir: &Path| {
            let mut s = scenario(dir, integrator);
            if !periodic {
                s.output.checkpoint_every = None;
            }
            s
        };
        let (a, b) = (scratch(&format!("{integrator}-{periodic}-a")), scratch(&format!("{integrator}-{periodic}-b")));
        let whole = run(&case(&a), &RunOptions::default(), &mut Never).unwrap();
        let stop = if integrator == "verlet" { 0.2712 } else { 0.1734 };
        let stopped = run(&case(&b), &RunOptions::default(), &mut StopAt(stop));
        assert!(stopped.is_err(), "{integrator}: the run should have stopped");
        let ck: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(b.join("checkpoint.json")).unwrap()).unwrap();
        let (_, state) = ck["integrator"].as_object().unwrap().iter().next().unwrap();
        let t_ck = state["t"].as_f64().unwrap();
        assert!((stop..stop + 0.01).contains(&t_ck), "{integrator}: checkpoint at the stop, {t_ck}");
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
        if integrator != "generalized-alpha" {
            // The step changed before the checkpoint and after it.
            let h = if integrator == "verlet" { state["h"].as_f64() } else { state["controller"]["h"].as_f64() };
            let h = h.unwrap();
            let (lo, hi) = (whole.dt_min.unwrap(), whole.dt_max.unwrap());
            assert!(h < hi && lo < h, "{integrator}: {h} in {lo} .. {hi}");
            if integrator == "verlet" {
                assert!(whole.rejected_steps > Some(0));
            }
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
    // One line: where, what is missing (nothing was to be written), what to do.
    assert!(!e.contains('\n') && !e.contains("cannot write"), "{e}");
    assert!(e.contains(&d.display().to_string()) && e.contains("no checkpoint.json"), "{e}");
    assert!(e.contains("lamina run SCENARIO"), "{e}");
    std::fs::remove_dir_all(&d).ok();
    let e = resume(&d, &RunOptions::default(), &mut Never).unwrap_err().to_string();
    assert!(e.contains("no such directory") && !e.contains("cannot write"), "{e}");
}

#[test]
fn a_killed_run_resumes_from_its_last_checkpoint_without_the_later_vtk_steps() {
    // A run killed outright (no summary) after its last periodic checkpoint
    // at t = 0.25 s had written VTK steps up to 0.3 s, and a stray one: the
    // resumed run removes the steps after the checkpoint and writes them anew.
    let (a, b) = (scratch("killed-a"), scratch("killed-b"));
    let with_vtk = |dir: &Path| {
        let mut s = scenario(dir, "verlet");
        s.output.vtk = true;
        s
    };
    run(&with_vtk(&a), &RunOptions::default(), &mut Never).unwrap();
    run(&with_vtk(&b), &RunOptions::default(), &mut Never).unwrap();
    std::fs::remove_file(b.join("summary.json")).unwrap();
    std::fs::write(b.join("plate_000999.vtu"), "stray").unwrap();
    resume(&b, &RunOptions::default(), &mut Never).unwrap();
    assert!(!b.join("plate_000999.vtu").exists(), "a VTK step after the checkpoint is removed");
    assert_same(&a, &b, "verlet");
    let vtu = |d: &Path| {
        std::fs::read_dir(d)
            .unwrap()
            .filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "vtu"))
            .count()
    };
    assert_eq!(vtu(&a), vtu(&b));
    for d in [a, b] {
        std::fs::remove_dir_all(d).ok();
    }
}

/// The time series, the VTK collection and every VTK step in `a` and `b`
/// are the same, to the byte.
fn assert_same(a: &Path, b: &Path, what: &str) {
    let mut files: Vec<String> = ["energy.csv", "sensors.csv", "plate.pvd"].map(String::from).to_vec();
    for e in std::fs::read_dir(a).unwrap().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.ends_with(".vtu") {
            files.push(name);
        }
    }
    for file in files {
        let (x, y) = (std::fs::read(a.join(&file)), std::fs::read(b.join(&file)));
        assert!(x.is_ok() == y.is_ok() && x.ok() == y.ok(), "{what}: {file} differs after resuming");
    }
}
/// Records every step's `(t, steps)`.
struct Trace(Vec<(f64, usize)>);

impl Progress for Trace {
    fn update(&mut self, t: f64, steps: usize) -> bool {
        self.0.push((t, steps));
        true
    }
}

/// Stops at the first step whose count is `n`.
struct StopAtStep(usize);

impl Progress for StopAtStep {
    fn update(&mut self, _t: f64, steps: usize) -> bool {
        steps != self.0
    }
}

#[test]
fn a_run_stopped_just_before_a_rejected_step_resumes_to_the_same_bits() {
    // B2 von Karman (Verlet, dt = auto) rejects steps from t = 0.2 s on; a
    // rejection rolls back to the last kept state. Stopped one step before
    // the first rejection, the checkpoint must carry that kept state (not the
    // state at the stop) for the resumed run to roll back where the
    // uninterrupted one does.
    let plain = |dir: &Path| {
        let mut s = scenario(dir, "verlet");
        s.output.checkpoint_every = None;
        s
    };
    let (a, b) = (scratch("reject-a"), scratch("reject-b"));
    let mut trace = Trace(Vec::new());
    let whole = run(&plain(&a), &RunOptions::default(), &mut trace).unwrap();
    // A rollback shows as a step count that does not increase.
    let before = trace.0.windows(2).find(|w| w[1].1 <= w[0].1).map(|w| w[0].1).expect("a rejected step");
    assert!(whole.rejected_steps > Some(0));
    run(&plain(&b), &RunOptions::default(), &mut StopAtStep(before - 1)).unwrap_err();
    let resumed = resume(&b, &RunOptions::default(), &mut Never).unwrap();
    assert_same(&a, &b, "verlet");
    assert_eq!(
        (whole.steps, whole.rejected_steps, whole.dt_min, whole.dt_max),
        (resumed.steps, resumed.rejected_steps, resumed.dt_min, resumed.dt_max)
    );
    assert_eq!(whole.sensors, resumed.sensors);
    for d in [a, b] {
        std::fs::remove_dir_all(d).ok();
    }
}

#[test]
fn a_simulation_advanced_in_pieces_equals_one_run() {
    // Pieces ending at output times (every 0.01 s here) give the bits of
    // one run, in memory and on disk; a piece ending between two steps
    // lands on its target exactly.
    for integrator in ["verlet", "generalized-alpha", "generalized-alpha-auto"] {
        let (a, b) = (scratch(&format!("sim-{integrator}-a")), scratch(&format!("sim-{integrator}-b")));
        let whole = lamina::run::run_recorded(&scenario(&a, integrator), &RunOptions::default(), &mut Never);
        assert!(whole.error.is_none(), "{integrator}: {:?}", whole.error);
        let mut sim = lamina::run::Simulation::new(scenario(&b, integrator), RunOptions::default()).unwrap();
        for t in [0.05, 0.12, 0.12, 0.3] {
            sim.advance_to(t, &mut Never).unwrap();
            assert_eq!(sim.t(), t, "{integrator}: advanced to {t}");
            assert_eq!(sim.record().sensors.rows.last().unwrap()[0], t, "{integrator}: an output at {t}");
        }
        assert_eq!(sim.record(), &whole.record, "{integrator}: the pieces' results differ from one run's");
        assert_eq!(sim.summary().status, "ok");
        assert_eq!(sim.summary().sensors, whole.summary.sensors, "{integrator}");
        assert_eq!(sim.summary().steps, whole.summary.steps, "{integrator}");
        assert_same(&a, &b, integrator);
        let e = sim.advance_to(0.31, &mut Never).unwrap_err().to_string();
        assert!(e.contains("t_end"), "{e}");
        // A target between steps: the step across it is shortened.
        let mut odd = lamina::run::Simulation::new(scenario(&b, integrator), RunOptions::default()).unwrap();
        odd.advance_to(0.0123456, &mut Never).unwrap();
        assert_eq!(odd.t(), 0.0123456, "{integrator}");
        odd.advance_to(0.3, &mut Never).unwrap();
        let (z0, z1) = (whole.summary.sensors["corner"].position[2], odd.summary().sensors["corner"].position[2]);
        assert!((z0 - z1).abs() < 1e-4 * z0.abs().max(1e-3), "{integrator}: {z0} against {z1}");
        for d in [a, b] {
            std::fs::remove_dir_all(d).ok();
        }
    }
}
