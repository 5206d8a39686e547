//! A campaign folder as DLTdv and Argus users keep it: the main job's input
//! `fitcoupling TRIALS_DIR` (layout in `docs/formats.md`, "Campaign folder").
//!
//! ```text
//! TRIALS_DIR/
//!   craft.json              the craft (its "points" map DLTdv point names to markers)
//!   dlt.csv                 or DLTdv's *DLTcoefs.csv (11 rows × one column per camera)
//!   laser.csv               flight,t_s,energy_J; `flight` names a subfolder
//!   lab.json, cameras.json  optional, as beside a tracks file
//!   <trial>/                one subfolder per flight
//!     *xypts.csv            DLTdv/Argus 2D points (or *xyzpts.csv, 3D)
//!     *offsets.csv          optional: DLTdv's per-camera frame offsets
//! ```
//!
//! Flights are labelled by their folder names. Each gets a flight number:
//! the folder name itself when every name is an integer, else the number
//! that ends every name (`trial07` → 7) when those are distinct, else 1..n
//! in the natural order of the names. Flights are read in the order of their
//! numbers. A subfolder without an `*xypts.csv` or `*xyzpts.csv` (an output
//! folder, notes) is not a trial; one with two tracks files is an error.
//!
//! `*offsets.csv` (DLTdv's `cam1_offset,cam2_offset,…`, one row per frame
//! of the base camera, in frames) is applied as DLTdv 8 applies it
//! ([`apply_offsets`]): the integer part of an offset only aligns the
//! videos, which the rows already are; a fractional part f makes camera j's
//! point of row N the linear interpolation of its track at row N + f
//! (from rows N − 1, N and N + 1, extrapolating where N + 1 is missing),
//! before triangulation. The first and the last row are left as they are.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::io::cells::{Location, read_bytes};
use crate::io::checks::{ReadTracks, TrackOptions, TracksError};
use crate::io::dltdv::{
    DltdvError, DltdvTracks, SkippedPoint, Xypts, merge_skipped, parse_frame_table, parse_xypts_grid, xypts_tracks,
    xyzpts_tracks,
};
use crate::io::{IoError, write_atomic};
use crate::tracks::{Observation2d, Tracks};

/// The file name endings looked for (any case).
pub const XYPTS_SUFFIX: &str = "xypts.csv";
pub const XYZPTS_SUFFIX: &str = "xyzpts.csv";
pub const OFFSETS_SUFFIX: &str = "offsets.csv";
pub const DLTCOEFS_SUFFIX: &str = "dltcoefs.csv";

/// Why a campaign folder could not be used.
#[derive(Debug, thiserror::Error)]
pub enum TrialsError {
    #[error("{path}: cannot list the folder: {source}")]
    List { path: PathBuf, source: std::io::Error },
    #[error("{dir}: no trial: expected one subfolder per flight, each with an *xypts.csv (or *xyzpts.csv) file")]
    NoTrials { dir: PathBuf },
    #[error("{dir}: {names} all end in {suffix}; expected one such file")]
    Ambiguous { dir: PathBuf, suffix: &'static str, names: String },
    #[error("{dir}: trial {label:?} has {kind} tracks, but trial {first:?} has {first_kind}; expected one kind")]
    MixedKinds { dir: PathBuf, label: String, kind: &'static str, first: String, first_kind: &'static str },
    #[error("{path}: header, column {column:?}: expected cam1_offset, cam2_offset, … (DLTdv's offsets.csv)")]
    OffsetsHeader { path: PathBuf, column: String },
    #[error("{path}: {at}, field {field:?}: expected a finite frame offset, found {found:?}")]
    OffsetsCell { path: PathBuf, at: Location, field: String, found: String },
    #[error(
        "{path}: {found} rows of offsets for the {expected} rows of {tracks}; expected one row per frame \
         (as DLTdv writes it)"
    )]
    OffsetsRows { path: PathBuf, found: usize, expected: usize, tracks: PathBuf },
    #[error("{path}: camera {camera} of {tracks} has no column cam{camera}_offset; expected one per camera")]
    OffsetsCamera { path: PathBuf, camera: usize, tracks: PathBuf },
    #[error(transparent)]
    Dltdv(Box<DltdvError>),
}

