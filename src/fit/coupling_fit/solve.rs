//! A field fit from its data: the measurement-only fit, the effective
//! variance refit (errors in variables), the intrinsic-scatter loop
//! (Paule–Mandel), and the profile intervals when asked for.

use nalgebra::DVector;

use super::active_set::{Solved, solve};
use super::convert::convert;
use super::data::FieldData;
use super::error::CouplingFitError;
use super::options::{CouplingFitOptions, SigmaChoice};
use super::report::FieldFit;
use crate::fit::lm;
use crate::fit::models::{Design, LorentzProblem};
use crate::fit::scatter;
use crate::fit::{FitError, FitOptions, Problem, SigmaMode};

/// The design of the errors-in-variables refit (effective variance): each
/// point's variance becomes σ_i² + Σ_j (∂c/∂x_j)²·σ_x,ij² at the first fit's
/// parameters, and each neighbour correlation is rescaled to keep its
/// covariance, ρ' = ρ·σ_i·σ_p/(σ'_i·σ'_p). `None` when the design has no
/// geometry errors, no data errors, or the first fit did not converge.
fn effective_variance_design(d: &Design, first: &Solved) -> Option<Design> {
    let (xe, ye) = (d.x_err.as_ref()?, d.y_err.as_ref()?);
    if !first.report.termination.is_converged() {
        return None;
    }
    let prob = &first.problem;
    let k = prob.n_linear();
    let b: Vec<f64> = (0..k).map(|c| prob.b_of(c, first.report.params[c])).collect();
    let w = prob.widths_of(&first.report.params);
    let u: Vec<f64> = w.iter().zip(&prob.width_scale).map(|(w, s)| w.max(0.0) / (s * s)).collect();
    let eff: Vec<f64> = (0..d.n_points())
        .map(|i| {
            let g = d.coord_gradient(i, &b, &u);
            let extra: f64 = g.iter().zip(xe).map(|(g, e)| (g * e[i]).powi(2)).sum();
            (ye[i] * ye[i] + extra).sqrt()
        })
        .collect();
    if eff.iter().any(|e| !e.is_finite()) {
        return None;
    }
    let mut d2 = d.clone();
    d2.links = d.links.iter().map(|&(i, p, r)| (i, p, r * ye[i] * ye[p] / (eff[i] * eff[p]))).collect();
    d2.y_err = Some(eff);
    Some(d2)
}

/// Unweighted residuals model − data of `prob` at `params`, in the field's unit.
fn physical_residuals(prob: &LorentzProblem, params: &[f64]) -> Vec<f64> {
    let x = DVector::from_column_slice(params);
    let mut r = DVector::zeros(prob.n_points());
    prob.residuals(&x, &mut r);
    r.iter().map(|v| v * prob.y_scale).collect()
}

/// Fit a field from its filtered rows.
pub fn fit_data(data: &FieldData, opts: &CouplingFitOptions) -> Result<FieldFit, CouplingFitError> {
    let d = &data.design;
    let kind = d.kind;
    let field = data.field;
    let ferr = |source: FitError| CouplingFitError::Fit {
        source_name: data.source_name.clone(),
        field: field.to_string(),
        source,
    };
    let n_params = kind.param_names().len();
    if d.n_points() <= n_params {
        return Err(CouplingFitError::TooFewPoints {
            source_name: data.source_name.clone(),
            field: field.to_string(),
            n_points: d.n_points(),
            n_excluded: data.exclusions.n_excluded,
            n_params,
        });
    }
    let model_err =
        |source| CouplingFitError::Model { source_name: data.source_name.clone(), field: field.to_string(), source };
    let base = LorentzProblem::new(d).map_err(model_err)?;
    let sigma_mode = match (opts.sigma, d.y_err.is_some()) {
        (SigmaChoice::Absolute, _) | (SigmaChoice::Auto, true) => SigmaMode::Absolute,
        _ => SigmaMode::ScaleByReducedChi2,
    };
    // The scaled Lorentz problems are well conditioned (cond(J) ~ 10–100), so
    // the engine may compress them (see `fit::engine`, "Compressed problem").
    let fit_opts = FitOptions::default()
        .with_sigma_mode(sigma_mode)
        .with_confidence_level(opts.confidence_level)
        .with_compression(true);
    let (mut solved, mut grid_points) = solve(&base, opts, &fit_opts).map_err(ferr)?;
    let mut current = d.clone();
    if let Some(d2) = effective_variance_design(d, &solved) {
        let base2 = LorentzProblem::new(&d2).map_err(model_err)?;
        let (s2, g2) = solve(&base2, opts, &fit_opts).map_err(ferr)?;
        solved = solved.refit(s2);
        solved.errors_in_variables = true;
        grid_points += g2;
        current = d2;
    }
    if opts.scatter && sigma_mode == SigmaMode::Absolute && current.y_err.is_some() {
        // Paule–Mandel: τ from χ² = n − p at the current residuals, refit at
        // the inflated weights, until τ settles.
        let mut tau = 0.0;
        let mut iterations = 0;
        let outcome = loop {
            if !solved.report.termination.is_converged() {
                break Err("the fit did not converge".to_string());
            }
            let resid = physical_residuals(&solved.problem, &solved.report.params);
            let dof = solved.report.dof;
            let next = match scatter::tau_for(&current, &resid, dof as f64) {
                Ok(t) => t,
                Err(e) => break Err(e.to_string()),
            };
            let settled = (next - tau).abs() <= scatter::TAU_REL_TOL * next.max(tau);
            if settled || iterations >= scatter::MAX_ITERATIONS {
                break scatter::report(&current, &resid, tau, dof, iterations).map_err(|e| e.to_string());
            }
            tau = next;
            let base_t = LorentzProblem::new(&scatter::inflate(&current, tau)).map_err(model_err)?;
            let (s2, g2) = solve(&base_t, opts, &fit_opts).map_err(ferr)?;
            solved = solved.refit(s2);
            grid_points += g2;
            iterations += 1;
        };
        match outcome {
            Ok(r) => solved.scatter = Some(r),
            Err(why) => solved.scatter_failure = Some(why),
        }
    }
    if opts.profile {
        let p0 = solved.report.params.clone();
        let rep = lm::fit(&solved.problem, &p0, &fit_opts.clone().with_profile_intervals(true)).map_err(ferr)?;
        solved.evaluations += rep.evaluations;
        solved.runs += 1;
        solved.report = rep;
    }
    Ok(convert(data, &solved, grid_points, sigma_mode, opts))
}
