//! The `[analysis]` table: static, dynamic or modal, with its settings.

use super::checker::{overridden, Checker, ScenarioError};
use super::plates::PlateDef;
use super::schema::{self, AnalysisSpec, FileSpec};
use super::Integrator;
use crate::mesh::Mesh;
use crate::solver::modal::{About, Method, DENSE_MAX};

/// The kind of analysis and its settings.
#[derive(Clone, Debug, PartialEq)]
pub enum Analysis {
    /// Static equilibrium with `load_steps` equal increments.
    Static {
        /// Reported increments.
        load_steps: usize,
    },
    /// Time integration (run by the dynamics module, when present).
    Dynamic {
        /// The integrator (default verlet).
        integrator: Integrator,
        /// End time \[s\].
        t_end: f64,
        /// Time step \[s\], `None` for `"auto"`.
        dt: Option<f64>,
        /// Generalized-alpha spectral radius.
        rho_inf: f64,
        /// Generalized-alpha with `dt = "auto"`: the local position error
        /// a step may make \[m\] (`None`: the default,
        /// [`crate::solver::dynamics::DEFAULT_ERROR_TOLERANCE`]).
        tolerance: Option<f64>,
    },
    /// Natural frequencies and mode shapes (`solver::modal`).
    Modal {
        /// How many (the nearest the shift; default 10).
        modes: usize,
        /// Linearized about the reference or a static equilibrium.
        about: About,
        /// Dense, shift-invert, or chosen by size.
        method: Method,
        /// Shift \[Hz\]: the modes with `omega^2` nearest `sign(f) (2 pi f)^2`
        /// are found; `None`: the lowest (a shift slightly below zero).
        shift_hz: Option<f64>,
        /// `about = "static"`: equal load increments of the static solve.
        load_steps: usize,
    },
}

impl Analysis {
    /// The scenario-file name of the kind.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Static { .. } => "static",
            Self::Dynamic { .. } => "dynamic",
            Self::Modal { .. } => "modal",
        }
    }
}

/// The `[analysis]` table, checked; a static analysis needs something to
/// hold the model.
pub(super) fn analysis(ck: &Checker, spec: &FileSpec) -> Result<Analysis, ScenarioError> {
    let analysis = kind(ck, &spec.analysis)?;
    if matches!(analysis, Analysis::Static { .. })
        && spec.support.is_empty()
        && spec.joint.is_empty()
        && spec.spring.is_empty()
    {
        return Err(ck.err(
            Some(spec.analysis.kind.span()),
            "analysis.kind",
            "a static analysis needs at least one [[support]], [[joint]] or [[spring]]: an unsupported plate has no equilibrium",
        ));
    }
    Ok(analysis)
}

/// The analysis `a` names by its kind, with the keys of that kind alone.
fn kind(ck: &Checker, a: &AnalysisSpec) -> Result<Analysis, ScenarioError> {
    let kind = a.kind.get_ref().as_str();
    let spans = [
        ("integrator", a.integrator.as_ref().map(|v| v.span())),
        ("t_end", a.t_end.as_ref().map(|v| v.span())),
        ("dt", a.dt.as_ref().map(|v| v.span())),
        ("rho_inf", a.rho_inf.as_ref().map(|v| v.span())),
        ("tolerance", a.tolerance.as_ref().map(|v| v.span())),
        ("load_steps", a.load_steps.as_ref().map(|v| v.span())),
        ("modes", a.modes.as_ref().map(|v| v.span())),
        ("about", a.about.as_ref().map(|v| v.span())),
        ("method", a.method.as_ref().map(|v| v.span())),
        ("shift", a.shift.as_ref().map(|v| v.span())),
    ];
    let allowed: &[&str] = match kind {
        "static" => &["load_steps"],
        "dynamic" => &["integrator", "t_end", "dt", "rho_inf", "tolerance"],
        "modal" => &["modes", "about", "method", "shift", "load_steps"],
        other => {
            return Err(ck.err(
                Some(a.kind.span()),
                "analysis.kind",
                format!("unknown analysis kind '{other}'; expected static, dynamic or modal"),
            ))
        }
    };
    let extra: Vec<_> = spans.iter().filter(|(n, _)| !allowed.contains(n)).cloned().collect();
    ck.forbid(&extra, "analysis", kind)?;
    match kind {
        "static" => Ok(Analysis::Static { load_steps: load_steps(ck, a)? }),
        "dynamic" => dynamic(ck, a, kind),
        _ => modal(ck, a),
    }
}