impl From<DltdvError> for TrialsError {
    fn from(e: DltdvError) -> Self {
        TrialsError::Dltdv(Box::new(e))
    }
}

impl From<TracksError> for TrialsError {
    fn from(e: TracksError) -> Self {
        DltdvError::from(e).into()
    }
}

/// One flight's folder.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    /// The folder name: the flight's label everywhere.
    pub label: String,
    /// The flight number ([`flight_numbers`]).
    pub flight: u32,
    /// Its `*xypts.csv` or `*xyzpts.csv`.
    pub tracks: PathBuf,
    /// Whether `tracks` is an `*xyzpts.csv` (3D).
    pub is_3d: bool,
    /// Its `*offsets.csv`, if any.
    pub offsets: Option<PathBuf>,
}

/// A campaign folder, listed.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialsDir {
    pub dir: PathBuf,
    /// DLTdv's `*DLTcoefs.csv` in the folder (used where there is no `dlt.csv`).
    pub dlt: Option<PathBuf>,
    /// The trials in flight-number order.
    pub trials: Vec<Trial>,
}

impl TrialsDir {
    /// Flight number → label.
    pub fn labels(&self) -> BTreeMap<u32, String> {
        self.trials.iter().map(|t| (t.flight, t.label.clone())).collect()
    }

    /// The flight number of a label (a laser log's `flight` cell).
    pub fn flight_of(&self, label: &str) -> Option<u32> {
        self.trials.iter().find(|t| t.label == label).map(|t| t.flight)
    }

    /// The labels, comma-separated, for errors.
    pub fn label_list(&self) -> String {
        self.trials.iter().map(|t| t.label.as_str()).collect::<Vec<_>>().join(", ")
    }
}

fn list(dir: &Path) -> Result<Vec<(String, PathBuf)>, TrialsError> {
    let err = |source| TrialsError::List { path: dir.into(), source };
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).map_err(err)? {
        let e = e.map_err(err)?;
        out.push((e.file_name().to_string_lossy().into_owned(), e.path()));
    }
    out.sort();
    Ok(out)
}

/// The one file of `entries` whose name ends in `suffix` (any case).
fn one_ending(dir: &Path, entries: &[(String, PathBuf)], suffix: &'static str) -> Result<Option<PathBuf>, TrialsError> {
    let hits: Vec<&(String, PathBuf)> =
        entries.iter().filter(|(n, p)| n.to_ascii_lowercase().ends_with(suffix) && p.is_file()).collect();
    match hits.as_slice() {
        [] => Ok(None),
        [one] => Ok(Some(one.1.clone())),
        many => Err(TrialsError::Ambiguous {
            dir: dir.into(),
            suffix,
            names: many.iter().map(|h| h.0.as_str()).collect::<Vec<_>>().join(", "),
        }),
    }
}

/// List a campaign folder: its `*DLTcoefs.csv` and its trials.
pub fn scan(dir: &Path) -> Result<TrialsDir, TrialsError> {
    let entries = list(dir)?;
    let dlt = one_ending(dir, &entries, DLTCOEFS_SUFFIX)?;
    let mut found: Vec<(String, PathBuf, bool, Option<PathBuf>)> = Vec::new();
    for (name, path) in entries.iter().filter(|e| e.1.is_dir()) {
        let inner = list(path)?;
        // DLTdv exports both beside each other: the 2D points are the measurement.
        let xy = one_ending(path, &inner, XYPTS_SUFFIX)?;
        let xyz = one_ending(path, &inner, XYZPTS_SUFFIX)?;
        let (tracks, is_3d) = match (xy, xyz) {
            (Some(p), _) => (p, false),
            (None, Some(p)) => (p, true),
            (None, None) => continue,
        };
        found.push((name.clone(), tracks, is_3d, one_ending(path, &inner, OFFSETS_SUFFIX)?));
    }
    if found.is_empty() {
        return Err(TrialsError::NoTrials { dir: dir.into() });
    }
    if let Some(f) = found.iter().find(|f| f.2 != found[0].2) {
        let kind = |d: bool| if d { "3D (xyzpts.csv)" } else { "2D (xypts.csv)" };
        return Err(TrialsError::MixedKinds {
            dir: dir.into(),
            label: f.0.clone(),
            kind: kind(f.2),
            first: found[0].0.clone(),
            first_kind: kind(found[0].2),
        });
    }
    let labels: Vec<&str> = found.iter().map(|f| f.0.as_str()).collect();
    let numbers = flight_numbers(&labels);
    let mut trials: Vec<Trial> = found
        .into_iter()
        .zip(numbers)
        .map(|((label, tracks, is_3d, offsets), flight)| Trial { label, flight, tracks, is_3d, offsets })
        .collect();
    trials.sort_by_key(|t| t.flight);
    Ok(TrialsDir { dir: dir.into(), dlt, trials })
}

