//! The scaled fit back to SI and the paper's units: each parameter's value,
//! standard error and intervals (a width through σ = s/√w, an undamped width
//! as a one-sided lower bound), the physical covariance and correlations,
//! the warnings, and the coefficient-file entry with its `fit` object (see
//! the module docs of [`super`], "Widths").

use std::collections::BTreeMap;

use statrs::distribution::{ChiSquared, ContinuousCDF};

use super::active_set::{Solved, chi2_half_gradient};
use super::data::FieldData;
use super::options::CouplingFitOptions;
use super::report::{Correlation, FieldFit, FieldReport, FitStats, PaperValue, ParamReport, ParamStatus};
use crate::coeffs::{self, Covariance};
use crate::fit::engine::analysis::rank_cutoff;
use crate::fit::inference::{student_t_quantile, svd_covariance};
use crate::fit::models::LorentzProblem;
use crate::fit::{FitReport, Problem, SigmaMode, Termination};
use crate::pulses::{ERR_SUFFIX, Field};
use crate::units;

/// The one-sided `level` quantile of Student's t, where finite.
fn t_quantile(dof: usize, level: f64) -> Option<f64> {
    student_t_quantile(dof, level).filter(|q| q.is_finite())
}

/// Paper's unit of a parameter of `field`, and the SI → paper factor.
pub(crate) fn paper_unit(field: Field, name: &str) -> (&'static str, f64) {
    let angular = field.is_angular();
    let one = 1.0;
    if name == "c0" {
        return ("N/MW", 1.0e6);
    }
    if name.starts_with("sigma_theta") {
        return ("deg", 1.0 / units::RAD_PER_DEG);
    }
    if name.starts_with("sigma_") {
        return ("mm", 1.0e3);
    }
    match (angular, name.starts_with("b_theta")) {
        (false, true) => ("N/(MW·deg)", units::si_to_n_per_mw_deg(one)),
        (false, false) => ("N/(MW·mm)", units::si_to_n_per_mw_mm(one)),
        (true, true) => ("mN·m/(MW·deg)", units::si_to_mnm_per_mw_deg(one)),
        (true, false) => ("mN·m/(MW·mm)", units::si_to_mnm_per_mw_mm(one)),
    }
}

/// SI unit of a parameter of `field`.
pub(crate) fn si_unit(field: Field, name: &str) -> &'static str {
    let angular = field.is_angular();
    match (name, angular) {
        ("c0", _) => "N·s/J",
        (n, _) if n.starts_with("sigma_theta") => "rad",
        (n, _) if n.starts_with("sigma_") => "m",
        (n, false) if n.starts_with("b_theta") => "N·s/(J·rad)",
        (_, false) => "N·s/(J·m)",
        (n, true) if n.starts_with("b_theta") => "N·m·s/(J·rad)",
        (_, true) => "N·m·s/(J·m)",
    }
}

/// SI unit of the field itself (of its pulse-to-pulse scatter τ).
fn field_unit(field: Field) -> &'static str {
    if field.is_angular() { "N·m·s/J" } else { "N·s/J" }
}

/// The fitted parameters of a problem in physical terms.
struct Physical<'a> {
    prob: &'a LorentzProblem,
    /// Number of linear parameters (the b's, or c0), first in the vector.
    k: usize,
    /// The free widths, in the order of the parameter vector after the b's.
    free: Vec<usize>,
    /// Internal parameter index → (physical name, value, d(phys)/d(internal)).
    params: Vec<(String, f64, f64)>,
}

impl<'a> Physical<'a> {
    fn new(prob: &'a LorentzProblem, rep: &FitReport) -> Self {
        let names = prob.kind().param_names();
        let k = prob.n_linear();
        let free = prob.free_widths();
        let w_all = prob.widths_of(&rep.params);
        let mut params: Vec<(String, f64, f64)> = Vec::new();
        for (c, b) in rep.params[..k].iter().enumerate() {
            let f = prob.b_of(c, 1.0);
            params.push((names[c].to_string(), b * f, f));
        }
        for &j in &free {
            let w = w_all[j];
            let sigma = prob.sigma_of(j, w).unwrap_or(f64::INFINITY);
            params.push((names[k + j].to_string(), sigma, -sigma / (2.0 * w)));
        }
        Physical { prob, k, free, params }
    }

    /// The internal index of the parameter at `pos` of the model's names;
    /// `None` for a width fixed at w = 0 (undamped).
    fn internal(&self, pos: usize) -> Option<usize> {
        if pos < self.k { Some(pos) } else { self.free.iter().position(|&j| j == pos - self.k).map(|c| self.k + c) }
    }

