//! Random scenario files, valid and broken, through the library's parse and
//! run: every one gives a result or a clean error (a non-empty, one-line
//! message) — never a panic. Valid files must parse; their runs must end
//! with a `summary.json` that tells how they went.
//!
//! Kept to a few seconds: tiny meshes, short runs, and a step limit on the
//! dynamic ones (a stopped run is a clean ending too).

use lamina::run::{run, Progress, RunError, RunOptions};
use lamina::scenario::Scenario;
use proptest::prelude::*;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// A fresh, empty output directory for one case.
fn case_dir() -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let d =
        std::env::temp_dir().join(format!("lamina-prop-{}-{}", std::process::id(), N.fetch_add(1, Ordering::SeqCst)));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Stops a dynamic run after a few hundred steps or half a second.
struct Limit {
    start: Instant,
}

impl Progress for Limit {
    fn update(&mut self, _t: f64, steps: usize) -> bool {
        steps < 400 && self.start.elapsed() < Duration::from_millis(500)
    }
}

fn one_line(message: &str) {
    assert!(!message.trim().is_empty(), "an empty message");
    assert!(!message.contains('\n') && !message.contains('\r'), "more than one line: {message:?}");
}

/// Parse `src`; if it is accepted and `runnable` says the model is small
/// enough, run it into a scratch directory. Returns whether it parsed.
fn parse_and_run(src: &str, runnable: impl Fn(&Scenario) -> bool) -> bool {
    let mut s = match Scenario::parse(src, "case.toml") {
        Ok(s) => s,
        Err(e) => {
            one_line(&e.to_string());
            one_line(&e.message);
            assert_eq!(e.file, "case.toml");
            assert!(e.to_string().starts_with("case.toml"), "{e}");
            if let Some(line) = e.line {
                assert!(line >= 1 && line <= src.lines().count() + 1, "line {line} of {}: {e}", src.lines().count());
            }
            return false;
        }
    };
    if !runnable(&s) {
        return true;
    }
    let dir = case_dir();
    // Wherever the file says, the outputs go to the scratch directory.
    s.output.dir = dir.clone();
    let result = run(&s, &RunOptions::default(), &mut Limit { start: Instant::now() });
    let summary = std::fs::read_to_string(dir.join("summary.json")).ok();
    match &result {
        Ok(sum) => assert_eq!(sum.status, "ok"),
        Err(e) => one_line(&e.to_string()),
    }
    if !matches!(result, Err(RunError::Io { .. })) {
        let text = summary.expect("summary.json is written after every run");
        let v: serde_json::Value = serde_json::from_str(&text).expect("summary.json is valid JSON");
        let status = v["status"].as_str().expect("a status").to_string();
        one_line(&status);
        match &result {
            Ok(_) => assert_eq!(status, "ok"),
            Err(RunError::Interrupted { .. }) => assert_eq!(status, "interrupted"),
            Err(e) => assert_eq!(status, format!("error: {e}")),
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    true
}

/// A valid scenario file: small mesh, modest loads, supports at nodes,
/// sensors and point loads on the plate, a short run.
#[derive(Debug, Clone)]
struct Valid {
    text: String,
}

fn edge() -> impl Strategy<Value = &'static str> {
    prop::sample::select(vec!["x0", "x1", "y0", "y1"])
}

fn frac() -> impl Strategy<Value = f64> {
    0.0..=1.0f64
}

fn vec3(scale: f64) -> impl Strategy<Value = [f64; 3]> {
    [-scale..=scale, -scale..=scale, -scale..=scale]
}

prop_compose! {
    fn valid()(
        plate in (
            (2usize..=4, 2usize..=4),
            (0.1..0.5f64, 0.1..0.5f64),
            0.01..0.1f64,
            (1.0e8..1.0e10f64, -0.2..0.45f64, 500.0..8000.0f64),
            prop::option::of((0.0..5.0f64, 0.0..1e-4f64)),
            prop::sample::select(vec!["continuum", "local-cauchy", "local-von-karman"]),
            prop::option::of((vec3(1.0), vec3(1.0), vec3(1.0))),
        ),
        model in (
            0usize..4,
            prop::sample::select(vec!["clamped", "hinged-pair"]),
            0usize..4,
            prop::collection::vec((prop::sample::select(vec!["hinged", "clamped"]), edge()), 0..2),
            prop::collection::vec((prop::sample::select(vec!["pinned", "fixed"]), 0usize..=4, 0usize..=4), 0..2),
            prop::collection::vec((0usize..5, vec3(1.0), frac(), frac(), edge(), any::<bool>()), 0..3),
            prop::collection::vec((frac(), frac()), 0..3),
        ),
        settings in (
            2.0e-4..2.0e-3f64,
            1usize..6,
            prop::option::of(1usize..4),
            prop::option::of(0.0..=1.0f64),
            1usize..4,
            any::<bool>(),
            prop::sample::select(vec![false, false, false, true]),
        ),
    ) -> Valid {
        let ((nx, ny), (lx, ly), h_frac, (e, nu, rho), damping, formulation, axes) = plate;
        let (kind, restraint, restraint_edge, extra_edges, nodes, loads, sensors) = model;
        let (t_end, steps, outputs, rho_inf, load_steps, vtk, plots) = settings;
        let mut t = String::new();
        let h = h_frac * lx.min(ly) * 0.5;
        t += &format!("[plate]\nsize = [{lx:?}, {ly:?}]\nthickness = {h:?}\nelements = [{nx}, {ny}]\n");
        if let Some((o, x, y)) = axes {
            // Axes must be non-zero and not parallel: skip the rare bad draw.
            let cross = [x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]];
            let n = |v: &[f64; 3]| v.iter().map(|c| c * c).sum::<f64>().sqrt();
            if n(&cross) > 1e-3 * n(&x) * n(&y) && n(&x) > 1e-3 {
                t += &format!("origin = {o:?}\nx_axis = {x:?}\ny_axis = {y:?}\n");
            }
        }
        t += &format!("\n[material]\nyoungs_modulus = {e:?}\npoisson_ratio = {nu:?}\ndensity = {rho:?}\n");
        // 0, 1: dynamic (verlet, generalized-alpha); 2, 3: static.
        let dynamic = kind < 2;
        if let (Some((a, b)), true) = (damping, dynamic) {
            t += &format!("damping_mass = {a:?}\ndamping_stiffness = {b:?}\n");
        }
        t += &format!("\n[model]\nformulation = \"{formulation}\"\n");
        let edges = ["x0", "x1", "y0", "y1"];
        // A static plate needs restraint against rigid motion: a clamped
        // edge, or two opposite hinged edges.
        if !dynamic {
            let e0 = edges[restraint_edge];
            if restraint == "clamped" {
                t += &format!("\n[[support]]\nkind = \"clamped\"\nedge = \"{e0}\"\n");
            } else {
                let e1 = edges[restraint_edge ^ 1];
                t += &format!("\n[[support]]\nkind = \"hinged\"\nedge = \"{e0}\"\n");
                t += &format!("\n[[support]]\nkind = \"hinged\"\nedge = \"{e1}\"\n");
            }
        }
        for (k, e) in &extra_edges {
            t += &format!("\n[[support]]\nkind = \"{k}\"\nedge = \"{e}\"\n");
        }
        for (k, i, j) in &nodes {
            let (i, j) = ((*i).min(nx), (*j).min(ny));
            let (x, y) = (i as f64 * lx / nx as f64, j as f64 * ly / ny as f64);
            t += &format!("\n[[support]]\nkind = \"{k}\"\npoint = [{x:?}, {y:?}]\n");
        }
        // Loads a few times the plate's weight at most.
        let weight = rho * h * 9.81;
        for (k, v, fx, fy, e, follower) in &loads {
            t += "\n[[load]]\n";
            t += &match k {
                0 => format!("kind = \"gravity\"\nacceleration = {:?}\n", v.map(|c| 10.0 * c)),
                1 => format!("kind = \"pressure\"\nvalue = {:?}\nfollower = {follower}\n", weight * v[0]),
                2 => format!(
                    "kind = \"point\"\npoint = [{:?}, {:?}]\nforce = {:?}\n",
                    fx * lx,
                    fy * ly,
                    v.map(|c| c * weight * lx * ly)
                ),
                3 => format!("kind = \"edge-force\"\nedge = \"{e}\"\nforce_per_length = {:?}\n", v.map(|c| c * weight * lx)),
                _ => format!("kind = \"edge-moment\"\nedge = \"{e}\"\nmoment_per_length = {:?}\n", v[0] * weight * lx * lx),
            };
        }
        let dt = t_end / steps as f64;
        t += "\n[analysis]\n";
        match kind {
            0 => {
                t += &format!("kind = \"dynamic\"\nintegrator = \"verlet\"\nt_end = {t_end:?}\n");
                if steps > 3 {
                    t += "dt = \"auto\"\n";
                } else {
                    t += &format!("dt = {:?}\n", dt * 1e-2);
                }
            }
            1 => {
                t += &format!("kind = \"dynamic\"\nintegrator = \"generalized-alpha\"\nt_end = {t_end:?}\ndt = {dt:?}\n");
                if let Some(r) = rho_inf {
                    t += &format!("rho_inf = {r:?}\n");
                }
            }
            _ => t += &format!("kind = \"static\"\nload_steps = {load_steps}\n"),
        }
        for (i, (fx, fy)) in sensors.iter().enumerate() {
            t += &format!("\n[[sensor]]\nname = \"s{i}\"\npoint = [{:?}, {:?}]\n", fx * lx, fy * ly);
        }
        t += &format!("\n[output]\ndir = \"unused\"\nvtk = {vtk}\nplots = {plots}\n");
        if let (Some(k), 1) = (outputs, kind) {
            t += &format!("every = {:?}\n", dt * k as f64);
        }
        Valid { text: t }
    }
}

