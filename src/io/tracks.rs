//! Tidy marker tracks: CSV or Parquet, one observation per row.
//!
//! The header decides the kind (paper §3.A: what the stereoscopic cameras saw,
//! or what was already triangulated):
//!
//! - 2D, seen by cameras: `flight,frame,t_s,camera,marker,u_px,v_px`;
//! - 3D, triangulated: `flight,frame,t_s,marker,x_m,y_m,z_m`.
//!
//! `flight` is optional (a single flight, number 1). One of `frame` and `t_s`
//! may be missing when a frame rate is given: then `t_s = frame / fps`, or
//! `frame = round(t_s · fps)`. A missing observation is an absent row or a NaN
//! (or empty) coordinate; such rows are dropped and counted. Columns may come
//! in any order; other columns are ignored.
//!
//! The checks shared by every track reader (tidy, DLTdv, MCAP) live here too:
//! unknown markers, cameras the DLT file lacks, duplicated observations and
//! time going backwards are errors naming the file, the row and the field.
//! Rows are numbered from 1 over the data rows (the header is not a row; CSV
//! row N is line N + 1).

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fmt;
use std::io::Cursor;
use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::ingest::tracks::{Observation2d, Observation3d, Tracks};
use crate::io::table::TableFormat;

/// The columns of a 2D tidy tracks file.
pub const HEADER_2D: &str = "flight,frame,t_s,camera,marker,u_px,v_px";
/// The columns of a 3D tidy tracks file.
pub const HEADER_3D: &str = "flight,frame,t_s,marker,x_m,y_m,z_m";

/// Where in an input a value came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Location {
    /// The N-th data row (1-based; the header is not counted).
    Row(usize),
    /// The N-th line of a file without a header (1-based).
    Line(usize),
    /// The N-th message of an MCAP topic in log-time order (1-based).
    Message { index: usize, log_time_ns: u64 },
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::Row(n) => write!(f, "row {n}"),
            Location::Line(n) => write!(f, "line {n}"),
            Location::Message { index, log_time_ns } => write!(f, "message {index} (log time {log_time_ns} ns)"),
        }
    }
}

/// 2D (image) or 3D (lab) tracks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrackKind {
    Image,
    Lab,
}

impl TrackKind {
    fn header(self) -> &'static str {
        match self {
            TrackKind::Image => HEADER_2D,
            TrackKind::Lab => HEADER_3D,
        }
    }
}

