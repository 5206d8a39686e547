//! MCAP logs read flight by flight (for [`crate::io::flights`]).
//!
//! Two passes over the file, each record by record (one chunk in memory at
//! a time; the file is read, not mapped): the first checks every message
//! as the whole-file reader ([`crate::io::mcap`]) does, keeps the pulses
//! (few) and notes the flight of each marker message in file order; the
//! second hands over one flight's marker messages at a time, sorted by log
//! time (ties by sequence number, then content) and checked like the whole
//! file. Only a file whose marker messages are sorted by flight in file
//! order (each flight's messages together, the flights ascending; any order
//! within a flight), with no bad message, is read this way; any other file
//! is read whole (the same result, with the memory of the whole file). An
//! error found in the second pass (a check within a flight) is the
//! whole-file reader's error, read again.

use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use crate::io::cells::guarded;
use crate::io::checks::{ReadTracks, TrackKind, TrackOptions, TracksError, assemble_part};
use crate::io::flight_source::FlightSource;
use crate::io::mcap::{
    McapLogError, Msg, Scanner, TOPIC_MARKERS, marker_obs, pulse, read_mcap, sort_msgs, sort_pulses,
};
use crate::tracks::LaserPulse;

/// A flight-sorted MCAP log, its marker messages handed over one flight at a time.
pub(crate) struct McapFlights {
    path: PathBuf,
    opts: TrackOptions,
    kind: TrackKind,
    scanner: Scanner<BufReader<File>>,
    /// The first marker message of the next flight, read ahead.
    ahead: Option<(u32, Msg)>,
    n_flights: usize,
}

/// The flight number of a marker message (checked by the first pass).
fn flight_of(m: &Msg) -> u32 {
    #[derive(serde::Deserialize)]
    struct Flight {
        #[serde(default = "one")]
        flight: u32,
    }
    fn one() -> u32 {
        1
    }
    serde_json::from_slice::<Flight>(&m.data).map_or(0, |f| f.flight)
}

fn scanner(path: &Path) -> Option<Scanner<BufReader<File>>> {
    let file = File::open(path).ok()?;
    let len = usize::try_from(file.metadata().ok()?.len()).ok()?;
    Some(Scanner::new(BufReader::with_capacity(1 << 16, file), len))
}

impl McapFlights {
    /// The first pass; `None` (read the file whole) for a file that is not
    /// sorted by flight or has any error. Also the log's pulses.
    pub fn open(path: &Path, opts: &TrackOptions) -> Option<(McapFlights, Vec<LaserPulse>)> {
        let mut scan = scanner(path)?;
        let mut kind = None;
        let mut pulse_msgs = Vec::new();
        let mut flights: Vec<u32> = Vec::new();
        let mut n_marker = 0usize;
        let ok = guarded(|| {
            while let Some(m) = scan.next_msg(path)? {
                if m.topic == TOPIC_MARKERS {
                    n_marker += 1;
                    let flight = marker_obs(path, n_marker, &m, &mut kind).map_err(|e| e.to_string())?.flight;
                    match flights.last() {
                        Some(&f) if f == flight => {}
                        Some(&f) if f > flight => return Err("not sorted by flight".into()),
                        _ => flights.push(flight),
                    }
                } else {
                    pulse_msgs.push(m);
                }
            }
            Ok(())
        });
        if ok.is_err() || scan.encoding_error.is_some() {
            return None;
        }
        let kind = kind?;
        sort_msgs(&mut pulse_msgs);
        let mut pulses = Vec::with_capacity(pulse_msgs.len());
        for (i, m) in pulse_msgs.iter().enumerate() {
            pulses.push(pulse(path, i + 1, m).ok()?);
        }
        sort_pulses(&mut pulses);
        let reader = McapFlights {
            path: path.to_path_buf(),
            opts: opts.clone(),
            kind,
            scanner: scanner(path)?,
            ahead: None,
            n_flights: flights.len(),
        };
        Some((reader, pulses))
    }

    pub fn kind(&self) -> TrackKind {
        self.kind
    }

    pub fn n_flights(&self) -> usize {
        self.n_flights
    }

    /// The next flight's marker messages, in file order (empty at the end).
    fn next_flight(&mut self) -> Result<Vec<Msg>, String> {
        let mut msgs = Vec::new();
        let mut flight = None;
        if let Some((f, m)) = self.ahead.take() {
            flight = Some(f);
            msgs.push(m);
        }
        while let Some(m) = self.scanner.next_msg(&self.path)? {
            if m.topic != TOPIC_MARKERS {
                continue;
            }
            let f = flight_of(&m);
            if *flight.get_or_insert(f) != f {
                self.ahead = Some((f, m));
                break;
            }
            msgs.push(m);
        }
        Ok(msgs)
    }

    /// Read, check and sort the observations of the next flight.
    fn flight(&mut self) -> Result<Option<ReadTracks>, TracksError> {
        let mut msgs = guarded(|| self.next_flight()).map_err(|_| self.whole_error())?;
        if msgs.is_empty() {
            return Ok(None);
        }
        sort_msgs(&mut msgs);
        let mut kind = Some(self.kind);
        let mut raw = Vec::with_capacity(msgs.len());
        for (i, m) in msgs.iter().enumerate() {
            raw.push(marker_obs(&self.path, i + 1, m, &mut kind).map_err(|_| self.whole_error())?);
        }
        drop(msgs);
        assemble_part(&self.path, self.kind, raw, &self.opts).map(Some).map_err(|_| self.whole_error())
    }

    /// The error of the whole-file reader (which numbers the messages over
    /// the whole log), for an error found in one flight.
    fn whole_error(&self) -> TracksError {
        match read_mcap(&self.path, &self.opts) {
            Err(McapLogError::Tracks(e)) => *e,
            // Not reached for a file the first pass accepted.
            _ => TracksError::Empty { path: self.path.clone() },
        }
    }
}

impl FlightSource for McapFlights {
    fn path(&self) -> &Path {
        &self.path
    }

    fn next_flight(&mut self) -> Option<Result<ReadTracks, TracksError>> {
        self.flight().transpose()
    }
}
