//! A force added to a model through the library (`Model::add_producer`, a
//! `ForceProducer`) reaches statics, both integrators and modal analysis
//! as the scenario's own forces do: a spring-damper on the centre node of
//! S1 (simply supported square plate) written as a producer acts as the
//! scenario's `[[spring]]` between that point and a ground point far below
//! it, and in the linear range it stiffens the centre as a spring in
//! parallel with the plate's own flexibility.

use lamina::model::forces::{At, Entry, ForceProducer, Power};
use lamina::model::Model;
use lamina::scenario::Scenario;
use lamina::solver::dynamics::{Damping, DynamicOptions, DynamicStats, Energies, Observer, System};
use lamina::solver::modal::{self, ModalOptions};
use lamina::solver::statics::{self, StaticOptions};
use lamina::solver::{generalized_alpha, verlet};

/// The spring's stiffness [N/m] (near the plate's own at its centre,
/// 1.6e6 N/m) and its damper [N s/m].
const K: f64 = 1.0e6;
const C: f64 = 1.0e3;
/// The distance of the scenario spring's ground point below the centre [m]:
/// its pull stays vertical to 1e-6 while the centre moves by microns (and
/// its length's round-off, 1e-16 m, stays far below the static residual).
const FAR: f64 = 1.0;

/// A spring `k` and damper `c` on one unknown `i`, about its reference
/// value `z0`: `f_i = -k (z_i - z0) - c zdot_i`.
#[derive(Debug)]
struct CoordinateSpring {
    i: usize,
    z0: f64,
    k: f64,
    c: f64,
}

impl ForceProducer for CoordinateSpring {
    fn add_force(&self, at: &At, out: &mut [f64], _work: &mut Vec<(usize, f64)>) -> Power {
        let (w, rate) = (at.z[self.i] - self.z0, at.zdot[self.i]);
        out[self.i] += -self.k * w - self.c * rate;
        Power { dissipated: self.c * rate * rate, applied: 0.0 }
    }

    fn coordinates(&self, _nf: usize) -> Vec<usize> {
        vec![self.i]
    }

    fn damping_entries(&self, _z: &[f64]) -> Vec<Entry> {
        vec![(self.i, self.i, self.c)]
    }

    fn potential(&self, z: &[f64]) -> f64 {
        0.5 * self.k * (z[self.i] - self.z0).powi(2)
    }
}

/// S1 (examples/s1.toml: 1 m square, 10 mm steel, hinged edges, 8 x 8
/// elements) with `load` in place of its pressure, `analysis` in place of
/// its static analysis, and the tables `extra`.
fn s1(load: &str, analysis: &str, extra: &str) -> Model {
    let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/s1.toml")).unwrap();
    let replaced = [("kind = \"pressure\"\nvalue = 10.0", load), ("kind = \"static\"\nload_steps = 1", analysis)];
    let src = replaced.iter().fold(src, |s, (from, to)| {
        assert!(s.contains(from), "examples/s1.toml has no `{from}`");
        s.replace(from, to)
    }) + "\n"
        + extra;
    Scenario::parse(&src, "s1-spring.toml").unwrap_or_else(|e| panic!("{e}")).build_model()
}

/// The scenario's spring-damper from the centre to a ground point `FAR`
/// below it.
fn scenario_spring() -> String {
    format!(
        "[[spring]]\nname = \"centre\"\na = {{ plate = \"plate\", point = [0.5, 0.5] }}\nat = [0.5, 0.5, {}]\n\
         stiffness = {K:e}\ndamping = {C:e}",
        -FAR
    )
}

/// The unknown that is the centre node's `z` (node (4, 4) of the 8 x 8
/// mesh).
fn centre_z(model: &Model) -> usize {
    let system = lamina::model::System::new(model);
    let node = system.node(0, model.plates[0].mesh.node(4, 4));
    let r = &model.q_ref[node.start..node.start + 3];
    assert!((r[0] - 0.5).abs() < 1e-12 && (r[1] - 0.5).abs() < 1e-12, "node (4, 4) at {r:?}");
    system.unknown(node.start + 2).expect("the centre is free")
}

