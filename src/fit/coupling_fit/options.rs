//! The options of a coupling fit: how the per-pulse uncertainties are used,
//! which models are fitted, and the switches of the estimator (pulse
//! correlations, effective variance, intrinsic scatter, linear Eq. 17).

use serde::Serialize;

use crate::fit::models::ModelKind;
use crate::fit::varpro::WidthGrid;

/// How per-pulse uncertainties are used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SigmaChoice {
    /// Absolute with a `_err` column, scaled by the reduced χ² without.
    Auto,
    /// The `_err` column is an absolute 1σ (required).
    Absolute,
    /// Weights from `_err` if present, covariance scaled by the reduced χ².
    Scaled,
}

/// Which estimator fits the Eq. (18) plane fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Estimator {
    /// Each field by its own generalised least squares (this module).
    PerField,
    /// The four fields together as lab-frame vectors, with latent regressors
    /// and the frame as unknowns ([`crate::fit::joint`]), started from the
    /// per-field fits.
    #[default]
    Joint,
}

/// Options of a coupling fit.
#[derive(Debug, Clone)]
pub struct CouplingFitOptions {
    /// The estimator of the plane fields (the x/y and axial models are
    /// always fitted per field).
    pub estimator: Estimator,
    pub sigma: SigmaChoice,
    /// Level of the t-intervals and of the undamped lower bound.
    pub confidence_level: f64,
    /// Also compute profile-likelihood intervals.
    pub profile: bool,
    pub grid: WidthGrid,
    /// |ρ| above which a correlation is a warning.
    pub correlation_warning: f64,
    /// |ρ| above which a correlation is listed.
    pub correlation_listed: f64,
    /// Use the `<field>_corr_prev` columns (generalised least squares);
    /// `false` treats the pulses as independent.
    pub pulse_correlations: bool,
    /// With `_err` columns for the geometry (θ, r, …) as well, add their
    /// effect to each point's variance (effective variance, see the module
    /// docs) and refit.
    pub errors_in_variables: bool,
    /// Estimate an intrinsic pulse-to-pulse scatter τ per field (module
    /// docs); `false` keeps the measurement covariance alone.
    pub scatter: bool,
    /// Fix every Lorentz width at σ = ∞ (undamped): the linear Eq. (17),
    /// the documented fallback for campaigns with few pulses.
    pub linear: bool,
}

impl Default for CouplingFitOptions {
    fn default() -> Self {
        CouplingFitOptions {
            estimator: Estimator::default(),
            sigma: SigmaChoice::Auto,
            confidence_level: 0.95,
            profile: false,
            grid: WidthGrid::default(),
            correlation_warning: 0.95,
            correlation_listed: 0.1,
            pulse_correlations: true,
            errors_in_variables: true,
            scatter: true,
            linear: false,
        }
    }
}

/// Which models to fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Selection {
    /// One model: its geometry and every one of its coefficient columns are required.
    Model(ModelKind),
    /// Every model and field whose columns are present; the rest are listed as skipped.
    All,
}
