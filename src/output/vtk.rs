//! VTK XML output for ParaView: one `.vtu` unstructured grid per output step
//! and a `.pvd` collection that lists them with their times.
//!
//! The plate's mid-surface is sampled on a grid of `SUB x SUB` quads inside
//! every element with the element's own Hermite interpolation (not only at
//! the nodes), so the curved shape between nodes shows. Point data:
//! `displacement` and `velocity` [m, m/s], the Green–Lagrange membrane strain
//! `(e_xx, e_yy, gamma_xy)` and the curvature `(n.r_xx, n.r_yy, 2 n.r_xy)`
//! [1/m] of the interpolated surface.

use crate::element::{Field, ShapeDerivatives};
use crate::math::{cross, dot, normalized};
use crate::mesh::Mesh;
use std::path::{Path, PathBuf};
use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataArray, DataSet, IOBuffer, UnstructuredGridPiece, Version,
    VertexNumbers, Vtk,
};

/// Quads per element and direction.
pub const SUB: usize = 3;

/// Writes the plate surface of successive states.
pub struct VtkWriter {
    dir: PathBuf,
    samples: Vec<(usize, ShapeDerivatives)>,
    reference: Vec<[f64; 3]>,
    connectivity: Vec<u64>,
    offsets: Vec<u64>,
    n_cells: usize,
    series: Vec<(f64, String)>,
    /// `{stem}_NNNNNN.vtu` and `{collection}.pvd` (default `plate`, `plate`).
    stem: String,
    collection: String,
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
        let mut connectivity = Vec::with_capacity(4 * nx * ny);
        let mut offsets = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                let p = |i: usize, j: usize| (j * (nx + 1) + i) as u64;
                connectivity.extend_from_slice(&[p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1)]);
                offsets.push(connectivity.len() as u64);
            }
        }
        Self {
            dir: dir.to_path_buf(),
            samples,
            reference,
            connectivity,
            offsets,
            n_cells: nx * ny,
            series: Vec::new(),
            stem: "plate".to_string(),
            collection: "plate".to_string(),
        }
    }

    /// Name the files `{stem}_NNNNNN.vtu` and `{collection}.pvd` instead of
    /// `plate_NNNNNN.vtu` and `plate.pvd` (a modal run writes `mode_*.vtu`, `modes.pvd`).
    pub fn named(mut self, collection: &str, stem: &str) -> Self {
        self.collection = collection.to_string();
        self.stem = stem.to_string();
        self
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
    /// coordinate velocities `v` (full).
    pub fn write(&mut self, mesh: &Mesh, index: usize, t: f64, q: &[f64], v: &[f64]) -> Result<(), String> {
        let n = self.samples.len();
        let (mut points, mut disp, mut vel, mut strain, mut curv) = (
            Vec::with_capacity(3 * n),
            Vec::with_capacity(3 * n),
            Vec::with_capacity(3 * n),
            Vec::with_capacity(3 * n),
            Vec::with_capacity(3 * n),
        );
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
            points.extend_from_slice(&f.r);
            disp.extend_from_slice(&[f.r[0] - r0[0], f.r[1] - r0[1], f.r[2] - r0[2]]);
            vel.extend_from_slice(&fv.r);
            strain.extend_from_slice(&[
                0.5 * (dot(&f.r_x, &f.r_x) - 1.0),
                0.5 * (dot(&f.r_y, &f.r_y) - 1.0),
                dot(&f.r_x, &f.r_y),
            ]);
            let nrm = normalized(&cross(&f.r_x, &f.r_y)).unwrap_or([0.0; 3]);
            curv.extend_from_slice(&[dot(&nrm, &f.r_xx), dot(&nrm, &f.r_yy), 2.0 * dot(&nrm, &f.r_xy)]);
        }
        if points.iter().chain(&vel).any(|x| !x.is_finite()) {
            return Err(format!("step {index} at t = {t}: non-finite values, not written"));
        }
        let array = |name: &str, data: Vec<f64>| {
            Attribute::DataArray(DataArray {
                name: name.to_string(),
                elem: vtkio::model::ElementType::Vectors,
                data: IOBuffer::F64(data),
            })
        };
        let generic = |name: &str, data: Vec<f64>| {
            Attribute::DataArray(DataArray {
                name: name.to_string(),
                elem: vtkio::model::ElementType::Generic(3),
                data: IOBuffer::F64(data),
            })
        };
        let piece = UnstructuredGridPiece {
            points: IOBuffer::F64(points),
            cells: Cells {
                cell_verts: VertexNumbers::XML {
                    connectivity: self.connectivity.clone(),
                    offsets: self.offsets.clone(),
                },
                types: vec![CellType::Quad; self.n_cells],
            },
            data: Attributes {
                point: vec![
                    array("displacement", disp),
                    array("velocity", vel),
                    generic("membrane_strain", strain),
                    generic("curvature", curv),
                ],
                cell: vec![],
            },
        };
        let vtk = Vtk {
            version: Version::new((1, 0)),
            title: format!("lamina t = {t}"),
            byte_order: ByteOrder::LittleEndian,
            data: DataSet::inline(piece),
            file_path: None,
        };
        let name = format!("{}_{index:06}.vtu", self.stem);
        let tmp = self.dir.join(format!("{name}.partial.vtu"));
        vtk.export(&tmp).map_err(|e| format!("cannot write {}: {e}", tmp.display()))?;
        std::fs::rename(&tmp, self.dir.join(&name)).map_err(|e| format!("cannot write {name}: {e}"))?;
        self.series.push((t, name));
        Ok(())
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
