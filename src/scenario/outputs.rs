//! Sensors (`[[sensor]]`) and output settings (`[output]`).

use super::analysis::Analysis;
use super::checker::{Checker, ScenarioError};
use super::multibody::{point_end, BodyStart};
use super::plates::PlateDef;
use super::schema::{FileSpec, PointSpec};
use crate::model::Anchor;
use crate::output::vtk::Precision;
use std::path::PathBuf;
use toml::Spanned;

/// Output settings.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputSpec {
    /// Directory for the results, relative to the working directory.
    pub dir: PathBuf,
    /// Output interval of a dynamic run \[s\] (`None`: every step).
    pub every: Option<f64>,
    /// Write VTK files.
    pub vtk: bool,
    /// Floating-point type of the VTK arrays (`vtk_precision`, default single).
    pub vtk_precision: Precision,
    /// Write PNG plots.
    pub plots: bool,
    /// Write `checkpoint.json` at the first output step at least this far
    /// [s of simulated time] past the last one (dynamic runs; `None`: no
    /// checkpoints). `lamina run --resume DIR` goes on from it.
    pub checkpoint_every: Option<f64>,
}

/// A named sensor at a plate's material point or a body point.
#[derive(Clone, Debug, PartialEq)]
pub struct Sensor {
    /// Name, unique within the scenario.
    pub name: String,
    /// Where: a plate's material point `(X, Y)` or a body point in body
    /// axes \[m\] (never the ground).
    pub at: Anchor,
}

/// The `[[sensor]]` tables, checked: names unique, points on a plate or a
/// body (`plate`: `false` for a file of bodies alone).
pub(super) fn sensors(
    ck: &Checker,
    spec: &FileSpec,
    bodies: &[BodyStart],
    plates: &[PlateDef],
    plate: bool,
) -> Result<Vec<Sensor>, ScenarioError> {
    let mut sensors: Vec<Sensor> = Vec::new();
    for (i, s) in spec.sensor.iter().enumerate() {
        let key = format!("sensor[{i}]");
        let name = ck.column_name(&s.name, &key, "sensor", |n| sensors.iter().any(|o| o.name == n))?;
        let end = PointSpec { plate: s.plate.clone(), body: s.body.clone(), point: Some(s.point.clone()) };
        let end = Spanned::new(s.name.span(), end);
        // (A file without a plate has no plate sensor: `plates::stand_in`
        // refuses one.)
        let at = match (&s.body, &s.plate) {
            (None, None) => {
                if plates.len() > 1 {
                    return Err(ck.err(
                        Some(s.name.span()),
                        &key,
                        format!("this file has {} plates: name the sensor's with plate = NAME", plates.len()),
                    ));
                }
                let name = Spanned::new(s.name.span(), plates[0].name.clone());
                let end = PointSpec { plate: Some(name), ..end.into_inner() };
                point_end(ck, &Spanned::new(s.name.span(), end), &key, bodies, plates, plate)?
            }
            _ => point_end(ck, &end, &key, bodies, plates, plate)?,
        };
        sensors.push(Sensor { name, at });
    }
    Ok(sensors)
}

/// `[output]`, checked (the defaults without one).
pub(super) fn output(ck: &Checker, spec: &FileSpec, analysis: &Analysis) -> Result<OutputSpec, ScenarioError> {
    Ok(match &spec.output {
        None => OutputSpec {
            dir: PathBuf::from("out"),
            every: None,
            vtk: false,
            vtk_precision: Precision::default(),
            plots: false,
            checkpoint_every: None,
        },
        Some(o) => OutputSpec {
            dir: o.dir.as_ref().map(|d| PathBuf::from(d.get_ref())).unwrap_or_else(|| PathBuf::from("out")),
            every: o.every.as_ref().map(|e| ck.positive(e, "output.every", "s")).transpose()?,
            vtk: o.vtk.unwrap_or(false),
            vtk_precision: ck.choice(
                o.vtk_precision.as_ref(),
                "output.vtk_precision",
                ("precision", &format!("one of {}", Precision::NAMES.join(", "))),
                Precision::default(),
                Precision::parse,
            )?,
            plots: o.plots.unwrap_or(false),
            checkpoint_every: match &o.checkpoint_every {
                Some(c) if !matches!(analysis, Analysis::Dynamic { .. }) => {
                    return Err(ck.err(
                        Some(c.span()),
                        "output.checkpoint_every",
                        "checkpoints are written by dynamic analyses only",
                    ))
                }
                c => c.as_ref().map(|c| ck.positive(c, "output.checkpoint_every", "s")).transpose()?,
            },
        },
    })
}

/// The output settings that only a dynamic run uses, and a directory that
/// must be named.
pub(super) fn consistency(ck: &Checker, spec: &FileSpec, analysis: &Analysis) -> Result<(), ScenarioError> {
    if let Some(o) = &spec.output {
        if let (Some(every), false) = (&o.every, matches!(analysis, Analysis::Dynamic { .. })) {
            return Err(ck.err(
                Some(every.span()),
                "output.every",
                format!("the output interval applies to dynamic analyses only, not to a {} one", analysis.name()),
            ));
        }
        if let Some(d) = &o.dir {
            if d.get_ref().trim().is_empty() {
                return Err(ck.err(Some(d.span()), "output.dir", "must name a directory, got an empty string"));
            }
        }
    }
    Ok(())
}
