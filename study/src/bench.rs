//! `lamina bench`: the performance table (docs/PERFORMANCE.md is
//! its output). Everything is measured in one run on the machine at hand:
//!
//! - the elastic force of each formulation per element and per 25 x 25
//!   evaluation (1 and 2 threads), and the tangent per element (`lamina
//!   bench --only elements` measures this alone);
//! - the mass solve against the explicit step it belongs to;
//! - B1 (25 x 25, 1 s) with Verlet and `dt = auto`, each formulation, 1 and
//!   2 threads;
//! - B1 and B3 with generalized-alpha at `dt = 1e-3`, each formulation,
//!   with Newton iterations, factorizations and where the time went;
//! - the explicit cost per element-step and the peak memory on 25², 50²,
//!   100², 200² (each in a child process of its own, so that the peak is
//!   that mesh's), 1 and 2 threads;
//! - the cost of the outputs: the default B1 run (VTK and plots on) as a
//!   whole process against the same run with outputs off, and the bytes
//!   per VTK step (`lamina bench --only outputs` measures this alone);
//! - the speed targets, met or missed by how much.
//!
//! Times are medians of repeated measurements (element costs) or single
//! wall times (whole runs). Runs use the shipped scenarios with VTK and
//! plots off, so the time is the solver's.

use lamina::formulation::FormulationKind;
use lamina::model::{ForceWork, Model};
use lamina::run::{run, Progress, RunOptions};
use lamina::scenario::{builtin, Overrides, Scenario};
use lamina::solver::dynamics::{Damping, DynamicOptions, Energies, Integrator, Observer, System, Timings};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// Time step of the implicit runs \[s\].
pub const IMPLICIT_DT: f64 = 1e-3;
/// Meshes of the scaling study (elements per side).
pub const SCALING: [usize; 4] = [25, 50, 100, 200];
/// Thread counts compared.
pub const THREADS: [usize; 2] = [1, 2];

/// The whole report.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// The machine.
    pub machine: Machine,
    /// Simulated time of the whole runs \[s\].
    pub t_end: f64,
    /// Wall-time budget of each whole run \[s\].
    pub budget_s: f64,
    /// Element costs per formulation.
    pub element: Vec<ElementCost>,
    /// The mass solve.
    pub mass: MassCost,
    /// B1 with Verlet.
    pub explicit: Vec<RunCase>,
    /// B1 and B3 with generalized-alpha.
    pub implicit: Vec<RunCase>,
    /// Mesh scaling of the explicit step.
    pub scaling: Vec<ScalingCase>,
    /// The cost of the outputs.
    pub outputs: OutputCost,
    /// The cost of bodies and joints in the explicit step.
    pub joints: JointCost,
    /// The speed targets.
    pub targets: Vec<Target>,
}

/// What the numbers were measured on.
#[derive(Clone, Debug, Serialize)]
pub struct Machine {
    /// CPU model (`/proc/cpuinfo`).
    pub cpu: String,
    /// Logical cores available.
    pub cores: usize,
    /// Operating system and architecture.
    pub os: String,
}

/// Elastic force and tangent cost of one formulation on the B1 plate.
#[derive(Clone, Debug, Serialize)]
pub struct ElementCost {
    /// Formulation.
    pub formulation: String,
    /// Force per element, 1 thread \[ns\] (25 x 25 evaluation / 625).
    pub force_ns_per_element: f64,
    /// One 25 x 25 force evaluation, 1 thread \[us\].
    pub force_25_us_1_thread: f64,
    /// One 25 x 25 force evaluation, 2 threads \[us\].
    pub force_25_us_2_threads: f64,
    /// Force and tangent per element, assembly included, 1 thread \[us\].
    pub tangent_us_per_element: f64,
}

/// The mass solve `M^-1 b` on B1 (25 x 25).
#[derive(Clone, Debug, Serialize)]
pub struct MassCost {
    /// O(N) Kronecker solve (hinged edge) \[us\].
    pub kronecker_us: f64,
    /// Sparse Cholesky solve of the same matrix, for comparison \[us\].
    pub sparse_us: f64,
    /// B1 local-cauchy explicit step with 2 threads \[us\] (wall / steps).
    pub explicit_step_us: f64,
    /// `kronecker_us / explicit_step_us`.
    pub fraction_of_step: f64,
}

/// One whole run.
#[derive(Clone, Debug, Serialize)]
pub struct RunCase {
    /// `"B1"` or `"B3"`.
    pub benchmark: String,
    /// Formulation.
    pub formulation: String,
    /// The integrator.
    pub integrator: Integrator,
    /// Worker threads.
    pub threads: usize,
    /// `"ok"`, or why the run stopped.
    pub status: String,
    /// Wall time \[s\].
    pub wall_s: f64,
    /// Time reached \[s\].
    pub t_reached: f64,
    /// Steps.
    pub steps: usize,
    /// Time step \[s\].
    pub dt: f64,
    /// Newton iterations (implicit).
    pub newton_iterations: usize,
    /// Numeric factorizations (implicit).
    pub factorizations: usize,
    /// Conjugate-gradient iterations (implicit).
    pub krylov_iterations: usize,
    /// Run with `dt = "auto"`.
    pub auto: bool,
    /// Steps rejected (`dt = auto`).
    pub rejected_steps: usize,
    /// The `corner` sensor's position at the end \[m\].
    pub corner: Option<[f64; 3]>,
    /// Where the time went (implicit).
    pub timings: Option<Timings>,
}