    /// A t-interval of internal parameter `idx`, mapped to physical units.
    fn interval(&self, idx: usize, iv: Option<(f64, f64)>) -> Option<[Option<f64>; 2]> {
        let (lo, hi) = iv?;
        if idx < self.k {
            let f = self.params[idx].2;
            let (a, b) = (lo * f, hi * f);
            Some([Some(a.min(b)), Some(a.max(b))])
        } else {
            let j = self.free[idx - self.k];
            // σ decreases with w: [σ(hi), σ(lo)], σ(lo ≤ 0) = ∞.
            Some([self.prob.sigma_of(j, hi), self.prob.sigma_of(j, lo)])
        }
    }

    /// Profile ends of internal parameter `idx`, mapped to physical units;
    /// they may be open (`None`: the profile never crossed the level).
    fn ends(&self, idx: usize, (lo, hi): (Option<f64>, Option<f64>)) -> [Option<f64>; 2] {
        if idx < self.k {
            let f = self.params[idx].2;
            [lo.map(|v| v * f), hi.map(|v| v * f)]
        } else {
            let j = self.free[idx - self.k];
            // w → +∞ is σ → 0; w ≤ 0 (or −∞) is σ = ∞.
            [
                Some(hi.map_or(0.0, |h| self.prob.sigma_of(j, h).unwrap_or(f64::INFINITY))),
                lo.and_then(|l| self.prob.sigma_of(j, l)),
            ]
        }
    }
}

/// One-sided lower bounds σ ≥ s/√(t_cl·w_err) of the undamped widths, from
/// the w column of the Jacobian at w = 0 (the problem with every width free);
/// `None` for a width that column does not determine.
fn undamped_lower_bounds(phys: &Physical<'_>, rep: &FitReport, sigma_mode: SigmaMode) -> BTreeMap<usize, Option<f64>> {
    let prob = phys.prob;
    let k = phys.k;
    let mut lower = BTreeMap::new();
    let undamped: Vec<usize> = (0..prob.n_widths()).filter(|j| !phys.free.contains(j)).collect();
    if undamped.is_empty() {
        return lower;
    }
    let (_, jac, _) = chi2_half_gradient(prob, &rep.params[..k], &prob.widths_of(&rep.params));
    let scale = match sigma_mode {
        SigmaMode::Absolute => 1.0,
        SigmaMode::ScaleByReducedChi2 => rep.reduced_chi2,
    };
    // The SVD of the full weighted Jacobian (not through its QR factor as
    // the engine's end point is), with the engine's rank cutoff.
    let svd = jac.clone().svd(false, true);
    let cov = svd.v_t.map(|vt| {
        let cutoff = rank_cutoff(jac.nrows(), jac.ncols(), svd.singular_values.max());
        svd_covariance(&svd.singular_values, &vt.transpose(), cutoff).0 * scale
    });
    let tq = t_quantile(rep.dof, rep.confidence_level);
    for &j in &undamped {
        let bound = match (&cov, tq) {
            (Some(c), Some(t)) => {
                let se = c[(k + j, k + j)].sqrt();
                (se.is_finite() && se > 0.0).then(|| prob.width_scale[j] / (t * se).sqrt())
            }
            _ => None,
        };
        lower.insert(j, bound);
    }
    lower
}

/// The reports of the model's parameters, in the order of its names, with
/// their warnings.
fn param_reports(
    field: Field,
    phys: &Physical<'_>,
    rep: &FitReport,
    sigma_mode: SigmaMode,
    warnings: &mut Vec<String>,
) -> Vec<ParamReport> {
    let cl = rep.confidence_level;
    let lower = undamped_lower_bounds(phys, rep, sigma_mode);
    let mut out = Vec::new();
    for (pos, name) in phys.prob.kind().param_names().iter().enumerate() {
        let (unit_p, fac) = paper_unit(field, name);
        let unit = si_unit(field, name);
        match phys.internal(pos) {
            Some(idx) => {
                let (_, value, deriv) = &phys.params[idx];
                let se = rep.stderr.get(idx).copied().flatten().map(|s| s * deriv.abs()).filter(|s| s.is_finite());
                if se.is_none() {
                    warnings.push(format!("{name}: error undetermined"));
                }
                let interval = phys.interval(idx, rep.t_interval.get(idx).copied().flatten());
                if idx >= phys.k
                    && let Some([_, None]) = interval
                {
                    warnings
                        .push(format!("{name}: the {:.0}% interval reaches the undamped bound (σ → ∞)", 100.0 * cl));
                }
                let profile_interval =
                    rep.profile_interval.as_ref().and_then(|v| v.get(idx).copied()).map(|iv| phys.ends(idx, iv));
                out.push(ParamReport {
                    name: name.to_string(),
                    value: Some(*value),
                    stderr: se,
                    unit,
                    status: ParamStatus::Fitted,
                    interval,
                    profile_interval,
                    lower_bound: None,
                    paper: PaperValue { value: Some(value * fac), stderr: se.map(|s| s * fac), unit: unit_p },
                });
            }
            None => {
                let bound = lower.get(&(pos - phys.k)).copied().flatten();
                warnings.push(match bound {
                    Some(b) => format!(
                        "{name}: at the bound u = 1/σ² = 0: unbounded (undamped); σ ≥ {b:.4e} {unit} ({:.0}% one-sided)",
                        100.0 * cl
                    ),
                    None => format!("{name}: at the bound u = 1/σ² = 0: unbounded (undamped)"),
                });
                out.push(ParamReport {
                    name: name.to_string(),
                    value: None,
                    stderr: None,
                    unit,
                    status: ParamStatus::Undamped,
                    interval: bound.map(|b| [Some(b), None]),
                    profile_interval: None,
                    lower_bound: bound,
                    paper: PaperValue { value: None, stderr: None, unit: unit_p },
                });
            }
        }
    }
    out
}

