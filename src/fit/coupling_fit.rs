//! Fitting the paper's coupling fields, Eqs. (18), (21) and the axial model,
//! to a pulse table: start values by variable projection, Levenberg–Marquardt
//! refinement, an active set that keeps every u = 1/σ² ≥ 0, and the
//! conversion of the scaled fit back to SI `b`'s and σ's with their errors.
//!
//! * [`fit_field`]: one coefficient column (`c_m_s`, `c_L_x`, …) → a
//!   [`crate::coeffs::Field`] and a [`FieldReport`];
//! * [`fit_table`]: a model (or all three) → coefficient-file sections and
//!   reports ([`TableFit::coefficient_file`]).
//!
//! **Widths.** The fit works with w_j = (s_j/σ_j)² (see
//! [`crate::fit::models`]). When LM drives a w below zero, that width is
//! fixed at w = 0 (undamped) and the fit is repeated without it; a fixed
//! width is released again if the χ² gradient at w = 0 points into w > 0.
//! A fitted width is reported as σ = s/√w with the standard error by linear
//! propagation, σ_err = σ·w_err/(2w), and an interval mapped from the w
//! interval (exact under the monotone map; an upper end of `null` is ∞).
//! An undamped width is reported as σ = `null`, stderr `null`, the warning
//! "unbounded (undamped)", and, when the w column of the Jacobian at w = 0
//! determines it, the one-sided lower bound σ ≥ s/√(t_cl·w_err).
//!
//! **Weights.** With a `<field>_err` column the weights are 1/err and, in
//! [`SigmaChoice::Auto`], the errors are taken as absolute 1σ (scipy
//! `absolute_sigma=True`); without one the fit is unweighted and the
//! covariance is scaled by the reduced χ².
//!
//! **Intrinsic scatter** ([`crate::fit::scatter`], on by default with
//! absolute errors): a pulse-to-pulse variance τ² is added to every point's
//! measurement variance, estimated (Paule–Mandel) so that χ² = n − p, and the
//! fit is repeated at those weights until τ settles. Where the measurement
//! covariance alone explains the residuals, τ̂ = 0 and the fit is exactly the
//! measurement-only one. `scatter: false` is that older estimator.

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use serde::Serialize;
use statrs::distribution::{ChiSquared, ContinuousCDF, StudentsT};

use crate::coeffs::{
    AxialSection, CoefficientFile, Covariance, CraftSection, Field, LaserSection, PlaneSection, XySection,
};
use crate::fit::lm;
use crate::fit::models::{Design, LorentzProblem, ModelError, ModelKind};
use crate::fit::scatter::{self, ScatterReport};
use crate::fit::varpro::{WidthGrid, grid_start};
use crate::fit::whiten::{Whitening, WhiteningError};
use crate::fit::{FitError, FitOptions, FitReport, Problem, SigmaMode, Termination};
use crate::pulses::{CORR_PREV_SUFFIX, ERR_SUFFIX, PulseTable, PulseTableError};
use crate::units;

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

/// Options of a coupling fit.
#[derive(Debug, Clone)]
pub struct CouplingFitOptions {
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

/// Why a coupling fit could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CouplingFitError {
    #[error(transparent)]
    Table(#[from] PulseTableError),
    #[error("{source_name}: the pulse table has no rows")]
    Empty { source_name: String },
    #[error("{field:?} is not a fitted coupling coefficient; expected one of {expected}")]
    UnknownField { field: String, expected: String },
    #[error(
        "{source_name}: {field}: {n_points} usable rows ({n_excluded} excluded for non-finite values) for {n_params} parameters; need more rows than parameters"
    )]
    TooFewPoints { source_name: String, field: String, n_points: usize, n_excluded: usize, n_params: usize },
    #[error("{source_name}: {field}: --sigma-mode absolute needs the column {column:?}")]
    NeedsErrColumn { source_name: String, field: String, column: String },
    #[error("{source_name}: {field}: {source}")]
    Model { source_name: String, field: String, source: ModelError },
    #[error("{source_name}: {field}: {source}")]
    Fit { source_name: String, field: String, source: FitError },
    #[error("{source_name}: nothing to fit: {reasons}")]
    NothingToFit { source_name: String, reasons: String },
    #[error("{source_name}: row {row}: {column} = {value}; expected {expected}")]
    BadValue { source_name: String, row: usize, column: String, value: f64, expected: &'static str },
    #[error(
        "{source_name}: rows {first} and {second} are both flight {flight}, pulse {pulse}; {column} needs each pulse once"
    )]
    DuplicatePulse { source_name: String, first: usize, second: usize, flight: i64, pulse: i64, column: String },
    #[error("{source_name}: {column}: flight {flight}, pulse {pulse} (row {row}): {source}")]
    Correlation {
        source_name: String,
        column: String,
        row: usize,
        flight: i64,
        pulse: i64,
        source: crate::fit::whiten::WhiteningError,
    },
}

