//! `lamina._lamina`: the compiled part of the Python package `lamina`
//! (PYTHON.md). It calls Lamina's own scenario parser, checks, runs and
//! output code, the same as the `lamina` command; results come from the run
//! in memory, never from its files. The Python part (`lamina/__init__.py`)
//! wraps them in `Result` and adds `sweep`.
//!
//! Every run works on a thread of its own with the GIL released, while the
//! calling thread waits and, every few milliseconds, lets Python run its
//! signal handlers: Ctrl-C then raises `KeyboardInterrupt` there, and the
//! run stops after its current step, its outputs as the command leaves them.

use lamina::run::{self, Outcome, Progress, Record, RunError, RunOptions, Series};
use lamina::scenario::{Overrides, Scenario as Checked, ScenarioError as Problem};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

create_exception!(
    lamina,
    ScenarioError,
    PyException,
    "A scenario that cannot be run: the message is the command's `file:line: key: message` (`key: message` for a dictionary)."
);

fn scenario_error(e: &Problem) -> PyErr {
    ScenarioError::new_err(e.to_string())
}

/// A Python value as a TOML value (dict, list, tuple, bool, int, float, str).
fn to_toml(v: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
    let bad = || {
        PyTypeError::new_err(format!(
            "{key}: cannot be written in a scenario: {}",
            v.repr().map_or_else(|_| "?".into(), |r| r.to_string())
        ))
    };
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return Ok(toml::Value::Integer(v.extract()?));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(v.extract()?));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, x) in d.iter() {
            let k: String = k.extract().map_err(|_| bad())?;
            let sub = format!("{key}{}{k}", if key.is_empty() { "" } else { "." });
            t.insert(k, to_toml(&x, &sub)?);
        }
        return Ok(toml::Value::Table(t));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let mut a = Vec::new();
        for (i, x) in v.try_iter()?.enumerate() {
            a.push(to_toml(&x?, &format!("{key}[{i}]"))?);
        }
        return Ok(toml::Value::Array(a));
    }
    // numpy scalars and other numbers
    if let Ok(f) = v.extract::<f64>() {
        return Ok(toml::Value::Float(f));
    }
    Err(bad())
}

