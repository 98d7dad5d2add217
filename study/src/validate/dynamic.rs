//! The dynamic cases of B1 and B2: the runs of Verlet and generalized-alpha
//! on the built-in scenarios, shared between the checks of one problem, and
//! the checks made of them (energy balance, energy order, order in dt, mesh
//! convergence).

use super::catalogue::{B1_MESHES, B1_T_END, B2_T_END, DYNAMIC_MESH, EVERY, TIME_ORDER_MESH, TIME_ORDER_T_END};
use super::outcome::{percent, signed_percent, Measured, MeshResult};
use lamina::formulation::FormulationKind;
use lamina::run::read_sensors;
use lamina::scenario::{builtin, Analysis, Overrides, Scenario};
use lamina::solver::dynamics::{Damping, DynamicOptions, Energies, Observer, System};
use lamina::solver::{generalized_alpha, verlet};
use std::collections::HashMap;

/// The step of a Verlet run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Step {
    /// `dt = "auto"`: the step controller of `solver::verlet`.
    Auto,
    /// Fixed: the automatic step at the start divided by this.
    Initial(u32),
    /// Fixed: the smallest step of the automatic run of the same case
    /// divided by this (so that a fixed step stays within the stability
    /// limit through the whole run, as the controller's did).
    Smallest(u32),
}

/// How a dynamic run is asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct RunKey {
    name: &'static str,
    /// The formulation's name.
    formulation: &'static str,
    elements: usize,
    /// `t_end` in microseconds.
    t_end_us: u64,
    /// Verlet: its step; `None` for generalized-alpha.
    step: Option<Step>,
    /// Generalized-alpha step in microseconds.
    dt_us: u64,
}

/// What a dynamic run gives the checks.
#[derive(Clone, Copy, Debug, PartialEq)]
struct DynamicRun {
    /// The step [s] (the step at the start for `dt = auto`).
    dt: f64,
    /// The smallest step [s].
    dt_min: f64,
    /// Steps rejected by the controller of `dt = auto`.
    rejected: usize,
    /// Steps taken.
    steps: usize,
    /// Largest `|balance - initial balance|` over the outputs [J].
    drift: f64,
    /// Largest `|potential|` over the outputs: the energy exchanged [J].
    exchanged: f64,
    /// The first sensor (the free corner) at the end.
    corner: [f64; 3],
}

/// Dynamic runs made so far: the checks of one problem share them.
#[derive(Default)]
pub(super) struct DynamicRuns(HashMap<RunKey, Result<DynamicRun, String>>);

/// Energy bookkeeping and the last state of a run.
struct Track {
    first: Option<f64>,
    drift: f64,
    exchanged: f64,
    last_x: Vec<f64>,
}

impl<S> Observer<S> for Track {
    fn output(&mut self, _t: f64, x: &[f64], _v: &[f64], e: &Energies) -> Result<(), String> {
        let first = *self.first.get_or_insert(e.balance());
        self.drift = self.drift.max((e.balance() - first).abs());
        self.exchanged = self.exchanged.max(e.potential.abs());
        self.last_x.clear();
        self.last_x.extend_from_slice(x);
        Ok(())
    }
}

impl DynamicRuns {
    /// Verlet on built-in `name` with `step`.
    fn verlet(
        &mut self,
        name: &'static str,
        f: FormulationKind,
        n: usize,
        t_end: f64,
        step: Step,
    ) -> Result<DynamicRun, String> {
        let dt = match step {
            Step::Auto => None,
            Step::Initial(k) => Some(self.verlet(name, f, n, EVERY, Step::Auto)?.dt / f64::from(k)),
            Step::Smallest(k) => Some(self.verlet(name, f, n, t_end, Step::Auto)?.dt_min / f64::from(k)),
        };
        let key =
            RunKey { name, formulation: f.name(), elements: n, t_end_us: micro(t_end), step: Some(step), dt_us: 0 };
        self.get(key, |s| s.run_verlet(dt))
    }

    /// Generalized-alpha (`rho_inf = 1`) on built-in `name` with step `dt`.
    fn alpha(
        &mut self,
        name: &'static str,
        f: FormulationKind,
        n: usize,
        t_end: f64,
        dt: f64,
    ) -> Result<DynamicRun, String> {
        let key =
            RunKey { name, formulation: f.name(), elements: n, t_end_us: micro(t_end), step: None, dt_us: micro(dt) };
        self.get(key, |s| s.run_alpha(dt))
    }