/// Rows left out of a field fit.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Exclusions {
    /// Rows with a non-finite value (or a non-positive `_err`) in a used column.
    pub n_excluded: usize,
    /// Non-finite (or non-positive `_err`) values per used column.
    pub by_column: BTreeMap<String, usize>,
    /// Used geometry columns that are constant over the kept rows.
    pub constant_columns: Vec<String>,
}

/// A field's rows, filtered, ready to fit.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldData {
    pub field: String,
    pub source_name: String,
    pub design: Design,
    pub exclusions: Exclusions,
}

/// Whether a parameter was fitted or sits at the undamped bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ParamStatus {
    Fitted,
    /// A width at u = 1/σ² = 0.
    Undamped,
}

/// A value in the paper's units.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PaperValue {
    pub value: Option<f64>,
    pub stderr: Option<f64>,
    pub unit: &'static str,
}

/// One parameter of a field, SI.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParamReport {
    pub name: String,
    pub value: Option<f64>,
    pub stderr: Option<f64>,
    pub unit: &'static str,
    pub status: ParamStatus,
    /// Student-t interval at the confidence level; `None` ends are ±∞.
    pub interval: Option<[Option<f64>; 2]>,
    /// Profile-likelihood interval, when requested.
    pub profile_interval: Option<[Option<f64>; 2]>,
    /// For an undamped width: σ ≥ this at the confidence level (one-sided).
    pub lower_bound: Option<f64>,
    pub paper: PaperValue,
}

/// A correlation between two parameters.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Correlation {
    pub a: String,
    pub b: String,
    pub value: f64,
}

/// Fit statistics, as written to the coefficient file's `fit` object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FitStats {
    pub model: ModelKind,
    pub n_points: usize,
    pub n_excluded: usize,
    pub excluded_by_column: BTreeMap<String, usize>,
    pub dof: usize,
    pub chi2: f64,
    pub reduced_chi2: f64,
    pub aic: f64,
    pub bic: f64,
    pub termination: Termination,
    /// Residual evaluations over all LM runs.
    pub evaluations: usize,
    /// LM runs (the active set on the widths may refit).
    pub lm_runs: usize,
    pub grid_points: usize,
    pub rank: usize,
    pub condition_number: f64,
    pub sigma_mode: SigmaMode,
    pub confidence_level: f64,
    /// Neighbouring-pulse error correlations used (generalised least
    /// squares, from `<field>_corr_prev`); 0 for independent pulses.
    pub correlated_pairs: usize,
    /// The point variances include the geometry errors (effective variance).
    pub errors_in_variables: bool,
    /// The estimated pulse-to-pulse scatter; `None` when not estimated
    /// (measurement-only mode, or no absolute errors).
    pub scatter: Option<ScatterReport>,
}

/// Everything reported about one field, in the spirit of lmfit's `fit_report`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FieldReport {
    pub field: String,
    pub params: Vec<ParamReport>,
    /// |ρ| above the listing threshold, largest first.
    pub correlations: Vec<Correlation>,
    pub warnings: Vec<String>,
    pub stats: FitStats,
}

impl FieldReport {
    /// A parameter by name.
    pub fn param(&self, name: &str) -> Option<&ParamReport> {
        self.params.iter().find(|p| p.name == name)
    }
}

/// A fitted field: the coefficient-file entry and its report.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldFit {
    pub field: Field,
    pub report: FieldReport,
}

/// A field that `Selection::All` did not fit, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Skipped {
    pub field: String,
    pub reason: String,
}

/// The fits of a pulse table.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TableFit {
    pub plane: Option<PlaneSection>,
    pub xy: Option<XySection>,
    pub axial: Option<AxialSection>,
    pub reports: Vec<FieldReport>,
    pub skipped: Vec<Skipped>,
}

