//! Time integration (BENCHMARKS.md B1–B3; FORMULATION.md §5): energy
//! conservation, order of accuracy, agreement between formulations, damping.

use lamina::formulation::{Formulation, FormulationKind, NE};
use lamina::model::Model;
use lamina::run::read_sensors;
use lamina::scenario::{builtin, Analysis, Overrides, Scenario};
use lamina::solver::dynamics::{Damping, DynamicOptions, DynamicStats, Energies, Observer, System};
use lamina::solver::{generalized_alpha, verlet};

/// The first sensor's position and the energies at every output.
#[derive(Default)]
struct Trace {
    t: Vec<f64>,
    pos: Vec<[f64; 3]>,
    energy: Vec<Energies>,
}

/// Fills a [`Trace`] from the integrator's outputs.
struct Recorder<'a> {
    model: &'a Model,
    sensors: &'a [lamina::scenario::Sensor],
    trace: Trace,
}

impl<S> Observer<S> for Recorder<'_> {
    fn output(&mut self, t: f64, x: &[f64], _v: &[f64], e: &Energies) -> Result<(), String> {
        let r = read_sensors(self.model, self.sensors, &self.model.expand(x), &[]);
        self.trace.t.push(t);
        self.trace.pos.push(r.values().next().unwrap().position);
        self.trace.energy.push(*e);
        Ok(())
    }
}

struct Case {
    scenario: Scenario,
}

impl Case {
    fn new(name: &str, kind: FormulationKind, elements: (i64, i64), t_end: f64) -> Self {
        let o = Overrides {
            formulation: Some(kind.name().into()),
            elements: Some(elements),
            t_end: Some(t_end),
            ..Default::default()
        };
        Self { scenario: Scenario::parse_with(builtin(name).unwrap(), name, &o).unwrap() }
    }

    /// Integrate with `integrator` at step `dt` (None: auto), output every `every`.
    fn run(&self, integrator: &str, dt: Option<f64>, every: Option<f64>, rho_inf: f64) -> (DynamicStats, Trace) {
        self.run_with(integrator, dt, every, rho_inf, |_| {})
    }

    /// [`Case::run`] on the scenario's model changed by `change` first.
    fn run_with(
        &self,
        integrator: &str,
        dt: Option<f64>,
        every: Option<f64>,
        rho_inf: f64,
        change: impl FnOnce(&mut Model),
    ) -> (DynamicStats, Trace) {
        self.run_opts(integrator, DynamicOptions { dt, every, rho_inf, ..Default::default() }, change)
    }

    /// [`Case::run_with`] with all the options (`t_end` from the scenario).
    fn run_opts(
        &self,
        integrator: &str,
        opts: DynamicOptions,
        change: impl FnOnce(&mut Model),
    ) -> (DynamicStats, Trace) {
        let s = &self.scenario;
        let Analysis::Dynamic { t_end, .. } = s.analysis else { panic!("dynamic") };
        let mut model = s.build_model();
        change(&mut model);
        let damping = Damping { mass: s.damping_mass, stiffness: s.damping_stiffness };
        let mut sys = System::new(&model, damping).unwrap();
        let n = model.n_free();
        let (mut x, mut v) = (vec![0.0; n], vec![0.0; n]);
        model.dofs.restrict(&s.initial.model_coordinates(&model), &mut v);
        let opts = DynamicOptions { t_end, ..opts };
        let mut rec = Recorder { model: &model, sensors: &s.sensors, trace: Trace::default() };
        let stats = match integrator {
            "verlet" => verlet::integrate(&mut sys, &mut x, &mut v, &opts, &mut rec, None),
            _ => generalized_alpha::integrate(&mut sys, &mut x, &mut v, &opts, &mut rec, None),
        }
        .unwrap();
        (stats, rec.trace)
    }
}

fn exchanged(trace: &Trace) -> f64 {
    trace.energy.iter().map(|e| e.potential.abs()).fold(0.0, f64::max)
}

fn drift(trace: &Trace) -> Vec<f64> {
    let e0 = trace.energy[0].balance();
    trace.energy.iter().map(|e| e.balance() - e0).collect()
}

