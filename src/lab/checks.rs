//! Checks of the lab-frame settings (unit directions, points, gravity
//! vectors), each error naming the field.

use nalgebra::Vector3;

/// Tolerance on the length of a unit direction.
pub const UNIT_TOLERANCE: f64 = 1.0e-6;

/// A bad lab-frame setting, naming the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LabError {
    #[error("{field}: expected {expected}, found {found}")]
    Invalid { field: String, expected: String, found: String },
}

pub(crate) fn invalid(field: &str, expected: &str, found: impl std::fmt::Display) -> LabError {
    LabError::Invalid { field: field.into(), expected: expected.into(), found: found.to_string() }
}

pub(crate) fn fmt_vec(v: &[f64; 3]) -> String {
    format!("[{}, {}, {}]", v[0], v[1], v[2])
}

/// Check a unit direction: finite, non-zero, of length 1 within [`UNIT_TOLERANCE`].
pub fn unit_direction(field: &str, v: [f64; 3]) -> Result<Vector3<f64>, LabError> {
    let d = Vector3::from(v);
    if !v.iter().all(|x| x.is_finite()) {
        return Err(invalid(field, "three finite numbers", fmt_vec(&v)));
    }
    let n = d.norm();
    if n == 0.0 {
        return Err(invalid(field, "a non-zero unit vector", format!("{} (zero length)", fmt_vec(&v))));
    }
    if (n - 1.0).abs() > UNIT_TOLERANCE {
        return Err(invalid(
            field,
            &format!("a unit vector (length 1 ± {UNIT_TOLERANCE:e})"),
            format!("{} of length {n}", fmt_vec(&v)),
        ));
    }
    Ok(d / n)
}

/// Check a point: three finite coordinates.
pub fn finite_point(field: &str, v: [f64; 3]) -> Result<Vector3<f64>, LabError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(Vector3::from(v))
    } else {
        Err(invalid(field, "three finite numbers", fmt_vec(&v)))
    }
}

/// Check a gravity vector (free-fall acceleration, m/s²): finite and non-zero.
pub fn gravity_vector(field: &str, v: [f64; 3]) -> Result<Vector3<f64>, LabError> {
    let g = Vector3::from(v);
    if !(v.iter().all(|x| x.is_finite()) && g.norm() > 0.0) {
        return Err(invalid(field, "a finite, non-zero acceleration vector in m/s²", fmt_vec(&v)));
    }
    if g.z >= 0.0 {
        return Err(invalid(field, "a vector pointing down (negative z)", fmt_vec(&v)));
    }
    Ok(g)
}