impl TableFit {
    /// The `fitcoupling-coefficients/1` file of these fits.
    pub fn coefficient_file(&self, craft: Option<CraftSection>, laser: Option<LaserSection>) -> CoefficientFile {
        CoefficientFile {
            craft,
            laser,
            plane: self.plane.clone(),
            xy: self.xy.clone(),
            axial: self.axial.clone(),
            ..CoefficientFile::new()
        }
    }
}

fn all_fields() -> String {
    ModelKind::ALL.iter().flat_map(|m| m.fields().iter().copied()).collect::<Vec<_>>().join(", ")
}

/// The filtered rows of one coefficient column and its model's geometry.
///
/// The axial model's |r| is hypot(r_s_m, r_k_m), or hypot(r_x_m, r_y_m) when
/// the table has no r_s_m/r_k_m.
pub fn field_data(table: &PulseTable, field: &str, opts: &CouplingFitOptions) -> Result<FieldData, CouplingFitError> {
    let sigma = opts.sigma;
    let source_name = table.source().to_string();
    let kind = ModelKind::of_field(field)
        .ok_or_else(|| CouplingFitError::UnknownField { field: field.to_string(), expected: all_fields() })?;
    if table.n_rows() == 0 {
        return Err(CouplingFitError::Empty { source_name });
    }
    let needed = format!("the {} fit of {field}", kind.name());
    let mut geometry: Vec<(&str, &[f64])> = Vec::new();
    let axial_r: Option<[&str; 2]> = match kind {
        ModelKind::Axial => {
            geometry.push(("theta_rad", table.column("theta_rad", &needed)?));
            let pair = if table.has("r_s_m") || !(table.has("r_x_m") && table.has("r_y_m")) {
                ["r_s_m", "r_k_m"]
            } else {
                ["r_x_m", "r_y_m"]
            };
            for c in pair {
                geometry.push((c, table.column(c, &needed)?));
            }
            Some(pair)
        }
        _ => {
            for c in kind.geometry_columns() {
                geometry.push((c, table.column(c, &needed)?));
            }
            None
        }
    };
    let y = table.column(field, &needed)?;
    let err_name = format!("{field}{ERR_SUFFIX}");
    let err = table.get(&err_name);
    if sigma == SigmaChoice::Absolute && err.is_none() {
        return Err(CouplingFitError::NeedsErrColumn { source_name, field: field.into(), column: err_name });
    }
    let n = table.n_rows();
    let mut ex = Exclusions::default();
    let mut keep = vec![true; n];
    let mut mark = |name: &str, bad: &dyn Fn(f64) -> bool, v: &[f64], keep: &mut [bool]| {
        let mut count = 0;
        for (i, x) in v.iter().enumerate() {
            if bad(*x) {
                count += 1;
                keep[i] = false;
            }
        }
        if count > 0 {
            ex.by_column.insert(name.to_string(), count);
        }
    };
    let nonfinite = |x: f64| !x.is_finite();
    for (name, v) in &geometry {
        mark(name, &nonfinite, v, &mut keep);
    }
    mark(field, &nonfinite, y, &mut keep);
    if let Some(e) = err {
        mark(&err_name, &|x: f64| !(x.is_finite() && x > 0.0), e, &mut keep);
    }
    // Geometry uncertainties, used only when every geometry column has one.
    let geometry_err: Option<Vec<(String, &[f64])>> = (opts.errors_in_variables && err.is_some())
        .then(|| {
            geometry
                .iter()
                .map(|(name, _)| {
                    let e = format!("{name}{ERR_SUFFIX}");
                    table.get(&e).map(|v| (e, v))
                })
                .collect()
        })
        .flatten();
    if let Some(ge) = &geometry_err {
        for (name, v) in ge {
            mark(name, &|x: f64| !(x.is_finite() && x >= 0.0), v, &mut keep);
        }
    }
    let corr_name = format!("{field}{CORR_PREV_SUFFIX}");
    let corr = table.get(&corr_name).filter(|_| opts.pulse_correlations);
    if let Some(c) = corr {
        mark(&corr_name, &nonfinite, c, &mut keep);
    }
    ex.n_excluded = keep.iter().filter(|k| !**k).count();
    let pick = |v: &[f64]| -> Vec<f64> { v.iter().zip(&keep).filter(|(_, k)| **k).map(|(x, _)| *x).collect() };
    let cols: Vec<Vec<f64>> = geometry.iter().map(|(_, v)| pick(v)).collect();
    for ((name, _), c) in geometry.iter().zip(&cols) {
        if c.len() > 1 && c.iter().all(|x| *x == c[0]) {
            ex.constant_columns.push(name.to_string());
        }
    }
    let x_err = geometry_err.map(|ge| {
        let e: Vec<Vec<f64>> = ge.iter().map(|(_, v)| pick(v)).collect();
        match axial_r {
            // σ_|r| = √((r_s·σ_s)² + (r_k·σ_k)²)/|r| (and √(σ_s² + σ_k²)/√2 at r = 0).
            Some(_) => {
                let r: Vec<f64> = (0..e[1].len())
                    .map(|i| {
                        let (a, b) = (cols[1][i], cols[2][i]);
                        let h = a.hypot(b);
                        if h > 0.0 {
                            (a * e[1][i]).hypot(b * e[2][i]) / h
                        } else {
                            e[1][i].hypot(e[2][i]) / 2f64.sqrt()
                        }
                    })
                    .collect();
                vec![e[0].clone(), r]
            }
            None => e,
        }
    });
    let coords = match axial_r {
        Some(_) => vec![cols[0].clone(), cols[1].iter().zip(&cols[2]).map(|(a, b)| a.hypot(*b)).collect()],
        None => cols,
    };
    let mut design = Design::new(kind, coords, pick(y), err.map(pick));
    if let Some(xe) = x_err {
        design = design.with_x_err(xe);
    }
    if let Some(c) = corr {
        design = design.with_links(pulse_links(table, &corr_name, c, &keep)?);
    }
    Ok(FieldData { field: field.to_string(), source_name, design, exclusions: ex })
}