#[test]
fn verlet_conserves_energy_on_b1_without_a_trend() {
    // Bounded: the balance stays within 1e-3 of the energy exchanged between
    // gravity, motion and strain. No trend of its own: the error is the
    // integrator's (it falls as dt^2 when the step is halved); a force that
    // is not the exact gradient of the energy would leave a drift that does
    // not depend on dt.
    let case = Case::new("b1", FormulationKind::LocalCauchy, (6, 6), 0.5);
    let (auto, trace) = case.run("verlet", None, Some(0.005), 1.0);
    let ex = exchanged(&trace);
    let mut drifts = Vec::new();
    for dt in [auto.dt, auto.dt / 2.0] {
        let (stats, trace) = case.run("verlet", Some(dt), Some(0.005), 1.0);
        let d = drift(&trace).iter().fold(0.0f64, |m, v| m.max(v.abs()));
        println!(
            "B1 6x6 verlet dt {dt:.3e} s ({} steps): exchanged {ex:.3} J, largest drift {d:.3e} J ({:.2e} of it)",
            stats.steps,
            d / ex
        );
        assert!(d < 1e-3 * ex);
        drifts.push(d);
    }
    let ratio = drifts[0] / drifts[1];
    println!("drift ratio for half the step: {ratio:.2}");
    assert!((3.0..6.0).contains(&ratio), "drift ratio {ratio}");
}

#[test]
fn generalized_alpha_with_rho_1_has_energy_error_falling_as_dt_squared() {
    let case = Case::new("b1", FormulationKind::LocalCauchy, (4, 4), 0.2);
    let mut errs = Vec::new();
    for dt in [4e-3, 2e-3, 1e-3] {
        let (stats, trace) = case.run("generalized-alpha", Some(dt), Some(0.02), 1.0);
        let e = stats.max_abs_drift / exchanged(&trace);
        println!(
            "B1 4x4 generalized-alpha rho=1, dt {dt:.0e}: relative energy error {e:.3e}, {} Newton iterations",
            stats.newton_iterations
        );
        errs.push(e);
    }
    for w in errs.windows(2) {
        let ratio = w[0] / w[1];
        assert!((3.0..6.0).contains(&ratio), "energy error ratio {ratio} per halving of dt");
    }
}

/// Order of convergence in the corner position at `t_end` from three step
/// sizes (the differences of successive solutions shrink by 2^p).
fn order(positions: &[[f64; 3]]) -> f64 {
    let d = |a: &[f64; 3], b: &[f64; 3]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    (d(&positions[0], &positions[1]) / d(&positions[1], &positions[2])).log2()
}

#[test]
fn both_integrators_converge_at_second_order() {
    let case = Case::new("b1", FormulationKind::LocalCauchy, (4, 4), 0.1);
    let (auto, _) = case.run("verlet", None, None, 1.0);
    let h = auto.dt;
    let ends: Vec<[f64; 3]> = [h, h / 2.0, h / 4.0]
        .iter()
        .map(|&dt| *case.run("verlet", Some(dt), Some(0.1), 1.0).1.pos.last().unwrap())
        .collect();
    let p = order(&ends);
    println!("verlet: order {p:.2} (dt {h:.3e}, /2, /4)");
    assert!((1.8..2.3).contains(&p), "verlet order {p}");
    for rho in [1.0, 0.8] {
        let ends: Vec<[f64; 3]> = [2e-3, 1e-3, 5e-4]
            .iter()
            .map(|&dt| *case.run("generalized-alpha", Some(dt), Some(0.1), rho).1.pos.last().unwrap())
            .collect();
        let p = order(&ends);
        println!("generalized-alpha rho_inf {rho}: order {p:.2} (dt 2e-3, 1e-3, 5e-4)");
        assert!((1.8..2.4).contains(&p), "generalized-alpha order {p}");
    }
}

/// A formulation whose forces carry a round-off-like error: each force
/// component gets `level` times the element's largest force times a
/// pseudo-random number in `[-1, 1)`
/// that changes with every bit of the displacement, as the rounding error of
/// an element force does (times the element size on slopes and its area on
/// the twist); energy, tangent and rate force are the exact ones.
#[derive(Debug)]
struct RoundOff {
    exact: Box<dyn Formulation>,
    level: f64,
    /// Element size `(a, b)` [m].
    size: (f64, f64),
}