/// The digits that end `s`, as a number.
fn trailing_number(s: &str) -> Option<u32> {
    let digits = s.len() - s.trim_end_matches(|c: char| c.is_ascii_digit()).len();
    s[s.len() - digits..].parse().ok()
}

/// Natural order: runs of digits compare as numbers.
fn natural_cmp(a: &str, b: &str) -> std::cmp::Ordering {
    fn chunks(s: &str) -> Vec<(bool, &str)> {
        let mut out = Vec::new();
        let mut start = 0;
        let b = s.as_bytes();
        for i in 1..=b.len() {
            if i == b.len() || b[i].is_ascii_digit() != b[start].is_ascii_digit() {
                out.push((b[start].is_ascii_digit(), &s[start..i]));
                start = i;
            }
        }
        out
    }
    let key = |s| {
        chunks(s)
            .into_iter()
            .map(|(d, c)| if d { (c.trim_start_matches('0').len(), c.trim_start_matches('0'), c) } else { (0, c, c) })
            .collect::<Vec<_>>()
    };
    key(a).cmp(&key(b)).then_with(|| a.cmp(b))
}

/// The flight number of each label: the label itself when every label is an
/// integer, else the number ending each label when every one has a distinct
/// one, else 1..n in the natural order of the labels.
pub fn flight_numbers(labels: &[&str]) -> Vec<u32> {
    let distinct = |v: &[u32]| {
        let mut s = v.to_vec();
        s.sort_unstable();
        s.windows(2).all(|w| w[0] != w[1])
    };
    let whole: Option<Vec<u32>> = labels.iter().map(|l| l.parse::<u32>().ok()).collect();
    if let Some(v) = whole.filter(|v| distinct(v)) {
        return v;
    }
    let tail: Option<Vec<u32>> = labels.iter().map(|l| trailing_number(l)).collect();
    if let Some(v) = tail.filter(|v| distinct(v)) {
        return v;
    }
    let mut order: Vec<usize> = (0..labels.len()).collect();
    order.sort_by(|&a, &b| natural_cmp(labels[a], labels[b]));
    let mut out = vec![0; labels.len()];
    for (k, i) in order.into_iter().enumerate() {
        out[i] = k as u32 + 1;
    }
    out
}

/// DLTdv's `offsets.csv`: `offsets[row][camera − 1]`, in frames.
pub fn parse_offsets(path: &Path, bytes: &[u8]) -> Result<Vec<Vec<f64>>, TrialsError> {
    let table = std::str::from_utf8(bytes)
        .map_err(|e| DltdvError::NotText { path: path.into(), offset: e.valid_up_to() })?
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split(',').map(|c| c.trim().trim_matches('"').trim().to_string()).collect::<Vec<_>>())
        .collect::<Vec<_>>();
    let Some((header, rows)) = table.split_first() else {
        return Ok(Vec::new());
    };
    let mut cams = Vec::with_capacity(header.len());
    for (j, name) in header.iter().enumerate() {
        let lower = name.to_ascii_lowercase();
        let n = lower.strip_prefix("cam").and_then(|r| r.strip_suffix("_offset")).and_then(|n| n.parse::<usize>().ok());
        if n != Some(j + 1) {
            return Err(TrialsError::OffsetsHeader { path: path.into(), column: name.clone() });
        }
        cams.push(name);
    }
    let mut out = Vec::with_capacity(rows.len());
    for (r, cells) in rows.iter().enumerate() {
        if cells.len() != header.len() {
            return Err(DltdvError::RowLength {
                path: path.into(),
                row: r + 1,
                found: cells.len(),
                expected: header.len(),
            }
            .into());
        }
        let mut row = Vec::with_capacity(cells.len());
        for (j, c) in cells.iter().enumerate() {
            // DLTdv writes 0 for "no offset"; an empty or NaN cell reads as 0 too.
            let v = if c.is_empty() || c.eq_ignore_ascii_case("nan") { Ok(0.0) } else { c.parse::<f64>() };
            match v {
                Ok(v) if v.is_finite() => row.push(v),
                _ => {
                    return Err(TrialsError::OffsetsCell {
                        path: path.into(),
                        at: Location::Row(r + 1),
                        field: cams[j].clone(),
                        found: c.clone(),
                    });
                }
            }
        }
        out.push(row);
    }
    Ok(out)
}

