//! The explicit automatic step (`solver::verlet`, `dt = "auto"`) on systems
//! that start at rest and are set moving by a drive: the step stays at its
//! stability limit, a step set above the limit is caught by the energy
//! balance and the run still follows a small fixed step, and a drive the
//! explicit step cannot follow stops the run with an error, never a crawl.

mod common;

use common::{csv_rows, out_dir, run_file};
use lamina::model::Model;
use lamina::scenario::{Scenario, Sensor};
use lamina::solver::dynamics::{Damping, DynamicError, DynamicOptions, DynamicStats, Energies, Observer, System};
use lamina::solver::verlet::{self, BALANCE_TOLERANCE};

/// MB5 (examples/mb5.toml) with Verlet, run to `t_end` [s] with the step
/// `dt` and the joint's drive `drive` in place of its spin-up law.
fn mb5_verlet(dt: &str, t_end: f64, drive: &str) -> String {
    let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/mb5.toml")).unwrap();
    let replaced = [
        ("integrator = \"generalized-alpha\"", "integrator = \"verlet\"".to_string()),
        ("t_end = 20.0", format!("t_end = {t_end}")),
        ("dt = 5.0e-3", format!("dt = {dt}")),
        ("vtk = true", "vtk = false".to_string()),
        ("plots = true", "plots = false".to_string()),
        ("dir = \"out/mb5\"", "dir = \"OUT\"".to_string()),
        ("drive = { law = \"spin-up\", rate = 6.0, ramp = 15.0 }", drive.to_string()),
    ];
    replaced.iter().fold(src, |s, (from, to)| {
        assert!(s.contains(from), "examples/mb5.toml has no `{from}`");
        s.replace(from, to)
    })
}

#[test]
fn a_drive_spinning_a_strip_up_from_rest_keeps_the_automatic_step_at_its_limit() {
    let drive = "drive = { law = \"spin-up\", rate = 6.0, ramp = 1.0 }";
    let auto_dir = out_dir("auto-step", "spin-up-auto");
    let auto = run_file(&mb5_verlet("\"auto\"", 0.5, drive), &auto_dir);
    let fixed_dir = out_dir("auto-step", "spin-up-fixed");
    let fixed = run_file(&mb5_verlet("1.0e-5", 0.5, drive), &fixed_dir);
    // The step is chosen once from the highest frequency and kept: no
    // rejection, no collapse from rest.
    assert_eq!(auto["rejected_steps"], 0, "{auto}");
    let (dt, dt_min) = (auto["dt"].as_f64().unwrap(), auto["dt_min"].as_f64().unwrap());
    assert!(dt > 1.0e-5 && dt_min > 0.99 * dt, "dt {dt}, dt_min {dt_min}");
    // The tip follows the fixed-step run (both second order, steps of 1.2e-5
    // and 1e-5 s) within 1e-9 m at every output.
    let header = "t,tip.x,tip.y,tip.z";
    let (a, f) = (csv_rows(&auto_dir.join("sensors.csv"), header), csv_rows(&fixed_dir.join("sensors.csv"), header));
    assert_eq!(a.len(), f.len());
    let worst = a.iter().zip(&f).flat_map(|(p, q)| (1..4).map(move |i| (p[i] - q[i]).abs())).fold(0.0, f64::max);
    println!("spin-up from rest: dt {dt:.4e} s, {} steps, tip off the fixed step by {worst:.2e} m", auto["steps"]);
    assert!(worst < 1e-9, "tip off by {worst:e} m");
    // The drive's work is the kinetic and elastic energy it put in.
    let drift = auto["energy"]["max_abs_drift"].as_f64().unwrap();
    let fin = auto["energy"]["final"].as_f64().unwrap();
    assert!(fin > 1e-3 && drift < 1e-8 * fin.max(1.0), "drift {drift} J of {fin} J");
    assert!(fixed["energy"]["max_abs_drift"].as_f64().unwrap() < 1e-8 * fin.max(1.0));
}

