//! The checks and conversions shared by every track reader (tidy CSV/Parquet,
//! DLTdv/Argus, MCAP): frame/time from the frame rate, marker renames,
//! unknown markers, cameras the DLT file lacks, duplicated observations and
//! time going backwards, each an error naming the file, the row and the
//! field. Rows are numbered from 1 over the data rows (the header is not a
//! row; CSV row N is line N + 1).

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

use crate::io::cells::{FileError, Location};
use crate::tracks::{Observation2d, Observation3d, Tracks};

/// The columns of a 2D tidy tracks file.
pub const HEADER_2D: &str = "flight,frame,t_s,camera,marker,u_px,v_px";
/// The columns of a 3D tidy tracks file.
pub const HEADER_3D: &str = "flight,frame,t_s,marker,x_m,y_m,z_m";

/// 2D (image) or 3D (lab) tracks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrackKind {
    Image,
    Lab,
}

impl TrackKind {
    pub(crate) fn header(self) -> &'static str {
        match self {
            TrackKind::Image => HEADER_2D,
            TrackKind::Lab => HEADER_3D,
        }
    }
}

/// Why a tracks file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum TracksError {
    #[error(transparent)]
    File(#[from] FileError),
    #[error("{path}: header {found:?} is neither 2D tracks ({HEADER_2D}) nor 3D tracks ({HEADER_3D})")]
    UnknownLayout { path: PathBuf, found: String },
    #[error("{path}: missing column {column:?}; {kind} tracks need {expected}")]
    MissingColumn { path: PathBuf, column: String, kind: &'static str, expected: String },
    #[error("{path}: no {column:?} column and no frame rate: give --fps, or add the column")]
    NeedFps { path: PathBuf, column: &'static str },
    #[error("--fps: expected a finite positive frame rate in Hz, found {value}")]
    BadFps { value: f64 },
    #[error("{path}: {at}, field {field:?}: expected {expected}, found {found:?}")]
    Cell { path: PathBuf, at: Location, field: String, expected: &'static str, found: String },
    #[error("{path}: {at}, field \"marker\": unknown marker {marker:?}; the craft has {known}")]
    UnknownMarker { path: PathBuf, at: Location, marker: String, known: String },
    #[error(
        "{path}: {at}, field \"camera\": camera {camera} is not in the DLT file{dlt}, which has cameras 1..{n_cameras}"
    )]
    UnknownCamera { path: PathBuf, at: Location, camera: u32, n_cameras: usize, dlt: String },
    #[error(
        "{path}: {at}, field \"t_s\": time goes backwards in flight {flight}{}: frame {frame} has t_s = {t_s}, \
         but the earlier frame {prev_frame} ({prev_at}) has t_s = {prev_t_s}; expected t_s to increase with frame",
        camera_label(*camera)
    )]
    TimeBackwards {
        path: PathBuf,
        at: Location,
        flight: u32,
        camera: Option<u32>,
        frame: i64,
        t_s: f64,
        prev_at: Location,
        prev_frame: i64,
        prev_t_s: f64,
    },
    #[error(
        "{path}: {at}, field \"t_s\": frame {frame} of flight {flight}{} has t_s = {t_s}, but {first_at} gave \
         the same frame t_s = {first_t_s}; expected one time per frame",
        camera_label(*camera)
    )]
    InconsistentTime {
        path: PathBuf,
        at: Location,
        flight: u32,
        camera: Option<u32>,
        frame: i64,
        t_s: f64,
        first_at: Location,
        first_t_s: f64,
    },
    #[error(
        "{path}: {at}: duplicated observation of marker {marker:?} in flight {flight}, frame {frame}{}; \
         first seen at {first_at}; expected one observation per frame, camera and marker",
        camera_label(*camera)
    )]
    Duplicate {
        path: PathBuf,
        at: Location,
        first_at: Location,
        flight: u32,
        frame: i64,
        camera: Option<u32>,
        marker: String,
    },
    #[error("{path}: no observations")]
    Empty { path: PathBuf },
    #[error("--marker-map: {message}; expected POINT=MARKER[,POINT=MARKER...], e.g. pt1=A1,pt2=A2")]
    MarkerMap { message: String },
}

