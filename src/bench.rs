//! Wall times of the dynamic benchmarks B1 and B3 (BENCHMARKS.md) for every
//! formulation and integrator: `lamina bench` prints the table that the
//! README quotes. Each case runs the shipped scenario with its outputs
//! reduced to the sensors and the energy (no VTK, no plots), so the time is
//! the solver's.

use crate::formulation::FormulationKind;
use crate::run::{run, Progress, RunOptions};
use crate::scenario::{builtin, Overrides, Scenario};
use crate::solver::dynamics::{Damping, System};
use std::path::Path;

/// One timed case.
#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    /// `"B1"` or `"B3"`.
    pub benchmark: &'static str,
    /// Formulation.
    pub formulation: FormulationKind,
    /// `"verlet"` or `"generalized-alpha"`.
    pub integrator: &'static str,
    /// What happened: `Ok((wall s, steps, dt, newton iterations, corner))`
    /// or why it was not run.
    pub result: Result<(f64, usize, f64, usize, [f64; 3]), String>,
}

/// Time step of the implicit runs [s].
pub const IMPLICIT_DT: f64 = 1e-3;

/// Stops a run that exceeds a wall-time budget.
struct Budget {
    start: std::time::Instant,
    limit: f64,
}

impl Progress for Budget {
    fn update(&mut self, _t: f64, _steps: usize) -> bool {
        self.start.elapsed().as_secs_f64() < self.limit
    }
}

/// Run every case, simulating `t_end` seconds of each (1 s in the
/// benchmarks), with scratch outputs under `scratch`; a case that takes
/// longer than `budget` seconds of wall time is stopped and reported so.
pub fn cases(t_end: f64, budget: f64, scratch: &Path) -> Vec<Case> {
    let mut out = Vec::new();
    for bench in ["B1", "B3"] {
        for integrator in ["verlet", "generalized-alpha"] {
            for f in FormulationKind::ALL {
                out.push(Case {
                    benchmark: bench,
                    formulation: f,
                    integrator,
                    result: one(bench, f, integrator, t_end, budget, scratch),
                });
            }
        }
    }
    out
}

fn one(
    bench: &str,
    f: FormulationKind,
    integrator: &str,
    t_end: f64,
    budget: f64,
    scratch: &Path,
) -> Result<(f64, usize, f64, usize, [f64; 3]), String> {
    let name = bench.to_lowercase();
    let dir = scratch.join(format!("{name}-{}-{integrator}", f.name()));
    let overrides = Overrides {
        formulation: Some(f.name().into()),
        integrator: Some(integrator.into()),
        t_end: Some(t_end),
        dt: (integrator == "generalized-alpha").then_some(IMPLICIT_DT),
        out: Some(dir),
        ..Default::default()
    };
    let mut s =
        Scenario::parse_with(builtin(&name).expect("built in"), &name, &overrides).map_err(|e| e.to_string())?;
    s.output.vtk = false;
    s.output.plots = false;
    if bench == "B3" && integrator == "verlet" {
        // The stiff membrane of the real sheet: say what the explicit step
        // would be instead of running a million of them.
        let model = s.build_model();
        let mut sys = System::new(&model, Damping::default()).map_err(|e| e.to_string())?;
        let zero = vec![0.0; model.n_free()];
        let w = sys.omega_max(&zero, &zero, 80).ok_or("the highest frequency could not be estimated")?;
        let dt = 0.8 * 2.0 / w;
        return Err(format!("not run: explicit step {dt:.2e} s, {:.1e} steps for 1 s", 1.0 / dt));
    }
    let start = std::time::Instant::now();
    let summary = run(&s, &RunOptions::default(), &mut Budget { start, limit: budget }).map_err(|e| {
        let e = e.to_string();
        if e.starts_with("stopped") {
            format!("{e} after the {budget:.0} s budget of wall time")
        } else {
            e
        }
    })?;
    let corner = summary.sensors.get("corner").map(|v| v.position).unwrap_or([f64::NAN; 3]);
    Ok((
        summary.wall_time_s,
        summary.steps.unwrap_or(0),
        summary.dt.unwrap_or(0.0),
        summary.newton_iterations.unwrap_or(0),
        corner,
    ))
}

/// The table as Markdown.
pub fn markdown(cases: &[Case], t_end: f64) -> String {
    let mut s = format!(
        "| benchmark | formulation | integrator | wall time [s] | steps | dt [s] | Newton iterations | corner at t = {t_end} s [m] |\n|---|---|---|---:|---:|---:|---:|---|\n"
    );
    for c in cases {
        match &c.result {
            Ok((wall, steps, dt, its, p)) => {
                s += &format!(
                    "| {} | {} | {} | {wall:.2} | {steps} | {dt:.3e} | {its} | ({:.4}, {:.4}, {:.4}) |\n",
                    c.benchmark,
                    c.formulation.name(),
                    c.integrator,
                    p[0],
                    p[1],
                    p[2]
                )
            }
            Err(why) => {
                s += &format!("| {} | {} | {} | {why} | | | | |\n", c.benchmark, c.formulation.name(), c.integrator)
            }
        }
    }
    s
}