/// The physical covariance G·C·G over the parameters with a determined error
/// (the engine marks the others NaN), and the correlations above the listing
/// threshold, largest first; high correlations are warnings.
fn physical_covariance(
    phys: &Physical<'_>,
    rep: &FitReport,
    opts: &CouplingFitOptions,
    warnings: &mut Vec<String>,
) -> (Option<Covariance>, Vec<Correlation>) {
    let n = phys.params.len();
    let determined: Vec<usize> = (0..n)
        .filter(|&i| rep.stderr.get(i).copied().flatten().is_some_and(f64::is_finite))
        .filter(|&i| rep.covariance.get(i).is_some_and(|row| row.len() == n))
        .collect();
    let g = |i: usize| phys.params[i].2;
    let m: Vec<Vec<f64>> =
        determined.iter().map(|&a| determined.iter().map(|&b| g(a) * rep.covariance[a][b] * g(b)).collect()).collect();
    let mut covariance = None;
    let mut correlations = Vec::new();
    if !determined.is_empty() && m.iter().flatten().all(|v| v.is_finite()) {
        let nd = determined.len();
        for a in 0..nd {
            for b in (a + 1)..nd {
                let den = (m[a][a] * m[b][b]).sqrt();
                if den > 0.0 {
                    let rho = m[a][b] / den;
                    let (na, nb) = (&phys.params[determined[a]].0, &phys.params[determined[b]].0);
                    if rho.abs() > opts.correlation_listed {
                        correlations.push(Correlation { a: na.clone(), b: nb.clone(), value: rho });
                    }
                    if rho.abs() > opts.correlation_warning {
                        warnings.push(format!("high correlation ρ({na}, {nb}) = {rho:.3}"));
                    }
                }
            }
        }
        let params = determined.iter().map(|&i| phys.params[i].0.clone()).collect();
        covariance = Some(Covariance { params, matrix: m });
    }
    correlations.sort_by(|x, y| y.value.abs().total_cmp(&x.value.abs()));
    (covariance, correlations)
}

/// The warnings about the fit as a whole: termination, constant geometry
/// columns, the pulse-to-pulse scatter, and an improbable χ².
fn fit_warnings(data: &FieldData, solved: &Solved, sigma_mode: SigmaMode, warnings: &mut Vec<String>) {
    let field = data.field;
    let rep = &solved.report;
    match &rep.termination {
        Termination::Converged { .. } => {}
        Termination::RankDeficient { rank, n_params } => warnings.push(format!(
            "rank-deficient fit (Jacobian rank {rank} of {n_params}): the data do not determine every parameter"
        )),
        Termination::Failed { reason } => warnings.push(format!("fit failed: {reason}")),
    }
    for c in &data.exclusions.constant_columns {
        warnings.push(format!("column {c} is constant over the {} fitted rows", rep.n_points));
    }
    if let Some(s) = &solved.scatter
        && s.tau > 0.0
    {
        warnings.push(format!(
            "pulse-to-pulse scatter τ = {:.3e} (68%: [{:.2e}, {:.2e}]) {} is {:.0}% of the residual variance; \
             measurement errors alone gave reduced χ² = {:.2}",
            s.tau,
            s.tau_interval_68[0],
            s.tau_interval_68[1],
            field_unit(field),
            100.0 * s.share,
            s.reduced_chi2_measurement_only
        ));
    }
    if let Some(why) = &solved.scatter_failure {
        warnings.push(format!("pulse-to-pulse scatter not estimated: {why}; measurement errors only"));
    }
    if sigma_mode == SigmaMode::Absolute
        && rep.dof > 0
        && let Ok(chi) = ChiSquared::new(rep.dof as f64)
    {
        let p_hi = 1.0 - chi.cdf(rep.chi2);
        if p_hi < 0.001 || chi.cdf(rep.chi2) < 0.001 {
            warnings.push(format!(
                "reduced χ² = {:.3} is improbable for {} degrees of freedom with {field}{ERR_SUFFIX} as absolute 1σ: the uncertainties look too {}{}",
                rep.reduced_chi2,
                rep.dof,
                if p_hi < 0.001 { "small" } else { "large" },
                if p_hi < 0.001 { ", or the model misses a systematic part of the data" } else { "" }
            ));
        }
    }
}

