//! DLTdv and Argus exports: `xypts.csv` point tracks and the DLT coefficient
//! file (11 rows × n_cams, comma-separated, no header; camera j is column j).
//!
//! `xypts.csv` has one row per frame and no frame column: data row N is
//! DLTdv's frame N (1-based), taken at t_s = (N − 1)/fps, so the first row is
//! at t = 0 and a frame rate is required; `--t0-s` ([`shift_times`]) moves
//! the first row to another time of the laser log's clock. DLTdv's per-camera
//! `offsets.csv` is **not read**: DLTdv stores the points of every camera
//! against the base frame number already, so the rows are taken as
//! synchronous. Its columns are `{point}_cam{j}_X` and `{point}_cam{j}_Y`
//! (Argus, DLTdv 5–8), or `_U`/`_V` (DLTdv 8.4), in either case; NaN or an
//! empty cell marks a missing point.
//!
//! DLTdv's reconstruction outputs are written and read too: `xyzpts.csv`
//! (`{point}_X,{point}_Y,{point}_Z`, one row per frame) and `xyzres.csv`
//! (`{point}_dltres`), see [`FrameTable`].
//! Point names become marker names through the marker map (`pt1=A1,…`).
//!
//! The projection of a camera's coefficients L1..L11 is
//! u = (L1x+L2y+L3z+L4)/(L9x+L10y+L11z+1), v = (L5x+L6y+L7z+L8)/(…), see
//! [`crate::camera::Dlt`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::camera::{Dlt, Rig};
use crate::io::cells::{Location, read_bytes};
use crate::io::checks::{RawObs, ReadTracks, TrackKind, TrackOptions, TracksError, assemble};
use crate::io::{IoError, write_atomic};
use crate::tracks::Tracks;

/// Why a DLTdv/Argus export or a DLT coefficient file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum DltdvError {
    #[error("{path}: cannot read: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{path}: not UTF-8 text at byte {offset}")]
    NotText { path: PathBuf, offset: usize },
    #[error(
        "{path}: wrong shape: found {rows} non-empty lines, expected 11 (one per coefficient L1..L11, one column per camera)"
    )]
    Rows { path: PathBuf, rows: usize },
    #[error("{path}: line {line}: {found} values, expected {expected} (one per camera, as on line 1)")]
    Columns { path: PathBuf, line: usize, found: usize, expected: usize },
    #[error(
        "{path}: line {line}, column {column} (camera {column}, L{line}): expected a finite number, found {found:?}"
    )]
    Coefficient { path: PathBuf, line: usize, column: usize, found: String },
    #[error("{path}: column {column:?}: expected a name like {{point}}_cam{{j}}_X, _Y, _U or _V (camera j = 1..n)")]
    Header { path: PathBuf, column: String },
    #[error("{path}: column {have:?} has no partner {want:?}")]
    Unpaired { path: PathBuf, have: String, want: String },
    #[error("{path}: column {column:?} appears twice")]
    DuplicateColumn { path: PathBuf, column: String },
    #[error("{path}: row {row}: {found} cells, expected {expected} (as in the header)")]
    RowLength { path: PathBuf, row: usize, found: usize, expected: usize },
    #[error(
        "{path}: header, column {column:?}: the tracks have {found} cameras, but the DLT file {dlt} has {expected} \
         (one column per camera); expected the same cameras in both"
    )]
    CameraCount { path: PathBuf, column: String, found: usize, expected: usize, dlt: PathBuf },
    #[error(
        "{path}: none of the points ({points}) is a craft marker ({known}); expected a point→marker map \
         (craft.json \"points\" or the marker map)"
    )]
    NoMappedPoint { path: PathBuf, points: String, known: String },
    #[error(transparent)]
    Tracks(Box<TracksError>),
    #[error(transparent)]
    Write(#[from] IoError),
}

impl From<TracksError> for DltdvError {
    fn from(e: TracksError) -> Self {
        DltdvError::Tracks(Box::new(e))
    }
}

fn text<'a>(path: &Path, bytes: &'a [u8]) -> Result<&'a str, DltdvError> {
    std::str::from_utf8(bytes).map_err(|e| DltdvError::NotText { path: path.into(), offset: e.valid_up_to() })
}

