//! The output thread of a dynamic run: the CSV rows, the VTK files, the
//! plate snapshots of `plate.png`, the strain range and the plots are made
//! off the solver's thread.
//!
//! The solver hands every output step over a bounded channel
//! ([`OutputThread::step`]) and goes on at once; it waits only when the
//! writer has fallen a whole buffer of steps behind. Jobs are done in the
//! order they were sent, so a checkpoint sent after an output step is
//! written after that step's rows and files: a checkpoint never names
//! outputs that are not on disk. A write that fails ends the thread; the
//! next hand-over, or [`OutputThread::finish`], returns its error. Whatever
//! happened, the VTK series written so far is closed (`plate.pvd`).

use super::csv::CsvWriter;
use super::vtk::VtkWriter;
use super::SensorReadings;
use crate::mesh::Mesh;
use crate::model::range::{StrainExtremes, StrainProbe};
use std::path::PathBuf;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;

/// Instants of the snapshots drawn in `plate.png`.
pub const SNAPSHOTS: usize = 6;

/// Memory the queued output steps may take \[bytes\]; the channel holds as
/// many steps as fit (at least 2, at most [`MAX_QUEUED`]).
pub const QUEUE_BYTES: usize = 64 << 20;

/// Most output steps queued at once.
pub const MAX_QUEUED: usize = 32;

/// One output step, as the writer needs it.
#[derive(Clone, Debug)]
pub struct OutputStep {
    /// Time \[s\].
    pub t: f64,
    /// Absolute coordinates, full.
    pub q: Vec<f64>,
    /// Coordinate velocities, full.
    pub v: Vec<f64>,
    /// The row of `sensors.csv` (`t` first).
    pub sensors: Vec<f64>,
    /// The row of `energy.csv` (`t` first).
    pub energy: Vec<f64>,
    /// The sensor readings (what the summary reports of the last step).
    pub readings: SensorReadings,
    /// The rows of `bodies.csv` and `joints.csv` (`t` first), when the
    /// model has bodies or joints.
    pub multibody: Option<(Vec<f64>, Vec<f64>)>,
}

/// What the writer has done so far: the part of a checkpoint that it owns.
#[derive(Clone, Debug, Default)]
pub struct Written {
    /// Output steps written (rows of the CSV files).
    pub outputs: usize,
    /// Plate lines drawn in `plate.png`, with their times.
    pub shapes: Vec<(f64, Vec<Vec<[f64; 3]>>)>,
    /// Each plate's VTK steps written, `(t, file name)` (filled in for the
    /// jobs of [`OutputThread::after_written`] and by [`OutputThread::finish`]).
    pub vtk_series: Vec<Vec<(f64, String)>>,
    /// The same for the bodies' VTK steps.
    pub bodies_vtk_series: Vec<(f64, String)>,
    /// Each plate's largest strains of the steps written.
    pub extremes: Vec<StrainExtremes>,
    /// Time of the last step written \[s\].
    pub last_t: f64,
    /// Its sensor readings.
    pub last_sensors: SensorReadings,
    /// Its row of `energy.csv` (empty before the first step).
    pub last_energy: Vec<f64>,
}

/// A job run on the writer's thread with what it has written so far (a
/// checkpoint file, written after every output step sent before it).
pub type WrittenJob = Box<dyn FnOnce(&Written) -> Result<(), String> + Send>;

enum Job {
    Step(Box<OutputStep>),
    Run(WrittenJob),
}

/// A plate's part of the outputs.
pub struct PlateFiles {
    /// Its mesh.
    pub mesh: Mesh,
    /// Its thickness \[m\] (for the strain range).
    pub thickness: f64,
    /// Its coordinates in the model's full vectors.
    pub coords: std::ops::Range<usize>,
    /// Its VTK series, if written.
    pub vtk: Option<VtkWriter>,
}

impl PlateFiles {
    /// The files of each plate of `model`, with a VTK series named after
    /// the plate (`NAME.pvd`, `NAME_NNNNNN.vtu`) in `dir` if `vtk` is given
    /// (its precision).
    pub fn of(model: &crate::model::Model, dir: &std::path::Path, vtk: Option<super::vtk::Precision>) -> Vec<Self> {
        model
            .plates
            .iter()
            .map(|p| Self {
                mesh: p.mesh.clone(),
                thickness: p.material.thickness,
                coords: p.coords.clone(),
                vtk: vtk.map(|precision| VtkWriter::new(&p.mesh, dir).named(&p.name, &p.name).precision(precision)),
            })
            .collect()
    }
}

