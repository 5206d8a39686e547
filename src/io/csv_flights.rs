//! Tidy CSV tracks read flight by flight (for [`crate::io::flights`]).
//!
//! One pass over the file finds the byte range of each flight's rows,
//! without parsing more than the `flight` cell; then each flight's rows are
//! read again, parsed, checked and sorted when it is asked for (only one
//! flight's bytes and observations are in memory), with the cell rules of the whole-file
//! reader ([`crate::io::tidy_tracks`]), so a flight's observations and errors
//! are the same. Only the plain layout is read this way: UTF-8, no quoted
//! fields, no carriage returns, no empty lines, every row with the header's
//! number of fields, a unique non-empty name per column, and the flights
//! sorted (each flight's rows together, ascending). [`CsvFlights::open`]
//! returns `None` for any other file, which is then read whole (the same
//! result and errors, with the memory of the whole file).

use std::fs::File;
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom};
use std::ops::Range;
use std::path::{Path, PathBuf};

use crate::io::cells::{Cell, FileError};
use crate::io::checks::{ReadTracks, TrackKind, TrackOptions, TracksError, assemble_part};
use crate::io::flight_source::FlightSource;
use crate::io::tidy_tracks::Layout;

/// The rows of one flight: their bytes and the 0-based index of the first.
#[derive(Debug, Clone)]
struct Run {
    bytes: Range<usize>,
    first_row: usize,
}

/// A plain, sorted tidy CSV, handed over one flight at a time.
pub(crate) struct CsvFlights {
    path: PathBuf,
    file: File,
    layout: Layout,
    opts: TrackOptions,
    runs: std::vec::IntoIter<Run>,
    n_runs: usize,
}

/// The lines of `text` from `start`, each with its byte range (without the `\n`).
fn lines(text: &[u8], start: usize) -> impl Iterator<Item = Range<usize>> + '_ {
    let mut pos = start;
    std::iter::from_fn(move || {
        if pos >= text.len() {
            return None;
        }
        let end = text[pos..].iter().position(|&b| b == b'\n').map_or(text.len(), |n| pos + n);
        let line = pos..end;
        pos = end + 1;
        Some(line)
    })
}

impl CsvFlights {
    /// Scan the file and find its flights; `None` if it is not in the plain
    /// sorted layout (see the module doc). Header errors are those of the
    /// whole-file reader.
    pub fn open(path: &Path, opts: &TrackOptions) -> Result<Option<CsvFlights>, TracksError> {
        let open_err = |source| TracksError::from(FileError::Open { path: path.into(), source });
        let mut file = BufReader::with_capacity(1 << 16, File::open(path).map_err(open_err)?);
        let mut buf = Vec::new();
        // One line, without its `\n`; `None` at the end or for a line that is
        // not plain text.
        let mut next_line = |buf: &mut Vec<u8>| -> Result<Option<bool>, TracksError> {
            buf.clear();
            if file.read_until(b'\n', buf).map_err(open_err)? == 0 {
                return Ok(None);
            }
            if buf.last() == Some(&b'\n') {
                buf.pop();
            }
            Ok(Some(!buf.iter().any(|&b| b == b'"' || b == b'\r') && std::str::from_utf8(buf).is_ok()))
        };
        let text = |b: &[u8]| std::str::from_utf8(b).unwrap_or_default().to_string();
        let Some(true) = next_line(&mut buf)? else { return Ok(None) };
        let mut offset = buf.len() + 1;
        let names: Vec<String> = text(&buf).split(',').map(|n| n.trim().to_string()).collect();
        let unique = names.iter().enumerate().all(|(i, n)| !n.is_empty() && !names[..i].contains(n));
        if !unique {
            return Ok(None);
        }
        let layout = Layout::new(path, &names, opts)?;
        let n_fields = names.len();
        let mut runs: Vec<(u32, Run)> = Vec::new();
        let mut row = 0usize;
        while let Some(plain) = next_line(&mut buf)? {
            let line = offset..offset + buf.len();
            offset = line.end + 1;
            if !plain || buf.is_empty() || buf.iter().filter(|&&b| b == b',').count() + 1 != n_fields {
                return Ok(None);
            }
            let flight = match layout.flight {
                Some(c) => {
                    // The line is UTF-8 (`plain`), so is its cell between two commas.
                    let cell = buf.split(|&b| b == b',').nth(c).map(|s| Cell::Str(std::str::from_utf8(s).ok()));
                    match Layout::flight(cell) {
                        Ok(f) => f,
                        // The whole-file reader names the row.
                        Err(_) => return Ok(None),
                    }
                }
                None => 1,
            };
            match runs.last_mut() {
                Some((f, run)) if *f == flight => run.bytes.end = line.end,
                Some((f, _)) if *f > flight => return Ok(None),
                _ => runs.push((flight, Run { bytes: line, first_row: row })),
            }
            row += 1;
        }
        if runs.is_empty() {
            return Ok(None);
        }
        let runs: Vec<Run> = runs.into_iter().map(|(_, r)| r).collect();
        Ok(Some(CsvFlights {
            path: path.to_path_buf(),
            n_runs: runs.len(),
            runs: runs.into_iter(),
            file: file.into_inner(),
            layout,
            opts: opts.clone(),
        }))
    }

    pub fn kind(&self) -> TrackKind {
        self.layout.kind
    }

    pub fn n_flights(&self) -> usize {
        self.n_runs
    }

    /// Read, parse, check and sort the rows of one flight.
    fn flight(&mut self, run: &Run) -> Result<ReadTracks, TracksError> {
        let open_err = |source| TracksError::from(FileError::Open { path: self.path.clone(), source });
        let mut bytes = vec![0u8; run.bytes.len()];
        self.file.seek(SeekFrom::Start(run.bytes.start as u64)).map_err(open_err)?;
        self.file.read_exact(&mut bytes).map_err(open_err)?;
        let mut raw = Vec::with_capacity(bytes.iter().filter(|&&b| b == b'\n').count() + 1);
        let mut fields: Vec<&str> = Vec::with_capacity(8);
        // Checked to be UTF-8 by `open`; checked once more here, all the
        // flight's rows at once (a line that is no longer text reads as empty).
        let whole = std::str::from_utf8(&bytes).ok();
        for (k, line) in lines(&bytes, 0).enumerate() {
            let l = match whole {
                Some(w) => &w[line],
                None => std::str::from_utf8(&bytes[line]).unwrap_or_default(),
            };
            fields.clear();
            fields.extend(l.split(','));
            raw.push(self.layout.row(&self.path, run.first_row + k, |c| Cell::Str(Some(fields[c])))?);
        }
        assemble_part(&self.path, self.layout.kind, raw, &self.opts)
    }
}

impl FlightSource for CsvFlights {
    fn path(&self) -> &Path {
        &self.path
    }

    fn next_flight(&mut self) -> Option<Result<ReadTracks, TracksError>> {
        let run = self.runs.next()?;
        Some(self.flight(&run))
    }
}