#[test]
fn a_drive_the_explicit_step_cannot_follow_stops_the_run_naming_the_cut() {
    // The angle jumps by 1 rad within 1e-10 s at t = 0.1 s.
    let dir = out_dir("auto-step", "jump");
    std::fs::create_dir_all(&dir).unwrap();
    let table = dir.join("jump.csv");
    std::fs::write(&table, "t,angle\n0,0\n0.1,0\n0.1000000001,1\n1,1\n").unwrap();
    let drive = format!("drive = {{ law = \"table\", file = \"{}\" }}", table.display());
    let src = mb5_verlet("\"auto\"", 0.3, &drive).replace("OUT", &dir.display().to_string());
    let s = lamina::scenario::Scenario::parse(&src, "jump.toml").unwrap_or_else(|e| panic!("{e}"));
    let err = lamina::run::run(&s, &lamina::run::RunOptions::default(), &mut lamina::run::Silent)
        .expect_err("the jump cannot be followed")
        .to_string();
    println!("{err}");
    assert!(err.contains("diverged at t = 0.1000"), "{err}");
    assert!(err.contains("below 2^-20 of the stability limit"), "{err}");
    // The summary says so (the outputs up to the failure stay readable).
    let summary: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    assert!(summary["status"].as_str().unwrap().starts_with("error: the solution diverged"), "{summary}");
}

#[test]
fn the_energy_ahead_of_a_driven_body_at_rest_is_its_kinetic_energy_at_the_drives_largest_rate() {
    // A body of axial moment J = 0.1 kg m^2 (about its centre, on the
    // axis) turned about Z from rest; the least kinetic energy that turns
    // it at the rate w is J w^2 / 2, with w the law's largest rate in the run.
    let file = |drive: &str, t_end: f64| {
        format!(
            "[[body]]\nname = \"hub\"\nmass = 1.0\ninertia = [0.06, 0.06, 0.1]\nposition = [0.0, 0.0, 0.0]\n\n\
             [[joint]]\nname = \"motor\"\nkind = \"revolute\"\na = {{ body = \"hub\" }}\nat = [0.0, 0.0, 0.0]\n\
             axis = [0.0, 0.0, 1.0]\ndrive = {drive}\n\n\
             [analysis]\nkind = \"dynamic\"\nintegrator = \"verlet\"\nt_end = {t_end}\ndt = 1.0e-3\n"
        )
    };
    let spin_up_rate = |w: f64, ramp: f64, t: f64| {
        w / ramp * (t - ramp / std::f64::consts::TAU * (std::f64::consts::TAU * t / ramp).sin())
    };
    let cases = [
        ("{ law = \"constant-rate\", rate = 3.0 }", 2.0, 3.0),
        ("{ law = \"spin-up\", rate = 6.0, ramp = 15.0 }", 5.0, spin_up_rate(6.0, 15.0, 5.0)),
        ("{ law = \"spin-up\", rate = 6.0, ramp = 15.0 }", 20.0, 6.0),
        ("{ law = \"harmonic\", amplitude = 0.2, frequency = 0.5 }", 1.0, 0.2 * std::f64::consts::TAU * 0.5),
    ];
    for (drive, t_end, w) in cases {
        let s = Scenario::parse(&file(drive, t_end), "hub.toml").unwrap_or_else(|e| panic!("{e}"));
        let model = s.build_model();
        let mut sys = System::new(&model, Damping::default()).unwrap();
        let n = model.n_system();
        let (x, mut v) = (vec![0.0; n], vec![0.0; n]);
        sys.start_velocities(&x, &mut v).unwrap();
        let ahead = sys.energy_ahead(0.01, t_end, &x, &v).unwrap();
        let exact = 0.5 * 0.1 * w * w;
        println!("{drive}, t_end {t_end} s: {ahead:.6e} J against J w^2 / 2 = {exact:.6e} J");
        assert!((ahead / exact - 1.0).abs() < 1e-9, "{drive}: {ahead} J against {exact} J");
    }
}

