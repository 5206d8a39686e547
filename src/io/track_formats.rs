//! The track formats, in one table ([`TRACK_READERS`]): each reader's name
//! and aliases (as `--format` and Python's `format=` spell them), how a file
//! of that format is recognised ([`detect_format`]) and how it is opened
//! flight by flight ([`open_tracks`]). A new format is a row here, its
//! reader module in `io`, and its section in `docs/formats.md`.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use crate::io::checks::{TrackOptions, TracksError};
use crate::io::dltdv::{DltdvError, SkippedPoint, looks_like_xypts, looks_like_xyzpts, read_xypts};
use crate::io::flights::{FlightReader, open_mcap_flights, read_tidy_flights};
use crate::io::mcap::{McapLogError, is_mcap};
use crate::io::trials::{TrialsDir, TrialsError, read_trials};
use crate::tracks::LaserPulse;

/// The layout of a tracks file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrackFormat {
    /// Tidy CSV or Parquet, one observation per row.
    Tidy,
    /// A DLTdv/Argus `xypts.csv`, or DLTdv's `xyzpts.csv` (3D).
    Dltdv,
    /// An MCAP log with JSON messages.
    Mcap,
    /// A campaign folder of DLTdv/Argus trials ([`crate::io::trials`]).
    Trials,
}

/// Why a tracks file could not be recognised or opened.
#[derive(Debug, thiserror::Error)]
pub enum TrackFormatError {
    #[error("{path}: cannot read: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error(transparent)]
    Tracks(#[from] TracksError),
    #[error(transparent)]
    Dltdv(#[from] DltdvError),
    #[error(transparent)]
    Mcap(#[from] McapLogError),
    #[error(transparent)]
    Trials(#[from] TrialsError),
}

/// A file's first bytes, read when a reader's test first asks for them.
pub struct Head<'a> {
    path: &'a Path,
    bytes: Option<Vec<u8>>,
}

impl Head<'_> {
    /// Up to the first 64 KiB of the file.
    fn bytes(&mut self) -> Result<&[u8], TrackFormatError> {
        if self.bytes.is_none() {
            let mut head = vec![0u8; 64 * 1024];
            let n = std::fs::File::open(self.path)
                .and_then(|mut f| f.read(&mut head))
                .map_err(|source| TrackFormatError::Read { path: self.path.into(), source })?;
            head.truncate(n);
            self.bytes = Some(head);
        }
        Ok(self.bytes.as_deref().unwrap_or_default())
    }

    /// The first line, as text.
    fn first_line(&mut self) -> Result<String, TrackFormatError> {
        let text = String::from_utf8_lossy(self.bytes()?).into_owned();
        Ok(text.lines().next().unwrap_or("").to_string())
    }

    fn extension(&self) -> Option<String> {
        self.path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase)
    }
}

/// A format's tracks, opened: flight by flight, with the pulses the file
/// carries (MCAP) and the digitised points that map to no craft marker.
pub struct OpenedTracks {
    pub flights: FlightReader,
    pub pulses: Vec<LaserPulse>,
    pub skipped_points: Vec<SkippedPoint>,
}

impl OpenedTracks {
    fn flights(flights: FlightReader) -> Self {
        OpenedTracks { flights, pulses: Vec::new(), skipped_points: Vec::new() }
    }
}

/// One track reader: its names, its test and its opener.
pub struct TrackReader {
    pub format: TrackFormat,
    /// The name `--format` takes, then its aliases.
    pub names: &'static [&'static str],
    /// What it reads, for `--help` and the docs.
    pub description: &'static str,
    /// Whether a path is of this format (a folder, the extension, the magic
    /// bytes or the header line).
    sniff: fn(&Path, &mut Head<'_>) -> Result<bool, TrackFormatError>,
    /// Open the tracks (a campaign folder comes scanned).
    open: fn(&Path, &TrackOptions, Option<&TrialsDir>) -> Result<OpenedTracks, TrackFormatError>,
}

impl TrackReader {
    /// The name `--format` takes.
    pub fn name(&self) -> &'static str {
        self.names[0]
    }
}

