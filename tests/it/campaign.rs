//! The main job in process (issue 13): `fitcoupling::campaign::run` on the
//! hover_a fixture against the golden coefficients and the headline,
//! structured errors that name the file, the progress callback, and one run
//! of the binary that must write exactly what the library returns.

use crate::support::campaign as campaign_support;
use crate::support::chain;

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use assert_cmd::Command;
use serde_json::Value;

use campaign_support::{TOL_REL, compare, documents, strip_fit};
use chain::{root, truth_analysis};
use fitcoupling::campaign::{self, CampaignError, CampaignInputs, CampaignOptions, Progress, Stage};
use fitcoupling::io::lens_profiles::LensProfilesError;
use fitcoupling::io::sidecar::SidecarError;
use fitcoupling::stability::headline::CONFIDENT_P;

fn hover_a() -> PathBuf {
    root().join("fixtures/hover_a/tracks.csv")
}

#[test]
fn hover_a_matches_the_golden_coefficients_and_the_paper_verdict() {
    let c = campaign_support::run(&hover_a());
    let coeffs = serde_json::to_value(&c.coefficients).unwrap();
    let golden_path = root().join("tests/data/golden/hover_a_coefficients.json");
    if std::env::var_os("FITCOUPLING_BLESS").is_some() {
        std::fs::write(&golden_path, serde_json::to_string_pretty(&coeffs).unwrap() + "\n").unwrap();
    }
    let golden: Value = serde_json::from_str(&std::fs::read_to_string(&golden_path).unwrap()).unwrap();
    compare("$", &strip_fit(coeffs), &strip_fit(golden), TOL_REL);

    // The campaign: 30 flights, every pulse table row fitted, all nine fields.
    let s = &c.ingest.summary;
    assert_eq!(s.flights.len(), 30);
    assert_eq!(c.pulse_table().n_rows(), s.pulses_kept);
    assert_eq!(c.fits.reports.len(), 9);
    assert!(c.fits.skipped.is_empty(), "{:?}", c.fits.skipped);

    // The headline: the paper's verdict (that of the truth), confidently,
    // with the conditions it rests on.
    let h = &c.headline;
    assert_eq!(truth_analysis("truth_hover.json").verdict.as_str(), "unstable-oscillatory");
    assert_eq!(h.verdict, "unstable-oscillatory");
    assert_eq!(h.verdict, c.analysis.verdict.as_str());
    assert!(h.reasons.is_empty(), "{:?}", h.reasons);
    let p = h.probability.expect("a probability");
    assert!(p >= CONFIDENT_P && !h.uncertain, "P = {p}");
    let u = c.uncertainty.as_ref().expect("the slopes have a covariance");
    assert_eq!(p, u.p_unstable_oscillatory);
    assert!(u.p_beam_riding < 0.10, "P(beam-riding) = {}", u.p_beam_riding);
    assert_eq!(h.model, "Eq. 18 with fitted Lorentz widths");
    assert!(h.conditions.iter().any(|c| c.starts_with("scatter")), "{:?}", h.conditions);

    // The reports render the campaign as it is.
    let (_, report) = documents(&c, Path::new("out"));
    assert_eq!(report["headline"], serde_json::to_value(h).unwrap());
    assert_eq!(report["ingest"]["pulses_kept"], s.pulses_kept);
    let md = campaign_support::markdown(&c);
    assert!(md.contains(&format!("**{}**", h.line())), "{md}");
}

