//! `lab.json` (`fitcoupling-lab/1`, see `docs/formats.md`): the beam axis
//! and optionally gravity ([`crate::lab::LabFile`]), read and checked (every
//! error names the file and the field), and written.

use std::path::{Path, PathBuf};

use crate::io::json::{JsonError, write_json};
use crate::lab::{BeamAxis, LabError, LabFile, gravity_vector, invalid, unit_direction};
use crate::units::G0_M_S2 as G0;

/// The tag of `lab.json`.
pub const LAB_FORMAT: &str = "fitcoupling-lab/1";

/// Why `lab.json` could not be read.
#[derive(Debug, thiserror::Error)]
pub enum LabJsonError {
    #[error("{path}: cannot read: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{path}: not JSON: {what}")]
    Json { path: PathBuf, what: String },
    #[error("{path}: {source}")]
    Lab { path: PathBuf, source: LabError },
}

/// Read the three numbers of `field` from a JSON value (numbers, or the
/// strings "NaN"/"Infinity"/"-Infinity" that non-standard writers produce).
fn vec3(v: &serde_json::Value, field: &str) -> Result<[f64; 3], LabError> {
    let num = |x: &serde_json::Value| match x {
        serde_json::Value::Number(n) => n.as_f64(),
        serde_json::Value::String(s) => match s.as_str() {
            "NaN" => Some(f64::NAN),
            "Infinity" => Some(f64::INFINITY),
            "-Infinity" => Some(f64::NEG_INFINITY),
            _ => None,
        },
        _ => None,
    };
    let arr = v.as_array().filter(|a| a.len() == 3).ok_or_else(|| invalid(field, "an array of three numbers", v))?;
    let mut out = [0.0; 3];
    for (i, x) in arr.iter().enumerate() {
        out[i] = num(x).ok_or_else(|| invalid(&format!("{field}[{i}]"), "a number", x))?;
    }
    Ok(out)
}

fn object<'a>(
    v: &'a serde_json::Value,
    field: &str,
    known: &[&str],
) -> Result<&'a serde_json::Map<String, serde_json::Value>, LabError> {
    let o = v.as_object().ok_or_else(|| invalid(field, "an object", v))?;
    if let Some(k) = o.keys().find(|k| !known.contains(&k.as_str())) {
        let name = if field.is_empty() { k.clone() } else { format!("{field}.{k}") };
        return Err(invalid(&name, &format!("one of the fields {}", known.join(", ")), "an unknown field"));
    }
    Ok(o)
}

/// Parse and check a `fitcoupling-lab/1` document (see `docs/formats.md`).
pub fn parse_lab(v: &serde_json::Value) -> Result<LabFile, LabError> {
    let o = object(v, "", &["format", "beam", "gravity"])?;
    match o.get("format").and_then(|f| f.as_str()) {
        Some(LAB_FORMAT) => {}
        Some(other) => return Err(invalid("format", &format!("\"{LAB_FORMAT}\""), format!("\"{other}\""))),
        None => return Err(invalid("format", &format!("\"{LAB_FORMAT}\""), "nothing")),
    }
    let beam = match o.get("beam") {
        None => None,
        Some(b) => {
            let b = object(b, "beam", &["point_m", "direction"])?;
            let get = |k: &str| b.get(k).ok_or_else(|| invalid(&format!("beam.{k}"), "three numbers", "nothing"));
            let point = vec3(get("point_m")?, "beam.point_m")?;
            let dir = vec3(get("direction")?, "beam.direction")?;
            Some(BeamAxis::new("beam", point, dir)?)
        }
    };
    let gravity_m_s2 = match o.get("gravity") {
        None => None,
        Some(g) => {
            let g = object(g, "gravity", &["direction", "magnitude_m_s2"])?;
            let d = g.get("direction").ok_or_else(|| invalid("gravity.direction", "three numbers", "nothing"))?;
            let d = unit_direction("gravity.direction", vec3(d, "gravity.direction")?)?;
            let m = match g.get("magnitude_m_s2") {
                None => G0,
                Some(m) => match m.as_f64() {
                    Some(m) if m.is_finite() && m > 0.0 => m,
                    _ => return Err(invalid("gravity.magnitude_m_s2", "a positive number", m)),
                },
            };
            Some(gravity_vector("gravity.direction", (d * m).into())?)
        }
    };
    Ok(LabFile { beam, gravity_m_s2 })
}

