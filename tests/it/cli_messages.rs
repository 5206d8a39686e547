//! The binary's messages point at the real fault (the file that holds it,
//! never an output file), say each cause once, and a failed run leaves no
//! output behind; a closed pipe ends quietly.

use std::path::{Path, PathBuf};
use std::process::{Command as StdCommand, Output, Stdio};

use assert_cmd::Command;
use assert_cmd::cargo::CommandCargoExt;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn bin() -> Command {
    Command::cargo_bin("fitcoupling").unwrap()
}

/// A copy of `fixtures/hover_a_flight1` (tracks, craft, DLT, laser log) in `dir`.
fn flight1(dir: &Path) -> PathBuf {
    let src = root().join("fixtures/hover_a_flight1");
    for f in ["tracks.csv", "craft.json", "dlt.csv", "laser.csv"] {
        std::fs::copy(src.join(f), dir.join(f)).unwrap();
    }
    dir.join("tracks.csv")
}

/// Rewrite the CSV at `path`: keep the rows `keep` accepts and the columns
/// not in `drop` (the header is kept).
fn rewrite_csv(path: &Path, keep: impl Fn(&[&str]) -> bool, drop: &[&str]) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let kept: Vec<usize> = (0..header.len()).filter(|&i| !drop.contains(&header[i])).collect();
    let pick = |cells: &[&str]| kept.iter().map(|&i| cells[i]).collect::<Vec<_>>().join(",");
    let mut out = pick(&header) + "\n";
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        if keep(&cells) {
            out += &(pick(&cells) + "\n");
        }
    }
    std::fs::write(path, out).unwrap();
}

/// The entries of a folder, sorted.
fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn a_missing_tracks_file_is_named_as_such() {
    let dir = tempfile::tempdir().unwrap();
    let out = bin().current_dir(dir.path()).arg("nothere.csv").output().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("nothere.csv: no such file: expected a tracks file"), "{err}");
    assert!(!err.contains("craft"), "blames the craft file: {err}");
    assert!(entries(dir.path()).is_empty(), "{:?}", entries(dir.path()));
}

#[test]
fn a_folder_as_the_tracks_is_named_as_such() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("campaign")).unwrap();
    let out = bin().current_dir(dir.path()).arg("campaign").output().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    // A folder is read as a campaign folder of trials; an empty one says what it lacks.
    assert!(err.contains("campaign: no trial: expected one subfolder per flight"), "{err}");
    assert!(!err.contains("craft"), "blames the craft file: {err}");
    assert_eq!(entries(dir.path()), ["campaign"]);
}

/// Tracks of camera 1 only: nothing triangulates. The error gives the
/// ingest's reasons and names the tracks, not the pulse table it would
/// have written, and the output folder does not appear.
#[test]
fn tracks_from_one_camera_give_the_reasons_and_leave_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let tracks = flight1(dir.path());
    rewrite_csv(&tracks, |c| c[3] == "1", &[]);
    let out = bin().arg(&tracks).args(["--out-dir"]).arg(dir.path().join("f1")).output().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("tracks.csv: ingest: flight 1: no marker is seen by two cameras"), "{err}");
    assert!(err.contains("camera 1 only; the DLT has 2 cameras"), "{err}");
    assert!(!err.contains("pulses.parquet") && !err.contains("no rows"), "{err}");
    assert_eq!(entries(dir.path()), ["craft.json", "dlt.csv", "laser.csv", "tracks.csv"]);
}

/// Frames without times at a wrong frame rate (50 fps for 500): two frames
/// between pulses. The error lists the exclusions the ingest made.
#[test]
fn a_wrong_frame_rate_gives_the_exclusions_and_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let tracks = flight1(dir.path());
    rewrite_csv(&tracks, |_| true, &["t_s"]);
    let out = bin().arg(&tracks).args(["--fps", "50", "--out-dir"]).arg(dir.path().join("f1")).output().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    // The log-against-motion check finds it before any segment is fitted.
    assert!(err.contains("laser.csv: laser log: it does not cover the tracked flights"), "{err}");
    assert!(err.contains("a wrong frame rate or time base"), "{err}");
    assert!(!err.contains("pulses.parquet"), "{err}");
    assert_eq!(entries(dir.path()), ["craft.json", "dlt.csv", "laser.csv", "tracks.csv"]);
}

/// `fitcoupling ingest` that keeps no pulse (every segment shorter than
/// `--min-frames`) says why, as the main job does, and writes no pulse table.
#[test]
fn ingest_without_a_pulse_gives_the_reasons_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let tracks = flight1(dir.path());
    let table = dir.path().join("p.parquet");
    let out = bin().arg("ingest").arg(&tracks).args(["--min-frames", "100000", "--out"]).arg(&table).output().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("no pulse could be measured"), "{err}");
    assert!(err.contains("tracks.csv"), "{err}");
    assert!(!table.exists(), "{err}");
}