/// Apply DLTdv's frame offsets to a grid as DLTdv 8 does before its 3D
/// reconstruction: for each row N (not the first or the last) and camera j
/// with f = offset mod 1 ≠ 0, each digitised point of camera j in row N is
/// replaced by the piecewise-linear interpolation of its (u, v) over rows
/// N − 1, N, N + 1 (those digitised) at row N + f, extrapolated from N − 1
/// and N where N + 1 is missing; left as it is where only row N is
/// digitised. Reads the rows as they were (no row sees another's update).
pub fn apply_offsets(grid: &mut Xypts, offsets: &[Vec<f64>], path: &Path, tracks: &Path) -> Result<(), TrialsError> {
    let n = grid.n_rows();
    if offsets.len() < n {
        return Err(TrialsError::OffsetsRows {
            path: path.into(),
            found: offsets.len(),
            expected: n,
            tracks: tracks.into(),
        });
    }
    if let Some(w) = offsets.first().map(Vec::len)
        && w < grid.n_cameras
    {
        return Err(TrialsError::OffsetsCamera { path: path.into(), camera: w + 1, tracks: tracks.into() });
    }
    let raw = grid.uv_px.clone();
    for (r, row) in grid.uv_px.iter_mut().enumerate().take(n.saturating_sub(1)).skip(1) {
        for (j, off) in offsets[r].iter().enumerate().take(grid.n_cameras) {
            let f = off.rem_euclid(1.0);
            if f == 0.0 {
                continue;
            }
            for (p, point) in row.iter_mut().enumerate() {
                let at = |k: usize| raw[k][p][j];
                let ok = |k: usize| at(k)[1].is_finite();
                if !ok(r) {
                    continue;
                }
                // The segment that holds (or, extrapolating, continues to) row r + f.
                let (a, b, x) = if ok(r + 1) {
                    (at(r), at(r + 1), f)
                } else if ok(r - 1) {
                    (at(r - 1), at(r), 1.0 + f)
                } else {
                    continue;
                };
                point[j] = [a[0] + x * (b[0] - a[0]), a[1] + x * (b[1] - a[1])];
            }
        }
    }
    Ok(())
}

/// A campaign folder's tracks, every trial read, with its points skipped.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialsTracks {
    pub read: ReadTracks,
    pub skipped: Vec<SkippedPoint>,
}

/// A 2D trial's `xypts.csv` as a grid, with its offsets applied.
pub fn read_trial_grid(trial: &Trial) -> Result<Xypts, TrialsError> {
    let mut grid = parse_xypts_grid(&trial.tracks, &read_bytes(&trial.tracks).map_err(TracksError::from)?)?;
    if let Some(p) = &trial.offsets {
        let offsets = parse_offsets(p, &read_bytes(p).map_err(TracksError::from)?)?;
        apply_offsets(&mut grid, &offsets, p, &trial.tracks)?;
    }
    Ok(grid)
}

/// Read one trial as flight `trial.flight`: its tracks, with its offsets applied.
pub fn read_trial(trial: &Trial, opts: &TrackOptions) -> Result<DltdvTracks, TrialsError> {
    if trial.is_3d {
        let table = parse_frame_table(&trial.tracks, &read_bytes(&trial.tracks).map_err(TracksError::from)?)?;
        return Ok(xyzpts_tracks(&trial.tracks, &table, opts, trial.flight)?);
    }
    Ok(xypts_tracks(&trial.tracks, &read_trial_grid(trial)?, opts, trial.flight)?)
}

