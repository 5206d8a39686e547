//! The campaign's headline: the verdict the data support, with its
//! probability and the conditions it rests on, or `undetermined` with the
//! reason when the fits cannot carry one.
//!
//! The flight-dynamics verdict of [`super::Analysis`] is a property of the
//! point estimate of the four plane slopes (Eqs. 3–4, 8, 15). Whether the
//! *data* support it is a separate question, answered here:
//!
//! * **undetermined** when a slope that δ uses is not determined: the
//!   c_m_s or c_L_s fit is missing, did not converge, is rank-deficient, or
//!   leaves b_θ or b_s without a finite, positive standard error; when either
//!   fit has fewer than twice as many points as free parameters (with the
//!   Lorentz widths free that is 2 × 6; [`crate::fit::coupling_fit`]'s
//!   `linear` option, Eq. 17 with undamped fields, needs 2 × 3); or when there
//!   is no slope covariance and hence no probability;
//! * otherwise the verdict of the point estimate, with P(verdict) from the
//!   Monte Carlo over the slope covariance, worded **uncertain** below
//!   [`CONFIDENT_P`];
//! * the conditions: which model (fitted widths, widths at the undamped
//!   bound, or linear), the pulse-to-pulse scatter τ of the two dynamic
//!   fields (estimated, or not), a model misfit where a field's χ² is still
//!   improbable for its degrees of freedom (measurement-only mode, or τ not
//!   estimated), and the camera noise when the median reprojection RMS is
//!   above what the synthetic campaigns on which the error bars were
//!   verified measure ([`NoiseCheck`]);
//! * with widths at the undamped bound, the linear Eq. 17 result beside it
//!   when it moves P(verdict) by more than [`LINEAR_SHIFT`]
//!   ([`Headline::with_linear`]; the campaign refits to get it);
//! * whether δ = (a − d)² + 4bc (Eq. 8) is a near cancellation of its two
//!   terms ([`delta_cancellation`]), which is when the verdict hangs on the
//!   precision of the slopes.

use serde::Serialize;
use statrs::distribution::{ChiSquared, ContinuousCDF};

use super::{Analysis, Uncertainty, Verdict};
use crate::fit::Termination;
use crate::fit::coupling_fit::{FieldReport, ParamStatus};

/// P(verdict) below which the headline calls the verdict uncertain.
pub const CONFIDENT_P: f64 = 0.9;
/// Upper-tail probability of χ² below which a fit is a model misfit.
pub const MISFIT_P: f64 = 0.001;
/// The two fields whose slopes make the flight-dynamics matrix (Eq. 3).
pub const DYNAMIC_FIELDS: [&str; 2] = ["c_m_s", "c_L_s"];
/// A change of P(verdict) by more than this under the linear Eq. 17 is
/// reported beside a headline whose widths sit at the undamped bound.
pub const LINEAR_SHIFT: f64 = 0.1;
/// |δ| / ((a − d)² + 4|bc|) below which the two terms of Eq. 8 nearly
/// cancel (the smaller is more than 3/5 of the larger).
pub const NEAR_CANCELLATION: f64 = 0.25;
/// The median reprojection RMS below which the error bars were verified
/// without pulse-to-pulse scatter, px: the synthetic campaigns of the
/// calibration matrix at 0.15 px pixel noise (docs/synthetic.md,
/// "Calibration matrix") measure 0.083–0.091 px (hover and paper regimes,
/// seeds 1–3); 0.3 px measures 0.149–0.154 px. 0.10 px is σ ≈ 0.18 px.
pub const VERIFIED_MEDIAN_RMS_PX: f64 = 0.10;
/// The same with the scatter τ estimated: 0.6 px pixel noise with 2%
/// scatter measures 0.289–0.293 px (1 px: 0.476–0.484 px). 0.31 px is σ ≈ 0.64 px.
pub const VERIFIED_MEDIAN_RMS_WITH_SCATTER_PX: f64 = 0.31;
/// The pixel noise of those campaigns, px, as the headline quotes it.
const VERIFIED_NOISE_PX: [f64; 2] = [0.15, 0.6];