/// Why a tracks file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum TracksError {
    #[error("{path}: cannot read: {source}")]
    Open { path: PathBuf, source: std::io::Error },
    #[error("{path}: not a readable {format} file: {message}")]
    Parse { path: PathBuf, format: &'static str, message: String },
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

fn check_fps(fps: Option<f64>) -> Result<Option<f64>, TracksError> {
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

// ---------------------------------------------------------------------------
// Cells: a column-typed view of a CSV or Parquet table, read cell by cell so
// that every bad cell is reported with its row and field.

/// One column of a table as read, before interpretation.
#[derive(Debug, Clone)]
pub(crate) enum Cells {
    Str(Vec<Option<String>>),
    F64(Vec<Option<f64>>),
    I64(Vec<Option<i64>>),
}

/// A table as named columns of cells, all of one length.
#[derive(Debug, Clone, Default)]
pub(crate) struct CellTable {
    pub names: Vec<String>,
    pub columns: Vec<Cells>,
    pub n_rows: usize,
}

impl CellTable {
    pub fn column(&self, name: &str) -> Option<&Cells> {
        self.names.iter().position(|n| n == name).map(|i| &self.columns[i])
    }
}

impl Cells {
    /// A number; empty, null and `NaN` cells are NaN.
    pub fn num(&self, i: usize) -> Result<f64, String> {
        match self {
            Cells::F64(v) => Ok(v[i].unwrap_or(f64::NAN)),
            Cells::I64(v) => Ok(v[i].map_or(f64::NAN, |x| x as f64)),
            Cells::Str(v) => match v[i].as_deref().map(str::trim) {
                None | Some("") => Ok(f64::NAN),
                Some(s) if s.eq_ignore_ascii_case("nan") => Ok(f64::NAN),
                Some(s) => s.parse::<f64>().map_err(|_| s.to_string()),
            },
        }
    }

    /// A finite number (times, energies): NaN or empty is an error.
    pub fn finite(&self, i: usize) -> Result<f64, String> {
        let v = self.num(i)?;
        if v.is_finite() { Ok(v) } else { Err(self.text(i)) }
    }

    /// An integer; `3.0` is accepted as 3.
    pub fn int(&self, i: usize) -> Result<i64, String> {
        let from_f = |x: f64| {
            if x.is_finite() && x.fract() == 0.0 && x.abs() < 9.0e15 { Ok(x as i64) } else { Err(x.to_string()) }
        };
        match self {
            Cells::I64(v) => v[i].ok_or_else(String::new),
            Cells::F64(v) => v[i].map_or(Err(String::new()), from_f),
            Cells::Str(v) => {
                let s = v[i].as_deref().map(str::trim).unwrap_or("");
                s.parse::<i64>().or_else(|_| s.parse::<f64>().map_err(|_| s.to_string()).and_then(from_f))
            }
        }
    }

    /// The cell as text (markers); numbers are formatted.
    pub fn text(&self, i: usize) -> String {
        match self {
            Cells::Str(v) => v[i].as_deref().unwrap_or("").trim().to_string(),
            Cells::F64(v) => v[i].map(|x| x.to_string()).unwrap_or_default(),
            Cells::I64(v) => v[i].map(|x| x.to_string()).unwrap_or_default(),
        }
    }
}

/// Run a third-party parser, turning any panic on hostile bytes into an error.
pub(crate) fn guarded<T>(f: impl FnOnce() -> Result<T, String>) -> Result<T, String> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => {
            let msg = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "parser failure".into());
            Err(format!("malformed input ({msg})"))
        }
    }
}

fn df_to_cells(df: &DataFrame) -> Result<CellTable, String> {
    let mut t = CellTable { n_rows: df.height(), ..Default::default() };
    for col in df.columns() {
        let s = col.as_materialized_series();
        let cells = match s.dtype() {
            DataType::Int8
            | DataType::Int16
            | DataType::Int32
            | DataType::Int64
            | DataType::UInt8
            | DataType::UInt16
            | DataType::UInt32
            | DataType::UInt64
            | DataType::Boolean => {
                let c = s.cast(&DataType::Int64).map_err(|e| e.to_string())?;
                Cells::I64(c.i64().map_err(|e| e.to_string())?.iter().collect())
            }
            DataType::Float32 | DataType::Float64 => {
                let c = s.cast(&DataType::Float64).map_err(|e| e.to_string())?;
                Cells::F64(c.f64().map_err(|e| e.to_string())?.iter().collect())
            }
            _ => {
                let c = s.cast(&DataType::String).map_err(|e| e.to_string())?;
                Cells::Str(c.str().map_err(|e| e.to_string())?.iter().map(|v| v.map(str::to_string)).collect())
            }
        };
        t.names.push(col.name().trim().to_string());
        t.columns.push(cells);
    }
    Ok(t)
}

/// Read a CSV (every cell as text, so each is checked here) or Parquet table
/// from bytes with polars.
pub(crate) fn read_cells(path: &Path, bytes: &[u8], format: TableFormat) -> Result<CellTable, TracksError> {
    let (name, res) = match format {
        TableFormat::Csv => (
            "CSV",
            guarded(|| {
                let df = CsvReadOptions::default()
                    .with_has_header(true)
                    .with_infer_schema_length(Some(0))
                    .into_reader_with_file_handle(Cursor::new(bytes))
                    .finish()
                    .map_err(|e| e.to_string())?;
                df_to_cells(&df)
            }),
        ),
        TableFormat::Parquet => (
            "Parquet",
            guarded(|| {
                let df = ParquetReader::new(Cursor::new(bytes)).finish().map_err(|e| e.to_string())?;
                df_to_cells(&df)
            }),
        ),
    };
    res.map_err(|message| TracksError::Parse { path: path.into(), format: name, message })
}