/// Read every trial, in flight order, into one set of tracks.
pub fn read_trials(dir: &TrialsDir, opts: &TrackOptions) -> Result<TrialsTracks, TrialsError> {
    let mut all: Option<Tracks> = None;
    let (mut n_rows, mut n_missing) = (0, 0);
    let mut skipped = Vec::new();
    for t in &dir.trials {
        let one = read_trial(t, opts)?;
        n_rows += one.read.n_rows;
        n_missing += one.read.n_missing;
        merge_skipped(&mut skipped, one.skipped);
        match (&mut all, one.read.tracks) {
            (None, t) => all = Some(t),
            (Some(Tracks::Image(a)), Tracks::Image(b)) => a.extend(b),
            (Some(Tracks::Lab(a)), Tracks::Lab(b)) => a.extend(b),
            // `scan` refuses a folder of mixed kinds.
            (Some(_), _) => unreachable!("the trials are all 2D or all 3D"),
        }
    }
    let tracks = all.ok_or_else(|| TrialsError::NoTrials { dir: dir.dir.clone() })?;
    Ok(TrialsTracks { read: ReadTracks { tracks, n_rows, n_missing }, skipped })
}

/// The text of a DLTdv `xypts.csv` of one flight's 2D observations: the
/// columns `{point}_cam{j}_X,{point}_cam{j}_Y` for each (point, marker) of
/// `points` and camera 1..`n_cameras`, data row N the observations of frame
/// N − 1 (row 1 is frame 0, so that the DLTdv time base (N − 1)/fps gives
/// t_s = frame/fps), every frame up to the last, `NaN` where not seen;
/// shortest round-trip decimals. Observations of other markers, or of
/// negative frames, are not written.
pub fn format_xypts(obs: &[Observation2d], points: &[(String, String)], n_cameras: usize) -> String {
    let n_frames = obs.iter().map(|o| o.frame + 1).max().unwrap_or(0).max(0) as usize;
    let width = 2 * n_cameras * points.len();
    let mut grid = vec![vec![f64::NAN; width]; n_frames];
    for o in obs {
        let Some(p) = points.iter().position(|(_, m)| *m == o.marker) else { continue };
        if o.frame < 0 || o.camera == 0 || o.camera as usize > n_cameras {
            continue;
        }
        let c = 2 * (p * n_cameras + o.camera as usize - 1);
        grid[o.frame as usize][c] = o.u_px;
        grid[o.frame as usize][c + 1] = o.v_px;
    }
    let header: Vec<String> = points
        .iter()
        .flat_map(|(p, _)| (1..=n_cameras).flat_map(move |j| ["X", "Y"].map(|a| format!("{p}_cam{j}_{a}"))))
        .collect();
    let mut s = header.join(",");
    s.push('\n');
    for row in grid {
        let cells: Vec<String> =
            row.iter().map(|v| if v.is_finite() { format!("{v:?}") } else { "NaN".into() }).collect();
        s.push_str(&cells.join(","));
        s.push('\n');
    }
    s
}

