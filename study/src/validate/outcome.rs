//! How the cases come out: per mesh, per case and for the whole study, and
//! the numbers as the report shows them.

use super::catalogue::Case;

/// The result on one mesh of a sequence.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshResult {
    /// Elements per side (or along the strip).
    pub elements: usize,
    /// The result, as the report shows it.
    pub result: String,
    /// The relative error (the largest of the case's errors); NaN if the
    /// solver failed.
    pub error: f64,
    /// The solver's message if it failed.
    pub failure: Option<String>,
}

/// A case and how it came out.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// The case.
    pub case: Case,
    /// The reference, as the report shows it.
    pub reference: String,
    /// The result on the checked mesh.
    pub result: String,
    /// The error on the checked mesh, as the report shows it.
    pub error: String,
    /// Per mesh of a mesh-sequence case.
    pub sequence: Vec<MeshResult>,
    /// The coarsest mesh of the sequence from which on the error stays
    /// within the tolerance (mesh-sequence cases).
    pub within_from: Option<usize>,
    /// Whether the case passes.
    pub pass: bool,
    /// Why it failed, if a solver failed.
    pub failure: Option<String>,
}

/// The study: its outcomes, and whether it is the quick subset.
#[derive(Clone, Debug, PartialEq)]
pub struct Report {
    /// `--quick`.
    pub quick: bool,
    /// One per case.
    pub outcomes: Vec<Outcome>,
}

impl Report {
    /// How many cases pass and fail.
    pub fn counts(&self) -> (usize, usize) {
        let pass = self.outcomes.iter().filter(|o| o.pass).count();
        (pass, self.outcomes.len() - pass)
    }
}

/// The outcome of a dynamic check.
pub(super) struct Measured {
    pub(super) result: String,
    pub(super) error: String,
    /// The values the tolerance applies to.
    pub(super) values: Vec<f64>,
    pub(super) sequence: Vec<MeshResult>,
}

/// `v` as a percentage.
pub(super) fn percent(v: f64) -> String {
    let p = 100.0 * v;
    if (0.1..1e4).contains(&p.abs()) || p == 0.0 {
        format!("{p:.3} %")
    } else {
        format!("{p:.2e} %")
    }
}

/// `v` as a percentage with its sign; `-` for NaN.
pub(super) fn signed_percent(v: f64) -> String {
    if v.is_nan() {
        return "-".into();
    }
    let p = 100.0 * v;
    if (0.1..1e4).contains(&p.abs()) || p == 0.0 {
        format!("{p:+.3} %")
    } else {
        format!("{p:+.2e} %")
    }
}
