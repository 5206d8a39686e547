//! Ingest inputs: tidy CSV/Parquet, DLTdv/Argus, MCAP, laser log, sidecars,
//! and their errors (each names the file, the row and the field).

use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};

use fitcoupling::camera::{Dlt, Rig};
use fitcoupling::craft::Craft;
use fitcoupling::ingest::tracks::{LaserPulse, Observation3d, Tracks};
use fitcoupling::io::dltdv::{format_dlt, parse_dlt, parse_xypts, read_dlt, write_dlt};
use fitcoupling::io::json::write_json;
use fitcoupling::io::mcap::{McapWriteOptions, mcap_bytes, parse_mcap, read_mcap, write_mcap};
use fitcoupling::io::sidecar::{ExperimentSpec, FixedLaser, load_experiment};
use fitcoupling::io::table_file::{TableFormat, write_table};
use fitcoupling::io::tidy_tracks::{TrackOptions, parse_tidy, read_tidy};
use fitcoupling::io::track_formats::{TrackFormat, detect_format};
use fitcoupling::table::{ColumnData, Table};

fn markers() -> BTreeSet<String> {
    Craft::paper_hover().markers_m.keys().cloned().collect()
}

fn strict(n_cameras: usize) -> TrackOptions {
    TrackOptions { markers: Some(markers()), n_cameras: Some(n_cameras), ..Default::default() }
}

fn tidy(text: &str, opts: &TrackOptions) -> Result<fitcoupling::io::tidy_tracks::ReadTracks, String> {
    parse_tidy(Path::new("tracks.csv"), text.as_bytes(), TableFormat::Csv, opts).map_err(|e| e.to_string())
}

fn err(text: &str, opts: &TrackOptions) -> String {
    match tidy(text, opts) {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e,
    }
}

fn has_all(e: &str, parts: &[&str]) {
    for p in parts {
        assert!(e.contains(p), "{e:?} lacks {p:?}");
    }
}

const H2: &str = "flight,frame,t_s,camera,marker,u_px,v_px\n";

#[test]
fn tidy_2d_and_3d_by_header() {
    let r = tidy(&format!("{H2}1,0,0,1,A1,10,20\n1,0,0,2,A1,11,21\n"), &strict(2)).unwrap();
    assert!(matches!(r.tracks, Tracks::Image(ref v) if v.len() == 2));
    let r = tidy("flight,frame,t_s,marker,x_m,y_m,z_m\n3,0,0,A1,0.1,0.2,0.3\n", &strict(2)).unwrap();
    let Tracks::Lab(v) = r.tracks else { panic!("3D") };
    assert_eq!(
        v[0],
        Observation3d { flight: 3, frame: 0, t_s: 0.0, marker: "A1".into(), x_m: 0.1, y_m: 0.2, z_m: 0.3 }
    );
}

#[test]
fn nan_and_empty_cells_are_missing_and_counted() {
    let r = tidy(&format!("{H2}1,0,0,1,A1,NaN,20\n1,0,0,2,A1,11,\n1,1,0.002,1,A1,1,2\n"), &strict(2)).unwrap();
    assert_eq!((r.n_rows, r.n_missing, r.len()), (3, 2, 1));
}

#[test]
fn parquet_with_the_same_columns() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("tracks.parquet");
    let mut t = Table::new();
    t.push("frame", ColumnData::I64(vec![0, 1])).unwrap();
    t.push("t_s", ColumnData::F64(vec![0.0, 0.002])).unwrap();
    t.push("camera", ColumnData::I64(vec![1, 2])).unwrap();
    t.push("marker", ColumnData::Str(vec!["A1".into(), "B2".into()])).unwrap();
    t.push("u_px", ColumnData::F64(vec![1.5, f64::NAN])).unwrap();
    t.push("v_px", ColumnData::F64(vec![2.5, 3.0])).unwrap();
    write_table(&p, &t).unwrap();
    let r = read_tidy(&p, &strict(2)).unwrap();
    assert_eq!((r.n_rows, r.n_missing), (2, 1));
    let Tracks::Image(v) = r.tracks else { panic!("2D") };
    assert_eq!((v[0].flight, v[0].camera, v[0].u_px, v[0].v_px), (1, 1, 1.5, 2.5));
}

#[test]
fn unknown_marker_is_named_with_row() {
    let e = err(&format!("{H2}1,0,0,1,A1,1,2\n1,0,0,1,Z9,1,2\n"), &strict(2));
    has_all(&e, &["tracks.csv", "row 2", "\"marker\"", "Z9", "A1, A2"]);
}

#[test]
fn camera_missing_from_dlt_is_named() {
    let mut opts = strict(2);
    opts.dlt_path = Some(PathBuf::from("dlt.csv"));
    let e = err(&format!("{H2}1,0,0,1,A1,1,2\n1,0,0,3,A1,1,2\n"), &opts);
    has_all(&e, &["tracks.csv", "row 2", "\"camera\"", "camera 3", "dlt.csv", "1..2"]);
    let e = err(&format!("{H2}1,0,0,0,A1,1,2\n"), &opts);
    has_all(&e, &["row 1", "camera 0"]);
}

#[test]
fn time_going_backwards_is_named() {
    let e = err(&format!("{H2}1,0,0.004,1,A1,1,2\n1,1,0.002,1,A1,1,2\n"), &strict(2));
    has_all(&e, &["tracks.csv", "\"t_s\"", "backwards", "flight 1", "frame 1", "row 1"]);
    // Two frames with the same time: a duplicated frame under a new number.
    let e = err(&format!("{H2}1,0,0.002,1,A1,1,2\n1,1,0.002,1,A1,1,2\n"), &strict(2));
    has_all(&e, &["row 2", "backwards"]);
    // Flights are separate clocks: a second flight may start again at 0.
    tidy(&format!("{H2}1,5,0.010,1,A1,1,2\n2,0,0.0,1,A1,1,2\n"), &strict(2)).unwrap();
}