/// `model` with the producer spring-damper on the centre.
fn with_producer(model: Model) -> Model {
    with_spring(model, K)
}

/// `model` with a producer spring of stiffness `k` [N/m] (and the damper
/// `C`) on the centre.
fn with_spring(mut model: Model, k: f64) -> Model {
    let i = centre_z(&model);
    let z0 = model.reference().0[i];
    model.add_producer(Box::new(CoordinateSpring { i, z0, k, c: C }));
    model
}

const POINT: &str = "kind = \"point\"\npoint = [0.5, 0.5]\nforce = [0.0, 0.0, -10.0]";
const STATIC: &str = "kind = \"static\"";

/// The centre's static deflection in one load step, and the Newton
/// iterations it took.
fn centre_deflection(model: &Model) -> (f64, usize) {
    let opts = StaticOptions { load_steps: 1, ..Default::default() };
    let sol = statics::solve(model, &opts).unwrap_or_else(|e| panic!("{e}"));
    let last = sol.steps.last().expect("a load step");
    (last.x[centre_z(model)], last.iterations)
}

#[test]
fn a_producer_spring_stiffens_a_static_plate_as_a_spring_in_parallel() {
    let (free, _) = centre_deflection(&s1(POINT, STATIC, ""));
    let (sprung, iterations) = centre_deflection(&with_producer(s1(POINT, STATIC, "")));
    let (scenario, _) = centre_deflection(&s1(POINT, STATIC, &scenario_spring()));
    // Linear range (w / h = 4e-4): w = f P / (1 + f k), with the plate's
    // flexibility f = w_free / P at the centre.
    let expected = free / (1.0 + K * free / -10.0);
    let off = (sprung / expected - 1.0).abs();
    println!("centre: free {free:.6e} m, sprung {sprung:.6e} m, parallel springs {expected:.6e} m ({off:.1e}), {iterations} Newton iterations");
    assert!(free < -1e-6, "{free}");
    assert!(off < 1e-5, "sprung {sprung} against {expected}");
    assert!((sprung / scenario - 1.0).abs() < 1e-8, "producer {sprung} against the scenario spring {scenario}");
    // The producer's stiffness is in the Newton tangent: the linear problem
    // converges in a few corrections (on the plate's tangent alone each
    // would multiply the error by -k / k_plate = -0.63).
    assert!(iterations <= 4, "{iterations} Newton iterations");
}

/// The centre's displacement and the energies at every output.
#[derive(Default)]
struct Trace {
    w: Vec<f64>,
    energy: Vec<Energies>,
    i: usize,
}

impl<S> Observer<S> for Trace {
    fn output(&mut self, _t: f64, x: &[f64], _v: &[f64], e: &Energies) -> Result<(), String> {
        self.w.push(x[self.i]);
        self.energy.push(*e);
        Ok(())
    }
}

/// A 20 ms run from rest under a suddenly applied pressure of 10 Pa with
/// `verlet` (`dt = auto`) or generalized-alpha (`dt = 0.1 ms`).
fn vibrate(model: &Model, explicit: bool) -> (Trace, DynamicStats) {
    let mut sys = System::new(model, Damping::default()).unwrap_or_else(|e| panic!("{e}"));
    let n = model.n_system();
    let (mut x, mut v) = (vec![0.0; n], vec![0.0; n]);
    let mut trace = Trace { i: centre_z(model), ..Default::default() };
    let opts = DynamicOptions { t_end: 0.02, dt: (!explicit).then_some(1e-4), every: Some(1e-3), ..Default::default() };
    let stats = if explicit {
        verlet::integrate(&mut sys, &mut x, &mut v, &opts, &mut trace, None)
    } else {
        generalized_alpha::integrate(&mut sys, &mut x, &mut v, &opts, &mut trace, None)
    }
    .unwrap_or_else(|e| panic!("{e}"));
    (trace, stats)
}

