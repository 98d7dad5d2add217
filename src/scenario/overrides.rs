//! Values given on the command line in place of the file's.

use super::checker::over;
use super::schema::{self, FileSpec};
use std::path::PathBuf;

/// Values given on the command line that replace those of the file
/// (SCENARIO.md: `--formulation`, `--elements`, `--dt`, `--t-end`, `--out`).
/// They are checked like file values; messages then name the command line.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Overrides {
    /// `model.formulation`
    pub formulation: Option<String>,
    /// `plate.elements`
    pub elements: Option<(i64, i64)>,
    /// `analysis.dt` \[s\]
    pub dt: Option<f64>,
    /// `analysis.t_end` \[s\]
    pub t_end: Option<f64>,
    /// `output.dir`
    pub out: Option<PathBuf>,
    /// `analysis.integrator`, as given: it is read with the file's values,
    /// so that an unknown name is a message about the command line.
    pub integrator: Option<String>,
    /// Dotted-key settings `(key, value)` in order (`--set KEY=VALUE`;
    /// see [`set`](super::set)).
    #[serde(default)]
    pub sets: Vec<(String, String)>,
}

impl Overrides {
    /// Put the given values into `spec`, each marked as from the command
    /// line.
    pub(super) fn apply(&self, spec: &mut FileSpec) {
        // Formulation and elements apply to every plate.
        let plates = spec.plate.as_mut().map(|p| p.tables_mut()).unwrap_or_default();
        for p in plates {
            if let Some(f) = &self.formulation {
                if p.formulation.is_some() {
                    p.formulation = Some(over(f.clone()));
                }
            }
            if let Some((nx, ny)) = self.elements {
                p.elements = over([nx, ny]);
            }
        }
        if let Some(f) = &self.formulation {
            let m = spec.model.get_or_insert(schema::ModelSpec { formulation: None, quadrature: None });
            m.formulation = Some(over(f.clone()));
        }
        if let Some(dt) = self.dt {
            spec.analysis.dt = Some(over(schema::Dt::Value(dt)));
        }
        if let Some(i) = &self.integrator {
            spec.analysis.integrator = Some(over(i.clone()));
        }
        if let Some(t) = self.t_end {
            spec.analysis.t_end = Some(over(t));
        }
        if let Some(out) = &self.out {
            let o = spec.output.get_or_insert(schema::OutputTable {
                dir: None,
                every: None,
                vtk: None,
                vtk_precision: None,
                plots: None,
                checkpoint_every: None,
            });
            o.dir = Some(over(out.display().to_string()));
        }
    }
}