/// `analysis.load_steps` (default 10).
fn load_steps(ck: &Checker, a: &AnalysisSpec) -> Result<usize, ScenarioError> {
    Ok(a.load_steps.as_ref().map(|s| ck.count(s, "analysis.load_steps", 100_000)).transpose()?.unwrap_or(10))
}

/// A dynamic analysis' settings (`kind` for the messages).
fn dynamic(ck: &Checker, a: &AnalysisSpec, kind: &str) -> Result<Analysis, ScenarioError> {
    let integrator = ck.choice(
        a.integrator.as_ref(),
        "analysis.integrator",
        ("integrator", "verlet or generalized-alpha"),
        Integrator::Verlet,
        Integrator::parse,
    )?;
    let t_end =
        ck.positive(ck.require(&a.t_end, Some(a.kind.span()), "analysis.t_end", kind)?, "analysis.t_end", "s")?;
    let dt = match &a.dt {
        None => None,
        Some(d) => match d.get_ref() {
            schema::Dt::Auto(s) if s == "auto" => None,
            schema::Dt::Auto(s) => {
                return Err(ck.err(
                    Some(d.span()),
                    "analysis.dt",
                    format!("must be a positive number [s] or \"auto\", got \"{s}\""),
                ))
            }
            schema::Dt::Value(v) => {
                if !(v.is_finite() && *v > 0.0 && *v <= t_end) {
                    return Err(ck.err(
                        Some(d.span()),
                        "analysis.dt",
                        format!("must be positive and at most t_end [s], got {v}"),
                    ));
                }
                Some(*v)
            }
        },
    };
    let rho_inf = match &a.rho_inf {
        None => 0.9,
        Some(r) => {
            let v = *r.get_ref();
            if !(0.0..=1.0).contains(&v) {
                return Err(ck.err(Some(r.span()), "analysis.rho_inf", format!("must lie in [0, 1], got {v}")));
            }
            v
        }
    };
    let tolerance = match &a.tolerance {
        None => None,
        Some(r) => {
            let v = *r.get_ref();
            if !(v.is_finite() && v > 0.0) {
                return Err(ck.err(
                    Some(r.span()),
                    "analysis.tolerance",
                    format!("must be a positive length [m], got {v}"),
                ));
            }
            Some(v)
        }
    };
    Ok(Analysis::Dynamic { integrator, t_end, dt, rho_inf, tolerance })
}

/// A modal analysis' settings.
fn modal(ck: &Checker, a: &AnalysisSpec) -> Result<Analysis, ScenarioError> {
    let about = ck.choice(
        a.about.as_ref(),
        "analysis.about",
        ("state", "reference or static"),
        About::Reference,
        About::parse,
    )?;
    let expected = format!("one of {}", Method::NAMES.join(", "));
    let method = ck.choice(a.method.as_ref(), "analysis.method", ("method", &expected), Method::Auto, Method::parse)?;
    let shift_hz = match &a.shift {
        None => None,
        Some(s) if s.get_ref().is_finite() => Some(*s.get_ref()),
        Some(s) => {
            return Err(ck.err(
                Some(s.span()),
                "analysis.shift",
                format!("must be a finite frequency [Hz], got {}", s.get_ref()),
            ))
        }
    };
    if let (About::Reference, Some(s)) = (about, &a.load_steps) {
        return Err(ck.err(
            Some(s.span()),
            "analysis.load_steps",
            "applies to a modal analysis only with about = \"static\" (the reference is unloaded)",
        ));
    }
    Ok(Analysis::Modal {
        modes: a.modes.as_ref().map(|s| ck.count(s, "analysis.modes", 10_000)).transpose()?.unwrap_or(10),
        about,
        method,
        shift_hz,
        load_steps: load_steps(ck, a)?,
    })
}