#[test]
fn a_producer_spring_damper_acts_in_both_integrators_as_the_scenario_spring() {
    let pressure = "kind = \"pressure\"\nvalue = 10.0";
    let dynamic = "kind = \"dynamic\"\nt_end = 0.02";
    let producer = with_producer(s1(pressure, dynamic, ""));
    let scenario = s1(pressure, dynamic, &scenario_spring());
    for explicit in [true, false] {
        let ((a, _), (b, _)) = (vibrate(&producer, explicit), vibrate(&scenario, explicit));
        assert_eq!(a.w.len(), b.w.len());
        let size = b.w.iter().fold(0.0f64, |m, w| m.max(w.abs()));
        let off = a.w.iter().zip(&b.w).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
        let potential = b.energy.iter().fold(0.0f64, |m, e| m.max(e.potential.abs()));
        let off_potential =
            a.energy.iter().zip(&b.energy).map(|(p, q)| (p.potential - q.potential).abs()).fold(0.0, f64::max);
        let damped = a.energy.last().expect("outputs").dissipated;
        println!(
            "{}: centre up to {size:.3e} m, off by {off:.2e} m; potential up to {potential:.3e} J, off by {off_potential:.2e} J; damper took {damped:.3e} J",
            if explicit { "verlet" } else { "generalized-alpha" }
        );
        assert!(size > 1e-7, "the centre moved by {size} m");
        assert!(off < 1e-6 * size, "centre off by {off} m of {size} m");
        assert!(off_potential < 1e-6 * potential, "potential off by {off_potential} J of {potential} J");
        // The damper's work is counted, as the scenario damper's is.
        let reference = b.energy.last().expect("outputs").dissipated;
        assert!(
            damped > 1e-3 * potential && (damped / reference - 1.0).abs() < 1e-5,
            "{damped} J against {reference} J"
        );
    }
}

#[test]
fn a_stiff_producer_spring_is_in_the_implicit_iteration_matrix() {
    // 1e10 N/m, some 50 times the centre's share of the iteration matrix
    // M / (beta h^2) at h = 0.1 ms: Newton on a matrix without the spring
    // would multiply the error by about -50 a correction and diverge.
    let pressure = "kind = \"pressure\"\nvalue = 10.0";
    let dynamic = "kind = \"dynamic\"\nt_end = 0.02";
    let (free, _) = vibrate(&s1(pressure, dynamic, ""), false);
    let (held, stats) = vibrate(&with_spring(s1(pressure, dynamic, ""), 1.0e10), false);
    let per_step = stats.newton_iterations as f64 / stats.steps as f64;
    let (moved, bare) = [&held, &free].map(|t| t.w.iter().fold(0.0f64, |m, w| m.max(w.abs()))).into();
    println!(
        "stiff spring: {per_step:.2} Newton iterations a step; the centre moves {moved:.3e} m, {bare:.3e} m without it"
    );
    assert!(per_step <= 3.0, "{per_step} Newton iterations a step");
    // The spring all but holds the centre: its share of the plate's
    // stiffness there, k_plate / k = 1.6e-4, bounds what is left.
    assert!(moved < 1e-3 * bare, "{moved} m against {bare} m");
}

#[test]
fn a_producer_spring_enters_the_modal_stiffness() {
    let opts = ModalOptions { modes: 4, ..Default::default() };
    let free = s1(POINT, "kind = \"modal\"", "");
    let frequencies = |model: &Model| {
        let (x, mu) = (vec![0.0; model.n_system()], vec![0.0; model.constraint_equations().0.len()]);
        modal::solve_system(model, &x, &mu, 0.0, &opts).unwrap_or_else(|e| panic!("{e}")).frequencies_hz
    };
    let (bare, sprung) = (frequencies(&free), frequencies(&with_producer(s1(POINT, "kind = \"modal\"", ""))));
    let scenario = frequencies(&s1(POINT, "kind = \"modal\"", &scenario_spring()));
    println!(
        "first frequencies: bare {:.4} Hz, with the producer {:.4} Hz, with the scenario spring {:.4} Hz",
        bare[0], sprung[0], scenario[0]
    );
    // The spring at the centre stiffens the first mode (its antinode).
    assert!(sprung[0] > 1.05 * bare[0], "{} Hz against {} Hz", sprung[0], bare[0]);
    for (p, s) in sprung.iter().zip(&scenario) {
        assert!((p / s - 1.0).abs() < 1e-6, "{p} Hz against {s} Hz");
    }
}