impl RoundOff {
    fn add_error(&self, ue: &[f64; NE], f: &mut [f64; NE]) {
        // splitmix64 over the bits of the displacement and the index.
        let mix = |mut z: u64| {
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
            z ^ (z >> 31)
        };
        let seed = ue.iter().fold(0u64, |h, u| mix(h.wrapping_add(u.to_bits()).wrapping_add(0x9e3779b97f4a7c15)));
        // Forces on the value, slope and twist slots of a node scale as 1,
        // a, b and a b; the error is relative to the largest.
        let unit = |i: usize| [1.0, self.size.0, self.size.1, self.size.0 * self.size.1][(i % 12) / 3];
        let largest = f.iter().enumerate().fold(0.0f64, |m, (i, fi)| m.max(fi.abs() / unit(i)));
        for (i, fi) in f.iter_mut().enumerate() {
            let r = mix(seed.wrapping_add(i as u64)) >> 11;
            *fi += self.level * largest * unit(i) * (2.0 * r as f64 / (1u64 << 53) as f64 - 1.0);
        }
    }
}

impl Formulation for RoundOff {
    fn kind(&self) -> FormulationKind {
        self.exact.kind()
    }
    fn energy(&self, ue: &[f64; NE]) -> f64 {
        self.exact.energy(ue)
    }
    fn force(&self, ue: &[f64; NE], f: &mut [f64; NE]) -> f64 {
        let u = self.exact.force(ue, f);
        self.add_error(ue, f);
        u
    }
    fn tangent(&self, ue: &[f64; NE], f: &mut [f64; NE], k: &mut [f64; NE * NE]) -> f64 {
        let u = self.exact.tangent(ue, f, k);
        self.add_error(ue, f);
        u
    }
    fn rate_force(&self, ue: &[f64; NE], ve: &[f64; NE], f: &mut [f64; NE]) {
        self.exact.rate_force(ue, ve, f)
    }
}

#[test]
fn generalized_alpha_accepts_a_residual_at_its_round_off_floor() {
    // B3's stiff membrane with the continuum force: on 25 x 25 the residual
    // of Newton stalls at about 3e-8 relative from t = 0.15 s on, above the
    // tolerance, and every cut-back stalls at the same floor (the old rule
    // waited for 1e-8 and cut the step back without end). Here such a floor
    // is put on a 4 x 4 mesh as a round-off-like force error: the steps must
    // converge at dt without cut-backs, on the path of the exact force to
    // 1e-6 of the distance moved.
    let case = Case::new("b3", FormulationKind::Continuum, (4, 4), 0.2);
    let s = &case.scenario;
    let (exact_stats, exact) = case.run("generalized-alpha", Some(1e-3), Some(0.05), 0.9);
    let (stats, noisy) = case.run_with("generalized-alpha", Some(1e-3), Some(0.05), 0.9, |m| {
        let axes = (s.first_plate().placement.e1, s.first_plate().placement.e2);
        let exact =
            FormulationKind::Continuum.build(m.plates[0].mesh.element(), &m.plates[0].material, s.quadrature, axes);
        m.plates[0].formulation = Box::new(RoundOff { exact, level: 1e-7, size: (0.3 / 4.0, 0.3 / 4.0) });
    });
    println!(
        "B3 4x4 continuum with force errors of 1e-7 of the element force: {} steps, {} Newton iterations, {} \
         factorizations, {} cut-backs (exact force: {} iterations)",
        stats.steps, stats.newton_iterations, stats.factorizations, stats.cutbacks, exact_stats.newton_iterations
    );
    assert_eq!(stats.cutbacks, 0, "a floor is not passed by cutting the step");
    assert_eq!(stats.steps, 200);
    for ((t, p), q) in noisy.t.iter().zip(&noisy.pos).zip(&exact.pos) {
        let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
        let moved = ((q[0] - 0.3).powi(2) + (q[1] - 0.3).powi(2) + q[2].powi(2)).sqrt();
        assert!(d <= 1e-6 * moved.max(1e-3), "t = {t}: {d} m from the exact force's path (moved {moved} m)");
    }
}

