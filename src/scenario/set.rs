//! Dotted-key settings: `lamina run FILE --set material.youngs_modulus=2e5`
//! and, in the Python package, `scenario["analysis.t_end"] = 0.2`
//! (SCENARIO.md, PYTHON.md).
//!
//! A setting replaces (or adds) one value of the parsed document before it
//! is checked, so it is checked exactly like the file: a wrong type, an
//! unknown key or a non-physical value gives the file's message, naming the
//! key and the command line. Keys are table paths (`analysis.t_end`); an
//! array of tables is entered by the `name` of one of its tables
//! (`joint.root.stiffness`, `sensor.corner.point`) or by its index as in the
//! messages (`support[0].edge`). A value is TOML (`2e5`, `[10, 10]`,
//! `"verlet"`); text that is not TOML is taken as a string, so
//! `--set analysis.integrator=generalized-alpha` needs no quotes.

use super::ScenarioError;
use std::borrow::Cow;
use toml::de::{DeTable, DeValue};
use toml::Spanned;

/// Most settings on one scenario.
pub const MAX_SETS: usize = 1000;

/// The span given to the values of setting `index`: offsets just below
/// `usize::MAX` (which marks the named overrides), one per setting, so that
/// a message about a value names the setting it came from.
pub(super) fn span_of(index: usize) -> usize {
    usize::MAX - 1 - index
}

/// The setting whose values carry span offset `offset`, if any.
pub(super) fn index_of(offset: usize) -> Option<usize> {
    let i = usize::MAX.checked_sub(offset)?.checked_sub(1)?;
    (i < MAX_SETS).then_some(i)
}

/// Split `KEY=VALUE` (the command line's form).
pub fn split(arg: &str) -> Result<(String, String), String> {
    match arg.split_once('=') {
        Some((k, v)) if !k.trim().is_empty() => Ok((k.trim().to_string(), v.trim().to_string())),
        _ => Err(format!("expected KEY=VALUE (e.g. material.youngs_modulus=2e5), got '{arg}'")),
    }
}

/// An error about setting `key`.
fn error(key: &str, message: impl Into<String>) -> ScenarioError {
    ScenarioError {
        file: "command line".to_string(),
        line: None,
        key: format!("{key} (as set)"),
        message: message.into(),
    }
}

/// One part of a key path: a table key, optionally with an index.
struct Part<'k> {
    name: &'k str,
    index: Option<usize>,
}

fn parts(key: &str) -> Result<Vec<Part<'_>>, ScenarioError> {
    let bad = || error(key, "a key is names joined by '.', each letters, digits, '_' or '-', optionally with [index]");
    let mut out = Vec::new();
    for part in key.split('.') {
        let (name, index) = match part.split_once('[') {
            Some((n, rest)) => {
                let i = rest.strip_suffix(']').and_then(|i| i.parse::<usize>().ok()).ok_or_else(bad)?;
                (n, Some(i))
            }
            None => (part, None),
        };
        if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
            return Err(bad());
        }
        out.push(Part { name, index });
    }
    Ok(out)
}

/// Give `v` and everything in it the span `at..at`.
fn respan(v: &mut Spanned<DeValue<'_>>, at: usize) {
    let mut inner = std::mem::replace(v.get_mut(), DeValue::Boolean(false));
    match &mut inner {
        DeValue::Array(a) => a.iter_mut().for_each(|e| respan(e, at)),
        DeValue::Table(t) => {
            let entries: Vec<_> = std::mem::take(t).into_iter().collect();
            for (k, mut e) in entries {
                respan(&mut e, at);
                t.insert(Spanned::new(at..at, k.into_inner()), e);
            }
        }
        _ => {}
    }
    *v = Spanned::new(at..at, inner);
}

/// The value of a setting: TOML, else the text as a string.
fn value<'i>(text: &'i str, at: usize) -> Spanned<DeValue<'i>> {
    let mut v = DeValue::parse(text).unwrap_or_else(|_| Spanned::new(0..0, DeValue::String(Cow::Borrowed(text))));
    respan(&mut v, at);
    v
}

fn entry<'t, 'i>(table: &'t mut DeTable<'i>, name: &str) -> Option<&'t mut Spanned<DeValue<'i>>> {
    table.iter_mut().find(|(k, _)| k.get_ref() == name).map(|(_, v)| v)
}

