//! The consistency checks between the inputs (docs/ingest.md, "Input
//! checks") on corrupted copies of the fixtures: each corruption a user
//! makes with a real campaign stops the main job with an error naming the
//! fault and the file, before any fit. Every fixture, and a small matrix of
//! synthetic campaigns, passes every check with no warning.

use crate::support::chain;

use std::path::{Path, PathBuf};

use chain::root;
use fitcoupling::camera::Rig;
use fitcoupling::campaign::{self, CampaignError, CampaignInputs, CampaignOptions, LabOptions};
use fitcoupling::ingest::checks::InputChecks;
use fitcoupling::ingest::tracks::{LaserSource, Tracks};
use fitcoupling::ingest::{IngestConfig, IngestError, ingest};
use fitcoupling::io::json::read_coefficients;
use fitcoupling::sim::synth::{SynthConfig, generate};

/// A copy of fixture `name` in a temporary folder, with `edit(file, text)`
/// applied to each of its files (the fixture is never touched).
fn corrupted(name: &str, edit: impl Fn(&str, String) -> String) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    for f in ["tracks.csv", "craft.json", "dlt.csv", "laser.csv"] {
        let text = std::fs::read_to_string(root().join("fixtures").join(name).join(f)).unwrap();
        std::fs::write(dir.path().join(f), edit(f, text)).unwrap();
    }
    let tracks = dir.path().join("tracks.csv");
    (dir, tracks)
}

/// Each row of a `flight,t_s,energy_J` laser log through `f(flight, t_s, energy_J)`.
fn map_log(text: &str, f: impl Fn(u32, f64, f64) -> Option<(u32, f64, f64)>) -> String {
    let mut out = String::from("flight,t_s,energy_J\n");
    for line in text.lines().skip(1) {
        let v: Vec<&str> = line.split(',').collect();
        if let Some((fl, t, e)) = f(v[0].parse().unwrap(), v[1].parse().unwrap(), v[2].parse().unwrap()) {
            out.push_str(&format!("{fl},{t:.9},{e}\n"));
        }
    }
    out
}

/// The main job's error on `tracks` (it must fail), and its message with the causes.
fn failure(tracks: &Path, options: &CampaignOptions) -> (CampaignError, String) {
    match campaign::run(&CampaignInputs::beside(tracks), options) {
        Ok(c) => panic!("{}: expected an error, got the headline {}", tracks.display(), c.headline.line()),
        Err(e) => {
            let mut msg = e.to_string();
            let mut src = std::error::Error::source(&e);
            while let Some(s) = src {
                msg.push_str(&format!(": {s}"));
                src = s.source();
            }
            (e, msg)
        }
    }
}

/// The error names `file` (a file of the copy) and says `what`.
fn names(msg: &str, dir: &Path, file: &str, what: &[&str]) {
    assert!(msg.contains(&dir.join(file).display().to_string()), "{msg}");
    for w in what {
        assert!(msg.contains(w), "{w:?} missing from: {msg}");
    }
}

#[test]
fn a_laser_log_10_ms_late_is_an_error_with_the_measured_shift() {
    let (dir, tracks) = corrupted("hover_a_flight1", |f, t| {
        if f == "laser.csv" { map_log(&t, |fl, t, e| Some((fl, t + 0.010, e))) } else { t }
    });
    let (e, msg) = failure(&tracks, &CampaignOptions::default());
    let CampaignError::InputCheck { source: IngestError::LaserOffset { offset_s, flights, .. }, .. } = e else {
        panic!("{msg}")
    };
    // The log is 10 ms (5 frames at 500 fps) after the velocity jumps.
    // (Our synthetic camera 2 exposes 0.2 ms after camera 1: the poses' clock is
    // 0.1 ms late, which the check measures too.)
    assert!((offset_s - 0.010).abs() < 2e-4, "{offset_s}");
    assert_eq!(flights.len(), 1);
    names(&msg, dir.path(), "laser.csv", &["after the velocity jumps", "shift the log's times by -0.0100"]);
    // The measured shift, applied, gives back a campaign that passes the check.
    let inputs = CampaignInputs { laser_offset_s: Some(-offset_s), ..CampaignInputs::beside(&tracks) };
    let loaded = campaign::load(&inputs).unwrap();
    let out = campaign::ingest(&loaded, &IngestConfig::default(), &LabOptions::default(), &mut |_, _, _| {}).unwrap();
    let p = &out.summary.checks.laser_phase[0];
    assert!(p.frames().abs() < 0.05 && !p.fails(), "{p:?}");
}

