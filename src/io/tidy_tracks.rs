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
//! The checks shared by every track reader (tidy, DLTdv, MCAP) are in
//! [`crate::io::checks`] (re-exported here); rows are numbered from 1 over
//! the data rows (the header is not a row; CSV row N is line N + 1).

use std::path::Path;

use crate::io::cells::{Cell, Location, read_bytes, read_cells};
pub use crate::io::checks::{HEADER_2D, HEADER_3D, ReadTracks, TrackKind, TrackOptions, TracksError, parse_marker_map};
use crate::io::checks::{RawObs, assemble, check_fps};
use crate::io::table_file::TableFormat;
use crate::table::{ColumnData, Table, TableError};
use crate::tracks::Observation2d;

/// 2D observations as a tidy table ([`HEADER_2D`]'s columns, in that
/// order), to be written with [`crate::io::table_file::write_table`] (CSV or
/// Parquet by extension).
pub fn image_tracks_table(obs: &[Observation2d]) -> Result<Table, TableError> {
    let mut tab = Table::new();
    tab.push("flight", ColumnData::I64(obs.iter().map(|o| o.flight as i64).collect()))?;
    tab.push("frame", ColumnData::I64(obs.iter().map(|o| o.frame).collect()))?;
    tab.push("t_s", ColumnData::F64(obs.iter().map(|o| o.t_s).collect()))?;
    tab.push("camera", ColumnData::I64(obs.iter().map(|o| o.camera as i64).collect()))?;
    tab.push("marker", ColumnData::Str(obs.iter().map(|o| o.marker.clone()).collect()))?;
    tab.push("u_px", ColumnData::F64(obs.iter().map(|o| o.u_px).collect()))?;
    tab.push("v_px", ColumnData::F64(obs.iter().map(|o| o.v_px).collect()))?;
    Ok(tab)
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
    let layout = Layout::new(path, &t.names, opts)?;
    let mut raw = Vec::with_capacity(t.n_rows);
    for i in 0..t.n_rows {
        raw.push(layout.row(path, i, |c| t.columns[c].get(i))?);
    }
    assemble(path, layout.kind, raw, opts)
}

/// Where the columns of a tidy table are, checked against its header.
#[derive(Debug, Clone)]
pub(crate) struct Layout {
    pub kind: TrackKind,
    pub flight: Option<usize>,
    frame: Option<usize>,
    time: Option<usize>,
    camera: Option<usize>,
    marker: Option<usize>,
    xyz: Vec<(&'static str, usize)>,
}

impl Layout {
    /// The kind of tracks from the column `names`, with the checks of the
    /// header: the coordinate columns, and `frame`/`t_s` or a frame rate.
    pub fn new(path: &Path, names: &[String], opts: &TrackOptions) -> Result<Layout, TracksError> {
        let col = |c: &str| names.iter().position(|n| n == c);
        let has = |c: &str| col(c).is_some();
        let kind = if has("camera") || has("u_px") || has("v_px") {
            TrackKind::Image
        } else if has("x_m") || has("y_m") || has("z_m") {
            TrackKind::Lab
        } else {
            return Err(TracksError::UnknownLayout { path: path.into(), found: names.join(",") });
        };
        let (kname, coords): (&str, &[&str]) = match kind {
            TrackKind::Image => ("2D", &["camera", "marker", "u_px", "v_px"]),
            TrackKind::Lab => ("3D", &["marker", "x_m", "y_m", "z_m"]),
        };
        let missing = |column: &str| TracksError::MissingColumn {
            path: path.into(),
            column: column.into(),
            kind: kname,
            expected: format!("{} (flight optional; frame or t_s optional with a frame rate)", kind.header()),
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
        let value_names: &[&'static str] = match kind {
            TrackKind::Image => &["u_px", "v_px"],
            TrackKind::Lab => &["x_m", "y_m", "z_m"],
        };
        Ok(Layout {
            kind,
            flight: col("flight"),
            frame: col("frame"),
            time: col("t_s"),
            camera: col("camera"),
            marker: col("marker"),
            xyz: value_names.iter().filter_map(|c| col(c).map(|v| (*c, v))).collect(),
        })
    }

    /// The flight number of a row (1 without a `flight` column).
    pub fn flight(cell: Option<Cell<'_>>) -> Result<u32, String> {
        match cell {
            None => Ok(1),
            Some(c) => {
                let v = c.int()?;
                u32::try_from(v).map_err(|_| v.to_string())
            }
        }
    }

    /// Data row `i` (0-based), its cells from `cell(column index)`.
    pub fn row<'c>(&self, path: &Path, i: usize, cell: impl Fn(usize) -> Cell<'c>) -> Result<RawObs, TracksError> {
        let cell_err = |field: &str, expected: &'static str, found: String| TracksError::Cell {
            path: path.into(),
            at: Location::Row(i + 1),
            field: field.into(),
            expected,
            found,
        };
        let flight = Layout::flight(self.flight.map(&cell))
            .map_err(|f| cell_err("flight", "a non-negative integer flight number", f))?;
        let frame = self
            .frame
            .map(|c| cell(c).int().map_err(|f| cell_err("frame", "an integer frame number", f)))
            .transpose()?;
        let t_s = self
            .time
            .map(|c| cell(c).finite().map_err(|f| cell_err("t_s", "a finite time in seconds", f)))
            .transpose()?;
        let camera = self
            .camera
            .map(|c| {
                let v = cell(c).int().map_err(|f| cell_err("camera", "a camera number 1..n", f))?;
                u32::try_from(v).map_err(|_| cell_err("camera", "a camera number 1..n", v.to_string()))
            })
            .transpose()?;
        let marker = self.marker.map(|c| cell(c).text()).unwrap_or_default();
        if marker.is_empty() {
            return Err(cell_err("marker", "a marker name", String::new()));
        }
        let mut p = [f64::NAN; 3];
        for (k, (field, c)) in self.xyz.iter().enumerate() {
            let expected =
                if self.kind == TrackKind::Image { "a pixel coordinate or NaN" } else { "a position in m or NaN" };
            let v = cell(*c).num().map_err(|f| cell_err(field, expected, f))?;
            if v.is_infinite() {
                return Err(cell_err(field, expected, v.to_string()));
            }
            p[k] = v;
        }
        Ok(RawObs { at: Location::Row(i + 1), flight, frame, t_s, camera, marker, xyz: p })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tracks::Tracks;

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
        assert!(e.contains("t_s") && e.contains("frame rate"), "{e}");
    }

    #[test]
    fn marker_map_parses_and_rejects() {
        let m = parse_marker_map("pt1=A1, pt2=A2").unwrap();
        assert_eq!(m["pt2"], "A2");
        assert!(parse_marker_map("pt1").is_err());
        assert!(parse_marker_map("pt1=A1,pt1=A2").is_err());
    }
}
