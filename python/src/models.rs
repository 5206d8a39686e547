//! The coupling fields of the paper on arrays: Eq. (18) (plane of
//! inclination), Eq. (21) (x/y) and the axial model, evaluated by
//! [`fitcoupling::coupling`] from a field's `params` as coefficients.json
//! holds them (checked as the file's fields are).

use pyo3::prelude::*;
use pyo3::types::PyBytes;

use fitcoupling::coeffs::{AXIAL_ALTITUDE_PARAMS, AXIAL_PARAMS, FieldEntry, PLANE_PARAMS, XY_PARAMS};

use crate::{FitcouplingError, bytes, error, f64s};

/// Evaluate model `kind` ("plane", "xy" or "axial") with `params` (a JSON
/// object of the field's parameters; a width of null is undamped, a
/// missing one too) at the points whose coordinates are `columns` (float64
/// bytes of equal length: θ, r_s, r_k for "plane"; θx, r_x, θy, r_y for
/// "xy"; θ, r and optionally z for "axial").
#[pyfunction]
pub fn evaluate<'py>(
    py: Python<'py>,
    kind: &str,
    params_json: &str,
    columns: Vec<Bound<'py, PyBytes>>,
) -> PyResult<Bound<'py, PyBytes>> {
    let params = serde_json::from_str(params_json)
        .map_err(|e| FitcouplingError::new_err(format!("{kind} model params: expected an object of numbers: {e}")))?;
    let field = FieldEntry { params, ..Default::default() };
    let cols: Vec<Vec<f64>> = columns
        .iter()
        .enumerate()
        .map(|(i, c)| f64s(c.as_bytes(), &format!("{kind} model, argument {}", i + 1)))
        .collect::<PyResult<_>>()?;
    let n = cols.first().map_or(0, Vec::len);
    if cols.iter().any(|c| c.len() != n) {
        return Err(FitcouplingError::new_err(format!("{kind} model: the coordinate arrays differ in length")));
    }
    let arity = |want: &[usize]| {
        if want.contains(&cols.len()) {
            Ok(())
        } else {
            Err(FitcouplingError::new_err(format!(
                "{kind} model: expected {want:?} coordinate arrays, found {}",
                cols.len()
            )))
        }
    };
    let out: Vec<f64> = match kind {
        "plane" => {
            arity(&[3])?;
            field.validate(kind, &PLANE_PARAMS).map_err(error)?;
            let f = field.plane_field();
            (0..n).map(|i| f.eval(cols[0][i], cols[1][i], cols[2][i])).collect()
        }
        "xy" => {
            arity(&[4])?;
            field.validate(kind, &XY_PARAMS).map_err(error)?;
            let f = field.xy_field();
            (0..n).map(|i| f.eval(cols[0][i], cols[1][i], cols[2][i], cols[3][i])).collect()
        }
        "axial" => {
            arity(&[2, 3])?;
            let allowed: Vec<&str> = AXIAL_PARAMS.iter().chain(&AXIAL_ALTITUDE_PARAMS).copied().collect();
            field.validate(kind, &allowed).map_err(error)?;
            let f = field.axial_field();
            match cols.get(2) {
                Some(z) => (0..n).map(|i| f.eval_at(cols[0][i], cols[1][i], z[i])).collect(),
                None => (0..n).map(|i| f.eval(cols[0][i], cols[1][i])).collect(),
            }
        }
        other => {
            return Err(FitcouplingError::new_err(format!(
                "model: expected \"plane\", \"xy\" or \"axial\", found {other:?}"
            )));
        }
    };
    Ok(bytes(py, &out))
}