/// Everything the writer writes into, handed to [`OutputThread::spawn`].
pub struct OutputFiles {
    /// The plates' meshes and VTK series.
    pub plates: Vec<PlateFiles>,
    /// `sensors.csv` (`None`: a run kept in memory only).
    pub sensors_csv: Option<CsvWriter>,
    /// `energy.csv` (`None`: a run kept in memory only).
    pub energy_csv: Option<CsvWriter>,
    /// `bodies.csv` and `joints.csv`, when the model has bodies or joints.
    pub multibody_csv: Option<(CsvWriter, CsvWriter)>,
    /// The bodies' VTK series, when written.
    pub bodies_vtk: Option<super::multibody::BodiesVtk>,
    /// Draw `sensors.png`, `energy.png` and `plate.png` at the end.
    pub plots: bool,
    /// `false` for a file of bodies alone: no plate snapshots.
    pub plate: bool,
    /// The output directory.
    pub dir: PathBuf,
    /// End time of the run \[s\] (spaces the snapshots).
    pub t_end: f64,
    /// What an earlier run wrote (resuming), else the default.
    pub written: Written,
}

/// The running writer.
pub struct OutputThread {
    tx: Option<SyncSender<Job>>,
    handle: Option<JoinHandle<(Written, Option<String>)>>,
    /// What the writer returned, once it has ended.
    ended: Option<(Option<Written>, Option<String>)>,
}

impl OutputThread {
    /// Start the writer; the queue holds as many steps of `mesh`'s size as
    /// fit in [`QUEUE_BYTES`].
    pub fn spawn(files: OutputFiles) -> Result<Self, String> {
        let step_bytes = 8 * (2 * files.plates.iter().map(|p| p.coords.len()).sum::<usize>() + 64);
        let capacity = (QUEUE_BYTES / step_bytes).clamp(2, MAX_QUEUED);
        let (tx, rx) = sync_channel(capacity);
        let handle = std::thread::Builder::new()
            .name("lamina-output".into())
            .spawn(move || writer(files, rx))
            .map_err(|e| format!("cannot start the output thread: {e}"))?;
        Ok(Self { tx: Some(tx), handle: Some(handle), ended: None })
    }

    /// Hand over one output step (waits only if the queue is full).
    pub fn step(&mut self, step: OutputStep) -> Result<(), String> {
        self.send(Job::Step(Box::new(step)))
    }

    /// Run `job` on the writer's thread once every step sent so far is written.
    pub fn after_written(&mut self, job: WrittenJob) -> Result<(), String> {
        self.send(Job::Run(job))
    }

    fn send(&mut self, job: Job) -> Result<(), String> {
        let sent = self.tx.as_ref().map(|tx| tx.send(job).is_ok()).unwrap_or(false);
        if sent {
            return Ok(());
        }
        // The writer stopped: its error says why.
        Err(self.join().1.clone().unwrap_or_else(|| "the output thread has stopped".into()))
    }

    /// End the writer (once) and keep what it returned.
    fn join(&mut self) -> &(Option<Written>, Option<String>) {
        self.tx = None;
        if self.ended.is_none() {
            self.ended = Some(match self.handle.take().map(JoinHandle::join) {
                Some(Ok((written, error))) => (Some(written), error),
                Some(Err(_)) => (None, Some("the output thread panicked".into())),
                None => (None, Some("the output thread has stopped".into())),
            });
        }
        self.ended.as_ref().expect("set above")
    }

    /// Wait for every step to be written, close the VTK series, draw the
    /// plots, and return what was written (`None` if the writer panicked)
    /// with the first error, if any: after an error, what was written
    /// before it stays valid and is what [`Written`] describes.
    pub fn finish(mut self) -> (Option<Written>, Option<String>) {
        self.join();
        self.ended.take().expect("joined")
    }
}