/// The (kept row, kept row of the previous pulse, ρ) links of a
/// `<field>_corr_prev` column: the row of (flight, pulse − 1), when kept, is
/// the predecessor. Without a `flight` column every row is one flight.
/// Rows are reported 1-based, as in the file.
fn pulse_links(
    table: &PulseTable,
    corr_name: &str,
    corr: &[f64],
    keep: &[bool],
) -> Result<Vec<(usize, usize, f64)>, CouplingFitError> {
    let source_name = table.source().to_string();
    let pulse = table.column("pulse", &format!("the pulse correlations in {corr_name}"))?;
    let flight = table.get("flight");
    let kept_rows: Vec<usize> = (0..keep.len()).filter(|&i| keep[i]).collect();
    let integer = |row: usize, column: &str, v: f64| -> Result<i64, CouplingFitError> {
        if v.is_finite() && v.fract() == 0.0 && v.abs() < 9.0e15 {
            Ok(v as i64)
        } else {
            Err(CouplingFitError::BadValue {
                source_name: source_name.clone(),
                row: row + 1,
                column: column.to_string(),
                value: v,
                expected: "an integer (rows with correlations are matched by flight and pulse)",
            })
        }
    };
    let mut keys = Vec::with_capacity(kept_rows.len());
    let mut index = std::collections::HashMap::with_capacity(kept_rows.len());
    for (k, &row) in kept_rows.iter().enumerate() {
        let f = match flight {
            Some(f) => integer(row, "flight", f[row])?,
            None => 0,
        };
        let key = (f, integer(row, "pulse", pulse[row])?);
        if let Some(&other) = index.get(&key) {
            return Err(CouplingFitError::DuplicatePulse {
                source_name,
                first: kept_rows[other] + 1,
                second: row + 1,
                flight: key.0,
                pulse: key.1,
                column: corr_name.to_string(),
            });
        }
        index.insert(key, k);
        keys.push(key);
    }
    let mut links = Vec::new();
    for (k, &row) in kept_rows.iter().enumerate() {
        let rho = corr[row];
        if rho.abs() >= 1.0 {
            return Err(CouplingFitError::BadValue {
                source_name,
                row: row + 1,
                column: corr_name.to_string(),
                value: rho,
                expected: "a correlation between −1 and 1 (exclusive)",
            });
        }
        let (f, p) = keys[k];
        if rho != 0.0
            && let Some(&prev) = index.get(&(f, p - 1))
        {
            links.push((k, prev, rho));
        }
    }
    // Check here, where rows, flights and pulses can be named.
    if let Err(source) = Whitening::new(kept_rows.len(), &links) {
        let k = match &source {
            WhiteningError::NotPositiveDefinite { index, .. } => *index,
            _ => 0,
        };
        return Err(CouplingFitError::Correlation {
            source_name,
            column: corr_name.to_string(),
            row: kept_rows.get(k).map_or(0, |r| r + 1),
            flight: keys.get(k).map_or(0, |x| x.0),
            pulse: keys.get(k).map_or(0, |x| x.1),
            source,
        });
    }
    Ok(links)
}