/// The command line names the flag that applies the measured shift, and
/// the shift given there makes the ingest pass.
#[test]
fn the_main_job_names_the_flag_that_applies_the_shift() {
    let (dir, tracks) = corrupted("hover_a_flight1", |f, t| {
        if f == "laser.csv" { map_log(&t, |fl, t, e| Some((fl, t + 0.010, e))) } else { t }
    });
    let out = dir.path().join("out");
    let o = chain::fitcoupling().arg(&tracks).arg("--out-dir").arg(&out).arg("--quiet").output().unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--laser-offset-s -0.010") && err.contains("laser.csv"), "{err}");
    let o = chain::fitcoupling()
        .arg("ingest")
        .arg(&tracks)
        .arg("--out")
        .arg(dir.path().join("pulses.csv"))
        .arg("--laser-offset-s=-0.0101")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn a_laser_log_one_frame_early_is_an_error() {
    let (dir, tracks) = corrupted("hover_a_flight1", |f, t| {
        if f == "laser.csv" { map_log(&t, |fl, t, e| Some((fl, t - 0.002, e))) } else { t }
    });
    let (e, msg) = failure(&tracks, &CampaignOptions::default());
    let CampaignError::InputCheck { source: IngestError::LaserOffset { offset_s, .. }, .. } = e else {
        panic!("{msg}")
    };
    assert!((offset_s + 0.002).abs() < 2e-4, "{offset_s}");
    names(&msg, dir.path(), "laser.csv", &["before the velocity jumps", "frames of 2.000 ms"]);
}

/// Flights 1–3 of hover_a, the log of flight 1 only.
#[test]
fn a_log_covering_one_flight_of_three_is_an_error_naming_the_others() {
    let (dir, tracks) = corrupted("hover_a", |f, t| match f {
        "laser.csv" => map_log(&t, |fl, t, e| (fl == 1).then_some((fl, t, e))),
        "tracks.csv" => t
            .lines()
            .filter(|l| l.starts_with("flight") || matches!(&l[..2], "1," | "2," | "3,"))
            .map(|l| format!("{l}\n"))
            .collect(),
        _ => t,
    });
    let (e, msg) = failure(&tracks, &CampaignOptions::default());
    let CampaignError::InputCheck {
        source: IngestError::Unlogged { without_log, without_tracks, without_motion }, ..
    } = e
    else {
        panic!("{msg}")
    };
    assert_eq!((without_log, without_tracks, without_motion), (vec![2, 3], vec![], vec![]));
    names(&msg, dir.path(), "laser.csv", &["flights 2, 3 have tracks but no pulse in the log"]);
    // Allowed, the two flights are left out and named; flight 1 is ingested alone.
    let loaded = campaign::load(&CampaignInputs::beside(&tracks)).unwrap();
    let cfg = IngestConfig { allow_unlogged: true, ..IngestConfig::default() };
    let out = campaign::ingest(&loaded, &cfg, &LabOptions::default(), &mut |_, _, _| {}).unwrap();
    assert_eq!(out.summary.flights.iter().map(|f| f.flight).collect::<Vec<_>>(), vec![1]);
    let w = out.summary.checks.warnings();
    assert!(w.iter().any(|w| w.starts_with("flights 2, 3 left out")), "{w:?}");
}

#[test]
fn a_mass_in_grams_is_an_error_naming_the_craft_file() {
    let (dir, tracks) = corrupted("hover_a_flight1", |f, t| {
        if f == "craft.json" { t.replace("\"mass_kg\": 0.07", "\"mass_kg\": 70") } else { t }
    });
    let (e, msg) = failure(&tracks, &CampaignOptions::default());
    assert!(matches!(e, CampaignError::InputCheck { source: IngestError::Gyration { .. }, .. }), "{msg}");
    names(&msg, dir.path(), "craft.json", &["mass_kg in grams"]);
}

#[test]
fn marker_positions_in_mm_are_an_error_naming_the_craft_file() {
    let (dir, tracks) = corrupted("hover_a_flight1", |f, t| {
        if f != "craft.json" {
            return t;
        }
        let mut v: serde_json::Value = serde_json::from_str(&t).unwrap();
        for p in v["markers_m"].as_object_mut().unwrap().values_mut() {
            for x in p.as_array_mut().unwrap() {
                *x = (x.as_f64().unwrap() * 1e3).into();
            }
        }
        for x in v["com_m"].as_array_mut().unwrap() {
            *x = (x.as_f64().unwrap() * 1e3).into();
        }
        serde_json::to_string_pretty(&v).unwrap()
    });
    let (e, msg) = failure(&tracks, &CampaignOptions::default());
    let CampaignError::InputCheck { source: IngestError::TemplateScale { scale, .. }, .. } = e else { panic!("{msg}") };
    assert!((scale * 1e3 - 1.0).abs() < 0.01, "{scale}");
    names(&msg, dir.path(), "craft.json", &["markers_m in mm"]);
}

#[test]
fn pulse_energies_in_kj_are_an_error_naming_the_laser_log() {
    let (dir, tracks) =
        corrupted(
            "hover_a_flight1",
            |f, t| if f == "laser.csv" { map_log(&t, |fl, t, e| Some((fl, t, e / 1e3))) } else { t },
        );
    let (e, msg) = failure(&tracks, &CampaignOptions::default());
    assert!(matches!(e, CampaignError::InputCheck { source: IngestError::CouplingMagnitude { .. }, .. }), "{msg}");
    names(&msg, dir.path(), "laser.csv", &["energy_J in kJ"]);
}

#[test]
fn tracks_of_one_camera_are_named_before_any_pulse_table() {
    let (dir, tracks) = corrupted("hover_a_flight1", |f, t| {
        if f == "tracks.csv" {
            t.lines().filter(|l| l.split(',').nth(3) != Some("2")).map(|l| format!("{l}\n")).collect()
        } else {
            t
        }
    });
    let (e, msg) = failure(&tracks, &CampaignOptions::default());
    assert!(matches!(e, CampaignError::Ingest { source: IngestError::NoStereo { .. }, .. }), "{msg}");
    names(&msg, dir.path(), "tracks.csv", &["camera 1 only", "the DLT has 2 cameras"]);
}

/// No check fails or warns, and each that applies ran.
fn passes(name: &str, checks: &InputChecks, flights: usize, logged: bool) {
    assert!(checks.warnings().is_empty(), "{name}: {:?}", checks.warnings());
    assert!(checks.craft.is_some() && checks.coupling.is_some() && checks.gravity.is_some(), "{name}: {checks:?}");
    assert_eq!(checks.template_scale.len(), flights, "{name}");
    if logged {
        assert_eq!(checks.laser_phase.len(), flights, "{name}");
        assert!(!checks.coverage.as_ref().unwrap().mismatched(), "{name}");
    }
    eprintln!("{name}:");
    for (k, v) in checks.rows() {
        eprintln!("  {k}: {v}");
    }
}

#[test]
fn every_fixture_passes_every_check() {
    for (dir, tracks, flights) in [
        ("hover_a", "tracks.csv", 30),
        ("beam_riding", "tracks.csv", 0),
        ("hover_a_flight1", "tracks.csv", 1),
        ("hover_a_flight1", "tracks.mcap", 1),
        ("ingest", "tracks.csv", 0),
        ("ingest", "flight.mcap", 0),
    ] {
        let path = root().join("fixtures").join(dir).join(tracks);
        let loaded = campaign::load(&CampaignInputs::beside(&path)).unwrap();
        let out = campaign::ingest(&loaded, &IngestConfig::default(), &LabOptions::default(), &mut |_, _, _| {})
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let n = out.summary.flights.len();
        assert!(flights == 0 || n == flights, "{dir}: {n} flights");
        passes(&format!("{dir}/{tracks}"), &out.summary.checks, n, true);
    }
}

/// Seeds × camera noise × pulse-to-pulse scatter × lab tilt, and the
/// beam-riding truth: every check passes (the wider matrix behind the
/// margins of docs/ingest.md is `margins_over_the_calibration_matrix`).
#[test]
fn a_synthetic_matrix_passes_every_check() {
    let cases = [
        ("truth_hover.json", 1, 0.15, 0.0, 0.0),
        ("truth_hover.json", 2, 0.6, 0.02, 0.0),
        ("truth_hover.json", 3, 1.0, 0.0, 0.003),
        ("truth_beam_riding.json", 4, 0.3, 0.02, 0.003),
    ];
    for (truth, seed, noise_px, scatter, tilt) in cases {
        let (name, checks, n) = synth_checks(truth, seed, 6, noise_px, scatter, tilt);
        passes(&name, &checks, n, true);
    }
}

/// `flights` synthetic flights of `truth` (a fixture) with `seed`, camera
/// noise, pulse-to-pulse scatter and lab tilt_x, ingested: (name, checks, flights).
fn synth_checks(
    truth: &str,
    seed: u64,
    flights: u32,
    noise_px: f64,
    scatter: f64,
    tilt_rad: f64,
) -> (String, InputChecks, usize) {
    let name = format!("{truth} seed {seed}, {noise_px} px, scatter {scatter}, tilt {tilt_rad} rad");
    let coeffs = read_coefficients(&root().join("fixtures").join(truth)).unwrap();
    let mut cfg = SynthConfig { seed, flights, ..Default::default() };
    cfg.scene.pixel_noise_px = noise_px;
    cfg.flight.impulse_scatter_rel = scatter;
    cfg.lab.tilt_rad = [tilt_rad, 0.0];
    let e = generate(&coeffs, &cfg).unwrap();
    let rig = Rig { cameras: e.dlts.clone() };
    let laser = LaserSource::Log(e.laser.clone());
    let out = ingest(&Tracks::Image(e.tracks), Some(&rig), &e.truth.craft, &laser, &IngestConfig::default())
        .unwrap_or_else(|err| panic!("{name}: {err}"));
    (name, out.summary.checks, out.summary.flights.len())
}

/// The extreme statistics of every check over a set of campaigns, against
/// their thresholds (the margins quoted in docs/ingest.md).
#[derive(Debug, Default)]
struct Extremes {
    campaigns: usize,
    laser_z: f64,
    laser_frames: f64,
    laser_significant_ms: f64,
    motion_ratio_min: f64,
    gravity_z: f64,
    gravity_flight_z: f64,
    balance: [f64; 2],
    c_m_z: f64,
    gyration: [f64; 2],
    scale_off: f64,
    reprojection_px: f64,
}

impl Extremes {
    fn new() -> Self {
        Extremes {
            motion_ratio_min: f64::INFINITY,
            balance: [f64::INFINITY, 0.0],
            gyration: [f64::INFINITY, 0.0],
            ..Default::default()
        }
    }

    fn add(&mut self, c: &InputChecks) {
        self.campaigns += 1;
        for p in c.laser_phase.iter().filter(|p| p.offset_s.is_finite()) {
            self.laser_z = self.laser_z.max(p.z().abs());
            self.laser_frames = self.laser_frames.max(p.frames().abs());
            if p.z().abs() > fitcoupling::ingest::checks::LASER_OFFSET_WARN_SIGMA {
                self.laser_significant_ms = self.laser_significant_ms.max(1e3 * p.offset_s.abs());
            }
        }
        if let Some(cov) = &c.coverage {
            for m in &cov.flights {
                self.motion_ratio_min = self.motion_ratio_min.min(m.ratio);
            }
        }
        if let Some(g) = &c.gravity {
            self.gravity_z = self.gravity_z.max(g.z().abs());
            for f in &g.flights {
                self.gravity_flight_z = self.gravity_flight_z.max(f.z(g.known_m_s2).abs());
            }
        }
        if let Some(k) = &c.coupling {
            self.balance = [self.balance[0].min(k.hover_balance), self.balance[1].max(k.hover_balance)];
            self.c_m_z = self.c_m_z.max(k.median_abs_c_m_z_n_per_w);
        }
        if let Some(g) = &c.craft {
            self.gyration = [self.gyration[0].min(g.ratio), self.gyration[1].max(g.ratio)];
        }
        for s in &c.template_scale {
            self.scale_off = self.scale_off.max((s.scale - 1.0).abs());
        }
        for k in &c.cameras {
            self.reprojection_px = self.reprojection_px.max(k.median_reprojection_px);
        }
    }
}

/// The margins of every check over the synthetic matrix of docs/ingest.md
/// (3 seeds × 0.15/0.3/0.6/1 px × scatter 0/2% × level/3 mrad tilt × the
/// hover and beam-riding truths, 30 flights each) and, when
/// `FITCOUPLING_FOREIGN` names the folder of the foreign campaigns, those.
/// Ignored (minutes): `cargo test --test it input_checks::margins -- --ignored --nocapture`.
#[test]
#[ignore]
fn margins_over_the_calibration_matrix() {
    let mut synth = Extremes::new();
    for truth in ["truth_hover.json", "truth_beam_riding.json"] {
        for seed in 1..=3u64 {
            for noise_px in [0.15, 0.3, 0.6, 1.0] {
                for scatter in [0.0, 0.02] {
                    for tilt in [0.0, 0.003] {
                        let (name, checks, _) = synth_checks(truth, seed, 30, noise_px, scatter, tilt);
                        eprintln!("{name}: {:?}", checks.warnings());
                        synth.add(&checks);
                    }
                }
            }
        }
    }
    eprintln!("synthetic matrix: {synth:#?}");
    if let Some(dir) = std::env::var_os("FITCOUPLING_FOREIGN") {
        let mut foreign = Extremes::new();
        let mut names: Vec<PathBuf> = std::fs::read_dir(dir).unwrap().map(|d| d.unwrap().path()).collect();
        names.sort();
        for d in names.into_iter().filter(|d| d.join("tracks.csv").is_file()) {
            let loaded = campaign::load(&CampaignInputs::beside(d.join("tracks.csv"))).unwrap();
            let out = campaign::ingest(&loaded, &IngestConfig::default(), &LabOptions::default(), &mut |_, _, _| {})
                .unwrap_or_else(|e| panic!("{}: {e}: {}", d.display(), std::error::Error::source(&e).unwrap()));
            eprintln!("{}: {:?}", d.display(), out.summary.checks.warnings());
            for (k, v) in out.summary.checks.rows() {
                eprintln!("  {k}: {v}");
            }
            foreign.add(&out.summary.checks);
        }
        eprintln!("foreign campaigns: {foreign:#?}");
    }
}
