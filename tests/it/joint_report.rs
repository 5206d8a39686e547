//! The joint estimator's section of the main job's reports (issue 19 item
//! 5): `fitcoupling::campaign::run` with `--estimator joint` on one flight
//! of hover_a; the section's numbers are the JointFit's (sd = √ of its
//! covariance, correlations recomputed here from the covariance), the
//! vertical estimate beside them the lab summary's, and the section is
//! absent with the default estimator.

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::support::campaign as campaign_support;
use crate::support::chain::root;
use fitcoupling::campaign::{self, Campaign, CampaignInputs, CampaignOptions};
use fitcoupling::fit::coupling_fit::{CouplingFitOptions, Estimator};
use fitcoupling::fit::joint::JointFit;

fn tracks() -> PathBuf {
    root().join("fixtures/hover_a_flight1/tracks.csv")
}

fn run(estimator: Estimator) -> Campaign {
    let options = CampaignOptions { fit: CouplingFitOptions { estimator, ..Default::default() }, ..Default::default() };
    campaign::run(&CampaignInputs::beside(tracks()), &options).unwrap_or_else(|e| panic!("{e}"))
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn sd(j: &JointFit, name: &str) -> f64 {
    let i = j.names.iter().position(|n| n == name).unwrap();
    j.covariance[i][i].sqrt()
}

/// The cross-field correlations of the b's with |ρ| > 0.3, from the covariance.
fn correlations(j: &JointFit) -> Vec<(String, String, f64)> {
    let mut out = Vec::new();
    for a in 0..12 {
        for b in a + 1..12 {
            let field = |i: usize| j.names[i].split('.').next().unwrap().to_string();
            if field(a) == field(b) || !j.free[a] || !j.free[b] {
                continue;
            }
            let rho = j.covariance[a][b] / (j.covariance[a][a] * j.covariance[b][b]).sqrt();
            if rho.abs() > 0.3 {
                out.push((j.names[a].clone(), j.names[b].clone(), rho));
            }
        }
    }
    out.sort_by(|x, y| y.2.abs().total_cmp(&x.2.abs()));
    out
}

#[test]
fn the_joint_section_shows_the_joint_fit_beside_the_vertical_estimate() {
    let c = run(Estimator::Joint);
    let j = c.fits.joint.as_ref().expect("the joint fit ran");
    let (_, report) = campaign_support::documents(&c, Path::new("out"));
    let s = &report["joint"];
    assert_eq!(s["estimator"], "joint");
    assert_eq!(s["n_pulses"], j.n_pulses);
    assert_eq!(s["n_chains"], j.n_chains);
    assert_eq!(s["n_excluded"], j.n_excluded);
    assert_eq!(s["cov_source"], serde_json::to_value(j.cov_source).unwrap());
    assert_eq!(s["iterations"], j.iterations);
    assert_eq!(s["tau_evaluations"], j.tau_evaluations);

    // The frame: values and sd = √cov, by name and from the frame's own covariance.
    for (i, axis) in ["x", "y"].iter().enumerate() {
        let (a, d) = (j.get(&format!("frame.a_{axis}")).unwrap(), j.get(&format!("frame.d_{axis}")).unwrap());
        assert_eq!(f(&s["tilt_rad"][i]), j.frame.tilt_rad[i]);
        assert_eq!(f(&s["tilt_rad"][i]), a.0);
        assert_eq!(f(&s["tilt_sd_rad"][i]), j.frame.tilt_cov_rad2[i][i].sqrt());
        assert_eq!(f(&s["offset_m"][i]), j.frame.offset_m[i]);
        assert_eq!(f(&s["offset_m"][i]), d.0);
        assert_eq!(f(&s["offset_sd_m"][i]), j.frame.offset_cov_m2[i][i].sqrt());
        if j.free[j.names.iter().position(|n| *n == format!("frame.a_{axis}")).unwrap()] {
            assert!((f(&s["tilt_sd_rad"][i]) - sd(j, &format!("frame.a_{axis}"))).abs() <= 1e-12 * sd(j, "frame.a_x"));
        }
    }
    assert_eq!(s["prior"], serde_json::to_value(j.frame.prior).unwrap());
    assert_eq!(s["held_by_prior"], j.frame.held_by_prior);
    let warned = s["warnings"].as_array().unwrap().iter().any(|w| w.as_str().unwrap().contains("its prior holds it"));
    assert_eq!(warned, j.frame.held_by_prior);

    // The vertical estimate beside it: the lab summary's.
    let lab = c.ingest.summary.lab.as_ref().expect("a lab frame");
    for i in 0..2 {
        assert_eq!(f(&s["vertical"]["tilt_rad"][i]), lab.tilt.tilt_xy_rad[i]);
        assert_eq!(f(&s["vertical"]["tilt_sd_rad"][i]), lab.tilt.tilt_xy_cov[i][i].sqrt());
    }
    assert_eq!(s["vertical"]["given"], lab.gravity_given);

    // τ per group with its 68% profile interval (an unbounded end is null).
    let tau = j.tau.as_ref().expect("τ estimated");
    for (g, t) in tau.iter().enumerate() {
        let st = &s["tau"][g];
        assert_eq!(st["group"], t.group);
        assert_eq!(f(&st["tau"]), t.tau);
        assert_eq!(f(&st["share"]), t.share);
        for k in 0..2 {
            assert_eq!(st["interval_68"][k].as_f64(), t.interval_68[k]);
        }
    }

    // The cross-field correlations, recomputed from the covariance.
    let want = correlations(j);
    let got = s["correlations"].as_array().unwrap();
    assert_eq!(got.len(), want.len(), "{got:?} vs {want:?}");
    for (g, (a, b, rho)) in got.iter().zip(&want) {
        assert_eq!((g["a"].as_str().unwrap(), g["b"].as_str().unwrap()), (a.as_str(), b.as_str()));
        assert!((f(&g["value"]) - rho).abs() < 1e-12, "{g} vs {rho}");
    }

    // report.md and report.html carry the section, with the same numbers.
    let md = campaign_support::markdown(&c);
    assert!(md.contains("## Joint plane fit"), "{md}");
    let a_x = format!("{:+.3} ± {:.3} mrad", 1e3 * j.frame.tilt_rad[0], 1e3 * j.frame.tilt_cov_rad2[0][0].sqrt());
    let v_x = format!("{:+.3} ± {:.3} mrad", 1e3 * lab.tilt.tilt_xy_rad[0], 1e3 * lab.tilt.tilt_xy_cov[0][0].sqrt());
    let line = md.lines().find(|l| l.starts_with("- frame tilt a_x:")).expect("the a_x row");
    assert!(line.contains(&a_x) && line.contains(&v_x), "{line}");
    for (a, b, rho) in &want {
        assert!(md.contains(&format!("- ρ({a}, {b}): {rho:+.3}")), "{md}");
    }
    let inp = c.report_input(Path::new("out"), String::new());
    let opts = fitcoupling::report::RenderOptions { figures: false, ..Default::default() };
    let html = fitcoupling::report::render(&inp, &opts, &mut || {}).unwrap().html;
    assert!(html.contains(r#"<section id="joint">"#));
    let dv = format!(r#"data-json="joint.tilt_rad[0]" data-value="{:e}""#, j.frame.tilt_rad[0]);
    assert!(html.contains(&dv), "{dv}");
}

#[test]
fn no_joint_section_with_the_per_field_estimator() {
    assert_eq!(Estimator::default(), Estimator::Joint);
    let c = run(Estimator::PerField);
    assert!(c.fits.joint.is_none());
    let (_, report) = campaign_support::documents(&c, Path::new("out"));
    assert!(report.get("joint").is_none(), "{}", report["joint"]);
    assert!(!campaign_support::markdown(&c).contains("Joint plane fit"));
    let inp = c.report_input(Path::new("out"), String::new());
    let opts = fitcoupling::report::RenderOptions { figures: false, ..Default::default() };
    let html = fitcoupling::report::render(&inp, &opts, &mut || {}).unwrap().html;
    assert!(!html.contains(r#"id="joint""#));
}
