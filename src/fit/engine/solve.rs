//! The checked Levenberg–Marquardt runs: input validation, one run of the
//! crate (on the weighted or the compressed problem), and the restart
//! strategy of the module docs of [`super`] ("Restart strategy").

use super::analysis::{PointAnalysis, analyse};
use super::compressed::Compressed;
use super::weighted::{Adapter, Weighted};
use crate::fit::{FitError, FitOptions, Problem, Termination};
use levenberg_marquardt::{LevenbergMarquardt, TerminationReason};
use nalgebra::DVector;

/// MINPACK's default initial step-bound factor.
const DEFAULT_STEPBOUND: f64 = 100.0;
/// Step-bound factors below this switch the restarts to perturbed starts.
const MIN_STEPBOUND: f64 = 0.5e-6;

/// One LM run of the crate from `start` with initial step-bound `factor`.
pub(crate) fn run_lm<P: Problem>(
    w: &Weighted<'_, P>,
    start: &DVector<f64>,
    factor: f64,
    opts: &FitOptions,
) -> (DVector<f64>, TerminationReason) {
    let patience = match opts.max_evaluations {
        Some(m) => m.div_ceil(w.p + 1).max(1),
        None => 100,
    };
    let lm = LevenbergMarquardt::new()
        .with_ftol(opts.ftol)
        .with_xtol(opts.xtol)
        .with_gtol(opts.gtol)
        .with_stepbound(factor)
        .with_patience(patience);
    if opts.compress {
        let (adapter, report) = lm.minimize(Compressed::new(w, start));
        return (adapter.x, report.termination);
    }
    let (adapter, report) = lm.minimize(Adapter { w, x: start.clone() });
    (adapter.x, report.termination)
}

fn describe(reason: &TerminationReason) -> String {
    match reason {
        TerminationReason::User(s) => format!("evaluation of the {s} failed"),
        TerminationReason::Numerical(s) => format!("non-finite {s}"),
        TerminationReason::ResidualsZero => "residuals are zero".to_string(),
        TerminationReason::Orthogonal => "gtol: residuals orthogonal to the Jacobian".to_string(),
        TerminationReason::Converged { ftol, xtol } => match (ftol, xtol) {
            (true, true) => "ftol and xtol".to_string(),
            (true, false) => "ftol: relative reduction of χ² below tolerance".to_string(),
            _ => "xtol: relative step below tolerance".to_string(),
        },
        TerminationReason::NoImprovementPossible(s) => format!("{s} at machine precision"),
        TerminationReason::LostPatience => "evaluation limit reached".to_string(),
        TerminationReason::NoParameters => "no parameters".to_string(),
        TerminationReason::NoResiduals => "no residuals".to_string(),
        TerminationReason::WrongDimensions(s) => format!("wrong dimensions of the {s}"),
    }
}

/// Validate the inputs of a fit; returns (n_params, start vector).
pub(crate) fn validate<P: Problem>(problem: &P, p0: &[f64], opts: &FitOptions) -> Result<usize, FitError> {
    let what = "fit".to_string();
    let p = problem.param_names().len();
    let n = problem.n_points();
    if p == 0 {
        return Err(FitError::Invalid { what, message: "the problem has no parameters".into() });
    }
    if p0.len() != p {
        return Err(FitError::StartLength { what, found: p0.len(), expected: p });
    }
    if n <= p {
        return Err(FitError::TooFewPoints { what, n_points: n, n_params: p });
    }
    if let Some(i) = p0.iter().position(|v| !v.is_finite()) {
        return Err(FitError::NonFinite { what, item: "start value".into(), index: i });
    }
    if let Some(w) = problem.weights() {
        if w.len() != n {
            return Err(FitError::Invalid { what, message: format!("{} weights for {n} points", w.len()) });
        }
        if let Some(i) = w.iter().position(|v| !v.is_finite() || *v <= 0.0) {
            return Err(FitError::NonFinite { what, item: "weight (need finite, > 0)".into(), index: i });
        }
    }
    if let Some(l) = problem.whitening()
        && l.n_points() != n
    {
        return Err(FitError::Invalid {
            what,
            message: format!("whitening of {} points for {n} points", l.n_points()),
        });
    }
    for (name, t) in [("ftol", opts.ftol), ("xtol", opts.xtol), ("gtol", opts.gtol)] {
        if !(t.is_finite() && t >= 0.0) {
            return Err(FitError::Invalid { what, message: format!("{name} = {t}; need a finite value ≥ 0") });
        }
    }
    if !(opts.stationarity_tol.is_finite() && opts.stationarity_tol > 0.0) {
        return Err(FitError::Invalid {
            what,
            message: format!("stationarity_tol = {}; need a finite value > 0", opts.stationarity_tol),
        });
    }
    if !(opts.confidence_level > 0.0 && opts.confidence_level < 1.0) {
        return Err(FitError::Invalid {
            what,
            message: format!("confidence level {}; need 0 < level < 1", opts.confidence_level),
        });
    }
    if opts.max_evaluations == Some(0) {
        return Err(FitError::Invalid { what, message: "max_evaluations = 0".into() });
    }
    Ok(p)
}

