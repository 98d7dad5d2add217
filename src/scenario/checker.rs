//! The checker of a scenario's values: it builds the errors that name file,
//! line and key, and holds the files the scenario refers to.

use super::set;
use crate::mesh::Edge;
use crate::model::table::TimeTable;
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::ops::Range;
use std::path::Path;
use toml::Spanned;

/// A problem in a scenario file, with where it is.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub struct ScenarioError {
    /// The file (as given, or `<builtin NAME>`).
    pub file: String,
    /// 1-based line, where known.
    pub line: Option<usize>,
    /// Dotted key path, e.g. `material.poisson_ratio` or `support[2].point`
    /// (`support[0]` is the first `[[support]]`); empty if not known.
    pub key: String,
    /// What is wrong and what is accepted.
    pub message: String,
}

impl std::fmt::Display for ScenarioError {
    /// `file:line: key: message`, leaving out what is not known.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut parts = Vec::new();
        if !self.file.is_empty() {
            parts.push(match self.line {
                Some(l) => format!("{}:{l}", self.file),
                None => self.file.clone(),
            });
        }
        if !self.key.is_empty() {
            parts.push(self.key.clone());
        }
        parts.push(self.message.clone());
        write!(f, "{}", parts.join(": "))
    }
}

/// Byte offset to 1-based line.
fn line_of(src: &str, offset: usize) -> usize {
    src[..offset.min(src.len())].bytes().filter(|&b| b == b'\n').count() + 1
}

/// Checks values and builds errors pointing into one file.
pub(super) struct Checker<'a> {
    /// The file's name as messages give it (empty: a dictionary).
    pub(super) file: &'a str,
    /// Its text.
    pub(super) src: &'a str,
    /// The dotted-key settings applied (their keys name their messages).
    pub(super) sets: &'a [(String, String)],
    /// Files the scenario refers to (drive tables), by path: given ones are
    /// used instead of the disk; every one read is recorded.
    pub(super) attachments: RefCell<BTreeMap<String, String>>,
}

/// Span given to values that come from the command line, not the file.
pub(super) const OVERRIDE: usize = usize::MAX;

/// Whether a value at span offset `start` was given on the command line
/// (a named override or a `--set`), not in the file.
pub(super) fn overridden(start: usize) -> bool {
    start == OVERRIDE || set::index_of(start).is_some()
}

/// A value that comes from elsewhere than the file (an override, or the
/// stand-in plate of a file of bodies alone).
pub(super) fn over<T>(x: T) -> Spanned<T> {
    Spanned::new(OVERRIDE..OVERRIDE, x)
}