/// The track readers, in the order [`detect_format`] tries them (the last
/// one takes any file).
pub const TRACK_READERS: &[TrackReader] = &[
    TrackReader {
        format: TrackFormat::Trials,
        names: &["trials", "folder"],
        description: "a campaign folder: one subfolder per flight with its xypts.csv (docs/formats.md)",
        sniff: |path, _| Ok(path.is_dir()),
        open: |_, opts, trials| {
            let Some(t) = trials else { unreachable!("a campaign folder is scanned before it is opened") };
            let read = read_trials(t, opts)?;
            Ok(OpenedTracks {
                skipped_points: read.skipped,
                ..OpenedTracks::flights(FlightReader::from_read(read.read))
            })
        },
    },
    TrackReader {
        format: TrackFormat::Mcap,
        names: &["mcap"],
        description: "an MCAP log with JSON messages",
        sniff: |_, head| Ok(head.extension().as_deref() == Some("mcap") || is_mcap(head.bytes()?)),
        open: |path, opts, _| {
            let (flights, pulses) = open_mcap_flights(path, opts)?;
            Ok(OpenedTracks { pulses, ..OpenedTracks::flights(flights) })
        },
    },
    TrackReader {
        format: TrackFormat::Dltdv,
        names: &["dltdv", "argus", "xypts"],
        description: "a DLTdv/Argus xypts.csv, or DLTdv's xyzpts.csv (needs the frame rate)",
        sniff: |_, head| {
            if matches!(head.extension().as_deref(), Some("parquet" | "pq")) {
                return Ok(false);
            }
            let first = head.first_line()?;
            Ok(looks_like_xypts(&first) || looks_like_xyzpts(&first))
        },
        open: |path, opts, _| {
            let read = read_xypts(path, opts)?;
            Ok(OpenedTracks {
                skipped_points: read.skipped,
                ..OpenedTracks::flights(FlightReader::from_read(read.read))
            })
        },
    },
    TrackReader {
        format: TrackFormat::Tidy,
        names: &["tidy", "csv", "parquet"],
        description: "tidy CSV or Parquet, one observation per row",
        sniff: |_, _| Ok(true),
        open: |path, opts, _| Ok(OpenedTracks::flights(read_tidy_flights(path, opts)?)),
    },
];

impl TrackFormat {
    /// This format's row of [`TRACK_READERS`].
    pub fn reader(self) -> &'static TrackReader {
        TRACK_READERS.iter().find(|r| r.format == self).expect("every format has a reader")
    }

    /// Whether the rows carry no time and take the DLTdv time base (row N at (N − 1)/fps + t0).
    pub fn has_dltdv_time_base(self) -> bool {
        matches!(self, TrackFormat::Dltdv | TrackFormat::Trials)
    }

    /// The format's name, as `--format` spells it.
    pub fn name(self) -> &'static str {
        self.reader().name()
    }

    /// Every format's name, as an error lists them ("tidy, dltdv, mcap or trials").
    pub fn names() -> String {
        let mut names: Vec<&str> = TRACK_READERS.iter().map(TrackReader::name).collect();
        let last = names.pop().unwrap_or_default();
        if names.is_empty() { last.to_string() } else { format!("{} or {last}", names.join(", ")) }
    }
}

impl FromStr for TrackFormat {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let s = s.to_ascii_lowercase();
        TRACK_READERS
            .iter()
            .find(|r| r.names.contains(&s.as_str()))
            .map(|r| r.format)
            .ok_or_else(|| format!("unknown tracks format {s:?}; expected {}", TrackFormat::names()))
    }
}

/// The format of `path`: the first reader of [`TRACK_READERS`] whose test
/// takes it (a folder, the extension, the magic bytes, the header line).
pub fn detect_format(path: &Path) -> Result<TrackFormat, TrackFormatError> {
    let mut head = Head { path, bytes: None };
    for r in TRACK_READERS {
        if (r.sniff)(path, &mut head)? {
            return Ok(r.format);
        }
    }
    unreachable!("the last reader takes any file")
}

/// Open `path` as `format`; `trials` is the scanned campaign folder of a
/// [`TrackFormat::Trials`] path.
pub fn open_tracks(
    path: &Path,
    format: TrackFormat,
    opts: &TrackOptions,
    trials: Option<&TrialsDir>,
) -> Result<OpenedTracks, TrackFormatError> {
    (format.reader().open)(path, opts, trials)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back_to_their_format() {
        for r in TRACK_READERS {
            for n in r.names {
                assert_eq!(n.parse::<TrackFormat>(), Ok(r.format));
                assert_eq!(n.to_uppercase().parse::<TrackFormat>(), Ok(r.format));
            }
            assert_eq!(r.format.name(), r.names[0]);
        }
        assert_eq!(TrackFormat::names(), "trials, mcap, dltdv or tidy");
        let e = "xls".parse::<TrackFormat>().unwrap_err();
        assert!(e.contains("\"xls\"") && e.contains("trials, mcap, dltdv or tidy"), "{e}");
    }

    #[test]
    fn detection_by_folder_extension_magic_and_header() {
        let d = tempfile::tempdir().unwrap();
        let write = |name: &str, bytes: &[u8]| {
            let p = d.path().join(name);
            std::fs::write(&p, bytes).unwrap();
            p
        };
        assert_eq!(detect_format(d.path()).unwrap(), TrackFormat::Trials);
        assert_eq!(detect_format(&write("a.mcap", b"")).unwrap(), TrackFormat::Mcap);
        assert_eq!(detect_format(&write("a.bin", b"\x89MCAP0\r\n rest")).unwrap(), TrackFormat::Mcap);
        assert_eq!(detect_format(&write("a.parquet", b"PAR1")).unwrap(), TrackFormat::Tidy);
        assert_eq!(detect_format(&write("b.csv", b"pt1_cam1_X,pt1_cam1_Y\n1,2\n")).unwrap(), TrackFormat::Dltdv);
        assert_eq!(
            detect_format(&write("c.csv", b"flight,frame,t_s,camera,marker,u_px,v_px\n")).unwrap(),
            TrackFormat::Tidy
        );
        let e = detect_format(&d.path().join("missing.csv")).unwrap_err().to_string();
        assert!(e.contains("missing.csv") && e.contains("cannot read"), "{e}");
    }
}