/// The camera noise of the campaign against the range in which the error
/// bars were verified.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NoiseCheck {
    /// Median RMS reprojection residual of the triangulated markers, px
    /// (the ingest's `median_reprojection_px`).
    pub median_reprojection_px: f64,
    /// Cameras of the rig (each marker taken as seen by all of them).
    pub n_cameras: usize,
    /// The pixel noise σ (1σ on u and v) that alone would give that median,
    /// px ([`pixel_noise_px`]); an upper bound where other errors (camera
    /// time offsets, marker template, calibration) add to the residuals.
    pub pixel_noise_px: f64,
    /// [`VERIFIED_MEDIAN_RMS_PX`], or [`VERIFIED_MEDIAN_RMS_WITH_SCATTER_PX`]
    /// when τ > 0 was estimated.
    pub verified_up_to_px: f64,
    /// `median_reprojection_px` ≤ `verified_up_to_px`.
    pub within: bool,
}

/// The pixel noise σ (1σ on u and v) from the median of the ingest's
/// per-marker reprojection RMS √(Σ(δu² + δv²)/n) over `n_cameras` cameras:
/// the least-squares point leaves Σ ~ σ²χ²(2n − 3), so the median RMS is
/// σ·√(m/n) with m the median of χ²(2n − 3) (0.455 for two cameras:
/// σ ≈ 2.10 × the median RMS). `None` without at least two cameras or a
/// finite median (3D tracks).
pub fn pixel_noise_px(median_reprojection_px: f64, n_cameras: usize) -> Option<f64> {
    if n_cameras < 2 || !median_reprojection_px.is_finite() || median_reprojection_px < 0.0 {
        return None;
    }
    let m = ChiSquared::new((2 * n_cameras - 3) as f64).ok()?.inverse_cdf(0.5);
    Some(median_reprojection_px / (m / n_cameras as f64).sqrt())
}

/// |δ| / ((a − d)² + 4|bc|) of Eq. 8: 1 when the two terms add (bc ≥ 0),
/// near 0 when they cancel; NaN when both vanish or are not finite.
pub fn delta_cancellation(an: &Analysis) -> f64 {
    let (sq, bc4) = ((an.a - an.d).powi(2), 4.0 * an.b * an.c);
    let scale = sq + bc4.abs();
    if scale > 0.0 && scale.is_finite() { (sq + bc4).abs() / scale } else { f64::NAN }
}

/// The linear Eq. 17 fit of the same pulses (every width fixed at σ = ∞),
/// beside a headline whose fitted widths sit at the undamped bound.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinearAlternative {
    /// The verdict of the linear fit's point estimate.
    pub verdict: String,
    /// P(the headline's verdict) under the linear fit.
    pub probability_of_headline_verdict: f64,
    /// P(its own verdict) under the linear fit.
    pub probability: f64,
}

/// What the headline says.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Headline {
    /// `undetermined`, or the verdict of the point estimate.
    pub verdict: String,
    /// P(verdict) from the Monte Carlo; `None` when undetermined.
    pub probability: Option<f64>,
    /// P(verdict) < [`CONFIDENT_P`].
    pub uncertain: bool,
    /// Why the verdict is undetermined (empty otherwise).
    pub reasons: Vec<String>,
    /// The conditions under which the verdict stands.
    pub conditions: Vec<String>,
    /// The model the verdict rests on.
    pub model: String,
    /// The Lorentz widths of the two dynamic fields at the undamped bound
    /// (`c_m_s.sigma_theta`, …), with the widths free; empty in linear mode.
    pub widths_at_bound: Vec<String>,
    /// The linear Eq. 17 result, when widths are at the bound and it moves
    /// P(verdict) by more than [`LINEAR_SHIFT`].
    pub linear: Option<LinearAlternative>,
    /// The camera noise against the verified range; `None` without pixel tracks.
    pub noise: Option<NoiseCheck>,
    /// δ's two terms nearly cancel ([`delta_cancellation`] < [`NEAR_CANCELLATION`]).
    pub delta_terms_cancel: bool,
}

impl Headline {
    /// One line for a terminal.
    pub fn line(&self) -> String {
        let cond =
            if self.conditions.is_empty() { String::new() } else { format!(" [{}]", self.conditions.join("; ")) };
        match self.probability {
            None => format!("verdict: undetermined — {}{cond}", self.reasons.join("; ")),
            Some(p) if self.uncertain => {
                format!("verdict: uncertain — {} most likely, P({}) = {p:.3}{cond}", self.verdict, self.verdict)
            }
            Some(p) => format!("verdict: {}, P({}) = {p:.3}{cond}", self.verdict, self.verdict),
        }
    }