/// Each bad input is a structured error naming its file.
#[test]
fn bad_inputs_are_structured_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let tracks = dir.path().join("tracks.csv");
    std::fs::copy(root().join("fixtures/hover_a_flight1/tracks.csv"), &tracks).unwrap();
    let run = |inputs: &CampaignInputs| campaign::run(inputs, &CampaignOptions::default()).map(|_| ()).unwrap_err();

    // No craft.json beside the tracks.
    match run(&CampaignInputs::beside(&tracks)) {
        CampaignError::Experiment(SidecarError::NoCraft { tracks: t }) => assert_eq!(t, tracks),
        e => panic!("expected NoCraft, got {e:?}"),
    }
    for f in ["craft.json", "dlt.csv", "laser.csv"] {
        std::fs::copy(root().join("fixtures/hover_a_flight1").join(f), dir.path().join(f)).unwrap();
    }
    // A lens-profile file that is not there.
    let missing = dir.path().join("no_such_cameras.json");
    let mut inputs = CampaignInputs::beside(&tracks);
    inputs.cameras = Some(missing.clone());
    match run(&inputs) {
        CampaignError::Cameras(LensProfilesError::Read { path, .. }) => assert_eq!(path, missing),
        e => panic!("expected a cameras read error, got {e:?}"),
    }
    // A DLTdv time base for tidy tracks.
    let mut inputs = CampaignInputs::beside(&tracks);
    inputs.t0_s = Some(0.5);
    let e = run(&inputs);
    assert!(matches!(&e, CampaignError::TimeBaseNotDltdv { tracks: t } if *t == tracks), "{e:?}");
    let msg = e.to_string();
    assert!(msg.contains("tracks.csv") && !msg.contains("--"), "{msg}");
}

/// The callback hears the steps in order with each result, and can stop the campaign.
#[test]
fn progress_reports_each_step_and_can_stop() {
    let tracks = root().join("fixtures/hover_a_flight1/tracks.csv");
    let inputs = CampaignInputs::beside(&tracks);
    let options = CampaignOptions::default();
    let mut heard = Vec::new();
    let c = campaign::run_with_progress(&inputs, &options, &mut |p| {
        heard.push(match p {
            Progress::Stage(s) => format!("{s:?}"),
            Progress::Flight { .. } => "flight".into(),
            Progress::Ingested { ingest, .. } => format!("ingested {}", ingest.pulses.len()),
            Progress::Fitted { coefficients } => format!("fitted {}", coefficients.plane.is_some()),
        });
        ControlFlow::Continue(())
    })
    .unwrap();
    heard.dedup();
    let n = c.pulse_table().n_rows();
    assert_eq!(heard, ["Ingest", "flight", &format!("ingested {n}"), "Fit", "fitted true", "Stability"]);

    let mut stages = Vec::new();
    let e = campaign::run_with_progress(&inputs, &options, &mut |p| match p {
        Progress::Stage(s) => {
            stages.push(s);
            ControlFlow::Continue(())
        }
        Progress::Fitted { .. } => ControlFlow::Break(()),
        _ => ControlFlow::Continue(()),
    })
    .map(|_| ())
    .unwrap_err();
    assert!(matches!(e, CampaignError::Stopped), "{e:?}");
    assert_eq!(stages, [Stage::Ingest, Stage::Fit]);
}

/// The binary smoke test of the main job: `fitcoupling TRACKS` writes what
/// the library returns, byte for byte where the renderers are the same.
#[test]
fn binary_writes_what_the_library_returns() {
    let tracks = root().join("fixtures/hover_a_flight1/tracks.csv");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = Command::cargo_bin("fitcoupling").unwrap().arg(&tracks).arg("--out-dir").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let c = campaign_support::run(&tracks);
    let stdout = String::from_utf8(o.stdout).unwrap();
    assert!(stdout.contains(&c.headline.line()), "{stdout}");
    assert!(stdout.ends_with(&format!("wrote {}\n", out.display())), "{stdout}");

    let read = |f: &str| -> Value { serde_json::from_str(&std::fs::read_to_string(out.join(f)).unwrap()).unwrap() };
    let (coeffs, report) = documents(&c, &out);
    assert_eq!(read("coefficients.json"), coeffs);
    assert_eq!(read("report.json"), report);
    assert_eq!(std::fs::read_to_string(out.join("report.md")).unwrap(), campaign_support::markdown(&c));
    let pulses = fitcoupling::io::table_file::read_table(&out.join("pulses.parquet")).unwrap();
    assert_eq!(pulses.n_rows(), c.pulse_table().n_rows());
    assert!(out.join("report.html").is_file() && out.join("figures").is_dir());
}
