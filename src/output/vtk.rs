//! VTK XML output for ParaView: one `.vtu` unstructured grid per output step
//! and a `.pvd` collection that lists them with their times.
//!
//! The plate's mid-surface is sampled on a grid of `SUB x SUB` quads inside
//! every element with the element's own Hermite interpolation (not only at
//! the nodes), so the curved shape between nodes shows. Point data:
//! `displacement` and `velocity` [m, m/s], the Green–Lagrange membrane strain
//! `(e_xx, e_yy, gamma_xy)` and the curvature `(n.r_xx, n.r_yy, 2 n.r_xy)`
//! [1/m] of the interpolated surface.
//!
//! The files are written here, without an XML library: a short XML header
//! and the arrays as raw little-endian binary in an `AppendedData` section
//! (`header_type="UInt64"`), each array in zlib blocks of 32 KiB
//! (`compressor="vtkZLibDataCompressor"`, the format of VTK's own writer),
//! in `Float32` ([`Precision::Single`], the default) or `Float64`. Deflate
//! takes only 8 to 11 % off the plate's floating-point fields, for 10 to 20
//! times the time of storing them (README, "VTK output"): by default they
//! are stored (level 0) and only the cells, the same at every step, are
//! deflated, once.
//!
//! A step is written in three stages whose costs can be measured apart:
//! [`VtkWriter::evaluate`] (the fields on the sample grid),
//! [`VtkWriter::encode`] (conversion and compression into the file's bytes)
//! and the write of those bytes (temporary file, then rename).

use crate::element::{Field, ShapeDerivatives};
use crate::mesh::Mesh;
use flate2::{Compress, FlushCompress, Status};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Quads per element and direction.
pub const SUB: usize = 3;

/// Uncompressed bytes per compressed block (VTK's default block size).
const BLOCK: usize = 1 << 15;

/// zlib level of the cells.
const CELL_LEVEL: u32 = 9;

/// How the arrays are stored in the `AppendedData` section.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Compression {
    /// Raw arrays, no compressor: larger files, for readers without zlib
    /// and for measuring what compression costs.
    None,
    /// `vtkZLibDataCompressor`: the point data deflated at this level (0–9;
    /// 0 stores the blocks), the cells at level 9.
    Zlib(u32),
}

/// The compression unless [`VtkWriter::compression`] says otherwise.
pub const DEFAULT_COMPRESSION: Compression = Compression::Zlib(0);

/// VTK cell type of a linear quadrilateral.
const VTK_QUAD: u8 = 9;

/// Floating-point type of the arrays in the `.vtu` files
/// (`output.vtk_precision`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Precision {
    /// `Float32`: 7 significant digits, half the bytes.
    #[default]
    Single,
    /// `Float64`: the solver's values unrounded.
    Double,
}

impl Precision {
    /// The scenario-file names.
    pub const NAMES: [&'static str; 2] = ["single", "double"];

    /// Parse `"single" | "double"`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "single" => Some(Self::Single),
            "double" => Some(Self::Double),
            _ => None,
        }
    }

    /// The scenario-file name.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Single => "single",
            Self::Double => "double",
        }
    }

    /// The VTK type name.
    fn vtk_type(self) -> &'static str {
        match self {
            Self::Single => "Float32",
            Self::Double => "Float64",
        }
    }

    /// `x` is finite and stays finite once stored in this precision.
    fn holds(self, x: f64) -> bool {
        match self {
            Self::Single => x.abs() <= f64::from(f32::MAX),
            Self::Double => x.is_finite(),
        }
    }
}

/// The arrays of one step on the sample grid, three components per point.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Fields {
    /// Positions \[m\].
    pub points: Vec<f64>,
    /// Displacements from the reference surface \[m\].
    pub displacement: Vec<f64>,
    /// Velocities [m/s].
    pub velocity: Vec<f64>,
    /// Green–Lagrange membrane strain `(e_xx, e_yy, gamma_xy)`.
    pub membrane_strain: Vec<f64>,
    /// Curvature `(n.r_xx, n.r_yy, 2 n.r_xy)` [1/m].
    pub curvature: Vec<f64>,
}

