//! The `lamina` command: parse, build, run, report — no science here.

use clap::{Parser, Subcommand};
use lamina::run::{run, Progress, RunError, RunOptions};
use lamina::scenario::{builtin, Overrides, Scenario};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Thin flexible plates: ANCF plate elements, static, dynamic and modal analysis.
#[derive(Parser)]
#[command(name = "lamina", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario file (without one: the seed's benchmark B1, the hinged
    /// plate falling under gravity).
    Run {
        /// The scenario file (TOML).
        scenario: Option<PathBuf>,
        /// Override model.formulation.
        #[arg(long)]
        formulation: Option<String>,
        /// Override plate.elements, as NX,NY.
        #[arg(long, value_parser = parse_elements)]
        elements: Option<(i64, i64)>,
        /// Override analysis.dt [s].
        #[arg(long)]
        dt: Option<f64>,
        /// Override analysis.t_end [s].
        #[arg(long = "t-end")]
        t_end: Option<f64>,
        /// Override analysis.integrator ("verlet" | "generalized-alpha").
        #[arg(long)]
        integrator: Option<String>,
        /// Override output.dir.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Set any value of the file by its dotted key, e.g.
        /// `--set material.youngs_modulus=2e5` or `--set joint.root.stiffness=5`
        /// (arrays of tables by name or as `support[0].edge`); repeatable,
        /// in order, checked like the file.
        #[arg(long = "set", value_name = "KEY=VALUE", value_parser = lamina::scenario::set::split)]
        sets: Vec<(String, String)>,
        /// Print every solver iteration.
        #[arg(long, short)]
        verbose: bool,
        /// Worker threads (default: RAYON_NUM_THREADS, else one per core);
        /// the results do not depend on it.
        #[arg(long)]
        threads: Option<usize>,
        /// Go on with the run in DIR from its last checkpoint
        /// (`output.checkpoint_every`); no scenario or overrides with it.
        #[arg(long, value_name = "DIR", conflicts_with_all = ["scenario", "formulation", "elements", "dt", "t_end", "out", "integrator", "sets"])]
        resume: Option<PathBuf>,
    },
    /// Wall times of B1 and B3 for every formulation and integrator.
    Bench {
        /// Simulated time of each run [s] (the benchmarks use 1).
        #[arg(long = "t-end", default_value_t = 1.0)]
        t_end: f64,
        /// Wall-time budget of each run [s]; a longer run is stopped and reported.
        #[arg(long, default_value_t = 150.0)]
        budget: f64,
        /// Also write the Markdown report to this file (docs/PERFORMANCE.md).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also write the measurements as JSON to this file.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Internal: measure one mesh of the scaling study (elements per
        /// side) in this process and print it as JSON.
        #[arg(long, hide = true)]
        scaling: Option<usize>,
        /// Threads of the `--scaling` case.
        #[arg(long, hide = true, default_value_t = 1)]
        threads: usize,
        /// Measure one part only and print its table: "outputs" (the
        /// default B1 run with and without VTK and plots), "elements"
        /// (elastic force and tangent per element on the B1 plate) or
        /// "joints" (the explicit step with bodies and joints).
        #[arg(long, value_parser = ["outputs", "elements", "joints"])]
        only: Option<String>,
    },
    /// Mesh convergence of benchmarks S4 and S5 for every formulation
    /// (the table of docs/CONVERGENCE.md).
    Convergence {
        /// Also write the table to this file.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Every reference problem of BENCHMARKS.md with every formulation
    /// against its reference: writes the report (docs/VALIDATION.md) and its
    /// convergence plots; fails if a case fails.
    Validate {
        /// The subset that CI runs (checked meshes only, no B1 mesh study, of B2 only the energy balance).
        #[arg(long)]
        quick: bool,
        /// Write the report to this file [default: docs/VALIDATION.md; with
        /// --quick, no file unless given].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Folder of the convergence plots [default: validation/ beside the report].
        #[arg(long)]
        plots: Option<PathBuf>,
    },
    /// Check a scenario file and print the size of its model.
    Check {
        /// The scenario file (TOML).
        scenario: PathBuf,
    },
}