/// Explicit step cost on one mesh.
#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct ScalingCase {
    /// Elements per side.
    pub n: usize,
    /// Worker threads.
    pub threads: usize,
    /// Steps timed.
    pub steps: usize,
    /// Wall time per element and step \[ns\].
    pub ns_per_element_step: f64,
    /// Peak resident memory of the process \[MiB\] (`VmHWM`).
    pub peak_mib: f64,
}

/// The explicit step of B1 (local-cauchy, 2 threads, dt = 5e-5 s fixed)
/// with bodies and joints against plain B1: medians of [`OUTPUT_REPEATS`]
/// in-process runs of [`JOINT_STEPS`] steps each, taken in turn.
#[derive(Clone, Debug, Serialize)]
pub struct JointCost {
    /// Plain B1, per step \[us\].
    pub plain_us: f64,
    /// B1 and a body on a revolute joint to ground, per step \[us\].
    pub body_us: f64,
    /// B1 hinged at x0 to a body (a hinge joint in place of the support),
    /// the body on a revolute joint to ground about the edge line, per step \[us\].
    pub hinged_us: f64,
    /// `body_us / plain_us`.
    pub body_ratio: f64,
    /// `hinged_us / plain_us`.
    pub hinged_ratio: f64,
}

/// The [`JointCost`] table as Markdown.
pub fn joint_markdown(j: &JointCost) -> String {
    format!(
        "B1, local-cauchy, 2 threads, dt = 5e-5 s, {JOINT_STEPS} steps, medians of {OUTPUT_REPEATS} runs:\n\n\
         | run | per step [us] | against plain B1 |\n|---|---:|---:|\n\
         | plain B1 | {:.1} | 1.000 |\n\
         | B1 and a body on a revolute joint to ground | {:.1} | {:.3} |\n\
         | B1 hinged to a body on a revolute joint (a hinge joint on 26 nodes in place of the support) | {:.1} | {:.3} |\n",
        j.plain_us, j.body_us, j.body_ratio, j.hinged_us, j.hinged_ratio
    )
}

/// Steps of each run of [`joint_cost`].
pub const JOINT_STEPS: usize = 2000;