impl Fields {
    /// The point data with their names, in the order of the file.
    fn point_data(&self) -> [(&'static str, &[f64]); 4] {
        [
            ("displacement", &self.displacement),
            ("velocity", &self.velocity),
            ("membrane_strain", &self.membrane_strain),
            ("curvature", &self.curvature),
        ]
    }

    /// Every value is finite, also once stored in `precision`.
    fn representable(&self, precision: Precision) -> bool {
        let mut all = self.point_data().into_iter().flat_map(|(_, a)| a.iter()).chain(&self.points);
        all.all(|x| precision.holds(*x))
    }
}

/// Appends arrays to the `AppendedData` section: each one a UInt64 header
/// and its bytes, zlib-compressed in blocks or raw.
struct Encoder {
    /// `None`: raw arrays (header: the byte count).
    deflate: Option<Compress>,
}

impl Encoder {
    fn new(level: Option<u32>) -> Self {
        Self { deflate: level.map(|l| Compress::new(flate2::Compression::new(l.min(9)), true)) }
    }

    /// Append `bytes` as one array to `out`. With compression the header is
    /// VTK's `[blocks, block size, size of the last block, compressed size
    /// of each block]`.
    fn append(&mut self, bytes: &[u8], out: &mut Vec<u8>) -> Result<(), String> {
        let Some(deflate) = &mut self.deflate else {
            out.extend_from_slice(&(bytes.len() as u64).to_le_bytes());
            out.extend_from_slice(bytes);
            return Ok(());
        };
        let blocks = bytes.len().div_ceil(BLOCK);
        let last = bytes.len() - blocks.saturating_sub(1) * BLOCK;
        let header = out.len();
        for word in [blocks, BLOCK, last].into_iter().chain(std::iter::repeat_n(0, blocks)) {
            out.extend_from_slice(&(word as u64).to_le_bytes());
        }
        for (k, block) in bytes.chunks(BLOCK).enumerate() {
            deflate.reset();
            let start = out.len();
            loop {
                out.reserve(block.len() / 2 + 64);
                let done = deflate.total_in() as usize;
                match deflate.compress_vec(&block[done..], out, FlushCompress::Finish) {
                    Ok(Status::StreamEnd) => break,
                    Ok(_) => {}
                    Err(e) => return Err(format!("zlib compression failed: {e}")),
                }
            }
            let size = (out.len() - start) as u64;
            out[header + 8 * (3 + k)..][..8].copy_from_slice(&size.to_le_bytes());
        }
        Ok(())
    }
}

/// The cells, the same at every step: encoded once.
struct EncodedCells {
    /// Connectivity, offsets and types, appended one after the other.
    bytes: Vec<u8>,
    /// Where the offsets and the types start in `bytes`.
    offsets_at: usize,
    types_at: usize,
}

/// Writes the plate surface of successive states.
pub struct VtkWriter {
    dir: PathBuf,
    samples: Vec<(usize, ShapeDerivatives)>,
    reference: Vec<[f64; 3]>,
    /// Sample points per row.
    row: usize,
    n_cells: usize,
    series: Vec<(f64, String)>,
    /// `{stem}_NNNNNN.vtu` and `{collection}.pvd` (default `plate`, `plate`).
    stem: String,
    collection: String,
    precision: Precision,
    compression: Compression,
    encoder: Encoder,
    /// Made at the first step (after the builder calls).
    cells: Option<EncodedCells>,
    /// Work arrays reused from step to step.
    fields: Fields,
    raw: Vec<u8>,
    appended: Vec<u8>,
    file: Vec<u8>,
}

impl VtkWriter {
    /// Prepare the sample grid of `mesh`; files go into `dir`.
    pub fn new(mesh: &Mesh, dir: &Path) -> Self {
        let (nx, ny) = (mesh.nx * SUB, mesh.ny * SUB);
        let (a, b) = mesh.element().size();
        let mut samples = Vec::with_capacity((nx + 1) * (ny + 1));
        let mut reference = Vec::with_capacity(samples.capacity());
        for j in 0..=ny {
            for i in 0..=nx {
                let (x, y) = (i as f64 * a / SUB as f64, j as f64 * b / SUB as f64);
                let (e, lx, ly) = mesh.locate(x, y).expect("sample points lie on the plate");
                samples.push((e, mesh.element().shape(lx, ly)));
                reference.push(mesh.placement.position(x, y));
            }
        }
        Self {
            dir: dir.to_path_buf(),
            samples,
            reference,
            row: nx + 1,
            n_cells: nx * ny,
            series: Vec::new(),
            stem: "plate".to_string(),
            collection: "plate".to_string(),
            precision: Precision::default(),
            compression: DEFAULT_COMPRESSION,
            encoder: Encoder::new(Self::level(DEFAULT_COMPRESSION)),
            cells: None,
            fields: Fields::default(),
            raw: Vec::new(),
            appended: Vec::new(),
            file: Vec::new(),
        }
    }