/// Ways to break a file.
#[derive(Debug, Clone)]
enum Mutation {
    /// A character inserted into (or removed from) the key of a line.
    Typo { line: usize, at: usize, c: char, remove: bool },
    /// The value of a line replaced.
    Value { line: usize, value: &'static str },
    /// A whole table removed.
    DropTable { table: usize },
    /// A line removed or doubled.
    Line { line: usize, double: bool },
    /// The text cut short.
    Truncate { at: usize },
    /// Junk inserted somewhere.
    Splice { at: usize, junk: String },
    /// The value of one line moved to another.
    Swap { from: usize, to: usize },
}

const WRONG_VALUES: &[&str] = &[
    // wrong types
    "\"text\"",
    "true",
    "[1, 2, 3]",
    "{ a = 1 }",
    "1979-05-27",
    "[]",
    "\"\"",
    "[\"a\", \"b\"]",
    // out of range
    "-1.0",
    "0",
    "0.0",
    "-0.0",
    "1e308",
    "-1e308",
    "1e-300",
    "nan",
    "inf",
    "-inf",
    "9223372036854775807",
    "-9223372036854775808",
    "[0.0, 0.0]",
    "[-1.0, 5.0]",
    "[1e300, 1e300]",
    "[0, 0]",
    "[2000, 2000]",
    "[0.0, 0.0, 0.0]",
    "[nan, 0.0, 0.0]",
    "\"auto\"",
    "\"x2\"",
    "\"verlet\"",
    "\"static\"",
    "\"modal\"",
];

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        1 => (0usize..80, 0usize..20, prop::char::range('a', 'z'), any::<bool>())
            .prop_map(|(line, at, c, remove)| Mutation::Typo { line, at, c, remove }),
        3 => (0usize..80, prop::sample::select(WRONG_VALUES)).prop_map(|(line, value)| Mutation::Value { line, value }),
        1 => (0usize..20).prop_map(|table| Mutation::DropTable { table }),
        1 => (0usize..80, any::<bool>()).prop_map(|(line, double)| Mutation::Line { line, double }),
        1 => (0usize..4000).prop_map(|at| Mutation::Truncate { at }),
        1 => (0usize..4000, "[\\[\\]=\"{},.#a-z0-9 \n]{1,12}").prop_map(|(at, junk)| Mutation::Splice { at, junk }),
        1 => (0usize..80, 0usize..80).prop_map(|(from, to)| Mutation::Swap { from, to }),
    ]
}

