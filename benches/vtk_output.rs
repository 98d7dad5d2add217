//! Bytes and time per VTK step of B1 (25 x 25, 1 s, Verlet, 101 output
//! steps), for each precision with and without zlib compression: the time of
//! evaluating the fields on the sample grid, of encoding (conversion and
//! compression) and of writing the file (temporary file and rename; into the
//! page cache, no fsync). One thread. Run with
//! `cargo bench --bench vtk_output`; the README quotes its table.

use lamina::output::vtk::{Compression, Fields, Precision, VtkWriter};
use lamina::output::write_atomic;
use lamina::scenario::{builtin, Scenario};
use lamina::solver::dynamics::{Damping, DynamicOptions, Energies, Observer, System};
use lamina::solver::verlet;
use std::path::PathBuf;
use std::time::Instant;

/// One way of writing: its writer and what it cost over the run.
struct Variant {
    label: String,
    writer: VtkWriter,
    bytes: usize,
    encode: f64,
    write: f64,
}

/// Writes every output step of the run with every variant.
struct Measure<'a> {
    model: &'a lamina::model::Model,
    dir: PathBuf,
    variants: Vec<Variant>,
    fields: Fields,
    evaluate: f64,
    steps: usize,
}

impl<S> Observer<S> for Measure<'_> {
    fn output(&mut self, _t: f64, x: &[f64], v: &[f64], _e: &Energies) -> Result<(), String> {
        let q = self.model.positions(&self.model.expand(x));
        let vf = self.model.expand_velocity(v);
        let mesh = &self.model.plates[0].mesh;
        let clock = Instant::now();
        self.variants[0].writer.evaluate(mesh, &q, &vf, &mut self.fields);
        self.evaluate += clock.elapsed().as_secs_f64();
        for (k, var) in self.variants.iter_mut().enumerate() {
            let clock = Instant::now();
            let bytes = var.writer.encode(&self.fields)?;
            var.encode += clock.elapsed().as_secs_f64();
            var.bytes += bytes.len();
            let clock = Instant::now();
            write_atomic(&self.dir.join(format!("v{k}_{:06}.vtu", self.steps)), bytes).map_err(|e| e.to_string())?;
            var.write += clock.elapsed().as_secs_f64();
        }
        self.steps += 1;
        Ok(())
    }
}

fn main() {
    rayon::ThreadPoolBuilder::new().num_threads(1).build_global().expect("one thread");
    let scenario = Scenario::parse(builtin("b1").expect("B1 is built in"), "b1").expect("B1 parses");
    let model = scenario.build_model();
    let dir = std::env::temp_dir().join(format!("lamina-vtk-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a scratch directory");
    let mut variants = Vec::new();
    for precision in [Precision::Single, Precision::Double] {
        for compression in
            [Compression::None, Compression::Zlib(0), Compression::Zlib(1), Compression::Zlib(2), Compression::Zlib(6)]
        {
            let label = match compression {
                Compression::None => format!("{}, raw", precision.name()),
                Compression::Zlib(l) => format!("{}, zlib {l}", precision.name()),
            };
            let writer = VtkWriter::new(&model.plates[0].mesh, &dir).precision(precision).compression(compression);
            variants.push(Variant { label, writer, bytes: 0, encode: 0.0, write: 0.0 });
        }
    }
    let mut m =
        Measure { model: &model, dir: dir.clone(), variants, fields: Fields::default(), evaluate: 0.0, steps: 0 };
    let mut sys = System::new(&model, Damping::default()).expect("the B1 system");
    let (mut x, mut v) = (vec![0.0; model.n_free()], vec![0.0; model.n_free()]);
    let opts = DynamicOptions { t_end: 1.0, every: scenario.output.every, ..Default::default() };
    verlet::integrate(&mut sys, &mut x, &mut v, &opts, &mut m, None).expect("B1 runs");
    std::fs::remove_dir_all(&dir).ok();
    let n = m.steps as f64;
    let w = m.variants[0].writer.n_points();
    println!("B1 25 x 25, {} output steps, {w} points, {} quads; per step:", m.steps, m.variants[0].writer.n_cells());
    println!("  evaluate the fields: {:.2} ms", 1e3 * m.evaluate / n);
    println!("| arrays | bytes per step | encode [ms] | write [ms] |");
    println!("|---|---:|---:|---:|");
    for var in &m.variants {
        println!(
            "| {} | {:.0} | {:.2} | {:.2} |",
            var.label,
            var.bytes as f64 / n,
            1e3 * var.encode / n,
            1e3 * var.write / n
        );
    }
}
