//! Tracks handed over flight by flight, in ascending flight order: what the
//! ingest consumes (`ingest::Ingest::add_flight`) so that only one flight's
//! observations are in memory at a time.
//!
//! - **Tidy CSV** is read flight by flight ([`crate::io::csv_flights`]) when the
//!   file is sorted by flight (each flight's rows together, the flights in
//!   ascending order, any order within a flight) and in the plain layout
//!   (no quoted fields, every row with the header's number of fields). A
//!   file that is not (unsorted, quoted, ragged, not UTF-8) is read whole
//!   and then split by flight: the same result and the same errors, with
//!   the memory of the whole file.
//! - **Parquet** is read flight by flight ([`crate::io::parquet_flights`])
//!   when it is sorted by flight (the same rule); otherwise read whole.
//! - **MCAP** is read flight by flight ([`crate::io::mcap_flights`]) when
//!   its marker messages are sorted by flight in file order and every
//!   message is good; otherwise read whole ([`open_mcap_flights`]).
//! - **DLTdv/Argus `xypts.csv`** is read whole and then split
//!   by flight; see `docs/formats.md`.
//!
//! The checks of [`crate::io::checks`] apply within each flight; every check
//! is per flight, so the result is the same as reading the whole file, but
//! when a file has several errors in different flights the first flight's is
//! the one reported.

use std::path::Path;

use crate::io::checks::{ReadTracks, TrackKind, TrackOptions, TracksError};
use crate::io::csv_flights::CsvFlights;
use crate::io::flight_source::{Counted, FlightSource};
use crate::io::mcap::{McapLogError, read_mcap};
use crate::io::mcap_flights::McapFlights;
use crate::io::parquet_flights::ParquetFlights;
use crate::io::table_file::TableFormat;
use crate::io::tidy_tracks::read_tidy;
use crate::tracks::{LaserPulse, Tracks};

/// A source of one flight's tracks at a time.
pub struct FlightReader {
    kind: TrackKind,
    n_flights: Option<usize>,
    inner: Inner,
    n_rows: usize,
    n_missing: usize,
}

enum Inner {
    Stream(Counted),
    Whole(std::vec::IntoIter<Tracks>),
}

impl FlightReader {
    /// A whole file's tracks, split by flight.
    pub fn from_read(read: ReadTracks) -> FlightReader {
        let kind = match read.tracks {
            Tracks::Image(_) => TrackKind::Image,
            Tracks::Lab(_) => TrackKind::Lab,
        };
        let flights = split_by_flight(read.tracks);
        FlightReader {
            kind,
            n_flights: Some(flights.len()),
            inner: Inner::Whole(flights.into_iter()),
            n_rows: read.n_rows,
            n_missing: read.n_missing,
        }
    }

    /// 2D or 3D tracks.
    pub fn kind(&self) -> TrackKind {
        self.kind
    }

    /// The number of flights, where known before reading them.
    pub fn n_flights(&self) -> Option<usize> {
        self.n_flights
    }

    /// Observations read so far, including the missing ones.
    pub fn n_rows(&self) -> usize {
        match &self.inner {
            Inner::Stream(c) => c.n_rows,
            Inner::Whole(_) => self.n_rows,
        }
    }

    /// Observations dropped so far because a coordinate was NaN or empty.
    pub fn n_missing(&self) -> usize {
        match &self.inner {
            Inner::Stream(c) => c.n_missing,
            Inner::Whole(_) => self.n_missing,
        }
    }

    /// Whether the file is read flight by flight (else it was read whole).
    pub fn is_streaming(&self) -> bool {
        matches!(self.inner, Inner::Stream(_))
    }

    /// Every flight, concatenated: the whole file's tracks as
    /// [`read_tidy`] and the other readers return them.
    pub fn read_all(mut self) -> Result<ReadTracks, TracksError> {
        let mut all: Option<Tracks> = None;
        for t in self.by_ref() {
            let t = t?;
            match (&mut all, t) {
                (None, t) => all = Some(t),
                (Some(Tracks::Image(a)), Tracks::Image(b)) => a.extend(b),
                (Some(Tracks::Lab(a)), Tracks::Lab(b)) => a.extend(b),
                // One kind per file, from its header.
                (Some(_), _) => unreachable!("a file's flights are all 2D or all 3D"),
            }
        }
        let tracks = all.unwrap_or(match self.kind {
            TrackKind::Image => Tracks::Image(Vec::new()),
            TrackKind::Lab => Tracks::Lab(Vec::new()),
        });
        Ok(ReadTracks { tracks, n_rows: self.n_rows(), n_missing: self.n_missing() })
    }
}

impl Iterator for FlightReader {
    /// One flight's observations, sorted by frame, camera and marker.
    type Item = Result<Tracks, TracksError>;

    fn next(&mut self) -> Option<Self::Item> {
        match &mut self.inner {
            Inner::Stream(c) => c.next(),
            Inner::Whole(it) => it.next().map(Ok),
        }
    }
}

impl FlightReader {
    fn streamed(kind: TrackKind, n_flights: usize, source: Box<dyn FlightSource>) -> FlightReader {
        FlightReader {
            kind,
            n_flights: Some(n_flights),
            inner: Inner::Stream(Counted::new(source)),
            n_rows: 0,
            n_missing: 0,
        }
    }
}

/// Open an MCAP log flight by flight where it can be (see the module doc),
/// else read it whole; with its pulses.
pub fn open_mcap_flights(path: &Path, opts: &TrackOptions) -> Result<(FlightReader, Vec<LaserPulse>), McapLogError> {
    if let Some((m, pulses)) = McapFlights::open(path, opts) {
        return Ok((FlightReader::streamed(m.kind(), m.n_flights(), Box::new(m)), pulses));
    }
    let log = read_mcap(path, opts)?;
    Ok((FlightReader::from_read(log.tracks), log.pulses))
}

/// Open a tidy tracks file flight by flight: CSV and Parquet streamed where
/// they can be (see the module doc), else read whole.
pub fn read_tidy_flights(path: &Path, opts: &TrackOptions) -> Result<FlightReader, TracksError> {
    if TableFormat::from_path(path) == TableFormat::Parquet {
        if let Some(p) = ParquetFlights::open(path, opts) {
            return Ok(FlightReader::streamed(p.kind(), p.n_flights(), Box::new(p)));
        }
    } else if let Some(c) = CsvFlights::open(path, opts)? {
        return Ok(FlightReader::streamed(c.kind(), c.n_flights(), Box::new(c)));
    }
    Ok(FlightReader::from_read(read_tidy(path, opts)?))
}

/// Split sorted tracks (by flight first) into one [`Tracks`] per flight.
fn split_by_flight(tracks: Tracks) -> Vec<Tracks> {
    fn split<T>(obs: Vec<T>, flight: impl Fn(&T) -> u32, wrap: impl Fn(Vec<T>) -> Tracks) -> Vec<Tracks> {
        let mut out = Vec::new();
        let mut cur: Vec<T> = Vec::new();
        for o in obs {
            if cur.last().is_some_and(|l| flight(l) != flight(&o)) {
                out.push(wrap(std::mem::take(&mut cur)));
            }
            cur.push(o);
        }
        if !cur.is_empty() {
            out.push(wrap(cur));
        }
        out
    }
    match tracks {
        Tracks::Image(o) => split(o, |x| x.flight, Tracks::Image),
        Tracks::Lab(o) => split(o, |x| x.flight, Tracks::Lab),
    }
}
