//! The whole chain over seeds: `fitcoupling synth` → `fitcoupling TRACKS`,
//! and the statistics of the estimates against the truth. Shared by
//! tests/it/closed_loop.rs (calibration of the error bars) and
//! tests/it/lab_frame.rs (the lab tilt and the beam axis, issue 11).

use std::path::{Path, PathBuf};

use assert_cmd::Command;
use serde_json::Value;

use fitcoupling::io::json::read_coefficients;
use fitcoupling::stability::{self, Analysis};

/// The `fitcoupling` binary: `FITCOUPLING_BIN` when set (a private copy, so
/// that a long run is not changed by a rebuild of the shared target folder),
/// else cargo's.
pub fn fitcoupling() -> Command {
    match std::env::var_os("FITCOUPLING_BIN") {
        Some(p) => Command::new(p),
        None => Command::cargo_bin("fitcoupling").unwrap(),
    }
}

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Run the main job on `tracks` into `out` with `extra` flags; return
/// (coefficients, report).
pub fn main_job_with(tracks: &Path, out: &Path, extra: &[&str]) -> (Value, Value) {
    let o = fitcoupling().arg(tracks).arg("--out-dir").arg(out).arg("--quiet").args(extra).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["coefficients.json", "pulses.parquet", "report.md", "report.json"] {
        assert!(out.join(f).is_file(), "missing {f}");
    }
    let read = |f: &str| serde_json::from_str(&std::fs::read_to_string(out.join(f)).unwrap()).unwrap();
    (read("coefficients.json"), read("report.json"))
}

/// Run the main job on `tracks` into a fresh folder; return (coefficients, report).
pub fn main_job(tracks: &Path, out: &Path) -> (Value, Value) {
    main_job_with(tracks, out, &[])
}

/// `fitcoupling synth TRUTH` (a file under fixtures/) with hover_a's flights
/// and the given seed, noise and extra flags, into `dir`.
pub fn synth(truth: &str, dir: &Path, seed: u64, pixel_noise_px: f64, extra: &[&str]) {
    synth_flights(truth, dir, 30, seed, pixel_noise_px, extra);
}

/// [`synth`] with `flights` flights.
pub fn synth_flights(truth: &str, dir: &Path, flights: u32, seed: u64, pixel_noise_px: f64, extra: &[&str]) {
    let o = fitcoupling()
        .args(["synth", root().join("fixtures").join(truth).to_str().unwrap()])
        .args(["--flights", &flights.to_string(), "--quiet", "--seed", &seed.to_string()])
        .args(["--pixel-noise-px", &pixel_noise_px.to_string()])
        .args(extra)
        .arg("--out-dir")
        .arg(dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// The truth's stability analysis (a coefficient file under fixtures/).
pub fn truth_analysis(name: &str) -> Analysis {
    let t = read_coefficients(&root().join("fixtures").join(name)).unwrap();
    let input = stability::input_from_file(&t).unwrap();
    Analysis::new(&input.slopes, &input.drive)
}

/// A truth coefficient file under fixtures/ as JSON.
pub fn truth_json(name: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(root().join("fixtures").join(name)).unwrap()).unwrap()
}

/// The twelve plane b's, (field, parameter).
pub fn plane_names() -> Vec<(&'static str, &'static str)> {
    ["c_m_s", "c_L_s", "c_m_k", "c_L_k"].iter().flat_map(|f| ["b_theta", "b_s", "b_k"].map(|p| (*f, p))).collect()
}

/// The six b's that carry the dynamics (b_θ, b_s of c_m_s and c_L_s; b_k of c_m_k and c_L_k).
pub fn is_dynamic(f: &str, p: &str) -> bool {
    (f.ends_with("_s") && p != "b_k") || (f.ends_with("_k") && p == "b_k")
}

/// (estimate, standard error) of a plane b in a coefficient file.
pub fn plane_b(coeffs: &Value, field: &str, p: &str) -> (f64, f64) {
    (coeffs["plane"][field]["params"][p].as_f64().unwrap(), coeffs["plane"][field]["stderr"][p].as_f64().unwrap())
}

/// (estimate, standard error) of a criterion (`delta`, `kappa_per_s`, `period_s`) in a report.
pub fn criterion(report: &Value, key: &str) -> (f64, f64) {
    (report["stability"][key].as_f64().unwrap(), report["uncertainty"][key]["stderr"].as_f64().unwrap())
}

/// (mean, sample standard deviation, mean reported standard error) of
/// (estimate, standard error) pairs.
pub fn spread_stats(e: &[(f64, f64)]) -> (f64, f64, f64) {
    let n = e.len() as f64;
    let mean = e.iter().map(|e| e.0).sum::<f64>() / n;
    let spread = (e.iter().map(|e| (e.0 - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    (mean, spread, e.iter().map(|e| e.1).sum::<f64>() / n)
}

/// (mean, sample standard deviation) of the z-scores (estimate − truth)/stderr.
pub fn z_stats(e: &[(f64, f64)], truth: f64) -> (f64, f64) {
    let z: Vec<(f64, f64)> = e.iter().map(|e| ((e.0 - truth) / e.1, 0.0)).collect();
    let (m, s, _) = spread_stats(&z);
    (m, s)
}