    /// Is a linear result with P(this verdict) = `p_linear` worth showing?
    /// With widths at the bound, a verdict, and |P − p_linear| > [`LINEAR_SHIFT`].
    pub fn linear_changes_it(&self, p_linear: f64) -> bool {
        !self.widths_at_bound.is_empty() && self.probability.is_some_and(|p| (p - p_linear).abs() > LINEAR_SHIFT)
    }

    /// This headline with the linear Eq. 17 result beside it, when
    /// [`Headline::linear_changes_it`]; otherwise unchanged.
    pub fn with_linear(mut self, alt: LinearAlternative) -> Headline {
        if self.linear_changes_it(alt.probability_of_headline_verdict) {
            self.conditions.push(format!(
                "the linear Eq. 17 (--linear) gives P({}) = {:.3} (its own verdict: {}, P = {:.3})",
                self.verdict, alt.probability_of_headline_verdict, alt.verdict, alt.probability
            ));
            self.linear = Some(alt);
        }
        self
    }
}

/// The widths of a dynamic field at the undamped bound, as `field.name`.
fn widths_at_bound(f: &FieldReport) -> Vec<String> {
    f.params
        .iter()
        .filter(|p| p.name.starts_with("sigma_") && p.status == ParamStatus::Undamped)
        .map(|p| format!("{}.{}", f.field, p.name))
        .collect()
}

/// The model the verdict rests on, named by what the widths did.
fn model_name(linear: bool, at_bound: &[String], n_widths: usize) -> String {
    if linear {
        "linear Eq. 17 (undamped fields)".into()
    } else if at_bound.is_empty() {
        "Eq. 18 with fitted Lorentz widths".into()
    } else if at_bound.len() == n_widths {
        "Eq. 18 with every Lorentz width at the undamped bound (σ → ∞, the linear Eq. 17 with free intercepts)".into()
    } else {
        format!("Eq. 18 with fitted Lorentz widths, {} at the undamped bound (σ → ∞)", at_bound.join(", "))
    }
}

/// The noise check of a median reprojection RMS.
fn noise_check(median_reprojection_px: f64, n_cameras: usize, scatter_estimated: bool) -> Option<NoiseCheck> {
    let sigma = pixel_noise_px(median_reprojection_px, n_cameras)?;
    let limit = if scatter_estimated { VERIFIED_MEDIAN_RMS_WITH_SCATTER_PX } else { VERIFIED_MEDIAN_RMS_PX };
    Some(NoiseCheck {
        median_reprojection_px,
        n_cameras,
        pixel_noise_px: sigma,
        verified_up_to_px: limit,
        within: median_reprojection_px <= limit,
    })
}

/// What the headline weighs besides the fits: the camera noise measured by the ingest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraNoise {
    /// Median RMS reprojection residual, px (NaN for 3D tracks).
    pub median_reprojection_px: f64,
    /// Cameras of the rig.
    pub n_cameras: usize,
}

/// P(`v`) of a Monte Carlo.
pub fn probability_of(u: &Uncertainty, v: Verdict) -> f64 {
    match v {
        Verdict::BeamRiding => u.p_beam_riding,
        Verdict::UnstableOscillatory => u.p_unstable_oscillatory,
        Verdict::UnstableDivergent => u.p_unstable_divergent,
        Verdict::Marginal => u.p_marginal,
    }
}

/// Why one dynamic field cannot carry a verdict, if it cannot.
fn field_problems(f: &FieldReport) -> Vec<String> {
    let mut out = Vec::new();
    match &f.stats.termination {
        Termination::Converged { .. } => {}
        Termination::RankDeficient { rank, n_params } => {
            out.push(format!("{}: rank-deficient fit (Jacobian rank {rank} of {n_params})", f.field))
        }
        Termination::Failed { reason } => out.push(format!("{}: fit failed ({reason})", f.field)),
    }
    for name in ["b_theta", "b_s"] {
        let ok = f.param(name).and_then(|p| p.stderr).is_some_and(|s| s.is_finite() && s > 0.0);
        if !ok {
            out.push(format!("{}: the error of {name} is undetermined", f.field));
        }
    }
    let n_free = f.params.iter().filter(|p| p.status == ParamStatus::Fitted).count();
    if f.stats.n_points < 2 * n_free {
        out.push(format!(
            "{}: {} pulses for {n_free} free parameters (need at least twice as many; with the widths fixed, the linear Eq. 17, fewer)",
            f.field, f.stats.n_points
        ));
    }
    out
}

