//! A modal run: the eigenpairs, `frequencies.csv` and the mode shapes.

use super::{all_finite, read_sensors};
use crate::model::Model;
use crate::output::vtk::VtkWriter;
use crate::output::{self, ModalSummary, Summary};
use crate::scenario::Scenario;
use crate::solver::modal::{About, ModalOptions};
use crate::solver::statics::StaticOptions;
use std::path::Path;

/// A modal run: the eigenpairs about the reference or the static state, then
/// `frequencies.csv` and (with `vtk`) `modes.pvd` with one `mode_NNNNNN.vtu`
/// per mode; the summary gets the frequencies.
pub(super) fn modal_run(
    scenario: &Scenario,
    model: &Model,
    dir: Option<&Path>,
    about: About,
    sopts: &StaticOptions,
    mopts: &ModalOptions,
    summary: &mut Summary,
) -> Result<(), String> {
    // Outputs of an earlier run in the same directory would mix with this
    // one's: remove the files this run writes (and only those).
    if let Some(Ok(entries)) = dir.map(std::fs::read_dir) {
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            let ours = model.plates.iter().any(|p| {
                let (collection, stem) = mode_files(&p.name);
                (name.starts_with(&format!("{stem}_")) && name.ends_with(".vtu")) || name == format!("{collection}.pvd")
            });
            if ours || name == "frequencies.csv" {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
    let (u, x, mu, factor) = match about {
        About::Reference => (vec![0.0; model.n_coords()], vec![0.0; model.n_system()], Vec::new(), 0.0),
        About::Static => {
            let s = crate::solver::modal::static_state(model, sopts).map_err(|e| e.to_string())?;
            (s.u, s.x, s.lambda, 1.0)
        }
    };
    summary.sensors = read_sensors(model, &scenario.sensors, &u, &x[model.n_free()..]);
    if !all_finite(&summary.sensors) {
        return Err("the static state holds non-finite values".to_string());
    }
    let sol = if model.plates_alone() {
        crate::solver::modal::solve(model, &u, factor, mopts)
    } else {
        let mu = if mu.is_empty() { vec![0.0; model.constraint_equations().0.len()] } else { mu };
        crate::solver::modal::solve_system(model, &x, &mu, factor, mopts)
    }
    .map_err(|e| e.to_string())?;
    summary.frequencies_hz = Some(sol.frequencies_hz.clone());
    summary.modal = Some(ModalSummary {
        about: about.name().to_string(),
        method: sol.method.name().to_string(),
        shift_hz: crate::solver::modal::frequency_hz(sol.shift),
        eigenvalues: sol.eigenvalues.clone(),
        cycles: sol.cycles,
        solves: sol.solves,
        max_residual: sol.max_residual,
        stiffness_asymmetry: sol.stiffness_asymmetry,
    });
    let Some(dir) = dir else { return Ok(()) };
    let mut csv = String::from("mode,frequency_hz\n");
    for (i, f) in sol.frequencies_hz.iter().enumerate() {
        csv += &format!("{},{f:.12e}\n", i + 1);
    }
    let path = dir.join("frequencies.csv");
    output::write_atomic(&path, csv.as_bytes()).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    if scenario.output.vtk {
        let size = model.length_scale();
        let shapes: Vec<Vec<f64>> = sol
            .shapes
            .iter()
            .map(|phi| model.positions(&mode_displacement(model, &u, phi, MODE_AMPLITUDE * size)))
            .collect();
        for p in &model.plates {
            let (collection, stem) = mode_files(&p.name);
            let mut vtk =
                VtkWriter::new(&p.mesh, dir).named(&collection, &stem).precision(scenario.output.vtk_precision);
            let rest = vec![0.0; p.mesh.n_coords()];
            for (i, q) in shapes.iter().enumerate() {
                vtk.write(&p.mesh, i + 1, (i + 1) as f64, p.part(q), &rest)?;
            }
            vtk.finish()?;
        }
    }
    Ok(())
}

/// The mode shapes' files of the plate named `name`: `modes.pvd` and
/// `mode_NNNNNN.vtu` for the plate named "plate", `NAME_modes.pvd` and
/// `NAME_mode_NNNNNN.vtu` for the others.
pub fn mode_files(name: &str) -> (String, String) {
    if name == "plate" {
        ("modes".into(), "mode".into())
    } else {
        (format!("{name}_modes"), format!("{name}_mode"))
    }
}

/// The largest nodal displacement of a mode shape in `modes.pvd`, as a
/// fraction of the longest side of any plate.
pub const MODE_AMPLITUDE: f64 = 0.1;

/// The full displacement drawn for mode shape `phi` (free coordinates) about
/// the state `u`: `u + s phi`, with `s` such that the largest nodal
/// displacement `|s phi_R|` is `amplitude` \[m\] (`phi` itself if it moves no node).
pub fn mode_displacement(model: &Model, u: &[f64], phi: &[f64], amplitude: f64) -> Vec<f64> {
    let full = model.expand_velocity(phi);
    let largest = (0..model.n_coords() / 12)
        .map(|n| (0..3).map(|c| full[12 * n + c].powi(2)).sum::<f64>().sqrt())
        .fold(0.0f64, f64::max);
    let s = if largest > 0.0 { amplitude / largest } else { 1.0 };
    u.iter().zip(&full).map(|(a, b)| a + s * b).collect()
}
