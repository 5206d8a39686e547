//! A campaign folder of DLTdv trials as the main job's input: the hover_a
//! fixture written as DLTdv 8 writes a digitised campaign (one subfolder per
//! flight with its `xypts.csv` and `offsets.csv`, the points named pt1…pt7,
//! pt7 a ground reference that is no marker, the DLT as `*DLTcoefs.csv`,
//! the laser log naming the folders) gives the same coefficients as the
//! tidy tracks it was written from.

use crate::support::campaign as campaign_support;
use crate::support::chain;

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use assert_cmd::Command;
use serde_json::Value;

use campaign_support::{TOL_REL, compare, strip_fit};
use chain::root;
use fitcoupling::campaign::{self, CampaignInputs, CampaignOptions};
use fitcoupling::io::track_formats::TrackFormat;

/// One row of the fixture's tidy 2D tracks.
struct Row {
    flight: u32,
    frame: usize,
    camera: usize,
    marker: String,
    u: String,
    v: String,
}

fn tidy_rows(path: &Path) -> Vec<Row> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("flight,frame,t_s,camera,marker,u_px,v_px"));
    lines
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            Row {
                flight: c[0].parse().unwrap(),
                frame: c[1].parse().unwrap(),
                camera: c[3].parse().unwrap(),
                marker: c[4].into(),
                u: c[5].into(),
                v: c[6].into(),
            }
        })
        .collect()
}

/// The folder name of flight `f`.
fn label(f: u32) -> String {
    format!("hover{f:02}")
}

/// Write `rows` (flights `keep`) as a DLTdv campaign folder in `dir`: per
/// flight `hoverNN/hoverNNxypts.csv` (points outer, cameras inner, X then Y;
/// one row per frame from frame 0; NaN where not digitised) with the ground
/// point pt9 fixed in both images, and `hoverNNoffsets.csv` of zeros.
/// Returns the point → marker map.
fn write_trials(dir: &Path, rows: &[Row], keep: &[u32]) -> BTreeMap<String, String> {
    let src = root().join("fixtures/hover_a");
    let markers: Vec<String> = {
        let mut m: Vec<String> = rows.iter().map(|r| r.marker.clone()).collect();
        m.sort();
        m.dedup();
        m
    };
    let points: BTreeMap<String, String> =
        markers.iter().enumerate().map(|(i, m)| (format!("pt{}", i + 1), m.clone())).collect();
    let point_of: BTreeMap<&str, usize> = markers.iter().enumerate().map(|(i, m)| (m.as_str(), i)).collect();
    let n_points = markers.len() + 1; // + the ground point
    std::fs::create_dir_all(dir).unwrap();
    std::fs::copy(src.join("dlt.csv"), dir.join("calibrationDLTcoefs.csv")).unwrap();
    std::fs::copy(src.join("craft.json"), dir.join("craft.json")).unwrap();
    let laser = std::fs::read_to_string(src.join("laser.csv")).unwrap();
    let mut out = String::from("flight,t_s,energy_J\n");
    for l in laser.lines().skip(1) {
        let (f, rest) = l.split_once(',').unwrap();
        let f: u32 = f.parse().unwrap();
        if keep.contains(&f) {
            writeln!(out, "{},{rest}", label(f)).unwrap();
        }
    }
    std::fs::write(dir.join("laser.csv"), out).unwrap();
    for &f in keep {
        let fl: Vec<&Row> = rows.iter().filter(|r| r.flight == f).collect();
        let n_frames = fl.iter().map(|r| r.frame).max().unwrap() + 1;
        let mut grid = vec![vec!["NaN".to_string(); n_points * 4]; n_frames];
        for r in &fl {
            let c = point_of[r.marker.as_str()] * 4 + (r.camera - 1) * 2;
            grid[r.frame][c] = r.u.clone();
            grid[r.frame][c + 1] = r.v.clone();
        }
        for row in &mut grid {
            let g = (n_points - 1) * 4;
            row[g..g + 4].clone_from_slice(&["12.5", "700.25", "1013.0", "688.75"].map(String::from));
        }
        let mut text = String::new();
        let header: Vec<String> = (1..=n_points)
            .flat_map(|p| (1..=2).flat_map(move |c| ["X", "Y"].map(|a| format!("pt{p}_cam{c}_{a}"))))
            .collect();
        writeln!(text, "{}", header.join(",")).unwrap();
        for row in &grid {
            writeln!(text, "{}", row.join(",")).unwrap();
        }
        let trial = dir.join(label(f));
        std::fs::create_dir_all(&trial).unwrap();
        std::fs::write(trial.join(format!("{}xypts.csv", label(f))), text).unwrap();
        let offsets = "cam1_offset,cam2_offset\n".to_string() + &"0.000000,0.000000\n".repeat(n_frames);
        std::fs::write(trial.join(format!("{}offsets.csv", label(f))), offsets).unwrap();
    }
    points
}