/// A TOML value as a Python value.
fn from_toml<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::String(s) => s.into_pyobject(py)?.into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => f.into_pyobject(py)?.into_any(),
        toml::Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        toml::Value::Datetime(d) => d.to_string().into_pyobject(py)?.into_any(),
        toml::Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(from_toml(py, x)?)?;
            }
            l.into_any()
        }
        toml::Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, x) in t {
                d.set_item(k, from_toml(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// A scenario: the text of a file (or of a dictionary), the dotted-key
/// settings made on it, and the files it refers to — checked at every
/// change exactly as `lamina run` checks it.
#[pyclass(module = "lamina", name = "Scenario")]
#[derive(Clone)]
struct Scenario {
    file: String,
    source: String,
    sets: Vec<(String, String)>,
    attachments: BTreeMap<String, String>,
    checked: Checked,
}

impl Scenario {
    fn check(
        file: String,
        source: String,
        sets: Vec<(String, String)>,
        attachments: BTreeMap<String, String>,
    ) -> PyResult<Self> {
        let overrides = Overrides { sets: sets.clone(), ..Default::default() };
        let checked =
            Checked::parse_attached(&source, &file, &overrides, &attachments).map_err(|e| scenario_error(&e))?;
        let attachments = checked.attachments.clone();
        Ok(Self { file, source, sets, attachments, checked })
    }

    /// The document after the settings, as a TOML table.
    fn table(&self) -> PyResult<toml::Table> {
        lamina::scenario::set::document(&self.source, &self.file, &self.sets).map_err(|e| scenario_error(&e))
    }

    /// The checked scenario with these run options on top.
    fn with(&self, extra: Overrides) -> PyResult<Checked> {
        let overrides = Overrides { sets: self.sets.clone(), ..extra };
        Checked::parse_attached(&self.source, &self.file, &overrides, &self.attachments).map_err(|e| scenario_error(&e))
    }
}

#[pymethods]
impl Scenario {
    /// Read and check the scenario file at `path` (and the files it refers to).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        let file = path.display().to_string();
        let source = std::fs::read_to_string(&path).map_err(|e| {
            scenario_error(&Problem {
                file: file.clone(),
                line: None,
                key: String::new(),
                message: format!("cannot read the file: {e}"),
            })
        })?;
        Self::check(file, source, Vec::new(), BTreeMap::new())
    }

    /// Check scenario text `text`; `file` names it in messages (and is where
    /// relative file names in it start from).
    #[staticmethod]
    #[pyo3(signature = (text, file = None))]
    fn from_toml(text: String, file: Option<String>) -> PyResult<Self> {
        Self::check(file.unwrap_or_else(|| "<text>".into()), text, Vec::new(), BTreeMap::new())
    }

    /// Check a scenario given as a dictionary of the file's tables
    /// (`{"plate": {...}, "support": [{...}], ...}`); messages are `key: message`.
    #[staticmethod]
    fn from_dict(d: &Bound<'_, PyDict>) -> PyResult<Self> {
        let toml::Value::Table(t) = to_toml(d.as_any(), "")? else { unreachable!("a dict") };
        let text = toml::to_string(&t).map_err(|e| PyValueError::new_err(e.to_string()))?;
        Self::check(String::new(), text, Vec::new(), BTreeMap::new())
    }

    /// Set one value by its dotted key (`"analysis.t_end"`, `"joint.root.stiffness"`,
    /// `"support[0].edge"`); checked at once like the file (`ScenarioError`).
    fn __setitem__(&mut self, key: String, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let text = to_toml(value, &key)?.to_string();
        // A key set again replaces its earlier setting.
        let mut sets: Vec<(String, String)> = self.sets.iter().filter(|(k, _)| *k != key).cloned().collect();
        sets.push((key, text));
        *self = Self::check(self.file.clone(), self.source.clone(), sets, self.attachments.clone())?;
        Ok(())
    }

    /// The value at a dotted key (after the settings), e.g. `sc["analysis.t_end"]`.
    fn __getitem__<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyAny>> {
        let d = from_toml(py, &toml::Value::Table(self.table()?))?;
        let mut here = d;
        let missing = || pyo3::exceptions::PyKeyError::new_err(key.to_string());
        for part in key.split('.') {
            // `name[i]`: the i-th table of an array of tables.
            let (name, index) = match part.split_once('[') {
                Some((n, i)) => (n, Some(i.trim_end_matches(']').parse::<usize>().map_err(|_| missing())?)),
                None => (part, None),
            };
            let next = if let Ok(l) = here.cast::<PyList>() {
                l.iter()
                    .find(|e| e.get_item("name").ok().and_then(|n| n.extract::<String>().ok()).as_deref() == Some(name))
            } else {
                here.get_item(name).ok()
            };
            here = next.ok_or_else(missing)?;
            if let Some(i) = index {
                here = here.get_item(i).map_err(|_| missing())?;
            }
        }
        Ok(here)
    }

    /// The scenario as a dictionary of its tables (after the settings).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        from_toml(py, &toml::Value::Table(self.table()?))
    }

    /// The scenario as TOML text (after the settings).
    fn to_toml(&self) -> PyResult<String> {
        toml::to_string(&self.table()?).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The file it came from (`""` for a dictionary).
    #[getter]
    fn file(&self) -> String {
        self.file.clone()
    }

    /// The kind of analysis: "static", "dynamic" or "modal".
    #[getter]
    fn analysis(&self) -> String {
        self.checked.analysis.name().to_string()
    }

    fn __repr__(&self) -> String {
        let plates: Vec<String> = self
            .checked
            .plates
            .iter()
            .map(|p| format!("{} formulation, {} x {} elements", p.formulation.name(), p.elements.0, p.elements.1))
            .collect();
        format!(
            "Scenario({:?}, {} analysis, {}, {} setting(s))",
            self.file,
            self.checked.analysis.name(),
            plates.join("; "),
            self.sets.len()
        )
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let rebuild = py.import("lamina._lamina")?.getattr("_scenario_from_state")?;
        let args = (self.file.clone(), self.source.clone(), self.sets.clone(), self.attachments.clone());
        (rebuild, args).into_pyobject(py)
    }

    fn __copy__(&self) -> Self {
        self.clone()
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.clone()
    }
}

/// Rebuild a pickled scenario (text, settings and the files it refers to).
#[pyfunction]
fn _scenario_from_state(
    file: String,
    source: String,
    sets: Vec<(String, String)>,
    attachments: BTreeMap<String, String>,
) -> PyResult<Scenario> {
    Scenario::check(file, source, sets, attachments)
}

/// Stops a run when the flag is raised (Ctrl-C seen by the calling thread).
struct Flag<'a>(&'a AtomicBool);

impl Progress for Flag<'_> {
    fn update(&mut self, _t: f64, _steps: usize) -> bool {
        !self.0.load(Ordering::Relaxed)
    }
}