/// Write one flight as the trial `dir/label/`: `{label}xypts.csv`
/// ([`format_xypts`]) and `{label}offsets.csv` of zeros (the rows are
/// synchronous), both atomically.
pub fn write_trial(
    dir: &Path,
    label: &str,
    obs: &[Observation2d],
    points: &[(String, String)],
    n_cameras: usize,
) -> Result<(), IoError> {
    let trial = dir.join(label);
    std::fs::create_dir_all(&trial).map_err(|source| IoError::Io { path: trial.clone(), source })?;
    let xy = format_xypts(obs, points, n_cameras);
    let n_rows = xy.lines().count().saturating_sub(1);
    write_atomic(&trial.join(format!("{label}{XYPTS_SUFFIX}")), xy.as_bytes())?;
    let header: Vec<String> = (1..=n_cameras).map(|j| format!("cam{j}_offset")).collect();
    let mut offsets = header.join(",") + "\n";
    offsets.push_str(&(vec!["0"; n_cameras].join(",") + "\n").repeat(n_rows));
    write_atomic(&trial.join(format!("{label}{OFFSETS_SUFFIX}")), offsets.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flight_numbers_follow_the_names() {
        assert_eq!(flight_numbers(&["3", "1", "12"]), [3, 1, 12]);
        assert_eq!(flight_numbers(&["trial07", "trial1", "trial10"]), [7, 1, 10]);
        // Repeated trailing numbers: natural order instead.
        assert_eq!(flight_numbers(&["b1", "a1", "a10", "a2"]), [4, 1, 3, 2]);
        assert_eq!(flight_numbers(&["west", "east"]), [2, 1]);
    }

    fn grid(u: &[[f64; 2]]) -> Xypts {
        // One point, two cameras: camera 1 at u = row, camera 2 as given.
        Xypts {
            points: vec!["pt1".into()],
            n_cameras: 2,
            columns: vec![(0, 1, "pt1_cam1_X".into()), (0, 2, "pt1_cam2_X".into())],
            uv_px: u.iter().enumerate().map(|(r, c2)| vec![vec![[r as f64, r as f64], *c2]]).collect(),
        }
    }

    #[test]
    fn fractional_offsets_interpolate_the_camera_as_dltdv_8_does() {
        // Camera 2 exposes 0.25 frame early: its row-N point is its track at row N − 0.25.
        let f = 0.25;
        let track = |x: f64| [100.0 + 4.0 * x, 50.0 - 2.0 * x];
        let mut g = grid(&(0..6).map(|r| track(r as f64 - f)).collect::<Vec<_>>());
        g.uv_px[4][0][1] = [f64::NAN; 2]; // row 5 not digitised in camera 2
        let offsets = vec![vec![0.0, 3.0 + f]; 6];
        apply_offsets(&mut g, &offsets, Path::new("o.csv"), Path::new("x.csv")).unwrap();
        for r in 1..5 {
            if r == 4 {
                assert!(g.uv_px[r][0][1][0].is_nan(), "a missing point stays missing");
                continue;
            }
            // Interpolated (row 3 extrapolated from rows 2 and 3) to the base camera's time: exact on a linear track.
            let want = track(r as f64);
            for k in 0..2 {
                assert!((g.uv_px[r][0][1][k] - want[k]).abs() < 1e-12, "row {r}: {:?} vs {want:?}", g.uv_px[r][0][1]);
            }
            assert_eq!(g.uv_px[r][0][0], [r as f64, r as f64], "camera 1 has no offset");
        }
        // The first and last rows are left as recorded (DLTdv has no neighbour row there).
        assert_eq!(g.uv_px[0][0][1], track(-f));
        assert_eq!(g.uv_px[5][0][1], track(5.0 - f));
    }

    #[test]
    fn integer_offsets_change_nothing_and_bad_files_are_named() {
        let mut g = grid(&[[1.0, 2.0], [3.0, 4.0], [5.0, 7.0]]);
        let before = g.clone();
        apply_offsets(&mut g, &vec![vec![0.0, -2.0]; 3], Path::new("o.csv"), Path::new("x.csv")).unwrap();
        assert_eq!(g, before);
        let e = apply_offsets(&mut g, &vec![vec![0.0, 1.5]; 2], Path::new("o.csv"), Path::new("x.csv")).unwrap_err();
        assert!(e.to_string().contains("2 rows of offsets for the 3 rows"), "{e}");
        let p = Path::new("t1offsets.csv");
        assert_eq!(
            parse_offsets(p, b"cam1_offset,cam2_offset\n0,1.5\n0.000000,NaN\n").unwrap(),
            [[0.0, 1.5], [0.0, 0.0]]
        );
        let e = parse_offsets(p, b"cam1_offset,cam3_offset\n0,1\n").unwrap_err().to_string();
        assert!(e.contains("t1offsets.csv") && e.contains("cam3_offset"), "{e}");
        let e = parse_offsets(p, b"cam1_offset,cam2_offset\n0,soon\n").unwrap_err().to_string();
        assert!(e.contains("row 1") && e.contains("cam2_offset") && e.contains("soon"), "{e}");
    }
}