/// The fit statistics of the coefficient file's `fit` object.
fn fit_stats(data: &FieldData, solved: &Solved, grid_points: usize, sigma_mode: SigmaMode) -> FitStats {
    let prob = &solved.problem;
    let rep = &solved.report;
    // Unweighted fits: χ² in SI, Σ (c − y)², not in the scaled units of the
    // engine (weighted fits already are Σ ((c − y)/σ)²).
    let (chi2, reduced_chi2, aic, bic) = if prob.weights().is_none() {
        let s2 = prob.y_scale * prob.y_scale;
        let shift = rep.n_points as f64 * s2.ln();
        (rep.chi2 * s2, rep.reduced_chi2 * s2, rep.aic + shift, rep.bic + shift)
    } else {
        (rep.chi2, rep.reduced_chi2, rep.aic, rep.bic)
    };
    FitStats {
        model: prob.kind(),
        n_points: rep.n_points,
        n_excluded: data.exclusions.n_excluded,
        excluded_by_column: data.exclusions.by_column.clone(),
        dof: rep.dof,
        chi2,
        reduced_chi2,
        aic,
        bic,
        termination: rep.termination.clone(),
        evaluations: solved.evaluations,
        lm_runs: solved.runs,
        grid_points,
        rank: rep.rank,
        condition_number: rep.condition_number,
        sigma_mode,
        confidence_level: rep.confidence_level,
        correlated_pairs: prob.whitening().map_or(0, |w| w.n_pairs()),
        errors_in_variables: solved.errors_in_variables,
        scatter: solved.scatter,
    }
}

/// The `fit` object: the statistics, the warnings, the undamped bounds and
/// the t-intervals.
fn fit_json(stats: &FitStats, warnings: &[String], params: &[ParamReport]) -> serde_json::Value {
    let mut fit_json = serde_json::to_value(stats).unwrap_or(serde_json::Value::Null);
    if let serde_json::Value::Object(m) = &mut fit_json {
        m.insert("warnings".into(), serde_json::json!(warnings));
        let bounds: BTreeMap<&str, f64> =
            params.iter().filter_map(|p| p.lower_bound.map(|b| (p.name.as_str(), b))).collect();
        if !bounds.is_empty() {
            m.insert("sigma_lower_bound".into(), serde_json::json!(bounds));
        }
        let ivs: BTreeMap<&str, [Option<f64>; 2]> =
            params.iter().filter_map(|p| p.interval.map(|i| (p.name.as_str(), i))).collect();
        m.insert("t_interval".into(), serde_json::json!(ivs));
    }
    fit_json
}

/// The coefficient-file entry and the report of a solved field.
pub(crate) fn convert(
    data: &FieldData,
    solved: &Solved,
    grid_points: usize,
    sigma_mode: SigmaMode,
    opts: &CouplingFitOptions,
) -> FieldFit {
    let rep = &solved.report;
    let phys = Physical::new(&solved.problem, rep);
    let mut warnings = Vec::new();
    let params = param_reports(data.field, &phys, rep, sigma_mode, &mut warnings);
    let (covariance, correlations) = physical_covariance(&phys, rep, opts, &mut warnings);
    fit_warnings(data, solved, sigma_mode, &mut warnings);
    let stats = fit_stats(data, solved, grid_points, sigma_mode);
    let fit = Some(fit_json(&stats, &warnings, &params));
    let params_map = params.iter().map(|p| (p.name.clone(), p.value)).collect();
    let stderr_map = params.iter().map(|p| (p.name.clone(), p.stderr)).collect();
    let field_out = coeffs::FieldEntry { params: params_map, stderr: Some(stderr_map), covariance, fit };
    let field = data.field.column().to_string();
    FieldFit { field: field_out, report: FieldReport { field, params, correlations, warnings, stats } }
}
