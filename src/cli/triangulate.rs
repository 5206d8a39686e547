//! `fitcoupling triangulate`: 2D tracks (DLTdv/Argus `xypts.csv`, tidy
//! CSV/Parquet, MCAP) + DLT coefficients → DLTdv's `xyzpts.csv` and
//! `xyzres.csv`, or tidy 3D tracks, so that a reconstruction can be checked
//! against DLTdv's (paper §3.A: the stereoscopic view of the markers).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};

use fitcoupling::camera::Rig;
use fitcoupling::camera::lens::CameraProfiles;
use fitcoupling::ingest::tracks::Tracks;
use fitcoupling::ingest::triangulate::{GridReconstruction, Method, reconstruct_grid};
use fitcoupling::io::dltdv::{FrameTable, Xypts, read_dlt, read_xypts_grid, write_frame_table};
use fitcoupling::io::ensure_not_input;
use fitcoupling::io::lens_profiles::read_cameras;
use fitcoupling::io::mcap::read_mcap;
use fitcoupling::io::sidecar::{CAMERAS_SIDECAR, DLT_SIDECAR, beside};
use fitcoupling::io::table_file::write_table;
use fitcoupling::io::tidy_tracks::{TrackOptions, read_tidy};
use fitcoupling::io::track_formats::{TrackFormat, detect_format};
use fitcoupling::io::trials::{TrialsDir, read_trial_grid, scan};
use fitcoupling::table::{ColumnData, Table};

/// How each point is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodArg {
    /// DLTdv's unweighted linear least squares (dlt_reconstruct): agrees with DLTdv.
    Dltdv,
    /// Ours: least squares in pixels (each camera's equations divided by its
    /// DLT denominator), as the ingest triangulates.
    Weighted,
}

/// The layout of the output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OutFormat {
    /// DLTdv's xyzpts.csv: one row per frame, {point}_X,{point}_Y,{point}_Z.
    Dltdv,
    /// Tidy 3D tracks: flight,frame,t_s,marker,x_m,y_m,z_m,residual_px,n_cams.
    Tidy,
}

/// Triangulate 2D tracks with DLT coefficients, as DLTdv does.
///
/// Writes DLTdv's xyzpts.csv (NaN where fewer than 2 cameras see a point)
/// and, with --residuals, xyzres.csv (DLTdv's residual √(Σ reprojection
/// error²/(2n − 3)), n cameras); or tidy 3D tracks with --format tidy or a
/// .parquet output. Prints per-camera RMS reprojection errors and the points
/// whose residual exceeds --misclick-px on stderr.
///
/// Time base of xypts.csv: row N is frame N at t = --t0-s + (N − 1)/fps.
/// A campaign folder (one subfolder per flight with its xypts.csv, see
/// docs/formats.md) gives tidy 3D tracks of every trial, flight by folder,
/// with each trial's offsets.csv applied as DLTdv 8 applies it.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// 2D tracks: xypts.csv, a campaign folder of trials, tidy CSV/Parquet (u_px, v_px) or .mcap.
    pub tracks: PathBuf,
    /// DLT coefficient file, 11 rows × n_cams (default: dlt.csv beside TRACKS, or a campaign folder's *DLTcoefs.csv).
    #[arg(long)]
    pub dlt: Option<PathBuf>,
    /// Output: xyzpts.csv (DLTdv layout) or tidy CSV/Parquet.
    #[arg(long)]
    pub out: PathBuf,
    /// Also write DLTdv's xyzres.csv (DLTdv layout only).
    #[arg(long)]
    pub residuals: Option<PathBuf>,
    /// Output layout (default: tidy for .parquet, else DLTdv).
    #[arg(long, value_enum)]
    pub format: Option<OutFormat>,
    /// Solution method.
    #[arg(long, value_enum, default_value = "dltdv")]
    pub method: MethodArg,
    /// Frame rate, Hz (for t_s in the tidy output of an xypts.csv, and tidy inputs without t_s).
    #[arg(long)]
    pub fps: Option<f64>,
    /// Time of the first xypts.csv row in the laser log's clock, s (default 0).
    #[arg(long, allow_hyphen_values = true)]
    pub t0_s: Option<f64>,
    /// Lens profiles, fitcoupling-cameras/1 (default: cameras.json beside TRACKS, if any).
    #[arg(long)]
    pub cameras: Option<PathBuf>,
    /// A point whose DLTdv residual exceeds this is listed as a possible mis-click, px.
    #[arg(long, default_value_t = 3.0)]
    pub misclick_px: f64,
}

/// One row of a grid: `[point][camera − 1]` → (u, v), px.
type PixelRow = Vec<Vec<[f64; 2]>>;

