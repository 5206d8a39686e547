//! The main job's files, written atomically into an output folder:
//! `pulses.parquet` (and, when asked, `poses.parquet` and a Foxglove
//! replay), `coefficients.json`, then the reports of [`crate::report`]
//! (`report.md`, `report.json`, `report.html` and `figures/*.svg`).
//!
//! [`Campaign::write`] writes them all from a finished campaign, into a
//! staging folder moved into place at the end ([`crate::io::staged`]): the
//! `fitcoupling TRACKS` command and the Python package's `Campaign.write`
//! both call it, so both give the same files, and a failed run leaves none.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::{Campaign, CampaignError};
use crate::coeffs::CoefficientFile;
use crate::ingest::{IngestOutput, pose_table, segment_table};
use crate::io::foxglove::{Replay, is_replay_path, replay_beam, write_replay};
use crate::io::json::write_json;
use crate::io::sidecar::Experiment;
use crate::io::staged::StagedDir;
use crate::io::table_file::write_table;
use crate::io::{ensure_not_input, write_atomic};
use crate::pulses::to_labelled_table;
use crate::report::{self, OUTPUTS, RenderOptions};

/// The pose table's file name in the output folder.
pub const POSES_FILE: &str = "poses.parquet";
/// Each ballistic segment's state and covariance, beside pulses.parquet.
pub const SEGMENTS_FILE: &str = "segments.parquet";

/// The default output folder of a campaign: `TRACKS_STEM.fitcoupling/`
/// next to the tracks.
pub fn default_out_dir(tracks: &Path) -> PathBuf {
    let stem = tracks.file_stem().map_or_else(|| "tracks".into(), |s| s.to_string_lossy().into_owned());
    tracks.parent().unwrap_or(Path::new(".")).join(format!("{stem}.fitcoupling"))
}

/// What [`Campaign::write`] writes besides the main job's five files.
#[derive(Debug, Clone, PartialEq)]
pub struct WriteOptions {
    /// Also write `poses.parquet`.
    pub poses: bool,
    /// Also write a Foxglove replay of the flights to this `.mcap` path.
    pub replay: Option<PathBuf>,
    /// Draw the figures (inline in report.html and as `figures/*.svg`).
    pub figures: bool,
    /// The command line recorded in the reports (may be empty).
    pub command_line: String,
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions { poses: false, replay: None, figures: true, command_line: String::new() }
    }
}

/// pulses.parquet and, with `poses`, poses.parquet; with `replay`, the
/// Foxglove replay there (the markers `ing` kept, and with `coefficients`
/// the fitted model's prediction at each pulse).
pub fn write_pulse_outputs(
    out_dir: &Path,
    poses: bool,
    replay: Option<&Path>,
    exp: &Experiment,
    ing: &IngestOutput,
    coefficients: Option<&CoefficientFile>,
) -> Result<(), CampaignError> {
    write_table(&out_dir.join("pulses.parquet"), &to_labelled_table(&ing.pulses, &exp.flight_labels))?;
    write_table(&out_dir.join(SEGMENTS_FILE), &segment_table(&ing.segments))?;
    if poses || replay.is_some() {
        write_table(&out_dir.join(POSES_FILE), &pose_table(&ing.poses))?;
    }
    if let Some(p) = replay {
        if !is_replay_path(p) {
            return Err(CampaignError::NotReplayPath { path: p.to_path_buf() });
        }
        let r = Replay {
            poses: &ing.poses,
            pulses: &ing.pulses,
            flight_labels: &exp.flight_labels,
            craft: &exp.craft,
            beam: replay_beam(ing.summary.lab.as_ref()),
            markers: &ing.markers,
            coefficients,
        };
        write_replay(p, &r)?;
    }
    Ok(())
}

/// report.md, report.json and report.html of `c` written into `out_dir`
/// (with `figures`, also `figures/*.svg`), listing the outputs as they will
/// lie in `shown_dir` (the output folder, where `out_dir` is its staging
/// folder); `tick` is called once per flight drawn.
pub fn write_reports(
    c: &Campaign,
    out_dir: &Path,
    shown_dir: &Path,
    command_line: String,
    figures: bool,
    tick: &mut dyn FnMut(),
) -> Result<(), CampaignError> {
    let ri = c.report_input(shown_dir, command_line);
    write_atomic(&out_dir.join("report.md"), report::markdown::render(&ri).as_bytes())?;
    write_json(&out_dir.join("report.json"), &report::json::report(&ri))?;
    let r = report::render(&ri, &RenderOptions { figures, ..RenderOptions::default() }, tick)?;
    write_atomic(&out_dir.join("report.html"), r.html.as_bytes())?;
    if !r.figures.is_empty() {
        let dir = out_dir.join("figures");
        std::fs::create_dir_all(&dir).map_err(|source| CampaignError::OutputFolder { path: dir.clone(), source })?;
        // In parallel: each atomic write waits for its own fsync.
        r.figures
            .par_iter()
            .try_for_each(|(name, svg)| write_atomic(&dir.join(format!("{name}.svg")), svg.as_bytes()))?;
    }
    Ok(())
}

/// Error if an output of the main job in `out_dir` (or the replay) would
/// overwrite one of `inputs`.
pub fn ensure_outputs_not_inputs(out_dir: &Path, replay: Option<&Path>, inputs: &[&Path]) -> Result<(), CampaignError> {
    for name in OUTPUTS.iter().chain(&[SEGMENTS_FILE, POSES_FILE]) {
        ensure_not_input(&out_dir.join(name), inputs)?;
    }
    if let Some(p) = replay {
        ensure_not_input(p, inputs)?;
    }
    Ok(())
}

impl Campaign {
    /// Every file read (tracks, sidecars, lens profiles).
    pub fn input_paths(&self) -> Vec<&Path> {
        let mut inputs = self.experiment.paths.inputs();
        inputs.extend(self.cameras.as_deref());
        inputs
    }

    /// Write the main job's files into `out_dir`, as `fitcoupling TRACKS
    /// --out-dir OUT_DIR` does: an input is never overwritten, and the files
    /// appear together at the end or not at all ([`StagedDir`]: a failure
    /// leaves no partial output, and an earlier run's files stay as they were).
    pub fn write(&self, out_dir: &Path, options: &WriteOptions) -> Result<(), CampaignError> {
        self.write_with_progress(out_dir, options, &mut || {})
    }

    /// [`Campaign::write`], with `tick` called once per flight drawn.
    pub fn write_with_progress(
        &self,
        out_dir: &Path,
        options: &WriteOptions,
        tick: &mut dyn FnMut(),
    ) -> Result<(), CampaignError> {
        ensure_outputs_not_inputs(out_dir, options.replay.as_deref(), &self.input_paths())?;
        let mut staged = StagedDir::new(out_dir)?;
        let replay = options.replay.as_deref().map(|p| staged.path_for(p));
        write_pulse_outputs(
            staged.stage(),
            options.poses,
            replay.as_deref(),
            &self.experiment,
            &self.ingest,
            Some(&self.coefficients),
        )?;
        write_json(&staged.path("coefficients.json"), &self.coefficients)?;
        write_reports(self, staged.stage(), out_dir, options.command_line.clone(), options.figures, tick)?;
        staged.commit()?;
        Ok(())
    }
}