/// The headline of a campaign from its fits, the point-estimate analysis,
/// the Monte Carlo and the camera noise; `linear` says whether the widths
/// were fixed (Eq. 17).
pub fn headline(
    fits: &[FieldReport],
    analysis: &Analysis,
    unc: Option<&Uncertainty>,
    linear: bool,
    noise: Option<CameraNoise>,
) -> Headline {
    let mut reasons = Vec::new();
    let mut scatter = Vec::new();
    let mut at_bound = Vec::new();
    let mut n_widths = 0;
    let mut misfits = Vec::new();
    let mut scatter_estimated = false;
    for name in DYNAMIC_FIELDS {
        let Some(f) = fits.iter().find(|f| f.field == name) else {
            reasons.push(format!("no {name} fit"));
            continue;
        };
        reasons.extend(field_problems(f));
        if !linear {
            n_widths += f.params.iter().filter(|p| p.name.starts_with("sigma_")).count();
            at_bound.extend(widths_at_bound(f));
        }
        scatter_estimated |= f.stats.scatter.is_some_and(|s| s.tau > 0.0);
        match &f.stats.scatter {
            Some(s) if s.tau > 0.0 => scatter.push(format!("{name} τ = {:.2e} ({:.0}%)", s.tau, 100.0 * s.share)),
            Some(_) => scatter.push(format!("{name} τ = 0")),
            None => {}
        }
        let misfit = f.stats.dof > 0
            && ChiSquared::new(f.stats.dof as f64).is_ok_and(|c| 1.0 - c.cdf(f.stats.chi2) < MISFIT_P)
            && f.stats.scatter.is_none_or(|s| s.tau == 0.0);
        if misfit {
            misfits.push(format!("model misfit: {name} reduced χ² = {:.2}", f.stats.reduced_chi2));
        }
    }
    let model = model_name(linear, &at_bound, n_widths);
    let mut conditions = vec![model.clone()];
    conditions.extend(misfits);
    if scatter.is_empty() {
        conditions.push("pulse-to-pulse scatter not estimated (measurement errors only)".into());
    } else {
        conditions.push(format!("scatter {}", scatter.join(", ")));
    }
    match unc {
        None => reasons.push("no slope covariance, so no probability".into()),
        Some(u) if !(analysis.delta.is_finite() && u.delta.stderr.is_finite() && u.delta.stderr > 0.0) => {
            reasons.push(format!("δ = {:.3e} with an undetermined error", analysis.delta))
        }
        Some(_) => {}
    }
    let noise = noise.and_then(|n| noise_check(n.median_reprojection_px, n.n_cameras, scatter_estimated));
    if let Some(n) = noise.filter(|n| !n.within) {
        let (sigma, scatter) = if scatter_estimated {
            (VERIFIED_NOISE_PX[1], "with pulse-to-pulse scatter")
        } else {
            (VERIFIED_NOISE_PX[0], "without pulse-to-pulse scatter")
        };
        conditions.push(format!(
            "median reprojection RMS {:.3} px (pixel noise up to ≈ {:.2} px) is above {} px, the most measured on \
             the synthetic campaigns where the error bars were verified ({sigma} px pixel noise, {scatter}): \
             they are not calibrated here",
            n.median_reprojection_px, n.pixel_noise_px, n.verified_up_to_px
        ));
    }
    let delta_terms_cancel = delta_cancellation(analysis) < NEAR_CANCELLATION;
    let (verdict, probability) = match (unc, reasons.is_empty()) {
        (Some(u), true) => (analysis.verdict.as_str().to_string(), Some(probability_of(u, analysis.verdict))),
        _ => ("undetermined".to_string(), None),
    };
    Headline {
        verdict,
        probability,
        uncertain: probability.is_none_or(|p| p < CONFIDENT_P),
        reasons,
        conditions,
        model,
        widths_at_bound: at_bound,
        linear: None,
        noise,
        delta_terms_cancel,
    }
}