/// The outputs of a run: time, the sensor `tip`'s position, the energies.
type TipRows = Vec<(f64, [f64; 3], Energies)>;

/// Records [`TipRows`] at the output steps.
struct TipAndEnergy<'a> {
    model: &'a Model,
    sensors: &'a [Sensor],
    rows: TipRows,
}

impl<S> Observer<S> for TipAndEnergy<'_> {
    fn output(&mut self, t: f64, x: &[f64], _v: &[f64], e: &Energies) -> Result<(), String> {
        let nf = self.model.n_free();
        let readings = lamina::run::read_sensors(self.model, self.sensors, &self.model.expand(&x[..nf]), &x[nf..]);
        self.rows.push((t, readings["tip"].position, *e));
        Ok(())
    }
}

/// Verlet through the library on `scenario` from rest to `t_end`, at its
/// output interval, with the step `dt` (`None`: `dt = auto` at the fraction
/// `safety` of the stability limit).
fn verlet_run(scenario: &Scenario, t_end: f64, dt: Option<f64>, safety: f64) -> (DynamicStats, TipRows) {
    let model = scenario.build_model();
    let mut sys = System::new(&model, Damping::default()).unwrap();
    let n = model.n_system();
    let (mut x, mut v) = (vec![0.0; n], vec![0.0; n]);
    let opts = DynamicOptions { t_end, dt, every: scenario.output.every, safety, ..Default::default() };
    let mut obs = TipAndEnergy { model: &model, sensors: &scenario.sensors, rows: Vec::new() };
    let stats = verlet::integrate(&mut sys, &mut x, &mut v, &opts, &mut obs, None)
        .unwrap_or_else(|e: DynamicError| panic!("{e}"));
    (stats, obs.rows)
}