/// Measure [`JointCost`].
pub fn joint_cost(scratch: &Path) -> Result<JointCost, String> {
    let dt = 5.0e-5;
    let base = builtin("b1")
        .expect("b1 is built in")
        .replace("dt = \"auto\"", &format!("dt = {dt:e}"))
        .replace("vtk = true", "vtk = false")
        .replace("plots = true", "plots = false");
    let support = "[[support]]\nkind = \"hinged\"\nedge = \"x0\"\n";
    if !base.contains(support) {
        return Err("the B1 file has changed: its hinged support is not where the joint cost expects it".into());
    }
    let body = "\n[[body]]\nname = \"arm\"\nmass = 0.5\ninertia = [1.0e-3, 1.0e-3, 1.0e-3]\nposition = [-0.2, 0.15, -0.1]\n\n\
                [[joint]]\nname = \"axle\"\nkind = \"revolute\"\na = { body = \"arm\" }\nat = [-0.2, 0.15, 0.0]\naxis = [0.0, 1.0, 0.0]\n\n";
    let hinged = "\n[[body]]\nname = \"shaft\"\nmass = 0.5\ninertia = [1.0e-3, 1.0e-3, 1.0e-3]\nposition = [0.0, 0.15, 0.0]\n\n\
                  [[joint]]\nname = \"root\"\nkind = \"hinge\"\na = { plate = \"plate\", edge = \"x0\" }\nb = { body = \"shaft\" }\n\n\
                  [[joint]]\nname = \"axle\"\nkind = \"revolute\"\na = { body = \"shaft\" }\nat = [0.0, 0.15, 0.0]\naxis = [0.0, 1.0, 0.0]\n\n";
    let variants = [base.clone(), base.replace(support, &format!("{support}{body}")), base.replace(support, hinged)];
    let t_end = JOINT_STEPS as f64 * dt;
    let mut times = vec![Vec::new(); variants.len()];
    for _ in 0..OUTPUT_REPEATS {
        for (k, text) in variants.iter().enumerate() {
            let o = Overrides {
                formulation: Some("local-cauchy".into()),
                t_end: Some(t_end),
                out: Some(scratch.join(format!("joint-cost-{k}"))),
                ..Default::default()
            };
            let s = Scenario::parse_with(text, "b1", &o).map_err(|e| e.to_string())?;
            let summary = run(&s, &RunOptions { threads: Some(2), ..Default::default() }, &mut lamina::run::Silent)
                .map_err(|e| e.to_string())?;
            times[k].push(summary.wall_time_s / summary.steps.unwrap_or(1).max(1) as f64 * 1e6);
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (plain_us, body_us, hinged_us) = (median(&mut times[0]), median(&mut times[1]), median(&mut times[2]));
    Ok(JointCost { plain_us, body_us, hinged_us, body_ratio: body_us / plain_us, hinged_ratio: hinged_us / plain_us })
}

/// The default B1 run (25 x 25, 1 s, local-cauchy, Verlet) as a whole
/// process, with its outputs as shipped (CSV, VTK, plots) and with VTK and
/// plots off: medians of [`OUTPUT_REPEATS`] runs each, taken in turn.
#[derive(Clone, Debug, Serialize)]
pub struct OutputCost {
    /// Median wall time with outputs on \[s\].
    pub on_s: f64,
    /// Median wall time with VTK and plots off \[s\].
    pub off_s: f64,
    /// `on_s / off_s`.
    pub ratio: f64,
    /// VTK steps written by one run.
    pub vtk_steps: usize,
    /// Mean size of a `.vtu` file \[bytes\].
    pub bytes_per_vtk_step: f64,
}

/// Runs of each kind in [`output_cost`].
pub const OUTPUT_REPEATS: usize = 5;

/// Measure [`OutputCost`] with the `lamina` binary `exe`, in `scratch`.
pub fn output_cost(exe: &Path, scratch: &Path) -> Result<OutputCost, String> {
    std::fs::create_dir_all(scratch).map_err(|e| format!("cannot create {}: {e}", scratch.display()))?;
    let off = scratch.join("b1-outputs-off.toml");
    let text = builtin("b1")
        .expect("b1 is built in")
        .replace("vtk = true", "vtk = false")
        .replace("plots = true", "plots = false");
    std::fs::write(&off, text).map_err(|e| format!("cannot write {}: {e}", off.display()))?;
    let timed = |args: &[&str]| -> Result<f64, String> {
        let start = Instant::now();
        let out = std::process::Command::new(exe)
            .args(args)
            .output()
            .map_err(|e| format!("cannot start {}: {e}", exe.display()))?;
        if !out.status.success() {
            return Err(String::from_utf8_lossy(&out.stderr).trim().to_string());
        }
        Ok(start.elapsed().as_secs_f64())
    };
    let on_dir = scratch.join("b1-outputs-on");
    let off_dir = scratch.join("b1-outputs-off");
    let (on_dir_s, off_dir_s) = (on_dir.display().to_string(), off_dir.display().to_string());
    let off_s = off.display().to_string();
    let (mut on, mut offs) = (Vec::new(), Vec::new());
    for _ in 0..OUTPUT_REPEATS {
        on.push(timed(&["run", "--out", &on_dir_s])?);
        offs.push(timed(&["run", &off_s, "--out", &off_dir_s])?);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (on_s, off_s) = (median(&mut on), median(&mut offs));
    let sizes: Vec<u64> = std::fs::read_dir(&on_dir)
        .map_err(|e| format!("cannot read {}: {e}", on_dir.display()))?
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with(".vtu"))
        .filter_map(|e| e.metadata().ok().map(|m| m.len()))
        .collect();
    let vtk_steps = sizes.len();
    let bytes_per_vtk_step = sizes.iter().sum::<u64>() as f64 / vtk_steps.max(1) as f64;
    Ok(OutputCost { on_s, off_s, ratio: on_s / off_s, vtk_steps, bytes_per_vtk_step })
}

/// The output-cost table (Markdown).
pub fn output_markdown(c: &OutputCost) -> String {
    format!(
        "| B1 default run (25 x 25, 1 s) | wall time [s], median of {OUTPUT_REPEATS} |\n|---|---:|\n| outputs on (CSV, VTK, plots) | {:.3} |\n| VTK and plots off | {:.3} |\n| ratio on / off | {:.3} |\n\n{} VTK steps of {:.0} bytes each on average.\n",
        c.on_s, c.off_s, c.ratio, c.vtk_steps, c.bytes_per_vtk_step
    )
}

/// One speed target.
#[derive(Clone, Debug, Serialize)]
pub struct Target {
    /// What is measured.
    pub what: String,
    /// The measured value.
    pub value: f64,
    /// The limit.
    pub limit: f64,
    /// `<=` or `>=`.
    pub sense: String,
    /// Whether it is met.
    pub met: bool,
}

/// Stops a run that exceeds a wall-time budget.
struct Budget {
    start: Instant,
    limit: f64,
}

impl Progress for Budget {
    fn update(&mut self, _t: f64, _steps: usize) -> bool {
        self.start.elapsed().as_secs_f64() < self.limit
    }
}

/// The B1 scenario (or `name`) with VTK and plots off, outputs under `dir`.
/// The shipped benchmark `name` with `overrides`, outputs off; `auto` sets
/// `dt = "auto"`.
fn scenario(name: &str, overrides: Overrides, auto: bool) -> Result<Scenario, String> {
    let src = builtin(name).expect("built in");
    let src = if auto {
        src.lines().map(|l| if l.starts_with("dt = ") { "dt = \"auto\"" } else { l }).collect::<Vec<_>>().join("\n")
    } else {
        src.to_string()
    };
    let mut s = Scenario::parse_with(&src, name, &overrides).map_err(|e| e.to_string())?;
    s.output.vtk = false;
    s.output.plots = false;
    Ok(s)
}

/// A large-deformation state of the B1 plate: swung down about its hinge
/// and bent (the state at which element costs are measured).
pub fn deformed_state(model: &Model) -> Vec<f64> {
    let mut u = vec![0.0; model.q_ref.len()];
    let l = model.plates[0].mesh.lx;
    for n in 0..model.plates[0].mesh.n_nodes() {
        let (x, y) = model.plates[0].mesh.node_material(n);
        let angle = 1.2 * x / l;
        u[12 * n] = l * (angle.sin() / 1.2) * (x / l) - x + 0.01 * y;
        u[12 * n + 2] = -0.2 * x * angle.sin();
        u[12 * n + 3] = angle.cos() - 1.0;
        u[12 * n + 5] = -angle.sin();
    }
    u
}

/// Median wall time [s] of `f` over `samples` batches of `reps` calls.
fn median_time(samples: usize, reps: usize, mut f: impl FnMut()) -> f64 {
    f();
    let mut t: Vec<f64> = (0..samples)
        .map(|_| {
            let c = Instant::now();
            for _ in 0..reps {
                f();
            }
            c.elapsed().as_secs_f64() / reps as f64
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a thread pool")
}

/// Element costs of every formulation on the B1 plate, 25 x 25.
pub fn element_costs() -> Result<Vec<ElementCost>, String> {
    let mut out = Vec::new();
    for kind in FormulationKind::ALL {
        let s = scenario("b1", Overrides { formulation: Some(kind.name().into()), ..Default::default() }, false)?;
        let model = s.build_model();
        let u = deformed_state(&model);
        let mut f = vec![0.0; u.len()];
        let mut work = ForceWork::new(&model);
        let n = model.plates[0].mesh.n_elements() as f64;
        let force = |threads: usize, f: &mut Vec<f64>, work: &mut ForceWork| {
            pool(threads).install(|| {
                median_time(15, 20, || {
                    std::hint::black_box(model.elastic_force_with(&u, f, work));
                })
            })
        };
        let t1 = force(1, &mut f, &mut work);
        let t2 = force(2, &mut f, &mut work);
        let mut k = model.new_tangent();
        let tk = pool(1).install(|| {
            median_time(5, 1, || {
                model.elastic_tangent(&u, &mut f, &mut k);
            })
        });
        out.push(ElementCost {
            formulation: kind.name().into(),
            force_ns_per_element: t1 / n * 1e9,
            force_25_us_1_thread: t1 * 1e6,
            force_25_us_2_threads: t2 * 1e6,
            tangent_us_per_element: tk / n * 1e6,
        });
    }
    Ok(out)
}

/// The Kronecker and sparse mass solves on B1 (25 x 25) \[us\].
pub fn mass_solves() -> Result<(f64, f64), String> {
    let s = scenario("b1", Overrides::default(), false)?;
    let model = s.build_model();
    let mut sys = System::new(&model, Damping::default()).map_err(|e| e.to_string())?;
    assert!(sys.kronecker_mass(), "B1's hinged edge keeps the Kronecker form");
    let b: Vec<f64> = (0..model.n_free()).map(|i| ((i as f64) * 0.37).sin()).collect();
    let mut x = b.clone();
    let kron = median_time(15, 50, || {
        x.copy_from_slice(&b);
        sys.solve_mass(&mut x).expect("positive definite");
    });
    let sparse = lamina::solver::linear::cholesky(&model.mass_matrix()).map_err(|e| e.to_string())?;
    let chol = median_time(15, 10, || {
        x.copy_from_slice(&b);
        sparse.solve(&mut x).expect("positive definite");
    });
    Ok((kron * 1e6, chol * 1e6))
}

/// One whole run of a shipped benchmark.
/// `dt`: the step; `None` runs with `dt = "auto"`.
#[allow(clippy::too_many_arguments)]
pub fn whole_run(
    bench: &str,
    kind: FormulationKind,
    integrator: Integrator,
    threads: usize,
    dt: Option<f64>,
    t_end: f64,
    budget: f64,
    scratch: &Path,
) -> RunCase {
    let name = bench.to_lowercase();
    let step = dt.map_or("auto".to_string(), |d| format!("{d:e}"));
    let dir = scratch.join(format!("{name}-{}-{integrator}-{threads}-{step}", kind.name()));
    let overrides = Overrides {
        formulation: Some(kind.name().into()),
        integrator: Some(integrator.to_string()),
        t_end: Some(t_end),
        dt,
        out: Some(dir),
        ..Default::default()
    };
    let mut case = RunCase {
        benchmark: bench.into(),
        formulation: kind.name().into(),
        integrator,
        threads,
        status: "ok".into(),
        wall_s: 0.0,
        t_reached: 0.0,
        steps: 0,
        dt: 0.0,
        newton_iterations: 0,
        factorizations: 0,
        krylov_iterations: 0,
        auto: dt.is_none(),
        rejected_steps: 0,
        corner: None,
        timings: None,
    };
    let s = match scenario(&name, overrides, dt.is_none()) {
        Ok(s) => s,
        Err(e) => {
            case.status = e;
            return case;
        }
    };
    let start = Instant::now();
    let opts = RunOptions { threads: Some(threads), ..Default::default() };
    match run(&s, &opts, &mut Budget { start, limit: budget }) {
        Ok(summary) => {
            case.wall_s = summary.wall_time_s;
            case.t_reached = summary.t.unwrap_or(0.0);
            case.steps = summary.steps.unwrap_or(0);
            case.dt = summary.dt.unwrap_or(0.0);
            case.newton_iterations = summary.newton_iterations.unwrap_or(0);
            case.factorizations = summary.factorizations.unwrap_or(0);
            case.krylov_iterations = summary.krylov_iterations.unwrap_or(0);
            case.rejected_steps = summary.rejected_steps.unwrap_or(0);
            case.corner = summary.sensors.get("corner").map(|r| r.position);
            case.timings = summary.timings;
        }
        Err(e) => {
            case.wall_s = start.elapsed().as_secs_f64();
            // The run's own summary says how far it got.
            let path = s.output.dir.join("summary.json");
            if let Some(v) =
                std::fs::read_to_string(path).ok().and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            {
                case.t_reached = v["t"].as_f64().unwrap_or(0.0);
                case.steps = v["steps"].as_u64().unwrap_or(0) as usize;
            }
            let e = e.to_string();
            case.status = if e.starts_with("stopped") { format!("stopped by the {budget:.0} s budget") } else { e };
        }
    }
    case
}

/// Ignores the integrator's outputs.
struct Quiet;

impl<S> Observer<S> for Quiet {
    fn output(&mut self, _t: f64, _x: &[f64], _v: &[f64], _e: &Energies) -> Result<(), String> {
        Ok(())
    }
}

/// The explicit step cost on B1 with `n x n` local-cauchy elements and
/// `threads` threads, in this process: `steps` Verlet steps at half the
/// stability limit, timed without setup and outputs.
pub fn scaling_case(n: usize, threads: usize) -> Result<ScalingCase, String> {
    let elements = n * n;
    let steps = (2_500_000 / elements).max(40);
    let s = scenario("b1", Overrides { elements: Some((n as i64, n as i64)), ..Default::default() }, false)?;
    let model = s.build_model();
    pool(threads).install(|| {
        let mut sys = System::new(&model, Damping::default()).map_err(|e| e.to_string())?;
        let nf = model.n_free();
        let (mut x, mut v) = (vec![0.0; nf], vec![0.0; nf]);
        let w = sys.omega_max(&x, &v, 40).ok_or("the highest frequency could not be estimated")?;
        let dt = 0.5 * 2.0 / w;
        let t_end = steps as f64 * dt;
        let opts = DynamicOptions { t_end, dt: Some(dt), every: Some(t_end), ..Default::default() };
        let clock = Instant::now();
        let stats = lamina::solver::verlet::integrate(&mut sys, &mut x, &mut v, &opts, &mut Quiet, None)
            .map_err(|e| e.to_string())?;
        let wall = clock.elapsed().as_secs_f64();
        Ok(ScalingCase {
            n,
            threads,
            steps: stats.steps,
            ns_per_element_step: wall / (stats.steps as f64 * elements as f64) * 1e9,
            peak_mib: peak_memory_mib(),
        })
    })
}

/// Peak resident memory of this process \[MiB\] (`VmHWM` of
/// `/proc/self/status`; 0 where that is not available).
pub fn peak_memory_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(0.0, |kib| kib / 1024.0)
}

/// Run one scaling case in a child process (`lamina bench --scaling N
/// --threads T`), so that its memory peak is its own.
fn scaling_child(exe: &Path, n: usize, threads: usize) -> Result<ScalingCase, String> {
    let out = std::process::Command::new(exe)
        .args(["bench", "--scaling", &n.to_string(), "--threads", &threads.to_string()])
        .output()
        .map_err(|e| format!("cannot start {}: {e}", exe.display()))?;
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).trim().to_string());
    }
    serde_json::from_slice(&out.stdout).map_err(|e| format!("scaling case {n}: {e}"))
}