/// Split comma-separated text into (1-based line number, cells) for each
/// non-empty line. No quoting: neither format uses it (header names may be
/// wrapped in double quotes, which are stripped).
fn lines(text: &str) -> impl Iterator<Item = (usize, Vec<&str>)> {
    text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()).map(|(i, l)| {
        let cells = l.split(',').map(|c| c.trim().trim_matches('"').trim()).collect();
        (i + 1, cells)
    })
}

/// Read a DLT coefficient file.
pub fn read_dlt(path: &Path) -> Result<Rig, DltdvError> {
    let bytes = std::fs::read(path).map_err(|source| DltdvError::Read { path: path.into(), source })?;
    parse_dlt(path, &bytes)
}

/// Parse a DLT coefficient file: 11 rows (L1..L11) × n_cams columns.
pub fn parse_dlt(path: &Path, bytes: &[u8]) -> Result<Rig, DltdvError> {
    let rows: Vec<(usize, Vec<&str>)> = lines(text(path, bytes)?).collect();
    if rows.len() != 11 {
        return Err(DltdvError::Rows { path: path.into(), rows: rows.len() });
    }
    let n = rows[0].1.len();
    let mut cams = vec![[0.0; 11]; n];
    for (k, (line, cells)) in rows.iter().enumerate() {
        if cells.len() != n {
            return Err(DltdvError::Columns { path: path.into(), line: *line, found: cells.len(), expected: n });
        }
        for (j, c) in cells.iter().enumerate() {
            match c.parse::<f64>() {
                Ok(v) if v.is_finite() => cams[j][k] = v,
                _ => {
                    return Err(DltdvError::Coefficient {
                        path: path.into(),
                        line: *line,
                        column: j + 1,
                        found: c.to_string(),
                    });
                }
            }
        }
    }
    Ok(Rig { cameras: cams.into_iter().map(Dlt).collect() })
}

/// How a DLT coefficient file writes its numbers; both read back exactly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DltNotation {
    /// The shortest decimals (`1500.0`, `0.001`).
    #[default]
    Decimal,
    /// The shortest exponent form (`1.5e3`, `1e-3`), as `fitcoupling synth` writes.
    Exponent,
}

/// The text of a DLT coefficient file: 11 rows (L1..L11), one
/// comma-separated column per camera, the numbers in `notation`.
pub fn format_dlt_with(rig: &Rig, notation: DltNotation) -> String {
    let mut s = String::new();
    for k in 0..11 {
        let row: Vec<String> = rig
            .cameras
            .iter()
            .map(|c| match notation {
                DltNotation::Decimal => format!("{:?}", c.0[k]),
                DltNotation::Exponent => format!("{:e}", c.0[k]),
            })
            .collect();
        s.push_str(&row.join(","));
        s.push('\n');
    }
    s
}

/// The text of a DLT coefficient file (shortest round-trip decimals).
pub fn format_dlt(rig: &Rig) -> String {
    format_dlt_with(rig, DltNotation::Decimal)
}

/// Write a DLT coefficient file atomically, the numbers in `notation`.
pub fn write_dlt_with(path: &Path, rig: &Rig, notation: DltNotation) -> Result<(), DltdvError> {
    write_atomic(path, format_dlt_with(rig, notation).as_bytes())?;
    Ok(())
}

/// Write a DLT coefficient file atomically (shortest round-trip decimals).
pub fn write_dlt(path: &Path, rig: &Rig) -> Result<(), DltdvError> {
    write_dlt_with(path, rig, DltNotation::Decimal)
}

/// Split `pt1_cam2_X` into ("pt1", 2, 'X').
fn parse_column(name: &str) -> Option<(&str, u32, char)> {
    // `_cam` in any case (DLTdv writes `_cam`, some exports `_CAM` or `_Cam`).
    let at = name.to_ascii_lowercase().rfind("_cam")?;
    let (point, rest) = (&name[..at], &name[at + 4..]);
    let (cam, axis) = rest.split_once('_')?;
    let cam: u32 = cam.parse().ok()?;
    let axis = match axis {
        "X" | "x" => 'X',
        "Y" | "y" => 'Y',
        "U" | "u" => 'U',
        "V" | "v" => 'V',
        _ => return None,
    };
    (!point.is_empty()).then_some((point, cam, axis))
}

