//! The multibody cases MB1 to MB7: each built-in scenario run through the
//! pipeline into a scratch directory and its outputs read back.

use super::outcome::{percent, signed_percent, Measured};
use lamina::scenario::{builtin, Overrides, Scenario};
use std::path::Path;

/// Run `src` (a scenario text, no VTK or plots) into a scratch directory;
/// `read` takes the run's summary and directory before it is removed.
fn run_scratch<T>(
    src: &str,
    name: &str,
    read: impl FnOnce(&lamina::output::Summary, &Path) -> Result<T, String>,
) -> Result<T, String> {
    let dir = std::env::temp_dir().join(format!("lamina-validate-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let o = Overrides { out: Some(dir.clone()), ..Default::default() };
    let mut s = Scenario::parse_with(src, name, &o).map_err(|e| e.to_string())?;
    s.output.vtk = false;
    s.output.plots = false;
    let summary = lamina::run::run(&s, &lamina::run::RunOptions::default(), &mut lamina::run::Silent)
        .map_err(|e| e.to_string())?;
    let out = read(&summary, &dir);
    let _ = std::fs::remove_dir_all(&dir);
    out
}

/// Run `src` into a scratch directory and read back the CSV file `file` of
/// its outputs.
fn run_and_read(src: &str, name: &str, file: &str) -> Result<(Vec<String>, Vec<Vec<f64>>), String> {
    run_scratch(src, name, |_, dir| lamina::output::csv::read(&dir.join(file)).map_err(|e| format!("{file}: {e}")))
}

/// MB1 to MB7 (see [`Check::Multibody`](super::Check::Multibody)).
pub(super) fn multibody(name: &'static str) -> Result<Measured, String> {
    let column = |h: &[String], key: &str| h.iter().position(|c| c == key).ok_or(format!("no column {key}"));
    let measured =
        |result: String, v: f64, error: String| Measured { result, error, values: vec![v], sequence: Vec::new() };
    match name {
        "mb2" => {
            let b1 = builtin("b1")
                .expect("built in")
                .replace("dt = \"auto\"", "dt = 2.0e-4")
                .replace("t_end = 1.0", "t_end = 0.3")
                .replace("elements = [25, 25]", "elements = [8, 8]");
            let support = "[[support]]\nkind = \"hinged\"\nedge = \"x0\"\n";
            let joint = "[[joint]]\nname = \"hinge\"\nkind = \"hinge\"\na = { plate = \"plate\", edge = \"x0\" }\n";
            let (h1, a) = run_and_read(&b1, "mb2-support", "sensors.csv")?;
            let (_, b) = run_and_read(&b1.replace(support, joint), "mb2-joint", "sensors.csv")?;
            let cols: Vec<usize> = (1..h1.len()).collect();
            let gap = a
                .iter()
                .zip(&b)
                .flat_map(|(p, q)| cols.iter().map(move |&c| (p[c] - q[c]).abs()))
                .fold(0.0f64, f64::max);
            Ok(measured(format!("{gap:.2e} m"), gap, format!("{gap:.2e} m")))
        }
        "mb5" => {
            let (h, rows) = run_and_read(builtin("mb5").expect("built in"), name, "sensors.csv")?;
            let (cx, cy) = (column(&h, "tip.x")?, column(&h, "tip.y")?);
            let law = lamina::model::joint::DriveLaw::SpinUp { rate: 6.0, ramp: 15.0 };
            let beam = crate::benchmarks::spin_up_beam_tip(&law, 10.0, 1.4e4, 1.2, 20, 1.0e-3, 0.05, 20.0);
            if beam.len() != rows.len() {
                return Err(format!("{} outputs against the beam's {}", rows.len(), beam.len()));
            }
            let peak = beam.iter().fold(0.0f64, |m, p| m.max(p.1.abs()));
            let worst = rows
                .iter()
                .zip(&beam)
                .map(|(r, (t, vb))| {
                    let (theta, _, _) = law.at(*t);
                    (-theta.sin() * r[cx] + theta.cos() * r[cy] - vb).abs()
                })
                .fold(0.0f64, f64::max);
            let err = worst / peak;
            Ok(measured(format!("off by {worst:.2e} m at most (peak lag {peak:.4} m)"), err, percent(err)))
        }
        "mb4" => {
            let drift = run_scratch(builtin("mb4").expect("built in"), name, |summary, _| {
                let m = summary.momentum.as_ref().ok_or("no momentum in the summary")?;
                Ok(m.max_linear_drift.max(m.max_angular_drift))
            })?;
            Ok(measured(format!("{drift:.2e} (linear or angular)"), drift, format!("{drift:.2e}")))
        }
        "mb7" => {
            let (h, rows) = run_and_read(builtin("mb7").expect("built in"), name, "joints.csv")?;
            let last = rows.last().ok_or("no output")?;
            let worst = ["hinge12.angle", "hinge23.angle"]
                .iter()
                .map(|k| column(&h, k).map(|c| last[c].abs().to_degrees()))
                .collect::<Result<Vec<f64>, String>>()?
                .into_iter()
                .fold(0.0f64, f64::max);
            Ok(measured(format!("{worst:.3} deg (from 170 deg)"), worst, format!("{worst:.3} deg")))
        }
        "mb6" => {
            let force = run_scratch(builtin("mb6").expect("built in"), name, |summary, _| {
                Ok(summary.joints.as_ref().and_then(|j| j.get("root")).ok_or("no reaction of the joint root")?.force)
            })?;
            let weight = 7850.0 * 0.01 * 0.5 * 0.2 * 9.81;
            let err = force[2] / weight - 1.0;
            Ok(measured(format!("{:.10} N (weight {weight:.10} N)", force[2]), err, format!("{err:+.2e}")))
        }
        _ => {
            let (src, file, key, exact) = if name == "mb1" {
                (builtin("mb1").expect("built in"), "bodies.csv", "bob.x", crate::benchmarks::mb1_period())
            } else {
                (builtin("mb3").expect("built in"), "joints.csv", "axle.angle", crate::benchmarks::mb3_period())
            };
            let src = src.replace("every = 0.01", "every = 0.002");
            let (h, rows) = run_and_read(&src, name, file)?;
            let c = column(&h, key)?;
            let series: Vec<(f64, f64)> = rows.iter().map(|r| (r[0], r[c])).collect();
            let period = crate::benchmarks::mean_period(&series).ok_or("fewer than two periods")?;
            let err = period / exact - 1.0;
            Ok(measured(format!("{period:.6} s (reference {exact:.6} s)"), err, signed_percent(err)))
        }
    }
}