/// Do `work` on a thread of its own with the GIL released; meanwhile run
/// Python's signal handlers every few milliseconds, and raise the flag
/// `work` is given when one raises (Ctrl-C: `KeyboardInterrupt`), which is
/// then returned beside `work`'s result.
fn off_the_gil<T: Send>(py: Python<'_>, work: impl FnOnce(&AtomicBool) -> T + Send) -> (T, Option<PyErr>) {
    let stop = AtomicBool::new(false);
    let done = AtomicBool::new(false);
    let mut raised = None;
    let out = std::thread::scope(|s| {
        let worker = s.spawn(|| {
            let r = work(&stop);
            done.store(true, Ordering::SeqCst);
            r
        });
        loop {
            let finished = py.detach(|| {
                for _ in 0..20 {
                    if done.load(Ordering::SeqCst) {
                        return true;
                    }
                    std::thread::sleep(Duration::from_millis(1));
                }
                done.load(Ordering::SeqCst)
            });
            if finished {
                break;
            }
            if raised.is_none() {
                if let Err(e) = py.check_signals() {
                    stop.store(true, Ordering::SeqCst);
                    raised = Some(e);
                }
            }
        }
        worker.join()
    });
    match out {
        Ok(v) => (v, raised),
        Err(panic) => std::panic::resume_unwind(panic),
    }
}

/// One table as `(columns, 2-D array)`.
fn series<'py>(py: Python<'py>, s: &Series) -> PyResult<Bound<'py, PyTuple>> {
    let n = s.columns.len();
    let flat: Vec<f64> = s.rows.iter().flat_map(|r| r.iter().copied()).collect();
    let a = PyArray1::from_vec(py, flat).reshape([s.rows.len(), n])?;
    (s.columns.clone(), a).into_pyobject(py)
}

/// What the Python `Result` is made of: status, summary (JSON text) and the
/// tables of the record.
fn outcome_dict<'py>(
    py: Python<'py>,
    summary: &lamina::output::Summary,
    record: &Record,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("status", summary.status.clone())?;
    let json = serde_json::to_string(summary).map_err(|e| PyValueError::new_err(e.to_string()))?;
    d.set_item("summary", json)?;
    d.set_item("sensors", series(py, &record.sensors)?)?;
    d.set_item("energy", series(py, &record.energy)?)?;
    if let Some(b) = &record.bodies {
        d.set_item("bodies", series(py, b)?)?;
    }
    if let Some(j) = &record.joints {
        d.set_item("joints", series(py, j)?)?;
    }
    Ok(d)
}

/// Run scenario `sc` whole (see `lamina.run`); returns the parts of a `Result`.
#[pyfunction]
#[pyo3(signature = (sc, out = None, t_end = None, dt = None, formulation = None, elements = None, integrator = None, threads = None))]
#[allow(clippy::too_many_arguments)]
fn _run<'py>(
    py: Python<'py>,
    sc: &Scenario,
    out: Option<PathBuf>,
    t_end: Option<f64>,
    dt: Option<f64>,
    formulation: Option<String>,
    elements: Option<(i64, i64)>,
    integrator: Option<String>,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let in_memory = out.is_none();
    let scenario = sc.with(Overrides { formulation, elements, dt, t_end, out, integrator, sets: Vec::new() })?;
    let opts = RunOptions { threads, in_memory, ..Default::default() };
    let (o, raised): (Outcome, _) = off_the_gil(py, |stop| run::run_recorded(&scenario, &opts, &mut Flag(stop)));
    if let Some(e) = raised {
        return Err(e);
    }
    if let Some(RunError::Io { .. }) = &o.error {
        return Err(pyo3::exceptions::PyOSError::new_err(o.error.map(|e| e.to_string()).unwrap_or_default()));
    }
    outcome_dict(py, &o.summary, &o.record)
}