/// Measure everything; `exe` is the `lamina` binary (for the scaling
/// children), `scratch` a directory for the runs' outputs. `log` receives
/// one line per finished measurement.
pub fn measure(
    t_end: f64,
    budget: f64,
    exe: &Path,
    scratch: &Path,
    log: &mut dyn FnMut(&str),
) -> Result<Report, String> {
    let machine = Machine {
        cpu: std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("model name"))
                    .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
            })
            .unwrap_or_else(|| "unknown".into()),
        cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
        os: format!("{} {}", std::env::consts::OS, std::env::consts::ARCH),
    };
    let element = element_costs()?;
    log("element costs");
    let (kronecker_us, sparse_us) = mass_solves()?;
    log("mass solves");
    let mut explicit = Vec::new();
    for kind in FormulationKind::ALL {
        for threads in THREADS {
            explicit.push(whole_run("B1", kind, Integrator::Verlet, threads, None, t_end, budget, scratch));
            log(&format!("B1 verlet {} {threads} thread(s)", kind.name()));
        }
    }
    let mut implicit = Vec::new();
    let ga = Integrator::GeneralizedAlpha;
    for bench in ["B1", "B3"] {
        for kind in FormulationKind::ALL {
            implicit.push(whole_run(bench, kind, ga, 2, Some(IMPLICIT_DT), t_end, budget, scratch));
            log(&format!("{bench} generalized-alpha {}", kind.name()));
        }
        implicit.push(whole_run(bench, FormulationKind::LocalCauchy, ga, 1, Some(IMPLICIT_DT), t_end, budget, scratch));
        log(&format!("{bench} generalized-alpha local-cauchy, 1 thread"));
    }
    implicit.push(whole_run("B3", FormulationKind::LocalCauchy, ga, 2, None, t_end, budget, scratch));
    log("B3 generalized-alpha local-cauchy, dt = auto");
    let mut scaling = Vec::new();
    for n in SCALING {
        for threads in THREADS {
            scaling.push(scaling_child(exe, n, threads)?);
            log(&format!("scaling {n} x {n}, {threads} thread(s)"));
        }
    }
    let outputs = output_cost(exe, &scratch.join("outputs"))?;
    log("output cost");
    let joints = joint_cost(&scratch.join("joints"))?;
    log("joint cost");
    let step = explicit
        .iter()
        .find(|c| c.formulation == "local-cauchy" && c.threads == 2 && c.steps > 0)
        .map_or(f64::NAN, |c| c.wall_s / c.steps as f64 * 1e6);
    let mass = MassCost { kronecker_us, sparse_us, explicit_step_us: step, fraction_of_step: kronecker_us / step };
    let mut report = Report {
        machine,
        t_end,
        budget_s: budget,
        element,
        mass,
        explicit,
        implicit,
        scaling,
        outputs,
        joints,
        targets: Vec::new(),
    };
    report.targets = targets(&report);
    Ok(report)
}