/// The same flights as tidy tracks beside the fixture's sidecars.
fn write_tidy(dir: &Path, keep: &[u32]) -> PathBuf {
    let src = root().join("fixtures/hover_a");
    std::fs::create_dir_all(dir).unwrap();
    for name in ["dlt.csv", "craft.json"] {
        std::fs::copy(src.join(name), dir.join(name)).unwrap();
    }
    for name in ["tracks.csv", "laser.csv"] {
        let text = std::fs::read_to_string(src.join(name)).unwrap();
        let mut lines = text.lines();
        let mut out = lines.next().unwrap().to_string() + "\n";
        for l in lines.filter(|l| keep.contains(&l.split(',').next().unwrap().parse().unwrap())) {
            out.push_str(l);
            out.push('\n');
        }
        std::fs::write(dir.join(name), out).unwrap();
    }
    dir.join("tracks.csv")
}

/// The craft file with the point → marker map.
fn add_points(craft: &Path, points: &BTreeMap<String, String>) {
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(craft).unwrap()).unwrap();
    v["points"] = serde_json::to_value(points).unwrap();
    std::fs::write(craft, serde_json::to_string_pretty(&v).unwrap()).unwrap();
}

#[test]
fn a_dltdv_campaign_folder_gives_the_coefficients_of_its_tidy_tracks() {
    let tmp = tempfile::tempdir().unwrap();
    let rows = tidy_rows(&root().join("fixtures/hover_a/tracks.csv"));
    let all: Vec<u32> = (1..=30).collect();
    let trials = tmp.path().join("campaign");
    let points = write_trials(&trials, &rows, &all);
    add_points(&trials.join("craft.json"), &points);

    let mut inputs = CampaignInputs::beside(&trials);
    inputs.experiment.fps = Some(500.0);
    let c = campaign::run(&inputs, &CampaignOptions::default()).unwrap_or_else(|e| panic!("{e:#}"));
    let tidy = campaign_support::run(&root().join("fixtures/hover_a/tracks.csv"));

    let (a, b) = (serde_json::to_value(&c.coefficients).unwrap(), serde_json::to_value(&tidy.coefficients).unwrap());
    compare("$", &strip_fit(a), &strip_fit(b), TOL_REL);
    assert_eq!(c.analysis.verdict, tidy.analysis.verdict);
    assert_eq!(c.headline.verdict, tidy.headline.verdict);

    // The folder's files, found without flags.
    let e = &c.experiment;
    assert_eq!(e.format, TrackFormat::Trials);
    assert_eq!(e.paths.dlt.as_deref(), Some(trials.join("calibrationDLTcoefs.csv").as_path()));
    assert_eq!(e.paths.laser.as_deref(), Some(trials.join("laser.csv").as_path()));
    // Flights numbered by the number ending their names, labelled by the names.
    assert_eq!(e.flight_labels.len(), 30);
    assert_eq!(e.flight_labels[&7], "hover07");
    assert_eq!(c.ingest.summary.pulses_kept, tidy.ingest.summary.pulses_kept);
    let labels = c.pulse_table().str("flight_label").expect("a flight_label column");
    let flights = c.pulse_table().i64("flight").unwrap();
    assert!(labels.iter().zip(&flights).all(|(l, f)| *l == label(*f as u32)));
    // The ground point, skipped once with its row count: digitised in every row of every trial.
    let n_rows: usize =
        (1..=30).map(|f| rows.iter().filter(|r| r.flight == f).map(|r| r.frame).max().unwrap() + 1).sum();
    assert_eq!(e.skipped_points.len(), 1, "{:?}", e.skipped_points);
    let s = &e.skipped_points[0];
    let ground = format!("pt{}", points.len() + 1);
    assert_eq!((s.point.as_str(), s.rows, s.files), (ground.as_str(), n_rows, 30));
    // The report names the flights by folder.
    let html = fitcoupling::report::render(
        &c.report_input(tmp.path(), String::new()),
        &fitcoupling::report::RenderOptions::default(),
        &mut || {},
    )
    .unwrap()
    .html;
    assert!(html.contains("flight hover07: "), "the per-flight sections are labelled");
}