/// Does this header look like a DLTdv/Argus `xypts.csv`?
pub fn looks_like_xypts(header_line: &str) -> bool {
    let cells: Vec<&str> = header_line.split(',').map(|c| c.trim().trim_matches('"')).collect();
    !cells.is_empty() && cells.iter().all(|c| parse_column(c).is_some())
}

/// A DLTdv/Argus `xypts.csv` as a grid: for each data row (1-based), point
/// and camera, the pixel (u, v), NaN where it was not digitised.
#[derive(Debug, Clone, PartialEq)]
pub struct Xypts {
    /// Point names in the order of their first column.
    pub points: Vec<String>,
    /// The highest camera number in the header.
    pub n_cameras: usize,
    /// `(point index, camera, u column name)` of each (u, v) column pair, in
    /// header order of the u column.
    pub columns: Vec<(usize, u32, String)>,
    /// `uv_px[row − 1][point][camera − 1]`.
    pub uv_px: Vec<Vec<Vec<[f64; 2]>>>,
}

impl Xypts {
    pub fn n_rows(&self) -> usize {
        self.uv_px.len()
    }

    /// The header name of the u (X or U) column of `point`, camera `camera`.
    pub fn column_name(&self, point: usize, camera: u32) -> Option<&str> {
        self.columns.iter().find(|c| c.0 == point && c.1 == camera).map(|c| c.2.as_str())
    }
}

/// Read `xypts.csv` as a grid ([`Xypts`]).
pub fn read_xypts_grid(path: &Path) -> Result<Xypts, DltdvError> {
    parse_xypts_grid(path, &read_bytes(path).map_err(TracksError::from)?)
}

/// Parse `xypts.csv` from bytes into a grid; `path` only names the source in errors.
pub fn parse_xypts_grid(path: &Path, bytes: &[u8]) -> Result<Xypts, DltdvError> {
    let mut rows = lines(text(path, bytes)?);
    let Some((_, header)) = rows.next() else {
        return Err(TracksError::Empty { path: path.into() }.into());
    };
    // (point, camera) → (u column, v column); points in order of appearance.
    let mut points: Vec<String> = Vec::new();
    let mut pairs: BTreeMap<(usize, u32), [Option<usize>; 2]> = BTreeMap::new();
    for (i, name) in header.iter().enumerate() {
        let Some((point, cam, axis)) = parse_column(name) else {
            return Err(DltdvError::Header { path: path.into(), column: name.to_string() });
        };
        let pi = match points.iter().position(|p| p == point) {
            Some(k) => k,
            None => {
                points.push(point.to_string());
                points.len() - 1
            }
        };
        let slot = usize::from(matches!(axis, 'Y' | 'V'));
        let e = pairs.entry((pi, cam)).or_default();
        if e[slot].replace(i).is_some() {
            return Err(DltdvError::DuplicateColumn { path: path.into(), column: name.to_string() });
        }
    }
    let mut cols = Vec::with_capacity(pairs.len());
    for ((point, cam), [u, v]) in pairs {
        match (u, v) {
            (Some(u), Some(v)) => cols.push((point, cam, u, v)),
            (Some(i), None) | (None, Some(i)) => {
                let have = header[i].to_string();
                let (stem, last) = have.split_at(have.len() - 1);
                let partner = match last {
                    "X" => "Y",
                    "Y" => "X",
                    "U" => "V",
                    "V" => "U",
                    "x" => "y",
                    "y" => "x",
                    "u" => "v",
                    _ => "u",
                };
                return Err(DltdvError::Unpaired { path: path.into(), want: format!("{stem}{partner}"), have });
            }
            (None, None) => {}
        }
    }
    cols.sort_by_key(|c| c.2);
    let n_cameras = cols.iter().map(|c| c.1 as usize).max().unwrap_or(0);
    let mut uv_px = Vec::new();
    for (row, (_, cells)) in rows.enumerate() {
        let row = row + 1;
        if cells.len() != header.len() {
            return Err(DltdvError::RowLength { path: path.into(), row, found: cells.len(), expected: header.len() });
        }
        let mut grid = vec![vec![[f64::NAN; 2]; n_cameras]; points.len()];
        for (point, cam, iu, iv) in &cols {
            for (k, i) in [*iu, *iv].into_iter().enumerate() {
                let c = cells[i];
                grid[*point][*cam as usize - 1][k] = if c.is_empty() || c.eq_ignore_ascii_case("nan") {
                    f64::NAN
                } else {
                    match c.parse::<f64>() {
                        Ok(v) if !v.is_infinite() => v,
                        _ => {
                            return Err(TracksError::Cell {
                                path: path.into(),
                                at: Location::Row(row),
                                field: header[i].to_string(),
                                expected: "a pixel coordinate or NaN",
                                found: c.to_string(),
                            }
                            .into());
                        }
                    }
                };
            }
        }
        uv_px.push(grid);
    }
    let columns = cols.iter().map(|(p, c, iu, _)| (*p, *c, header[*iu].to_string())).collect();
    Ok(Xypts { points, n_cameras, columns, uv_px })
}

