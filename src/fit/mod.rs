//! Nonlinear least squares (the MINPACK Levenberg–Marquardt of the
//! `levenberg-marquardt` crate) and the paper's coupling models.
//!
//! * [`Problem`]: residuals and analytic Jacobian of a weighted fit;
//! * [`engine`]: the solver (checked Levenberg–Marquardt with restarts);
//! * [`inference`]: covariance, t- and profile-likelihood intervals, χ²,
//!   AIC/BIC at the solver's end point;
//! * [`lm::fit`]: the two composed, returning a [`FitReport`] with an honest
//!   [`Termination`];
//! * [`models`]: Eq. (18), Eq. (21) and the axial model as problems, with
//!   variable-projection start values ([`varpro`]);
//! * [`joint`]: the four Eq. (18) plane fields fitted jointly as lab-frame
//!   vectors, with latent regressors and the frame as unknowns.

pub mod coupling_fit;
pub mod engine;
pub mod inference;
pub mod joint;
pub mod lm;
pub mod models;
pub mod scatter;
pub mod varpro;
pub mod whiten;

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// A weighted least-squares problem: minimise Σ (w_i · r_i(p))², or, with
/// correlated errors, zᵀR⁻¹z with z_i = w_i·r_i (see [`whiten`]).
///
/// `residuals` and `jacobian` are the *unweighted* model-minus-data
/// r_i(p) = f(x_i; p) − y_i and ∂r_i/∂p_j; the engine applies `weights`
/// and `whitening`.
pub trait Problem {
    /// Parameter names, in the order of the parameter vector.
    fn param_names(&self) -> Vec<String>;
    /// Number of data points (residuals).
    fn n_points(&self) -> usize;
    /// r_i(p) = f(x_i; p) − y_i, written into `out` (length `n_points`).
    fn residuals(&self, p: &DVector<f64>, out: &mut DVector<f64>);
    /// ∂r_i/∂p_j, written into `out` (`n_points` × `n_params`).
    fn jacobian(&self, p: &DVector<f64>, out: &mut DMatrix<f64>);
    /// Per-point weights w_i = 1/σ_i; `None` means unweighted.
    fn weights(&self) -> Option<&DVector<f64>> {
        None
    }
    /// Correlations between the weighted residuals of neighbouring points
    /// (generalised least squares, [`whiten`]); `None` means independent.
    /// The engine whitens the weighted residuals and Jacobian with it.
    fn whitening(&self) -> Option<&whiten::Whitening> {
        None
    }
}

/// How the covariance is scaled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SigmaMode {
    /// Scale by the reduced χ² (scipy `absolute_sigma=False`, lmfit default).
    ScaleByReducedChi2,
    /// Take the weights as absolute 1/σ_i (scipy `absolute_sigma=True`).
    Absolute,
}

/// Options of a fit; build with [`FitOptions::default`] and the `with_*` methods.
#[derive(Debug, Clone)]
pub struct FitOptions {
    pub sigma_mode: SigmaMode,
    /// Relative reduction of the sum of squares that counts as converged.
    pub ftol: f64,
    /// Relative change of the parameters that counts as converged.
    pub xtol: f64,
    /// Cosine between residuals and Jacobian columns that counts as converged.
    pub gtol: f64,
    /// Cap on residual evaluations per LM run (`None`: MINPACK's 100·(p+1));
    /// rounded up to a multiple of p + 1 (the crate's `patience`).
    pub max_evaluations: Option<usize>,
    /// Restarts allowed when a run stops at a point that fails the checks.
    pub max_restarts: usize,
    /// Largest Gauss–Newton step, in standard errors, at an accepted end
    /// point (the stationarity check of [`engine`]).
    pub stationarity_tol: f64,
    /// Level of the Student-t intervals (e.g. 0.95).
    pub confidence_level: f64,
    /// Also compute profile-likelihood intervals at `confidence_level`.
    pub profile_intervals: bool,
    /// Hand MINPACK the compressed least-squares problem (R, Qᵀr) from the
    /// normal equations instead of the n × p Jacobian (see [`engine`],
    /// "Compressed problem"): for many points and well-scaled parameters.
    pub compress: bool,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            sigma_mode: SigmaMode::ScaleByReducedChi2,
            ftol: 1e-15,
            xtol: 1e-15,
            gtol: 1e-15,
            max_evaluations: None,
            max_restarts: 8,
            stationarity_tol: 1e-4,
            confidence_level: 0.95,
            profile_intervals: false,
            compress: false,
        }
    }
}