/// The speed targets against the report.
pub fn targets(r: &Report) -> Vec<Target> {
    let mut out = Vec::new();
    let mut push = |what: String, value: f64, limit: f64, at_most: bool| {
        let met = if at_most { value <= limit } else { value >= limit };
        out.push(Target { what, value, limit, sense: if at_most { "<=" } else { ">=" }.into(), met });
    };
    let full = |c: &RunCase| if c.status == "ok" { c.wall_s } else { f64::INFINITY };
    for threads in THREADS {
        if let Some(c) = r.explicit.iter().find(|c| c.formulation == "local-cauchy" && c.threads == threads) {
            let limit = if threads == 2 { 2.0 } else { 4.0 };
            push(format!("B1 explicit, local-cauchy, {threads} thread(s): wall time [s]"), full(c), limit, true);
        }
    }
    let cost = |f: &str| r.element.iter().find(|e| e.formulation == f).map_or(f64::NAN, |e| e.force_ns_per_element);
    push(
        "elastic force per element, continuum / local-cauchy".into(),
        cost("continuum") / cost("local-cauchy"),
        10.0,
        false,
    );
    push("mass solve / explicit step on 25 x 25 (2 threads)".into(), r.mass.fraction_of_step, 0.05, true);
    for threads in THREADS {
        let at = |n: usize| {
            r.scaling.iter().find(|c| c.n == n && c.threads == threads).map_or(f64::NAN, |c| c.ns_per_element_step)
        };
        push(format!("explicit cost per element-step, 200² / 25², {threads} thread(s)"), at(200) / at(25), 1.5, true);
    }
    push("B1 default run, wall time with outputs on / off".into(), r.outputs.ratio, 1.15, true);
    push("B1 explicit with a body on a revolute joint / plain, time per step".into(), r.joints.body_ratio, 1.3, true);
    let peak = r.scaling.iter().filter(|c| c.n == 200).map(|c| c.peak_mib).fold(0.0, f64::max);
    push("peak memory on 200 x 200 [MiB]".into(), peak, 1024.0, true);
    for (bench, formulation, limit) in [
        ("B1", "local-cauchy", 30.0),
        ("B3", "local-cauchy", 30.0),
        ("B3", "continuum", 90.0),
        ("B1", "continuum", 45.0),
    ] {
        if let Some(c) = implicit_case(r, bench, formulation, 2, false) {
            push(
                format!("{bench} implicit (generalized-alpha, dt = 1e-3), {formulation}: wall time [s]"),
                full(c),
                limit,
                true,
            );
        }
    }
    if let (Some(a), Some(f)) =
        (implicit_case(r, "B3", "local-cauchy", 2, true), implicit_case(r, "B3", "local-cauchy", 2, false))
    {
        push(
            "B3 local-cauchy, dt = auto: corner apart from dt = 1e-3 [mm]".into(),
            corner_gap(a, f).map_or(f64::INFINITY, |d| 1e3 * d),
            2.0,
            true,
        );
        push("B3 local-cauchy, dt = auto / dt = 1e-3: wall time".into(), full(a) / full(f), 0.6, true);
    }
    out
}