    /// Name the files `{stem}_NNNNNN.vtu` and `{collection}.pvd` instead of
    /// `plate_NNNNNN.vtu` and `plate.pvd` (a modal run writes `mode_*.vtu`, `modes.pvd`).
    pub fn named(mut self, collection: &str, stem: &str) -> Self {
        self.collection = collection.to_string();
        self.stem = stem.to_string();
        self
    }

    /// Store the arrays in `precision` (default [`Precision::Single`]).
    pub fn precision(mut self, precision: Precision) -> Self {
        self.precision = precision;
        self
    }

    /// Store the arrays with `compression` (default [`DEFAULT_COMPRESSION`]).
    pub fn compression(mut self, compression: Compression) -> Self {
        self.compression = compression;
        self.encoder = Encoder::new(Self::level(compression));
        self.cells = None;
        self
    }

    /// The zlib level of the point data (`None`: raw).
    fn level(compression: Compression) -> Option<u32> {
        match compression {
            Compression::None => None,
            Compression::Zlib(level) => Some(level),
        }
    }

    /// The steps written so far, `(t, file name)`.
    pub fn series(&self) -> &[(f64, String)] {
        &self.series
    }

    /// Take up the steps an earlier run wrote (resuming from a checkpoint).
    pub fn restore_series(&mut self, series: Vec<(f64, String)>) {
        self.series = series;
    }

    /// Number of sample points.
    pub fn n_points(&self) -> usize {
        self.samples.len()
    }

    /// Number of quads.
    pub fn n_cells(&self) -> usize {
        self.n_cells
    }

    /// Write step `index` at time `t` of positions `q` (absolute, full) and
    /// coordinate velocities `v` (full): [`Self::evaluate`], then
    /// [`Self::encode`], then the file (a temporary one renamed, so that a
    /// `.vtu` is always complete). A state with a value that is not finite
    /// (or not in the range of `Float32`) is refused, and nothing is written.
    pub fn write(&mut self, mesh: &Mesh, index: usize, t: f64, q: &[f64], v: &[f64]) -> Result<(), String> {
        let mut fields = std::mem::take(&mut self.fields);
        self.evaluate(mesh, q, v, &mut fields);
        let result = self.store(index, t, &fields);
        self.fields = fields;
        result
    }

    /// Encode and write `fields` as step `index` at time `t`.
    fn store(&mut self, index: usize, t: f64, fields: &Fields) -> Result<(), String> {
        if !fields.representable(self.precision) {
            return Err(format!("step {index} at t = {t}: non-finite values, not written"));
        }
        let name = format!("{}_{index:06}.vtu", self.stem);
        let path = self.dir.join(&name);
        let bytes = self.encode(fields)?;
        super::write_atomic(&path, bytes).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        self.series.push((t, name));
        Ok(())
    }

