//! `lab.json` (fitcoupling-lab/1): the beam axis and optionally gravity,
//! checked.

use nalgebra::Vector3;

use super::beam::BeamAxis;
use super::checks::{LabError, gravity_vector, invalid, unit_direction};
use crate::units::G0_M_S2 as G0;

/// The tag of `lab.json`.
pub const LAB_FORMAT: &str = "fitcoupling-lab/1";

/// What `lab.json` (or the flags) say about the lab, checked.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LabFile {
    pub beam: Option<BeamAxis>,
    /// The free-fall acceleration, calibration frame, m/s².
    pub gravity_m_s2: Option<Vector3<f64>>,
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

impl LabFile {
    /// Parse and check a `fitcoupling-lab/1` document (see `docs/formats.md`).
    pub fn from_json(v: &serde_json::Value) -> Result<Self, LabError> {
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
}