pub(crate) fn read_bytes(path: &Path) -> Result<Vec<u8>, TracksError> {
    std::fs::read(path).map_err(|source| TracksError::Open { path: path.into(), source })
}

/// Read a tidy tracks file, CSV or Parquet by extension.
pub fn read_tidy(path: &Path, opts: &TrackOptions) -> Result<ReadTracks, TracksError> {
    parse_tidy(path, &read_bytes(path)?, TableFormat::from_path(path), opts)
}

/// Parse tidy tracks from bytes; `path` only names the source in errors.
pub fn parse_tidy(
    path: &Path,
    bytes: &[u8],
    format: TableFormat,
    opts: &TrackOptions,
) -> Result<ReadTracks, TracksError> {
    let t = read_cells(path, bytes, format)?;
    let has = |c: &str| t.column(c).is_some();
    let kind = if has("camera") || has("u_px") || has("v_px") {
        TrackKind::Image
    } else if has("x_m") || has("y_m") || has("z_m") {
        TrackKind::Lab
    } else {
        return Err(TracksError::UnknownLayout { path: path.into(), found: t.names.join(",") });
    };
    let (kname, coords): (&str, &[&str]) = match kind {
        TrackKind::Image => ("2D", &["camera", "marker", "u_px", "v_px"]),
        TrackKind::Lab => ("3D", &["marker", "x_m", "y_m", "z_m"]),
    };
    let missing = |column: &str| TracksError::MissingColumn {
        path: path.into(),
        column: column.into(),
        kind: kname,
        expected: format!("{} (flight optional; frame or t_s optional with --fps)", kind.header()),
    };
    for c in coords {
        if !has(c) {
            return Err(missing(c));
        }
    }
    let fps = check_fps(opts.fps)?;
    if !has("frame") && !has("t_s") {
        return Err(missing(if fps.is_some() { "t_s" } else { "frame" }));
    }
    if fps.is_none() {
        for c in ["frame", "t_s"] {
            if !has(c) {
                return Err(TracksError::NeedFps { path: path.into(), column: c });
            }
        }
    }
    let col = |c: &str| t.column(c);
    let cell_err = |row: usize, field: &str, expected: &'static str, found: String| TracksError::Cell {
        path: path.into(),
        at: Location::Row(row + 1),
        field: field.into(),
        expected,
        found,
    };
    let (flight, frame, time, camera, marker) = (col("flight"), col("frame"), col("t_s"), col("camera"), col("marker"));
    let value_names: &[&'static str] = match kind {
        TrackKind::Image => &["u_px", "v_px"],
        TrackKind::Lab => &["x_m", "y_m", "z_m"],
    };
    let xyz: Vec<(&'static str, &Cells)> = value_names.iter().filter_map(|c| col(c).map(|v| (*c, v))).collect();
    let mut raw = Vec::with_capacity(t.n_rows);
    for i in 0..t.n_rows {
        let flight = match flight {
            None => 1,
            Some(c) => {
                let v = c.int(i).map_err(|f| cell_err(i, "flight", "a non-negative integer flight number", f))?;
                u32::try_from(v)
                    .map_err(|_| cell_err(i, "flight", "a non-negative integer flight number", v.to_string()))?
            }
        };
        let frame =
            frame.map(|c| c.int(i).map_err(|f| cell_err(i, "frame", "an integer frame number", f))).transpose()?;
        let t_s =
            time.map(|c| c.finite(i).map_err(|f| cell_err(i, "t_s", "a finite time in seconds", f))).transpose()?;
        let camera = camera
            .map(|c| {
                let v = c.int(i).map_err(|f| cell_err(i, "camera", "a camera number 1..n", f))?;
                u32::try_from(v).map_err(|_| cell_err(i, "camera", "a camera number 1..n", v.to_string()))
            })
            .transpose()?;
        let marker = marker.map(|c| c.text(i)).unwrap_or_default();
        if marker.is_empty() {
            return Err(cell_err(i, "marker", "a marker name", String::new()));
        }
        let mut p = [f64::NAN; 3];
        for (k, (field, c)) in xyz.iter().enumerate() {
            let expected =
                if kind == TrackKind::Image { "a pixel coordinate or NaN" } else { "a position in m or NaN" };
            let v = c.num(i).map_err(|f| cell_err(i, field, expected, f))?;
            if v.is_infinite() {
                return Err(cell_err(i, field, expected, v.to_string()));
            }
            p[k] = v;
        }
        raw.push(RawObs { at: Location::Row(i + 1), flight, frame, t_s, camera, marker, xyz: p });
    }
    assemble(path, kind, raw, opts)
}