/// The implicit run of `bench` with `formulation` on `threads` threads,
/// with `dt = auto` or the fixed step.
fn implicit_case<'a>(r: &'a Report, bench: &str, formulation: &str, threads: usize, auto: bool) -> Option<&'a RunCase> {
    r.implicit
        .iter()
        .find(|c| c.benchmark == bench && c.formulation == formulation && c.threads == threads && c.auto == auto)
}

/// The distance between the corners of two runs at their end [m].
fn corner_gap(a: &RunCase, b: &RunCase) -> Option<f64> {
    let (p, q) = (a.corner?, b.corner?);
    (a.status == "ok" && b.status == "ok")
        .then(|| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt())
}

fn run_rows(cases: &[RunCase]) -> String {
    let mut s = String::from(
        "| benchmark | formulation | integrator | threads | wall time [s] | t reached [s] | steps (rejected) | dt [s] | Newton iterations | factorizations | CG iterations | status |\n|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|\n",
    );
    for c in cases {
        s += &format!(
            "| {} | {} | {} | {} | {:.2} | {:.3} | {} ({}) | {} | {} | {} | {} | {} |\n",
            c.benchmark,
            c.formulation,
            c.integrator,
            c.threads,
            c.wall_s,
            c.t_reached,
            c.steps,
            c.rejected_steps,
            if c.auto && c.integrator != Integrator::Verlet { "auto".to_string() } else { format!("{:.3e}", c.dt) },
            c.newton_iterations,
            c.factorizations,
            c.krylov_iterations,
            c.status
        );
    }
    s
}

