//! `fitcoupling._native`: the Rust side of the Python package. Each
//! function takes plain values (paths, JSON text, Parquet bytes, f64 arrays
//! as bytes) and returns plain values, which `fitcoupling/__init__.py` turns
//! into dicts, polars DataFrames and numpy arrays. Long calls (a campaign, a
//! fit, the Monte Carlo, writing the reports) run with the GIL released.
//! Every library error becomes `FitcouplingError` with the library's message
//! and its causes, joined by ": " (the file, the row or field, what was
//! expected).

mod campaign;
mod models;
mod options;

use std::path::PathBuf;

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use fitcoupling::coeffs::CoefficientFile;
use fitcoupling::fit::coupling_fit::{Estimator, fit_table};
use fitcoupling::fit::joint::{FrameInputs, JointOptions, estimator_for, fit_table_joint};
use fitcoupling::io::json::parse_coefficients;
use fitcoupling::io::table_file::read_parquet_bytes;
use fitcoupling::pulses::PulseTable;
use fitcoupling::report::json::StabilityJson;
use fitcoupling::stability::{Analysis, input_from_file, uncertainty};

create_exception!(
    _native,
    FitcouplingError,
    PyException,
    "An error of the fitcoupling library: its message names the file, the row or field, and what was expected."
);

/// An error and its causes as one message, "what: why: deeper why".
pub(crate) fn message(e: &dyn std::error::Error) -> String {
    let mut out = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        let m = s.to_string();
        if !out.ends_with(&m) {
            out.push_str(": ");
            out.push_str(&m);
        }
        source = s.source();
    }
    out
}

/// `FitcouplingError` with the message of `e` and its causes.
pub(crate) fn error(e: impl std::error::Error) -> PyErr {
    FitcouplingError::new_err(message(&e))
}

/// The JSON text of a serialisable value.
pub(crate) fn json<T: serde::Serialize>(value: &T) -> String {
    serde_json::to_string(value).expect("serialising plain data cannot fail")
}

/// Fit the coupling models to a pulse table given as Parquet bytes; `name`
/// stands for the table in errors. Returns the fitcoupling-coefficients/1
/// file of the fits and the per-field reports, as JSON.
#[pyfunction]
fn fit(py: Python<'_>, parquet: &[u8], name: String, options_json: &str) -> PyResult<String> {
    let opts: options::FitOptions =
        serde_json::from_str(options_json).map_err(|e| error(options::OptionError::from(e)))?;
    let (selection, mut fit_options) = opts.resolve().map_err(error)?;
    let (estimator, frame) = opts.joint().map_err(error)?;
    py.allow_threads(move || {
        let path = PathBuf::from(&name);
        let t = read_parquet_bytes(&path, parquet).map_err(error)?;
        let table = PulseTable::from_table(name, &t).map_err(error)?;
        // As `fitcoupling fit`: joint by default where the table has the lab-frame columns.
        fit_options.estimator = estimator_for(estimator, &table);
        let mut fitted = fit_table(&table, selection, &fit_options).map_err(error)?;
        if fit_options.estimator == Estimator::Joint && fitted.plane.is_some() {
            let joint =
                JointOptions { scatter: fit_options.scatter, linear: fit_options.linear, frame, ..Default::default() };
            let inputs = FrameInputs { mass_kg: None, g_m_s2: fitcoupling::units::G0_M_S2 };
            fit_table_joint(&table, &mut fitted, None, inputs, &joint).map_err(error)?;
        }
        let file = fitted.coefficient_file(None, None);
        file.validate().map_err(error)?;
        let out = serde_json::json!({
            "coefficients": file,
            "fields": fitted.reports,
            "skipped": fitted.skipped,
        });
        Ok(out.to_string())
    })
}

/// The stability analysis of a coefficient file (JSON text; `name` stands
/// for it in errors), as `fitcoupling stability --json` prints it.
#[pyfunction]
fn stability(py: Python<'_>, coefficients_json: String, name: String, options_json: &str) -> PyResult<String> {
    let opts: options::StabilityOptions =
        serde_json::from_str(options_json).map_err(|e| error(options::OptionError::from(e)))?;
    py.allow_threads(move || {
        let path = PathBuf::from(&name);
        let file: CoefficientFile = parse_coefficients(&path, &coefficients_json).map_err(error)?;
        let input =
            input_from_file(&file).map_err(|e| FitcouplingError::new_err(format!("{name}: {}", message(&e))))?;
        let analysis = Analysis::new(&input.slopes, &input.drive);
        let phase = match (opts.r0_m, opts.theta0_rad) {
            (Some(r0), Some(t0)) => analysis.phase_eq11(r0, t0),
            (None, None) => None,
            _ => return Err(FitcouplingError::new_err("r0_m and theta0_rad go together (the phase of Eq. 11)")),
        };
        let unc = input.covariance.map(|c| uncertainty::propagate(&input.slopes, c, &input.drive, &opts.uncertainty()));
        let out = StabilityJson {
            analysis: &analysis,
            slopes: input.slopes,
            phase_eq11_rad: phase,
            uncertainty: unc.as_ref(),
        };
        Ok(json(&out))
    })
}

/// The units of the columns of a Parquet table (bytes), from each field's
/// Arrow metadata `unit`; columns without one are left out.
#[pyfunction]
fn parquet_units<'py>(py: Python<'py>, parquet: &[u8], name: String) -> PyResult<Bound<'py, PyDict>> {
    let t = py.allow_threads(|| read_parquet_bytes(&PathBuf::from(&name), parquet)).map_err(error)?;
    let d = PyDict::new(py);
    for n in t.names() {
        if let Some(u) = t.unit(n) {
            d.set_item(n, u)?;
        }
    }
    Ok(d)
}

/// The library's version.
#[pyfunction]
fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

/// f64 values from little-endian bytes.
pub(crate) fn f64s(b: &[u8], what: &str) -> PyResult<Vec<f64>> {
    if !b.len().is_multiple_of(8) {
        return Err(FitcouplingError::new_err(format!("{what}: expected float64 data, found {} bytes", b.len())));
    }
    Ok(b.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))).collect())
}

/// Little-endian bytes of f64 values.
pub(crate) fn bytes<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyBytes> {
    let raw: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    PyBytes::new(py, &raw)
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("FitcouplingError", m.py().get_type::<FitcouplingError>())?;
    m.add_class::<campaign::NativeCampaign>()?;
    m.add_function(wrap_pyfunction!(campaign::run, m)?)?;
    m.add_function(wrap_pyfunction!(fit, m)?)?;
    m.add_function(wrap_pyfunction!(stability, m)?)?;
    m.add_function(wrap_pyfunction!(parquet_units, m)?)?;
    m.add_function(wrap_pyfunction!(models::evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    Ok(())
}
