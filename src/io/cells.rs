//! The shared reader kit of the table readers (tidy tracks, DLTdv/Argus,
//! laser log, sidecars): where a value came from ([`Location`]), reading a
//! file's bytes, a column-typed view of a CSV or Parquet table read cell by
//! cell so that every bad cell is reported with its row and field
//! ([`CellTable`], [`Cells`]), and a guard that turns a third-party parser's
//! panic on hostile bytes into an error.

use std::fmt;
use std::io::Cursor;
use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::io::table_file::{TableFormat, is_integer};

/// A file that could not be read, or not parsed as a table.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    #[error("{path}: cannot read: {source}")]
    Open { path: PathBuf, source: std::io::Error },
    #[error("{path}: not a readable {format} file: {message}")]
    Parse { path: PathBuf, format: &'static str, message: String },
}

/// Where in an input a value came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Location {
    /// The N-th data row (1-based; the header is not counted).
    Row(usize),
    /// The N-th line of a file without a header (1-based).
    Line(usize),
    /// The N-th message of an MCAP topic in log-time order (1-based).
    Message { index: usize, log_time_ns: u64 },
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::Row(n) => write!(f, "row {n}"),
            Location::Line(n) => write!(f, "line {n}"),
            Location::Message { index, log_time_ns } => write!(f, "message {index} (log time {log_time_ns} ns)"),
        }
    }
}

/// One column of a table as read, before interpretation.
#[derive(Debug, Clone)]
pub(crate) enum Cells {
    Str(Vec<Option<String>>),
    F64(Vec<Option<f64>>),
    I64(Vec<Option<i64>>),
}

/// A table as named columns of cells, all of one length.
#[derive(Debug, Clone, Default)]
pub(crate) struct CellTable {
    pub names: Vec<String>,
    pub columns: Vec<Cells>,
    pub n_rows: usize,
}

impl CellTable {
    pub fn column(&self, name: &str) -> Option<&Cells> {
        self.names.iter().position(|n| n == name).map(|i| &self.columns[i])
    }
}

/// One cell, borrowed from a [`Cells`] column or from a line of text.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Cell<'a> {
    Str(Option<&'a str>),
    F64(Option<f64>),
    I64(Option<i64>),
}

impl Cell<'_> {
    /// A number; empty, null and `NaN` cells are NaN.
    pub fn num(self) -> Result<f64, String> {
        match self {
            Cell::F64(v) => Ok(v.unwrap_or(f64::NAN)),
            Cell::I64(v) => Ok(v.map_or(f64::NAN, |x| x as f64)),
            Cell::Str(v) => match v.map(str::trim) {
                None | Some("") => Ok(f64::NAN),
                Some(s) if s.eq_ignore_ascii_case("nan") => Ok(f64::NAN),
                Some(s) => s.parse::<f64>().map_err(|_| s.to_string()),
            },
        }
    }

    /// A finite number (times, energies): NaN or empty is an error.
    pub fn finite(self) -> Result<f64, String> {
        let v = self.num()?;
        if v.is_finite() { Ok(v) } else { Err(self.text()) }
    }

    /// An integer; `3.0` is accepted as 3.
    pub fn int(self) -> Result<i64, String> {
        let from_f = |x: f64| {
            if x.is_finite() && x.fract() == 0.0 && x.abs() < 9.0e15 { Ok(x as i64) } else { Err(x.to_string()) }
        };
        match self {
            Cell::I64(v) => v.ok_or_else(String::new),
            Cell::F64(v) => v.map_or(Err(String::new()), from_f),
            Cell::Str(v) => {
                let s = v.map(str::trim).unwrap_or("");
                s.parse::<i64>().or_else(|_| s.parse::<f64>().map_err(|_| s.to_string()).and_then(from_f))
            }
        }
    }

    /// The cell as text (markers); numbers are formatted.
    pub fn text(self) -> String {
        match self {
            Cell::Str(v) => v.unwrap_or("").trim().to_string(),
            Cell::F64(v) => v.map(|x| x.to_string()).unwrap_or_default(),
            Cell::I64(v) => v.map(|x| x.to_string()).unwrap_or_default(),
        }
    }
}

impl Cells {
    /// The i-th cell.
    pub fn get(&self, i: usize) -> Cell<'_> {
        match self {
            Cells::Str(v) => Cell::Str(v[i].as_deref()),
            Cells::F64(v) => Cell::F64(v[i]),
            Cells::I64(v) => Cell::I64(v[i]),
        }
    }

    /// A finite number (times, energies): NaN or empty is an error.
    pub fn finite(&self, i: usize) -> Result<f64, String> {
        self.get(i).finite()
    }

    /// An integer; `3.0` is accepted as 3.
    pub fn int(&self, i: usize) -> Result<i64, String> {
        self.get(i).int()
    }
}

/// Run a third-party parser, turning any panic on hostile bytes into an error.
pub(crate) fn guarded<T>(f: impl FnOnce() -> Result<T, String>) -> Result<T, String> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => {
            let msg = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "parser failure".into());
            Err(format!("malformed input ({msg})"))
        }
    }
}

pub(crate) fn df_to_cells(df: &DataFrame) -> Result<CellTable, String> {
    let mut t = CellTable { n_rows: df.height(), ..Default::default() };
    for col in df.columns() {
        let s = col.as_materialized_series();
        let cells = match s.dtype() {
            dt if is_integer(dt) || *dt == DataType::Boolean => {
                let c = s.cast(&DataType::Int64).map_err(|e| e.to_string())?;
                Cells::I64(c.i64().map_err(|e| e.to_string())?.iter().collect())
            }
            DataType::Float32 | DataType::Float64 => {
                let c = s.cast(&DataType::Float64).map_err(|e| e.to_string())?;
                Cells::F64(c.f64().map_err(|e| e.to_string())?.iter().collect())
            }
            _ => {
                let c = s.cast(&DataType::String).map_err(|e| e.to_string())?;
                Cells::Str(c.str().map_err(|e| e.to_string())?.iter().map(|v| v.map(str::to_string)).collect())
            }
        };
        t.names.push(col.name().trim().to_string());
        t.columns.push(cells);
    }
    Ok(t)
}

/// Read a CSV (every cell as text, so each is checked here) or Parquet table
/// from bytes with polars.
pub(crate) fn read_cells(path: &Path, bytes: &[u8], format: TableFormat) -> Result<CellTable, FileError> {
    let (name, res) = match format {
        TableFormat::Csv => (
            "CSV",
            guarded(|| {
                let df = CsvReadOptions::default()
                    .with_has_header(true)
                    .with_infer_schema_length(Some(0))
                    .into_reader_with_file_handle(Cursor::new(bytes))
                    .finish()
                    .map_err(|e| e.to_string())?;
                df_to_cells(&df)
            }),
        ),
        TableFormat::Parquet => (
            "Parquet",
            guarded(|| {
                let df = ParquetReader::new(Cursor::new(bytes)).finish().map_err(|e| e.to_string())?;
                df_to_cells(&df)
            }),
        ),
    };
    res.map_err(|message| FileError::Parse { path: path.into(), format: name, message })
}

pub(crate) fn read_bytes(path: &Path) -> Result<Vec<u8>, FileError> {
    std::fs::read(path).map_err(|source| FileError::Open { path: path.into(), source })
}
