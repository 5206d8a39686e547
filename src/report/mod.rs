//! The main job's HTML report (`report.html`): a self-contained page a
//! physicist reads offline — verdict first, then the campaign, the paper's
//! Fig. 1 from the data, every fitted field (Eqs. 18, 21 and the axial
//! model) over its data with residuals, the cameras, the criteria δ (Eq. 8)
//! and ε (Eq. 15) with their Monte Carlo cloud, and the inputs with their
//! sha256. Figures are inline SVG ([`svg`]), built from the typed results
//! ([`figures`]); [`html`] assembles the page. No scripts, no external
//! URLs or fonts; `<details>` folds the long parts without JavaScript.
//!
//! [`ReportInput::new`] gathers a [`Campaign`]'s results for [`render`];
//! the caller writes [`Rendered::html`] and, unless figures are off, each of
//! [`Rendered::figures`] as `figures/<name>.svg`.
//!
//! The other outputs of the main job render the same [`Campaign`], one file
//! per format: [`markdown`] (report.md) and [`json`] (report.json, and the
//! `--json` documents of `fit` and `stability`); [`fit_text`] and
//! [`stability_text`] are the text reports that `fitcoupling fit` and
//! `fitcoupling stability` print and the reports quote. Renderers compute
//! nothing.

pub mod figures;
pub mod fit_text;
pub mod html;
mod input;
pub mod json;
pub mod markdown;
pub mod stability_text;
pub mod svg;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::campaign::Campaign;

pub use html::render;
pub use input::{Optional, ReportInput};

/// The files the main job writes into its output folder, and lists.
pub const OUTPUTS: [&str; 5] = ["coefficients.json", "pulses.parquet", "report.md", "report.json", "report.html"];

/// (role, path) of the input files the reports list: tracks, craft, and the
/// DLT calibration and laser log when they were read.
pub fn inputs(c: &Campaign) -> Vec<(&'static str, &Path)> {
    let p = &c.experiment.paths;
    let mut v = vec![("tracks", p.tracks.as_path()), ("craft", p.craft.as_path())];
    v.extend(p.dlt.as_deref().map(|d| ("dlt", d)));
    v.extend(p.laser.as_deref().map(|l| ("laser", l)));
    v
}

/// [`inputs`] by role, as report.md and report.json list them.
fn input_map(c: &Campaign) -> BTreeMap<&'static str, String> {
    inputs(c).into_iter().map(|(k, p)| (k, p.display().to_string())).collect()
}

/// Why a report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("{path}: cannot read the input to hash it: {source}")]
    Hash { path: PathBuf, source: std::io::Error },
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