#[test]
fn generalized_alpha_auto_step_follows_its_error_tolerance() {
    // B3 on 6 x 6 over 0.3 s against a fixed step of 1e-4 s (second order:
    // its own error is 100 times below that of 1e-3 s). The local error
    // is O(h^3), so the controller's step goes as tol^(1/3) and the global
    // error as tol^(2/3): a tenth of the tolerance must cut it by more
    // than 2 (4.6 in theory), and take more, smaller steps; every output
    // lands on its time.
    let case = Case::new("b3", FormulationKind::LocalCauchy, (6, 6), 0.3);
    let (_, reference) = case.run("generalized-alpha", Some(1e-4), Some(0.01), 0.9);
    let mut errors = Vec::new();
    let mut steps = Vec::new();
    for tol in [1e-5, 1e-6] {
        let opts = DynamicOptions { dt: None, every: Some(0.01), error_tolerance: tol, ..Default::default() };
        let (stats, trace) = case.run_opts("generalized-alpha", opts, |_| {});
        assert_eq!(trace.t.len(), reference.t.len(), "one output per 0.01 s");
        let mut worst = 0.0f64;
        for ((t, p), (tr, q)) in trace.t.iter().zip(&trace.pos).zip(reference.t.iter().zip(&reference.pos)) {
            assert!((t - tr).abs() <= 1e-12, "output at {t}, not {tr}");
            worst = worst.max(((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt());
        }
        println!(
            "B3 6x6 dt = auto, tolerance {tol:e} m: {} steps ({} rejected), dt {:.2e} .. {:.2e} s, largest corner \
             error {worst:.2e} m",
            stats.steps, stats.rejected_steps, stats.dt_min, stats.dt_max
        );
        assert!(stats.dt_min < stats.dt_max, "the step adapts");
        assert!(worst < 1e-3, "tolerance {tol:e}: corner {worst:e} m off");
        errors.push(worst);
        steps.push(stats.steps);
    }
    assert!(errors[0] > 2.0 * errors[1], "errors {errors:?}");
    assert!(steps[1] > steps[0], "steps {steps:?}");
}

#[test]
fn b3_the_three_formulations_agree_on_a_small_strain_fall() {
    let mut traces = Vec::new();
    for kind in FormulationKind::ALL {
        let case = Case::new("b3", kind, (6, 6), 1.0);
        let (stats, trace) = case.run("generalized-alpha", Some(1e-3), Some(0.25), 0.9);
        println!(
            "B3 6x6 {kind:?}: {} steps, {} Newton iterations, {} factorizations",
            stats.steps, stats.newton_iterations, stats.factorizations
        );
        traces.push(trace);
    }
    for (k, t) in traces[0].t.iter().enumerate().skip(1) {
        let c = traces[0].pos[k];
        for (kind, tr) in FormulationKind::ALL.iter().zip(&traces).skip(1) {
            let p = tr.pos[k];
            let d = ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt();
            println!(
                "t = {t:.2} s: corner of {kind:?} {:.2} mm from continuum ({:.3} % of the side)",
                1e3 * d,
                100.0 * d / 0.3
            );
            assert!(d < 0.01 * 0.3, "{kind:?} at t = {t}: {d} m apart");
        }
    }
}

#[test]
fn a_damped_dynamic_run_of_s1_settles_onto_the_static_solution() {
    use lamina::solver::statics::{solve, StaticOptions};
    let src = builtin("s1").unwrap();
    let statics = Scenario::parse(src, "s1").unwrap();
    let model = statics.build_model();
    let sol = solve(&model, &StaticOptions { load_steps: 1, ..Default::default() }).unwrap();
    let w_static = read_sensors(&model, &statics.sensors, &sol.steps[0].u, &[])["centre"].displacement[2];
    for (alpha, beta) in [(150.0, 0.0), (0.0, 1e-3)] {
        let dynamic = src
            .replace(
                "[analysis]\nkind = \"static\"\nload_steps = 1",
                "[analysis]\nkind = \"dynamic\"\nintegrator = \"generalized-alpha\"\nt_end = 0.3\ndt = 1.0e-3",
            )
            .replace(
                "density = 7850.0",
                &format!("density = 7850.0\ndamping_mass = {alpha}\ndamping_stiffness = {beta}"),
            );
        let case = Case { scenario: Scenario::parse(&dynamic, "s1-damped").unwrap() };
        let (stats, trace) = case.run("generalized-alpha", Some(1e-3), Some(0.01), 0.9);
        let w = trace.pos.last().unwrap()[2];
        println!(
            "S1 damped (alpha {alpha}, beta {beta}): w(0.3 s) = {w:.6e}, static {w_static:.6e}, dissipated {:.3e} J",
            stats.dissipated
        );
        assert!((w / w_static - 1.0).abs() < 1e-3, "{w} vs {w_static}");
        assert!(stats.dissipated > 0.0);
    }
}

#[test]
fn a_follower_load_enters_the_energy_balance() {
    // S1 under a follower pressure with mass damping: the pressure's work is
    // not a potential, and the balance total + dissipated - work must hold.
    let src = builtin("s1")
        .unwrap()
        .replace("value = 10.0", "value = 10.0\nfollower = true")
        .replace(
            "[analysis]\nkind = \"static\"\nload_steps = 1",
            "[analysis]\nkind = \"dynamic\"\nintegrator = \"generalized-alpha\"\nt_end = 0.1\ndt = 1.0e-3",
        )
        .replace("density = 7850.0", "density = 7850.0\ndamping_mass = 150.0");
    let case = Case { scenario: Scenario::parse(&src, "s1-follower").unwrap() };
    // rho_inf = 1: no numerical dissipation to blur the balance; the powers
    // are integrated by the trapezoidal rule, so the balance closes to
    // O((omega h)^2) with omega = 300 rad/s the plate's first frequency.
    let mut drifts = Vec::new();
    for dt in [1e-3, 5e-4] {
        let (stats, _) = case.run("generalized-alpha", Some(dt), Some(0.01), 1.0);
        println!(
            "S1 follower pressure, dt {dt:.0e}: work {:.4e} J, dissipated {:.4e} J, balance drift {:.3e} J",
            stats.external_work, stats.dissipated, stats.max_abs_drift
        );
        assert!(stats.external_work > 0.0 && stats.dissipated > 0.0);
        assert!(stats.max_abs_drift < 0.03 * stats.external_work);
        drifts.push(stats.max_abs_drift);
    }
    let ratio = drifts[0] / drifts[1];
    assert!((3.0..6.0).contains(&ratio), "balance error ratio {ratio} for half the step");
}

#[test]
fn kelvin_voigt_damping_leaves_a_rigid_rotation_undamped() {
    // A free, stiff plate spinning about its normal and drifting, with strong
    // Kelvin–Voigt and mass-proportional damping: neither damps the rigid
    // motion, and only the tiny centrifugal stretch strains the plate
    // (rho w^2 r^2 / E ~ 3e-7), so next to nothing is dissipated.
    let src = r#"
[plate]
size = [0.3, 0.2]
thickness = 0.01
elements = [3, 2]
[material]
youngs_modulus = 1.0e9
poisson_ratio = 0.3
density = 1000.0
damping_stiffness = 0.05
damping_mass = 20.0
[analysis]
kind = "dynamic"
integrator = "generalized-alpha"
t_end = 0.2
dt = 1.0e-3
rho_inf = 1.0
[initial]
angular_velocity = [0.0, 0.0, 3.0]
velocity = [0.1, 0.0, 0.0]
center = [0.15, 0.1, 0.0]
[[sensor]]
name = "corner"
point = [0.3, 0.2]
"#;
    let case = Case { scenario: Scenario::parse(src, "spin").unwrap() };
    let (stats, trace) = case.run("generalized-alpha", Some(1e-3), Some(0.01), 1.0);
    let k0 = trace.energy[0].kinetic;
    let k1 = trace.energy.last().unwrap().kinetic;
    println!("spinning plate: kinetic {k0:.6e} -> {k1:.6e} J, dissipated {:.3e} J", stats.dissipated);
    assert!(stats.dissipated.abs() < 1e-6 * k0);
    assert!((k1 / k0 - 1.0).abs() < 1e-4);
    // The corner went round (radius 0.18 m, 0.6 rad) about the centre, which
    // drifted by 0.02 m.
    let p = trace.pos.last().unwrap();
    let r = ((p[0] - 0.17).powi(2) + (p[1] - 0.1).powi(2)).sqrt();
    assert!((r - (0.15f64.powi(2) + 0.1f64.powi(2)).sqrt()).abs() < 1e-4, "{r}");
}

#[test]
fn kelvin_voigt_rate_force_vanishes_for_rigid_velocities_at_any_state() {
    use lamina::math::cross;
    for kind in FormulationKind::ALL {
        let case = Case::new("b1", kind, (3, 3), 0.1);
        let model = case.scenario.build_model();
        let n = model.q_ref.len();
        // A deformed state, and a rigid velocity field of that state.
        let u: Vec<f64> = (0..n).map(|i| 0.02 * ((i as f64) * 0.83).sin()).collect();
        let q = model.positions(&u);
        let w = [0.7, -1.3, 2.1];
        let vt = [0.4, 0.1, -0.2];
        let mut v = vec![0.0; n];
        for node in 0..model.plates[0].mesh.n_nodes() {
            for slot in 0..4 {
                let b = 12 * node + 3 * slot;
                let s = cross(&w, &[q[b], q[b + 1], q[b + 2]]);
                for c in 0..3 {
                    v[b + c] = s[c] + if slot == 0 { vt[c] } else { 0.0 };
                }
            }
        }
        let mut f = vec![0.0; n];
        model.rate_force(&u, &v, &mut f);
        // Against the rate force of a straining velocity of the same size.
        let strain_v: Vec<f64> = (0..n).map(|i| 2.0 * ((i as f64) * 0.37).cos()).collect();
        let mut g = vec![0.0; n];
        model.rate_force(&u, &strain_v, &mut g);
        let (fmax, gmax) = (f.iter().fold(0.0f64, |m, x| m.max(x.abs())), g.iter().fold(0.0f64, |m, x| m.max(x.abs())));
        println!("{kind:?}: rigid {fmax:.3e}, straining {gmax:.3e}");
        assert!(fmax < 1e-10 * gmax, "{kind:?}: {fmax} vs {gmax}");
        // And it dissipates: v . f_rate >= 0 for the straining velocity.
        assert!(strain_v.iter().zip(&g).map(|(a, b)| a * b).sum::<f64>() > 0.0);
    }
}

#[test]
fn b1_formulations_differ_because_the_strains_are_large() {
    // B1's membrane (E h = 1 kN/m) stretches by tens of percent near the
    // hinge: far outside the small-strain range of the Cauchy and von Karman
    // measures, so the three formulations legitimately part ways, while on
    // B3 (same motion, stiff sheet) they agree (test above).
    use lamina::math::dot;
    let mut corners = Vec::new();
    for kind in FormulationKind::ALL {
        let case = Case::new("b1", kind, (6, 6), 0.3);
        let (_, trace) = case.run("verlet", None, Some(0.05), 1.0);
        corners.push((kind, *trace.pos.last().unwrap()));
    }
    // Largest Green–Lagrange strain of the continuum run at 0.3 s.
    let case = Case::new("b1", FormulationKind::Continuum, (6, 6), 0.3);
    let model = case.scenario.build_model();
    let damping = Damping::default();
    let mut sys = System::new(&model, damping).unwrap();
    let n = model.n_free();
    let (mut x, mut v) = (vec![0.0; n], vec![0.0; n]);
    let opts = DynamicOptions { t_end: 0.3, every: Some(0.3), ..Default::default() };
    let mut rec = Recorder { model: &model, sensors: &case.scenario.sensors, trace: Trace::default() };
    verlet::integrate(&mut sys, &mut x, &mut v, &opts, &mut rec, None).unwrap();
    let q = model.positions(&model.expand(&x));
    let mut max_strain = 0.0f64;
    for i in 0..=30 {
        for j in 0..=30 {
            let f = model.plates[0].mesh.field(&q, 0.01 * i as f64, 0.01 * j as f64).unwrap();
            max_strain = max_strain.max(0.5 * (dot(&f.r_x, &f.r_x) - 1.0)).max(0.5 * (dot(&f.r_y, &f.r_y) - 1.0));
        }
    }
    let c = corners[0].1;
    for (kind, p) in &corners {
        let d = ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt();
        println!(
            "B1 6x6 at 0.3 s, {kind:?}: corner ({:.4}, {:.4}, {:.4}) m, {:.1} mm from continuum",
            p[0],
            p[1],
            p[2],
            1e3 * d
        );
    }
    println!("largest membrane strain (Green-Lagrange, continuum): {:.1} %", 100.0 * max_strain);
    assert!(max_strain > 0.1, "B1 is a large-strain case: {max_strain}");
}

#[test]
fn results_have_the_same_bits_for_one_and_two_threads() {
    // B1 on 12 x 12 (three element blocks), Verlet with dt = auto: the
    // parallel element loop must not change a single bit, neither the
    // state nor the energies nor the chosen step.
    let case = Case::new("b1", FormulationKind::LocalCauchy, (12, 12), 0.05);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| case.run("verlet", None, Some(0.01), 0.9))
    };
    let (mut s1, t1) = run(1);
    let (mut s2, t2) = run(2);
    (s1.timings, s2.timings) = Default::default();
    assert_eq!(s1, s2);
    assert!(s1.steps > 50, "{} steps", s1.steps);
    for (a, b) in t1.pos.iter().zip(&t2.pos) {
        assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
    }
    for (a, b) in t1.energy.iter().zip(&t2.energy) {
        assert_eq!(a, b);
    }
}

