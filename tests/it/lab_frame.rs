//! The lab frame from the data (issue 11): the gravity vector estimated over
//! all free-flight segments, the beam axis from `lab.json`, and their
//! warnings, through the whole chain (synth → `fitcoupling TRACKS`).
//!
//! The acceptance run (`just lab-frame`, ignored by default) flies campaigns
//! with lab tilts of 0, 1, 3 and 10 mrad at 0.15 and 0.3 px, 50 seeds each,
//! and a campaign with the beam tilted by 5 mrad and offset by 2 mm; the small
//! versions below run in CI. Measured numbers: `docs/ingest.md`, "Lab frame".

use crate::support::chain;

use std::path::Path;

use serde_json::Value;

use chain::{main_job_with, root, synth, truth_analysis, truth_json};

/// The six dynamic b's and δ, as (estimate, stderr), of one campaign.
fn dynamic_estimates(coeffs: &Value, report: &Value) -> Vec<(String, (f64, f64))> {
    let mut out: Vec<(String, (f64, f64))> = chain::plane_names()
        .into_iter()
        .filter(|(f, p)| chain::is_dynamic(f, p))
        .map(|(f, p)| (format!("{f}.{p}"), chain::plane_b(coeffs, f, p)))
        .collect();
    out.push(("delta".into(), chain::criterion(report, "delta")));
    out
}

/// The truths of [`dynamic_estimates`].
fn dynamic_truths() -> Vec<f64> {
    let t = truth_json("truth_hover.json");
    let mut v: Vec<f64> = chain::plane_names()
        .into_iter()
        .filter(|(f, p)| chain::is_dynamic(f, p))
        .map(|(f, p)| t["plane"][f]["params"][p].as_f64().unwrap())
        .collect();
    v.push(truth_analysis("truth_hover.json").delta);
    v
}

/// The estimated (tilt_x, tilt_y) and their 1σ from report.json, rad.
fn tilt(report: &Value) -> ([f64; 2], [f64; 2]) {
    let t = &report["ingest"]["lab"]["tilt"];
    let xy = |i: usize| t["tilt_xy_rad"][i].as_f64().unwrap();
    let err = |i: usize| t["tilt_xy_cov"][i][i].as_f64().unwrap().sqrt();
    ([xy(0), xy(1)], [err(0), err(1)])
}

fn warnings(report: &Value) -> Vec<String> {
    report["ingest"]["lab_warnings"].as_array().unwrap().iter().map(|w| w.as_str().unwrap().to_string()).collect()
}

/// One campaign: synth with `flags`, then the main job (`job_flags`).
fn campaign(dir: &Path, seed: u64, noise: f64, flags: &[&str], job_flags: &[&str]) -> (Value, Value) {
    synth("truth_hover.json", dir, seed, noise, flags);
    let mut f = vec!["--mc-samples", "2000"];
    f.extend_from_slice(job_flags);
    main_job_with(&dir.join("tracks.csv"), &dir.join("out"), &f)
}

