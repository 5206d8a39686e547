//! The checks and conversions shared by every track reader (tidy CSV/Parquet,
//! DLTdv/Argus, MCAP): frame/time from the frame rate, marker renames,
//! unknown markers, cameras the DLT file lacks, duplicated observations and
//! time going backwards, each an error naming the file, the row and the
//! field. Rows are numbered from 1 over the data rows (the header is not a
//! row; CSV row N is line N + 1).

use std::collections::{BTreeMap, BTreeSet};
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
    #[error("{path}: no {column:?} column and no frame rate: give the frame rate, or add the column")]
    NeedFps { path: PathBuf, column: &'static str },
    #[error("frame rate: expected a finite positive frame rate in Hz, found {value}")]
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
    #[error("marker map: {message}; expected POINT=MARKER[,POINT=MARKER...], e.g. pt1=A1,pt2=A2")]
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
    raw: Vec<RawObs>,
    opts: &TrackOptions,
) -> Result<ReadTracks, TracksError> {
    let read = assemble_part(path, kind, raw, opts)?;
    if read.is_empty() {
        return Err(TracksError::Empty { path: path.into() });
    }
    Ok(read)
}

/// [`assemble`] for a part of a file (one flight of a file read flight by
/// flight): the same checks within the part, and no error if every
/// observation of the part is missing.
pub(crate) fn assemble_part(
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
            let hint = if opts.marker_map.is_empty() { " (point names can be mapped to markers)" } else { "" };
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
    check_order(path, &raw)?;
    let present = |r: &RawObs| match kind {
        TrackKind::Image => !(r.xyz[0].is_nan() || r.xyz[1].is_nan()),
        TrackKind::Lab => !r.xyz.iter().any(|v| v.is_nan()),
    };
    raw.retain(present);
    let n_missing = n_rows - raw.len();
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

/// Duplicates, one time per (flight, camera, frame), and time increasing
/// with the frame number, checked through one sort of the rows by (flight,
/// camera, frame, marker, row) instead of hashing every observation. The
/// error is the one a pass over the rows in input order meets first: the
/// earliest row that repeats an observation or disagrees with the first
/// time of its frame (a repeat first where a row is both); then, in (flight,
/// camera) order, the first frame whose time does not increase.
fn check_order(path: &Path, raw: &[RawObs]) -> Result<(), TracksError> {
    let key = |r: &RawObs| (r.flight, r.camera, r.frame.unwrap_or_default());
    let mut order: Vec<u32> = (0..raw.len() as u32).collect();
    order.sort_unstable_by(|&a, &b| {
        let (x, y) = (&raw[a as usize], &raw[b as usize]);
        (key(x), x.marker.as_str(), a).cmp(&(key(y), y.marker.as_str(), b))
    });
    // (row index, error) of the earliest problem in input order.
    let mut first: Option<(usize, TracksError)> = None;
    let mut note = |i: usize, e: TracksError| {
        if first.as_ref().is_none_or(|(j, _)| i < *j) {
            first = Some((i, e));
        }
    };
    // The frames of each (flight, camera), in frame order: (frame, t_s, where first seen).
    let mut frames: Vec<(u32, Option<u32>, i64, f64, Location)> = Vec::new();
    for group in order.chunk_by(|&a, &b| key(&raw[a as usize]) == key(&raw[b as usize])) {
        // The rows of one frame, by marker then row: its first row is the smallest index.
        let i0 = group.iter().copied().min().unwrap_or_default() as usize;
        let r0 = &raw[i0];
        let (frame, t0) = (r0.frame.unwrap_or_default(), r0.t_s.unwrap_or_default());
        frames.push((r0.flight, r0.camera, frame, t0, r0.at));
        for pair in group.windows(2) {
            let (a, b) = (&raw[pair[0] as usize], &raw[pair[1] as usize]);
            if a.marker == b.marker {
                // b repeats a (the earlier row of the two, by the sort).
                note(
                    pair[1] as usize,
                    TracksError::Duplicate {
                        path: path.into(),
                        at: b.at,
                        first_at: raw[first_of(group, raw, pair[1]) as usize].at,
                        flight: b.flight,
                        frame,
                        camera: b.camera,
                        marker: b.marker.clone(),
                    },
                );
            }
        }
        for &i in group {
            let r = &raw[i as usize];
            let t = r.t_s.unwrap_or_default();
            if i as usize != i0 && (t - t0).abs() > 1e-9 * t0.abs().max(1.0) {
                note(
                    i as usize,
                    TracksError::InconsistentTime {
                        path: path.into(),
                        at: r.at,
                        flight: r.flight,
                        camera: r.camera,
                        frame,
                        t_s: t,
                        first_at: r0.at,
                        first_t_s: t0,
                    },
                );
            }
        }
    }
    if let Some((_, e)) = first {
        return Err(e);
    }
    // Time must increase with the frame number.
    for w in frames.windows(2) {
        let ((f0, c0, pf, pt, pat), (f1, c1, frame, t, at)) = (w[0], w[1]);
        if (f0, c0) == (f1, c1) && t <= pt {
            return Err(TracksError::TimeBackwards {
                path: path.into(),
                at,
                flight: f1,
                camera: c1,
                frame,
                t_s: t,
                prev_at: pat,
                prev_frame: pf,
                prev_t_s: pt,
            });
        }
    }
    Ok(())
}

/// The first row (smallest index) of the run of equal markers that `i` is in.
fn first_of(group: &[u32], raw: &[RawObs], i: u32) -> u32 {
    let m = raw[i as usize].marker.as_str();
    group.iter().copied().find(|&j| raw[j as usize].marker == m).unwrap_or(i)
}
