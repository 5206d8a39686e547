//! CSV and Parquet for [`Table`], through polars (eager, no `lazy`).
//!
//! The format follows the file extension: `.parquet` (or `.pq`) is Parquet,
//! anything else CSV with a header. Writes are atomic. Read errors name the
//! file; missing or mistyped columns are the caller's to report with
//! [`TableReadError`] helpers.

use std::fs::File;
use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::io::{IoError, write_atomic_with};
use crate::table::{ColumnData, Table};

/// File format of a table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TableFormat {
    Csv,
    Parquet,
}

impl TableFormat {
    /// From the extension: `.parquet`/`.pq` → Parquet, otherwise CSV.
    pub fn from_path(path: &Path) -> Self {
        match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
            Some("parquet") | Some("pq") => TableFormat::Parquet,
            _ => TableFormat::Csv,
        }
    }
}

/// Why a table could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum TableReadError {
    #[error("{path}: cannot open: {source}")]
    Open { path: PathBuf, source: std::io::Error },
    #[error("{path}: not a readable {format} table: {message}")]
    Parse { path: PathBuf, format: &'static str, message: String },
    #[error("{path}: column {column:?}: {message}")]
    Column { path: PathBuf, column: String, message: String },
    #[error("{path}: cannot write: {message}")]
    Write { path: PathBuf, message: String },
    #[error(transparent)]
    Io(#[from] IoError),
}

/// The integer column types polars reads from CSV and Parquet, which both
/// table readers take as i64.
pub(crate) fn is_integer(dt: &DataType) -> bool {
    matches!(
        dt,
        DataType::Int8
            | DataType::Int16
            | DataType::Int32
            | DataType::Int64
            | DataType::UInt8
            | DataType::UInt16
            | DataType::UInt32
            | DataType::UInt64
    )
}

fn df_to_table(path: &Path, df: &DataFrame) -> Result<Table, TableReadError> {
    let mut t = Table::new();
    for col in df.columns() {
        let name = col.name().to_string();
        let cerr = |message: String| TableReadError::Column { path: path.to_path_buf(), column: name.clone(), message };
        let s = col.as_materialized_series();
        let data = match s.dtype() {
            dt if is_integer(dt) => {
                let c = s.cast(&DataType::Int64).map_err(|e| cerr(e.to_string()))?;
                let ca = c.i64().map_err(|e| cerr(e.to_string()))?;
                if ca.null_count() > 0 {
                    // Nulls in an integer column: keep as floats with NaN.
                    let c = s.cast(&DataType::Float64).map_err(|e| cerr(e.to_string()))?;
                    let ca = c.f64().map_err(|e| cerr(e.to_string()))?;
                    ColumnData::F64(ca.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
                } else {
                    ColumnData::I64(ca.iter().map(|v| v.unwrap_or_default()).collect())
                }
            }
            DataType::Float32 | DataType::Float64 | DataType::Null => {
                let c = s.cast(&DataType::Float64).map_err(|e| cerr(e.to_string()))?;
                let ca = c.f64().map_err(|e| cerr(e.to_string()))?;
                ColumnData::F64(ca.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
            }
            DataType::Boolean => {
                let c = s.cast(&DataType::Int64).map_err(|e| cerr(e.to_string()))?;
                let ca = c.i64().map_err(|e| cerr(e.to_string()))?;
                ColumnData::I64(ca.iter().map(|v| v.unwrap_or_default()).collect())
            }
            _ => {
                let c = s.cast(&DataType::String).map_err(|e| cerr(e.to_string()))?;
                let ca = c.str().map_err(|e| cerr(e.to_string()))?;
                // A text column whose entries are all numbers or "NaN"/"" is numeric.
                let parsed: Option<Vec<f64>> = ca
                    .iter()
                    .map(|v| match v.map(str::trim) {
                        None | Some("") => Some(f64::NAN),
                        Some(x) if x.eq_ignore_ascii_case("nan") => Some(f64::NAN),
                        Some(x) => x.parse::<f64>().ok(),
                    })
                    .collect();
                match parsed {
                    Some(v) if !ca.is_empty() => ColumnData::F64(v),
                    _ => ColumnData::Str(ca.iter().map(|v| v.unwrap_or("").to_string()).collect()),
                }
            }
        };
        t.push(name.clone(), data).map_err(|e| cerr(e.to_string()))?;
    }
    Ok(t)
}

/// Read a CSV (with header) or Parquet table.
pub fn read_table(path: &Path) -> Result<Table, TableReadError> {
    let perr = |format: &'static str, e: PolarsError| TableReadError::Parse {
        path: path.to_path_buf(),
        format,
        message: e.to_string(),
    };
    let df = match TableFormat::from_path(path) {
        TableFormat::Parquet => {
            let f = File::open(path).map_err(|source| TableReadError::Open { path: path.to_path_buf(), source })?;
            ParquetReader::new(f).finish().map_err(|e| perr("Parquet", e))?
        }
        TableFormat::Csv => {
            // Check readability first for a clean "cannot open" error.
            File::open(path).map_err(|source| TableReadError::Open { path: path.to_path_buf(), source })?;
            CsvReadOptions::default()
                .with_has_header(true)
                .with_infer_schema_length(Some(10_000))
                .map_parse_options(|o| o.with_null_values(Some(NullValues::AllColumnsSingle("NaN".into()))))
                .try_into_reader_with_file_path(Some(path.to_path_buf()))
                .map_err(|e| perr("CSV", e))?
                .finish()
                .map_err(|e| perr("CSV", e))?
        }
    };
    df_to_table(path, &df)
}

fn table_to_df(t: &Table) -> PolarsResult<DataFrame> {
    let cols: Vec<Column> = t
        .columns()
        .map(|(name, data)| match data {
            ColumnData::F64(v) => Column::new(name.into(), v.as_slice()),
            ColumnData::I64(v) => Column::new(name.into(), v.as_slice()),
            ColumnData::Str(v) => Column::new(name.into(), v.iter().map(String::as_str).collect::<Vec<_>>()),
        })
        .collect();
    DataFrame::new_infer_height(cols)
}

/// Write a table as CSV or Parquet (by extension), atomically.
pub fn write_table(path: &Path, t: &Table) -> Result<(), TableReadError> {
    let werr = |e: PolarsError| TableReadError::Write { path: path.to_path_buf(), message: e.to_string() };
    let mut df = table_to_df(t).map_err(werr)?;
    let fmt = TableFormat::from_path(path);
    let mut polars_err: Option<PolarsError> = None;
    let res = write_atomic_with(path, |f| {
        let r = match fmt {
            TableFormat::Parquet => ParquetWriter::new(f).finish(&mut df).map(|_| ()),
            TableFormat::Csv => CsvWriter::new(f).include_header(true).finish(&mut df),
        };
        r.map_err(|e| {
            polars_err = Some(e);
            std::io::Error::other("polars write failed")
        })
    });
    if let Some(e) = polars_err {
        return Err(werr(e));
    }
    res?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Table {
        let mut t = Table::new();
        t.push("flight", ColumnData::I64(vec![1, 1, 2])).unwrap();
        t.push("t_s", ColumnData::F64(vec![0.0, 0.04, f64::NAN])).unwrap();
        t.push("marker", ColumnData::Str(vec!["A1".into(), "B2".into(), "A3".into()])).unwrap();
        t
    }

    #[test]
    fn csv_and_parquet_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        for name in ["t.csv", "t.parquet"] {
            let p = dir.path().join(name);
            write_table(&p, &sample()).unwrap();
            let back = read_table(&p).unwrap();
            assert_eq!(back.names(), sample().names());
            assert_eq!(back.i64("flight").unwrap(), vec![1, 1, 2]);
            let t = back.f64("t_s").unwrap();
            assert_eq!(&t[..2], &[0.0, 0.04]);
            assert!(t[2].is_nan());
            assert_eq!(back.str("marker").unwrap(), vec!["A1", "B2", "A3"]);
        }
    }

    #[test]
    fn missing_file_is_named() {
        let e = read_table(Path::new("/nonexistent/x.csv")).unwrap_err().to_string();
        assert!(e.contains("/nonexistent/x.csv"), "{e}");
    }
}
