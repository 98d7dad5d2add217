//! Checks shared by the tests of failing and interrupted runs: the outputs
//! written so far are valid, complete and in step with each other.
//! The tests of study/ and cli/ include this file by its path (`#[path]`).

#![allow(dead_code)]

use std::path::Path;
use std::process::Command;

/// A `.vtu` file as meshio reads it.
#[derive(Debug, serde::Deserialize)]
pub struct Vtu {
    /// Point coordinates, three per point.
    pub points: Vec<f64>,
    /// numpy's name of the points' type (`float32`, `float64`).
    pub points_dtype: String,
    /// Cell blocks: meshio's type name (`quad`) and point indices.
    pub cells: Vec<CellBlock>,
    /// Point data in the order of the file.
    pub point_data: Vec<PointArray>,
}

/// One block of cells of a [`Vtu`].
#[derive(Debug, serde::Deserialize)]
pub struct CellBlock {
    /// meshio's cell type name.
    pub kind: String,
    /// Points per cell.
    pub nodes: usize,
    /// Point indices, `nodes` per cell.
    pub connectivity: Vec<usize>,
}

/// One point-data array of a [`Vtu`].
#[derive(Debug, serde::Deserialize)]
pub struct PointArray {
    /// Array name.
    pub name: String,
    /// numpy's name of its type.
    pub dtype: String,
    /// Components per point.
    pub components: usize,
    /// Values, `components` per point.
    pub values: Vec<f64>,
}

impl Vtu {
    /// The point-data array `name`.
    pub fn array(&self, name: &str) -> &PointArray {
        self.point_data.iter().find(|a| a.name == name).unwrap_or_else(|| panic!("no point data '{name}'"))
    }
}

/// Loads a `.vtu` with meshio and prints it as JSON (values as Python
/// floats: exact for both Float32 and Float64).
const READ_VTU: &str = r#"
import json, sys
try:
    import meshio
except ImportError as e:
    print(e, file=sys.stderr)
    sys.exit(3)
m = meshio.read(sys.argv[1])
def flat(a):
    return a.astype(float).ravel().tolist()
json.dump({
    "points": flat(m.points),
    "points_dtype": str(m.points.dtype),
    "cells": [{"kind": c.type, "nodes": int(c.data.shape[1]), "connectivity": c.data.ravel().tolist()} for c in m.cells],
    "point_data": [
        {"name": k, "dtype": str(v.dtype), "components": int(v.shape[1]) if v.ndim > 1 else 1, "values": flat(v)}
        for k, v in m.point_data.items()
    ],
}, sys.stdout)
"#;

/// Read a `.vtu` file back with an independent reader: meshio, run by
/// `$LAMINA_TEST_PYTHON` (set by `scripts/test`; else `python3`). Panics,
/// saying how to get it, when meshio is missing: never skips.
pub fn read_vtu(path: &Path) -> Vtu {
    let python = std::env::var("LAMINA_TEST_PYTHON").unwrap_or_else(|_| "python3".to_string());
    let how = "run scripts/test, or pip install meshio and set LAMINA_TEST_PYTHON";
    let out = Command::new(&python)
        .arg("-c")
        .arg(READ_VTU)
        .arg(path)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {python} to read {} with meshio ({e}): {how}", path.display()));
    let stderr = String::from_utf8_lossy(&out.stderr);
    if out.status.code() == Some(3) {
        panic!("meshio is missing for {python} ({}): {how}", stderr.trim());
    }
    assert!(out.status.success(), "meshio cannot read {}: {stderr}", path.display());
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{}: meshio's output: {e}", path.display()))
}

/// Rows of a CSV file, checked: the header is `header`, the file ends with
/// a complete line, every row has a finite value in every column.
pub fn csv_rows(path: &Path, header: &str) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(text.ends_with('\n'), "{}: the last row is complete", path.display());
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(header), "{}", path.display());
    let n = header.split(',').count();
    lines
        .map(|l| {
            let row: Vec<f64> = l.split(',').map(|v| v.parse::<f64>().unwrap_or(f64::NAN)).collect();
            assert_eq!(row.len(), n, "{}: {l}", path.display());
            assert!(row.iter().all(|v| v.is_finite()), "{}: {l}", path.display());
            row
        })
        .collect()
}

/// The outputs of a dynamic run in `dir` are valid and in step with each
/// other and with the summary: returns the number of output steps.
pub fn check_dynamic_outputs(dir: &Path, summary: &serde_json::Value, sensor_header: &str, vtk: bool) -> usize {
    let sensors = csv_rows(&dir.join("sensors.csv"), sensor_header);
    let energy = csv_rows(&dir.join("energy.csv"), "t,kinetic,elastic,potential,total,dissipated");
    assert!(!sensors.is_empty(), "at least the state at t = 0");
    assert_eq!(sensors.len(), energy.len());
    for (a, b) in sensors.iter().zip(&energy) {
        assert_eq!(a[0], b[0], "the same output times");
    }
    assert!(sensors.windows(2).all(|w| w[1][0] > w[0][0]), "increasing times");
    // The summary reports the last output step written.
    let t_last = sensors.last().unwrap()[0];
    let t = summary["t"].as_f64().unwrap();
    assert!((t - t_last).abs() <= 1e-9 * t.abs().max(1e-3), "summary t = {t}, last row t = {t_last}");
    if vtk {
        let pvd = std::fs::read_to_string(dir.join("plate.pvd")).unwrap();
        let files: Vec<&str> = pvd.split("file=\"").skip(1).map(|r| r.split('"').next().unwrap()).collect::<Vec<_>>();
        assert_eq!(files.len(), sensors.len(), "one VTK file per CSV row");
        for f in &files {
            assert!(dir.join(f).exists(), "{f} is listed in plate.pvd but missing");
        }
        // The last one reads back.
        let vtu = read_vtu(&dir.join(files.last().unwrap()));
        assert!(!vtu.points.is_empty() && vtu.points.iter().all(|x| x.is_finite()), "{}", files.last().unwrap());
    }
    // No leftovers of the atomic writes.
    for e in std::fs::read_dir(dir).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.contains("partial"), "{name}");
    }
    sensors.len()
}

/// A fresh scratch directory `lamina-{tag}-{name}-{pid}` in the temporary
/// directory.
pub fn out_dir(tag: &str, name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("lamina-{tag}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Run scenario text `src` with its `OUT` replaced by `dir`; its summary.
pub fn run_file(src: &str, dir: &Path) -> serde_json::Value {
    let src = src.replace("OUT", &dir.display().to_string());
    let s = lamina::scenario::Scenario::parse(&src, "case.toml").unwrap_or_else(|e| panic!("{e}"));
    lamina::run::run(&s, &lamina::run::RunOptions::default(), &mut lamina::run::Silent)
        .unwrap_or_else(|e| panic!("{e}"));
    serde_json::from_slice(&std::fs::read(dir.join("summary.json")).expect("summary")).expect("json")
}

/// Stops a run at the first step at or after `.0` [s].
pub struct StopAt(pub f64);

impl lamina::run::Progress for StopAt {
    fn update(&mut self, t: f64, _steps: usize) -> bool {
        t < self.0
    }
}