#[test]
fn duplicated_frames_are_named() {
    let e = err(&format!("{H2}1,0,0,1,A1,1,2\n1,1,0.002,1,A1,1,2\n1,1,0.002,1,A1,5,6\n"), &strict(2));
    has_all(&e, &["tracks.csv", "row 3", "duplicated", "frame 1", "camera 1", "A1", "row 2"]);
    let e = err(&format!("{H2}1,1,0.002,1,A1,1,2\n1,1,0.003,1,A2,1,2\n"), &strict(2));
    has_all(&e, &["row 2", "frame 1", "0.003", "0.002"]);
}

#[test]
fn non_numeric_cells_are_named() {
    for (row, field, bad) in [
        ("1,0,0,1,A1,abc,2", "u_px", "abc"),
        ("1,0,zero,1,A1,1,2", "t_s", "zero"),
        ("1,0.5,0,1,A1,1,2", "frame", "0.5"),
        ("x,0,0,1,A1,1,2", "flight", "x"),
        ("1,0,0,one,A1,1,2", "camera", "one"),
        ("1,0,NaN,1,A1,1,2", "t_s", "NaN"),
    ] {
        let e = err(&format!("{H2}1,0,0,2,A1,1,2\n{row}\n"), &strict(2));
        has_all(&e, &["tracks.csv", "row 2", &format!("\"{field}\""), bad, "expected"]);
    }
}

#[test]
fn missing_columns_are_named() {
    let e = err("flight,frame,t_s,camera,marker,u_px\n1,0,0,1,A1,1\n", &strict(2));
    has_all(&e, &["tracks.csv", "missing column \"v_px\"", "flight,frame,t_s,camera,marker,u_px,v_px"]);
    let e = err("flight,frame,t_s,marker,x_m,y_m\n1,0,0,A1,1,2\n", &strict(2));
    has_all(&e, &["\"z_m\"", "3D"]);
    let e = err("flight,time,what\n1,2,3\n", &strict(2));
    has_all(&e, &["neither 2D", "flight,time,what"]);
    let e = err("camera,marker,u_px,v_px\n1,A1,1,2\n", &strict(2));
    has_all(&e, &["\"frame\""]);
    let e = err("frame,camera,marker,u_px,v_px\n1,1,A1,1,2\n", &strict(2));
    has_all(&e, &["t_s", "frame rate"]);
}

#[test]
fn ragged_or_broken_csv_is_an_error_not_a_panic() {
    for text in ["", "\n", "flight\n", "\u{0}\u{1}\u{2}", "a,b\n1,2,3,4,5\n", "\"unterminated\n1,2"] {
        assert!(tidy(text, &strict(2)).is_err(), "{text:?}");
    }
}

// ---------------------------------------------------------------------------

fn rig2() -> Rig {
    Rig {
        cameras: vec![
            Dlt([1.5e3, 0.0, -2.0e2, 3.0e2, 1.0, 1.4e3, 0.25, 2.4e2, 1.0e-3, -2.0e-3, 0.5]),
            Dlt([-1.2e3, 1.0, 3.0e2, 6.0e2, 0.0, 1.3e3, -0.125, 1.8e2, 2.0e-3, 1.0e-3, -0.25]),
        ],
    }
}

#[test]
fn dlt_file_wrong_shape_is_named() {
    let path = Path::new("dlt.csv");
    let good = format_dlt(&rig2());
    let ten: String = good.lines().take(10).map(|l| format!("{l}\n")).collect();
    let e = parse_dlt(path, ten.as_bytes()).unwrap_err().to_string();
    has_all(&e, &["dlt.csv", "wrong shape", "10", "expected 11"]);
    let ragged = good.replacen('\n', ",7\n", 3).replacen(",7\n", "\n", 2);
    let e = parse_dlt(path, ragged.as_bytes()).unwrap_err().to_string();
    has_all(&e, &["dlt.csv", "line 3", "3 values", "expected 2"]);
    // L6 of camera 1 is 1400.
    let e = parse_dlt(path, good.replace("1400.0", "x").as_bytes()).unwrap_err().to_string();
    has_all(&e, &["dlt.csv", "line 6", "column 1", "\"x\""]);
    let twelve = format!("{good}1,2\n");
    assert!(parse_dlt(path, twelve.as_bytes()).unwrap_err().to_string().contains("12"));
}

#[test]
fn dlt_file_write_read_and_projection() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("dlt.csv");
    write_dlt(&p, &rig2()).unwrap();
    let back = read_dlt(&p).unwrap();
    assert_eq!(back, rig2());
    // The projection of the file's coefficients, by hand for camera 2.
    let pt = nalgebra::Vector3::new(0.1, -0.2, 0.3);
    let l = rig2().cameras[1].0;
    let w = l[8] * 0.1 + l[9] * -0.2 + l[10] * 0.3 + 1.0;
    let u = (l[0] * 0.1 + l[1] * -0.2 + l[2] * 0.3 + l[3]) / w;
    let v = (l[4] * 0.1 + l[5] * -0.2 + l[6] * 0.3 + l[7]) / w;
    assert_eq!(back.camera(2).unwrap().project(&pt), (u, v));
}