/// Ctrl-C. While a dynamic run steps (between [`Progress::start`] and
/// [`Progress::finish`]) the first one only raises a flag: the run stops
/// after its current step like a diverging run, with its outputs complete up
/// to the last output step and `summary.json` saying `"interrupted"`.
/// Anywhere else (a static solve, building the model, `bench`), and at a
/// second Ctrl-C, the process ends at once — after writing a `summary.json`
/// that says `"interrupted"` if a run was under way and had not written its
/// own. The exit status is 130 either way.
mod interrupt {
    use std::path::PathBuf;
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    use std::sync::Mutex;
    use std::time::Instant;

    /// The conventional exit status after SIGINT (128 + 2).
    pub const EXIT_STATUS: u8 = 130;

    static COUNT: AtomicUsize = AtomicUsize::new(0);
    static STEPPING: AtomicBool = AtomicBool::new(false);
    /// The run under way: its output directory, the summary to leave if it
    /// is ended at once, and its start.
    static RUN: Mutex<Option<(PathBuf, serde_json::Value, Instant)>> = Mutex::new(None);

    /// Install the handler (once, at start-up).
    pub fn install() {
        // Without a handler Ctrl-C still ends the process, only less tidily.
        let _ = ctrlc::set_handler(handler);
    }

    /// Whether Ctrl-C was pressed.
    pub fn requested() -> bool {
        COUNT.load(Ordering::SeqCst) > 0
    }

    /// A run polls [`requested`] at every step from now on (or no longer).
    pub fn stepping(on: bool) {
        STEPPING.store(on, Ordering::SeqCst);
    }

    /// A run writing into `dir` is under way; `summary` (status
    /// `"interrupted"`) is left there if it is ended at once.
    pub fn running(dir: PathBuf, summary: serde_json::Value) {
        if let Ok(mut r) = RUN.lock() {
            *r = Some((dir, summary, Instant::now()));
        }
    }

    fn handler() {
        let first = COUNT.fetch_add(1, Ordering::SeqCst) == 0;
        if first && STEPPING.load(Ordering::SeqCst) {
            return;
        }
        let mut line = "interrupted".to_string();
        if let Some((dir, mut summary, start)) = RUN.try_lock().ok().and_then(|mut r| r.take()) {
            let path = dir.join("summary.json");
            if !path.exists() {
                summary["wall_time_s"] = start.elapsed().as_secs_f64().into();
                let text = serde_json::to_string_pretty(&summary).unwrap_or_default();
                if lamina::output::write_atomic(&path, text.as_bytes()).is_ok() {
                    line = format!("interrupted: stopped at once; {} says so", path.display());
                }
            }
        }
        if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
            eprintln!();
        }
        eprintln!("{line}");
        std::process::exit(i32::from(EXIT_STATUS));
    }
}

/// A progress bar on a terminal, plain lines every few seconds otherwise.
struct Bar {
    bar: Option<indicatif::ProgressBar>,
    t_end: f64,
    start: Instant,
    last_line: Instant,
}

impl Bar {
    fn new() -> Self {
        let now = Instant::now();
        Self { bar: None, t_end: 1.0, start: now, last_line: now }
    }

    fn message(&self, t: f64, steps: usize) -> String {
        let wall = self.start.elapsed().as_secs_f64().max(1e-9);
        let rate = steps as f64 / wall;
        let eta = if t > 0.0 { wall * (self.t_end - t) / t } else { f64::NAN };
        format!("t = {t:.4} s of {:.4} s, {rate:.0} steps/s, ETA {eta:.1} s", self.t_end)
    }
}

impl Progress for Bar {
    fn start(&mut self, t_end: f64) {
        interrupt::stepping(true);
        self.t_end = t_end;
        self.start = Instant::now();
        self.last_line = self.start;
        if std::io::stderr().is_terminal() {
            let bar = indicatif::ProgressBar::new(1000);
            if let Ok(style) = indicatif::ProgressStyle::with_template("{bar:40} {msg}") {
                bar.set_style(style);
            }
            self.bar = Some(bar);
        }
    }

    fn update(&mut self, t: f64, steps: usize) -> bool {
        if interrupt::requested() {
            return false;
        }
        match &self.bar {
            Some(bar) => {
                if steps % 16 == 0 || t >= self.t_end {
                    bar.set_position((1000.0 * t / self.t_end) as u64);
                    bar.set_message(self.message(t, steps));
                }
            }
            None => {
                if self.last_line.elapsed() > Duration::from_secs(5) {
                    eprintln!("{}", self.message(t, steps));
                    self.last_line = Instant::now();
                }
            }
        }
        true
    }

