//! Tidy Parquet tracks read flight by flight (for [`crate::io::flights`]).
//!
//! A first pass reads only the `flight` column, a slice of rows at a time,
//! and finds each flight's rows; then each flight's rows are read (a row
//! slice: polars decodes only the pages they are in), parsed, checked and
//! sorted when it is asked for, with the cell rules of the whole-file reader
//! ([`crate::io::tracks`]), so a flight's observations are the same. Only a
//! file sorted by flight (each flight's rows together, the flights
//! ascending; any order within a flight) with a readable header and
//! `flight` column is read this way; [`ParquetFlights::open`] returns `None`
//! for any other file, which is then read whole (the same result and errors,
//! with the memory of the whole file). An error found in a flight is the
//! whole-file reader's error, read again.

use std::fs::File;
use std::ops::Range;
use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::io::cells::{CellTable, df_to_cells, guarded};
use crate::io::checks::{ReadTracks, TrackKind, TrackOptions, TracksError, assemble_part};
use crate::io::flight_source::FlightSource;
use crate::io::tracks::{Layout, read_tidy};

/// Rows of the `flight` column read at a time by the first pass.
const SCAN_ROWS: usize = 1 << 16;

/// A flight-sorted tidy Parquet file, handed over one flight at a time.
pub(crate) struct ParquetFlights {
    path: PathBuf,
    layout: Layout,
    opts: TrackOptions,
    runs: std::vec::IntoIter<Range<usize>>,
    n_runs: usize,
}

/// Rows `rows` of the file (only the column `column`, if given) as cells.
fn read_rows(path: &Path, rows: &Range<usize>, column: Option<usize>) -> Result<CellTable, String> {
    let file = File::open(path).map_err(|e| e.to_string())?;
    guarded(|| {
        let df = ParquetReader::new(file)
            .with_projection(column.map(|c| vec![c]))
            .with_slice(Some((rows.start, rows.len())))
            .finish()
            .map_err(|e| e.to_string())?;
        df_to_cells(&df)
    })
}

impl ParquetFlights {
    /// Read the header and the `flight` column; `None` if the file is not
    /// sorted by flight or cannot be read this way (see the module doc).
    pub fn open(path: &Path, opts: &TrackOptions) -> Option<ParquetFlights> {
        let (names, n_rows) = guarded(|| {
            let mut r = ParquetReader::new(File::open(path).map_err(|e| e.to_string())?);
            let schema = r.schema().map_err(|e| e.to_string())?;
            let names: Vec<String> = schema.iter_names().map(|n| n.trim().to_string()).collect();
            Ok((names, r.num_rows().map_err(|e| e.to_string())?))
        })
        .ok()?;
        let layout = Layout::new(path, &names, opts).ok()?;
        if n_rows == 0 {
            return None;
        }
        let mut runs: Vec<(u32, Range<usize>)> = Vec::new();
        match layout.flight {
            None => runs.push((1, 0..n_rows)),
            Some(c) => {
                for start in (0..n_rows).step_by(SCAN_ROWS) {
                    let rows = start..(start + SCAN_ROWS).min(n_rows);
                    let t = read_rows(path, &rows, Some(c)).ok()?;
                    let col = t.columns.first()?;
                    if t.n_rows != rows.len() {
                        return None;
                    }
                    for i in 0..t.n_rows {
                        let flight = Layout::flight(Some(col.get(i))).ok()?;
                        match runs.last_mut() {
                            Some((f, run)) if *f == flight => run.end = start + i + 1,
                            Some((f, _)) if *f > flight => return None,
                            _ => runs.push((flight, start + i..start + i + 1)),
                        }
                    }
                }
            }
        }
        let runs: Vec<Range<usize>> = runs.into_iter().map(|(_, r)| r).collect();
        Some(ParquetFlights {
            path: path.to_path_buf(),
            layout,
            opts: opts.clone(),
            n_runs: runs.len(),
            runs: runs.into_iter(),
        })
    }

    pub fn kind(&self) -> TrackKind {
        self.layout.kind
    }

    pub fn n_flights(&self) -> usize {
        self.n_runs
    }

    /// Read, parse, check and sort the rows of one flight.
    fn flight(&self, rows: &Range<usize>) -> Result<ReadTracks, TracksError> {
        let t = read_rows(&self.path, rows, None).map_err(|_| self.whole_error())?;
        if t.n_rows != rows.len() {
            return Err(self.whole_error());
        }
        let mut raw = Vec::with_capacity(t.n_rows);
        for i in 0..t.n_rows {
            let row = self.layout.row(&self.path, rows.start + i, |c| t.columns[c].get(i));
            raw.push(row.map_err(|_| self.whole_error())?);
        }
        drop(t);
        assemble_part(&self.path, self.layout.kind, raw, &self.opts).map_err(|_| self.whole_error())
    }

    /// The error of the whole-file reader, for an error found in one flight.
    fn whole_error(&self) -> TracksError {
        match read_tidy(&self.path, &self.opts) {
            Err(e) => e,
            // Not reached: the checks are those of the whole file.
            Ok(_) => TracksError::Empty { path: self.path.clone() },
        }
    }
}

impl FlightSource for ParquetFlights {
    fn path(&self) -> &Path {
        &self.path
    }

    fn next_flight(&mut self) -> Option<Result<ReadTracks, TracksError>> {
        let rows = self.runs.next()?;
        Some(self.flight(&rows))
    }
}
