//! `run`: the main job ([`fitcoupling::campaign::run_with_progress`]) with
//! the GIL released and an optional Python progress callback, and
//! `NativeCampaign`, its results as JSON text and Parquet bytes.

use std::ops::ControlFlow;
use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::PyBytes;

use fitcoupling::campaign::{self, Campaign, Progress, Stage, WriteOptions, default_out_dir};
use fitcoupling::ingest::{IngestPass, pose_table};
use fitcoupling::io::table_file::parquet_bytes;
use fitcoupling::report::{self, RenderOptions};

use crate::{error, json, options};

/// The words a progress callback gets for a step (and the CLI's bar shows).
fn stage_name(p: &Progress<'_>) -> Option<&'static str> {
    Some(match p {
        Progress::Stage(Stage::Ingest) => "ingest",
        Progress::Flight { pass: IngestPass::Poses, .. } => "ingest: triangulation and poses",
        Progress::Flight { pass: IngestPass::Segments, .. } => "ingest: segments and pulses",
        Progress::Stage(Stage::Fit) => "fit",
        Progress::Stage(Stage::Stability) => "stability",
        Progress::Ingested { .. } | Progress::Fitted { .. } => return None,
    })
}

/// Run the main job on `tracks` with the options (JSON object of the
/// keywords given); `progress(stage, done, total)` is called as it goes
/// (with the GIL held only for the call). An exception in the callback, or
/// Ctrl-C, stops the campaign and is raised.
#[pyfunction]
#[pyo3(signature = (tracks, options_json, progress=None))]
pub fn run(
    py: Python<'_>,
    tracks: PathBuf,
    options_json: &str,
    progress: Option<Py<PyAny>>,
) -> PyResult<NativeCampaign> {
    let opts: options::RunOptions =
        serde_json::from_str(options_json).map_err(|e| error(options::OptionError::from(e)))?;
    let (inputs, options) = opts.resolve(tracks).map_err(error)?;
    let mut raised: Option<PyErr> = None;
    let result = py.allow_threads(|| {
        let mut on_progress = |p: Progress<'_>| {
            let Some(stage) = stage_name(&p) else { return ControlFlow::Continue(()) };
            let (done, total) = match p {
                Progress::Flight { done, n, .. } => (done, n),
                _ => (0, 0),
            };
            let outcome = Python::with_gil(|py| {
                py.check_signals()?;
                if let Some(cb) = &progress {
                    cb.call1(py, (stage, done, total))?;
                }
                Ok::<(), PyErr>(())
            });
            match outcome {
                Ok(()) => ControlFlow::Continue(()),
                Err(e) => {
                    raised = Some(e);
                    ControlFlow::Break(())
                }
            }
        };
        campaign::run_with_progress(&inputs, &options, &mut on_progress)
    });
    match (result, raised) {
        (_, Some(e)) => Err(e),
        (Ok(c), None) => {
            let out_dir = default_out_dir(&c.experiment.paths.tracks);
            Ok(NativeCampaign { inner: c, default_out_dir: out_dir })
        }
        (Err(e), None) => Err(error(e)),
    }
}

/// A finished campaign.
#[pyclass(module = "fitcoupling._native", frozen)]
pub struct NativeCampaign {
    inner: Campaign,
    default_out_dir: PathBuf,
}

#[pymethods]
impl NativeCampaign {
    /// coefficients.json, as JSON text.
    fn coefficients_json(&self) -> String {
        json(&self.inner.coefficients)
    }

    /// report.json as the campaign writes it into `out_dir` (default:
    /// TRACKS_STEM.fitcoupling/ beside the tracks), as JSON text.
    #[pyo3(signature = (out_dir=None))]
    fn report_json(&self, out_dir: Option<PathBuf>) -> String {
        let dir = out_dir.unwrap_or_else(|| self.default_out_dir.clone());
        json(&report::json::report(&self.inner.report_input(&dir, String::new())))
    }

    /// The headline (verdict, P(verdict), its conditions), as JSON text.
    fn headline_json(&self) -> String {
        json(&self.inner.headline)
    }

    /// The pulse table as the bytes of pulses.parquet (units in the field metadata).
    fn pulses_parquet<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let b = py.allow_threads(|| parquet_bytes(&self.inner.pulse_table())).map_err(error)?;
        Ok(PyBytes::new(py, &b))
    }

    /// The per-frame poses as the bytes of poses.parquet (units in the field metadata).
    fn poses_parquet<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let b = py.allow_threads(|| parquet_bytes(&pose_table(&self.inner.ingest.poses))).map_err(error)?;
        Ok(PyBytes::new(py, &b))
    }

    /// The tracks file.
    fn tracks(&self) -> PathBuf {
        self.inner.experiment.paths.tracks.clone()
    }

    /// The folder the CLI writes to without --out-dir.
    fn default_out_dir(&self) -> PathBuf {
        self.default_out_dir.clone()
    }

    /// The CLI's one-line verdict.
    fn headline_line(&self) -> String {
        self.inner.headline.line()
    }

    /// Write the main job's files into `out_dir`, as `fitcoupling TRACKS --out-dir OUT_DIR` does.
    #[pyo3(signature = (out_dir, poses=false, replay=None, figures=true))]
    fn write(
        &self,
        py: Python<'_>,
        out_dir: PathBuf,
        poses: bool,
        replay: Option<PathBuf>,
        figures: bool,
    ) -> PyResult<()> {
        let opts = WriteOptions { poses, replay, figures, command_line: String::new() };
        py.allow_threads(|| self.inner.write(&out_dir, &opts)).map_err(error)
    }

    /// report.html (with inline figures unless `figures` is false).
    #[pyo3(signature = (figures=true))]
    fn html(&self, py: Python<'_>, figures: bool) -> PyResult<String> {
        py.allow_threads(|| {
            let ri = self.inner.report_input(&self.default_out_dir, String::new());
            report::render(&ri, &RenderOptions { figures, ..RenderOptions::default() }, &mut || {}).map(|r| r.html)
        })
        .map_err(error)
    }
}