#[test]
fn verlet_auto_step_stays_stable_with_strong_kelvin_voigt_damping() {
    // A damping ratio far above 1 at the highest frequency: the undamped
    // limit 2 / omega would be unstable; the damped limit is not.
    let mut case = Case::new("b1", FormulationKind::LocalCauchy, (6, 6), 0.2);
    let model = case.scenario.build_model();
    let mut sys = System::new(&model, Damping::default()).unwrap();
    let zero = vec![0.0; model.n_free()];
    let w = sys.omega_max(&zero, &zero, 80).unwrap();
    case.scenario.damping_stiffness = 20.0 / w;
    let (stats, trace) = case.run("verlet", None, Some(0.01), 0.9);
    let limit = verlet::stable_step(w, case.scenario.damping_stiffness);
    assert!(stats.dt <= 0.8 * limit * (1.0 + 1e-9) && limit < 0.1 * 2.0 / w, "dt {} vs {limit}", stats.dt);
    // Damping only takes energy away.
    let e = trace.energy.last().unwrap();
    assert!(
        e.dissipated > 0.0 && e.total() <= 1e-9 && drift(&trace).iter().all(|d| d.abs() < 1e-3 * exchanged(&trace))
    );
}

/// Largest `|balance - initial|` over the outputs relative to the energy
/// exchanged (the largest `|potential|`: the potential energy released).
fn relative_drift(trace: &Trace) -> f64 {
    drift(trace).iter().fold(0.0f64, |m, v| m.max(v.abs())) / exchanged(trace)
}

