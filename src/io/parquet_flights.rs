//! Tidy Parquet tracks read flight by flight (for [`crate::io::flights`]).
//!
//! The file is opened and its footer parsed once. Its rows are read in
//! batches (its row groups, cut into at most [`BATCH_ROWS`] rows), so each
//! batch is decoded once: a first pass reads only the `flight` column and
//! finds each flight's rows; then each flight, when it is asked for, is cut
//! out of the batch it is in (a flight spanning batches is carried over from
//! one batch to the next, one batch held at a time), parsed, checked and
//! sorted, with the cell rules of the whole-file reader
//! ([`crate::io::tidy_tracks`]), so a flight's observations are the same. Only a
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
use crate::io::tidy_tracks::{Layout, read_tidy};

/// Rows read at a time (the `flight` column in the first pass, every column
/// after), never across a row group: each batch is decoded once.
const BATCH_ROWS: usize = 1 << 16;

/// A flight-sorted tidy Parquet file, handed over one flight at a time.
pub(crate) struct ParquetFlights {
    path: PathBuf,
    /// The file, open once; its footer, parsed once.
    file: File,
    metadata: FileMetadataRef,
    layout: Layout,
    opts: TrackOptions,
    /// The row batches, in file order (see [`batches`]).
    batches: Vec<Range<usize>>,
    /// The batch read last (its index in `batches`) and its cells.
    batch: Option<(usize, CellTable)>,
    runs: std::vec::IntoIter<Range<usize>>,
    n_runs: usize,
}

/// The row batches of a file: its row groups, each cut into slices of at
/// most [`BATCH_ROWS`]; `None` if the row groups do not add up to the file.
fn batches(metadata: &FileMetadata) -> Option<Vec<Range<usize>>> {
    let mut out = Vec::new();
    let mut start = 0;
    for rg in &metadata.row_groups {
        let end = start + rg.num_rows();
        while start < end {
            let stop = (start + BATCH_ROWS).min(end);
            out.push(start..stop);
            start = stop;
        }
    }
    (start == metadata.num_rows).then_some(out)
}

/// Rows `rows` of the file (only the column `column`, if given) as cells,
/// through the footer already parsed.
fn read_rows(
    file: &mut File,
    metadata: &FileMetadataRef,
    rows: &Range<usize>,
    column: Option<usize>,
) -> Result<CellTable, String> {
    guarded(|| {
        let mut reader = ParquetReader::new(&mut *file);
        reader.set_metadata(metadata.clone());
        let df = reader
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
        let mut file = File::open(path).ok()?;
        let (names, metadata) = guarded(|| {
            let mut r = ParquetReader::new(&mut file);
            let schema = r.schema().map_err(|e| e.to_string())?;
            let names: Vec<String> = schema.iter_names().map(|n| n.trim().to_string()).collect();
            Ok((names, r.get_metadata().map_err(|e| e.to_string())?.clone()))
        })
        .ok()?;
        let layout = Layout::new(path, &names, opts).ok()?;
        let n_rows = metadata.num_rows;
        if n_rows == 0 {
            return None;
        }
        let batches = batches(&metadata)?;
        let mut runs: Vec<(u32, Range<usize>)> = Vec::new();
        match layout.flight {
            None => runs.push((1, 0..n_rows)),
            Some(c) => {
                for rows in &batches {
                    let t = read_rows(&mut file, &metadata, rows, Some(c)).ok()?;
                    let col = t.columns.first()?;
                    if t.n_rows != rows.len() {
                        return None;
                    }
                    let start = rows.start;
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
            file,
            metadata,
            layout,
            opts: opts.clone(),
            batches,
            batch: None,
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

    /// Make the batch holding row `row` the one read (the one before is
    /// dropped first); `Err` if it cannot be read whole.
    fn load_batch(&mut self, row: usize) -> Result<(), ()> {
        let k = self.batches.partition_point(|b| b.end <= row);
        if self.batch.as_ref().is_some_and(|(j, _)| *j == k) {
            return Ok(());
        }
        self.batch = None;
        let rows = self.batches.get(k).ok_or(())?;
        let t = read_rows(&mut self.file, &self.metadata, rows, None).map_err(|_| ())?;
        if t.n_rows != rows.len() {
            return Err(());
        }
        self.batch = Some((k, t));
        Ok(())
    }

    /// Read, parse, check and sort the rows of one flight, from the batches
    /// they are in (a flight may span several).
    fn flight(&mut self, rows: &Range<usize>) -> Result<ReadTracks, TracksError> {
        let mut raw = Vec::with_capacity(rows.len());
        let mut i = rows.start;
        while i < rows.end {
            self.load_batch(i).map_err(|_| self.whole_error())?;
            let Some((k, t)) = &self.batch else { return Err(self.whole_error()) };
            let start = self.batches[*k].start;
            let end = rows.end.min(self.batches[*k].end);
            for j in i..end {
                let row = self.layout.row(&self.path, j, |c| t.columns[c].get(j - start));
                raw.push(row.map_err(|_| self.whole_error())?);
            }
            i = end;
        }
        if rows.end >= self.batches.last().map_or(0, |b| b.end) {
            self.batch = None;
        }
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