#[test]
fn xypts_with_marker_map_and_errors() {
    let path = Path::new("xypts.csv");
    let text = "pt1_cam1_X,pt1_cam1_Y,pt1_cam2_X,pt1_cam2_Y,pt2_cam1_X,pt2_cam1_Y,pt2_cam2_X,pt2_cam2_Y\n\
                1,2,3,4,5,6,7,8\nNaN,NaN,3.5,4.5,,,7.5,8.5\n";
    let mut opts = strict(2);
    opts.fps = Some(500.0);
    opts.marker_map = [("pt1".to_string(), "A1".to_string()), ("pt2".to_string(), "B1".to_string())].into();
    let r = parse_xypts(path, text.as_bytes(), &opts).unwrap().read;
    assert_eq!((r.n_rows, r.n_missing, r.len()), (8, 2, 6));
    let Tracks::Image(v) = &r.tracks else { panic!("2D") };
    let b1: Vec<_> = v.iter().filter(|o| o.marker == "B1" && o.frame == 2).collect();
    assert_eq!(b1.len(), 1);
    // DLTdv time base: row N at (N − 1)/fps (issue 15).
    assert_eq!((b1[0].camera, b1[0].u_px, b1[0].v_px, b1[0].t_s), (2, 7.5, 8.5, 1.0 / 500.0));
    // A point that maps to no marker is skipped and listed with its digitised rows (pt2: both rows).
    opts.marker_map = [("pt1".to_string(), "A1".to_string())].into();
    let r = parse_xypts(path, text.as_bytes(), &opts).unwrap();
    assert_eq!((r.read.n_rows, r.read.n_missing, r.read.len()), (4, 1, 3));
    assert_eq!(r.skipped.len(), 1);
    assert_eq!((r.skipped[0].point.as_str(), r.skipped[0].rows, r.skipped[0].files), ("pt2", 2, 1));
    // Mapped to a name that is no marker: an error, not a skip.
    opts.marker_map.insert("pt2".into(), "Z9".into());
    let e = parse_xypts(path, text.as_bytes(), &opts).unwrap_err().to_string();
    has_all(&e, &["xypts.csv", "row 1", "Z9"]);
    // Without any map, every point is skipped: an error naming them.
    opts.marker_map.clear();
    let e = parse_xypts(path, text.as_bytes(), &opts).unwrap_err().to_string();
    has_all(&e, &["xypts.csv", "pt1, pt2", "marker map"]);
    // A third camera not in the DLT file.
    opts.marker_map = [("pt1".to_string(), "A1".to_string())].into();
    let e =
        parse_xypts(path, b"pt1_cam1_X,pt1_cam1_Y,pt1_cam3_U,pt1_cam3_V\n1,2,3,4\n", &opts).unwrap_err().to_string();
    has_all(&e, &["camera 3", "1..2"]);
    let e = parse_xypts(path, b"pt1_cam1_X,pt1_cam1_Y\n1,oops\n", &opts).unwrap_err().to_string();
    has_all(&e, &["xypts.csv", "row 1", "pt1_cam1_Y", "oops"]);
    let e = parse_xypts(path, b"pt1_cam1_X,pt1_cam2_Y\n1,2\n", &opts).unwrap_err().to_string();
    has_all(&e, &["pt1_cam1_X", "pt1_cam1_Y"]);
    let e = parse_xypts(path, b"pt1_cam1_X,pt1_cam1_Y\n1,2,3\n", &opts).unwrap_err().to_string();
    has_all(&e, &["row 1", "3 cells", "expected 2"]);
    let e = parse_xypts(path, b"frame,pt1_cam1_Y\n1,2\n", &opts).unwrap_err().to_string();
    has_all(&e, &["\"frame\"", "_cam"]);
    opts.fps = None;
    let e = parse_xypts(path, b"pt1_cam1_X,pt1_cam1_Y\n1,2\n", &opts).unwrap_err().to_string();
    has_all(&e, &["frame rate"]);
}

// ---------------------------------------------------------------------------

fn flight3d() -> (Tracks, Vec<LaserPulse>) {
    let craft = Craft::paper_hover();
    let mut v = Vec::new();
    for flight in 1..=2u32 {
        for frame in 0..30i64 {
            let t = frame as f64 / 500.0;
            for (name, p) in &craft.markers_m {
                v.push(Observation3d {
                    flight,
                    frame,
                    t_s: t,
                    marker: name.clone(),
                    x_m: p[0] + 0.01 * t,
                    y_m: p[1],
                    z_m: p[2] + t - 4.9 * t * t,
                });
            }
        }
    }
    let pulses = vec![
        LaserPulse { flight: 1, t_s: 0.021, energy_j: 110.0 },
        LaserPulse { flight: 2, t_s: 0.031, energy_j: 100.0 },
    ];
    (Tracks::Lab(v), pulses)
}

#[test]
fn mcap_round_trip_through_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("flight.mcap");
    let (tracks, pulses) = flight3d();
    write_mcap(&p, &tracks, &pulses).unwrap();
    let log = read_mcap(&p, &strict(2)).unwrap();
    // Times survive as whole nanoseconds; coordinates to the last bit or
    // one unit in the last place (serde_json's fast float parser).
    let Tracks::Lab(back) = &log.tracks.tracks else { panic!("3D") };
    let Tracks::Lab(want) = &tracks else { unreachable!() };
    assert_eq!(back.len(), want.len());
    let ulp = |a: f64, b: f64| (a - b).abs() <= 2.0 * f64::EPSILON * a.abs().max(b.abs());
    for (a, b) in back.iter().zip(want) {
        assert_eq!((a.flight, a.frame, &a.marker), (b.flight, b.frame, &b.marker));
        assert!(ulp(a.x_m, b.x_m) && ulp(a.y_m, b.y_m) && ulp(a.z_m, b.z_m), "{a:?} vs {b:?}");
        assert_eq!(a.t_s, b.t_s);
    }
    assert_eq!(log.pulses, pulses);
    assert_eq!(detect_format(&p).unwrap(), TrackFormat::Mcap);
}

#[test]
fn truncated_mcap_is_a_clear_error() {
    let (tracks, pulses) = flight3d();
    let bytes = mcap_bytes(&tracks, &pulses, McapWriteOptions { chunk_size: Some(4096), compress: true }).unwrap();
    for cut in [bytes.len() - 1, bytes.len() * 2 / 3, bytes.len() / 3, 20] {
        let e = parse_mcap(Path::new("flight.mcap"), &bytes[..cut], &strict(2)).unwrap_err().to_string();
        has_all(&e, &["flight.mcap", "not a complete MCAP file", "truncated"]);
    }
}

