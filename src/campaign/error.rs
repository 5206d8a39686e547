//! Why a campaign could not be run: one enum for the whole main job, each
//! variant naming the file (or the setting) and what was expected. A
//! variant that wraps a cause says where it happened and leaves the cause to
//! [`std::error::Error::source`] (print the chain, e.g. with `{:#}` of anyhow).

use std::path::PathBuf;

use crate::camera::lens::LensError;
use crate::coeffs::CoeffsError;
use crate::fit::coupling_fit::CouplingFitError;
use crate::ingest::{IngestError, Summary};
use crate::io::IoError;
use crate::io::foxglove::FoxgloveError;
use crate::io::json::JsonError;
use crate::io::lens_profiles::LensProfilesError;
use crate::io::sidecar::SidecarError;
use crate::io::table_file::TableReadError;
use crate::lab::LabError;
use crate::pulses::PulseTableError;
use crate::report::ReportError;
use crate::stability::design::DesignError;

/// Why [`super::run`] (or one of its steps) failed.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    /// The tracks or a sidecar (craft, DLT, laser, lab frame) could not be
    /// found, read or checked against the others.
    #[error(transparent)]
    Experiment(#[from] SidecarError),
    /// The lens profiles could not be read.
    #[error(transparent)]
    Cameras(#[from] LensProfilesError),
    /// A lens profile could not be applied to the tracks.
    #[error(transparent)]
    Undistort(#[from] LensError),
    /// A time base for the first row was given for tracks that carry their own times.
    #[error(
        "{tracks}: a time base for the first row is only for DLTdv/Argus xypts.csv tracks (tidy and MCAP tracks carry their own t_s)"
    )]
    TimeBaseNotDltdv { tracks: PathBuf },
    /// The time base of the first xypts.csv row is not a finite time.
    #[error("{tracks}: time base of the first row: expected a finite time in s, found {t0_s}")]
    BadTimeBase { tracks: PathBuf, t0_s: f64 },
    /// A lab-frame option (gravity, beam axis) is not valid.
    #[error(transparent)]
    Lab(#[from] LabError),
    /// Triangulation, poses or segments failed.
    #[error("{tracks}: ingest")]
    Ingest { tracks: PathBuf, source: IngestError },
    /// The ingest kept no pulse; the reasons, from its summary ([`no_pulse_reasons`]).
    #[error("{tracks}: no pulse could be measured: {}", reasons.join("; "))]
    NoPulses { tracks: PathBuf, reasons: Vec<String> },
    /// A consistency check of the ingest found `file` (the laser log, the
    /// craft file or the DLT) at odds with the other inputs.
    #[error("{file}")]
    InputCheck { file: PathBuf, source: IngestError },
    /// The time shift of the laser log cannot be applied.
    #[error("{tracks}: laser-log time shift {offset_s} s: {what}")]
    BadLaserOffset { tracks: PathBuf, offset_s: f64, what: &'static str },
    /// The ingest's pulse table is not a valid pulse table.
    #[error(transparent)]
    PulseTable(#[from] PulseTableError),
    /// The coupling models could not be fitted to the pulse table.
    #[error(transparent)]
    Fit(#[from] CouplingFitError),
    /// The joint fit of the plane fields could not be made.
    #[error("{tracks}: joint plane fit")]
    Joint { tracks: PathBuf, source: crate::fit::joint::JointError },
    /// The fitted coefficient file is not a valid fitcoupling-coefficients/1 file (a bug).
    #[error("internal: the fitted coefficient file does not validate")]
    InvalidCoefficients { source: CoeffsError },
    /// The fitted coefficients lack what the stability analysis needs
    /// (craft, laser, plane.c_m_s and plane.c_L_s).
    #[error("{tracks}: the fitted coefficients")]
    Stability { tracks: PathBuf, source: CoeffsError },
    /// The design margins of the fitted slopes could not be computed.
    #[error("{tracks}: the design margins")]
    Design { tracks: PathBuf, source: DesignError },
    /// The progress callback asked to stop (after [`super::Progress`] it could not handle).
    #[error("stopped by the caller")]
    Stopped,
    /// The output folder could not be created.
    #[error("{path}: cannot create the output folder: {source}")]
    OutputFolder { path: PathBuf, source: std::io::Error },
    /// A replay path that is not an `.mcap` file.
    #[error("{path}: a Foxglove replay is written to a .mcap file")]
    NotReplayPath { path: PathBuf },
    /// An output file could not be written (or would overwrite an input).
    #[error(transparent)]
    Write(#[from] IoError),
    /// pulses.parquet or poses.parquet could not be written.
    #[error(transparent)]
    WriteTable(#[from] TableReadError),
    /// coefficients.json or report.json could not be written.
    #[error(transparent)]
    WriteJson(#[from] JsonError),
    /// The Foxglove replay could not be written.
    #[error(transparent)]
    Replay(#[from] FoxgloveError),
    /// report.html could not be rendered.
    #[error(transparent)]
    Report(#[from] ReportError),
}

/// Why the ingest kept no pulse, from its summary: the frames without a
/// pose and why, the markers seen by one camera only, and the exclusions
/// (each distinct reason with its count, the commonest first).
pub fn no_pulse_reasons(s: &Summary) -> Vec<String> {
    let mut out = Vec::new();
    if s.single_camera_markers > 0 {
        out.push(format!("{} markers seen by one camera only (triangulation needs two)", s.single_camera_markers));
    }
    if s.poses == 0 {
        out.push(format!(
            "no pose in {} frames ({} with fewer than 3 triangulated markers, {} collinear, {} inconsistent with the craft's markers)",
            s.frames, s.frames_too_few_markers, s.frames_collinear, s.frames_inconsistent
        ));
    }
    let mut counts: Vec<(String, usize)> = Vec::new();
    for e in &s.excluded {
        let r = e.reason.to_string();
        match counts.iter_mut().find(|(k, _)| *k == r) {
            Some((_, n)) => *n += 1,
            None => counts.push((r, 1)),
        }
    }
    counts.sort_by_key(|c| std::cmp::Reverse(c.1));
    if !counts.is_empty() {
        const SHOWN: usize = 4;
        let mut list: Vec<String> = counts.iter().take(SHOWN).map(|(r, n)| format!("{n} × {r}")).collect();
        if counts.len() > SHOWN {
            list.push(format!("{} other reasons", counts.len() - SHOWN));
        }
        out.push(format!("{} pulses excluded: {}", s.excluded.len(), list.join(", ")));
    } else if s.poses > 0 {
        out.push(format!(
            "no logged pulse falls within the {} tracked frames: check the laser log's flights and times against the tracks (and the frame rate)",
            s.frames
        ));
    }
    out
}
