//! An experiment's inputs, found and read together: tracks, craft, DLT
//! calibration, laser pulses and the lab frame (`lab.json`: beam axis,
//! optionally gravity; see `docs/formats.md`).
//!
//! Sidecar discovery: when the tracks file sits in a folder with
//! `craft.json`, `dlt.csv`, `laser.csv` and `lab.json`, those are used without being
//! named; a path given explicitly overrides its sidecar, and
//! a fixed repetition rate and energy override `laser.csv`. An MCAP log may carry its own
//! pulses (`/laser/pulses`), used unless a laser log is named.
//! [`load_experiment`] is the one call that the `ingest` subcommand and the
//! end-to-end job make.
//!
//! A campaign folder ([`crate::io::trials`]) is opened the same way: its
//! sidecars are in the folder itself, its tracks are the trials'
//! `*xypts.csv`, and its laser log names the trials by folder name.
//! The craft's `points` map (point → marker) applies to every format,
//! under the marker map given explicitly.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::camera::Rig;
use crate::craft::Craft;
use crate::io::checks::{ReadTracks, TrackKind, TrackOptions, TracksError};
use crate::io::dltdv::{DltdvError, SkippedPoint, read_dlt};
use crate::io::flights::FlightReader;
use crate::io::json::{JsonError, read_craft};
use crate::io::lab_json::{LabJsonError, read_lab};
use crate::io::laser::{FlightLabels, LaserError, read_laser, read_laser_labelled};
use crate::io::mcap::McapLogError;
use crate::io::track_formats::{OpenedTracks, TrackFormat, TrackFormatError, detect_format, open_tracks};
use crate::io::trials::{TrialsDir, TrialsError, scan};
use crate::lab::LabFile;
use crate::tracks::LaserSource;

/// Sidecar file names looked for beside the tracks.
pub const CRAFT_SIDECAR: &str = "craft.json";
pub const DLT_SIDECAR: &str = "dlt.csv";
pub const LASER_SIDECAR: &str = "laser.csv";
pub const LAB_SIDECAR: &str = "lab.json";
/// The lens profiles beside the tracks (`cameras.json`, docs/formats.md).
pub const CAMERAS_SIDECAR: &str = "cameras.json";

/// The track formats, as the errors about a missing tracks file list them.
const TRACK_FORMATS: &str = "tidy CSV/Parquet, DLTdv/Argus xypts.csv or MCAP";

/// Why an experiment could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum SidecarError {
    #[error("{path}: cannot read: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{tracks}: no such file: expected a tracks file ({TRACK_FORMATS})")]
    NoTracks { tracks: PathBuf },
    #[error("{tracks}: no craft: name a craft file, or put {CRAFT_SIDECAR} beside the tracks")]
    NoCraft { tracks: PathBuf },
    #[error("{tracks}: 2D tracks need a DLT calibration: name a DLT file, or put {DLT_SIDECAR} beside the tracks")]
    NoDlt { tracks: PathBuf },
    #[error(
        "{tracks}: no laser pulses: name a laser log, put {LASER_SIDECAR} beside the tracks, or give a repetition rate and a pulse energy"
    )]
    NoLaser { tracks: PathBuf },
    #[error("{setting}: expected a finite positive number, found {value}")]
    BadLaserSetting { setting: &'static str, value: f64 },
    #[error(transparent)]
    Lab(Box<LabJsonError>),
    #[error(transparent)]
    Craft(Box<JsonError>),
    #[error(transparent)]
    Dltdv(Box<DltdvError>),
    #[error(transparent)]
    Tracks(Box<TracksError>),
    #[error(transparent)]
    Laser(Box<LaserError>),
    #[error(transparent)]
    Mcap(Box<McapLogError>),
    #[error(transparent)]
    Trials(Box<TrialsError>),
    #[error("{path}: a folder is read as a campaign folder of trials, not as {format} tracks")]
    FolderFormat { path: PathBuf, format: &'static str },
}

impl From<TrialsError> for SidecarError {
    fn from(e: TrialsError) -> Self {
        SidecarError::Trials(Box::new(e))
    }
}

impl From<LabJsonError> for SidecarError {
    fn from(e: LabJsonError) -> Self {
        SidecarError::Lab(Box::new(e))
    }
}

impl From<JsonError> for SidecarError {
    fn from(e: JsonError) -> Self {
        SidecarError::Craft(Box::new(e))
    }
}

impl From<DltdvError> for SidecarError {
    fn from(e: DltdvError) -> Self {
        SidecarError::Dltdv(Box::new(e))
    }
}

impl From<TracksError> for SidecarError {
    fn from(e: TracksError) -> Self {
        SidecarError::Tracks(Box::new(e))
    }
}

impl From<LaserError> for SidecarError {
    fn from(e: LaserError) -> Self {
        SidecarError::Laser(Box::new(e))
    }
}

impl From<TrackFormatError> for SidecarError {
    fn from(e: TrackFormatError) -> Self {
        match e {
            TrackFormatError::Read { path, source } => SidecarError::Read { path, source },
            TrackFormatError::Tracks(e) => e.into(),
            TrackFormatError::Dltdv(e) => e.into(),
            TrackFormatError::Mcap(e) => e.into(),
            TrackFormatError::Trials(e) => e.into(),
        }
    }
}

impl From<McapLogError> for SidecarError {
    fn from(e: McapLogError) -> Self {
        SidecarError::Mcap(Box::new(e))
    }
}

/// A laser without a log: pulses at a fixed rate and energy, phase unknown.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedLaser {
    pub rep_rate_hz: f64,
    pub energy_j: f64,
}