    /// The fields of positions `q` and velocities `v` (both full) on the
    /// sample grid, into `out` (its arrays are reused).
    pub fn evaluate(&self, mesh: &Mesh, q: &[f64], v: &[f64], out: &mut Fields) {
        let arrays =
            [&mut out.points, &mut out.displacement, &mut out.velocity, &mut out.membrane_strain, &mut out.curvature];
        for a in arrays {
            a.clear();
            a.reserve(3 * self.samples.len());
        }
        let mut qe = [0.0; 48];
        let mut ve = [0.0; 48];
        let mut current = usize::MAX;
        for ((e, s), r0) in self.samples.iter().zip(&self.reference) {
            if *e != current {
                current = *e;
                mesh.gather(*e, q, &mut qe);
                mesh.gather(*e, v, &mut ve);
            }
            let f = Field::interpolate(s, &qe);
            let fv = Field::interpolate(s, &ve);
            out.points.extend_from_slice(&f.r);
            out.displacement.extend_from_slice(&[f.r[0] - r0[0], f.r[1] - r0[1], f.r[2] - r0[2]]);
            out.velocity.extend_from_slice(&fv.r);
            // Engineering shear and twist (x 2), as the file has always held.
            let [exx, eyy, exy] = f.membrane_strain();
            out.membrane_strain.extend_from_slice(&[exx, eyy, 2.0 * exy]);
            let [kxx, kyy, kxy] = f.curvature();
            out.curvature.extend_from_slice(&[kxx, kyy, 2.0 * kxy]);
        }
    }

    /// The bytes of the `.vtu` file of `fields`: the arrays converted to the
    /// writer's precision and compressed, behind the XML header.
    pub fn encode(&mut self, fields: &Fields) -> Result<&[u8], String> {
        if self.cells.is_none() {
            self.cells = Some(self.encode_cells()?);
        }
        let mut appended = std::mem::take(&mut self.appended);
        appended.clear();
        let mut at = Vec::with_capacity(5);
        for (_, values) in fields.point_data().into_iter().chain([("", &fields.points[..])]) {
            at.push(appended.len());
            self.raw.clear();
            match self.precision {
                Precision::Single => values.iter().for_each(|x| self.raw.extend_from_slice(&(*x as f32).to_le_bytes())),
                Precision::Double => values.iter().for_each(|x| self.raw.extend_from_slice(&x.to_le_bytes())),
            }
            self.encoder.append(&self.raw, &mut appended)?;
        }
        let cells = self.cells.as_ref().expect("encoded above");
        let base = appended.len();
        let mut xml = String::with_capacity(2048);
        let compressor = match self.compression {
            Compression::None => "",
            Compression::Zlib(_) => " compressor=\"vtkZLibDataCompressor\"",
        };
        let ty = self.precision.vtk_type();
        // Writing to a String cannot fail.
        let _ = write!(
            xml,
            "<?xml version=\"1.0\"?>\n\
             <VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\"{compressor}>\n\
             \x20 <UnstructuredGrid>\n\
             \x20   <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">\n\
             \x20     <PointData Vectors=\"displacement\">\n",
            self.samples.len(),
            self.n_cells
        );
        for ((name, _), offset) in fields.point_data().into_iter().zip(&at) {
            let _ = writeln!(
                xml,
                "        <DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"3\" format=\"appended\" offset=\"{offset}\"/>"
            );
        }
        let _ = write!(
            xml,
            "      </PointData>\n\
             \x20     <Points>\n\
             \x20       <DataArray type=\"{ty}\" Name=\"Points\" NumberOfComponents=\"3\" format=\"appended\" offset=\"{}\"/>\n\
             \x20     </Points>\n\
             \x20     <Cells>\n\
             \x20       <DataArray type=\"Int32\" Name=\"connectivity\" format=\"appended\" offset=\"{base}\"/>\n\
             \x20       <DataArray type=\"Int32\" Name=\"offsets\" format=\"appended\" offset=\"{}\"/>\n\
             \x20       <DataArray type=\"UInt8\" Name=\"types\" format=\"appended\" offset=\"{}\"/>\n\
             \x20     </Cells>\n\
             \x20   </Piece>\n\
             \x20 </UnstructuredGrid>\n\
             \x20 <AppendedData encoding=\"raw\">\n_",
            at[4],
            base + cells.offsets_at,
            base + cells.types_at
        );
        let tail = "\n  </AppendedData>\n</VTKFile>\n";
        self.file.clear();
        self.file.reserve(xml.len() + appended.len() + cells.bytes.len() + tail.len());
        self.file.extend_from_slice(xml.as_bytes());
        self.file.extend_from_slice(&appended);
        self.file.extend_from_slice(&cells.bytes);
        self.file.extend_from_slice(tail.as_bytes());
        self.appended = appended;
        Ok(&self.file)
    }