impl Xypts {
    /// Check that the tracks have exactly the DLT file's cameras; the error
    /// names the column of the first camera beyond it (or the last column).
    pub fn check_cameras(&self, path: &Path, rig: &Rig, dlt: &Path) -> Result<(), DltdvError> {
        if self.n_cameras == rig.n_cameras() {
            return Ok(());
        }
        let column = self
            .columns
            .iter()
            .find(|c| c.1 as usize > rig.n_cameras())
            .or(self.columns.last())
            .map_or_else(String::new, |c| c.2.clone());
        Err(DltdvError::CameraCount {
            path: path.into(),
            column,
            found: self.n_cameras,
            expected: rig.n_cameras(),
            dlt: dlt.into(),
        })
    }
}

/// A digitised point that maps to no craft marker (a ground reference, a
/// scale bar): left out of the tracks, and reported once.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SkippedPoint {
    /// The point's name in the file's header.
    pub point: String,
    /// The data rows in which it was digitised (a finite coordinate in any camera).
    pub rows: usize,
    /// The files it was skipped in.
    pub files: usize,
}

impl std::fmt::Display for SkippedPoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let files = if self.files == 1 { String::new() } else { format!(" of {} files", self.files) };
        write!(f, "point {:?} maps to no craft marker: skipped ({} digitised rows{files})", self.point, self.rows)
    }
}

/// Merge `more` into `into`, one entry per point name (rows and files added).
pub fn merge_skipped(into: &mut Vec<SkippedPoint>, more: Vec<SkippedPoint>) {
    for s in more {
        match into.iter_mut().find(|k| k.point == s.point) {
            Some(k) => {
                k.rows += s.rows;
                k.files += s.files;
            }
            None => into.push(s),
        }
    }
}

/// Tracks read from a DLTdv/Argus file, with the points that were skipped.
#[derive(Debug, Clone, PartialEq)]
pub struct DltdvTracks {
    pub read: ReadTracks,
    /// Points left out because they map to no craft marker, in header order.
    pub skipped: Vec<SkippedPoint>,
}

/// Is `point` left out: no marker-map entry, and not a craft marker?
/// A point the map names is kept (a mapping to an unknown marker is an error).
fn is_skipped(point: &str, opts: &TrackOptions) -> bool {
    match &opts.markers {
        Some(known) => !opts.marker_map.contains_key(point) && !known.contains(point),
        None => false,
    }
}

/// The frame rate a DLTdv file needs (its rows have no time).
fn dltdv_fps(path: &Path, opts: &TrackOptions) -> Result<f64, DltdvError> {
    match opts.fps {
        None => Err(TracksError::NeedFps { path: path.into(), column: "frame" }.into()),
        Some(f) if !(f.is_finite() && f > 0.0) => Err(TracksError::BadFps { value: f }.into()),
        Some(f) => Ok(f),
    }
}

/// Read a DLTdv/Argus `xypts.csv` (one flight, number 1), or a DLTdv
/// `xyzpts.csv` as 3D tracks (told apart by the header, [`looks_like_xyzpts`]).
/// `opts.fps` is required; `opts.marker_map` renames points, and a point
/// that maps to no craft marker is skipped and listed.
pub fn read_xypts(path: &Path, opts: &TrackOptions) -> Result<DltdvTracks, DltdvError> {
    parse_xypts(path, &read_bytes(path).map_err(TracksError::from)?, opts)
}

