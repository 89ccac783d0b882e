//! CSV tables written row by row: each row reaches the file as soon as it is produced (one
//! `write` per row, no user-space buffer), so a killed run loses nothing it had measured.
//! Non-finite values are written as empty fields, never as NaN. Floats use Rust's shortest
//! round-trip form, so a value read back is bit-identical.

use crate::driver::rows::{Row, Value};
use anyhow::{Context, Result, bail};
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

/// One field of a row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Cell {
    /// An integer.
    Int(u64),
    /// A float (empty field if not finite).
    Float(f64),
    /// A word (no commas or quotes).
    Text(&'static str),
}

/// A CSV file being appended to.
#[derive(Debug)]
pub struct CsvTable {
    file: File,
    path: PathBuf,
    columns: usize,
    bytes: u64,
    rows: u64,
}

impl CsvTable {
    /// Create (or replace) `path` with a header row.
    pub fn create(path: &Path, header: &[&str]) -> Result<CsvTable> {
        let mut file =
            File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let line = format!("{}\n", header.join(","));
        file.write_all(line.as_bytes()).with_context(|| format!("writing {}", path.display()))?;
        Ok(CsvTable {
            file,
            path: path.into(),
            columns: header.len(),
            bytes: line.len() as u64,
            rows: 0,
        })
    }

    /// Reopen an existing table truncated to `bytes` (a length recorded at a checkpoint) to
    /// append to it, checking that its header is `header`.
    pub fn resume(path: &Path, header: &[&str], bytes: u64) -> Result<CsvTable> {
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .with_context(|| format!("opening {}", path.display()))?;
        let len = file.metadata()?.len();
        if len < bytes {
            bail!(
                "{} is shorter ({len} bytes) than at the checkpoint ({bytes} bytes)",
                path.display()
            );
        }
        file.set_len(bytes).with_context(|| format!("truncating {}", path.display()))?;
        let mut reader = BufReader::new(&file);
        let mut first = String::new();
        reader.read_line(&mut first)?;
        if first.trim_end() != header.join(",") {
            bail!("{} does not have the expected header", path.display());
        }
        let rows = reader.lines().count() as u64;
        let mut file = file;
        use std::io::Seek;
        file.seek(std::io::SeekFrom::End(0))?;
        Ok(CsvTable { file, path: path.into(), columns: header.len(), bytes, rows })
    }

    /// Append one row and hand it to the operating system.
    pub fn write_row(&mut self, cells: &[Cell]) -> Result<()> {
        debug_assert_eq!(cells.len(), self.columns);
        let mut line = String::with_capacity(16 * cells.len());
        for (k, c) in cells.iter().enumerate() {
            if k > 0 {
                line.push(',');
            }
            match *c {
                Cell::Int(v) => line.push_str(&v.to_string()),
                Cell::Float(v) if v.is_finite() => line.push_str(&v.to_string()),
                Cell::Float(_) => {}
                Cell::Text(v) => line.push_str(v),
            }
        }
        line.push('\n');
        self.file
            .write_all(line.as_bytes())
            .with_context(|| format!("writing {}", self.path.display()))?;
        self.bytes += line.len() as u64;
        self.rows += 1;
        Ok(())
    }

    /// Create (or replace) `path` for rows of type `R`, with its header.
    pub fn create_for<R: Row>(path: &Path) -> Result<CsvTable> {
        CsvTable::create(path, R::COLUMNS)
    }

    /// Reopen a table of rows of type `R` truncated to `bytes` (see [`CsvTable::resume`]).
    pub fn resume_for<R: Row>(path: &Path, bytes: u64) -> Result<CsvTable> {
        CsvTable::resume(path, R::COLUMNS, bytes)
    }

    /// Append one row of a [row type](crate::driver::rows).
    pub fn write<R: Row>(&mut self, row: &R) -> Result<()> {
        let cells: Vec<Cell> = row
            .values()
            .into_iter()
            .map(|v| match v {
                Value::Int(i) => Cell::Int(i),
                Value::Float(f) => Cell::Float(f),
            })
            .collect();
        self.write_row(&cells)
    }

    /// Bytes written so far (header included).
    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    /// Data rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Flush to stable storage.
    pub fn sync(&self) -> Result<()> {
        self.file.sync_data().with_context(|| format!("syncing {}", self.path.display()))
    }
}

/// Read a CSV written by [`CsvTable`]: the header and the rows as floats (empty fields as NaN).
pub fn read_csv(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>)> {
    let file = File::open(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = BufReader::new(file).lines();
    let header: Vec<String> = match lines.next() {
        Some(h) => h?.split(',').map(str::to_string).collect(),
        None => bail!("{} is empty", path.display()),
    };
    let mut rows = Vec::new();
    for (k, line) in lines.enumerate() {
        let line = line?;
        let row: Result<Vec<f64>> = line
            .split(',')
            .map(|f| {
                if f.is_empty() {
                    Ok(f64::NAN)
                } else {
                    f.parse::<f64>().with_context(|| {
                        format!("{} row {}: `{f}` is not a number", path.display(), k + 1)
                    })
                }
            })
            .collect();
        let row = row?;
        if row.len() != header.len() {
            bail!(
                "{} row {} has {} fields, expected {}",
                path.display(),
                k + 1,
                row.len(),
                header.len()
            );
        }
        rows.push(row);
    }
    Ok((header, rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_round_trip_and_resume_truncates() {
        let dir = std::env::temp_dir().join(format!("arrest-table-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.csv");
        let mut t = CsvTable::create(&path, &["step", "x"]).unwrap();
        t.write_row(&[Cell::Int(1), Cell::Float(0.1 + 0.2)]).unwrap();
        let mark = t.bytes();
        t.write_row(&[Cell::Int(2), Cell::Float(f64::NAN)]).unwrap();
        let (h, rows) = read_csv(&path).unwrap();
        assert_eq!(h, vec!["step", "x"]);
        assert_eq!(rows[0][1].to_bits(), (0.1f64 + 0.2).to_bits());
        assert!(rows[1][1].is_nan());
        assert!(!std::fs::read_to_string(&path).unwrap().contains("NaN"));
        let mut r = CsvTable::resume(&path, &["step", "x"], mark).unwrap();
        assert_eq!(r.rows(), 1);
        r.write_row(&[Cell::Int(3), Cell::Float(1.5)]).unwrap();
        let (_, rows) = read_csv(&path).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[1][0], 3.0);
        std::fs::remove_dir_all(&dir).ok();
    }
}