/// A poor man's fuzzer (the cargo-fuzz targets need a nightly toolchain):
/// seeded byte flips and splices of valid files give tracks or an error,
/// never a panic or an abort.
#[test]
fn mutated_inputs_never_panic() {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    let (tracks, pulses) = flight3d();
    let seeds = [
        mcap_bytes(&tracks, &pulses, McapWriteOptions { chunk_size: Some(2048), compress: true }).unwrap(),
        mcap_bytes(&tracks, &pulses, McapWriteOptions { chunk_size: Some(2048), compress: false }).unwrap(),
    ];
    for seed in &seeds {
        for _ in 0..300 {
            let mut b = seed.clone();
            for _ in 0..rng.random_range(1..4) {
                let i = rng.random_range(0..b.len());
                b[i] = rng.random();
            }
            fitcoupling::io::fuzz::fuzz_mcap_reader(&b);
        }
    }
    let texts = [
        format!("{H2}1,0,0,1,A1,10,20\n1,0,0,2,A1,11,21\n1,1,0.002,1,A2,NaN,3\n"),
        "pt1_cam1_X,pt1_cam1_Y,pt1_cam2_U,pt1_cam2_V\n1,2,3,4\nNaN,NaN,5,6\n".to_string(),
        format_dlt(&rig2()),
        "flight,t_s,energy_J\n1,0.04,110\n1,0.08,105\n".to_string(),
    ];
    let alphabet = b",\n\"0123456789.-eNaAB_xyz ";
    for i in 0..600 {
        let mut b = texts[i % texts.len()].as_bytes().to_vec();
        for _ in 0..rng.random_range(1..6) {
            let i = rng.random_range(0..b.len());
            match rng.random_range(0..3) {
                0 => b[i] = alphabet[rng.random_range(0..alphabet.len())],
                1 => {
                    b.remove(i);
                }
                _ => b.insert(i, rng.random()),
            }
        }
        fitcoupling::io::fuzz::fuzz_csv_readers(&b);
    }
}

#[test]
fn mcap_message_errors_name_topic_and_message() {
    let (tracks, pulses) = flight3d();
    let Tracks::Lab(mut v) = tracks else { unreachable!() };
    v[5].marker = "Q7".into();
    let bytes = mcap_bytes(&Tracks::Lab(v), &pulses, McapWriteOptions::default()).unwrap();
    let e = parse_mcap(Path::new("f.mcap"), &bytes, &strict(2)).unwrap_err().to_string();
    has_all(&e, &["f.mcap", "message", "log time", "Q7"]);
}

// ---------------------------------------------------------------------------

fn write_experiment(dir: &Path) -> PathBuf {
    let craft = Craft::paper_hover();
    write_json(&dir.join("craft.json"), &craft).unwrap();
    write_dlt(&dir.join("dlt.csv"), &rig2()).unwrap();
    fs::write(dir.join("laser.csv"), "flight,t_s,energy_J\n1,0.021,110\n").unwrap();
    let mut text = String::from("flight,frame,t_s,marker,x_m,y_m,z_m\n");
    for frame in 0..5 {
        for (name, p) in &craft.markers_m {
            text.push_str(&format!("1,{frame},{},{name},{},{},{}\n", frame as f64 / 500.0, p[0], p[1], p[2]));
        }
    }
    let tracks = dir.join("tracks.csv");
    fs::write(&tracks, text).unwrap();
    tracks
}

#[test]
fn sidecars_are_found_and_flags_override_them() {
    let dir = tempfile::tempdir().unwrap();
    let tracks = write_experiment(dir.path());
    let spec = ExperimentSpec { tracks: tracks.clone(), ..Default::default() };
    let exp = load_experiment(&spec).unwrap();
    assert_eq!(exp.format, TrackFormat::Tidy);
    assert_eq!(exp.paths.craft, dir.path().join("craft.json"));
    assert_eq!(exp.paths.dlt.as_deref(), Some(dir.path().join("dlt.csv").as_path()));
    assert_eq!(exp.paths.laser.as_deref(), Some(dir.path().join("laser.csv").as_path()));
    assert_eq!(exp.rig.as_ref().map(|r| r.cameras.len()), Some(2));
    assert_eq!(exp.tracks.len(), 40);

    // An explicit laser log and an explicit craft win over the sidecars.
    let other = tempfile::tempdir().unwrap();
    let laser2 = other.path().join("pulses.csv");
    fs::write(&laser2, "t_s,energy_J\n0.001,50\n0.002,60\n").unwrap();
    let mut craft2 = Craft::paper_hover();
    craft2.mass_kg = 0.1;
    write_json(&other.path().join("c.json"), &craft2).unwrap();
    let spec = ExperimentSpec {
        tracks: tracks.clone(),
        laser: Some(laser2.clone()),
        craft: Some(other.path().join("c.json")),
        ..Default::default()
    };
    let exp = load_experiment(&spec).unwrap();
    assert_eq!(exp.craft.mass_kg, 0.1);
    assert_eq!(exp.paths.laser.as_deref(), Some(laser2.as_path()));
    // --rep-rate/--energy override laser.csv.
    let spec = ExperimentSpec {
        tracks: tracks.clone(),
        fixed_laser: Some(FixedLaser { rep_rate_hz: 25.0, energy_j: 110.0 }),
        ..Default::default()
    };
    let exp = load_experiment(&spec).unwrap();
    assert_eq!(exp.paths.laser, None);

    // Without sidecars: clear errors.
    fs::remove_file(dir.path().join("laser.csv")).unwrap();
    let e = load_experiment(&ExperimentSpec { tracks: tracks.clone(), ..Default::default() }).unwrap_err().to_string();
    has_all(&e, &["tracks.csv", "laser log", "repetition rate"]);
    fs::remove_file(dir.path().join("craft.json")).unwrap();
    let e = load_experiment(&ExperimentSpec { tracks, ..Default::default() }).unwrap_err().to_string();
    has_all(&e, &["no craft", "craft file", "craft.json"]);
}