/// Parse `xypts.csv` (or `xyzpts.csv`) from bytes; `path` only names the source in errors.
///
/// Time base: data row N is DLTdv's frame N and is taken at
/// t_s = (N − 1)/fps, so the first row is at t = 0; shift with
/// [`shift_times`] when the laser log's clock starts elsewhere (`--t0-s`).
pub fn parse_xypts(path: &Path, bytes: &[u8], opts: &TrackOptions) -> Result<DltdvTracks, DltdvError> {
    let first = text(path, bytes)?.lines().find(|l| !l.trim().is_empty()).unwrap_or("");
    if !looks_like_xypts(first) && looks_like_xyzpts(first) {
        let table = parse_frame_table(path, bytes)?;
        dltdv_fps(path, opts)?;
        return xyzpts_tracks(path, &table, opts, 1);
    }
    // Parse first, so that a malformed file gets its own error before a missing frame rate.
    let grid = parse_xypts_grid(path, bytes)?;
    xypts_tracks(path, &grid, opts, 1)
}

/// The observations of an `xypts.csv` grid as flight `flight`: data row N
/// is frame N at t_s = (N − 1)/fps; the points that map to no craft marker
/// are left out and listed. Every point skipped is an error
/// ([`DltdvError::NoMappedPoint`]).
pub fn xypts_tracks(path: &Path, grid: &Xypts, opts: &TrackOptions, flight: u32) -> Result<DltdvTracks, DltdvError> {
    let fps = dltdv_fps(path, opts)?;
    let mut skipped = Vec::new();
    for (p, name) in grid.points.iter().enumerate() {
        if is_skipped(name, opts) {
            let rows = grid.uv_px.iter().filter(|r| r[p].iter().any(|uv| uv[0].is_finite() || uv[1].is_finite()));
            skipped.push(SkippedPoint { point: name.clone(), rows: rows.count(), files: 1 });
        }
    }
    check_some_mapped(path, &grid.points, &skipped, opts)?;
    let mut raw = Vec::new();
    for (r, points) in grid.uv_px.iter().enumerate() {
        let row = r + 1;
        for (point, cam, _) in &grid.columns {
            let name = &grid.points[*point];
            if skipped.iter().any(|s| &s.point == name) {
                continue;
            }
            let uv = points[*point][*cam as usize - 1];
            raw.push(RawObs {
                at: Location::Row(row),
                flight,
                frame: Some(row as i64),
                t_s: Some(r as f64 / fps),
                camera: Some(*cam),
                marker: name.clone(),
                xyz: [uv[0], uv[1], f64::NAN],
            });
        }
    }
    Ok(DltdvTracks { read: assemble(path, TrackKind::Image, raw, opts)?, skipped })
}

/// Every point skipped: almost surely a missing marker map, so an error.
fn check_some_mapped(
    path: &Path,
    points: &[String],
    skipped: &[SkippedPoint],
    opts: &TrackOptions,
) -> Result<(), DltdvError> {
    if points.is_empty() || skipped.len() < points.len() {
        return Ok(());
    }
    let known = opts.markers.as_ref().map(|m| m.iter().cloned().collect::<Vec<_>>().join(", ")).unwrap_or_default();
    Err(DltdvError::NoMappedPoint { path: path.into(), points: points.join(", "), known })
}

/// Split `pt1_X` into ("pt1", 0) (axis 0, 1, 2 for X, Y, Z, either case).
fn parse_xyz_column(name: &str) -> Option<(&str, usize)> {
    let (point, axis) = name.rsplit_once('_')?;
    let axis = match axis {
        "X" | "x" => 0,
        "Y" | "y" => 1,
        "Z" | "z" => 2,
        _ => return None,
    };
    (!point.is_empty()).then_some((point, axis))
}

/// Does this header look like a DLTdv `xyzpts.csv` (`{point}_X,{point}_Y,{point}_Z`
/// for every point, and not an `xypts.csv`)?
pub fn looks_like_xyzpts(header_line: &str) -> bool {
    let cells: Vec<&str> = header_line.split(',').map(|c| c.trim().trim_matches('"')).collect();
    if cells.is_empty() || looks_like_xypts(header_line) {
        return false;
    }
    let mut axes: BTreeMap<&str, [bool; 3]> = BTreeMap::new();
    for c in &cells {
        let Some((point, axis)) = parse_xyz_column(c) else { return false };
        let e = axes.entry(point).or_default();
        if e[axis] {
            return false;
        }
        e[axis] = true;
    }
    axes.values().all(|a| a.iter().all(|x| *x))
}

