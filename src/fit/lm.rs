//! The fit: the checked Levenberg–Marquardt of [`super::engine`] composed
//! with the statistics of [`super::inference`] at its end point (SVD
//! covariance, Student-t intervals, χ², AIC/BIC, optional profile-likelihood
//! intervals). The solver's behaviour (weights, the compressed problem,
//! termination checks, restarts) is documented in [`super::engine`], the
//! statistics in [`super::inference`].

use super::engine::analysis::analyse;
use super::engine::solve::{Solved, solve, validate};
use super::engine::weighted::Weighted;
use super::inference::{profile::profile_intervals, statistics};
use super::{FitError, FitOptions, FitReport, Problem, Termination};
use nalgebra::DVector;

pub use super::engine::check_jacobian;

/// Fit `problem` from the start `p0`: checked Levenberg–Marquardt with
/// restarts, then the statistics of the module docs.
///
/// Errors ([`FitError`]) are inputs that cannot be fitted: wrong start
/// length, fewer points than parameters, non-finite start, weights or
/// start residuals, invalid options. A fit that runs but does not converge
/// is not an error: it returns a report whose [`Termination`] says so.
pub fn fit<P: Problem>(problem: &P, p0: &[f64], opts: &FitOptions) -> Result<FitReport, FitError> {
    let p = validate(problem, p0, opts)?;
    let n = problem.n_points();
    let w = Weighted::new(problem, p);
    let x0 = DVector::from_column_slice(p0);
    let r0 = w.residuals(&x0);
    if let Some(i) = r0.iter().position(|v| !v.is_finite()) {
        return Err(FitError::NonFinite { what: "fit".into(), item: "residual at the start".into(), index: i });
    }
    let j0 = w.jacobian(&x0);
    if let Some(k) = j0.iter().position(|v| !v.is_finite()) {
        return Err(FitError::NonFinite {
            what: "fit".into(),
            item: format!("Jacobian entry (row {}, column {}) at the start", k % n, k / n),
            index: k % n,
        });
    }
    let solved = match solve(&w, &x0, opts) {
        Ok(s) => s,
        Err(reason) => {
            // No usable end point: report the start, flagged as failed.
            let point = analyse(&w, &x0).map_err(|e| FitError::Invalid { what: "fit".into(), message: e })?;
            Solved { point, termination: Termination::Failed { reason } }
        }
    };
    let mut report = statistics(problem, &solved.point, opts, solved.termination);
    // Profiles around a point that is not a converged optimum would be
    // meaningless: they are computed for converged fits only.
    if opts.profile_intervals && report.termination.is_converged() {
        report.profile_interval = Some(profile_intervals(problem, &report, opts));
    }
    report.evaluations = w.nfev.get();
    report.jacobian_evaluations = w.njev.get();
    Ok(report)
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
#[path = "lm_tests.rs"]
mod tests;