/// `text` with `m` applied (indices wrap around).
fn apply(text: &str, m: &Mutation) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let assignments: Vec<usize> = (0..lines.len()).filter(|&i| lines[i].contains(" = ")).collect();
    let headers: Vec<usize> = (0..lines.len()).filter(|&i| lines[i].starts_with('[')).collect();
    // Earlier mutations may have left nothing for this one to work on.
    let by_line = matches!(m, Mutation::Line { .. });
    let by_table = matches!(m, Mutation::DropTable { .. });
    let by_assignment = matches!(m, Mutation::Typo { .. } | Mutation::Value { .. } | Mutation::Swap { .. });
    if (by_line && lines.is_empty()) || (by_table && headers.is_empty()) || (by_assignment && assignments.is_empty()) {
        return text.to_string();
    }
    let pick = |i: usize| assignments[i % assignments.len()];
    let floor = |at: usize| {
        let mut at = at % (text.len() + 1);
        while !text.is_char_boundary(at) {
            at -= 1;
        }
        at
    };
    let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    match m {
        Mutation::Typo { line, at, c, remove } => {
            let i = pick(*line);
            let (key, rest) = lines[i].split_once(" = ").unwrap();
            let mut key: Vec<char> = key.chars().collect();
            let at = at % (key.len() + 1);
            if *remove && !key.is_empty() {
                key.remove(at.min(key.len() - 1));
            } else {
                key.insert(at, *c);
            }
            out[i] = format!("{} = {rest}", key.into_iter().collect::<String>());
        }
        Mutation::Value { line, value } => {
            let i = pick(*line);
            let key = lines[i].split_once(" = ").unwrap().0;
            out[i] = format!("{key} = {value}");
        }
        Mutation::DropTable { table } => {
            let start = headers[table % headers.len()];
            let end = headers.iter().copied().find(|&h| h > start).unwrap_or(lines.len());
            out.drain(start..end);
        }
        Mutation::Line { line, double } => {
            let i = line % lines.len();
            if *double {
                out.insert(i, lines[i].to_string());
            } else {
                out.remove(i);
            }
        }
        Mutation::Truncate { at } => return text[..floor(*at)].to_string(),
        Mutation::Splice { at, junk } => {
            let at = floor(*at);
            return format!("{}{junk}{}", &text[..at], &text[at..]);
        }
        Mutation::Swap { from, to } => {
            let (a, b) = (pick(*from), pick(*to));
            let value = lines[a].split_once(" = ").unwrap().1;
            let key = lines[b].split_once(" = ").unwrap().0;
            out[b] = format!("{key} = {value}");
        }
    }
    out.join("\n") + "\n"
}