    fn get(
        &mut self,
        key: RunKey,
        go: impl FnOnce(&Dynamic) -> Result<DynamicRun, String>,
    ) -> Result<DynamicRun, String> {
        self.0
            .entry(key)
            .or_insert_with(|| {
                Dynamic::new(key.name, key.formulation, key.elements, key.t_end_us as f64 * 1e-6).and_then(|s| go(&s))
            })
            .clone()
    }
}

fn micro(t: f64) -> u64 {
    (t * 1e6).round() as u64
}

/// A built-in dynamic scenario with another formulation, mesh and end time.
struct Dynamic {
    scenario: Scenario,
    t_end: f64,
}

impl Dynamic {
    fn new(name: &str, formulation: &str, n: usize, t_end: f64) -> Result<Self, String> {
        let o = Overrides {
            formulation: Some(formulation.into()),
            elements: Some((n as i64, n as i64)),
            t_end: Some(t_end),
            ..Default::default()
        };
        let src = builtin(name).ok_or_else(|| format!("{name} is not built in"))?;
        let scenario = Scenario::parse_with(src, name, &o).map_err(|e| e.to_string())?;
        if !matches!(scenario.analysis, Analysis::Dynamic { .. }) {
            return Err(format!("{name} is not dynamic"));
        }
        Ok(Self { scenario, t_end })
    }

    fn run_verlet(&self, dt: Option<f64>) -> Result<DynamicRun, String> {
        self.integrate(DynamicOptions { t_end: self.t_end, dt, every: Some(EVERY), ..Default::default() }, false)
    }

    fn run_alpha(&self, dt: f64) -> Result<DynamicRun, String> {
        let opts =
            DynamicOptions { t_end: self.t_end, dt: Some(dt), every: Some(0.02), rho_inf: 1.0, ..Default::default() };
        self.integrate(opts, true)
    }

    fn integrate(&self, opts: DynamicOptions, implicit: bool) -> Result<DynamicRun, String> {
        let s = &self.scenario;
        let model = s.build_model();
        let damping = Damping { mass: s.damping_mass, stiffness: s.damping_stiffness };
        let mut sys = System::new(&model, damping).map_err(|e| e.to_string())?;
        let n = model.n_free();
        let (mut x, mut v) = (vec![0.0; n], vec![0.0; n]);
        model.dofs.restrict(&s.initial.model_coordinates(&model), &mut v);
        let mut track = Track { first: None, drift: 0.0, exchanged: 0.0, last_x: Vec::new() };
        let stats = if implicit {
            generalized_alpha::integrate(&mut sys, &mut x, &mut v, &opts, &mut track, None)
        } else {
            verlet::integrate(&mut sys, &mut x, &mut v, &opts, &mut track, None)
        }
        .map_err(|e| e.to_string())?;
        let corner = read_sensors(&model, &s.sensors, &model.expand(&track.last_x), &[])
            .into_values()
            .next()
            .map_or([f64::NAN; 3], |r| r.position);
        Ok(DynamicRun {
            dt: stats.dt,
            dt_min: stats.dt_min,
            rejected: stats.rejected_steps,
            steps: stats.steps,
            drift: track.drift,
            exchanged: track.exchanged,
            corner,
        })
    }
}

fn t_end_of(name: &str) -> f64 {
    if name == "b1" {
        B1_T_END
    } else {
        B2_T_END
    }
}

pub(super) fn energy_balance(
    name: &'static str,
    f: FormulationKind,
    runs: &mut DynamicRuns,
) -> Result<Measured, String> {
    let r = runs.verlet(name, f, DYNAMIC_MESH, t_end_of(name), Step::Auto)?;
    let rel = r.drift / r.exchanged;
    Ok(Measured {
        result: format!(
            "dt = {:.3e} s at the start, {:.3e} s at the smallest ({} steps, {} rejected): drift {:.2e} J of {:.3} J exchanged",
            r.dt, r.dt_min, r.steps, r.rejected, r.drift, r.exchanged
        ),
        error: percent(rel),
        values: vec![rel],
        sequence: Vec::new(),
    })
}

pub(super) fn energy_order(name: &'static str, f: FormulationKind, runs: &mut DynamicRuns) -> Result<Measured, String> {
    let t_end = t_end_of(name);
    let (a, b) = (
        runs.verlet(name, f, DYNAMIC_MESH, t_end, Step::Smallest(2))?,
        runs.verlet(name, f, DYNAMIC_MESH, t_end, Step::Smallest(4))?,
    );
    let ratio = a.drift / b.drift;
    // A drift that does not fall when the step is halved is not the error of
    // a second-order integrator (nor an instability: both steps are below
    // the smallest one the stability estimate asked for).
    let diagnosis = if ratio <= 1.0 {
        ": the drift does not fall as the step halves: not the error of a second-order step"
    } else {
        ""
    };
    Ok(Measured {
        result: format!(
            "fixed dt {:.3e} s -> {:.3e} s: drift {:.2e} J -> {:.2e} J: ratio {ratio:.2}{diagnosis}",
            a.dt, b.dt, a.drift, b.drift
        ),
        error: signed_percent(ratio / 4.0 - 1.0),
        values: vec![ratio],
        sequence: Vec::new(),
    })
}

fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

pub(super) fn time_order(name: &'static str, f: FormulationKind, runs: &mut DynamicRuns) -> Result<Measured, String> {
    let mut c = Vec::new();
    for k in [1, 2, 4] {
        c.push(runs.verlet(name, f, TIME_ORDER_MESH, TIME_ORDER_T_END, Step::Initial(k))?.corner);
    }
    let (d1, d2) = (distance(&c[0], &c[1]), distance(&c[1], &c[2]));
    let p = (d1 / d2).log2();
    Ok(Measured {
        result: format!("dt, dt/2, dt/4 over {TIME_ORDER_T_END} s: changes {d1:.2e} m, {d2:.2e} m: order {p:.2}"),
        error: signed_percent(p / 2.0 - 1.0),
        values: vec![p],
        sequence: Vec::new(),
    })
}

/// The B1 check of generalized-alpha (as tests/dynamics.rs): 4 x 4, 0.2 s.
const ALPHA_T_END: f64 = 0.2;
/// Its steps [s].
const ALPHA_DT: [f64; 3] = [4e-3, 2e-3, 1e-3];

pub(super) fn alpha_energy_order(f: FormulationKind, runs: &mut DynamicRuns) -> Result<Measured, String> {
    let mut e = Vec::new();
    for dt in ALPHA_DT {
        let r = runs.alpha("b1", f, 4, ALPHA_T_END, dt)?;
        e.push(r.drift / r.exchanged);
    }
    let ratios = vec![e[0] / e[1], e[1] / e[2]];
    let worst =
        ratios.iter().copied().fold(4.0, |w: f64, r| if (r / 4.0).ln().abs() > (w / 4.0).ln().abs() { r } else { w });
    Ok(Measured {
        result: format!(
            "dt 4, 2, 1 ms, 0.2 s: drift / exchanged {:.2e}, {:.2e}, {:.2e}: ratios {:.2}, {:.2}",
            e[0], e[1], e[2], ratios[0], ratios[1]
        ),
        error: signed_percent(worst / 4.0 - 1.0),
        values: ratios,
        sequence: Vec::new(),
    })
}

pub(super) fn mesh_convergence(
    name: &'static str,
    f: FormulationKind,
    runs: &mut DynamicRuns,
) -> Result<Measured, String> {
    let t_end = t_end_of(name);
    let side = 0.3;
    let mut corners = Vec::new();
    for n in B1_MESHES {
        corners.push((n, runs.verlet(name, f, n, t_end, Step::Auto)?.corner));
    }
    let (c1, c2) = (distance(&corners[0].1, &corners[1].1) / side, distance(&corners[1].1, &corners[2].1) / side);
    // Richardson: the changes shrink by r per halving, so the limit is
    // x_16 + (x_16 - x_8) / (r - 1), and the error of the finest mesh is the
    // sum of the changes still to come, c2 / (r - 1).
    let r = c1 / c2;
    let (x8, x16) = (corners[1].1, corners[2].1);
    let limit: [f64; 3] =
        std::array::from_fn(|i| if r > 1.0 { x16[i] + (x16[i] - x8[i]) / (r - 1.0) } else { f64::NAN });
    let sequence: Vec<MeshResult> = corners
        .iter()
        .map(|(n, p)| MeshResult {
            elements: *n,
            result: format!("corner ({:.4}, {:.4}, {:.4}) m", p[0], p[1], p[2]),
            error: distance(p, &limit) / side,
            failure: None,
        })
        .collect();
    let estimate = sequence[2].error;
    let finest = corners[corners.len() - 1].1;
    Ok(Measured {
        result: format!(
            "corner at {t_end} s on 16 x 16: ({:.4}, {:.4}, {:.4}) m; changes 4 -> 8: {}, 8 -> 16: {} of the side (order {:.2})",
            finest[0],
            finest[1],
            finest[2],
            percent(c1),
            percent(c2),
            r.log2()
        ),
        error: percent(estimate),
        values: vec![estimate],
        sequence,
    })
}
