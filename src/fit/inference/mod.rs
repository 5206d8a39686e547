//! Inference at the solver's end point: what the fit says about the
//! parameters. The [`super::engine`] finds the point and its SVD; this module
//! turns it into the covariance, standard errors, correlations, Student-t
//! intervals, χ² and the information criteria (AIC/BIC), and [`profile`]
//! into profile-likelihood intervals.
//!
//!
//! From the SVD of the final J_w, dropping the singular values under the
//! cutoff above:
//!
//! ```text
//! C = s² · V_k · diag(1/s_j²) · V_kᵀ,   s² = χ²/(n − p)  (default)
//!                                       s² = 1           (SigmaMode::Absolute)
//! ```
//!
//! A parameter whose row of the dropped columns of V is not negligible
//! (|V_jl| > sqrt(ε) for some dropped l) lies partly in the null space: its
//! standard error is `None` and its row and column of the covariance and
//! correlation are NaN. The correlation matrix is scale-free (it is computed
//! from V·diag(1/s²)·Vᵀ). With χ² = 0 (an exact fit) the scaled covariance is
//! exactly zero: standard errors are `Some(0.0)`, the t-intervals are points,
//! and AIC/BIC are −∞; in `Absolute` mode the errors follow from the weights.

pub mod profile;

use super::engine::analysis::PointAnalysis;
use super::{FitOptions, FitReport, Problem, SigmaMode, Termination};
use nalgebra::{DMatrix, DVector};
use statrs::distribution::{ContinuousCDF, StudentsT};

/// The unscaled covariance V_k·diag(1/s_l²)·V_kᵀ of a thin SVD (singular
/// values `s`, right singular vectors the columns of `v`), over the singular
/// values above `cutoff` (the rank cutoff of the module docs), and which
/// parameters are undetermined: those whose row of the dropped columns of V
/// is not negligible (|V_jl| > √ε for some dropped l). The one covariance
/// routine of the fits (the engine's report and the coupling fit's bound on
/// an undamped width).
pub(crate) fn svd_covariance(s: &DVector<f64>, v: &DMatrix<f64>, cutoff: f64) -> (DMatrix<f64>, Vec<bool>) {
    let p = v.nrows();
    let mut cov_u = DMatrix::<f64>::zeros(p, p);
    let mut undetermined = vec![false; p];
    let null_tol = f64::EPSILON.sqrt();
    for (l, &sl) in s.iter().enumerate() {
        let vl = v.column(l);
        if sl > cutoff {
            cov_u += (vl * vl.transpose()) / (sl * sl);
        } else {
            for (j, u) in undetermined.iter_mut().enumerate() {
                if vl[j].abs() > null_tol {
                    *u = true;
                }
            }
        }
    }
    (cov_u, undetermined)
}

/// The `q` quantile of Student's t with `dof` degrees of freedom; `None`
/// when `dof` is not a valid number of degrees of freedom.
pub(crate) fn student_t_quantile(dof: usize, q: f64) -> Option<f64> {
    StudentsT::new(0.0, 1.0, dof as f64).ok().map(|t| t.inverse_cdf(q))
}

/// χ², covariance, standard errors, correlation and t-intervals at a point.
pub(crate) fn statistics<P: Problem>(
    problem: &P,
    a: &PointAnalysis,
    opts: &FitOptions,
    termination: Termination,
) -> FitReport {
    let names = problem.param_names();
    let n = problem.n_points();
    let p = names.len();
    let dof = n - p;
    let chi2 = a.chi2;
    let reduced_chi2 = chi2 / dof as f64;
    let scale = match opts.sigma_mode {
        SigmaMode::ScaleByReducedChi2 => reduced_chi2,
        SigmaMode::Absolute => 1.0,
    };
    // Unscaled covariance V_k diag(1/s²) V_kᵀ and the undetermined parameters.
    let (cov_u, undetermined) = svd_covariance(&a.s, &a.v, a.cutoff);
    let mut covariance = vec![vec![0.0; p]; p];
    let mut correlation = vec![vec![0.0; p]; p];
    for i in 0..p {
        for j in 0..p {
            if undetermined[i] || undetermined[j] {
                covariance[i][j] = f64::NAN;
                correlation[i][j] = f64::NAN;
            } else {
                covariance[i][j] = scale * cov_u[(i, j)];
                correlation[i][j] = if i == j { 1.0 } else { cov_u[(i, j)] / (cov_u[(i, i)] * cov_u[(j, j)]).sqrt() };
            }
        }
    }
    let stderr: Vec<Option<f64>> =
        (0..p).map(|i| if undetermined[i] { None } else { Some(covariance[i][i].max(0.0).sqrt()) }).collect();
    let t_crit = student_t_quantile(dof, 0.5 * (1.0 + opts.confidence_level)).unwrap_or(f64::NAN);
    let params: Vec<f64> = a.x.iter().copied().collect();
    let t_interval =
        params.iter().zip(&stderr).map(|(&v, se)| se.map(|se| (v - t_crit * se, v + t_crit * se))).collect();
    let nf = n as f64;
    let ln_term = nf * (chi2 / nf).ln();
    FitReport {
        names,
        params,
        stderr,
        covariance,
        correlation,
        confidence_level: opts.confidence_level,
        t_interval,
        profile_interval: None,
        n_points: n,
        dof,
        chi2,
        reduced_chi2,
        aic: ln_term + 2.0 * p as f64,
        bic: ln_term + nf.ln() * p as f64,
        evaluations: 0,
        jacobian_evaluations: 0,
        rank: a.rank,
        condition_number: a.condition_number,
        stationarity: a.stationarity,
        sigma_mode: opts.sigma_mode,
        termination,
    }
}