/// The analysis' settings against the rest of the file: those of another
/// integrator, a step longer than the output interval, more modes than
/// free coordinates (`meshes` of `plates`; `plate`: `false` for a file of
/// bodies alone).
pub(super) fn fits(
    ck: &Checker,
    spec: &FileSpec,
    analysis: &Analysis,
    plates: &[PlateDef],
    meshes: &[Mesh],
    plate: bool,
) -> Result<(), ScenarioError> {
    match analysis {
        Analysis::Dynamic { integrator, dt, .. } => dynamic_fits(ck, spec, *integrator, *dt),
        Analysis::Modal { modes, about, method, .. } => {
            // Bodies add 12 coordinates each (joints then take some away: the
            // solver says so if too few are left).
            let n_free = if plate {
                plates.iter().zip(meshes).map(|(p, m)| crate::model::DofMap::new(m, &p.supports).n_free()).sum()
            } else {
                0
            } + crate::model::body::BODY_COORDS * spec.body.len();
            modal_fits(ck, spec, *modes, *about, *method, n_free)
        }
        Analysis::Static { .. } => Ok(()),
    }
}

/// [`fits`] of a dynamic analysis with `integrator` and step `dt`.
fn dynamic_fits(ck: &Checker, spec: &FileSpec, integrator: Integrator, dt: Option<f64>) -> Result<(), ScenarioError> {
    // rho_inf in a file that names verlet itself is a mistake; a file
    // whose integrator was switched on the command line keeps its value.
    let from_file = spec.analysis.integrator.as_ref().is_none_or(|i| !overridden(i.span().start));
    if let (Some(r), true, Integrator::Verlet) = (&spec.analysis.rho_inf, from_file, integrator) {
        return Err(ck.err(
            Some(r.span()),
            "analysis.rho_inf",
            "applies to the generalized-alpha integrator, not to verlet",
        ));
    }
    if let (Some(dt), Some(every)) = (dt, spec.output.as_ref().and_then(|o| o.every.as_ref())) {
        if *every.get_ref() < dt * (1.0 - 1e-9) {
            return Err(ck.err(
                Some(every.span()),
                "output.every",
                format!("the output interval {} s is shorter than the time step {dt} s", every.get_ref()),
            ));
        }
    }
    // analysis.tolerance sets the error of the implicit automatic step
    // and nothing else: anywhere else it would be silently ignored.
    if let Some(r) = &spec.analysis.tolerance {
        if integrator == Integrator::Verlet {
            return Err(ck.err(
                Some(r.span()),
                "analysis.tolerance",
                "applies to the generalized-alpha integrator with dt = \"auto\", not to verlet \
                 (whose automatic step follows the stability limit)",
            ));
        }
        if dt.is_some() {
            return Err(ck.err(
                Some(r.span()),
                "analysis.tolerance",
                "sets the error of dt = \"auto\"; with a fixed dt it would have no effect",
            ));
        }
    }
    Ok(())
}

/// [`fits`] of a modal analysis on a model of `n_free` free coordinates.
fn modal_fits(
    ck: &Checker,
    spec: &FileSpec,
    modes: usize,
    about: About,
    method: Method,
    n_free: usize,
) -> Result<(), ScenarioError> {
    if modes > n_free {
        let span = spec.analysis.modes.as_ref().map(|m| m.span()).or(Some(spec.analysis.kind.span()));
        return Err(ck.err(
            span,
            "analysis.modes",
            format!(
                "{modes} modes asked for{}, but the model has only {n_free} free coordinates",
                if spec.analysis.modes.is_none() { " (the default)" } else { "" }
            ),
        ));
    }
    if method == Method::Dense && n_free > DENSE_MAX {
        return Err(ck.err(
            spec.analysis.method.as_ref().map(|m| m.span()),
            "analysis.method",
            format!(
                "the dense method handles at most {DENSE_MAX} free coordinates, this model has {n_free}; \
                 use \"shift-invert\" or \"auto\""
            ),
        ));
    }
    if about == About::Static && spec.support.is_empty() && spec.joint.is_empty() && spec.spring.is_empty() {
        return Err(ck.err(
            spec.analysis.about.as_ref().map(|m| m.span()),
            "analysis.about",
            "about = \"static\" needs at least one [[support]], [[joint]] or [[spring]]: an unsupported plate has no equilibrium",
        ));
    }
    Ok(())
}
