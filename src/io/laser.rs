//! The laser log: `flight,t_s,energy_J`, one row per pulse (CSV or Parquet).
//!
//! `flight` is optional (a single flight, number 1). Times must increase
//! within a flight and energies be finite and positive. Without a log, the
//! CLI takes `--rep-rate HZ --energy J`, and the pulse phase is found from
//! the kinematics by the ingest pipeline.

use std::path::{Path, PathBuf};

use crate::io::cells::{FileError, Location, read_bytes, read_cells};
use crate::io::table_file::TableFormat;
use crate::table::{ColumnData, Table, TableError};
use crate::tracks::LaserPulse;

/// The laser log's columns.
pub const HEADER: &str = "flight,t_s,energy_J";

/// The laser log as a table ([`HEADER`]'s columns), to be written with
/// [`crate::io::table_file::write_table`]; the flight is its number.
pub fn laser_table(pulses: &[LaserPulse]) -> Result<Table, TableError> {
    laser_table_with(pulses, ColumnData::I64(pulses.iter().map(|p| p.flight as i64).collect()))
}

/// [`laser_table`] with each flight named by `label` (a campaign folder's
/// log names its trials, [`crate::io::trials`]).
pub fn laser_table_labelled(pulses: &[LaserPulse], label: impl Fn(u32) -> String) -> Result<Table, TableError> {
    laser_table_with(pulses, ColumnData::Str(pulses.iter().map(|p| label(p.flight)).collect()))
}

fn laser_table_with(pulses: &[LaserPulse], flight: ColumnData) -> Result<Table, TableError> {
    let mut tab = Table::new();
    tab.push("flight", flight)?;
    tab.push("t_s", ColumnData::F64(pulses.iter().map(|p| p.t_s).collect()))?;
    tab.push("energy_J", ColumnData::F64(pulses.iter().map(|p| p.energy_j).collect()))?;
    Ok(tab)
}

/// Why a laser log could not be used.
#[derive(Debug, thiserror::Error)]
pub enum LaserError {
    #[error(transparent)]
    File(Box<FileError>),
    #[error("{path}: missing column {column:?}; a laser log has {HEADER} (flight optional)")]
    MissingColumn { path: PathBuf, column: &'static str },
    #[error("{path}: {at}, field {field:?}: expected {expected}, found {found:?}")]
    Cell { path: PathBuf, at: Location, field: &'static str, expected: &'static str, found: String },
    #[error(
        "{path}: {at}, field \"t_s\": time goes backwards in flight {flight}: t_s = {t_s} after {prev_t_s} ({prev_at}); \
         expected increasing pulse times"
    )]
    TimeBackwards { path: PathBuf, at: Location, flight: u32, t_s: f64, prev_at: Location, prev_t_s: f64 },
    #[error("{path}: {at}, field \"flight\": {label:?} names no trial of the campaign folder; expected one of {known}")]
    UnknownFlight { path: PathBuf, at: Location, label: String, known: String },
    #[error("{path}: no pulses")]
    Empty { path: PathBuf },
}

/// The flights of a campaign folder, named by label: how a laser log's
/// `flight` cell finds its flight number.
pub struct FlightLabels<'a> {
    /// The flight number of a label, if there is such a trial.
    pub number: &'a dyn Fn(&str) -> Option<u32>,
    /// The labels, for the error.
    pub known: String,
}

impl From<FileError> for LaserError {
    fn from(e: FileError) -> Self {
        LaserError::File(Box::new(e))
    }
}

/// Read a laser log (CSV, or Parquet by extension).
pub fn read_laser(path: &Path) -> Result<Vec<LaserPulse>, LaserError> {
    parse_laser(path, &read_bytes(path)?, TableFormat::from_path(path))
}

/// Read the laser log of a campaign folder, whose `flight` column holds
/// the trials' folder names.
pub fn read_laser_labelled(path: &Path, labels: &FlightLabels<'_>) -> Result<Vec<LaserPulse>, LaserError> {
    parse_laser_with(path, &read_bytes(path)?, TableFormat::from_path(path), Some(labels))
}

/// Parse a laser log from bytes; `path` only names the source in errors.
pub fn parse_laser(path: &Path, bytes: &[u8], format: TableFormat) -> Result<Vec<LaserPulse>, LaserError> {
    parse_laser_with(path, bytes, format, None)
}