/// The element-cost table ([`element_costs`]) as Markdown.
pub fn element_markdown(element: &[ElementCost]) -> String {
    let mut s = String::from("| formulation | force per element [ns] | 25² force, 1 thread [us] | 25² force, 2 threads [us] | force + tangent per element, assembled [us] |\n|---|---:|---:|---:|---:|\n");
    for e in element {
        s += &format!(
            "| {} | {:.0} | {:.1} | {:.1} | {:.2} |\n",
            e.formulation,
            e.force_ns_per_element,
            e.force_25_us_1_thread,
            e.force_25_us_2_threads,
            e.tangent_us_per_element
        );
    }
    s
}

/// The report as Markdown (docs/PERFORMANCE.md).
pub fn markdown(r: &Report) -> String {
    let mut s = String::from("# Performance\n\n");
    s += "Generated by `cargo run --release -- bench --out docs/PERFORMANCE.md --json docs/performance.json`; every number below comes from that one run.\n\n";
    s += &format!(
        "Machine: {} ({} logical cores, {}). Whole runs: {} s of simulated time, {:.0} s wall-time budget each. Element costs are medians of 15 batches.\n\n",
        r.machine.cpu, r.machine.cores, r.machine.os, r.t_end, r.budget_s
    );
    s += "## Targets\n\n| target | measured | limit | met |\n|---|---:|---:|---|\n";
    for t in &r.targets {
        s += &format!(
            "| {} | {:.3} | {} {} | {} |\n",
            t.what,
            t.value,
            t.sense,
            t.limit,
            if t.met { "yes" } else { "**no**" }
        );
    }
    s += "\n## Elastic force and tangent on the B1 plate (25 x 25, large deformation)\n\n";
    s += &element_markdown(&r.element);
    s += &format!(
        "\n## Mass solve (B1, 25 x 25)\n\nKronecker (two banded 1-D solves): {:.1} us; sparse Cholesky of the same matrix: {:.1} us; B1 explicit step (local-cauchy, 2 threads): {:.1} us, of which the mass solve is {:.1} %.\n",
        r.mass.kronecker_us,
        r.mass.sparse_us,
        r.mass.explicit_step_us,
        100.0 * r.mass.fraction_of_step
    );
    s += "\n## B1, explicit (Verlet, dt = auto)\n\n";
    s += &run_rows(&r.explicit);
    s += "\n## B1 and B3, implicit (generalized-alpha, dt = 1e-3 unless auto)\n\n";
    s += &run_rows(&r.implicit);
    s += "\nWhere the implicit wall time went [s] (solves: direct and conjugate gradients):\n\n| benchmark | formulation | threads | dt | tangents | factorizations | solves | forces |\n|---|---|---:|---|---:|---:|---:|---:|\n";
    for c in &r.implicit {
        if let Some(t) = &c.timings {
            s += &format!(
                "| {} | {} | {} | {} | {:.2} | {:.2} | {:.2} | {:.2} |\n",
                c.benchmark,
                c.formulation,
                c.threads,
                if c.auto { "auto" } else { "1e-3" },
                t.tangent_s,
                t.factorization_s,
                t.solve_s,
                t.force_s
            );
        }
    }
    if let (Some(a), Some(f)) =
        (implicit_case(r, "B3", "local-cauchy", 2, true), implicit_case(r, "B3", "local-cauchy", 2, false))
    {
        s += &format!(
            "\nB3, local-cauchy: dt = auto (analysis.tolerance default) against dt = 1e-3: {:.2} s against {:.2} s ({:.2}x), the corner {} apart at the end.\n",
            a.wall_s,
            f.wall_s,
            a.wall_s / f.wall_s,
            corner_gap(a, f).map_or("(not reached)".to_string(), |d| format!("{:.3} mm", 1e3 * d))
        );
    }
    s += "\n## Mesh scaling of the explicit step (B1 plate, local-cauchy)\n\n| mesh | threads | steps timed | cost per element-step [ns] | peak memory [MiB] |\n|---|---:|---:|---:|---:|\n";
    for c in &r.scaling {
        s += &format!(
            "| {0} x {0} | {1} | {2} | {3:.1} | {4:.0} |\n",
            c.n, c.threads, c.steps, c.ns_per_element_step, c.peak_mib
        );
    }
    s += "\n## Output cost\n\n";
    s += &output_markdown(&r.outputs);
    s += "\n## Bodies and joints in the explicit step\n\n";
    s += &joint_markdown(&r.joints);
    s += READING;
    s
}