/// Small version of the tilt acceptance (CI): 3 seeds at 3 mrad and 0.15 px.
/// The estimated tilt is within 3σ of the truth, and every dynamic b and δ
/// moves by less than 0.1σ against the level campaign of the same seed (the
/// same images, only the DLT's frame is tilted); with the level assumption
/// forced (`--gravity 0,0,-9.80665`, the behaviour before issue 11) the same
/// campaigns move by more than 2σ (measured: up to 8σ, c_L_k.b_k).
#[test]
fn tilted_lab_is_estimated_and_corrected() {
    let dir = tempfile::tempdir().unwrap();
    let (mut moved_est, mut moved_level) = (0.0f64, 0.0f64);
    for seed in [101u64, 102, 103] {
        let base = dir.path().join(format!("s{seed}"));
        let (c0, r0) = campaign(&base.join("level"), seed, 0.15, &[], &[]);
        let (c1, r1) = campaign(&base.join("tilt"), seed, 0.15, &["--lab-tilt-rad", "0.003"], &[]);
        let (cf, rf) = main_job_with(
            &base.join("tilt/tracks.csv"),
            &base.join("tilt/forced"),
            &["--gravity=0,0,-9.80665", "--mc-samples", "2000"],
        );
        let (t, e) = tilt(&r1);
        assert!((t[0] - 0.003).abs() < 3.0 * e[0], "seed {seed}: tilt_x {} ± {} vs 0.003", t[0], e[0]);
        assert!(t[1].abs() < 3.0 * e[1], "seed {seed}: tilt_y {} ± {} vs 0", t[1], e[1]);
        assert!(warnings(&r1).iter().any(|w| w.contains("tilted")), "{:?}", warnings(&r1));
        let (a, b, f) = (dynamic_estimates(&c0, &r0), dynamic_estimates(&c1, &r1), dynamic_estimates(&cf, &rf));
        for ((name, x0), ((_, x1), (_, xf))) in a.iter().zip(b.iter().zip(&f)) {
            let dz = (x1.0 - x0.0) / x0.1;
            let dzf = (xf.0 - x0.0) / x0.1;
            println!("seed {seed} {name}: Δz estimated gravity {dz:+.3}, level assumed {dzf:+.3}");
            assert!(dz.abs() < 0.1, "seed {seed} {name}: moved by {dz:.2}σ with the tilt estimated");
            moved_est = moved_est.max(dz.abs());
            moved_level = moved_level.max(dzf.abs());
        }
    }
    assert!(moved_level > 2.0, "level assumption: largest move {moved_level:.2}σ (estimate {moved_est:.3}σ)");
}

/// The beam tilted by 5 mrad from gravity and offset by 2 mm (lab level):
/// told through lab.json, the dynamic b's and δ are within 4σ of the truth
/// (one seed: the flights differ from the aligned campaign's, so the two
/// are compared over 50 seeds in the acceptance run) and the report states the 5 mrad
/// beam–gravity angle with its warning; without lab.json the report warns
/// of a likely misalignment.
#[test]
fn beam_axis_from_lab_json() {
    let dir = tempfile::tempdir().unwrap();
    let seed = 104;
    let (ca, ra) = campaign(&dir.path().join("aligned"), seed, 0.15, &[], &[]);
    let beam = dir.path().join("beam");
    let (cb, rb) = campaign(&beam, seed, 0.15, &["--beam-axis", "0.002,0,0,0.005,0,1"], &[]);
    assert!(beam.join("lab.json").is_file());
    let lab = &rb["ingest"]["lab"];
    assert_eq!(lab["beam_source"], "given");
    let angle = lab["beam_gravity_angle_rad"].as_f64().unwrap();
    assert!((angle - 0.005).abs() < 1e-3, "beam–gravity angle {angle}");
    let w = warnings(&rb);
    assert!(w.iter().any(|w| w.contains("off the vertical")), "{w:?}");
    assert!(!w.iter().any(|w| w.contains("misalignment")), "{w:?}");
    let truths = dynamic_truths();
    for (((name, a), (_, b)), t) in dynamic_estimates(&ca, &ra).iter().zip(&dynamic_estimates(&cb, &rb)).zip(&truths) {
        let (za, zb) = ((a.0 - t) / a.1, (b.0 - t) / b.1);
        println!("{name}: z aligned {za:+.3}, z beam from lab.json {zb:+.3}");
        assert!(zb.abs() < 4.0 && za.abs() < 4.0, "{name}: z {zb:.2} (aligned {za:.2})");
    }
    // Without lab.json: the beam is assumed vertical through the origin.
    std::fs::remove_file(beam.join("lab.json")).unwrap();
    let (_, rn) = main_job_with(&beam.join("tracks.csv"), &beam.join("out_nolab"), &["--mc-samples", "2000"]);
    assert_eq!(rn["ingest"]["lab"]["beam_source"], "assumed");
    let w = warnings(&rn);
    assert!(w.iter().any(|w| w.contains("likely beam misalignment")), "{w:?}");
    // The aligned campaign gets no such warning.
    assert!(!warnings(&ra).iter().any(|w| w.contains("misalignment")), "{:?}", warnings(&ra));
}