#[test]
fn an_automatic_step_above_the_stability_limit_is_rejected_and_the_run_follows_a_fixed_small_step() {
    // The strip spun up from rest, with `dt = auto` at 1.5 times the
    // stability limit 2 / omega_max: every step of that length is unstable,
    // and only the energy-balance controller can find out.
    let safety = 1.5;
    let t_end = 0.2;
    let drive = "drive = { law = \"spin-up\", rate = 6.0, ramp = 1.0 }";
    let s = Scenario::parse(&mb5_verlet("\"auto\"", t_end, drive), "strip.toml").unwrap_or_else(|e| panic!("{e}"));
    let started = std::time::Instant::now();
    let (auto, rows) = verlet_run(&s, t_end, None, safety);
    let wall_auto = started.elapsed().as_secs_f64();
    let started = std::time::Instant::now();
    let (fixed, reference) = verlet_run(&s, t_end, Some(1.0e-5), safety);
    let wall_fixed = started.elapsed().as_secs_f64();
    let omega = auto.omega_max.expect("dt = auto estimates omega_max");
    let limit = 2.0 / omega;
    println!(
        "safety {safety}: dt {:.4e} s at the start ({:.3} of 2 / omega_max = {limit:.4e} s), {:.4e} .. {:.4e} s kept, \
         {} steps, {} rejected ({wall_auto:.2} s); reference dt 1e-5 s, {} steps ({wall_fixed:.2} s)",
        auto.dt,
        auto.dt / limit,
        auto.dt_min,
        auto.dt_max,
        auto.steps,
        auto.rejected_steps,
        fixed.steps
    );
    // The run started above the limit, and the controller caught it.
    assert!(auto.dt > 1.4 * limit, "dt {} s against the limit {limit} s", auto.dt);
    assert!(auto.rejected_steps > 0, "{auto:?}");
    // It does not crawl: a rejection takes the step to the smaller of its
    // half and the re-estimated step, 0.75 limits here, so the kept steps
    // stay above half the limit, and the run takes fewer steps (rejected
    // ones included) than at half the limit.
    assert!(auto.dt_min > 0.5 * limit, "dt_min {} s against the limit {limit} s", auto.dt_min);
    assert!(
        ((auto.steps + auto.rejected_steps) as f64) < 2.0 * t_end / limit,
        "{} steps and {} rejected over {t_end} s at the limit {limit:e} s",
        auto.steps,
        auto.rejected_steps
    );
    // Against the fixed small step, output by output. An accepted state's
    // balance is within BALANCE_TOLERANCE of the energy scale S (the
    // largest energy present) of the last kept state, so what a rejected
    // growth leaves in the run is at most eps S = BALANCE_TOLERANCE S of
    // energy; the accepted steps themselves are stable Verlet steps, whose
    // energy error is O(h^2) and far smaller. The energies therefore agree
    // to eps S. That energy, in the modes that grow (those above the
    // step's limit: omega > omega_max / safety) and in no less than one
    // element's mass m_e (1.2 kg), moves a point by at most
    // sqrt(2 eps S / m_e) / (omega_max / safety).
    assert_eq!(rows.len(), reference.len());
    let scale = rows.iter().chain(&reference).map(|r| r.2.present()).fold(0.0, f64::max);
    let energy_tolerance = BALANCE_TOLERANCE * scale;
    let plate = s.first_plate();
    let (m, (nx, ny)) = (&plate.material, plate.elements);
    let m_e = m.density * m.thickness * plate.size.0 * plate.size.1 / (nx * ny) as f64;
    let tip_tolerance = (2.0 * energy_tolerance / m_e).sqrt() / (omega / safety);
    let mut worst_energy = 0.0f64;
    let mut worst_tip = 0.0f64;
    for (a, f) in rows.iter().zip(&reference) {
        assert_eq!(a.0, f.0, "output times");
        worst_energy = worst_energy.max((a.2.total() - f.2.total()).abs());
        worst_tip = worst_tip.max((0..3).map(|i| (a.1[i] - f.1[i]).abs()).fold(0.0, f64::max));
    }
    let (last_auto, last_fixed) = (rows.last().unwrap(), reference.last().unwrap());
    println!(
        "energy scale {scale:.4e} J: total energy off the reference by {worst_energy:.3e} J at most (tolerance \
         {energy_tolerance:.3e} J), the drive's work at the end {:.6e} J against {:.6e} J; tip off by {worst_tip:.3e} m \
         at most (tolerance {tip_tolerance:.3e} m); balance drift {:.3e} J against the reference's {:.3e} J",
        last_auto.2.driver_work, last_fixed.2.driver_work, auto.max_abs_drift, fixed.max_abs_drift
    );
    assert!(last_auto.0 == t_end, "the run reached {} s", last_auto.0);
    assert!(worst_energy < energy_tolerance, "total energy off by {worst_energy:e} J");
    assert!(worst_tip < tip_tolerance, "tip off by {worst_tip:e} m");
    assert!(auto.max_abs_drift < energy_tolerance, "balance drift {} J", auto.max_abs_drift);
}

#[test]
fn a_safety_factor_that_is_not_a_positive_number_is_refused() {
    let drive = "drive = { law = \"spin-up\", rate = 6.0, ramp = 1.0 }";
    let s = Scenario::parse(&mb5_verlet("\"auto\"", 0.01, drive), "strip.toml").unwrap_or_else(|e| panic!("{e}"));
    let model = s.build_model();
    for safety in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let mut sys = System::new(&model, Damping::default()).unwrap();
        let n = model.n_system();
        let (mut x, mut v) = (vec![0.0; n], vec![0.0; n]);
        let opts = DynamicOptions { t_end: 0.01, dt: None, safety, ..Default::default() };
        let mut obs = TipAndEnergy { model: &model, sensors: &s.sensors, rows: Vec::new() };
        let err = verlet::integrate(&mut sys, &mut x, &mut v, &opts, &mut obs, None).expect_err("refused").to_string();
        assert!(err.contains("must be a positive number") && err.contains(&format!("got {safety}")), "{err}");
        assert!(obs.rows.is_empty(), "nothing is output before the refusal");
    }
}
