//! The JSON documents: report.json of the main job (`fitcoupling-report/1`)
//! and the `--json` outputs of `fitcoupling fit` and `fitcoupling stability`.
//! Serde structs over the typed results; the quantities inside carry their
//! units in their names (`power_W`, `kappa_per_s`, `pulse_energy_J`, …).

use std::collections::BTreeMap;

use serde::Serialize;

use super::ReportInput;
use crate::coeffs::{CraftSection, LaserSection};
use crate::fit::coupling_fit::{FieldReport, Skipped};
use crate::fit::joint::JointSection;
use crate::ingest::checks::InputChecks;
use crate::lab::LabSummary;
use crate::stability::design::DesignMargins;
use crate::stability::headline::Headline;
use crate::stability::{Analysis, PlaneSlopes, Uncertainty};

/// report.json.
#[derive(Debug, Serialize)]
pub struct ReportJson<'a> {
    pub format: &'static str,
    pub tracks: String,
    pub inputs: BTreeMap<String, String>,
    pub outputs: BTreeMap<String, String>,
    pub ingest: IngestJson,
    pub fits: &'a [FieldReport],
    /// The verdict the data support, with its conditions (or `undetermined`).
    pub headline: Option<&'a Headline>,
    pub stability: &'a Analysis,
    pub uncertainty: Option<&'a Uncertainty>,
    /// What it would take to ride the beam (`docs/design.md`).
    pub design: Option<&'a DesignMargins>,
    /// The joint plane fit (the default estimator); absent with `--estimator per-field`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub joint: Option<JointSection>,
}

/// report.json's `ingest`: counts of the campaign's data.
#[derive(Debug, Serialize)]
pub struct IngestJson {
    pub flights: usize,
    pub frames: usize,
    pub observations: usize,
    pub poses: usize,
    pub poses_rejected: usize,
    pub pulses_kept: usize,
    pub pulses_excluded: usize,
    /// Gravity, lab tilt, beam axis, campaign alignment and their warnings.
    pub lab: Option<LabSummary>,
    pub lab_warnings: Vec<String>,
    /// The consistency checks between the inputs: each check's statistic.
    pub checks: InputChecks,
    /// The doubts they found.
    pub check_warnings: Vec<String>,
}

/// report.json of the main job's results.
pub fn report<'a>(inp: &ReportInput<'a>) -> ReportJson<'a> {
    let s = inp.summary;
    ReportJson {
        format: "fitcoupling-report/1",
        tracks: inp.tracks_path.display().to_string(),
        inputs: super::input_map(inp),
        outputs: inp.outputs.iter().map(|(k, p)| (k.clone(), p.display().to_string())).collect(),
        ingest: IngestJson {
            flights: s.flights.len(),
            frames: s.frames,
            observations: s.observations,
            poses: s.poses,
            poses_rejected: s.poses_rejected,
            pulses_kept: s.pulses_kept,
            pulses_excluded: s.pulses_excluded,
            lab: s.lab.clone(),
            lab_warnings: s.lab.as_ref().map(LabSummary::warnings).unwrap_or_default(),
            checks: s.checks.clone(),
            check_warnings: s.checks.warnings(),
        },
        fits: inp.fits,
        headline: inp.headline,
        stability: inp.analysis,
        uncertainty: inp.uncertainty,
        design: inp.design,
        joint: inp.joint.clone(),
    }
}

/// `fitcoupling fit --json`: the fits of a pulse table and the file written.
#[derive(Debug, Serialize)]
pub struct FitJson<'a> {
    pub input: String,
    pub output: String,
    pub fields: &'a [FieldReport],
    pub skipped: &'a [Skipped],
    pub craft: &'a Option<CraftSection>,
    pub laser: &'a Option<LaserSection>,
    pub notes: &'a [String],
}

/// `fitcoupling stability --json`: the analysis, the slopes, the phase φ
/// (Eq. 11) when asked for, and the uncertainty when there is a covariance.
#[derive(Debug, Serialize)]
pub struct StabilityJson<'a> {
    #[serde(flatten)]
    pub analysis: &'a Analysis,
    pub slopes: PlaneSlopes,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phase_eq11_rad: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub uncertainty: Option<&'a Uncertainty>,
}
