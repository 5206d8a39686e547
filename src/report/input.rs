//! What the reports show, borrowed from the main job's results:
//! [`ReportInput`] (`campaign::Campaign::report_input` makes one).

use std::collections::BTreeMap;
use std::path::PathBuf;

use super::figures::PoseFrame;
use crate::camera::Rig;
use crate::craft::Craft;
use crate::fit::coupling_fit::{FieldData, FieldReport, Skipped};
use crate::fit::joint::JointSection;
use crate::ingest::Summary;
use crate::pose::Pose;
use crate::pulses::MeasuredPulse;
use crate::stability::design::DesignMargins;
use crate::stability::headline::Headline;
use crate::stability::{Analysis, Drive, PlaneSlopes, Uncertainty};

/// A quantity that another stage may estimate (the lab tilt): rows
/// of (name, value with its unit) when estimated, `None` when not; the
/// report shows "not estimated" for `None`.
pub type Optional = Option<Vec<(String, String)>>;

/// Everything the reports show, borrowed from the main job.
pub struct ReportInput<'a> {
    /// The tracks path, as given.
    pub tracks_path: PathBuf,
    /// The command line, as typed (arguments joined with spaces, quoted where needed).
    pub command_line: String,
    /// (role, path) of each input file: tracks, craft, dlt, laser.
    pub inputs: Vec<(String, PathBuf)>,
    /// (name, path) of each output file.
    pub outputs: Vec<(String, PathBuf)>,
    pub summary: &'a Summary,
    pub pulses: &'a [MeasuredPulse],
    pub poses: &'a [Pose],
    /// The residuals of the observed markers ([`crate::ingest::residuals::marker_residuals`],
    /// or gathered flight by flight with [`crate::ingest::residuals::MarkerResiduals::add`]).
    pub residuals: &'a crate::ingest::residuals::MarkerResiduals,
    pub rig: Option<&'a Rig>,
    pub craft: &'a Craft,
    /// The poses' frame → the pulse table's (beam) frame, for the time series.
    pub pose_frame: PoseFrame,
    /// The rows each field was fitted to ([`crate::fit::coupling_fit::TableFit::data`]).
    pub field_data: &'a [FieldData],
    pub fits: &'a [FieldReport],
    pub skipped: &'a [Skipped],
    pub analysis: &'a Analysis,
    pub slopes: &'a PlaneSlopes,
    pub drive: &'a Drive,
    pub uncertainty: Option<&'a Uncertainty>,
    /// The verdict the data support, with its conditions (report.json's `headline`).
    pub headline: Option<&'a Headline>,
    /// The design margins of the point estimate (report.json's `design`).
    pub design: Option<&'a DesignMargins>,
    /// LAB TILT (lab-frame issue): the gravity tilt of the lab frame when
    /// estimated. Fill from the typed result once it lands.
    pub lab_tilt: Optional,
    /// The joint plane fit (the default estimator), with the vertical
    /// estimate of the tilt beside its frame; `None`: the section is left out.
    pub joint: Option<JointSection>,
    /// Flight number → label (a campaign folder's trial names); empty: flights go by number.
    pub flight_labels: &'a BTreeMap<u32, String>,
}

impl ReportInput<'_> {
    /// What the report calls flight `f`: its label, else its number.
    pub fn flight_name(&self, f: u32) -> String {
        self.flight_labels.get(&f).cloned().unwrap_or_else(|| f.to_string())
    }
}