/// A dynamic run under the caller's control (see `lamina.Simulation`).
#[pyclass(module = "lamina._lamina", name = "_Simulation")]
struct Simulation {
    inner: run::Simulation,
}

#[pymethods]
impl Simulation {
    #[new]
    #[pyo3(signature = (sc, out = None, threads = None))]
    fn new(sc: &Scenario, out: Option<PathBuf>, threads: Option<usize>) -> PyResult<Self> {
        let in_memory = out.is_none();
        let scenario = sc.with(Overrides { out, ..Default::default() })?;
        let opts = RunOptions { threads, in_memory, ..Default::default() };
        let inner = run::Simulation::new(scenario, opts).map_err(|e| ScenarioError::new_err(e.to_string()))?;
        Ok(Self { inner })
    }

    fn advance_to(&mut self, py: Python<'_>, t: f64) -> PyResult<()> {
        let sim = &mut self.inner;
        let (r, raised) = off_the_gil(py, |stop| sim.advance_to(t, &mut Flag(stop)));
        if let Some(e) = raised {
            return Err(e);
        }
        match r {
            Ok(()) => Ok(()),
            Err(RunError::Unsupported(m)) => Err(PyValueError::new_err(m)),
            Err(e) => Err(pyo3::exceptions::PyRuntimeError::new_err(e.to_string())),
        }
    }

    #[getter]
    fn t(&self) -> f64 {
        self.inner.t()
    }

    #[getter]
    fn t_end(&self) -> f64 {
        self.inner.t_end()
    }

    #[getter]
    fn steps(&self) -> usize {
        self.inner.steps()
    }

    #[getter]
    fn coordinates<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.coordinates())
    }

    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.velocities())
    }

    fn nodes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let q = self.inner.coordinates();
        let per = lamina::mesh::COORDS_PER_NODE;
        let xyz: Vec<f64> = q.chunks(per).flat_map(|c| c[..3].to_vec()).collect();
        let n = xyz.len() / 3;
        Ok(PyArray1::from_vec(py, xyz).reshape([n, 3])?.into_any())
    }

    #[pyo3(signature = (x, y, plate=None))]
    fn position<'py>(
        &self,
        py: Python<'py>,
        x: f64,
        y: f64,
        plate: Option<&str>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let r = self
            .inner
            .position(plate, x, y)
            .map_err(PyValueError::new_err)?
            .ok_or_else(|| PyValueError::new_err(format!("({x}, {y}) is not on the plate")))?;
        Ok(PyArray1::from_vec(py, r.to_vec()))
    }

    fn energies<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let e = self.inner.energies();
        let d = PyDict::new(py);
        for (k, v) in [
            ("kinetic", e.kinetic),
            ("elastic", e.elastic),
            ("potential", e.potential),
            ("total", e.total()),
            ("dissipated", e.dissipated),
            ("external_work", e.external_work),
            ("driver_work", e.driver_work),
        ] {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    #[pyo3(signature = (x, y, force, plate=None))]
    fn set_point_force(&mut self, x: f64, y: f64, force: [f64; 3], plate: Option<&str>) -> PyResult<()> {
        self.inner.set_point_force(plate, (x, y), force).map_err(PyValueError::new_err)
    }

    fn result<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        outcome_dict(py, self.inner.summary(), self.inner.record())
    }
}

/// The compiled part of `lamina`.
#[pymodule]
fn _lamina(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ScenarioError", m.py().get_type::<ScenarioError>())?;
    m.add_class::<Scenario>()?;
    m.add_class::<Simulation>()?;
    m.add_function(wrap_pyfunction!(_run, m)?)?;
    m.add_function(wrap_pyfunction!(_scenario_from_state, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