/// What a reader needs to know beyond the file itself.
#[derive(Debug, Clone, Default)]
pub struct TrackOptions {
    /// Frame rate in Hz, to derive a missing `frame` or `t_s` column.
    pub fps: Option<f64>,
    /// The craft's marker names; any other marker is an error.
    pub markers: Option<BTreeSet<String>>,
    /// The number of cameras in the DLT file; a higher camera number is an error.
    pub n_cameras: Option<usize>,
    /// The DLT file, named in camera errors.
    pub dlt_path: Option<PathBuf>,
    /// Renames applied to marker names before any check (point → craft marker).
    pub marker_map: BTreeMap<String, String>,
}

/// Tracks as read, with counts for the report.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadTracks {
    /// The observations, sorted by flight, frame, camera and marker.
    pub tracks: Tracks,
    /// Observations in the input, including the missing ones.
    pub n_rows: usize,
    /// Observations dropped because a coordinate was NaN or empty.
    pub n_missing: usize,
}

impl ReadTracks {
    /// The number of kept observations.
    pub fn len(&self) -> usize {
        match &self.tracks {
            Tracks::Image(v) => v.len(),
            Tracks::Lab(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Parse `pt1=A1,pt2=A2` into a point → marker map.
pub fn parse_marker_map(text: &str) -> Result<BTreeMap<String, String>, TracksError> {
    let mut map = BTreeMap::new();
    for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let Some((k, v)) = item.split_once('=') else {
            return Err(TracksError::MarkerMap { message: format!("{item:?} has no '='") });
        };
        let (k, v) = (k.trim(), v.trim());
        if k.is_empty() || v.is_empty() {
            return Err(TracksError::MarkerMap { message: format!("{item:?} has an empty name") });
        }
        if map.insert(k.to_string(), v.to_string()).is_some() {
            return Err(TracksError::MarkerMap { message: format!("point {k:?} is mapped twice") });
        }
    }
    Ok(map)
}

/// One observation before the shared checks: what every reader produces.
#[derive(Debug, Clone)]
pub(crate) struct RawObs {
    pub at: Location,
    pub flight: u32,
    pub frame: Option<i64>,
    pub t_s: Option<f64>,
    /// `None` for 3D tracks.
    pub camera: Option<u32>,
    pub marker: String,
    /// (u, v, NaN) in pixels or (x, y, z) in metres.
    pub xyz: [f64; 3],
}

fn camera_label(camera: Option<u32>) -> String {
    camera.map(|c| format!(", camera {c}")).unwrap_or_default()
}

pub(crate) fn check_fps(fps: Option<f64>) -> Result<Option<f64>, TracksError> {
    match fps {
        Some(v) if !(v.is_finite() && v > 0.0) => Err(TracksError::BadFps { value: v }),
        f => Ok(f),
    }
}

/// The checks and conversions shared by every reader: frame/time from the
/// frame rate, marker renames, unknown markers and cameras, duplicates, time
/// order, dropping missing observations; then a sort by flight, frame,
/// camera and marker, so the result does not depend on the input's order.
pub(crate) fn assemble(
    path: &Path,
    kind: TrackKind,
    mut raw: Vec<RawObs>,
    opts: &TrackOptions,
) -> Result<ReadTracks, TracksError> {
    let fps = check_fps(opts.fps)?;
    let n_rows = raw.len();
    for r in &mut raw {
        match (r.frame, r.t_s, fps) {
            (Some(_), Some(_), _) => {}
            (Some(f), None, Some(fps)) => r.t_s = Some(f as f64 / fps),
            (None, Some(t), Some(fps)) => {
                let f = (t * fps).round();
                if f.is_nan() || f.abs() >= 9.0e15 {
                    return Err(TracksError::Cell {
                        path: path.into(),
                        at: r.at,
                        field: "t_s".into(),
                        expected: "a time that gives a representable frame number",
                        found: t.to_string(),
                    });
                }
                r.frame = Some(f as i64);
            }
            (None, _, None) => return Err(TracksError::NeedFps { path: path.into(), column: "frame" }),
            (_, None, None) => return Err(TracksError::NeedFps { path: path.into(), column: "t_s" }),
            (None, None, Some(_)) => return Err(TracksError::NeedFps { path: path.into(), column: "frame" }),
        }
        if let Some(m) = opts.marker_map.get(&r.marker) {
            r.marker = m.clone();
        }
        if let Some(known) = &opts.markers
            && !known.contains(&r.marker)
        {
            let names: Vec<&str> = known.iter().map(String::as_str).collect();
            let known = if names.is_empty() { "no markers".to_string() } else { names.join(", ") };
            let hint = if opts.marker_map.is_empty() { " (map point names with --marker-map)" } else { "" };
            return Err(TracksError::UnknownMarker {
                path: path.into(),
                at: r.at,
                marker: r.marker.clone(),
                known: format!("{known}{hint}"),
            });
        }
        if let Some(c) = r.camera {
            let n = opts.n_cameras.unwrap_or(usize::MAX);
            if c == 0 || c as usize > n {
                return Err(TracksError::UnknownCamera {
                    path: path.into(),
                    at: r.at,
                    camera: c,
                    n_cameras: opts.n_cameras.unwrap_or(0),
                    dlt: opts.dlt_path.as_ref().map(|p| format!(" {}", p.display())).unwrap_or_default(),
                });
            }
        }
    }
    // Duplicates, and one time per (flight, camera, frame).
    let mut seen: HashMap<(u32, i64, Option<u32>, &str), Location> = HashMap::with_capacity(raw.len());
    // (flight, camera) → frame → (t_s, where first seen)
    type FrameTimes = BTreeMap<i64, (f64, Location)>;
    let mut times: HashMap<(u32, Option<u32>), FrameTimes> = HashMap::new();
    for r in &raw {
        let (frame, t) = (r.frame.unwrap_or_default(), r.t_s.unwrap_or_default());
        if let Some(first) = seen.insert((r.flight, frame, r.camera, r.marker.as_str()), r.at) {
            return Err(TracksError::Duplicate {
                path: path.into(),
                at: r.at,
                first_at: first,
                flight: r.flight,
                frame,
                camera: r.camera,
                marker: r.marker.clone(),
            });
        }
        let per = times.entry((r.flight, r.camera)).or_default();
        match per.get(&frame) {
            Some(&(t0, at0)) if (t - t0).abs() > 1e-9 * t0.abs().max(1.0) => {
                return Err(TracksError::InconsistentTime {
                    path: path.into(),
                    at: r.at,
                    flight: r.flight,
                    camera: r.camera,
                    frame,
                    t_s: t,
                    first_at: at0,
                    first_t_s: t0,
                });
            }
            Some(_) => {}
            None => {
                per.insert(frame, (t, r.at));
            }
        }
    }
    // Time must increase with the frame number.
    let mut keys: Vec<_> = times.keys().copied().collect();
    keys.sort();
    for key in keys {
        let mut prev: Option<(i64, f64, Location)> = None;
        for (&frame, &(t, at)) in &times[&key] {
            if let Some((pf, pt, pat)) = prev
                && t <= pt
            {
                return Err(TracksError::TimeBackwards {
                    path: path.into(),
                    at,
                    flight: key.0,
                    camera: key.1,
                    frame,
                    t_s: t,
                    prev_at: pat,
                    prev_frame: pf,
                    prev_t_s: pt,
                });
            }
            prev = Some((frame, t, at));
        }
    }
    let present = |r: &RawObs| match kind {
        TrackKind::Image => !(r.xyz[0].is_nan() || r.xyz[1].is_nan()),
        TrackKind::Lab => !r.xyz.iter().any(|v| v.is_nan()),
    };
    raw.retain(present);
    let n_missing = n_rows - raw.len();
    if raw.is_empty() {
        return Err(TracksError::Empty { path: path.into() });
    }
    raw.sort_by(|a, b| (a.flight, a.frame, a.camera, &a.marker).cmp(&(b.flight, b.frame, b.camera, &b.marker)));
    let tracks = match kind {
        TrackKind::Image => Tracks::Image(
            raw.into_iter()
                .map(|r| Observation2d {
                    flight: r.flight,
                    frame: r.frame.unwrap_or_default(),
                    t_s: r.t_s.unwrap_or_default(),
                    camera: r.camera.unwrap_or_default(),
                    marker: r.marker,
                    u_px: r.xyz[0],
                    v_px: r.xyz[1],
                })
                .collect(),
        ),
        TrackKind::Lab => Tracks::Lab(
            raw.into_iter()
                .map(|r| Observation3d {
                    flight: r.flight,
                    frame: r.frame.unwrap_or_default(),
                    t_s: r.t_s.unwrap_or_default(),
                    marker: r.marker,
                    x_m: r.xyz[0],
                    y_m: r.xyz[1],
                    z_m: r.xyz[2],
                })
                .collect(),
        ),
    };
    Ok(ReadTracks { tracks, n_rows, n_missing })
}