/// [`parse_laser`], with the `flight` cells read as trial labels when `labels` is given.
pub fn parse_laser_with(
    path: &Path,
    bytes: &[u8],
    format: TableFormat,
    labels: Option<&FlightLabels<'_>>,
) -> Result<Vec<LaserPulse>, LaserError> {
    let t = read_cells(path, bytes, format)?;
    let need = |c: &'static str| t.column(c).ok_or(LaserError::MissingColumn { path: path.into(), column: c });
    let (time, energy) = (need("t_s")?, need("energy_J")?);
    let flight = t.column("flight");
    let cell = |i: usize, field: &'static str, expected: &'static str, found: String| LaserError::Cell {
        path: path.into(),
        at: Location::Row(i + 1),
        field,
        expected,
        found,
    };
    let mut out = Vec::with_capacity(t.n_rows);
    let mut last: std::collections::BTreeMap<u32, (f64, Location)> = Default::default();
    for i in 0..t.n_rows {
        let flight = match (flight, labels) {
            (None, _) => 1,
            (Some(c), Some(l)) => {
                let label = c.get(i).text();
                (l.number)(&label).ok_or_else(|| LaserError::UnknownFlight {
                    path: path.into(),
                    at: Location::Row(i + 1),
                    label,
                    known: l.known.clone(),
                })?
            }
            (Some(c), None) => {
                let v = c.int(i).map_err(|f| cell(i, "flight", "a non-negative integer flight number", f))?;
                u32::try_from(v)
                    .map_err(|_| cell(i, "flight", "a non-negative integer flight number", v.to_string()))?
            }
        };
        let t_s = time.finite(i).map_err(|f| cell(i, "t_s", "a finite time in seconds", f))?;
        let energy_j = energy.finite(i).map_err(|f| cell(i, "energy_J", "a positive pulse energy in J", f))?;
        if energy_j <= 0.0 {
            return Err(cell(i, "energy_J", "a positive pulse energy in J", energy_j.to_string()));
        }
        let at = Location::Row(i + 1);
        if let Some(&(prev_t_s, prev_at)) = last.get(&flight)
            && t_s <= prev_t_s
        {
            return Err(LaserError::TimeBackwards { path: path.into(), at, flight, t_s, prev_at, prev_t_s });
        }
        last.insert(flight, (t_s, at));
        out.push(LaserPulse { flight, t_s, energy_j });
    }
    if out.is_empty() {
        return Err(LaserError::Empty { path: path.into() });
    }
    out.sort_by(|a, b| (a.flight, a.t_s).partial_cmp(&(b.flight, b.t_s)).unwrap_or(std::cmp::Ordering::Equal));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Vec<LaserPulse>, LaserError> {
        parse_laser(Path::new("laser.csv"), text.as_bytes(), TableFormat::Csv)
    }

    #[test]
    fn reads_pulses_per_flight() {
        let p = parse("flight,t_s,energy_J\n2,0.00,110\n1,0.04,105.5\n1,0.08,110\n").unwrap();
        assert_eq!(p.len(), 3);
        assert_eq!((p[0].flight, p[0].t_s, p[0].energy_j), (1, 0.04, 105.5));
        assert_eq!(p[2].flight, 2);
        let p = parse("t_s,energy_J\n0.5,1e2\n").unwrap();
        assert_eq!((p[0].flight, p[0].energy_j), (1, 100.0));
    }

    #[test]
    fn flight_cells_name_trials() {
        let number = |l: &str| ["east", "west"].iter().position(|k| *k == l).map(|i| i as u32 + 1);
        let labels = FlightLabels { number: &number, known: "east, west".into() };
        let text = "flight,t_s,energy_J\nwest,0.1,110\neast,0.2,110\n";
        let p = parse_laser_with(Path::new("laser.csv"), text.as_bytes(), TableFormat::Csv, Some(&labels)).unwrap();
        assert_eq!((p[0].flight, p[0].t_s, p[1].flight), (1, 0.2, 2));
        let text = "flight,t_s,energy_J\nwest,0.1,110\nnorth,0.2,110\n";
        let e = parse_laser_with(Path::new("laser.csv"), text.as_bytes(), TableFormat::Csv, Some(&labels)).unwrap_err();
        let e = e.to_string();
        assert!(e.contains("row 2") && e.contains("\"north\"") && e.contains("east, west"), "{e}");
    }

    #[test]
    fn bad_rows_are_named() {
        let e = parse("t_s,energy_J\n0.1,110\n0.05,110\n").unwrap_err().to_string();
        assert!(e.contains("laser.csv") && e.contains("row 2") && e.contains("backwards"), "{e}");
        let e = parse("t_s,energy_J\n0.1,lots\n").unwrap_err().to_string();
        assert!(e.contains("row 1") && e.contains("energy_J") && e.contains("lots"), "{e}");
        let e = parse("t_s,energy\n0.1,1\n").unwrap_err().to_string();
        assert!(e.contains("energy_J") && e.contains("missing"), "{e}");
        let e = parse("t_s,energy_J\n0.1,-3\n").unwrap_err().to_string();
        assert!(e.contains("positive"), "{e}");
    }
}