/// The observations of a DLTdv `xyzpts.csv` as 3D tracks of flight
/// `flight`: data row N is frame N at t_s = (N − 1)/fps, metres in the
/// DLT's frame; NaN where not reconstructed. Points are mapped and skipped as
/// in [`xypts_tracks`].
pub fn xyzpts_tracks(
    path: &Path,
    table: &FrameTable,
    opts: &TrackOptions,
    flight: u32,
) -> Result<DltdvTracks, DltdvError> {
    let fps = dltdv_fps(path, opts)?;
    // (point, [column of X, Y, Z]) in header order.
    let mut points: Vec<(String, [usize; 3])> = Vec::new();
    for (i, name) in table.names.iter().enumerate() {
        let Some((point, axis)) = parse_xyz_column(name) else {
            return Err(DltdvError::Header { path: path.into(), column: name.clone() });
        };
        match points.iter_mut().find(|p| p.0 == point) {
            Some(p) => p.1[axis] = i,
            None => {
                let mut cols = [usize::MAX; 3];
                cols[axis] = i;
                points.push((point.to_string(), cols));
            }
        }
    }
    if let Some((p, cols)) = points.iter().find(|p| p.1.contains(&usize::MAX)) {
        let have = table.names[*cols.iter().find(|c| **c != usize::MAX).unwrap_or(&0)].clone();
        let axis = ["X", "Y", "Z"][cols.iter().position(|c| *c == usize::MAX).unwrap_or(0)];
        return Err(DltdvError::Unpaired { path: path.into(), have, want: format!("{p}_{axis}") });
    }
    let names: Vec<String> = points.iter().map(|p| p.0.clone()).collect();
    let mut skipped = Vec::new();
    for (name, cols) in &points {
        if is_skipped(name, opts) {
            let rows = table.rows.iter().filter(|r| cols.iter().any(|c| r[*c].is_finite())).count();
            skipped.push(SkippedPoint { point: name.clone(), rows, files: 1 });
        }
    }
    check_some_mapped(path, &names, &skipped, opts)?;
    let mut raw = Vec::new();
    for (r, cells) in table.rows.iter().enumerate() {
        let row = r + 1;
        for (name, cols) in &points {
            if skipped.iter().any(|s| &s.point == name) {
                continue;
            }
            if let Some(&c) = cols.iter().find(|c| cells[**c].is_infinite()) {
                return Err(TracksError::Cell {
                    path: path.into(),
                    at: Location::Row(row),
                    field: table.names[c].clone(),
                    expected: "a position in m or NaN",
                    found: cells[c].to_string(),
                }
                .into());
            }
            raw.push(RawObs {
                at: Location::Row(row),
                flight,
                frame: Some(row as i64),
                t_s: Some(r as f64 / fps),
                camera: None,
                marker: name.clone(),
                xyz: cols.map(|c| cells[c]),
            });
        }
    }
    Ok(DltdvTracks { read: assemble(path, TrackKind::Lab, raw, opts)?, skipped })
}

/// Add `dt_s` to every observation's time (the DLTdv time base: `--t0-s`,
/// the time of the first row in the laser log's clock).
pub fn shift_times(tracks: &mut Tracks, dt_s: f64) {
    match tracks {
        Tracks::Image(v) => v.iter_mut().for_each(|o| o.t_s += dt_s),
        Tracks::Lab(v) => v.iter_mut().for_each(|o| o.t_s += dt_s),
    }
}