    fn finish(&mut self) {
        interrupt::stepping(false);
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
    }
}

fn parse_elements(s: &str) -> Result<(i64, i64), String> {
    let (a, b) = s.split_once(',').ok_or_else(|| format!("expected NX,NY (e.g. 25,25), got '{s}'"))?;
    let p = |v: &str| v.trim().parse::<i64>().map_err(|_| format!("expected whole numbers NX,NY, got '{s}'"));
    Ok((p(a)?, p(b)?))
}

/// The scenario named by the command line, and its built-in name if any.
fn load(path: Option<&PathBuf>, overrides: &Overrides) -> Result<(Scenario, Option<&'static str>), String> {
    match path {
        Some(p) => {
            let src = std::fs::read_to_string(p).map_err(|e| format!("{}: cannot read the file: {e}", p.display()))?;
            Scenario::parse_with(&src, &p.display().to_string(), overrides)
                .map(|s| (s, None))
                .map_err(|e| e.to_string())
        }
        None => {
            let name = "b1";
            let src = builtin(name).expect("b1 is built in");
            Scenario::parse_with(src, "<built-in B1: examples/b1.toml>", overrides)
                .map(|s| (s, Some(name)))
                .map_err(|e| e.to_string())
        }
    }
}

fn describe(s: &Scenario) -> String {
    let parts = if s.bodies.is_empty() && s.joints.is_empty() {
        String::new()
    } else {
        format!(", {} bodies, {} joints", s.bodies.len(), s.joints.len())
    };
    // (Gravity is in every plate's loads: counted once.)
    let own = |p: &lamina::scenario::PlateDef| {
        p.loads.iter().filter(|l| !matches!(l, lamina::model::Load::Gravity(_))).count()
    };
    let loads = s.plates.iter().map(own).sum::<usize>() + s.body_loads.len() + usize::from(s.gravity != [0.0; 3]);
    if !s.plate {
        return format!(
            "{} analysis, no plate{parts} ({} coordinates), {} loads",
            s.analysis.name(),
            12 * s.bodies.len(),
            s.body_loads.len() + usize::from(s.gravity != [0.0; 3])
        );
    }
    let plates: Vec<String> = s
        .plates
        .iter()
        .map(|p| {
            let (nx, ny) = p.elements;
            let free = lamina::model::DofMap::new(&p.mesh(), &p.supports).n_free();
            let name = if s.plates.len() > 1 { format!("plate {}: ", p.name) } else { String::new() };
            format!(
                "{name}formulation {}, {nx} x {ny} elements, {} nodes, {} coordinates ({free} free), {} supports",
                p.formulation.name(),
                (nx + 1) * (ny + 1),
                12 * (nx + 1) * (ny + 1),
                p.supports.len(),
            )
        })
        .collect();
    format!("{} analysis, {}, {loads} loads, {} sensors{parts}", s.analysis.name(), plates.join("; "), s.sensors.len())
}