#[test]
fn two_d_tracks_need_a_dlt_file() {
    let dir = tempfile::tempdir().unwrap();
    let tracks = write_experiment(dir.path());
    fs::remove_file(dir.path().join("dlt.csv")).unwrap();
    fs::write(&tracks, format!("{H2}1,0,0,1,A1,1,2\n")).unwrap();
    let e = load_experiment(&ExperimentSpec { tracks, ..Default::default() }).unwrap_err().to_string();
    has_all(&e, &["2D tracks need a DLT", "DLT file"]);
}

#[test]
fn format_is_detected_from_header() {
    let dir = tempfile::tempdir().unwrap();
    let x = dir.path().join("xypts.csv");
    fs::write(&x, "pt1_cam1_X,pt1_cam1_Y\n1,2\n").unwrap();
    assert_eq!(detect_format(&x).unwrap(), TrackFormat::Dltdv);
    let t = dir.path().join("t.csv");
    fs::write(&t, H2).unwrap();
    assert_eq!(detect_format(&t).unwrap(), TrackFormat::Tidy);
    // An MCAP under a .csv name is still MCAP (magic bytes).
    let (tracks, pulses) = flight3d();
    let m = dir.path().join("log.csv");
    fs::write(&m, mcap_bytes(&tracks, &pulses, McapWriteOptions::default()).unwrap()).unwrap();
    assert_eq!(detect_format(&m).unwrap(), TrackFormat::Mcap);
}

// ---------------------------------------------------------------------------
// `fitcoupling ingest` end to end, on a constructed pair of cameras and a
// known pulsed flight: the pulse table must give back the impulses put in.

mod cli {
    use super::*;
    use assert_cmd::Command;
    use fitcoupling::io::table_file::read_table;
    use nalgebra::{Rotation3, Vector3};

    const FPS: f64 = 500.0;
    const N_FRAMES: i64 = 110;
    const G: f64 = 9.80665;

    fn bin() -> Command {
        Command::cargo_bin("fitcoupling").unwrap()
    }

    fn cameras() -> Rig {
        let target = Vector3::new(0.0, 0.0, 0.2);
        let up = Vector3::z();
        Rig {
            cameras: vec![
                Dlt::look_at(Vector3::new(1.6, -1.4, 0.3), target, up, 2400.0, [640.0, 512.0]).unwrap(),
                Dlt::look_at(Vector3::new(-1.5, -1.6, 0.4), target, up, 2200.0, [640.0, 512.0]).unwrap(),
            ],
        }
    }

    /// The known flight: pulses at 25 Hz between frames, each with Δp and ΔL_x.
    struct Truth {
        pulses: Vec<LaserPulse>,
        dp: Vec<Vector3<f64>>,
        dl_x: Vec<f64>,
    }

    fn truth() -> Truth {
        let t: Vec<f64> = (0..4).map(|i| 0.041 + 0.04 * i as f64).collect();
        Truth {
            pulses: t
                .iter()
                .enumerate()
                .map(|(i, &t_s)| LaserPulse { flight: 1, t_s, energy_j: 100.0 + i as f64 })
                .collect(),
            dp: (0..4).map(|i| Vector3::new(0.5e-3 * (i as f64 - 1.5), -0.3e-3, 0.012 + 1e-3 * i as f64)).collect(),
            dl_x: (0..4).map(|i| 2.0e-5 * (1.0 - 0.7 * i as f64)).collect(),
        }
    }

    /// Centre of mass and rotation (about lab x) at time t.
    fn state(tr: &Truth, craft: &Craft, t: f64) -> (Vector3<f64>, Rotation3<f64>) {
        let mut r = Vector3::new(0.01, -0.02, 0.1);
        let mut v = Vector3::new(0.05, 0.02, 0.8);
        let (mut a, mut w) = (0.05, 0.5);
        let mut t0 = 0.0;
        let fly = |r: &mut Vector3<f64>, v: &mut Vector3<f64>, a: &mut f64, w: f64, dt: f64| {
            *r += *v * dt - Vector3::z() * (0.5 * G * dt * dt);
            v.z -= G * dt;
            *a += w * dt;
        };
        for (i, p) in tr.pulses.iter().enumerate() {
            if p.t_s > t {
                break;
            }
            fly(&mut r, &mut v, &mut a, w, p.t_s - t0);
            v += tr.dp[i] / craft.mass_kg;
            w += tr.dl_x[i] / craft.inertia_transverse_kg_m2;
            t0 = p.t_s;
        }
        fly(&mut r, &mut v, &mut a, w, t - t0);
        (r, Rotation3::from_axis_angle(&Vector3::x_axis(), a))
    }

    /// 2D observations (flight, frame, t, camera, marker, u, v), frames 1..=N.
    fn observations(tr: &Truth) -> Vec<(i64, f64, u32, String, f64, f64)> {
        let craft = Craft::paper_hover();
        let rig = cameras();
        let com = Vector3::from(craft.com_m);
        let mut out = Vec::new();
        for frame in 1..=N_FRAMES {
            let t = frame as f64 / FPS;
            let (r, rot) = state(tr, &craft, t);
            for (j, cam) in rig.cameras.iter().enumerate() {
                for (name, m) in &craft.markers_m {
                    let p = r + rot * (Vector3::from(*m) - com);
                    let (u, v) = cam.project(&p);
                    out.push((frame, t, j as u32 + 1, name.clone(), u, v));
                }
            }
        }
        out
    }

    /// A folder with tracks.csv, craft.json, dlt.csv and laser.csv.
    fn experiment(dir: &Path, tr: &Truth) -> PathBuf {
        write_json(&dir.join("craft.json"), &Craft::paper_hover()).unwrap();
        write_dlt(&dir.join("dlt.csv"), &cameras()).unwrap();
        let mut laser = String::from("flight,t_s,energy_J\n");
        for p in &tr.pulses {
            laser.push_str(&format!("1,{:?},{:?}\n", p.t_s, p.energy_j));
        }
        fs::write(dir.join("laser.csv"), laser).unwrap();
        let mut text = String::from(H2);
        for (frame, t, cam, m, u, v) in observations(tr) {
            text.push_str(&format!("1,{frame},{t:?},{cam},{m},{u:?},{v:?}\n"));
        }
        let p = dir.join("tracks.csv");
        fs::write(&p, text).unwrap();
        p
    }

