//! A joint fit as the main job's reports show it ([`JointSection`]): the
//! run, the fitted frame beside the vertical estimate of the tilt, τ per
//! group and the cross-field correlations of the b's. Everything the
//! reports print is computed here; `crate::report` only formats it.

use serde::Serialize;

use super::{CovSource, FramePrior, JointFit, TauGroup};
use crate::fit::coupling_fit::Correlation;

/// The reports list the cross-field correlations of the b's with |ρ| above this.
pub const CORRELATION_SHOWN: f64 = 0.3;

/// The warning when the prior holds the frame ([`super::FrameFit::held_by_prior`]).
pub const HELD_BY_PRIOR: &str = "the data hardly identify the frame; its prior holds it";

/// The vertical estimate of the frame tilt (the ingest's lab summary), given
/// by the caller to be shown beside the fitted tilt.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VerticalTilt {
    /// (tilt_x, tilt_y), rad, and their sd, rad.
    pub tilt_rad: [f64; 2],
    pub tilt_sd_rad: [f64; 2],
    /// Gravity was given (the tilt known, its sd 0).
    pub given: bool,
}

/// The joint plane fit as the reports show it (report.json's `joint`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointSection {
    /// Always `joint`.
    pub estimator: &'static str,
    pub n_pulses: usize,
    pub n_chains: usize,
    pub n_excluded: usize,
    pub cov_source: CovSource,
    pub iterations: usize,
    pub tau_evaluations: usize,
    /// The fitted frame tilt (a_x, a_y) and its sd (√ of the covariance's diagonal), rad.
    pub tilt_rad: [f64; 2],
    pub tilt_sd_rad: [f64; 2],
    /// The vertical estimate of the tilt, when the ingest has a lab frame.
    pub vertical: Option<VerticalTilt>,
    /// The beam offset (d_x, d_y) and its sd, m.
    pub offset_m: [f64; 2],
    pub offset_sd_m: [f64; 2],
    pub prior: FramePrior,
    /// The prior's sd of the tilt (rad) and of the offset (m, per axis); `None` when the frame is fixed.
    pub prior_tilt_sd_rad: Option<[f64; 2]>,
    pub prior_offset_sd_m: Option<f64>,
    pub held_by_prior: bool,
    pub warnings: Vec<String>,
    /// τ per group (c_m, c_L), when estimated.
    pub tau: Option<Vec<TauGroup>>,
    /// |ρ| threshold of `correlations`.
    pub correlation_threshold: f64,
    /// Correlations of the b's between different fields, |ρ| > the threshold, largest first.
    pub correlations: Vec<Correlation>,
}

fn sd2(cov: &[[f64; 2]; 2]) -> [f64; 2] {
    [cov[0][0].max(0.0).sqrt(), cov[1][1].max(0.0).sqrt()]
}

impl JointFit {
    /// The reports' view of this fit, with the vertical estimate of the tilt beside it.
    pub fn section(&self, vertical: Option<VerticalTilt>) -> JointSection {
        let f = &self.frame;
        let mut correlations = self.cross_field_correlations(CORRELATION_SHOWN);
        correlations.retain(|c| c.value.abs() > CORRELATION_SHOWN);
        let tau = self.tau.as_ref().map(|t| t.to_vec());
        JointSection {
            estimator: "joint",
            n_pulses: self.n_pulses,
            n_chains: self.n_chains,
            n_excluded: self.n_excluded,
            cov_source: self.cov_source,
            iterations: self.iterations,
            tau_evaluations: self.tau_evaluations,
            tilt_rad: f.tilt_rad,
            tilt_sd_rad: sd2(&f.tilt_cov_rad2),
            vertical,
            offset_m: f.offset_m,
            offset_sd_m: sd2(&f.offset_cov_m2),
            prior: f.prior,
            prior_tilt_sd_rad: match &f.prior {
                FramePrior::Gaussian { tilt_cov_rad2, .. } => Some(sd2(tilt_cov_rad2)),
                FramePrior::Fixed => None,
            },
            prior_offset_sd_m: match f.prior {
                FramePrior::Gaussian { offset_sd_m, .. } => Some(offset_sd_m),
                FramePrior::Fixed => None,
            },
            held_by_prior: f.held_by_prior,
            warnings: if f.held_by_prior { vec![HELD_BY_PRIOR.to_string()] } else { Vec::new() },
            tau,
            correlation_threshold: CORRELATION_SHOWN,
            correlations,
        }
    }
}