/// A failure after the ingest (here an output in the way, found before any
/// fit) leaves the output folder as it was: a second run into an existing
/// folder replaces its files only when the whole run succeeds.
#[test]
fn a_run_writes_its_folder_whole() {
    let dir = tempfile::tempdir().unwrap();
    let tracks = flight1(dir.path());
    let out_dir = dir.path().join("f1");
    let ok = bin()
        .arg(&tracks)
        .args(["--quiet", "--no-figures", "--mc-samples", "2000", "--out-dir"])
        .arg(&out_dir)
        .output()
        .unwrap();
    assert!(ok.status.success(), "{}", stderr(&ok));
    assert_eq!(
        entries(&out_dir),
        ["coefficients.json", "pulses.parquet", "report.html", "report.json", "report.md", "segments.parquet"]
    );
    // No staging folder is left beside it.
    assert_eq!(entries(dir.path()), ["craft.json", "dlt.csv", "f1", "laser.csv", "tracks.csv"]);

    // The same run with one camera fails and leaves the first run's files untouched.
    let read = |name: &str| std::fs::read(out_dir.join(name)).unwrap();
    let before = [read("pulses.parquet"), read("report.json")];
    rewrite_csv(&tracks, |c| c[3] == "1", &[]);
    let bad = bin().arg(&tracks).args(["--quiet", "--out-dir"]).arg(&out_dir).output().unwrap();
    assert_eq!(bad.status.code(), Some(2), "{}", stderr(&bad));
    assert!([read("pulses.parquet"), read("report.json")] == before, "the failed run changed the outputs");
    assert_eq!(entries(dir.path()), ["craft.json", "dlt.csv", "f1", "laser.csv", "tracks.csv"]);
}

/// An unreadable input (a folder where the craft file should be): the
/// operating system's reason is printed once.
#[test]
fn no_message_repeats_its_cause() {
    let dir = tempfile::tempdir().unwrap();
    let tracks = flight1(dir.path());
    std::fs::create_dir(dir.path().join("craftdir")).unwrap();
    let out = bin().arg(&tracks).arg("--craft").arg(dir.path().join("craftdir")).output().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("craftdir"), "{err}");
    assert_eq!(err.matches("os error").count(), 1, "{err}");

    // An output path that is a folder: the same.
    std::fs::create_dir(dir.path().join("out.parquet")).unwrap();
    let out = bin().args(["ingest"]).arg(&tracks).arg("--out").arg(dir.path().join("out.parquet")).output().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.matches("os error").count(), 1, "{err}");
}

/// `synth --fps 50000` with the default 0.2 ms camera offset: the message
/// names the two flags, not a key of a file.
#[test]
fn synth_blames_the_flags_it_was_given() {
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .args(["synth"])
        .arg(root().join("fixtures/truth_hover.json"))
        .args(["--flights", "1", "--fps", "50000", "--out-dir"])
        .arg(dir.path().join("s"))
        .output()
        .unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--time-offset-s") && err.contains("--fps 50000"), "{err}");
    assert!(!err.contains("time_offsets_s") && !err.contains("truth_hover.json"), "{err}");
    assert!(entries(dir.path()).is_empty());

    // A flag out of its range is named as the flag.
    let out = bin()
        .args(["synth"])
        .arg(root().join("fixtures/truth_hover.json"))
        .args(["--flights", "1", "--drop-prob", "1.5", "--out-dir"])
        .arg(dir.path().join("s"))
        .output()
        .unwrap();
    let err = stderr(&out);
    assert!(err.contains("--drop-prob: expected a probability in [0, 1), found 1.5"), "{err}");
}

/// stdout closed before the program writes: no panic, no message.
#[test]
fn a_broken_pipe_ends_quietly() {
    let mut child = StdCommand::cargo_bin("fitcoupling")
        .unwrap()
        .args(["stability", "--json"])
        .arg(root().join("tests/data/golden/hover_a_coefficients.json"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = stderr(&out);
    assert!(err.is_empty(), "{err}");
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        assert!(out.status.success() || out.status.signal() == Some(13), "{:?}", out.status);
    }
}

/// `fit` of a plane-frame table (no lab-frame columns): by default the plane
/// fields are fitted per field with a note (on stdout, with the report)
/// naming the columns; an explicit
/// `--estimator joint` is an error naming the file once and the column.
#[test]
fn fit_without_lab_frame_columns_falls_back_or_names_the_column() {
    let d = tempfile::tempdir().unwrap();
    let table = root().join("tests/data/golden/plane_pulses.csv");
    let out = d.path().join("coefficients.json");
    let ok = bin().args(["fit"]).arg(&table).arg("--out").arg(&out).assert().success();
    let stdout = String::from_utf8_lossy(&ok.get_output().stdout).to_string();
    assert!(stdout.contains("note: plane fields fitted per field") && stdout.contains("theta_x_rad"), "{stdout}");
    assert!(out.exists());
    let out2 = d.path().join("joint.json");
    let bad = bin().args(["fit"]).arg(&table).arg("--out").arg(&out2).args(["--estimator", "joint"]).assert().failure();
    let stderr = String::from_utf8_lossy(&bad.get_output().stderr).to_string();
    assert!(stderr.contains("missing column \"theta_x_rad\""), "{stderr}");
    assert_eq!(stderr.matches("plane_pulses.csv").count(), 1, "{stderr}");
    assert!(!out2.exists());
}
