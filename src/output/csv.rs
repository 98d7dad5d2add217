//! Streaming CSV time series: one row per output step, written as it comes,
//! never held in memory.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// A CSV file being written row by row.
pub struct CsvWriter {
    out: BufWriter<File>,
    path: PathBuf,
    columns: usize,
}

impl CsvWriter {
    /// Create `path` with the header `columns`.
    pub fn create(path: &Path, columns: &[String]) -> std::io::Result<Self> {
        let mut out = BufWriter::new(File::create(path)?);
        writeln!(out, "{}", columns.join(","))?;
        Ok(Self { out, path: path.to_path_buf(), columns: columns.len() })
    }

    /// Reopen `path`, written by an earlier run with the header `columns`,
    /// keeping its first `rows` rows and dropping any after them (a run
    /// resumed from a checkpoint); rows are then appended.
    pub fn resume(path: &Path, columns: &[String], rows: usize) -> std::io::Result<Self> {
        let bad = |why: String| std::io::Error::new(std::io::ErrorKind::InvalidData, why);
        let text = std::fs::read_to_string(path)?;
        let mut lines = text.lines();
        if lines.next() != Some(columns.join(",").as_str()) {
            return Err(bad(format!("{} does not have the columns of this scenario", path.display())));
        }
        let kept: Vec<&str> = lines.take(rows).collect();
        if kept.len() < rows {
            return Err(bad(format!("{} holds {} rows, the checkpoint needs {rows}", path.display(), kept.len())));
        }
        let mut body = columns.join(",") + "\n";
        for l in kept {
            body += l;
            body += "\n";
        }
        super::write_atomic(path, body.as_bytes())?;
        let out = BufWriter::new(std::fs::OpenOptions::new().append(true).open(path)?);
        Ok(Self { out, path: path.to_path_buf(), columns: columns.len() })
    }

    /// Append one row (as many values as columns; all finite), each value
    /// in the shortest form that reads back to the same bits.
    pub fn row(&mut self, values: &[f64]) -> std::io::Result<()> {
        debug_assert_eq!(values.len(), self.columns);
        let mut line = String::with_capacity(24 * values.len());
        for (i, v) in values.iter().enumerate() {
            if i > 0 {
                line.push(',');
            }
            line.push_str(&format!("{v:e}"));
        }
        writeln!(self.out, "{line}")
    }

    /// Flush to disk (rows written so far are then complete on disk).
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// Read a CSV written by [`CsvWriter`]: the header and the rows.
pub fn read(path: &Path) -> std::io::Result<(Vec<String>, Vec<Vec<f64>>)> {
    let text = std::fs::read_to_string(path)?;
    let mut lines = text.lines();
    let header = lines.next().unwrap_or("").split(',').map(str::to_string).collect();
    let rows = lines
        .filter(|l| !l.is_empty())
        .map(|l| l.split(',').map(|v| v.trim().parse::<f64>().unwrap_or(f64::NAN)).collect())
        .collect();
    Ok((header, rows))
}
