//! The headline says only what the numbers support: no verdict under an
//! undetermined one, the widths at the undamped bound by name with the
//! `--linear` result beside them when it moves P(verdict), the camera noise
//! against the range where the error bars were verified, and the stock
//! sentence about δ's two terms only where they nearly cancel.

use crate::support::campaign as campaign_support;
use crate::support::chain;

use std::path::Path;

use fitcoupling::campaign::{self, Campaign, CampaignInputs, CampaignOptions};
use fitcoupling::fit::coupling_fit::{Estimator, FieldReport, ParamStatus};
use fitcoupling::report::{self, RenderOptions};
use fitcoupling::stability::headline::{
    CameraNoise, LINEAR_SHIFT, NEAR_CANCELLATION, VERIFIED_MEDIAN_RMS_PX, VERIFIED_MEDIAN_RMS_WITH_SCATTER_PX,
    delta_cancellation, headline, pixel_noise_px, probability_of,
};
use fitcoupling::stability::{Analysis, Drive, PlaneSlopes};

use chain::{root, truth_analysis};

/// The main job with the per-field estimator: these tests check the
/// headline's logic on conditions (widths at the bound, τ > 0 on hover_a)
/// that the per-field fits of the fixtures show.
fn run(tracks: &str, linear: bool) -> Campaign {
    let mut options = CampaignOptions::default();
    options.fit.linear = linear;
    options.fit.estimator = Estimator::PerField;
    campaign::run(&CampaignInputs::beside(root().join(tracks)), &options).unwrap()
}

const FLIGHT1: &str = "fixtures/hover_a_flight1/tracks.csv";
const HOVER_A: &str = "fixtures/hover_a/tracks.csv";

/// The headline of `c`'s fits again, with another camera noise.
fn with_noise(c: &Campaign, fits: &[FieldReport], median_px: f64) -> fitcoupling::stability::headline::Headline {
    let noise = CameraNoise { median_reprojection_px: median_px, n_cameras: 2 };
    headline(fits, &c.analysis, c.uncertainty.as_ref(), false, Some(noise))
}

/// hover_a_flight1 (one flight, 21 pulses): widths of c_m_s and c_L_s sit
/// at the undamped bound. The headline names them instead of saying
/// "fitted Lorentz widths", and the linear Eq. 17 fit of the same pulses —
/// the `--linear` run, number for number — moves P(verdict) by more than
/// 0.1 (0.62 → 0.98), so it stands beside it.
#[test]
fn widths_at_the_bound_are_named_with_the_linear_result() {
    let c = run(FLIGHT1, false);
    let h = &c.headline;
    assert!(!h.widths_at_bound.is_empty());
    for w in &h.widths_at_bound {
        let (field, name) = w.split_once('.').unwrap();
        let f = c.fits.reports.iter().find(|f| f.field == field).unwrap();
        assert_eq!(f.param(name).unwrap().status, ParamStatus::Undamped, "{w}");
        assert!(h.model.contains(w.as_str()), "{}", h.model);
    }
    assert!(h.model.contains("at the undamped bound"), "{}", h.model);

    let lin = run(FLIGHT1, true);
    let p = h.probability.expect("a verdict");
    let alt = h.linear.as_ref().expect("the linear result is shown");
    let u = lin.uncertainty.as_ref().unwrap();
    let verdict = c.analysis.verdict;
    assert_eq!(alt.probability_of_headline_verdict, probability_of(u, verdict));
    assert_eq!(alt.verdict, lin.analysis.verdict.as_str());
    assert_eq!(alt.probability, lin.headline.probability.unwrap());
    assert!((alt.probability_of_headline_verdict - p).abs() > LINEAR_SHIFT, "{p} vs {alt:?}");
    assert!(h.line().contains("--linear"), "{}", h.line());

    // report.json carries it.
    let (_, report) = campaign_support::documents(&c, Path::new("out"));
    assert_eq!(report["headline"]["linear"]["verdict"], alt.verdict);
    assert_eq!(report["headline"]["widths_at_bound"].as_array().unwrap().len(), h.widths_at_bound.len());

    // hover_a (30 flights) fits its widths: nothing about the bound or the linear fit.
    let c = campaign_support::run(&root().join(HOVER_A));
    assert!(c.headline.widths_at_bound.is_empty(), "{:?}", c.headline.widths_at_bound);
    assert_eq!(c.headline.model, "Eq. 18 with fitted Lorentz widths");
    assert!(c.headline.linear.is_none());
}

