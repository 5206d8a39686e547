//! The main job's HTML report (`report.html`): a self-contained page a
//! physicist reads offline — verdict first, then the campaign, the paper's
//! Fig. 1 from the data, every fitted field (Eqs. 18, 21 and the axial
//! model) over its data with residuals, the cameras, the criteria δ (Eq. 8)
//! and ε (Eq. 15) with their Monte Carlo cloud, and the inputs with their
//! sha256. Figures are inline SVG ([`crate::plot::svg`]), built from the typed results
//! ([`figures`]); [`html`] assembles the page. No scripts, no external
//! URLs or fonts; `<details>` folds the long parts without JavaScript.
//!
//! A [`ReportInput`] borrows the main job's results (the library's
//! `campaign::Campaign::report_input` makes one); [`render`] turns it into
//! the page, and the caller writes [`Rendered::html`] and, unless figures are
//! off, each of [`Rendered::figures`] as `figures/<name>.svg`.
//!
//! The other outputs of the main job render the same [`ReportInput`], one
//! file per format: [`markdown`] (report.md) and [`json`] (report.json, and
//! the `--json` documents of `fit` and `stability`); [`fit_text`] and
//! [`stability_text`] are the text reports that `fitcoupling fit` and
//! `fitcoupling stability` print and the reports quote; [`joint_text`] is the
//! joint plane fit's section (the default estimator) of report.md and report.html. Renderers compute
//! nothing; this module imports no stage above the results it renders.

pub mod design_text;
pub mod figures;
pub mod fit_text;
pub mod html;
mod input;
pub mod joint_text;
pub mod json;
pub mod markdown;
pub mod stability_text;

use std::collections::BTreeMap;
use std::path::PathBuf;

pub use html::render;
pub use input::{Optional, ReportInput};

/// The files the main job writes into its output folder, and lists.
pub const OUTPUTS: [&str; 5] = ["coefficients.json", "pulses.parquet", "report.md", "report.json", "report.html"];

/// (role, path) of the input files, as report.md and report.json list them (by role).
fn input_map(inp: &ReportInput) -> BTreeMap<String, String> {
    inp.inputs.iter().map(|(k, p)| (k.clone(), p.display().to_string())).collect()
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
    /// Monte Carlo draws plotted in the (δ, ε) cloud (at most; the δ
    /// histogram uses all of `stability::uncertainty::draws`, the count and
    /// seed of the uncertainty, so that the fractions match).
    pub cloud_points: usize,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions { figures: true, cloud_points: 3000 }
    }
}