/// `text` fit for a one-line message: control characters (a line break
/// inside a quoted value, a stray `\r` in a header) escaped, and at most
/// `max` characters.
fn printable(text: &str, max: usize) -> String {
    let mut out = String::new();
    for (i, c) in text.chars().enumerate() {
        if i == max {
            out.push_str("...");
            break;
        }
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

impl Checker<'_> {
    /// The error `message` at `key`, placed by `span` in the file or on
    /// the command line.
    pub(super) fn err(&self, span: Option<Range<usize>>, key: &str, message: impl Into<String>) -> ScenarioError {
        let (key, message) = (printable(key, 80), printable(&message.into(), 400));
        let from_settings = span.as_ref().is_some_and(|s| set::index_of(s.start).is_some());
        if span.as_ref().is_some_and(|s| s.start == OVERRIDE) || from_settings {
            return ScenarioError {
                file: "command line".to_string(),
                line: None,
                key: format!("{key} (as overridden)"),
                message,
            };
        }
        // A scenario given as a dictionary (the Python package) has no
        // file and no lines: its messages are `key: message`.
        let line = if self.file.is_empty() { None } else { span.map(|s| line_of(self.src, s.start)) };
        ScenarioError { file: self.file.to_string(), line, key, message }
    }

    /// `v`, if every number of it is finite.
    pub(super) fn finite<const N: usize>(&self, v: &Spanned<[f64; N]>, key: &str) -> Result<[f64; N], ScenarioError> {
        if v.get_ref().iter().all(|x| x.is_finite()) {
            Ok(*v.get_ref())
        } else {
            Err(self.err(Some(v.span()), key, "must be finite numbers"))
        }
    }

    /// `v`, if finite and positive (`unit` for the message).
    pub(super) fn positive(&self, v: &Spanned<f64>, key: &str, unit: &str) -> Result<f64, ScenarioError> {
        let x = *v.get_ref();
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(self.err(Some(v.span()), key, format!("must be a positive number [{unit}], got {x}")))
        }
    }

    /// `v` (0 if not given), if finite and not negative.
    pub(super) fn non_negative(&self, v: &Option<Spanned<f64>>, key: &str, unit: &str) -> Result<f64, ScenarioError> {
        match v {
            None => Ok(0.0),
            Some(v) => {
                let x = *v.get_ref();
                if x.is_finite() && x >= 0.0 {
                    Ok(x)
                } else {
                    Err(self.err(Some(v.span()), key, format!("must be zero or positive [{unit}], got {x}")))
                }
            }
        }
    }

    /// `v`, if a whole number from 1 to `max`.
    pub(super) fn count(&self, v: &Spanned<i64>, key: &str, max: i64) -> Result<usize, ScenarioError> {
        let x = *v.get_ref();
        if (1..=max).contains(&x) {
            Ok(x as usize)
        } else {
            Err(self.err(Some(v.span()), key, format!("must be a whole number from 1 to {max}, got {x}")))
        }
    }

    /// The plate edge `v` names.
    pub(super) fn edge(&self, v: &Spanned<String>, key: &str) -> Result<Edge, ScenarioError> {
        Edge::parse(v.get_ref()).ok_or_else(|| {
            self.err(Some(v.span()), key, format!("unknown edge '{}'; expected one of x0, x1, y0, y1", v.get_ref()))
        })
    }

    /// What the name `v` stands for through `parse` (`default` where it is
    /// not given); an unknown name is the error `unknown WHAT 'NAME';
    /// expected EXPECTED`.
    pub(super) fn choice<T>(
        &self,
        v: Option<&Spanned<String>>,
        key: &str,
        (what, expected): (&str, &str),
        default: T,
        parse: impl Fn(&str) -> Option<T>,
    ) -> Result<T, ScenarioError> {
        match v {
            None => Ok(default),
            Some(v) => parse(v.get_ref()).ok_or_else(|| {
                self.err(Some(v.span()), key, format!("unknown {what} '{}'; expected {expected}", v.get_ref()))
            }),
        }
    }

    /// A name that heads CSV columns (`NAME.x`): letters, digits, `_` or
    /// `-`, and not `taken` already by another `what`.
    pub(super) fn column_name(
        &self,
        name: &Spanned<String>,
        key: &str,
        what: &str,
        taken: impl Fn(&str) -> bool,
    ) -> Result<String, ScenarioError> {
        let n = name.get_ref();
        let valid = !n.is_empty() && n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if !valid {
            return Err(self.err(
                Some(name.span()),
                &format!("{key}.name"),
                "must be letters, digits, '_' or '-' (it names CSV columns)",
            ));
        }
        if taken(n) {
            return Err(self.err(
                Some(name.span()),
                &format!("{key}.name"),
                format!("{what} name '{n}' is used twice"),
            ));
        }
        Ok(n.clone())
    }

    /// The CSV file `name` (relative to the scenario's folder) as a time
    /// table of the columns `names`; its text is kept with the scenario
    /// ([`Scenario::attachments`](super::Scenario::attachments)), so that it is read once and travels
    /// with a checkpoint.
    pub(super) fn time_table(&self, name: &str, names: &[&str]) -> Result<TimeTable, String> {
        let base = Path::new(self.file).parent().unwrap_or(Path::new("."));
        let path = base.join(name);
        let key = path.display().to_string();
        let known = self.attachments.borrow().get(&key).cloned();
        let text = match known {
            Some(text) => text,
            None => std::fs::read_to_string(&path).map_err(|e| format!("cannot read {key}: {e}"))?,
        };
        self.attachments.borrow_mut().insert(key.clone(), text.clone());
        TimeTable::parse(&text, &key, names)
    }

    /// Reject keys that do not belong to a kind.
    pub(super) fn forbid(
        &self,
        present: &[(&str, Option<Range<usize>>)],
        prefix: &str,
        kind: &str,
    ) -> Result<(), ScenarioError> {
        for (name, span) in present {
            if let Some(span) = span {
                return Err(self.err(
                    Some(span.clone()),
                    &format!("{prefix}.{name}"),
                    format!("does not apply to kind '{kind}'"),
                ));
            }
        }
        Ok(())
    }

    /// The value `v` that kind `kind` cannot do without (`table`: where
    /// to point if it is left out).
    pub(super) fn require<'b, T>(
        &self,
        v: &'b Option<T>,
        table: Option<Range<usize>>,
        key: &str,
        kind: &str,
    ) -> Result<&'b T, ScenarioError> {
        v.as_ref().ok_or_else(|| self.err(table, key, format!("is required for kind '{kind}'")))
    }
}
