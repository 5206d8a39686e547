//! The main job's HTML report (`report.html`): a self-contained page a
//! physicist reads offline — verdict first, then the campaign, the paper's
//! Fig. 1 from the data, every fitted field (Eqs. 18, 21 and the axial
//! model) over its data with residuals, the cameras, the criteria δ (Eq. 8)
//! and ε (Eq. 15) with their Monte Carlo cloud, and the inputs with their
//! sha256. Figures are inline SVG ([`svg`]), built from the typed results
//! ([`figures`]); [`html`] assembles the page. No scripts, no external
//! URLs or fonts; `<details>` folds the long parts without JavaScript.
//!
//! The CLI gathers the results in a [`ReportInput`] and calls [`render`];
//! it writes [`Rendered::html`] and, unless figures are off, each of
//! [`Rendered::figures`] as `figures/<name>.svg`.

pub mod figures;
pub mod html;
pub mod svg;

use std::path::PathBuf;

use crate::craft::Craft;
use crate::fit::coupling_fit::{CouplingFitOptions, FieldReport, Skipped};
use crate::ingest::{Pose, Rig, Summary, Tracks};
use crate::pulses::MeasuredPulse;
use crate::pulses::PulseTable;
use crate::stability::headline::Headline;
use crate::stability::{Analysis, Drive, PlaneSlopes, Uncertainty};

pub use html::render;

/// Why a report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("{path}: cannot read the input to hash it: {source}")]
    Hash { path: PathBuf, source: std::io::Error },
}

/// A quantity that another stage may estimate (the lab tilt): rows
/// of (name, value with its unit) when estimated, `None` when not; the
/// report shows "not estimated" for `None`.
pub type Optional = Option<Vec<(String, String)>>;

/// Everything the report shows, borrowed from the main job.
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
    pub pose_frame: figures::PoseFrame,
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

/// The rendered report.
#[derive(Debug, Clone, PartialEq)]
pub struct Rendered {
    pub html: String,
    /// (file stem, standalone SVG document) of every figure.
    pub figures: Vec<(String, String)>,
}

/// What to draw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// Draw the figures (inline in the HTML and as standalone SVGs).
    pub figures: bool,
    /// Monte Carlo draws replayed for the (δ, ε) cloud and the δ histogram
    /// (the count and seed of the uncertainty, so that the fractions match).
    pub cloud_points: usize,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions { figures: true, cloud_points: 3000 }
    }
}
