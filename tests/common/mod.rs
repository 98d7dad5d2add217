//! Checks shared by the tests of failing and interrupted runs: the outputs
//! written so far are valid, complete and in step with each other.

#![allow(dead_code)]

use std::path::Path;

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
        vtkio::Vtk::import(dir.join(files.last().unwrap())).unwrap();
    }
    // No leftovers of the atomic writes.
    for e in std::fs::read_dir(dir).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.contains("partial"), "{name}");
    }
    sensors.len()
}
