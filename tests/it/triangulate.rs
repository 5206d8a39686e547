//! `fitcoupling triangulate` and lens distortion (issue 15): DLTdv's layout,
//! agreement with DLTdv's reconstruction (numpy, `scripts/dltdv_board.py`),
//! OpenCV's distortion model (`scripts/opencv_undistort.py`), and bad inputs.

use std::fs;
use std::path::{Path, PathBuf};

use assert_cmd::Command;
use fitcoupling::camera::lens::{CameraProfiles, LensProfile};
use fitcoupling::camera::{Dlt, Rig};
use fitcoupling::campaign::{self, CampaignInputs, CampaignOptions};
use fitcoupling::io::dltdv::{FrameTable, format_dlt, read_dlt, read_frame_table};
use fitcoupling::io::table_file::read_table;
use fitcoupling::stability::UncertaintyOptions;
use nalgebra::Vector3;

fn data(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(p)
}

fn bin() -> Command {
    Command::cargo_bin("fitcoupling").unwrap()
}

/// Run `fitcoupling triangulate ARGS`; (success, stderr).
fn triangulate(args: &[&str]) -> (bool, String) {
    let out = bin().arg("triangulate").args(args).output().unwrap();
    assert_ne!(out.status.code(), Some(101), "panicked: {}", String::from_utf8_lossy(&out.stderr));
    (out.status.success(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn rig3() -> Rig {
    let t = Vector3::new(0.0, 0.0, 0.1);
    Rig::new(vec![
        Dlt::look_at(Vector3::new(1.2, -0.9, 0.4), t, Vector3::z(), 2200.0, [640.0, 512.0]).unwrap(),
        Dlt::look_at(Vector3::new(-1.1, -1.0, 0.3), t, Vector3::z(), 1900.0, [640.0, 512.0]).unwrap(),
        Dlt::look_at(Vector3::new(0.1, 1.4, 0.8), t, Vector3::z(), 2000.0, [640.0, 512.0]).unwrap(),
    ])
}

/// The true position of point p in frame i.
fn truth(i: usize, p: usize) -> Vector3<f64> {
    let t = i as f64 * 0.05;
    Vector3::new(0.1 * t.cos() + 0.05 * p as f64, 0.08 * (2.0 * t).sin(), 0.1 + 0.1 * t - 0.03 * p as f64)
}

/// Which cameras see point p in frame i: every pattern of 0-3 cameras occurs.
fn seen(i: usize, p: usize, c: usize) -> bool {
    let mask = (i + 3 * p) % 8; // bits: camera c seen when bit c is set
    mask & (1 << c) != 0
}

/// An xypts.csv of 3 points over 16 frames through `rig` (with `lens`
/// applied to the pixels if given), header style `x`/`y`.
fn write_xypts(path: &Path, rig: &Rig, lens: Option<&CameraProfiles>, x: &str, y: &str) {
    let mut text = String::new();
    let mut header = Vec::new();
    for p in 1..=3 {
        for c in 1..=rig.n_cameras() {
            header.push(format!("pt{p}_cam{c}_{x},pt{p}_cam{c}_{y}"));
        }
    }
    text.push_str(&(header.join(",") + "\n"));
    for i in 0..16 {
        let mut row = Vec::new();
        for p in 0..3 {
            for (c, cam) in rig.cameras.iter().enumerate() {
                if seen(i, p, c) {
                    let (mut u, mut v) = cam.project(&truth(i, p));
                    if let Some(l) = lens.and_then(|l| l.get(c as u32 + 1)) {
                        (u, v) = l.distort(u, v);
                    }
                    row.push(format!("{u:?},{v:?}"));
                } else {
                    row.push("NaN,NaN".into());
                }
            }
        }
        text.push_str(&(row.join(",") + "\n"));
    }
    fs::write(path, text).unwrap();
}

#[test]
fn xyzpts_and_xyzres_in_dltdv_layout_with_1_to_3_cameras() {
    let dir = tempfile::tempdir().unwrap();
    let rig = rig3();
    fs::write(dir.path().join("dlt.csv"), format_dlt(&rig)).unwrap();
    for (x, y) in [("X", "Y"), ("u", "v")] {
        let xy = dir.path().join("xypts.csv");
        write_xypts(&xy, &rig, None, x, y);
        let before = fs::read(&xy).unwrap();
        let (out, res) = (dir.path().join("xyzpts.csv"), dir.path().join("xyzres.csv"));
        let (ok, err) = triangulate(&[s(&xy), "--out", s(&out), "--residuals", s(&res)]);
        assert!(ok, "{err}");
        assert_eq!(fs::read(&xy).unwrap(), before, "the input is never modified");
        assert!(err.contains("camera 3: RMS reprojection error") && err.contains("no point has a residual"), "{err}");
        let xyz = read_frame_table(&out).unwrap();
        let r = read_frame_table(&res).unwrap();
        assert_eq!(xyz.names, ["pt1_X", "pt1_Y", "pt1_Z", "pt2_X", "pt2_Y", "pt2_Z", "pt3_X", "pt3_Y", "pt3_Z"]);
        assert_eq!(r.names, ["pt1_dltres", "pt2_dltres", "pt3_dltres"]);
        assert_eq!((xyz.rows.len(), r.rows.len()), (16, 16));
        let (mut n2, mut n3) = (0, 0);
        for i in 0..16 {
            for p in 0..3 {
                let n = (0..3).filter(|&c| seen(i, p, c)).count();
                let got = Vector3::new(xyz.rows[i][3 * p], xyz.rows[i][3 * p + 1], xyz.rows[i][3 * p + 2]);
                if n < 2 {
                    assert!(got.iter().all(|v| v.is_nan()) && r.rows[i][p].is_nan(), "frame {i} point {p}: {got}");
                } else {
                    // Exact pixels: the position is the truth and the residual ~0.
                    assert!((got - truth(i, p)).norm() < 1e-9, "frame {i} point {p} ({n} cams): {got}");
                    assert!(r.rows[i][p] < 1e-6, "{}", r.rows[i][p]);
                    if n == 2 { n2 += 1 } else { n3 += 1 }
                }
            }
        }
        assert!(n2 > 5 && n3 > 2, "{n2} {n3}");
    }
}

/// DLTdv's residual √(Σ reprojection error² / (2n − 3)), checked by hand on
/// one noisy point, and the tidy/Parquet output holding the same numbers.
#[test]
fn residual_is_dltdvs_definition_and_tidy_output_agrees() {
    let dir = tempfile::tempdir().unwrap();
    let rig = rig3();
    let dlt = dir.path().join("cams.csv");
    fs::write(&dlt, format_dlt(&rig)).unwrap();
    let p = Vector3::new(0.02, -0.03, 0.12);
    let mut uv: Vec<(f64, f64)> = rig.cameras.iter().map(|c| c.project(&p)).collect();
    uv[0].0 += 0.8;
    uv[1].1 -= 0.5;
    uv[2].0 += 0.3;
    let header = "a_cam1_X,a_cam1_Y,a_cam2_X,a_cam2_Y,a_cam3_X,a_cam3_Y\n";
    let row: Vec<String> = uv.iter().map(|(u, v)| format!("{u:?},{v:?}")).collect();
    let xy = dir.path().join("trial1xypts.csv");
    fs::write(&xy, format!("{header}{}\n{}\n", row.join(","), row.join(","))).unwrap();
    let (out, res) = (dir.path().join("o.csv"), dir.path().join("r.csv"));
    let (ok, err) = triangulate(&[s(&xy), "--dlt", s(&dlt), "--out", s(&out), "--residuals", s(&res)]);
    assert!(ok, "{err}");
    let xyz = read_frame_table(&out).unwrap();
    let x = Vector3::new(xyz.rows[0][0], xyz.rows[0][1], xyz.rows[0][2]);
    let ss: f64 = rig
        .cameras
        .iter()
        .zip(&uv)
        .map(|(c, o)| (c.project(&x).0 - o.0).powi(2) + (c.project(&x).1 - o.1).powi(2))
        .sum();
    let want = (ss / 3.0).sqrt(); // 2n − 3 = 3
    let got = read_frame_table(&res).unwrap().rows[0][0];
    assert!((got - want).abs() < 1e-12 * want && want > 0.3, "{got} vs {want}");
    // A low threshold lists both frames as mis-click candidates.
    let (ok, err) = triangulate(&[s(&xy), "--dlt", s(&dlt), "--out", s(&out), "--misclick-px", "0.1"]);
    assert!(ok && err.contains("2 possible mis-clicks") && err.contains("frame 2, point a"), "{err}");
    // Tidy output by extension, times from --fps and --t0-s.
    let pq = dir.path().join("xyz.parquet");
    let (ok, err) = triangulate(&[s(&xy), "--dlt", s(&dlt), "--out", s(&pq), "--fps", "500", "--t0-s", "0.01"]);
    assert!(ok, "{err}");
    let t = read_table(&pq).unwrap();
    assert_eq!(t.names(), ["flight", "frame", "t_s", "marker", "x_m", "y_m", "z_m", "residual_px", "n_cams"]);
    assert_eq!(t.f64("t_s").unwrap(), [0.01, 0.01 + 1.0 / 500.0]);
    assert_eq!(t.i64("frame").unwrap(), [1, 2]);
    assert_eq!(t.f64("x_m").unwrap()[1], x.x);
    assert_eq!(t.f64("residual_px").unwrap()[0], got);
    assert_eq!(t.i64("n_cams").unwrap(), [3, 3]);
    // The weighted method solves in pixels: a different, nearby answer, and
    // a residual no larger than DLTdv's for the same pixels.
    let w = dir.path().join("w.csv");
    let wr = dir.path().join("wr.csv");
    let (ok, err) =
        triangulate(&[s(&xy), "--dlt", s(&dlt), "--out", s(&w), "--residuals", s(&wr), "--method", "weighted"]);
    assert!(ok, "{err}");
    let xw = read_frame_table(&w).unwrap().rows[0].clone();
    let d = Vector3::new(xw[0], xw[1], xw[2]) - x;
    assert!(d.norm() > 0.0 && d.norm() < 1e-4, "{}", d.norm());
    assert!(read_frame_table(&wr).unwrap().rows[0][0] <= got * (1.0 + 1e-9));
}

/// Synthetic board (no public DLTcal/easyWand data set with known points
/// and a permissive licence was found): DLT coefficients calibrated by
/// DLTcal's method from a noisy 3D frame, two points over 40 frames with
/// 0.3 px noise, DLTdv's reconstruction by numpy.
#[test]
fn agrees_with_dltdv_on_the_board_and_recovers_the_known_points() {
    let dir = tempfile::tempdir().unwrap();
    let (out, res) = (dir.path().join("xyz.csv"), dir.path().join("res.csv"));
    let xy = data("dltdv_board/xypts.csv");
    let (ok, err) = triangulate(&[s(&xy), "--out", s(&out), "--residuals", s(&res)]);
    assert!(ok, "{err}");
    let ours = read_frame_table(&out).unwrap();
    let theirs = read_frame_table(&data("dltdv_board/dltdv_xyzpts.csv")).unwrap();
    let truth = read_frame_table(&data("dltdv_board/truth_xyzpts.csv")).unwrap();
    let compare = |a: &FrameTable, b: &FrameTable, what: &str| {
        assert_eq!(a.names, b.names);
        let mut worst: f64 = 0.0;
        for (ra, rb) in a.rows.iter().zip(&b.rows) {
            for (x, y) in ra.iter().zip(rb) {
                assert_eq!(x.is_nan(), y.is_nan(), "{what}: NaN pattern");
                if x.is_finite() {
                    worst = worst.max((x - y).abs() / y.abs().max(1e-3));
                }
            }
        }
        assert!(worst < 1e-6, "{what}: worst relative difference {worst:e}");
        worst
    };
    let wp = compare(&ours, &theirs, "xyzpts");
    let wr = compare(
        &read_frame_table(&res).unwrap(),
        &read_frame_table(&data("dltdv_board/dltdv_xyzres.csv")).unwrap(),
        "xyzres",
    );
    eprintln!("agreement with DLTdv (numpy): positions {wp:.1e}, residuals {wr:.1e} relative");
    let mut d: Vec<f64> = Vec::new();
    for (r, t) in ours.rows.iter().zip(&truth.rows) {
        for p in 0..2 {
            if r[3 * p].is_finite() {
                d.push(
                    ((r[3 * p] - t[3 * p]).powi(2)
                        + (r[3 * p + 1] - t[3 * p + 1]).powi(2)
                        + (r[3 * p + 2] - t[3 * p + 2]).powi(2))
                    .sqrt(),
                );
            }
        }
    }
    d.sort_by(f64::total_cmp);
    let median = d[d.len() / 2];
    eprintln!("median distance to the known points {:.3} mm over {} points", median * 1e3, d.len());
    // 0.3 px at ~1.6 m with f ≈ 2000 px is ~0.25 mm per camera ray.
    assert!(median > 0.05e-3 && median < 0.6e-3, "{median}");
}

fn lenses() -> CameraProfiles {
    CameraProfiles::new(vec![
        LensProfile { k1: -0.3, ..LensProfile::ideal(1, 2200.0, 640.0, 512.0) },
        LensProfile { k1: -0.31, k2: 0.08, p1: 5e-4, p2: -3e-4, ..LensProfile::ideal(2, 1900.0, 640.0, 512.0) },
        LensProfile { k1: -0.25, k3: 0.02, ..LensProfile::ideal(3, 2000.0, 640.0, 512.0) },
    ])
}

#[test]
fn distortion_profile_is_applied_before_the_dlt() {
    let dir = tempfile::tempdir().unwrap();
    let rig = rig3();
    fs::write(dir.path().join("dlt.csv"), format_dlt(&rig)).unwrap();
    let xy = dir.path().join("xypts.csv");
    write_xypts(&xy, &rig, Some(&lenses()), "X", "Y");
    let worst = |p: &Path| {
        let t = read_frame_table(p).unwrap();
        let mut w: f64 = 0.0;
        for i in 0..16 {
            for p in 0..3 {
                if t.rows[i][3 * p].is_finite() {
                    w = w.max(
                        (Vector3::new(t.rows[i][3 * p], t.rows[i][3 * p + 1], t.rows[i][3 * p + 2]) - truth(i, p))
                            .norm(),
                    );
                }
            }
        }
        w
    };
    // Without the profile: biased (most points lie within ~150 px of the
    // image centres, where k1 = −0.3 moves them by a few px). The residuals
    // hardly show it (~0.06 px RMS): near the centre the lens is mostly a
    // change of scale, which the rays absorb into a wrong position.
    let out = dir.path().join("xyz.csv");
    let (ok, err) = triangulate(&[s(&xy), "--out", s(&out)]);
    assert!(ok, "{err}");
    let biased = worst(&out);
    assert!(biased > 0.3e-3, "{biased}");
    // With cameras.json beside the tracks (found without a flag): exact.
    let cams = dir.path().join("cameras.json");
    fs::write(&cams, serde_json::to_string_pretty(&lenses()).unwrap()).unwrap();
    let (ok, err) = triangulate(&[s(&xy), "--out", s(&out)]);
    assert!(ok && err.contains("undistorted with"), "{err}");
    let fixed = worst(&out);
    assert!(fixed < 1e-9, "{fixed}");
    eprintln!("worst position error without the profile {:.2} mm, with it {fixed:.1e} m", biased * 1e3);
}

/// The lens model and its inverse against OpenCV 5.1 (projectPoints and a
/// converged undistortPoints), to 1e-6 px.
#[test]
fn distortion_matches_opencv() {
    let text = fs::read_to_string(data("distortion/opencv_points.csv")).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (mut wd, mut wu, mut w5, mut n) = (0.0f64, 0.0f64, 0.0f64, 0);
    for l in lines {
        let v: Vec<f64> = l.split(',').map(|c| c.parse().unwrap()).collect();
        let lens = LensProfile {
            camera: v[0] as u32,
            f_px: v[col("f_px")],
            cx_px: v[col("cx_px")],
            cy_px: v[col("cy_px")],
            k1: v[col("k1")],
            k2: v[col("k2")],
            p1: v[col("p1")],
            p2: v[col("p2")],
            k3: v[col("k3")],
            ..LensProfile::ideal(1, 1.0, 0.0, 0.0)
        };
        let (ud, vd) = lens.distort(v[col("u_ideal_px")], v[col("v_ideal_px")]);
        wd = wd.max((ud - v[col("u_dist_px")]).hypot(vd - v[col("v_dist_px")]));
        let (uu, vu) = lens.undistort(v[col("u_dist_px")], v[col("v_dist_px")], String::new).unwrap();
        wu = wu.max((uu - v[col("u_undist_px")]).hypot(vu - v[col("v_undist_px")]));
        w5 = w5.max((uu - v[col("u_cv5_px")]).hypot(vu - v[col("v_cv5_px")]));
        n += 1;
    }
    eprintln!(
        "{n} points: distort {wd:.1e} px, undistort {wu:.1e} px; OpenCV's 5-step default is off by up to {w5:.2} px"
    );
    assert!(n > 150);
    assert!(wd < 1e-6 && wu < 1e-6, "{wd} {wu}");
}

#[test]
fn bad_inputs_name_the_file_row_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let rig = rig3();
    let dlt = dir.path().join("dlt.csv");
    fs::write(&dlt, format_dlt(&rig)).unwrap();
    let xy = dir.path().join("xypts.csv");
    write_xypts(&xy, &rig, None, "X", "Y");
    let out = dir.path().join("o.csv");
    // A DLT file with 10 rows.
    let short = dir.path().join("short_dlt.csv");
    fs::write(&short, format_dlt(&rig).lines().take(10).collect::<Vec<_>>().join("\n")).unwrap();
    let (ok, e) = triangulate(&[s(&xy), "--dlt", s(&short), "--out", s(&out)]);
    assert!(!ok && e.contains("short_dlt.csv") && e.contains("found 10") && e.contains("expected 11"), "{e}");
    // A DLT file with a non-numeric coefficient.
    let bad = dir.path().join("bad_dlt.csv");
    fs::write(&bad, format_dlt(&rig).replacen(',', ",x1,", 1).replacen(",x1,", ",x1", 1)).unwrap();
    let (ok, e) = triangulate(&[s(&xy), "--dlt", s(&bad), "--out", s(&out)]);
    assert!(!ok && e.contains("bad_dlt.csv") && e.contains("line 1") && e.contains("column 2"), "{e}");
    // An xypts with 3 cameras against a 2-camera DLT file.
    let two = dir.path().join("two.csv");
    fs::write(&two, format_dlt(&Rig::new(rig.cameras[..2].to_vec()))).unwrap();
    let (ok, e) = triangulate(&[s(&xy), "--dlt", s(&two), "--out", s(&out)]);
    assert!(
        !ok && e.contains("xypts.csv") && e.contains("pt1_cam3_X") && e.contains("3 cameras") && e.contains("has 2"),
        "{e}"
    );
    // A non-numeric cell.
    let text = fs::read_to_string(&xy).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut cells: Vec<String> = lines[4].split(',').map(str::to_string).collect();
    cells[3] = "12,5".replace(',', ";");
    lines[4] = cells.join(",");
    let xy2 = dir.path().join("cell_xypts.csv");
    fs::write(&xy2, lines.join("\n")).unwrap();
    let (ok, e) = triangulate(&[s(&xy2), "--dlt", s(&dlt), "--out", s(&out)]);
    assert!(
        !ok && e.contains("cell_xypts.csv") && e.contains("row 4") && e.contains("pt1_cam2_Y") && e.contains("12;5"),
        "{e}"
    );
    // A profile under which a recorded pixel lies beyond the lens map's fold:
    // k1 = −0.3 has no ideal point beyond a recorded radius of 0.703; with
    // f = 100 px the points ~100 px from the centre lie beyond it.
    let cams = dir.path().join("fold.json");
    let fold = CameraProfiles::new(vec![LensProfile { k1: -0.3, ..LensProfile::ideal(2, 100.0, 640.0, 512.0) }]);
    fs::write(&cams, serde_json::to_string(&fold).unwrap()).unwrap();
    let (ok, e) = triangulate(&[s(&xy), "--dlt", s(&dlt), "--cameras", s(&cams), "--out", s(&out)]);
    assert!(
        !ok && e.contains("xypts.csv: row ")
            && e.contains("column \"pt")
            && e.contains("cam2_X")
            && e.contains("did not converge"),
        "{e}"
    );
    assert!(!out.exists(), "no output on error");
    // The coefficients file is read back unchanged by the reader used above.
    assert_eq!(read_dlt(&dlt).unwrap(), rig);
}

/// Tidy input gives the same reconstruction as the same pixels in xypts.csv.
#[test]
fn tidy_input_matches_xypts_input() {
    let dir = tempfile::tempdir().unwrap();
    let rig = rig3();
    fs::write(dir.path().join("dlt.csv"), format_dlt(&rig)).unwrap();
    let xy = dir.path().join("xypts.csv");
    write_xypts(&xy, &rig, None, "X", "Y");
    let mut tidy = String::from("flight,frame,t_s,camera,marker,u_px,v_px\n");
    for i in 0..16 {
        for p in 0..3 {
            for (c, cam) in rig.cameras.iter().enumerate() {
                if seen(i, p, c) {
                    let (u, v) = cam.project(&truth(i, p));
                    tidy.push_str(&format!("1,{},{:?},{},pt{},{u:?},{v:?}\n", i + 1, i as f64 / 500.0, c + 1, p + 1));
                }
            }
        }
    }
    let tp = dir.path().join("tracks.csv");
    fs::write(&tp, tidy).unwrap();
    let (a, b) = (dir.path().join("a.csv"), dir.path().join("b.csv"));
    assert!(triangulate(&[s(&xy), "--out", s(&a)]).0);
    let (ok, e) = triangulate(&[s(&tp), "--out", s(&b)]);
    assert!(ok, "{e}");
    let (ta, tb) = (read_frame_table(&a).unwrap(), read_frame_table(&b).unwrap());
    assert_eq!(ta.names, tb.names);
    // The tidy file has no row for a frame nobody saw (frame 1: mask 0 for pt1 only).
    assert_eq!(ta.rows.len(), tb.rows.len());
    for (x, y) in ta.rows.iter().flatten().zip(tb.rows.iter().flatten()) {
        assert!(x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()), "{x} {y}");
    }
    // The same tracks as an MCAP log.
    let read = fitcoupling::io::tidy_tracks::read_tidy(&tp, &Default::default()).unwrap();
    let mp = dir.path().join("tracks.mcap");
    fitcoupling::io::mcap::write_mcap(&mp, &read.tracks, &[]).unwrap();
    let c = dir.path().join("c.csv");
    let (ok, e) = triangulate(&[s(&mp), "--out", s(&c)]);
    assert!(ok, "{e}");
    assert_eq!(format!("{:?}", read_frame_table(&c).unwrap()), format!("{tb:?}"));
    // --t0-s belongs to xypts.csv only.
    let (ok, e) = triangulate(&[s(&tp), "--out", s(&c), "--t0-s", "1"]);
    assert!(!ok && e.contains("--t0-s: only for"), "{e}");
}

/// The DLTdv time base: a tidy campaign (frame 0 at t = 0) converted to
/// xypts.csv (row 1 = frame 0) gives the same pulse table with the default
/// --t0-s 0; a --t0-s of one frame shifts every pulse's timing against the
/// laser log, which the input checks refuse.
#[test]
fn xypts_time_base_gives_the_tidy_pulse_table() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/hover_a_flight1");
    let dir = tempfile::tempdir().unwrap();
    for f in ["craft.json", "dlt.csv", "laser.csv"] {
        fs::copy(src.join(f), dir.path().join(f)).unwrap();
    }
    let t = read_table(&src.join("tracks.csv")).unwrap();
    let (fr, cam, mk, u, v) = (
        t.i64("frame").unwrap(),
        t.i64("camera").unwrap(),
        t.str("marker").unwrap(),
        t.f64("u_px").unwrap(),
        t.f64("v_px").unwrap(),
    );
    assert!(t.i64("flight").unwrap().iter().all(|f| *f == 1));
    assert_eq!(fr.iter().min(), Some(&0));
    let mut markers: Vec<String> = mk.clone();
    markers.sort();
    markers.dedup();
    let n_frames = *fr.iter().max().unwrap() as usize + 1;
    let mut grid = vec![vec![[f64::NAN; 2]; markers.len() * 2]; n_frames];
    for i in 0..fr.len() {
        let m = markers.iter().position(|x| *x == mk[i]).unwrap();
        grid[fr[i] as usize][2 * m + cam[i] as usize - 1] = [u[i], v[i]];
    }
    let mut text = markers
        .iter()
        .flat_map(|m| (1..=2).map(move |c| format!("{m}_cam{c}_X,{m}_cam{c}_Y")))
        .collect::<Vec<_>>()
        .join(",");
    text.push('\n');
    for row in &grid {
        text.push_str(
            &row.iter()
                .map(|p| if p[0].is_finite() { format!("{:?},{:?}", p[0], p[1]) } else { "NaN,NaN".into() })
                .collect::<Vec<_>>()
                .join(","),
        );
        text.push('\n');
    }
    let xy = dir.path().join("xypts.csv");
    fs::write(&xy, text).unwrap();
    let ingest = |tracks: &Path, out: &Path, extra: &[&str]| {
        let o = bin()
            .arg("ingest")
            .arg(tracks)
            .args([
                "--craft",
                s(&src.join("craft.json")),
                "--dlt",
                s(&src.join("dlt.csv")),
                "--laser",
                s(&src.join("laser.csv")),
            ])
            .args(["--out", s(out)])
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        read_table(out).unwrap()
    };
    let a = ingest(&src.join("tracks.csv"), &dir.path().join("a.csv"), &[]);
    let b = ingest(&xy, &dir.path().join("b.csv"), &["--fps", "500"]);
    assert_eq!(a.names(), b.names());
    assert!(a.n_rows() > 5 && a.n_rows() == b.n_rows());
    let worst = |x: &fitcoupling::table::Table, y: &fitcoupling::table::Table| {
        let mut w: f64 = 0.0;
        for name in x.names() {
            if let (Some(p), Some(q)) = (x.f64(name), y.f64(name)) {
                for (p, q) in p.iter().zip(&q) {
                    if p.is_finite() || q.is_finite() {
                        w = w.max((p - q).abs() / p.abs().max(q.abs()).max(1e-300));
                    }
                }
            }
        }
        w
    };
    let same = worst(&a, &b);
    assert!(same < 1e-9, "tidy vs xypts: worst relative difference {same:e}");
    // The old reading (row N at N/fps) is --t0-s 0.002 here: the tracks then lie one
    // frame off the laser log, which the log-against-motion check refuses, naming
    // the log and the measured shift (about −1 frame).
    let o = bin()
        .arg("ingest")
        .arg(&xy)
        .args(["--craft", s(&src.join("craft.json")), "--dlt", s(&src.join("dlt.csv"))])
        .args(["--laser", s(&src.join("laser.csv")), "--out", s(&dir.path().join("c.csv"))])
        .args(["--fps", "500", "--t0-s", "0.002"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("laser.csv") && err.contains("frames of 2.000 ms") && err.contains("--laser-offset-s"),
        "{err}"
    );
    assert!(!dir.path().join("c.csv").exists());
    // --t0-s on tidy tracks is refused.
    let o = bin()
        .arg("ingest")
        .arg(src.join("tracks.csv"))
        .args(["--out", s(&dir.path().join("d.csv")), "--t0-s", "0.1"])
        .output()
        .unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--t0-s: only for"));
}

/// A synthetic campaign rendered with k1 = −0.3 (cameras looking 0.34 m
/// above the hovering craft, f = 1200 px, so the craft sits at r ≈ 0.33 of
/// the focal length, where the lens shrinks the image by ~3%): the main job
/// with the profile (cameras.json beside the tracks) gives per-pulse pulls
/// (estimate − truth)/error of the centre of mass x_m, z_m and of c_m_z
/// centred on 0 with unit spread; without it the positions are biased by
/// millimetres (z_m by ~11 mm, pull ≈ +110). c_m_z hardly moves without the
/// profile (pull ≈ +0.2): with |g| known, the hover's impulses are anchored
/// to gravity, so the lens shows in the geometry, not in c_m_z.
#[test]
fn distorted_campaign_is_biased_without_the_profile_and_calibrated_with_it() {
    let dir = tempfile::tempdir().unwrap();
    let truth_file = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/truth_hover.json");
    let d = dir.path().join("campaign");
    let o = bin()
        .arg("synth")
        .arg(&truth_file)
        .args(["--flights", "6", "--seed", "3", "--focal-px", "1200", "--look-at-m", "0,0,0.4", "--lens-k1", "-0.3"])
        .args(["--pixel-noise-px", "0.15", "--quiet", "--out-dir", s(&d)])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(d.join("cameras.json").is_file());
    let truth: serde_json::Value = serde_json::from_str(&fs::read_to_string(d.join("truth.json")).unwrap()).unwrap();
    // (flight, pulse) → [x_m, z_m, c_m_z]
    let mut want = std::collections::BTreeMap::new();
    for f in truth["flights"].as_array().unwrap() {
        for p in f["pulses"].as_array().unwrap() {
            let pos = &p["position_m"];
            want.insert(
                (f["flight"].as_i64().unwrap(), p["pulse"].as_i64().unwrap()),
                [pos[0].as_f64().unwrap(), pos[2].as_f64().unwrap(), p["c_m_z"].as_f64().unwrap()],
            );
        }
    }
    // Mean and spread of the pulls of x_m, z_m and c_m_z.
    let pulls = || {
        let options = CampaignOptions {
            uncertainty: UncertaintyOptions { samples: 200, ..UncertaintyOptions::default() },
            ..CampaignOptions::default()
        };
        let c = campaign::run(&CampaignInputs::beside(d.join("tracks.csv")), &options)
            .unwrap_or_else(|e| panic!("{}: {e:#}", d.display()));
        let t = c.pulse_table();
        let (fl, pu) = (t.i64("flight").unwrap(), t.i64("pulse").unwrap());
        ["x_m", "z_m", "c_m_z"]
            .iter()
            .enumerate()
            .map(|(k, name)| {
                let (c, e) = (t.f64(name).unwrap(), t.f64(&format!("{name}_err")).unwrap());
                let p: Vec<f64> =
                    (0..fl.len()).map(|i| (c[i] - want[&(fl[i], pu[i])][k]) / e[i]).filter(|p| p.is_finite()).collect();
                assert!(p.len() > 60, "{name}: {}", p.len());
                let mean = p.iter().sum::<f64>() / p.len() as f64;
                let sd = (p.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (p.len() - 1) as f64).sqrt();
                (mean, sd)
            })
            .collect::<Vec<_>>()
    };
    let with = pulls();
    fs::rename(d.join("cameras.json"), d.join("cameras.json.off")).unwrap();
    let without = pulls();
    eprintln!("pulls (mean, sd) of x_m, z_m, c_m_z: with the profile {with:.2?}, without {without:.2?}");
    // The mean of ~110 unit pulls has a standard error ≈ 0.1.
    for (mean, sd) in &with {
        assert!(mean.abs() < 0.5 && (0.8..1.3).contains(sd), "{with:?}");
    }
    assert!(without[0].0.abs() > 10.0 && without[1].0.abs() > 10.0, "{without:?}");
}