/// Small enough to run inside the test's time budget.
fn small(s: &Scenario) -> bool {
    let (nx, ny) = s.first_plate().elements;
    let static_ok = match s.analysis {
        lamina::scenario::Analysis::Static { load_steps } => load_steps <= 4,
        _ => true,
    };
    nx * ny <= 16 && static_ok
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn valid_files_parse_and_run_to_a_result_or_a_clean_error(v in valid()) {
        prop_assert!(parse_and_run(&v.text, |_| true), "a valid file was rejected:\n{}", v.text);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, ..ProptestConfig::default() })]

    #[test]
    fn broken_files_give_a_clean_error_or_a_clean_run(
        v in valid(),
        ms in prop::collection::vec(mutation(), 1..4),
    ) {
        let text = ms.iter().fold(v.text, |t, m| apply(&t, m));
        parse_and_run(&text, small);
    }

    #[test]
    fn random_bytes_give_a_clean_error(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        let text = String::from_utf8_lossy(&bytes);
        prop_assert!(!parse_and_run(&text, |_| false));
    }

    #[test]
    fn random_toml_like_text_gives_a_clean_error(text in "([\\[\\]=\"{},.#a-z0-9_ \n-]{0,40}\n){0,12}") {
        parse_and_run(&text, small);
    }
}
