//! A campaign as its reports see it: [`Campaign::report_input`] borrows the
//! results into a [`ReportInput`], which [`crate::report`] renders as
//! report.md ([`crate::report::markdown`]), report.json
//! ([`crate::report::json`]) and report.html ([`crate::report::render`]).

use std::path::Path;

use super::Campaign;
use crate::fit::joint::VerticalTilt;
use crate::lab::LabSummary;
use crate::report::figures::PoseFrame;
use crate::report::{OUTPUTS, ReportInput};

impl Campaign {
    /// The reports' view of this campaign, whose outputs are (to be) written
    /// into `out_dir` by `command_line` (as typed, for the record; may be empty).
    pub fn report_input(&self, out_dir: &Path, command_line: String) -> ReportInput<'_> {
        let summary = &self.ingest.summary;
        let p = &self.experiment.paths;
        // A campaign folder is listed by its trial files (the report hashes each input).
        let mut inputs: Vec<(String, std::path::PathBuf)> = if p.trials.is_empty() {
            vec![("tracks".to_string(), p.tracks.clone())]
        } else {
            p.trials.iter().map(|t| ("trial".to_string(), t.clone())).collect()
        };
        inputs.push(("craft".to_string(), p.craft.clone()));
        inputs.extend(p.dlt.iter().map(|d| ("dlt".to_string(), d.clone())));
        inputs.extend(p.laser.iter().map(|l| ("laser".to_string(), l.clone())));
        ReportInput {
            tracks_path: p.tracks.clone(),
            command_line,
            inputs,
            outputs: OUTPUTS.map(|n| (n.to_string(), out_dir.join(n))).to_vec(),
            summary,
            pulses: &self.ingest.pulses,
            poses: &self.ingest.poses,
            residuals: &self.residuals,
            rig: self.experiment.rig.as_ref(),
            craft: &self.experiment.craft,
            pose_frame: summary.lab.as_ref().map_or_else(PoseFrame::default, |l| {
                let f = l.beam_frame();
                PoseFrame { rotation: f.rotation, origin_m: f.origin_m }
            }),
            field_data: &self.fits.data,
            fits: &self.fits.reports,
            skipped: &self.fits.skipped,
            analysis: &self.analysis,
            slopes: &self.stability.slopes,
            drive: &self.stability.drive,
            uncertainty: self.uncertainty.as_ref(),
            headline: Some(&self.headline),
            design: Some(&self.design),
            lab_tilt: summary.lab.as_ref().map(LabSummary::rows),
            joint: self.fits.joint.as_ref().map(|j| {
                j.section(summary.lab.as_ref().map(|l| VerticalTilt {
                    tilt_rad: l.tilt.tilt_xy_rad,
                    tilt_sd_rad: l.tilt.tilt_xy_sd_rad(),
                    given: l.gravity_given,
                }))
            }),
            flight_labels: &self.experiment.flight_labels,
        }
    }
}