/// Outcome of the checked LM runs (before statistics).
pub(crate) struct Solved {
    pub(crate) point: PointAnalysis,
    pub(crate) termination: Termination,
}

/// Run LM with the termination checks and the restart strategy of the module
/// docs. `Err` only when no run produced a finite end point.
pub(crate) fn solve<P: Problem>(w: &Weighted<'_, P>, p0: &DVector<f64>, opts: &FitOptions) -> Result<Solved, String> {
    let mut best: Option<(PointAnalysis, String)> = None;
    let mut start = p0.clone();
    let mut factor = DEFAULT_STEPBOUND;
    let mut next_factor = DEFAULT_STEPBOUND;
    let mut perturbation = 0usize;
    let mut last_error = String::new();
    let mut history: Vec<String> = Vec::new();
    for attempt in 0..=opts.max_restarts {
        let (x, reason) = run_lm(w, &start, factor, opts);
        let crate_says = describe(&reason);
        let usage = matches!(
            reason,
            TerminationReason::NoParameters | TerminationReason::NoResiduals | TerminationReason::WrongDimensions(_)
        );
        if usage {
            return Err(format!("the problem is malformed: {crate_says}"));
        }
        let continue_from_end;
        match analyse(w, &x) {
            Ok(a) => {
                let stationary = a.is_stationary(opts);
                let full_rank = a.rank == w.p;
                let out_of_patience = reason == TerminationReason::LostPatience;
                if stationary && full_rank && (!out_of_patience || attempt == opts.max_restarts) {
                    let mut reason = format!(
                        "{crate_says}; stationary (Gauss–Newton step {:.2e} standard errors, {:.2e} relative), full rank",
                        a.stationarity, a.relative_step
                    );
                    if !history.is_empty() {
                        reason.push_str(&format!("; restarted after: {}", history.join(" | ")));
                    }
                    return Ok(Solved { point: a, termination: Termination::Converged { reason, restarts: attempt } });
                }
                let why = if stationary && full_rank {
                    "evaluation limit reached at a stationary point: continued to polish".to_string()
                } else if !full_rank {
                    format!("rank {} < {} at the end point (LM: {crate_says})", a.rank, w.p)
                } else {
                    format!(
                        "not stationary: Gauss–Newton step {:.2e} standard errors > {:.1e} (LM: {crate_says})",
                        a.stationarity, opts.stationarity_tol
                    )
                };
                continue_from_end = full_rank;
                history.push(why.clone());
                let better = match &best {
                    None => true,
                    Some((b, _)) => a.chi2 < b.chi2,
                };
                if better {
                    best = Some((a, why));
                }
            }
            Err(e) => {
                last_error = format!("{e} (LM: {crate_says})");
                history.push(last_error.clone());
                continue_from_end = false;
            }
        }
        // Choose the next start (module docs, "Restart strategy").
        if continue_from_end {
            start = x;
            factor = DEFAULT_STEPBOUND;
        } else {
            next_factor /= 100.0;
            if next_factor >= MIN_STEPBOUND {
                start = p0.clone();
                factor = next_factor;
            } else {
                perturbation += 1;
                let m = perturbation as f64;
                start = p0.clone();
                for (jdx, v) in start.iter_mut().enumerate() {
                    let sign = if (jdx + perturbation).is_multiple_of(2) { 1.0 } else { -1.0 };
                    *v *= 1.0 + sign * 0.1 * m;
                }
                factor = DEFAULT_STEPBOUND;
            }
        }
    }
    let restarts = opts.max_restarts;
    match best {
        Some((a, why)) => {
            let stationary = a.is_stationary(opts);
            let termination = if a.rank < w.p && stationary {
                Termination::RankDeficient { rank: a.rank, n_params: w.p }
            } else {
                Termination::Failed { reason: format!("after {restarts} restarts, best end point: {why}") }
            };
            Ok(Solved { point: a, termination })
        }
        None => Err(format!("after {restarts} restarts no finite end point: {last_error}")),
    }
}