impl FitOptions {
    pub fn with_sigma_mode(mut self, m: SigmaMode) -> Self {
        self.sigma_mode = m;
        self
    }
    pub fn with_tolerances(mut self, ftol: f64, xtol: f64, gtol: f64) -> Self {
        self.ftol = ftol;
        self.xtol = xtol;
        self.gtol = gtol;
        self
    }
    pub fn with_max_evaluations(mut self, n: usize) -> Self {
        self.max_evaluations = Some(n);
        self
    }
    pub fn with_max_restarts(mut self, n: usize) -> Self {
        self.max_restarts = n;
        self
    }
    pub fn with_stationarity_tol(mut self, tol: f64) -> Self {
        self.stationarity_tol = tol;
        self
    }
    pub fn with_confidence_level(mut self, level: f64) -> Self {
        self.confidence_level = level;
        self
    }
    pub fn with_compression(mut self, on: bool) -> Self {
        self.compress = on;
        self
    }
    pub fn with_profile_intervals(mut self, on: bool) -> Self {
        self.profile_intervals = on;
        self
    }
}

/// How a fit ended. Only `Converged` means the parameters can be trusted.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "status", rename_all = "kebab-case")]
pub enum Termination {
    /// Converged, and the gradient and rank checks passed.
    Converged { reason: String, restarts: usize },
    /// Converged, but the Jacobian is rank-deficient at the optimum.
    RankDeficient { rank: usize, n_params: usize },
    /// Stopped without meeting the convergence checks.
    Failed { reason: String },
}

impl Termination {
    pub fn is_converged(&self) -> bool {
        matches!(self, Termination::Converged { .. })
    }
}

/// Everything a fit found, in the order of [`Problem::param_names`].
#[derive(Debug, Clone, Serialize)]
pub struct FitReport {
    pub names: Vec<String>,
    pub params: Vec<f64>,
    /// 1σ standard errors; `None` where the covariance is undetermined.
    pub stderr: Vec<Option<f64>>,
    /// Parameter covariance (scaled according to `sigma_mode`).
    pub covariance: Vec<Vec<f64>>,
    pub correlation: Vec<Vec<f64>>,
    /// Student-t intervals at `confidence_level`, n − p degrees of freedom.
    pub confidence_level: f64,
    pub t_interval: Vec<Option<(f64, f64)>>,
    /// Profile-likelihood intervals (lower, upper) at `confidence_level`, when
    /// requested and the fit converged (`None` otherwise); a side is `None`
    /// where the profile does not cross the level within the search range
    /// (see [`inference::profile`]).
    pub profile_interval: Option<Vec<(Option<f64>, Option<f64>)>>,
    pub n_points: usize,
    pub dof: usize,
    pub chi2: f64,
    pub reduced_chi2: f64,
    pub aic: f64,
    pub bic: f64,
    /// Residual evaluations (all runs, restarts and checks included; not
    /// the profile refits).
    pub evaluations: usize,
    /// Jacobian evaluations, counted the same way.
    pub jacobian_evaluations: usize,
    /// Numerical rank of the weighted Jacobian at the optimum.
    pub rank: usize,
    /// Ratio of largest to smallest singular value of the weighted Jacobian.
    pub condition_number: f64,
    /// Length of the Gauss–Newton step from the reported point, in standard
    /// errors (see [`engine`], "Termination checks").
    pub stationarity: f64,
    pub sigma_mode: SigmaMode,
    pub termination: Termination,
}

/// Why a fit could not be attempted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    #[error("{what}: {n_points} usable points for {n_params} parameters; need more points than parameters")]
    TooFewPoints { what: String, n_points: usize, n_params: usize },
    #[error("{what}: start vector has {found} entries, expected {expected}")]
    StartLength { what: String, found: usize, expected: usize },
    #[error("{what}: non-finite {item} at index {index}")]
    NonFinite { what: String, item: String, index: usize },
    #[error("{what}: {message}")]
    Invalid { what: String, message: String },
}
