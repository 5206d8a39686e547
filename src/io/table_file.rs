//! CSV and Parquet for [`Table`], through polars (eager, no `lazy`).
//!
//! The format follows the file extension: `.parquet` (or `.pq`) is Parquet,
//! anything else CSV with a header. Writes are atomic. Read errors name the
//! file; missing or mistyped columns are the caller's to report with
//! [`TableReadError`] helpers. A Parquet file carries each column's unit
//! (`Table::unit`) in its Arrow field metadata under [`UNIT_KEY`], which the
//! reader restores; CSV has no place for units.

use std::fs::File;
use std::io::{Cursor, Write};
use std::path::{Path, PathBuf};

use polars::io::mmap::MmapBytesReader;
use polars::io::parquet::write::KeyValueMetadata;
use polars::prelude::*;

/// The Arrow field-metadata key of a column's unit in a Parquet file.
pub const UNIT_KEY: &str = "unit";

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
    let open = || File::open(path).map_err(|source| TableReadError::Open { path: path.to_path_buf(), source });
    match TableFormat::from_path(path) {
        TableFormat::Parquet => read_parquet_from(path, open()?),
        TableFormat::Csv => {
            // Check readability first for a clean "cannot open" error.
            open()?;
            let df = CsvReadOptions::default()
                .with_has_header(true)
                .with_infer_schema_length(Some(10_000))
                .map_parse_options(|o| o.with_null_values(Some(NullValues::AllColumnsSingle("NaN".into()))))
                .try_into_reader_with_file_path(Some(path.to_path_buf()))
                .and_then(|r| r.finish())
                .map_err(|e| parse_error(path, "CSV", e))?;
            df_to_table(path, &df)
        }
    }
}

/// Read a Parquet table held in memory; `name` stands for it in errors.
pub fn read_parquet_bytes(name: &Path, bytes: &[u8]) -> Result<Table, TableReadError> {
    read_parquet_from(name, Cursor::new(bytes))
}

fn parse_error(path: &Path, format: &'static str, e: PolarsError) -> TableReadError {
    TableReadError::Parse { path: path.to_path_buf(), format, message: e.to_string() }
}

/// A Parquet table with the units of its Arrow field metadata.
fn read_parquet_from<R: MmapBytesReader>(path: &Path, source: R) -> Result<Table, TableReadError> {
    let perr = |e| parse_error(path, "Parquet", e);
    let mut reader = ParquetReader::new(source);
    let schema = reader.schema().map_err(perr)?;
    let df = reader.finish().map_err(perr)?;
    let mut t = df_to_table(path, &df)?;
    for (name, field) in schema.iter() {
        if let Some(unit) = field.metadata.as_ref().and_then(|m| m.get(UNIT_KEY))
            && t.has(name)
        {
            t.set_unit(name, unit.as_str()).expect("the column exists");
        }
    }
    Ok(t)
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

/// Write `df` as Parquet with the units of `t` in its Arrow field metadata:
/// the file's `ARROW:schema` is the one polars would write, each field with
/// a unit given the entry [`UNIT_KEY`].
fn write_parquet<W: Write>(w: W, df: &mut DataFrame, t: &Table) -> PolarsResult<()> {
    let mut schema = df.schema().to_arrow(CompatLevel::newest());
    for (name, field) in schema.iter_mut() {
        if let Some(unit) = t.unit(name) {
            let mut md = field.metadata.as_deref().cloned().unwrap_or_default();
            md.insert(UNIT_KEY.into(), unit.into());
            field.metadata = Some(Arc::new(md));
        }
    }
    let kv = polars_parquet::write::schema_to_metadata_key(&schema);
    let metadata = KeyValueMetadata::from_static(vec![(kv.key, kv.value.unwrap_or_default())]);
    ParquetWriter::new(w).with_key_value_metadata(Some(metadata)).finish(df).map(|_| ())
}

/// A table as the bytes of a Parquet file, units included (what
/// [`write_table`] writes to a `.parquet` path).
pub fn parquet_bytes(t: &Table) -> Result<Vec<u8>, TableReadError> {
    let werr = |e: PolarsError| TableReadError::Write { path: PathBuf::from("(memory)"), message: e.to_string() };
    let mut df = table_to_df(t).map_err(werr)?;
    let mut out = Vec::new();
    write_parquet(&mut out, &mut df, t).map_err(werr)?;
    Ok(out)
}

/// Write a table as CSV or Parquet (by extension), atomically.
pub fn write_table(path: &Path, t: &Table) -> Result<(), TableReadError> {
    let werr = |e: PolarsError| TableReadError::Write { path: path.to_path_buf(), message: e.to_string() };
    let mut df = table_to_df(t).map_err(werr)?;
    let fmt = TableFormat::from_path(path);
    let mut polars_err: Option<PolarsError> = None;
    let res = write_atomic_with(path, |f| {
        let r = match fmt {
            TableFormat::Parquet => write_parquet(f, &mut df, t),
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
    fn parquet_keeps_units_in_the_field_metadata() {
        let dir = tempfile::tempdir().unwrap();
        let mut t = sample();
        t.set_unit("t_s", "s").unwrap();
        t.set_unit("flight", "1").unwrap();
        let p = dir.path().join("t.parquet");
        write_table(&p, &t).unwrap();
        let back = read_table(&p).unwrap();
        assert_eq!((back.unit("t_s"), back.unit("flight"), back.unit("marker")), (Some("s"), Some("1"), None));
        // The units are in the Arrow schema polars itself reads, field by field.
        let schema = ParquetReader::new(File::open(&p).unwrap()).schema().unwrap();
        let unit = |n: &str| schema.get(n).unwrap().metadata.as_ref().and_then(|m| m.get(UNIT_KEY)).cloned();
        assert_eq!(unit("t_s").as_deref(), Some("s"));
        assert_eq!(unit("marker"), None);
        // The bytes of a Parquet file read back the same (compared as text: t_s holds a NaN).
        let mem = read_parquet_bytes(Path::new("mem"), &parquet_bytes(&t).unwrap()).unwrap();
        assert_eq!(format!("{mem:?}"), format!("{back:?}"));
        let e = read_parquet_bytes(Path::new("frame.parquet"), b"not parquet").unwrap_err().to_string();
        assert!(e.contains("frame.parquet") && e.contains("Parquet"), "{e}");
    }

    #[test]
    fn missing_file_is_named() {
        let e = read_table(Path::new("/nonexistent/x.csv")).unwrap_err().to_string();
        assert!(e.contains("/nonexistent/x.csv"), "{e}");
    }
}
