//! JSON readers and writers: the coefficient file and `craft.json`.
//!
//! Syntax and type errors name the file and the JSON path (via
//! `serde_path_to_error`), e.g. `coeffs.json: $.plane.c_m_s.params.b_s: invalid
//! type: string "x", expected f64`. Semantic checks are
//! [`CoefficientFile::validate`] and [`Craft::validate`].

use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::coeffs::{CoefficientFile, CoeffsError};
use crate::craft::{Craft, CraftError};
use crate::io::{IoError, write_atomic};

/// Why a JSON input could not be used.
#[derive(Debug, thiserror::Error)]
pub enum JsonError {
    #[error("{path}: cannot read: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{path}: {json_path}: {message}")]
    Parse { path: PathBuf, json_path: String, message: String },
    #[error("{path}: {source}")]
    Coeffs { path: PathBuf, source: CoeffsError },
    #[error("{path}: {source}")]
    Craft { path: PathBuf, source: CraftError },
    #[error(transparent)]
    Write(#[from] IoError),
}

/// Parse `text` as `T`, reporting errors with their JSON path.
pub fn parse_with_path<T: DeserializeOwned>(path: &Path, text: &str) -> Result<T, JsonError> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let p = e.path().to_string();
        let json_path = if p == "." { "$".to_string() } else { format!("$.{p}") };
        let inner = e.into_inner();
        let message = inner.to_string();
        JsonError::Parse { path: path.to_path_buf(), json_path, message }
    })
}

fn read_text(path: &Path) -> Result<String, JsonError> {
    std::fs::read_to_string(path).map_err(|source| JsonError::Read { path: path.to_path_buf(), source })
}

/// Parse and validate a coefficient file from text.
pub fn parse_coefficients(path: &Path, text: &str) -> Result<CoefficientFile, JsonError> {
    // Check the tag first, so an old or foreign file gets the clearest error.
    if let Ok(serde_json::Value::Object(map)) = serde_json::from_str::<serde_json::Value>(text) {
        match map.get("format") {
            Some(serde_json::Value::String(s)) if s != crate::coeffs::FORMAT => {
                return Err(JsonError::Coeffs {
                    path: path.to_path_buf(),
                    source: CoeffsError::Format {
                        path: "$.format".into(),
                        found: s.clone(),
                        expected: crate::coeffs::FORMAT,
                    },
                });
            }
            None => {
                return Err(JsonError::Coeffs {
                    path: path.to_path_buf(),
                    source: CoeffsError::Missing {
                        path: "$.format".into(),
                        why: format!(" (expected \"{}\")", crate::coeffs::FORMAT),
                    },
                });
            }
            _ => {}
        }
    }
    let file: CoefficientFile = parse_with_path(path, text)?;
    file.validate().map_err(|source| JsonError::Coeffs { path: path.to_path_buf(), source })?;
    Ok(file)
}

/// Read and validate a `fitcoupling-coefficients/1` file.
pub fn read_coefficients(path: &Path) -> Result<CoefficientFile, JsonError> {
    parse_coefficients(path, &read_text(path)?)
}

/// Read and validate `craft.json`.
pub fn read_craft(path: &Path) -> Result<Craft, JsonError> {
    let craft: Craft = parse_with_path(path, &read_text(path)?)?;
    craft.validate().map_err(|source| JsonError::Craft { path: path.to_path_buf(), source })?;
    Ok(craft)
}

/// Write any serialisable value as pretty JSON, atomically.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), JsonError> {
    let mut text = serde_json::to_string_pretty(value).expect("serialising plain data cannot fail");
    text.push('\n');
    write_atomic(path, text.as_bytes())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<CoefficientFile, JsonError> {
        parse_coefficients(Path::new("c.json"), text)
    }

    #[test]
    fn wrong_format_tag_is_named() {
        let e = parse(r#"{"format": "other/2"}"#).unwrap_err().to_string();
        assert!(e.contains("c.json") && e.contains("$.format") && e.contains("other/2"), "{e}");
    }

    #[test]
    fn missing_format_is_named() {
        let e = parse(r#"{"laser": {"pulse_energy_J": 1, "rep_rate_Hz": 2}}"#).unwrap_err().to_string();
        assert!(e.contains("$.format") && e.contains("missing"), "{e}");
    }

    #[test]
    fn unknown_key_names_path() {
        let e = parse(r#"{"format": "fitcoupling-coefficients/1", "plane": {"c_m_q": {"params": {}}}}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("$.plane") && e.contains("c_m_q"), "{e}");
    }

    #[test]
    fn unknown_param_names_path() {
        let e = parse(r#"{"format": "fitcoupling-coefficients/1", "plane": {"c_m_s": {"params": {"b_z": 1.0}}}}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("$.plane.c_m_s.params.b_z"), "{e}");
    }

    #[test]
    fn negative_mass_names_path() {
        let e = parse(
            r#"{"format": "fitcoupling-coefficients/1", "craft": {"mass_kg": -1, "inertia_transverse_kg_m2": 1e-4}}"#,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("$.craft.mass_kg") && e.contains("positive"), "{e}");
    }

    #[test]
    fn non_finite_numbers_are_rejected() {
        // JSON has no NaN; a huge literal overflows to infinity and is refused.
        let e = parse(r#"{"format": "fitcoupling-coefficients/1", "plane": {"c_m_s": {"params": {"b_s": 1e999}}}}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("b_s") || e.contains("$.plane"), "{e}");
        let e = parse(r#"{"format": "fitcoupling-coefficients/1", "plane": {"c_m_s": {"params": {"b_s": NaN}}}}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("c.json"), "{e}");
    }

    #[test]
    fn missing_required_field_names_path() {
        let e = parse(r#"{"format": "fitcoupling-coefficients/1", "laser": {"pulse_energy_J": 110}}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("$.laser") && e.contains("rep_rate_Hz"), "{e}");
        let e = parse(r#"{"format": "fitcoupling-coefficients/1", "plane": {"c_m_s": {"stderr": {}}}}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("$.plane.c_m_s") && e.contains("params"), "{e}");
    }

    #[test]
    fn null_only_for_widths() {
        let ok = parse(
            r#"{"format": "fitcoupling-coefficients/1", "plane": {"c_m_s": {"params": {"b_s": 1.0, "sigma_s": null}}}}"#,
        );
        assert!(ok.is_ok());
        let e = parse(r#"{"format": "fitcoupling-coefficients/1", "plane": {"c_m_s": {"params": {"b_s": null}}}}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("$.plane.c_m_s.params.b_s"), "{e}");
    }
}