/// Fit one coefficient column of a pulse table.
pub fn fit_field(table: &PulseTable, field: &str, opts: &CouplingFitOptions) -> Result<FieldFit, CouplingFitError> {
    fit_data(&field_data(table, field, opts)?, opts)
}

/// The result of the LM runs with the active set on the widths.
struct Solved {
    problem: LorentzProblem,
    report: FitReport,
    evaluations: usize,
    runs: usize,
    /// The point variances include the geometry errors (effective variance).
    errors_in_variables: bool,
    scatter: Option<ScatterReport>,
    /// Why τ could not be estimated, when it was asked for.
    scatter_failure: Option<String>,
}

impl Solved {
    /// `next`, a refit of this fit's problem with other weights, with the
    /// evaluations and runs of both and this fit's errors-in-variables flag.
    fn refit(self, next: Solved) -> Solved {
        Solved {
            evaluations: self.evaluations + next.evaluations,
            runs: self.runs + next.runs,
            errors_in_variables: self.errors_in_variables,
            ..next
        }
    }
}

/// Half the χ² gradient, J_wᵀ·r_w (weighted and whitened), of the problem with all widths free.
fn chi2_half_gradient(p: &LorentzProblem, beta: &[f64], w: &[f64]) -> (DVector<f64>, DMatrix<f64>, DVector<f64>) {
    let full = p.all_free();
    let x = DVector::from_vec(full.pack(beta, w));
    let weighted = lm::Weighted::new(&full, x.len());
    let (r, jac) = (weighted.residuals(&x), weighted.jacobian(&x));
    (jac.transpose() * &r, jac, r)
}

fn solve(base: &LorentzProblem, opts: &CouplingFitOptions, fit_opts: &FitOptions) -> Result<(Solved, usize), FitError> {
    let start = grid_start(base, &opts.grid);
    let mut prob = base.clone();
    let k = prob.n_linear();
    let jn = prob.n_widths();
    // Linear (Eq. 17): every width fixed at w = 0 and never released.
    let mut released = vec![opts.linear; jn];
    let mut start_w = start.w.clone();
    if opts.linear {
        for (j, w) in start_w.iter_mut().enumerate() {
            prob = prob.with_fixed(j, Some(0.0));
            *w = 0.0;
        }
    }
    let mut p0 = prob.pack(&start.beta, &start_w);
    let (mut evaluations, mut runs) = (0, 0);
    let report = loop {
        let rep = lm::fit(&prob, &p0, fit_opts)?;
        runs += 1;
        evaluations += rep.evaluations;
        let beta = rep.params[..k].to_vec();
        let mut w = prob.widths_of(&rep.params);
        let neg: Vec<usize> = prob.free_widths().into_iter().filter(|&j| w[j] < 0.0).collect();
        if !neg.is_empty() && runs <= 3 * jn + 1 {
            for &j in &neg {
                w[j] = 0.0;
                prob = prob.with_fixed(j, Some(0.0));
            }
            p0 = prob.pack(&beta, &w);
            continue;
        }
        // Release a width fixed at 0 whose χ² gradient points into w > 0.
        let fixed: Vec<usize> = (0..jn).filter(|&j| prob.fixed()[j].is_some() && !released[j]).collect();
        if !fixed.is_empty() && runs <= 3 * jn + 1 {
            let (g, jac, r) = chi2_half_gradient(&prob, &beta, &w);
            let rn = r.norm().max(f64::MIN_POSITIVE);
            let mut any = false;
            for j in fixed {
                let col = jac.column(k + j).norm();
                if col > 0.0 && g[k + j] < -1e-6 * rn * col {
                    prob = prob.with_fixed(j, None);
                    released[j] = true;
                    w[j] = 1e-2;
                    any = true;
                }
            }
            if any {
                p0 = prob.pack(&beta, &w);
                continue;
            }
        }
        break rep;
    };
    let solved = Solved {
        problem: prob,
        report,
        evaluations,
        runs,
        errors_in_variables: false,
        scatter: None,
        scatter_failure: None,
    };
    Ok((solved, start.grid_points))
}