    /// Connectivity, offsets (`Int32`: a mesh within the scenario limits
    /// has far fewer than 2^31 sample points) and types of the quads, encoded.
    fn encode_cells(&self) -> Result<EncodedCells, String> {
        let (row, nx) = (self.row, self.row - 1);
        let ny = self.n_cells / nx.max(1);
        let index = |k: usize| i32::try_from(k).map(i32::to_le_bytes).map_err(|_| "too many VTK points".to_string());
        let mut connectivity = Vec::with_capacity(16 * self.n_cells);
        for j in 0..ny {
            for i in 0..nx {
                let p = |i: usize, j: usize| j * row + i;
                for k in [p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1)] {
                    connectivity.extend_from_slice(&index(k)?);
                }
            }
        }
        let mut offsets = Vec::with_capacity(4 * self.n_cells);
        for c in 1..=self.n_cells {
            offsets.extend_from_slice(&index(4 * c)?);
        }
        let mut encoder = Encoder::new(Self::level(self.compression).map(|_| CELL_LEVEL));
        let mut bytes = Vec::new();
        encoder.append(&connectivity, &mut bytes)?;
        let offsets_at = bytes.len();
        encoder.append(&offsets, &mut bytes)?;
        let types_at = bytes.len();
        encoder.append(&vec![VTK_QUAD; self.n_cells], &mut bytes)?;
        Ok(EncodedCells { bytes, offsets_at, types_at })
    }

    /// Write `plate.pvd` (or the collection named by [`Self::named`]) listing
    /// every step written so far.
    pub fn finish(&self) -> Result<(), String> {
        let mut s = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n");
        for (t, name) in &self.series {
            s += &format!("    <DataSet timestep=\"{t:.9e}\" group=\"\" part=\"0\" file=\"{name}\"/>\n");
        }
        s += "  </Collection>\n</VTKFile>\n";
        let name = format!("{}.pvd", self.collection);
        super::write_atomic(&self.dir.join(&name), s.as_bytes()).map_err(|e| format!("cannot write {name}: {e}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_writer_can_move_to_another_thread() {
        fn send<T: Send>() {}
        send::<VtkWriter>();
    }

    #[test]
    fn precision_names_parse_back() {
        for name in Precision::NAMES {
            assert_eq!(Precision::parse(name).unwrap().name(), name);
        }
        assert_eq!(Precision::parse("half"), None);
    }

    #[test]
    fn compressed_blocks_inflate_to_the_array() {
        // Three blocks, the last one partial; the header says so.
        let bytes: Vec<u8> = (0..2 * BLOCK + 100).map(|i| (i % 251) as u8).collect();
        let mut out = Vec::new();
        Encoder::new(Some(1)).append(&bytes, &mut out).unwrap();
        let word = |k: usize| u64::from_le_bytes(out[8 * k..8 * k + 8].try_into().unwrap()) as usize;
        assert_eq!((word(0), word(1), word(2)), (3, BLOCK, 100));
        let mut at = 8 * 6;
        let mut back = Vec::new();
        for k in 0..3 {
            let mut d = flate2::Decompress::new(true);
            let mut block = Vec::with_capacity(BLOCK);
            d.decompress_vec(&out[at..at + word(3 + k)], &mut block, flate2::FlushDecompress::Finish).unwrap();
            back.extend_from_slice(&block);
            at += word(3 + k);
        }
        assert_eq!(at, out.len());
        assert_eq!(back, bytes);
        // Raw: the byte count, then the bytes.
        let mut raw = Vec::new();
        Encoder::new(None).append(&bytes, &mut raw).unwrap();
        assert_eq!(u64::from_le_bytes(raw[..8].try_into().unwrap()) as usize, bytes.len());
        assert_eq!(&raw[8..], &bytes[..]);
    }
}