/// The points of one input as a grid, with where each row came from.
struct Grid {
    points: Vec<String>,
    /// (flight, frame, t_s) of each row; t_s NaN when unknown.
    rows: Vec<(u32, i64, f64)>,
    uv_px: Vec<PixelRow>,
}

/// xypts.csv → grid, undistorted cell by cell (errors name the row and column).
fn grid_from_xypts(a: &Args, rig: &Rig, dlt: &Path, lens: Option<&CameraProfiles>) -> anyhow::Result<Grid> {
    let mut x = read_xypts_grid(&a.tracks)?;
    x.check_cameras(&a.tracks, rig, dlt)?;
    undistort_xypts(&mut x, &a.tracks, lens)?;
    let t0 = a.t0_s.unwrap_or(0.0);
    let t = |r: usize| a.fps.map_or(f64::NAN, |f| t0 + r as f64 / f);
    let rows = (0..x.n_rows()).map(|r| (1, r as i64 + 1, t(r))).collect();
    Ok(Grid { points: x.points, rows, uv_px: x.uv_px })
}

/// A campaign folder → one grid: each trial's rows as its flight (offsets
/// applied, undistorted), the points of every trial in order of appearance.
fn grid_from_trials(
    a: &Args,
    trials: &TrialsDir,
    rig: &Rig,
    dlt: &Path,
    lens: Option<&CameraProfiles>,
) -> anyhow::Result<Grid> {
    let t0 = a.t0_s.unwrap_or(0.0);
    let mut out = Grid { points: Vec::new(), rows: Vec::new(), uv_px: Vec::new() };
    for trial in &trials.trials {
        if trial.is_3d {
            bail!("{}: already 3D (xyzpts.csv); triangulate needs 2D trials (xypts.csv)", trial.tracks.display());
        }
        let mut x = read_trial_grid(trial)?;
        x.check_cameras(&trial.tracks, rig, dlt)?;
        undistort_xypts(&mut x, &trial.tracks, lens)?;
        let index: Vec<usize> = x
            .points
            .iter()
            .map(|p| match out.points.iter().position(|q| q == p) {
                Some(i) => i,
                None => {
                    out.points.push(p.clone());
                    out.points.len() - 1
                }
            })
            .collect();
        for (r, row) in x.uv_px.into_iter().enumerate() {
            let mut g = vec![vec![[f64::NAN; 2]; rig.n_cameras()]; out.points.len()];
            for (p, per_cam) in row.into_iter().enumerate() {
                g[index[p]] = per_cam;
            }
            out.rows.push((trial.flight, r as i64 + 1, a.fps.map_or(f64::NAN, |f| t0 + r as f64 / f)));
            out.uv_px.push(g);
        }
    }
    let n = out.points.len();
    for g in &mut out.uv_px {
        g.resize(n, vec![[f64::NAN; 2]; rig.n_cameras()]);
    }
    Ok(out)
}

/// Undistort an xypts grid in place, cell by cell (errors name the row and column).
fn undistort_xypts(x: &mut Xypts, path: &Path, lens: Option<&CameraProfiles>) -> anyhow::Result<()> {
    if let Some(lens) = lens {
        for (r, row) in x.uv_px.iter_mut().enumerate() {
            for (p, per_cam) in row.iter_mut().enumerate() {
                for (c, uv) in per_cam.iter_mut().enumerate() {
                    let cam = c as u32 + 1;
                    if let Some(l) = lens.get(cam) {
                        let col = x.columns.iter().find(|k| k.0 == p && k.1 == cam).map_or("", |k| k.2.as_str());
                        let (u, v) =
                            l.undistort(uv[0], uv[1], || format!("{}: row {}, column {col:?}", path.display(), r + 1))?;
                        *uv = [u, v];
                    }
                }
            }
        }
    }
    Ok(())
}