/// Non-standard JSON number tokens (`NaN`, `Infinity`, `-Infinity`, as
/// Python's json module writes them) quoted, so that the parse succeeds and
/// the check names the field that holds them.
fn quote_nonfinite(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + 16);
    let (mut in_str, mut esc) = (false, false);
    let mut rest = text;
    while let Some(c) = rest.chars().next() {
        if in_str {
            if esc {
                esc = false;
            } else if c == '\\' {
                esc = true;
            } else if c == '"' {
                in_str = false;
            }
        } else if c == '"' {
            in_str = true;
        } else if let Some(tok) = ["-Infinity", "Infinity", "NaN"].into_iter().find(|t| rest.starts_with(t)) {
            out.push('"');
            out.push_str(tok);
            out.push('"');
            rest = &rest[tok.len()..];
            continue;
        }
        out.push(c);
        rest = &rest[c.len_utf8()..];
    }
    out
}

/// Read and check `lab.json` (`fitcoupling-lab/1`): errors name the file and the field.
pub fn read_lab(path: &Path) -> Result<LabFile, LabJsonError> {
    let text = std::fs::read_to_string(path).map_err(|source| LabJsonError::Read { path: path.into(), source })?;
    let v: serde_json::Value = serde_json::from_str(&quote_nonfinite(&text))
        .map_err(|e| LabJsonError::Json { path: path.into(), what: e.to_string() })?;
    parse_lab(&v).map_err(|source| LabJsonError::Lab { path: path.into(), source })
}

/// Write a `fitcoupling-lab/1` document with the beam axis (point, m, and
/// unit direction) and no gravity (left to the estimate), pretty-printed.
pub fn write_lab_beam(path: &Path, point_m: [f64; 3], direction: [f64; 3]) -> Result<(), JsonError> {
    let lab = serde_json::json!({
        "format": LAB_FORMAT,
        "beam": { "point_m": point_m, "direction": direction },
    });
    write_json(path, &lab)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn lab_file_is_checked_field_by_field() {
        let parse = |s: &str| parse_lab(&serde_json::from_str(s).unwrap());
        let ok = parse(r#"{"format": "fitcoupling-lab/1", "beam": {"point_m": [0.002, 0, 0], "direction": [0, 0, 1]}, "gravity": {"direction": [0, 0, -1]}}"#).unwrap();
        assert_eq!(ok.beam.unwrap().point_m, Vector3::new(0.002, 0.0, 0.0));
        assert_eq!(ok.gravity_m_s2, Some(Vector3::new(0.0, 0.0, -G0)));
        for (s, field) in [
            (
                r#"{"format": "fitcoupling-lab/1", "beam": {"point_m": [0, 0, 0], "direction": [0, 0, 0]}}"#,
                "beam.direction",
            ),
            (
                r#"{"format": "fitcoupling-lab/1", "beam": {"point_m": [0, 0, 0], "direction": [0, 0, 1.01]}}"#,
                "beam.direction",
            ),
            (
                r#"{"format": "fitcoupling-lab/1", "beam": {"point_m": [0, "NaN", 0], "direction": [0, 0, 1]}}"#,
                "beam.point_m",
            ),
            (r#"{"format": "fitcoupling-lab/3"}"#, "format"),
            (r#"{"beam": {"point_m": [0, 0, 0], "direction": [0, 0, 1]}}"#, "format"),
            (r#"{"format": "fitcoupling-lab/1", "gravity": {"direction": [0, 0, 1]}}"#, "gravity.direction"),
        ] {
            let e = parse(s).unwrap_err().to_string();
            assert!(e.starts_with(field), "{s}: {e}");
        }
    }
}
