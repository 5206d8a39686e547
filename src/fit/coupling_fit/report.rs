//! What a coupling fit reports: per parameter (SI and the paper's units,
//! intervals, bounds), per field (correlations, warnings, fit statistics),
//! and per table (the coefficient-file sections, the skipped fields).

use std::collections::BTreeMap;

use serde::Serialize;

use super::data::FieldData;
use crate::coeffs::{AxialSection, CoefficientFile, CraftSection, FieldEntry, LaserSection, PlaneSection, XySection};
use crate::fit::models::ModelKind;
use crate::fit::scatter::ScatterReport;
use crate::fit::{SigmaMode, Termination};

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
    pub field: FieldEntry,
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
    /// The rows each field was fitted to (filtered, one per per-field fit, in
    /// field order): what the report draws the data, residuals and Q–Q of.
    /// The joint fit's plane fields keep their per-field rows.
    pub data: Vec<FieldData>,
    pub skipped: Vec<Skipped>,
    /// The joint fit of the plane fields, when it made `plane`.
    pub joint: Option<crate::fit::joint::JointFit>,
}

impl TableFit {
    /// The rows field `field` (a coefficient column name) was fitted to.
    pub fn data_of(&self, field: &str) -> Option<&FieldData> {
        super::data::rows_of(&self.data, field)
    }

    /// The `fitcoupling-coefficients/1` file of these fits.
    pub fn coefficient_file(&self, craft: Option<CraftSection>, laser: Option<LaserSection>) -> CoefficientFile {
        CoefficientFile {
            craft,
            laser,
            plane: self.plane.clone(),
            xy: self.xy.clone(),
            axial: self.axial.clone(),
            joint_covariance: self.joint.as_ref().map(|j| {
                let (params, matrix) = j.physical_covariance();
                crate::coeffs::Covariance { params, matrix }
            }),
            ..CoefficientFile::new()
        }
    }
}