/// Bad lab.json: a clear error naming the file and the field.
#[test]
fn bad_lab_json_names_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let src = root().join("fixtures/hover_a_flight1");
    for f in ["tracks.csv", "craft.json", "dlt.csv", "laser.csv"] {
        std::fs::copy(src.join(f), dir.path().join(f)).unwrap();
    }
    let good_beam = r#""point_m": [0, 0, 0], "direction": [0, 0, 1]"#;
    let with_beam = |version: &str, point: &str, direction: &str| {
        format!(
            r#"{{"format": "fitcoupling-lab/{version}", "beam": {{"point_m": {point}, "direction": {direction}}}}}"#
        )
    };
    let cases = [
        (with_beam("1", "[0, 0, 0]", "[0, 0, 0]"), "beam.direction", "zero length"),
        (with_beam("1", "[0, 0, 0]", "[0, 0.1, 1]"), "beam.direction", "unit vector"),
        (with_beam("1", "[NaN, 0, 0]", "[0, 0, 1]"), "beam.point_m", "finite"),
        (with_beam("1", "[0, 0, 0]", "[0, NaN, 1]"), "beam.direction", "finite"),
        (with_beam("2", "[0, 0, 0]", "[0, 0, 1]"), "format", "fitcoupling-lab/1"),
        (with_beam("1", "[0, 0, 0]", "[0, 0, -1]"), "beam.direction", "upwards"),
        (
            format!(
                r#"{{"format": "fitcoupling-lab/1", "beam": {{{good_beam}}}, "gravity": {{"direction": [0, 0, -2]}}}}"#
            ),
            "gravity.direction",
            "unit vector",
        ),
        (
            format!(r#"{{"format": "fitcoupling-lab/1", "beam": {{{good_beam}, "dir": 1}}}}"#),
            "beam.dir",
            "unknown field",
        ),
    ];
    let lab = dir.path().join("lab.json");
    let ingest = |extra: &[&str]| {
        chain::fitcoupling()
            .arg("ingest")
            .arg(dir.path().join("tracks.csv"))
            .arg("--out")
            .arg(dir.path().join("p.parquet"))
            .args(extra)
            .output()
            .unwrap()
    };
    for (text, field, expected) in cases {
        std::fs::write(&lab, &text).unwrap();
        let before = std::fs::read(&lab).unwrap();
        let o = ingest(&[]);
        assert!(!o.status.success(), "{text}: accepted");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("lab.json") && err.contains(field) && err.contains(expected), "{text}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert_eq!(std::fs::read(&lab).unwrap(), before, "the input was modified");
    }
    // A good one is used.
    std::fs::write(&lab, format!(r#"{{"format": "fitcoupling-lab/1", "beam": {{{good_beam}}}}}"#)).unwrap();
    let o = ingest(&[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("beam axis (given)"));
    // Flags override it; a non-unit direction is refused, naming the flag.
    let o = ingest(&["--beam-point-m=0,0,0", "--beam-direction=0,0,2"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--beam-direction") && err.contains("unit vector"), "{err}");
}

/// The acceptance run of issue 11 (ignored; `just lab-frame`, a few minutes):
/// lab tilts 0, 1, 3, 10 mrad at 0.15 and 0.3 px, 50 seeds each; the tilt is
/// within 2σ of the truth in ≥ 90% of the seeds (each component), and the
/// six dynamic b's and δ are as well calibrated as at zero tilt (mean z
/// within 0.2, sd z within 15%, same seeds). Then the 5 mrad / 2 mm beam
/// told through lab.json against the aligned campaigns at 0.15 px.
#[test]
#[ignore]
fn lab_frame_acceptance() {
    let seeds: Vec<u64> = (101..151).collect();
    let truths = dynamic_truths();
    let dir = tempfile::tempdir().unwrap();
    // (noise, flags) → per seed (tilt, tilt err, dynamic estimates).
    type Run = (([f64; 2], [f64; 2]), Vec<(String, (f64, f64))>);
    let run_all = |noise: f64, flags: Vec<String>| -> Vec<Run> {
        let next = std::sync::atomic::AtomicUsize::new(0);
        let out = std::sync::Mutex::new(vec![None; seeds.len()]);
        std::thread::scope(|s| {
            for _ in 0..2 {
                s.spawn(|| {
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                        if i >= seeds.len() {
                            break;
                        }
                        let tag = format!("n{noise}_{}_{}", flags.join("_").replace([',', '-'], ""), seeds[i]);
                        let f: Vec<&str> = flags.iter().map(String::as_str).collect();
                        let (c, r) = campaign(&dir.path().join(tag), seeds[i], noise, &f, &[]);
                        out.lock().unwrap()[i] = Some((tilt(&r), dynamic_estimates(&c, &r)));
                    }
                });
            }
        });
        out.into_inner().unwrap().into_iter().map(Option::unwrap).collect()
    };
    let zstats = |runs: &[Run]| -> Vec<(f64, f64)> {
        (0..truths.len())
            .map(|q| chain::z_stats(&runs.iter().map(|r| r.1[q].1).collect::<Vec<_>>(), truths[q]))
            .collect()
    };
    let names: Vec<String> = dynamic_truths_names();
    let mut bad = Vec::new();
    let compare = |label: &str, base: &[(f64, f64)], other: &[(f64, f64)], bad: &mut Vec<String>| {
        for (q, name) in names.iter().enumerate() {
            let (m0, s0) = base[q];
            let (m1, s1) = other[q];
            println!(
                "  {label} {name}: mean z {m1:+.3} (zero tilt {m0:+.3}), sd z {s1:.3} (zero tilt {s0:.3}, ratio {:.3})",
                s1 / s0
            );
            if (m1 - m0).abs() > 0.2 || (s1 / s0 - 1.0).abs() > 0.15 {
                bad.push(format!("{label} {name}: mean z {m1:+.3} vs {m0:+.3}, sd z {s1:.3} vs {s0:.3}"));
            }
        }
    };
    for noise in [0.15, 0.3] {
        let mut base = Vec::new();
        for tilt_mrad in [0.0, 1.0, 3.0, 10.0] {
            let t = tilt_mrad * 1e-3;
            let flags = if t == 0.0 { vec![] } else { vec!["--lab-tilt-rad".to_string(), format!("{t}")] };
            let runs = run_all(noise, flags);
            let within =
                |i: usize, truth: f64| runs.iter().filter(|r| (r.0.0[i] - truth).abs() <= 2.0 * r.0.1[i]).count();
            let (wx, wy) = (within(0, t), within(1, 0.0));
            let mean_err = runs.iter().map(|r| r.0.1[0]).sum::<f64>() / runs.len() as f64;
            let mean_tx = runs.iter().map(|r| r.0.0[0]).sum::<f64>() / runs.len() as f64;
            println!(
                "{noise} px, tilt {tilt_mrad} mrad: mean tilt_x {:.4} mrad (σ {:.4} mrad), within 2σ: tilt_x {wx}/{}, tilt_y {wy}/{}",
                1e3 * mean_tx,
                1e3 * mean_err,
                runs.len(),
                runs.len()
            );
            for (c, n) in [(wx, "tilt_x"), (wy, "tilt_y")] {
                if (c as f64) < 0.9 * runs.len() as f64 {
                    bad.push(format!("{noise} px, tilt {tilt_mrad} mrad: {n} within 2σ in {c}/{}", runs.len()));
                }
            }
            let z = zstats(&runs);
            if t == 0.0 {
                for (q, name) in names.iter().enumerate() {
                    println!("  zero tilt {name}: mean z {:+.3}, sd z {:.3}", z[q].0, z[q].1);
                }
                base = z;
            } else {
                compare(&format!("{noise} px, {tilt_mrad} mrad"), &base, &z, &mut bad);
            }
        }
        if noise == 0.15 {
            let runs = run_all(noise, vec!["--beam-axis".into(), "0.002,0,0,0.005,0,1".into()]);
            compare("beam 5 mrad / 2 mm via lab.json", &base, &zstats(&runs), &mut bad);
        }
    }
    assert!(bad.is_empty(), "{bad:#?}");
}

fn dynamic_truths_names() -> Vec<String> {
    let mut v: Vec<String> = chain::plane_names()
        .into_iter()
        .filter(|(f, p)| chain::is_dynamic(f, p))
        .map(|(f, p)| format!("{f}.{p}"))
        .collect();
    v.push("delta".into());
    v
}