/// Apply the settings `sets` (key, value text) to the document `doc`, in order.
pub fn apply<'i>(doc: &mut DeTable<'i>, sets: &'i [(String, String)]) -> Result<(), ScenarioError> {
    if sets.len() > MAX_SETS {
        return Err(error(&sets[sets.len() - 1].0, format!("at most {MAX_SETS} settings")));
    }
    for (i, (key, text)) in sets.iter().enumerate() {
        let at = span_of(i);
        let parts = parts(key)?;
        let mut table: &mut DeTable<'i> = doc;
        let mut k = 0;
        while k + 1 < parts.len() {
            let part = &parts[k];
            if entry(table, part.name).is_none() {
                if part.index.is_some() {
                    return Err(error(key, format!("there is no [[{}]] to index", part.name)));
                }
                let fresh = Spanned::new(at..at, DeValue::Table(DeTable::default()));
                table.insert(Spanned::new(at..at, Cow::Owned(part.name.to_string())), fresh);
            }
            let here = entry(table, part.name).expect("present");
            let kind = here.get_ref().type_str();
            table = match here.get_mut() {
                DeValue::Table(t) if part.index.is_none() => t,
                DeValue::Array(a) => {
                    let len = a.len();
                    let i = match part.index {
                        Some(i) => i,
                        None => {
                            // The next part names one of the array's tables.
                            k += 1;
                            let name = parts[k].name;
                            let found = a.iter().position(|e| {
                                e.get_ref().as_table().and_then(|t| t.get("name")).and_then(|n| n.get_ref().as_str())
                                    == Some(name)
                            });
                            if k + 1 == parts.len() {
                                return Err(error(key, format!("names a [[{}]]; a key of it must follow", part.name)));
                            }
                            found.ok_or_else(|| error(key, format!("no [[{}]] has name = \"{name}\"", part.name)))?
                        }
                    };
                    let elem = a.get_mut(i).ok_or_else(|| {
                        error(key, format!("[[{}]] has {len} entries; index {i} is out of range", part.name))
                    })?;
                    match elem.get_mut() {
                        DeValue::Table(t) => t,
                        _ => return Err(error(key, format!("{}[{i}] is not a table", part.name))),
                    }
                }
                DeValue::Table(_) => {
                    return Err(error(key, format!("{} is a table, not an array of tables", part.name)))
                }
                _ => return Err(error(key, format!("{} is a {kind}, not a table", part.name))),
            };
            k += 1;
        }
        let last = parts.last().expect("at least one part");
        if last.index.is_some() {
            return Err(error(key, "the last part of a key names a value; it takes no index"));
        }
        let v = value(text, at);
        match entry(table, last.name) {
            Some(old) => *old = v,
            None => {
                table.insert(Spanned::new(at..at, Cow::Owned(last.name.to_string())), v);
            }
        }
    }
    Ok(())
}

/// The document `src` with `sets` applied, as a TOML table (what a
/// scenario with settings holds; `file` names it in messages).
pub fn document(src: &str, file: &str, sets: &[(String, String)]) -> Result<toml::Table, ScenarioError> {
    let syntax = |e: toml::de::Error| ScenarioError {
        file: file.to_string(),
        line: None,
        key: String::new(),
        message: e.message().trim().replace('\n', " "),
    };
    let mut doc = DeTable::parse(src).map_err(syntax)?;
    apply(doc.get_mut(), sets)?;
    serde::Deserialize::deserialize(toml::de::Deserializer::from(doc)).map_err(syntax)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(src: &str, sets: &[(&str, &str)]) -> Result<toml::Table, ScenarioError> {
        let sets: Vec<(String, String)> = sets.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
        document(src, "test", &sets)
    }

    const SRC: &str = "[a]\nx = 1.0\n[[j]]\nname = \"root\"\nk = 2\n[[j]]\nname = \"tip\"\nk = 3\n";

    #[test]
    fn settings_replace_and_add_values_by_table_name_and_index() {
        let t = set(SRC, &[("a.x", "2e5"), ("a.y", "[1, 2]"), ("j.tip.k", "7"), ("j[0].k", "5"), ("b.c", "verlet")])
            .unwrap();
        assert_eq!(t["a"]["x"].as_float(), Some(2e5));
        assert_eq!(t["a"]["y"].as_array().map(|a| a.len()), Some(2));
        assert_eq!(t["j"][1]["k"].as_integer(), Some(7));
        assert_eq!(t["j"][0]["k"].as_integer(), Some(5));
        assert_eq!(t["b"]["c"].as_str(), Some("verlet"), "text that is not TOML is a string");
    }

    #[test]
    fn bad_paths_name_the_key() {
        for (key, says) in [
            ("j.nobody.k", "no [[j]] has name = \"nobody\""),
            ("j[5].k", "index 5 is out of range"),
            ("a.x.z", "a float, not a table"),
            ("a..x", "names joined by '.'"),
            ("j.root", "a key of it must follow"),
        ] {
            let e = set(SRC, &[(key, "1")]).unwrap_err();
            assert_eq!(e.key, format!("{key} (as set)"));
            assert!(e.message.contains(says), "{key}: {}", e.message);
        }
    }

    #[test]
    fn each_setting_has_a_span_of_its_own() {
        assert_eq!(index_of(span_of(0)), Some(0));
        assert_eq!(index_of(span_of(7)), Some(7));
        assert_eq!(index_of(usize::MAX), None, "the named overrides");
        assert_eq!(index_of(12), None);
    }
}
