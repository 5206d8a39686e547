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
//! * the conditions: which model (fitted widths or linear), the pulse-to-pulse
//!   scatter τ of the two dynamic fields (estimated, or not), and a model
//!   misfit where a field's χ² is still improbable for its degrees of
//!   freedom (measurement-only mode, or τ not estimated).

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
}

fn probability_of(u: &Uncertainty, v: Verdict) -> f64 {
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

/// The headline of a campaign from its fits, the point-estimate analysis and
/// the Monte Carlo; `linear` says whether the widths were fixed (Eq. 17).
pub fn headline(fits: &[FieldReport], analysis: &Analysis, unc: Option<&Uncertainty>, linear: bool) -> Headline {
    let model = if linear {
        "linear Eq. 17 (undamped fields)".to_string()
    } else {
        "Eq. 18 with fitted Lorentz widths".to_string()
    };
    let mut reasons = Vec::new();
    let mut conditions = vec![model.clone()];
    let mut scatter = Vec::new();
    for name in DYNAMIC_FIELDS {
        let Some(f) = fits.iter().find(|f| f.field == name) else {
            reasons.push(format!("no {name} fit"));
            continue;
        };
        reasons.extend(field_problems(f));
        match &f.stats.scatter {
            Some(s) if s.tau > 0.0 => scatter.push(format!("{name} τ = {:.2e} ({:.0}%)", s.tau, 100.0 * s.share)),
            Some(_) => scatter.push(format!("{name} τ = 0")),
            None => {}
        }
        let misfit = f.stats.dof > 0
            && ChiSquared::new(f.stats.dof as f64).is_ok_and(|c| 1.0 - c.cdf(f.stats.chi2) < MISFIT_P)
            && f.stats.scatter.is_none_or(|s| s.tau == 0.0);
        if misfit {
            conditions.push(format!("model misfit: {name} reduced χ² = {:.2}", f.stats.reduced_chi2));
        }
    }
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
    let (Some(u), true) = (unc, reasons.is_empty()) else {
        return Headline {
            verdict: "undetermined".into(),
            probability: None,
            uncertain: true,
            reasons,
            conditions,
            model,
        };
    };
    let p = probability_of(u, analysis.verdict);
    Headline {
        verdict: analysis.verdict.as_str().to_string(),
        probability: Some(p),
        uncertain: p < CONFIDENT_P,
        reasons,
        conditions,
        model,
    }
}