/// A DLTdv `xyzpts.csv` or `xyzres.csv`: a header of names and one row of
/// numbers per frame (NaN where not reconstructed).
#[derive(Debug, Clone, PartialEq)]
pub struct FrameTable {
    pub names: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

fn format_cell(v: f64) -> String {
    if v.is_finite() { format!("{v:?}") } else { "NaN".into() }
}

/// The text of a frame table (shortest round-trip decimals, `NaN`).
pub fn format_frame_table(t: &FrameTable) -> String {
    let mut s = t.names.join(",");
    s.push('\n');
    for r in &t.rows {
        s.push_str(&r.iter().map(|v| format_cell(*v)).collect::<Vec<_>>().join(","));
        s.push('\n');
    }
    s
}

/// Write a frame table atomically.
pub fn write_frame_table(path: &Path, t: &FrameTable) -> Result<(), DltdvError> {
    write_atomic(path, format_frame_table(t).as_bytes())?;
    Ok(())
}

/// Parse `xyzpts.csv`/`xyzres.csv` text.
pub fn parse_frame_table(path: &Path, bytes: &[u8]) -> Result<FrameTable, DltdvError> {
    let mut rows = lines(text(path, bytes)?);
    let Some((_, header)) = rows.next() else {
        return Err(TracksError::Empty { path: path.into() }.into());
    };
    let names: Vec<String> = header.iter().map(|s| s.to_string()).collect();
    let mut out = Vec::new();
    for (row, (_, cells)) in rows.enumerate() {
        let row = row + 1;
        if cells.len() != names.len() {
            return Err(DltdvError::RowLength { path: path.into(), row, found: cells.len(), expected: names.len() });
        }
        let mut r = Vec::with_capacity(cells.len());
        for (i, c) in cells.iter().enumerate() {
            r.push(if c.is_empty() || c.eq_ignore_ascii_case("nan") {
                f64::NAN
            } else {
                c.parse::<f64>().map_err(|_| TracksError::Cell {
                    path: path.into(),
                    at: Location::Row(row),
                    field: names[i].clone(),
                    expected: "a number or NaN",
                    found: c.to_string(),
                })?
            });
        }
        out.push(r);
    }
    Ok(FrameTable { names, rows: out })
}

/// Read `xyzpts.csv`/`xyzres.csv`.
pub fn read_frame_table(path: &Path) -> Result<FrameTable, DltdvError> {
    parse_frame_table(path, &read_bytes(path).map_err(TracksError::from)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rig() -> Rig {
        let a = Dlt([1.5e3, 0.0, -2.0e2, 3.0e2, 1.0, 1.4e3, 0.25, 2.4e2, 1.0e-3, -2.0e-3, 0.5]);
        let b = Dlt([-1.2e3, 1.0, 3.0e2, 6.0e2, 0.0, 1.3e3, -0.125, 1.8e2, 2.0e-3, 1.0e-3, -0.25]);
        Rig { cameras: vec![a, b] }
    }

    #[test]
    fn dlt_file_round_trips_exactly() {
        let text = format_dlt(&rig());
        assert_eq!(text.lines().count(), 11);
        assert_eq!(parse_dlt(Path::new("dlt.csv"), text.as_bytes()).unwrap(), rig());
        let text = format_dlt_with(&rig(), DltNotation::Exponent);
        assert!(text.starts_with("1.5e3,-1.2e3\n"), "{text}");
        assert_eq!(parse_dlt(Path::new("dlt.csv"), text.as_bytes()).unwrap(), rig());
    }

    #[test]
    fn camera_j_is_column_j() {
        // L4 (line 4) of camera 2 (column 2) is 600.
        let r = parse_dlt(Path::new("dlt.csv"), format_dlt(&rig()).as_bytes()).unwrap();
        assert_eq!(r.camera(2).unwrap().0[3], 6.0e2);
        assert_eq!(r.camera(1).unwrap().0[10], 0.5);
    }

    #[test]
    fn xypts_reads_both_header_styles() {
        let opts = TrackOptions { fps: Some(500.0), ..Default::default() };
        for (x, y) in [("X", "Y"), ("U", "V")] {
            let text = format!("pt1_cam1_{x},pt1_cam1_{y},pt1_CAM2_{x},pt1_Cam2_{y}\n1,2,3,4\nNaN,NaN,5,6\n");
            let r = parse_xypts(Path::new("xypts.csv"), text.as_bytes(), &opts).unwrap().read;
            assert_eq!((r.n_rows, r.n_missing), (4, 1));
            let Tracks::Image(v) = r.tracks else { panic!() };
            assert_eq!((v[0].frame, v[0].camera, v[0].u_px, v[0].v_px), (1, 1, 1.0, 2.0));
            assert_eq!((v[2].frame, v[2].camera, v[2].u_px, v[2].t_s), (2, 2, 5.0, 1.0 / 500.0));
            assert_eq!(v[0].t_s, 0.0, "the first row is at t = 0");
        }
    }
}