fn t_quantile(dof: usize, level: f64) -> Option<f64> {
    let t = StudentsT::new(0.0, 1.0, dof as f64).ok()?;
    let q = t.inverse_cdf(level);
    q.is_finite().then_some(q)
}

/// Paper's unit of a parameter of `field`, and the SI → paper factor.
fn paper_unit(field: &str, name: &str) -> (&'static str, f64) {
    let angular = field.starts_with("c_L");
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
fn si_unit(field: &str, name: &str) -> &'static str {
    let angular = field.starts_with("c_L");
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

/// Covariance of the weighted Jacobian `jac` by SVD with scipy's cutoff.
fn covariance_of(jac: &DMatrix<f64>, scale: f64) -> Option<DMatrix<f64>> {
    let svd = jac.clone().svd(false, true);
    let vt = svd.v_t?;
    let smax = svd.singular_values.max();
    let tol = f64::EPSILON * jac.nrows().max(jac.ncols()) as f64 * smax;
    let p = jac.ncols();
    let mut c = DMatrix::zeros(p, p);
    for (i, s) in svd.singular_values.iter().enumerate() {
        if *s > tol {
            let v = vt.row(i).transpose();
            c += (&v * v.transpose()) / (s * s);
        }
    }
    Some(c * scale)
}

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
    let field = data.field.as_str();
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
    // the engine may compress them (see `lm`, "Compressed problem").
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

fn convert(
    data: &FieldData,
    solved: &Solved,
    grid_points: usize,
    sigma_mode: SigmaMode,
    opts: &CouplingFitOptions,
) -> FieldFit {
    let field = data.field.as_str();
    let prob = &solved.problem;
    let rep = &solved.report;
    let kind = prob.kind();
    let names = kind.param_names();
    let k = prob.n_linear();
    let free = prob.free_widths();
    let beta = &rep.params[..k];
    let w_all = prob.widths_of(&rep.params);
    let cl = rep.confidence_level;
    let mut warnings = Vec::new();

    // Internal parameter index → (physical name, value, d(phys)/d(internal)).
    let mut phys: Vec<(String, f64, f64)> = Vec::new();
    for (c, b) in beta.iter().enumerate() {
        let f = prob.b_of(c, 1.0);
        phys.push((names[c].to_string(), b * f, f));
    }
    for &j in &free {
        let w = w_all[j];
        let sigma = prob.sigma_of(j, w).unwrap_or(f64::INFINITY);
        phys.push((names[k + j].to_string(), sigma, -sigma / (2.0 * w)));
    }
    // Parameters with a determined error (the engine marks the others NaN).
    let determined: Vec<usize> = (0..phys.len())
        .filter(|&i| rep.stderr.get(i).copied().flatten().is_some_and(f64::is_finite))
        .filter(|&i| rep.covariance.get(i).is_some_and(|row| row.len() == phys.len()))
        .collect();
    // Undamped widths: one-sided lower bound from the w column at w = 0.
    let mut lower: BTreeMap<usize, Option<f64>> = BTreeMap::new();
    let undamped: Vec<usize> = (0..prob.n_widths()).filter(|j| !free.contains(j)).collect();
    if !undamped.is_empty() {
        let (_, jac, _) = chi2_half_gradient(prob, beta, &w_all);
        let scale = match sigma_mode {
            SigmaMode::Absolute => 1.0,
            SigmaMode::ScaleByReducedChi2 => rep.reduced_chi2,
        };
        let cov = covariance_of(&jac, scale);
        let tq = t_quantile(rep.dof, cl);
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
    }

    let mut params_rep = Vec::new();
    let mut params_map = BTreeMap::new();
    let mut stderr_map = BTreeMap::new();
    let map_interval = |idx: usize, iv: Option<(f64, f64)>| -> Option<[Option<f64>; 2]> {
        let (lo, hi) = iv?;
        if idx < k {
            let f = phys[idx].2;
            let (a, b) = (lo * f, hi * f);
            Some([Some(a.min(b)), Some(a.max(b))])
        } else {
            let j = free[idx - k];
            // σ decreases with w: [σ(hi), σ(lo)], σ(lo ≤ 0) = ∞.
            Some([prob.sigma_of(j, hi), prob.sigma_of(j, lo)])
        }
    };
    // Profile ends may be open (`None`: the profile never crossed the level).
    let map_ends = |idx: usize, (lo, hi): (Option<f64>, Option<f64>)| -> [Option<f64>; 2] {
        if idx < k {
            let f = phys[idx].2;
            [lo.map(|v| v * f), hi.map(|v| v * f)]
        } else {
            let j = free[idx - k];
            // w → +∞ is σ → 0; w ≤ 0 (or −∞) is σ = ∞.
            [
                Some(hi.map_or(0.0, |h| prob.sigma_of(j, h).unwrap_or(f64::INFINITY))),
                lo.and_then(|l| prob.sigma_of(j, l)),
            ]
        }
    };
    for (pos, name) in names.iter().enumerate() {
        let (unit_p, fac) = paper_unit(field, name);
        let unit = si_unit(field, name);
        let internal = if pos < k { Some(pos) } else { free.iter().position(|&j| j == pos - k).map(|c| k + c) };
        match internal {
            Some(idx) => {
                let (_, value, deriv) = &phys[idx];
                let se = rep.stderr.get(idx).copied().flatten().map(|s| s * deriv.abs()).filter(|s| s.is_finite());
                if se.is_none() {
                    warnings.push(format!("{name}: error undetermined"));
                }
                let interval = map_interval(idx, rep.t_interval.get(idx).copied().flatten());
                if idx >= k
                    && let Some([_, None]) = interval
                {
                    warnings
                        .push(format!("{name}: the {:.0}% interval reaches the undamped bound (σ → ∞)", 100.0 * cl));
                }
                let profile_interval =
                    rep.profile_interval.as_ref().and_then(|v| v.get(idx).copied()).map(|iv| map_ends(idx, iv));
                params_map.insert(name.to_string(), Some(*value));
                stderr_map.insert(name.to_string(), se);
                params_rep.push(ParamReport {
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
                let j = pos - k;
                let bound = lower.get(&j).copied().flatten();
                warnings.push(match bound {
                    Some(b) => format!(
                        "{name}: at the bound u = 1/σ² = 0: unbounded (undamped); σ ≥ {b:.4e} {unit} ({:.0}% one-sided)",
                        100.0 * cl
                    ),
                    None => format!("{name}: at the bound u = 1/σ² = 0: unbounded (undamped)"),
                });
                params_map.insert(name.to_string(), None);
                stderr_map.insert(name.to_string(), None);
                params_rep.push(ParamReport {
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

    // Physical covariance G·C·G and correlations, over the determined parameters.
    let mut covariance = None;
    let mut correlations = Vec::new();
    let m: Vec<Vec<f64>> = determined
        .iter()
        .map(|&a| determined.iter().map(|&b| phys[a].2 * rep.covariance[a][b] * phys[b].2).collect())
        .collect();
    if !determined.is_empty() && m.iter().flatten().all(|v| v.is_finite()) {
        let nd = determined.len();
        for a in 0..nd {
            for b in (a + 1)..nd {
                let den = (m[a][a] * m[b][b]).sqrt();
                if den > 0.0 {
                    let rho = m[a][b] / den;
                    let (na, nb) = (&phys[determined[a]].0, &phys[determined[b]].0);
                    if rho.abs() > opts.correlation_listed {
                        correlations.push(Correlation { a: na.clone(), b: nb.clone(), value: rho });
                    }
                    if rho.abs() > opts.correlation_warning {
                        warnings.push(format!("high correlation ρ({na}, {nb}) = {rho:.3}"));
                    }
                }
            }
        }
        covariance = Some(Covariance { params: determined.iter().map(|&i| phys[i].0.clone()).collect(), matrix: m });
    }
    correlations.sort_by(|x, y| y.value.abs().total_cmp(&x.value.abs()));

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
            if field.starts_with("c_L") { "N·m·s/J" } else { "N·s/J" },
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

    // Unweighted fits: χ² in SI, Σ (c − y)², not in the scaled units of the
    // engine (weighted fits already are Σ ((c − y)/σ)²).
    let (chi2, reduced_chi2, aic, bic) = if prob.weights().is_none() {
        let s2 = prob.y_scale * prob.y_scale;
        let shift = rep.n_points as f64 * s2.ln();
        (rep.chi2 * s2, rep.reduced_chi2 * s2, rep.aic + shift, rep.bic + shift)
    } else {
        (rep.chi2, rep.reduced_chi2, rep.aic, rep.bic)
    };
    let stats = FitStats {
        model: kind,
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
        confidence_level: cl,
        correlated_pairs: prob.whitening().map_or(0, |w| w.n_pairs()),
        errors_in_variables: solved.errors_in_variables,
        scatter: solved.scatter,
    };
    let mut fit_json = serde_json::to_value(&stats).unwrap_or(serde_json::Value::Null);
    if let serde_json::Value::Object(m) = &mut fit_json {
        m.insert("warnings".into(), serde_json::json!(warnings));
        let bounds: BTreeMap<&str, f64> =
            params_rep.iter().filter_map(|p| p.lower_bound.map(|b| (p.name.as_str(), b))).collect();
        if !bounds.is_empty() {
            m.insert("sigma_lower_bound".into(), serde_json::json!(bounds));
        }
        let ivs: BTreeMap<&str, [Option<f64>; 2]> =
            params_rep.iter().filter_map(|p| p.interval.map(|i| (p.name.as_str(), i))).collect();
        m.insert("t_interval".into(), serde_json::json!(ivs));
    }
    let field_out = Field { params: params_map, stderr: Some(stderr_map), covariance, fit: Some(fit_json) };
    FieldFit {
        field: field_out,
        report: FieldReport { field: field.to_string(), params: params_rep, correlations, warnings, stats },
    }
}

/// Fit a model (or all) to a pulse table.
pub fn fit_table(
    table: &PulseTable,
    selection: Selection,
    opts: &CouplingFitOptions,
) -> Result<TableFit, CouplingFitError> {
    if table.n_rows() == 0 {
        return Err(CouplingFitError::Empty { source_name: table.source().to_string() });
    }
    let mut out = TableFit::default();
    let models: Vec<ModelKind> = match selection {
        Selection::Model(m) => vec![m],
        Selection::All => ModelKind::ALL.to_vec(),
    };
    // Decide what to fit (in order), fit the fields in parallel (they are
    // independent; the results do not depend on the thread count), then
    // assemble in order. The first error in field order is returned.
    let mut todo: Vec<&'static str> = Vec::new();
    for m in models {
        for &field in m.fields() {
            if selection == Selection::All {
                let geometry_missing = match m {
                    ModelKind::Axial => {
                        !table.has("theta_rad")
                            || !((table.has("r_s_m") && table.has("r_k_m"))
                                || (table.has("r_x_m") && table.has("r_y_m")))
                    }
                    _ => m.geometry_columns().iter().any(|c| !table.has(c)),
                };
                let reason = if geometry_missing {
                    Some(format!("geometry columns of the {} model absent", m.name()))
                } else if !table.has(field) {
                    Some(format!("column {field} absent"))
                } else {
                    None
                };
                if let Some(reason) = reason {
                    out.skipped.push(Skipped { field: field.to_string(), reason });
                    continue;
                }
            }
            todo.push(field);
        }
    }
    let fits: Vec<Result<FieldFit, CouplingFitError>> =
        todo.par_iter().map(|field| fit_field(table, field, opts)).collect();
    let fits: Vec<FieldFit> = fits.into_iter().collect::<Result<_, _>>()?;
    for (field, f) in todo.into_iter().zip(fits) {
        let slot = Some(f.field);
        match field {
            "c_m_s" => out.plane.get_or_insert_with(Default::default).c_m_s = slot,
            "c_L_s" => out.plane.get_or_insert_with(Default::default).c_L_s = slot,
            "c_m_k" => out.plane.get_or_insert_with(Default::default).c_m_k = slot,
            "c_L_k" => out.plane.get_or_insert_with(Default::default).c_L_k = slot,
            "c_m_x" => out.xy.get_or_insert_with(Default::default).c_m_x = slot,
            "c_L_x" => out.xy.get_or_insert_with(Default::default).c_L_x = slot,
            "c_m_y" => out.xy.get_or_insert_with(Default::default).c_m_y = slot,
            "c_L_y" => out.xy.get_or_insert_with(Default::default).c_L_y = slot,
            _ => out.axial.get_or_insert_with(Default::default).c_m_z = slot,
        }
        out.reports.push(f.report);
    }
    if out.reports.is_empty() {
        let reasons = out.skipped.iter().map(|s| format!("{}: {}", s.field, s.reason)).collect::<Vec<_>>().join("; ");
        return Err(CouplingFitError::NothingToFit { source_name: table.source().to_string(), reasons });
    }
    Ok(out)
}