    /// The shipped fixture: the experiment folder plus `flight.mcap`, made by
    /// the MCAP writer from `tracks.csv` and `laser.csv`.
    fn write_fixture(dir: &Path) {
        let tracks = experiment(dir, &truth());
        let read = read_tidy(&tracks, &TrackOptions::default()).unwrap();
        let pulses = fitcoupling::io::laser::read_laser(&dir.join("laser.csv")).unwrap();
        write_mcap(&dir.join("flight.mcap"), &read.tracks, &pulses).unwrap();
    }

    fn fixture_dir() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/ingest")
    }

    /// Rewrites `fixtures/ingest/`:
    /// `cargo test --test it ingest_io::cli::regenerate_ingest_fixture -- --ignored`.
    #[test]
    #[ignore]
    fn regenerate_ingest_fixture() {
        fs::create_dir_all(fixture_dir()).unwrap();
        write_fixture(&fixture_dir());
    }

    #[test]
    fn shipped_fixture_matches_its_generator_and_ingests() {
        let dir = tempfile::tempdir().unwrap();
        write_fixture(dir.path());
        for name in ["tracks.csv", "craft.json", "dlt.csv", "laser.csv"] {
            let shipped = fs::read(fixture_dir().join(name)).unwrap();
            assert!(shipped == fs::read(dir.path().join(name)).unwrap(), "fixtures/ingest/{name} is stale");
        }
        let shipped = read_mcap(&fixture_dir().join("flight.mcap"), &TrackOptions::default()).unwrap();
        let fresh = read_mcap(&dir.path().join("flight.mcap"), &TrackOptions::default()).unwrap();
        assert_eq!(shipped, fresh);
        // The shipped MCAP through the CLI: sidecars craft.json and dlt.csv,
        // the pulses from the log itself.
        let out = dir.path().join("pulses.csv");
        let mcap = fixture_dir().join("flight.mcap");
        let stdout = run_ok(&[mcap.to_str().unwrap(), "--out", out.to_str().unwrap(), "--guard-s", "0.0005"]);
        assert!(stdout.contains("MCAP /laser/pulses"), "{stdout}");
        check_impulses(&read_table(&out).unwrap(), &truth());
    }

    fn run_ok(args: &[&str]) -> String {
        let out = bin().arg("ingest").args(args).output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout).to_string();
        assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
        stdout
    }

    fn run_err(args: &[&str]) -> String {
        let out = bin().arg("ingest").args(args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stdout));
        String::from_utf8_lossy(&out.stderr).to_string()
    }

    fn col(t: &Table, name: &str) -> Vec<f64> {
        t.f64(name).unwrap_or_else(|| panic!("no column {name}: {:?}", t.names()))
    }

    fn check_impulses(t: &Table, tr: &Truth) {
        assert_eq!(t.n_rows(), 4, "{:?}", t.names());
        let (px, py, pz, lx) = (col(t, "dp_x_Ns"), col(t, "dp_y_Ns"), col(t, "dp_z_Ns"), col(t, "dL_x_Nms"));
        for i in 0..4 {
            // Noise-free: exact to the conditioning of the fits.
            assert!((px[i] - tr.dp[i].x).abs() < 1e-7, "dp_x {i}: {} vs {}", px[i], tr.dp[i].x);
            assert!((py[i] - tr.dp[i].y).abs() < 1e-7, "dp_y {i}: {} vs {}", py[i], tr.dp[i].y);
            assert!((pz[i] - tr.dp[i].z).abs() < 1e-7, "dp_z {i}: {} vs {}", pz[i], tr.dp[i].z);
            assert!((lx[i] - tr.dl_x[i]).abs() < 1e-9, "dL_x {i}: {} vs {}", lx[i], tr.dl_x[i]);
        }
    }

    #[test]
    fn tidy_2d_with_sidecars_recovers_the_impulses() {
        let dir = tempfile::tempdir().unwrap();
        let tr = truth();
        let tracks = experiment(dir.path(), &tr);
        let out = dir.path().join("pulses.parquet");
        let poses = dir.path().join("poses.csv");
        let before = fs::read(&tracks).unwrap();
        let stdout = run_ok(&[
            tracks.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--poses",
            poses.to_str().unwrap(),
            "--guard-s",
            "0.0005",
        ]);
        for part in ["flights: 1", "frames: 110", "pulses: 4 kept, 0 excluded", "median residuals", "laser.csv"] {
            assert!(stdout.contains(part), "{part:?} not in\n{stdout}");
        }
        let t = read_table(&out).unwrap();
        check_impulses(&t, &tr);
        let e = col(&t, "energy_J");
        let cmz = col(&t, "c_m_z");
        for i in 0..4 {
            assert_eq!(e[i], tr.pulses[i].energy_j);
            assert!((cmz[i] - tr.dp[i].z / e[i]).abs() < 1e-9);
            assert!((col(&t, "t_s")[i] - tr.pulses[i].t_s).abs() < 1e-12);
        }
        let p = read_table(&poses).unwrap();
        assert_eq!(p.n_rows(), 110);
        for c in
            ["flight", "frame", "t_s", "x_m", "y_m", "z_m", "theta_x_rad", "theta_y_rad", "rms_residual_m", "n_markers"]
        {
            assert!(p.has(c), "{c}");
        }
        // The centre of mass at frame 10, against the truth.
        let craft = Craft::paper_hover();
        let (r, _) = state(&tr, &craft, 10.0 / FPS);
        assert!((col(&p, "z_m")[9] - r.z).abs() < 1e-9);
        assert_eq!(fs::read(&tracks).unwrap(), before, "the input was modified");
    }

    #[test]
    fn mcap_and_dltdv_inputs_give_the_same_pulses() {
        let tr = truth();
        let obs = observations(&tr);
        // MCAP with the pulses inside; craft and DLT as sidecars.
        let dir = tempfile::tempdir().unwrap();
        write_json(&dir.path().join("craft.json"), &Craft::paper_hover()).unwrap();
        write_dlt(&dir.path().join("dlt.csv"), &cameras()).unwrap();
        let tracks = Tracks::Image(
            obs.iter()
                .map(|(frame, t, camera, marker, u, v)| fitcoupling::ingest::tracks::Observation2d {
                    flight: 1,
                    frame: *frame,
                    t_s: *t,
                    camera: *camera,
                    marker: marker.clone(),
                    u_px: *u,
                    v_px: *v,
                })
                .collect(),
        );
        let mcap = dir.path().join("flight.mcap");
        write_mcap(&mcap, &tracks, &tr.pulses).unwrap();
        let out = dir.path().join("pulses.csv");
        let stdout = run_ok(&[mcap.to_str().unwrap(), "--out", out.to_str().unwrap(), "--guard-s", "0.0005"]);
        assert!(stdout.contains("(mcap)") && stdout.contains("/laser/pulses"), "{stdout}");
        check_impulses(&read_table(&out).unwrap(), &tr);

        // DLTdv xypts.csv: one row per frame, points renamed by --marker-map.
        let names: Vec<String> = Craft::paper_hover().markers_m.keys().cloned().collect();
        let mut header = Vec::new();
        for (k, _) in names.iter().enumerate() {
            for cam in 1..=2 {
                header.push(format!("pt{}_cam{cam}_X,pt{}_cam{cam}_Y", k + 1, k + 1));
            }
        }
        let mut text = header.join(",") + "\n";
        for frame in 1..=N_FRAMES {
            let mut row = Vec::new();
            for name in &names {
                for cam in 1..=2u32 {
                    let o = obs.iter().find(|o| o.0 == frame && o.2 == cam && &o.3 == name).unwrap();
                    row.push(format!("{:?},{:?}", o.4, o.5));
                }
            }
            text.push_str(&(row.join(",") + "\n"));
        }
        let xy = dir.path().join("xypts.csv");
        fs::write(&xy, text).unwrap();
        let laser = dir.path().join("pulses_log.csv");
        let mut l = String::from("t_s,energy_J\n");
        for p in &tr.pulses {
            l.push_str(&format!("{:?},{:?}\n", p.t_s, p.energy_j));
        }
        fs::write(&laser, l).unwrap();
        let map: Vec<String> = names.iter().enumerate().map(|(k, n)| format!("pt{}={n}", k + 1)).collect();
        let out2 = dir.path().join("pulses2.csv");
        run_ok(&[
            xy.to_str().unwrap(),
            "--fps",
            "500",
            // Row 1 is frame 1 of `observations`, at 1/fps in the laser's clock.
            "--t0-s",
            "0.002",
            "--laser",
            laser.to_str().unwrap(),
            "--marker-map",
            &map.join(","),
            "--out",
            out2.to_str().unwrap(),
            "--guard-s",
            "0.0005",
        ]);
        check_impulses(&read_table(&out2).unwrap(), &tr);
    }

    #[test]
    fn rep_rate_mode_finds_the_pulses() {
        let dir = tempfile::tempdir().unwrap();
        let tr = truth();
        let tracks = experiment(dir.path(), &tr);
        let out = dir.path().join("pulses.csv");
        let stdout = run_ok(&[
            tracks.to_str().unwrap(),
            "--rep-rate",
            "25",
            "--energy",
            "110",
            "--out",
            out.to_str().unwrap(),
            "--guard-s",
            "0.0005",
        ]);
        assert!(stdout.contains("pulse phase t0 = 0.041000 s"), "{stdout}");
        // A 25 Hz laser also fires at 0.201 s, inside the recording, with no
        // impulse in this flight: the grid has five pulses, the fifth empty.
        let t = read_table(&out).unwrap();
        let (ts, pz, e) = (col(&t, "t_s"), col(&t, "dp_z_Ns"), col(&t, "energy_J"));
        assert_eq!(ts.len(), 5, "{stdout}");
        for (i, p) in tr.pulses.iter().enumerate() {
            assert!((ts[i] - p.t_s).abs() < 1e-9, "pulse {i}: {} vs {}", ts[i], p.t_s);
            assert!((pz[i] - tr.dp[i].z).abs() < 1e-7, "dp_z {i}: {} vs {}", pz[i], tr.dp[i].z);
            assert_eq!(e[i], 110.0);
        }
        assert!((ts[4] - 0.201).abs() < 1e-9 && pz[4].abs() < 1e-7, "{} {}", ts[4], pz[4]);
    }

    #[test]
    fn one_camera_frames_and_too_few_markers_are_counted() {
        let dir = tempfile::tempdir().unwrap();
        let tr = truth();
        let tracks = experiment(dir.path(), &tr);
        // Frame 30: camera 2 saw nothing; frame 50: only A1 and A2 were seen.
        let text = fs::read_to_string(&tracks).unwrap();
        let kept: Vec<&str> = text
            .lines()
            .filter(|l| {
                let c: Vec<&str> = l.split(',').collect();
                !(c[1] == "30" && c[3] == "2" || c[1] == "50" && !matches!(c[4], "A1" | "A2"))
            })
            .collect();
        fs::write(&tracks, kept.join("\n") + "\n").unwrap();
        let out = dir.path().join("p.csv");
        let stdout = run_ok(&[tracks.to_str().unwrap(), "--out", out.to_str().unwrap(), "--guard-s", "0.0005"]);
        for part in ["poses: 108 kept, 2 rejected (2 with < 3 markers", "8 seen by one camera", "pulses: 4 kept"] {
            assert!(stdout.contains(part), "{part:?} not in\n{stdout}");
        }
        check_impulses(&read_table(&out).unwrap(), &tr);
    }

    #[test]
    fn cli_errors_are_clear() {
        let dir = tempfile::tempdir().unwrap();
        let tr = truth();
        let tracks = experiment(dir.path(), &tr);
        let t = tracks.to_str().unwrap();
        // Never overwrite an input.
        let e = run_err(&[t, "--out", t]);
        assert!(e.contains("refusing to overwrite"), "{e}");
        let dlt = dir.path().join("dlt.csv");
        let e = run_err(&[t, "--out", dlt.to_str().unwrap()]);
        assert!(e.contains("refusing to overwrite"), "{e}");
        // A DLT file with one camera: camera 2 is missing.
        let one = dir.path().join("one.csv");
        let text: String = fs::read_to_string(&dlt)
            .unwrap()
            .lines()
            .map(|l| l.split(',').next().unwrap().to_string() + "\n")
            .collect();
        fs::write(&one, text).unwrap();
        let out = dir.path().join("p.csv");
        let e = run_err(&[t, "--dlt", one.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert!(e.contains("tracks.csv") && e.contains("camera 2") && e.contains("one.csv"), "{e}");
        assert!(!out.exists());
        // An unknown marker.
        let bad = dir.path().join("bad.csv");
        fs::write(&bad, format!("{H2}1,1,0.002,1,A1,1,2\n1,1,0.002,2,Q1,1,2\n")).unwrap();
        let e = run_err(&[bad.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert!(e.contains("bad.csv") && e.contains("row 2") && e.contains("Q1"), "{e}");
        // A laser log and a rep rate together is a usage error (clap).
        let out2 = bin()
            .args(["ingest", t, "--laser", "l.csv", "--rep-rate", "25", "--energy", "1", "--out", "x.csv"])
            .output()
            .unwrap();
        assert!(!out2.status.success());
        // Bad --marker-map.
        let e = run_err(&[t, "--marker-map", "pt1", "--out", out.to_str().unwrap()]);
        assert!(e.contains("--marker-map"), "{e}");
    }
}

// ---------------------------------------------------------------------------
// Flight by flight (issue 13, item 9): the streamed reader gives what the
// whole-file reader gives, and falls back to it for files it cannot stream.

/// Read `text` both ways: (streamed?, all flights concatenated, whole-file read).
fn both_ways(text: &str, opts: &TrackOptions) -> (bool, Result<String, String>, Result<String, String>) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("tracks.csv");
    fs::write(&p, text).unwrap();
    let show = |r: fitcoupling::io::tidy_tracks::ReadTracks| format!("{r:?}");
    let whole = read_tidy(&p, opts).map(show).map_err(|e| e.to_string());
    match fitcoupling::io::flights::read_tidy_flights(&p, opts) {
        Ok(f) => {
            let streamed = f.is_streaming();
            (streamed, f.read_all().map(show).map_err(|e| e.to_string()), whole)
        }
        Err(e) => (false, Err(e.to_string()), whole),
    }
}

#[test]
fn flights_are_streamed_from_a_sorted_csv_with_the_whole_file_result() {
    let rows = format!(
        "{H2}1,1,0.002,2,A2,5,6\n1,0,0,1,A1,1,2\n1,0,0,2,A1,NaN,2\n2,0,0,1,A1,1,2\n2,1,0.002,1,B1,3,4\n3,0,0,1,A1,,\n5,0,0,1,A2,7,8\n"
    );
    let (streamed, flights, whole) = both_ways(&rows, &strict(2));
    assert!(streamed);
    assert_eq!(flights, whole);
    assert!(whole.unwrap().contains("n_missing: 2"));
}

#[test]
fn an_unsorted_or_quoted_csv_is_read_whole_with_the_same_result() {
    let unsorted = format!("{H2}2,0,0,1,A1,1,2\n1,0,0,1,A1,1,2\n2,1,0.002,1,A1,1,2\n");
    let quoted = format!("{H2}1,0,0,1,\"A1\",1,2\n");
    let ragged = format!("{H2}1,0,0,1,A1,1\n");
    let crlf = "flight,frame,t_s,camera,marker,u_px,v_px\r\n1,0,0,1,A1,1,2\r\n".to_string();
    for text in [unsorted, quoted, ragged, crlf] {
        let (streamed, flights, whole) = both_ways(&text, &strict(2));
        assert!(!streamed, "{text:?}");
        assert_eq!(flights, whole, "{text:?}");
    }
}

#[test]
fn streamed_errors_name_the_same_row_and_field() {
    for text in [
        // A duplicate in flight 2, rows counted over the whole file.
        format!("{H2}1,0,0,1,A1,1,2\n2,0,0,1,A1,1,2\n2,0,0,1,A1,3,4\n"),
        // Time going backwards, an inconsistent frame time, a bad cell, an unknown marker, a bad camera.
        format!("{H2}1,0,0,1,A1,1,2\n2,0,0.01,1,A1,1,2\n2,1,0.005,1,A1,1,2\n"),
        format!("{H2}1,0,0,1,A1,1,2\n1,0,0.5,1,A2,1,2\n"),
        format!("{H2}1,0,0,1,A1,1,2\n2,0,zero,1,A1,1,2\n"),
        format!("{H2}1,0,0,1,A1,1,2\n2,0,0,1,Q9,1,2\n"),
        format!("{H2}1,0,0,1,A1,1,2\n2,0,0,7,A1,1,2\n"),
        // Every observation missing.
        format!("{H2}1,0,0,1,A1,NaN,2\n2,0,0,1,A1,,\n"),
    ] {
        let (streamed, flights, whole) = both_ways(&text, &strict(2));
        assert!(streamed, "{text:?}");
        assert!(whole.is_err(), "{text:?}");
        assert_eq!(flights, whole, "{text:?}");
    }
}