#[test]
fn verlet_auto_keeps_the_b1_continuum_balance_through_the_stiffening() {
    // Near t = 0.9 s the plate's highest frequency rises (an element crushed
    // in plane near the middle of the free edge: its bending stiffness grows
    // as 1 / J^2). The step of dt = auto must follow it: before the step
    // controller the balance of this run drifted by 1.12e-3 of the energy
    // exchanged (and 25 x 25 diverged at t = 0.937 s).
    let case = Case::new("b1", FormulationKind::Continuum, (6, 6), 1.0);
    let (stats, trace) = case.run("verlet", None, Some(0.01), 1.0);
    let d = relative_drift(&trace);
    println!(
        "B1 continuum 6x6, 1 s: drift {d:.2e} of {:.3} J exchanged; {} steps, {} rejected, dt {:.3e} .. {:.3e} s",
        exchanged(&trace),
        stats.steps,
        stats.rejected_steps,
        stats.dt_min,
        stats.dt_max
    );
    assert!(d <= 1e-3, "drift {d:.3e}");
    assert!(stats.t_reached >= 1.0 - 1e-12 && stats.dt_min < stats.dt, "{stats:?}");
}

#[test]
fn verlet_auto_carries_b2_past_the_stiffening_at_the_pinned_corner() {
    // B2 stiffens as it swings (the elements at the pin, which carries the
    // whole plate, stretch to several times their area): before the step
    // controller continuum and von Karman diverged at t = 0.235 s and 0.218 s, and local
    // Cauchy ended with 11.6 % of the energy exchanged lost. Each must now
    // reach the end with its balance within 1e-3 of the energy exchanged,
    // having shortened its step by rolling back.
    for kind in FormulationKind::ALL {
        let case = Case::new("b2", kind, (6, 6), 0.3);
        let (stats, trace) = case.run("verlet", None, Some(0.005), 1.0);
        let d = relative_drift(&trace);
        println!(
            "B2 {} 6x6, 0.3 s: drift {d:.2e} of {:.3} J exchanged; {} steps, {} rejected, dt {:.3e} .. {:.3e} s",
            kind.name(),
            exchanged(&trace),
            stats.steps,
            stats.rejected_steps,
            stats.dt_min,
            stats.dt_max
        );
        assert!(d <= 1e-3, "{}: drift {d:.3e}", kind.name());
        assert!(stats.rejected_steps > 0 && stats.dt_min < 0.5 * stats.dt, "{}: {stats:?}", kind.name());
    }
}