/// What `summary.json` says of `s` if the run is ended before it can say
/// more (the keys SCENARIO.md requires, without results).
fn interrupted_summary(s: &Scenario) -> serde_json::Value {
    serde_json::json!({
        "analysis": s.analysis.name(),
        "formulation": s.first_plate().formulation.name(),
        "elements": [s.first_plate().elements.0, s.first_plate().elements.1],
        "coordinates": s.plates.iter().map(|p| lamina::model::DofMap::new(&p.mesh(), &p.supports).n_free()).sum::<usize>()
            + 12 * s.bodies.len(),
        "wall_time_s": 0.0,
        "status": "interrupted",
        "sensors": {},
    })
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    interrupt::install();
    let result = match cli.command {
        Command::Run {
            scenario,
            formulation,
            elements,
            dt,
            t_end,
            out,
            integrator,
            sets,
            verbose,
            threads,
            resume,
        } => {
            let overrides = Overrides { formulation, elements, dt, t_end, out, integrator, sets };
            run_command(scenario.as_ref(), &overrides, resume.as_ref(), verbose, threads)
        }
        Command::Bench { t_end, budget, out, json, scaling, threads, only } => {
            bench(t_end, budget, out.as_ref(), json.as_ref(), scaling, threads, only.as_deref())
        }
        Command::Convergence { out } => convergence(out.as_ref()),
        Command::Validate { quick, out, plots } => validate(quick, out, plots),
        Command::Check { scenario } => check(&scenario),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let interrupted = interrupt::requested();
            if interrupted && e.starts_with("interrupted") {
                eprintln!("{e}");
            } else {
                eprintln!("error: {e}");
            }
            if interrupted {
                ExitCode::from(interrupt::EXIT_STATUS)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

/// `lamina run`: one scenario (or the run in `resume` from its last
/// checkpoint), with a progress bar, and what it found.
fn run_command(
    scenario: Option<&PathBuf>,
    overrides: &Overrides,
    resume: Option<&PathBuf>,
    verbose: bool,
    threads: Option<usize>,
) -> Result<(), String> {
    let ((s, name), checkpoint) = match resume {
        Some(dir) => {
            lamina::run::load_checkpoint(dir).map(|(s, ck)| ((s, None), Some(ck))).map_err(|e| e.to_string())?
        }
        None => (load(scenario, overrides)?, None),
    };
    println!("{}", describe(&s));
    let mut bar = Bar::new();
    // A stale summary must not stand for this run if it is ended at once.
    let _ = std::fs::remove_file(s.output.dir.join("summary.json"));
    interrupt::running(s.output.dir.clone(), interrupted_summary(&s));
    let opts = RunOptions { verbose, threads, ..Default::default() };
    let result = match checkpoint {
        Some(ck) => {
            println!("resuming from t = {:.6} s", ck.integrator.t());
            lamina::run::resume_from(&s, ck, &opts, &mut bar)
        }
        None => run(&s, &opts, &mut bar),
    };
    let summary = result.map_err(|e| match e {
        RunError::Interrupted { .. } => format!("interrupted: {e}"),
        e => e.to_string(),
    })?;
    println!("finished in {:.3} s; results in {}", summary.wall_time_s, s.output.dir.display());
    if let (Some(steps), Some(dt)) = (summary.steps, summary.dt) {
        let its = summary.newton_iterations.unwrap_or(0);
        let facts = summary.factorizations.unwrap_or(0);
        println!(
            "{} steps of {dt:.4e} s ({}), {its} Newton iterations, {facts} factorizations",
            steps,
            summary.integrator.map_or("", |i| i.as_str())
        );
    }
    if let (Some(lo), Some(hi), Some(rejected)) = (summary.dt_min, summary.dt_max, summary.rejected_steps) {
        println!("steps kept from {lo:.4e} s to {hi:.4e} s, {rejected} steps rejected");
    }
    if let Some(e) = &summary.energy {
        println!(
            "energy: initial {:.6e} J, final {:.6e} J, dissipated {:.3e} J, largest drift {:.3e} J",
            e.initial, e.r#final, e.dissipated, e.max_abs_drift
        );
    }
    if let (Some(f), Some(m)) = (&summary.frequencies_hz, &summary.modal) {
        let list: Vec<String> = f.iter().map(|v| format!("{v:.6}")).collect();
        println!(
            "{} modes about the {} state ({}, largest residual {:.1e}): {} Hz",
            f.len(),
            m.about,
            m.method,
            m.max_residual,
            list.join(", ")
        );
    }
    if let Some(steps) = &summary.load_steps {
        let its: usize = steps.iter().map(|st| st.iterations).sum();
        println!("{} load steps, {} Newton iterations", steps.len(), its);
    }
    for (n, v) in &summary.sensors {
        let [x, y, z] = v.position;
        let [ux, uy, uz] = v.displacement;
        println!("sensor {n}: position ({x:.6e}, {y:.6e}, {z:.6e}) m, displacement ({ux:.6e}, {uy:.6e}, {uz:.6e}) m");
    }
    if let (Some(e), Some(kh), Some(l), true) =
        (summary.max_membrane_strain, summary.max_curvature_thickness, summary.min_membrane_stretch, s.plate)
    {
        println!(
            "largest membrane strain {:.3} %, largest curvature x thickness {:.3e}, smallest stretch {l:.4}",
            100.0 * e,
            kh
        );
    }
    if let Some(reference) = name.and_then(|n| lamina_study::benchmarks::linear_reference(n, &s)) {
        if let Some(v) = summary.sensors.values().next() {
            let w = v.displacement[2];
            println!(
                "benchmark {}: deflection {w:.6e} m, reference {reference:.6e} m (plate theory), error {:+.4} %",
                name.unwrap_or_default().to_uppercase(),
                100.0 * (w / reference - 1.0)
            );
        }
    }
    for w in &summary.warnings {
        eprintln!("warning: {w}");
    }
    Ok(())
}

/// `lamina bench`: one mesh of the scaling study (`scaling`, for the parent
/// process), one part of the report (`only`), or the whole report.
fn bench(
    t_end: f64,
    budget: f64,
    out: Option<&PathBuf>,
    json: Option<&PathBuf>,
    scaling: Option<usize>,
    threads: usize,
    only: Option<&str>,
) -> Result<(), String> {
    use lamina_study::bench;
    if let Some(n) = scaling {
        return bench::scaling_case(n, threads).map(|case| {
            println!("{}", serde_json::to_string(&case).expect("plain data"));
        });
    }
    if only == Some("elements") {
        return bench::element_costs().map(|c| print!("{}", bench::element_markdown(&c)));
    }
    let scratch = std::env::temp_dir().join(format!("lamina-bench-{}", std::process::id()));
    if only == Some("joints") {
        let cost = bench::joint_cost(&scratch);
        let _ = std::fs::remove_dir_all(&scratch);
        return cost.map(|c| print!("{}", bench::joint_markdown(&c)));
    }
    let exe = std::env::current_exe().map_err(|e| format!("cannot find the lamina binary: {e}"));
    if only.is_some() {
        let cost = exe.and_then(|exe| bench::output_cost(&exe, &scratch));
        let _ = std::fs::remove_dir_all(&scratch);
        return cost.map(|c| print!("{}", bench::output_markdown(&c)));
    }
    let report =
        exe.and_then(|exe| bench::measure(t_end, budget, &exe, &scratch, &mut |line| eprintln!("bench: {line} done")));
    let _ = std::fs::remove_dir_all(&scratch);
    let report = report?;
    let text = bench::markdown(&report);
    print!("{text}");
    if let Some(path) = out {
        write(path, text.as_bytes())?;
    }
    if let Some(path) = json {
        write(path, serde_json::to_string_pretty(&report).expect("plain data").as_bytes())?;
    }
    Ok(())
}

/// `lamina convergence`: the S4/S5 mesh-convergence table, printed and
/// written to `out`.
fn convergence(out: Option<&PathBuf>) -> Result<(), String> {
    let rows = lamina_study::convergence::study()?;
    let table = lamina_study::convergence::markdown(&rows);
    print!("{table}");
    match out {
        Some(path) => write(path, table.as_bytes()),
        None => Ok(()),
    }
}

/// `lamina validate`: every case against its reference, a line each, and the
/// report (with its plots) written or printed; fails if a case fails.
fn validate(quick: bool, out: Option<PathBuf>, plots: Option<PathBuf>) -> Result<(), String> {
    let start = Instant::now();
    let report = lamina_study::validate::run(quick, &mut |o| {
        let c = &o.case;
        eprintln!(
            "validate: {} {} {}: error {} ({})",
            c.check.problem(),
            c.formulation.name(),
            c.check.quantity(),
            o.error,
            if o.pass { "pass" } else { "FAIL" }
        );
    });
    let out = out.or_else(|| (!quick).then(|| PathBuf::from("docs/VALIDATION.md")));
    let where_ = match &out {
        Some(path) => {
            let base = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
            let plots = plots.unwrap_or_else(|| base.join("validation"));
            lamina_study::validate::write(&report, path, &plots)?;
            format!("; report in {}, plots in {}", path.display(), plots.display())
        }
        None => {
            print!("{}", lamina_study::validate::markdown(&report, None));
            String::new()
        }
    };
    let (pass, fail) = report.counts();
    println!(
        "validate: {pass} of {} cases pass, {fail} fail, in {:.1} s{where_}",
        report.outcomes.len(),
        start.elapsed().as_secs_f64()
    );
    if fail == 0 {
        Ok(())
    } else {
        Err(format!("{fail} validation cases fail (the report lists them)"))
    }
}

/// `lamina check`: the scenario file read and checked, and the size of its
/// model.
fn check(scenario: &PathBuf) -> Result<(), String> {
    let (s, _) = load(Some(scenario), &Overrides::default())?;
    println!("{}: ok", scenario.display());
    println!("{}", describe(&s));
    Ok(())
}

/// Write `bytes` to `path` atomically.
fn write(path: &Path, bytes: &[u8]) -> Result<(), String> {
    lamina::output::write_atomic(path, bytes).map_err(|e| format!("cannot write {}: {e}", path.display()))
}