/// Run every CSV reader (tidy tracks, `xypts.csv`, the DLT file, the laser
/// log) on arbitrary bytes, discarding the results: the body of the
/// `tidy_csv` cargo-fuzz target and of the seeded mutation test. Any input
/// must give data or an error, never a panic.
pub fn fuzz_csv_readers(data: &[u8]) {
    let path = Path::new("fuzz.csv");
    let markers: BTreeSet<String> = ["A1", "A2", "B1"].iter().map(|s| s.to_string()).collect();
    let strict = TrackOptions { fps: Some(500.0), markers: Some(markers), n_cameras: Some(2), ..Default::default() };
    for opts in [TrackOptions::default(), strict] {
        let _ = parse_tidy(path, data, TableFormat::Csv, &opts);
        let _ = crate::io::dltdv::parse_xypts(path, data, &TrackOptions { fps: Some(500.0), ..opts.clone() });
    }
    let _ = crate::io::laser::parse_laser(path, data, TableFormat::Csv);
    let _ = crate::io::dltdv::parse_dlt(path, data);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str, opts: &TrackOptions) -> Result<ReadTracks, TracksError> {
        parse_tidy(Path::new("tracks.csv"), text.as_bytes(), TableFormat::Csv, opts)
    }

    #[test]
    fn reads_2d_in_any_column_order_and_sorts() {
        let r = parse(
            "marker,camera,frame,t_s,u_px,v_px\nA2,2,1,0.001,10.5,20\nA1,1,1,0.001,1,2\nA1,1,0,0,3,NaN\n",
            &TrackOptions::default(),
        )
        .unwrap();
        assert_eq!((r.n_rows, r.n_missing), (3, 1));
        let Tracks::Image(v) = r.tracks else { panic!("2D") };
        assert_eq!(v.len(), 2);
        assert_eq!((v[0].flight, v[0].frame, v[0].camera, v[0].marker.as_str()), (1, 1, 1, "A1"));
        assert_eq!((v[1].u_px, v[1].v_px, v[1].t_s), (10.5, 20.0, 0.001));
    }

    #[test]
    fn frame_from_time_and_time_from_frame() {
        let opts = TrackOptions { fps: Some(1000.0), ..Default::default() };
        let r = parse("t_s,marker,x_m,y_m,z_m\n0.002,A1,1,2,3\n0.003,A1,1,2,3\n", &opts).unwrap();
        let Tracks::Lab(v) = r.tracks else { panic!("3D") };
        assert_eq!((v[0].frame, v[1].frame), (2, 3));
        let r = parse("frame,marker,x_m,y_m,z_m\n5,A1,1,2,3\n", &opts).unwrap();
        let Tracks::Lab(v) = r.tracks else { panic!("3D") };
        assert_eq!(v[0].t_s, 0.005);
        let e = parse("frame,marker,x_m,y_m,z_m\n5,A1,1,2,3\n", &TrackOptions::default()).unwrap_err().to_string();
        assert!(e.contains("t_s") && e.contains("--fps"), "{e}");
    }

    #[test]
    fn marker_map_parses_and_rejects() {
        let m = parse_marker_map("pt1=A1, pt2=A2").unwrap();
        assert_eq!(m["pt2"], "A2");
        assert!(parse_marker_map("pt1").is_err());
        assert!(parse_marker_map("pt1=A1,pt1=A2").is_err());
    }
}