/// What to load: the tracks and whatever was given explicitly.
#[derive(Debug, Clone, Default)]
pub struct ExperimentSpec {
    pub tracks: PathBuf,
    /// `None`: from the extension, magic bytes or header.
    pub format: Option<TrackFormat>,
    pub craft: Option<PathBuf>,
    pub dlt: Option<PathBuf>,
    pub laser: Option<PathBuf>,
    /// Instead of a laser log.
    pub fixed_laser: Option<FixedLaser>,
    pub fps: Option<f64>,
    /// Point → craft-marker renames.
    pub marker_map: BTreeMap<String, String>,
    /// The lab frame file (default: `lab.json` beside the tracks, if any).
    pub lab: Option<PathBuf>,
}

/// Sidecars present beside a tracks file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Sidecars {
    pub craft: Option<PathBuf>,
    pub dlt: Option<PathBuf>,
    pub laser: Option<PathBuf>,
    pub lab: Option<PathBuf>,
}

/// Look for `craft.json`, `dlt.csv`, `laser.csv` and `lab.json` in the tracks' folder.
pub fn discover_sidecars(tracks: &Path) -> Sidecars {
    Sidecars {
        craft: beside(tracks, CRAFT_SIDECAR),
        dlt: beside(tracks, DLT_SIDECAR),
        laser: beside(tracks, LASER_SIDECAR),
        lab: beside(tracks, LAB_SIDECAR),
    }
}