/// The noise check on both sides of each limit: with τ estimated (the
/// campaign's own fits) and without (the same fits with the scatter
/// removed, as in measurement-only mode). The shipped fixture (0.15 px) is
/// inside both.
#[test]
fn camera_noise_outside_the_verified_range_is_said() {
    let c = run(HOVER_A, false);
    let n = c.headline.noise.expect("pixel tracks have a noise check");
    assert!(n.within && n.median_reprojection_px <= VERIFIED_MEDIAN_RMS_PX, "{n:?}");
    assert!(!c.headline.line().contains("reprojection"), "{}", c.headline.line());

    let mut no_scatter = c.fits.reports.clone();
    for f in &mut no_scatter {
        f.stats.scatter = None;
    }
    for (fits, limit) in [(&c.fits.reports, VERIFIED_MEDIAN_RMS_WITH_SCATTER_PX), (&no_scatter, VERIFIED_MEDIAN_RMS_PX)]
    {
        let inside = with_noise(&c, fits, 0.95 * limit);
        let outside = with_noise(&c, fits, 1.05 * limit);
        assert_eq!(inside.noise.unwrap().verified_up_to_px, limit);
        assert!(inside.noise.unwrap().within && !outside.noise.unwrap().within);
        assert!(!inside.line().contains("reprojection"), "{}", inside.line());
        assert!(outside.line().contains("not calibrated here"), "{}", outside.line());
        // report.json carries the check.
        let mut c = c.clone();
        c.headline = outside;
        let (_, report) = campaign_support::documents(&c, Path::new("out"));
        assert_eq!(report["headline"]["noise"]["within"], false);
        assert_eq!(report["headline"]["noise"]["verified_up_to_px"], limit);
    }
    // 3D tracks (no reprojection) have no check.
    assert_eq!(pixel_noise_px(f64::NAN, 2), None);
}

/// The limits against synthetic campaigns of known pixel noise (hover
/// regime, 3 flights): 0.15 px is inside the limit without scatter and
/// 0.3 px outside it; 0.6 px inside the limit with scatter and 1 px outside.
/// And the pure-noise reading: the median RMS of an n-camera point is
/// σ·√(m/n), m the median of χ²(2n − 3) (χ²(1): 0.4549; χ²(3): 2.366).
#[test]
fn the_noise_limits_separate_the_verified_campaigns() {
    assert!((pixel_noise_px(1.0, 2).unwrap() - 1.0 / (0.454_936_f64 / 2.0).sqrt()).abs() < 1e-4);
    assert!((pixel_noise_px(1.0, 3).unwrap() - 1.0 / (2.365_974_f64 / 3.0).sqrt()).abs() < 1e-4);
    assert_eq!(pixel_noise_px(0.1, 1), None);
    for (sigma_px, limit, inside) in [
        (0.15, VERIFIED_MEDIAN_RMS_PX, true),
        (0.3, VERIFIED_MEDIAN_RMS_PX, false),
        (0.6, VERIFIED_MEDIAN_RMS_WITH_SCATTER_PX, true),
        (1.0, VERIFIED_MEDIAN_RMS_WITH_SCATTER_PX, false),
    ] {
        let dir = tempfile::tempdir().unwrap();
        chain::synth_flights("truth_hover.json", dir.path(), 3, 7, sigma_px, &[]);
        let inputs = CampaignInputs::beside(dir.path().join("tracks.csv"));
        let mut opened = campaign::open(&inputs).unwrap();
        let ing = campaign::ingest_opened(
            &mut opened,
            &Default::default(),
            &Default::default(),
            &mut |_, _, _| {},
            &mut |_, _| {},
        )
        .unwrap();
        let m = ing.summary.median_reprojection_px;
        assert_eq!(m <= limit, inside, "σ = {sigma_px} px: median RMS {m} px against {limit} px");
        // The pure-noise reading bounds σ from above (the camera time offset adds to the residuals).
        let bound = pixel_noise_px(m, 2).unwrap();
        assert!(bound >= sigma_px && bound < 1.35 * sigma_px, "σ = {sigma_px} px: bound {bound} px");
    }
}