/// How to read the tables (no numbers: those are in the tables).
const READING: &str = "
## Reading

- **Explicit path.** A step is one elastic force evaluation, one mass
  solve and a few vector updates. The local Cauchy force of a block of 64
  elements is two matrix–matrix products (membrane 32 x 32 and bending
  16 x 16 stiffness times the local coordinates of the block, one column per
  element) between the frame kinematics and the transformation back to the
  global coordinates; rayon runs the blocks in parallel and every node sums
  the forces of its elements in a fixed order, so that 1 and 2 threads give
  the same bits (tested). The mass matrix is applied and inverted in its
  Kronecker form, O(N); no sparse matrix is built for an explicit run with
  structured supports, which is what keeps the 200 x 200 run small.
- **What limits it.** Per element, the frame kinematics and the
  transformation (including the frame-spin term of the seed's method) cost
  about as much as the stiffness products; the serial remainder of a step
  (mass solve, vector updates, the stability estimate refreshed every 200
  steps) is what keeps 2 threads from halving the time.
- **Implicit path.** Generalized-alpha keeps the symbolic factorization for
  the run (nested dissection of the node grid, supernodal Cholesky,
  `solver::linear`) and reuses numeric factorizations (rule in
  `solver::generalized_alpha`). B1's soft plate carries factorizations over
  many steps, turned by the Kabsch rotation of the plate. B3's stiff
  membrane turns its stiff directions with every step, so that a
  factorization one step old does not reduce the residual at all: each
  step factorizes its tangent at the predictor, and a second tangent in a
  step is solved by conjugate gradients preconditioned by the first (a
  factorization costs about 14 triangular solves here, so conjugate
  gradients in every step lost on 25 x 25; they win on 50 x 50). What is
  left per B3 step is one tangent, one factorization and five to six
  Newton corrections (a triangular solve and a force each). `dt = auto`
  on B3 is limited by Newton, not by its error: the iteration needs more
  corrections and tangents per step as the step grows, so that the step
  the error allows saves little. A residual that stalls at its round-off
  floor above the tolerance is accepted (below 1e-5) once two corrections
  in a row on a tangent of the step no longer cut it. faer's parallel
  factorization was slower than the sequential one on this machine.
- **Mass solve.** Its banded substitutions run over all right-hand sides
  at once; what is left is the scatter into the Kronecker arrangement, one
  transposition and the gather, memory-bound passes over the vector.
- To profile a case yourself: `perf record -g target/release/lamina run
  examples/b3.toml` and `perf report`.
";