/// The file `name` in the tracks' folder (`.` for a bare file name; a
/// campaign folder's own files for a folder), if it exists and is not the
/// tracks file itself.
pub fn beside(tracks: &Path, name: &str) -> Option<PathBuf> {
    let dir = match tracks.parent() {
        _ if tracks.is_dir() => tracks,
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let p = dir.join(name);
    (p.is_file() && !same_file(&p, tracks)).then_some(p)
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// The files an experiment was read from.
#[derive(Debug, Clone, PartialEq)]
pub struct ExperimentPaths {
    pub tracks: PathBuf,
    pub craft: PathBuf,
    pub dlt: Option<PathBuf>,
    /// The laser log, if the pulses came from one (not from the MCAP).
    pub laser: Option<PathBuf>,
    /// The lab frame file, if one was read.
    pub lab: Option<PathBuf>,
    /// A campaign folder's trial files (tracks, offsets), in flight order; empty otherwise.
    pub trials: Vec<PathBuf>,
}

impl ExperimentPaths {
    /// Every input file, for [`crate::io::ensure_not_input`].
    pub fn inputs(&self) -> Vec<&Path> {
        let mut v = vec![self.tracks.as_path(), self.craft.as_path()];
        v.extend(self.dlt.as_deref());
        v.extend(self.laser.as_deref());
        v.extend(self.lab.as_deref());
        v.extend(self.trials.iter().map(PathBuf::as_path));
        v
    }
}

/// Everything an ingest needs, read and checked.
#[derive(Debug, Clone, PartialEq)]
pub struct Experiment {
    pub format: TrackFormat,
    pub tracks: ReadTracks,
    pub craft: Craft,
    /// The calibration; `None` only for 3D tracks without a DLT file.
    pub rig: Option<Rig>,
    /// Logged pulses (a laser log or the MCAP's), or a rate and an energy.
    pub laser: LaserSource,
    /// The lab frame from `lab.json` (empty without one).
    pub lab: LabFile,
    pub paths: ExperimentPaths,
    /// Flight number → label (a campaign folder's trial names; empty otherwise).
    pub flight_labels: BTreeMap<u32, String>,
    /// Digitised points left out because they map to no craft marker.
    pub skipped_points: Vec<SkippedPoint>,
}

fn positive(setting: &'static str, value: f64) -> Result<f64, SidecarError> {
    if value.is_finite() && value > 0.0 { Ok(value) } else { Err(SidecarError::BadLaserSetting { setting, value }) }
}

/// Find the sidecars, read craft, calibration, tracks and laser, and check
/// them against each other (markers against the craft, cameras against the
/// DLT file).
pub fn load_experiment(spec: &ExperimentSpec) -> Result<Experiment, SidecarError> {
    let e = open_experiment(spec)?;
    Ok(Experiment {
        format: e.format,
        tracks: e.flights.read_all()?,
        craft: e.craft,
        rig: e.rig,
        laser: e.laser,
        lab: e.lab,
        paths: e.paths,
        flight_labels: e.flight_labels,
        skipped_points: e.skipped_points,
    })
}

/// An experiment whose tracks are handed over flight by flight
/// ([`crate::io::flights`]): everything else read and checked.
pub struct ExperimentFlights {
    pub format: TrackFormat,
    pub flights: FlightReader,
    pub craft: Craft,
    /// The calibration; `None` only for 3D tracks without a DLT file.
    pub rig: Option<Rig>,
    /// Logged pulses (a laser log or the MCAP's), or a rate and an energy.
    pub laser: LaserSource,
    /// The lab frame from `lab.json` (empty without one).
    pub lab: LabFile,
    pub paths: ExperimentPaths,
    /// Flight number → label (a campaign folder's trial names; empty otherwise).
    pub flight_labels: BTreeMap<u32, String>,
    /// Digitised points left out because they map to no craft marker.
    pub skipped_points: Vec<SkippedPoint>,
}

/// [`load_experiment`], with the tracks opened flight by flight instead of
/// read: tidy CSV is then streamed (one flight in memory at a time), the
/// other formats are read whole and split.
pub fn open_experiment(spec: &ExperimentSpec) -> Result<ExperimentFlights, SidecarError> {
    let tracks_path = spec.tracks.clone();
    check_tracks_file(&tracks_path)?;
    let format = match spec.format {
        Some(f) if tracks_path.is_dir() && f != TrackFormat::Trials => {
            return Err(SidecarError::FolderFormat { path: tracks_path, format: f.name() });
        }
        Some(f) => f,
        None => detect_format(&tracks_path)?,
    };
    let trials = if format == TrackFormat::Trials { Some(scan(&tracks_path)?) } else { None };
    let side = discover_sidecars(&tracks_path);
    let craft_path =
        spec.craft.clone().or(side.craft).ok_or_else(|| SidecarError::NoCraft { tracks: tracks_path.clone() })?;
    let craft = read_craft(&craft_path)?;
    let dlt_path = spec.dlt.clone().or(side.dlt).or_else(|| trials.as_ref().and_then(|t| t.dlt.clone()));
    let rig = dlt_path.as_deref().map(read_dlt).transpose()?;
    let mut marker_map = craft.points.clone();
    marker_map.extend(spec.marker_map.clone());
    let opts = TrackOptions {
        fps: spec.fps,
        markers: Some(craft.markers_m.keys().cloned().collect()),
        n_cameras: rig.as_ref().map(|r| r.cameras.len()),
        dlt_path: dlt_path.clone(),
        marker_map,
    };
    let OpenedTracks { flights, pulses: mcap_pulses, skipped_points } =
        open_tracks(&tracks_path, format, &opts, trials.as_ref())?;
    if flights.kind() == TrackKind::Image && rig.is_none() {
        return Err(SidecarError::NoDlt { tracks: tracks_path });
    }
    let read_log = |p: &Path| match &trials {
        Some(t) => read_laser_trials(p, t),
        None => read_laser(p),
    };
    let (laser, laser_path) = if let Some(p) = &spec.laser {
        (LaserSource::Log(read_log(p)?), Some(p.clone()))
    } else if let Some(f) = spec.fixed_laser {
        let rep_rate_hz = positive("laser repetition rate (Hz)", f.rep_rate_hz)?;
        (LaserSource::RepRate { rep_rate_hz, energy_j: positive("pulse energy (J)", f.energy_j)? }, None)
    } else if !mcap_pulses.is_empty() {
        (LaserSource::Log(mcap_pulses), None)
    } else if let Some(p) = side.laser {
        (LaserSource::Log(read_log(&p)?), Some(p))
    } else {
        return Err(SidecarError::NoLaser { tracks: tracks_path });
    };
    let lab_path = spec.lab.clone().or(side.lab);
    let lab = lab_path.as_deref().map(read_lab).transpose()?.unwrap_or_default();
    Ok(ExperimentFlights {
        format,
        flights,
        craft,
        rig,
        laser,
        lab,
        paths: ExperimentPaths {
            tracks: tracks_path,
            craft: craft_path,
            dlt: dlt_path,
            laser: laser_path,
            lab: lab_path,
            trials: trials
                .as_ref()
                .map(|t| {
                    t.trials.iter().flat_map(|t| std::iter::once(t.tracks.clone()).chain(t.offsets.clone())).collect()
                })
                .unwrap_or_default(),
        },
        flight_labels: trials.as_ref().map(TrialsDir::labels).unwrap_or_default(),
        skipped_points,
    })
}

/// The tracks path exists: a file, or a folder read as a campaign folder of
/// trials (the first thing checked, so that a mistyped tracks path is not
/// reported as a missing sidecar).
fn check_tracks_file(tracks: &Path) -> Result<(), SidecarError> {
    match std::fs::metadata(tracks) {
        Ok(_) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Err(SidecarError::NoTracks { tracks: tracks.into() }),
        Err(source) => Err(SidecarError::Read { path: tracks.into(), source }),
    }
}

/// A campaign folder's laser log: its `flight` cells are trial names.
fn read_laser_trials(path: &Path, trials: &TrialsDir) -> Result<Vec<crate::tracks::LaserPulse>, LaserError> {
    let number = |label: &str| trials.flight_of(label);
    read_laser_labelled(path, &FlightLabels { number: &number, known: trials.label_list() })
}