/// δ's two terms: the hover truth (1.18e-3 against −1.31e-3, docs/synthetic.md)
/// nearly cancels; slopes whose b·c > 0 add the terms and do not.
#[test]
fn the_stock_sentence_about_delta_applies_only_to_a_cancellation() {
    let hover = truth_analysis("truth_hover.json");
    let r = delta_cancellation(&hover);
    assert!(r < NEAR_CANCELLATION, "hover truth: |δ|/scale = {r}");
    let drive = Drive { mass_kg: hover.mass_kg, inertia_kg_m2: hover.inertia_kg_m2, power_w: hover.power_w };
    let adding = PlaneSlopes { b_theta_m: 1e-4, b_s_m: -1e-3, b_theta_l: -1e-5, b_s_l: 1e-3 };
    let an = Analysis::new(&adding, &drive);
    assert!(an.b * an.c > 0.0, "b = {}, c = {}", an.b, an.c);
    assert_eq!(delta_cancellation(&an), 1.0);

    // The report prints the sentence for hover_a (its δ cancels as the truth's) and not otherwise.
    let mut c = campaign_support::run(&root().join(HOVER_A));
    assert!(c.headline.delta_terms_cancel);
    assert!(campaign_support::markdown(&c).contains("nearly equal terms"));
    c.headline.delta_terms_cancel = false;
    assert!(!campaign_support::markdown(&c).contains("nearly equal terms"));
}

/// An undetermined headline (here: c_m_s.b_s without an error) shows no
/// verdict under it: no badge, no point-estimate verdict, no probabilities.
#[test]
fn undetermined_shows_no_verdict() {
    let mut c = run(FLIGHT1, false);
    let mut fits = c.fits.reports.clone();
    let f = fits.iter_mut().find(|f| f.field == "c_m_s").unwrap();
    f.params.iter_mut().find(|p| p.name == "b_s").unwrap().stderr = None;
    c.headline = with_noise(&c, &fits, 0.05);
    assert_eq!(c.headline.verdict, "undetermined");
    let verdict = c.analysis.verdict.as_str().to_string();

    let md = campaign_support::markdown(&c);
    let section = &md[md.find("## Verdict").unwrap()..md.find("## Beam-riding criteria").unwrap()];
    assert!(section.contains("undetermined because c_m_s: the error of b_s is undetermined"), "{section}");
    assert!(!section.contains(&verdict) && !section.contains("P(beam-riding)"), "{section}");

    let ri = c.report_input(Path::new("out"), String::new());
    let html =
        report::render(&ri, &RenderOptions { figures: false, ..RenderOptions::default() }, &mut || {}).unwrap().html;
    let section =
        &html[html.find(r#"<section id="verdict">"#).unwrap()..html.find(r#"<section id="campaign">"#).unwrap()];
    assert!(!section.contains(r#"class="verdict"#), "{section}");
    assert!(!section.contains(&format!(">{verdict}<")), "{section}");
    assert!(!section.contains("P(beam-riding)"), "{section}");

    // Determined, the same campaign shows its badge.
    let c = run(FLIGHT1, false);
    let ri = c.report_input(Path::new("out"), String::new());
    let html =
        report::render(&ri, &RenderOptions { figures: false, ..RenderOptions::default() }, &mut || {}).unwrap().html;
    assert!(html.contains(r#"class="verdict v-"#));
}