/// Tidy or MCAP 2D tracks → grid, one row per (flight, frame) present.
fn grid_from_tracks(tracks: Tracks, n_cameras: usize) -> anyhow::Result<Grid> {
    let Tracks::Image(obs) = tracks else {
        bail!("the tracks are already 3D (x_m, y_m, z_m); triangulate needs 2D tracks (camera, u_px, v_px)");
    };
    // Points in natural order (pt2 before pt10), as DLTdv numbers them.
    let mut points: Vec<String> = Vec::new();
    for o in &obs {
        if !points.contains(&o.marker) {
            points.push(o.marker.clone());
        }
    }
    points.sort_by_cached_key(|m| {
        let stem = m.trim_end_matches(|c: char| c.is_ascii_digit());
        (stem.to_string(), m[stem.len()..].parse::<u64>().unwrap_or(0), m.clone())
    });
    let mut rows: BTreeMap<(u32, i64), (f64, PixelRow)> = BTreeMap::new();
    for o in &obs {
        let p = points.iter().position(|m| *m == o.marker).unwrap_or(0);
        let e = rows
            .entry((o.flight, o.frame))
            .or_insert_with(|| (o.t_s, vec![vec![[f64::NAN; 2]; n_cameras]; points.len()]));
        e.1.resize(points.len(), vec![[f64::NAN; 2]; n_cameras]);
        if let Some(slot) = e.1[p].get_mut(o.camera as usize - 1) {
            *slot = [o.u_px, o.v_px];
        }
    }
    let mut out = Grid { points, rows: Vec::new(), uv_px: Vec::new() };
    for ((flight, frame), (t, mut g)) in rows {
        g.resize(out.points.len(), vec![[f64::NAN; 2]; n_cameras]);
        out.rows.push((flight, frame, t));
        out.uv_px.push(g);
    }
    Ok(out)
}

fn dltdv_tables(grid: &Grid, rec: &GridReconstruction) -> anyhow::Result<(FrameTable, FrameTable)> {
    if grid.rows.iter().any(|r| r.0 != grid.rows[0].0) {
        bail!("the tracks hold several flights; DLTdv's xyzpts.csv holds one: use --format tidy");
    }
    // One row per frame, from the first frame to the last (DLTdv writes every frame).
    let (first, last) = match (grid.rows.first(), grid.rows.last()) {
        (Some(a), Some(b)) => (a.1, b.1),
        _ => (0, -1),
    };
    let names = grid.points.iter().flat_map(|p| ["X", "Y", "Z"].map(|a| format!("{p}_{a}"))).collect();
    let res_names = grid.points.iter().map(|p| format!("{p}_dltres")).collect();
    let n = (last - first + 1).max(0) as usize;
    let mut xyz = vec![vec![f64::NAN; 3 * grid.points.len()]; n];
    let mut res = vec![vec![f64::NAN; grid.points.len()]; n];
    for (r, (_, frame, _)) in grid.rows.iter().enumerate() {
        let i = (frame - first) as usize;
        for (p, pt) in rec.points[r].iter().enumerate() {
            if let Some(pt) = pt {
                xyz[i][3 * p..3 * p + 3].copy_from_slice(pt.position_m.as_slice());
                res[i][p] = pt.residual_px;
            }
        }
    }
    Ok((FrameTable { names, rows: xyz }, FrameTable { names: res_names, rows: res }))
}

fn tidy_table(grid: &Grid, rec: &GridReconstruction) -> anyhow::Result<Table> {
    let (mut fl, mut fr, mut t, mut m, mut x, mut y, mut z, mut res, mut n) =
        (vec![], vec![], vec![], vec![], vec![], vec![], vec![], vec![], vec![]);
    for (r, (flight, frame, t_s)) in grid.rows.iter().enumerate() {
        if !t_s.is_finite() {
            bail!("tidy output needs times: give --fps (xypts.csv row {} has no t_s)", r + 1);
        }
        for (p, pt) in rec.points[r].iter().enumerate() {
            if let Some(pt) = pt {
                fl.push(*flight as i64);
                fr.push(*frame);
                t.push(*t_s);
                m.push(grid.points[p].clone());
                x.push(pt.position_m.x);
                y.push(pt.position_m.y);
                z.push(pt.position_m.z);
                res.push(pt.residual_px);
                n.push(pt.n_cameras as i64);
            }
        }
    }
    let mut tab = Table::new();
    tab.push("flight", ColumnData::I64(fl))?;
    tab.push("frame", ColumnData::I64(fr))?;
    tab.push("t_s", ColumnData::F64(t))?;
    tab.push("marker", ColumnData::Str(m))?;
    tab.push("x_m", ColumnData::F64(x))?;
    tab.push("y_m", ColumnData::F64(y))?;
    tab.push("z_m", ColumnData::F64(z))?;
    tab.push("residual_px", ColumnData::F64(res))?;
    tab.push("n_cams", ColumnData::I64(n))?;
    Ok(tab)
}