#[test]
fn the_binary_on_a_trials_folder_with_fps_and_marker_map_equals_the_tidy_run() {
    let tmp = tempfile::tempdir().unwrap();
    let rows = tidy_rows(&root().join("fixtures/hover_a/tracks.csv"));
    let keep: Vec<u32> = (1..=12).collect();
    let trials = tmp.path().join("trials");
    let points = write_trials(&trials, &rows, &keep);
    let tidy = write_tidy(&tmp.path().join("tidy"), &keep);
    let map: Vec<String> = points.iter().map(|(p, m)| format!("{p}={m}")).collect();
    let run = |args: &[&str], out: &Path| {
        let o = Command::cargo_bin("fitcoupling")
            .unwrap()
            .args(args)
            .args(["--out-dir", out.to_str().unwrap(), "--quiet", "--no-figures"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let coeffs: Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("coefficients.json")).unwrap()).unwrap();
        (coeffs, String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let (a, stderr) = run(
        &[trials.to_str().unwrap(), "--fps", "500", "--marker-map", &map.join(",")],
        &tmp.path().join("out_trials"),
    );
    let (b, _) = run(&[tidy.to_str().unwrap()], &tmp.path().join("out_tidy"));
    compare("$", &strip_fit(a), &strip_fit(b), TOL_REL);
    // One warning for the ground point, with its row count.
    let warnings: Vec<&str> = stderr.lines().filter(|l| l.starts_with("warning:")).collect();
    assert_eq!(warnings.len(), 1, "{stderr}");
    let ground = format!("\"pt{}\"", points.len() + 1);
    assert!(warnings[0].contains(&ground) && warnings[0].contains("digitised rows of 12 files"), "{stderr}");
}

#[test]
fn a_laser_log_naming_no_trial_is_an_error_naming_the_row() {
    let tmp = tempfile::tempdir().unwrap();
    let rows = tidy_rows(&root().join("fixtures/hover_a/tracks.csv"));
    let trials = tmp.path().join("trials");
    let points = write_trials(&trials, &rows, &[1, 2]);
    add_points(&trials.join("craft.json"), &points);
    let laser = std::fs::read_to_string(trials.join("laser.csv")).unwrap().replacen("hover02", "hover2", 1);
    std::fs::write(trials.join("laser.csv"), laser).unwrap();
    let mut inputs = CampaignInputs::beside(&trials);
    inputs.experiment.fps = Some(500.0);
    let e = format!("{:#}", campaign::open(&inputs).err().expect("an error"));
    assert!(e.contains("laser.csv") && e.contains("\"hover2\"") && e.contains("hover01, hover02"), "{e}");
}

#[test]
fn synth_format_dltdv_writes_a_campaign_folder_that_reads_back_as_its_tidy_twin() {
    let tmp = tempfile::tempdir().unwrap();
    let truth = root().join("fixtures/truth_hover.json");
    for (format, dir) in [("tidy", "tidy"), ("dltdv", "trials")] {
        let o = Command::cargo_bin("fitcoupling")
            .unwrap()
            .args(["synth", truth.to_str().unwrap(), "--flights", "8", "--seed", "5", "--quiet", "--format", format])
            .args(["--out-dir", tmp.path().join(dir).to_str().unwrap()])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let trials = tmp.path().join("trials");
    assert!(trials.join("flight03/flight03xypts.csv").is_file() && trials.join("synthDLTcoefs.csv").is_file());
    let mut inputs = CampaignInputs::beside(&trials);
    inputs.experiment.fps = Some(500.0);
    let a = campaign::run(&inputs, &CampaignOptions::default()).unwrap_or_else(|e| panic!("{e:#}"));
    let b = campaign_support::run(&tmp.path().join("tidy/tracks.csv"));
    let (ca, cb) = (serde_json::to_value(&a.coefficients).unwrap(), serde_json::to_value(&b.coefficients).unwrap());
    compare("$", &strip_fit(ca), &strip_fit(cb), TOL_REL);
    assert_eq!(a.ingest.summary.pulses_kept, b.ingest.summary.pulses_kept);
    assert!(a.ingest.summary.pulses_kept > 50, "a campaign worth comparing: {}", a.ingest.summary.pulses_kept);
    assert!(a.experiment.skipped_points.is_empty());
    assert_eq!(a.experiment.flight_labels[&3], "flight03");
}
