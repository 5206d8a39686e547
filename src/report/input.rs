//! What report.html shows, borrowed from a [`Campaign`]: [`ReportInput`]
//! and its constructor.

use std::path::{Path, PathBuf};

use super::figures::PoseFrame;
use super::fit_text::render_report;
use super::stability_text::render_table;
use crate::campaign::Campaign;
use crate::craft::Craft;
use crate::fit::coupling_fit::{CouplingFitOptions, FieldReport, Skipped};
use crate::ingest::lab::LabSummary;
use crate::ingest::{Pose, Rig, Summary, Tracks};
use crate::pulses::MeasuredPulse;
use crate::pulses::PulseTable;
use crate::stability::headline::Headline;
use crate::stability::{Analysis, Drive, PlaneSlopes, Uncertainty};

/// A quantity that another stage may estimate (the lab tilt): rows
/// of (name, value with its unit) when estimated, `None` when not; the
/// report shows "not estimated" for `None`.
pub type Optional = Option<Vec<(String, String)>>;

/// Everything the report shows, borrowed from the main job ([`ReportInput::new`]).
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
    pub tracks: &'a Tracks,
    pub rig: Option<&'a Rig>,
    pub craft: &'a Craft,
    /// The poses' frame → the pulse table's (beam) frame, for the time series.
    pub pose_frame: PoseFrame,
    pub table: &'a PulseTable,
    /// The options the fits were made with (to rebuild their rows).
    pub fit_options: &'a CouplingFitOptions,
    pub fits: &'a [FieldReport],
    /// The lmfit-style text report of each fit, same order as `fits`.
    pub fit_texts: Vec<String>,
    pub skipped: &'a [Skipped],
    pub analysis: &'a Analysis,
    pub slopes: &'a PlaneSlopes,
    pub drive: &'a Drive,
    pub uncertainty: Option<&'a Uncertainty>,
    /// The verdict the data support, with its conditions (report.json's `headline`).
    pub headline: Option<&'a Headline>,
    /// The Table 1 text of `fitcoupling stability`.
    pub stability_text: String,
    /// LAB TILT (lab-frame issue): the gravity tilt of the lab frame when
    /// estimated. Fill from the typed result once it lands.
    pub lab_tilt: Optional,
}

impl<'a> ReportInput<'a> {
    /// The report of `c`, whose outputs are (to be) written into `out_dir`,
    /// made by `command_line` (as typed, for the record).
    pub fn new(c: &'a Campaign, out_dir: &Path, command_line: String) -> Self {
        let summary = &c.ingest.summary;
        ReportInput {
            tracks_path: c.experiment.paths.tracks.clone(),
            command_line,
            inputs: super::inputs(c).into_iter().map(|(k, p)| (k.to_string(), p.to_path_buf())).collect(),
            outputs: super::OUTPUTS.map(|n| (n.to_string(), out_dir.join(n))).to_vec(),
            summary,
            pulses: &c.ingest.pulses,
            poses: &c.ingest.poses,
            tracks: &c.experiment.tracks.tracks,
            rig: c.experiment.rig.as_ref(),
            craft: &c.experiment.craft,
            pose_frame: summary.lab.as_ref().map_or_else(PoseFrame::default, |l| {
                let f = l.beam_frame();
                PoseFrame { rotation: f.rotation, origin_m: f.origin_m }
            }),
            table: &c.table,
            fit_options: &c.fit_options,
            fits: &c.fits.reports,
            fit_texts: c.fits.reports.iter().map(render_report).collect(),
            skipped: &c.fits.skipped,
            analysis: &c.analysis,
            slopes: &c.stability.slopes,
            drive: &c.stability.drive,
            uncertainty: c.uncertainty.as_ref(),
            headline: Some(&c.headline),
            stability_text: render_table(&c.analysis, &c.stability.slopes, None, c.uncertainty.as_ref()),
            lab_tilt: summary.lab.as_ref().map(LabSummary::rows),
        }
    }
}