fn summary(grid: &Grid, rec: &GridReconstruction, misclick_px: f64) {
    let n_pts: usize = rec.points.iter().map(|r| r.iter().filter(|p| p.is_some()).count()).sum();
    let total = grid.rows.len() * grid.points.len();
    eprintln!(
        "triangulated {n_pts} of {total} points ({} frames × {} points); {} with parallel rays",
        grid.rows.len(),
        grid.points.len(),
        rec.degenerate
    );
    for (c, (rms, k)) in rec.camera_rms_px.iter().zip(&rec.camera_points).enumerate() {
        eprintln!("  camera {}: RMS reprojection error {rms:.3} px over {k} points", c + 1);
    }
    let mut bad = Vec::new();
    for (r, row) in rec.points.iter().enumerate() {
        for (p, pt) in row.iter().enumerate() {
            if let Some(pt) = pt.filter(|pt| pt.residual_px > misclick_px) {
                bad.push((grid.rows[r], &grid.points[p], pt.residual_px));
            }
        }
    }
    if bad.is_empty() {
        eprintln!("no point has a residual above {misclick_px} px");
    } else {
        eprintln!("{} possible mis-clicks (residual > {misclick_px} px):", bad.len());
        for ((flight, frame, _), p, res) in bad.iter().take(50) {
            eprintln!("  flight {flight}, frame {frame}, point {p}: {res:.2} px");
        }
        if bad.len() > 50 {
            eprintln!("  … and {} more", bad.len() - 50);
        }
    }
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let trials = if a.tracks.is_dir() { Some(scan(&a.tracks)?) } else { None };
    let found = beside(&a.tracks, DLT_SIDECAR).or_else(|| trials.as_ref().and_then(|t| t.dlt.clone()));
    let dlt = match a.dlt.clone().or(found) {
        Some(d) => d,
        None => {
            bail!("{}: no DLT coefficients: give --dlt, or put {DLT_SIDECAR} beside the tracks", a.tracks.display())
        }
    };
    let rig = read_dlt(&dlt)?;
    let cameras = a.cameras.clone().or_else(|| beside(&a.tracks, CAMERAS_SIDECAR));
    let lens = cameras.as_deref().map(read_cameras).transpose()?;
    let mut inputs: Vec<&Path> = vec![&a.tracks, &dlt];
    inputs.extend(cameras.as_deref());
    ensure_not_input(&a.out, &inputs)?;
    if let Some(r) = &a.residuals {
        ensure_not_input(r, &inputs)?;
    }
    let is_parquet = a.out.extension().is_some_and(|e| e.eq_ignore_ascii_case("parquet"));
    let format = a.format.unwrap_or(if is_parquet { OutFormat::Tidy } else { OutFormat::Dltdv });
    if format == OutFormat::Tidy && a.residuals.is_some() {
        bail!("--residuals writes DLTdv's xyzres.csv; the tidy output has a residual_px column already");
    }
    let grid = match detect_format(&a.tracks)? {
        TrackFormat::Trials => {
            let t = trials.as_ref().expect("a folder is scanned above");
            grid_from_trials(&a, t, &rig, &dlt, lens.as_ref())?
        }
        TrackFormat::Dltdv => grid_from_xypts(&a, &rig, &dlt, lens.as_ref())?,
        f => {
            if a.t0_s.is_some() {
                bail!("--t0-s: only for DLTdv/Argus xypts.csv tracks (tidy and MCAP tracks carry their own t_s)");
            }
            let opts = TrackOptions {
                fps: a.fps,
                n_cameras: Some(rig.n_cameras()),
                dlt_path: Some(dlt.clone()),
                ..Default::default()
            };
            let mut tracks = if f == TrackFormat::Mcap {
                read_mcap(&a.tracks, &opts)?.tracks.tracks
            } else {
                read_tidy(&a.tracks, &opts).map_err(super::ingest::hinted)?.tracks
            };
            if let Some(lens) = &lens {
                lens.undistort_tracks(&mut tracks, &a.tracks)?;
            }
            grid_from_tracks(tracks, rig.n_cameras())?
        }
    };
    let method = match a.method {
        MethodArg::Dltdv => Method::Dltdv,
        MethodArg::Weighted => Method::Weighted,
    };
    let rec = reconstruct_grid(&rig, &grid.uv_px, method);
    match format {
        OutFormat::Dltdv => {
            let (xyz, res) = dltdv_tables(&grid, &rec)?;
            write_frame_table(&a.out, &xyz)?;
            if let Some(r) = &a.residuals {
                write_frame_table(r, &res)?;
            }
        }
        OutFormat::Tidy => write_table(&a.out, &tidy_table(&grid, &rec)?)
            .with_context(|| format!("{}: cannot write", a.out.display()))?,
    }
    summary(&grid, &rec, a.misclick_px);
    eprintln!(
        "wrote {}{}{}",
        a.out.display(),
        a.residuals.as_ref().map_or(String::new(), |r| format!(", {}", r.display())),
        cameras.as_ref().map_or(String::new(), |c| format!(" (undistorted with {})", c.display()))
    );
    Ok(ExitCode::SUCCESS)
}