impl Drop for OutputThread {
    fn drop(&mut self) {
        self.tx = None;
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// The writer's loop: every job in order, then the closing files.
fn writer(mut f: OutputFiles, rx: Receiver<Job>) -> (Written, Option<String>) {
    let probes: Vec<StrainProbe> = f.plates.iter().map(|p| StrainProbe::new(&p.mesh, p.thickness)).collect();
    f.written.extremes.resize(f.plates.len(), StrainExtremes::default());
    let mut result = Ok(());
    for job in rx.iter() {
        result = match job {
            Job::Step(step) => write_step(&mut f, &probes, &step),
            Job::Run(job) => {
                let mut w = f.written.clone();
                w.vtk_series = vtk_series(&f.plates);
                w.bodies_vtk_series = f.bodies_vtk.as_ref().map(|v| v.series.clone()).unwrap_or_default();
                job(&w)
            }
        };
        if result.is_err() {
            break;
        }
    }
    // What was written stays valid: close the series, draw what there is.
    let mut errors: Vec<String> = result.err().into_iter().collect();
    for vtk in f.plates.iter().filter_map(|p| p.vtk.as_ref()) {
        errors.extend(vtk.finish().err());
    }
    if let Some(vtk) = &f.bodies_vtk {
        errors.extend(vtk.finish().err());
    }
    if f.plots {
        errors.extend(super::plots::time_series(&f.dir).err());
        if f.written.shapes.len() > 1 {
            errors.extend(super::plots::snapshots(&f.dir.join("plate.png"), &f.written.shapes).err());
        }
    }
    f.written.vtk_series = vtk_series(&f.plates);
    f.written.bodies_vtk_series = f.bodies_vtk.as_ref().map(|v| v.series.clone()).unwrap_or_default();
    (f.written, (!errors.is_empty()).then(|| errors.join("; ")))
}

/// Each plate's VTK steps written (empty where none are).
fn vtk_series(plates: &[PlateFiles]) -> Vec<Vec<(f64, String)>> {
    plates.iter().map(|p| p.vtk.as_ref().map(|v| v.series().to_vec()).unwrap_or_default()).collect()
}

fn write_step(f: &mut OutputFiles, probes: &[StrainProbe], s: &OutputStep) -> Result<(), String> {
    let w = &mut f.written;
    for p in &mut f.plates {
        if let Some(vtk) = &mut p.vtk {
            vtk.write(&p.mesh, w.outputs, s.t, &s.q[p.coords.clone()], &s.v[p.coords.clone()])?;
        }
    }
    let io = |e: std::io::Error, csv: &CsvWriter| format!("cannot write {}: {e}", csv.path().display());
    for (csv, row) in [(&mut f.sensors_csv, &s.sensors), (&mut f.energy_csv, &s.energy)] {
        if let Some(csv) = csv {
            csv.row(row).map_err(|e| io(e, csv))?;
            csv.flush().map_err(|e| io(e, csv))?;
        }
    }
    if let (Some(vtk), Some((b, _))) = (&mut f.bodies_vtk, &s.multibody) {
        vtk.write(w.outputs, s.t, b)?;
    }
    if let (Some((bodies, joints)), Some((b, j))) = (&mut f.multibody_csv, &s.multibody) {
        for (csv, row) in [(bodies, b), (joints, j)] {
            csv.row(row).map_err(|e| io(e, csv))?;
            csv.flush().map_err(|e| io(e, csv))?;
        }
    }
    let next = w.shapes.len() as f64 * f.t_end / (SNAPSHOTS - 1) as f64;
    if f.plate && w.shapes.len() < SNAPSHOTS && s.t >= next - 1e-9 * f.t_end {
        w.shapes.push((s.t, f.plates.iter().flat_map(|p| lines(&p.mesh, &s.q[p.coords.clone()])).collect()));
    }
    for ((e, p), probe) in w.extremes.iter_mut().zip(&f.plates).zip(probes) {
        e.merge(&probe.extremes(&p.mesh, &s.q[p.coords.clone()], s.t));
    }
    w.outputs += 1;
    w.last_t = s.t;
    w.last_sensors.clone_from(&s.readings);
    w.last_energy.clone_from(&s.energy);
    Ok(())
}

/// Mesh lines (through the nodes, 4 points per element) at `q`.
fn lines(m: &Mesh, q: &[f64]) -> Vec<Vec<[f64; 3]>> {
    let mut out = Vec::new();
    let pts = 4;
    let along = |n: usize, len: f64| (0..=n * pts).map(move |k| k as f64 * len / (n * pts) as f64);
    for j in 0..=m.ny {
        let y = j as f64 * m.ly / m.ny as f64;
        out.push(along(m.nx, m.lx).filter_map(|x| m.field(q, x, y).map(|f| f.r)).collect());
    }
    for i in 0..=m.nx {
        let x = i as f64 * m.lx / m.nx as f64;
        out.push(along(m.ny, m.ly).filter_map(|y| m.field(q, x, y).map(|f| f.r)).collect());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Placement;
    use std::sync::{Arc, Mutex};

    fn files(dir: &std::path::Path, vtk: bool) -> OutputFiles {
        std::fs::create_dir_all(dir).unwrap();
        let mesh = Mesh::new(0.3, 0.2, 3, 2, Placement::identity());
        let cols = |n: usize| (0..n).map(|i| format!("c{i}")).collect::<Vec<_>>();
        OutputFiles {
            sensors_csv: Some(CsvWriter::create(&dir.join("sensors.csv"), &cols(2)).unwrap()),
            energy_csv: Some(CsvWriter::create(&dir.join("energy.csv"), &cols(2)).unwrap()),
            multibody_csv: None,
            bodies_vtk: None,
            plate: true,
            plots: false,
            dir: dir.to_path_buf(),
            t_end: 1.0,
            written: Written::default(),
            plates: vec![PlateFiles {
                vtk: vtk.then(|| VtkWriter::new(&mesh, dir)),
                coords: 0..mesh.n_coords(),
                thickness: 0.01,
                mesh,
            }],
        }
    }

    fn step(f: &OutputFiles, t: f64) -> OutputStep {
        let q = f.plates[0].mesh.reference_coordinates();
        let v = vec![0.0; q.len()];
        OutputStep {
            t,
            q,
            v,
            sensors: vec![t, 1.0],
            energy: vec![t, 2.0],
            readings: SensorReadings::new(),
            multibody: None,
        }
    }

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("lamina-writer-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn jobs_run_after_the_steps_sent_before_them() {
        let dir = scratch("order");
        let f = files(&dir, true);
        let steps: Vec<OutputStep> = (0..5).map(|k| step(&f, 0.1 * k as f64)).collect();
        let mut w = OutputThread::spawn(f).unwrap();
        let seen = Arc::new(Mutex::new(Vec::new()));
        for (k, s) in steps.into_iter().enumerate() {
            w.step(s).unwrap();
            let seen = seen.clone();
            w.after_written(Box::new(move |done: &Written| {
                seen.lock().unwrap().push((k + 1, done.outputs, done.vtk_series[0].len()));
                Ok(())
            }))
            .unwrap();
        }
        let (done, error) = w.finish();
        let done = done.unwrap();
        assert_eq!((done.outputs, done.last_t, error), (5, 0.4, None));
        for (sent, outputs, vtk) in seen.lock().unwrap().iter() {
            assert_eq!((sent, sent), (outputs, vtk), "a job sees every step sent before it");
        }
        let rows = std::fs::read_to_string(dir.join("sensors.csv")).unwrap().lines().count();
        assert_eq!(rows, 6, "header and five rows");
        assert!(dir.join("plate.pvd").exists());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_failed_write_is_reported_to_the_solver() {
        let dir = scratch("fail");
        let f = files(&dir, true);
        let steps: Vec<OutputStep> = (0..40).map(|k| step(&f, 0.01 * k as f64)).collect();
        let mut w = OutputThread::spawn(f).unwrap();
        // The directory goes away under the writer: the VTK files cannot be made.
        std::fs::remove_dir_all(&dir).unwrap();
        let mut error = None;
        for s in steps {
            if let Err(e) = w.step(s) {
                error = Some(e);
                break;
            }
        }
        let e = error.expect("the failure reaches the solver at a hand-over");
        assert!(e.contains("cannot write"), "{e}");
        // finish() reports the same error, and what was written before it.
        let (done, again) = w.finish();
        assert_eq!(again.as_deref(), Some(e.as_str()));
        assert_eq!(done.unwrap().outputs, 0, "no step could be written");
    }
}
