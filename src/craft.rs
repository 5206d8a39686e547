//! The craft: mass properties and the body-frame marker template.
//!
//! The body frame has its +z along the symmetry axis (aperture → apex); the
//! centre of mass lies on that axis. Read and written as `craft.json` by
//! [`crate::io::json`].

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// Contents of `craft.json`, in SI.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Craft {
    #[serde(default)]
    pub name: String,
    pub mass_kg: f64,
    /// Moment of inertia about a transverse axis through the centre of mass.
    pub inertia_transverse_kg_m2: f64,
    /// Moment of inertia about the symmetry axis.
    pub inertia_axial_kg_m2: f64,
    /// Centre of mass in the body frame, on the symmetry axis.
    pub com_m: [f64; 3],
    /// Marker positions in the body frame, by marker name.
    #[serde(default)]
    pub markers_m: BTreeMap<String, [f64; 3]>,
    /// Digitised point names → marker names (DLTdv's `pt1` → `A1`), for
    /// tracks that name points, not markers; the marker map of the command
    /// line overrides it point by point.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub points: BTreeMap<String, String>,
}

/// Why a craft description is not physical.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CraftError {
    #[error("{field}: expected a finite positive number, found {value}")]
    NotPositive { field: String, value: f64 },
    #[error("{field}: expected a finite number, found {value}")]
    NotFinite { field: String, value: f64 },
    #[error("com_m: the centre of mass must lie on the symmetry axis (body z), found x = {x}, y = {y}")]
    ComOffAxis { x: f64, y: f64 },
}

impl Craft {
    /// Checks the physical constraints of the conventions: positive mass and
    /// inertias, finite coordinates and a centre of mass on the axis.
    pub fn validate(&self) -> Result<(), CraftError> {
        for (field, value) in [
            ("mass_kg", self.mass_kg),
            ("inertia_transverse_kg_m2", self.inertia_transverse_kg_m2),
            ("inertia_axial_kg_m2", self.inertia_axial_kg_m2),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(CraftError::NotPositive { field: field.into(), value });
            }
        }
        for (i, v) in self.com_m.iter().enumerate() {
            if !v.is_finite() {
                return Err(CraftError::NotFinite { field: format!("com_m[{i}]"), value: *v });
            }
        }
        let tol = 1e-9;
        if self.com_m[0].abs() > tol || self.com_m[1].abs() > tol {
            return Err(CraftError::ComOffAxis { x: self.com_m[0], y: self.com_m[1] });
        }
        for (name, p) in &self.markers_m {
            for (i, v) in p.iter().enumerate() {
                if !v.is_finite() {
                    return Err(CraftError::NotFinite { field: format!("markers_m.{name}[{i}]"), value: *v });
                }
            }
        }
        Ok(())
    }

    /// The paper's hover-experiment craft: m = 70 g, J_t = 0.1 g·m².
    ///
    /// The axial inertia, the centre of mass and the markers are not in the
    /// paper: J_a = 0.12 g·m² is a thin-shell estimate, the centre of mass is
    /// put 25 mm above the aperture, and eight markers sit on the shell, four
    /// on each side (names A1–A4, B1–B4).
    pub fn paper_hover() -> Self {
        let mut markers = BTreeMap::new();
        let ring = |z: f64, r: f64, az: f64| [r * az.cos(), r * az.sin(), z];
        use std::f64::consts::PI;
        for (i, az) in [-0.5, -0.15, 0.15, 0.5].iter().enumerate() {
            let z = if i % 2 == 0 { 0.015 } else { 0.040 };
            let r = if i % 2 == 0 { 0.045 } else { 0.035 };
            markers.insert(format!("A{}", i + 1), ring(z, r, *az));
            markers.insert(format!("B{}", i + 1), ring(z, r, PI + *az));
        }
        Craft {
            name: "parabolic-lightcraft-hover".into(),
            mass_kg: 0.070,
            inertia_transverse_kg_m2: 1.0e-4,
            inertia_axial_kg_m2: 1.2e-4,
            com_m: [0.0, 0.0, 0.025],
            markers_m: markers,
            points: BTreeMap::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_craft_is_valid() {
        let c = Craft::paper_hover();
        c.validate().unwrap();
        assert_eq!(c.markers_m.len(), 8);
    }

    #[test]
    fn negative_mass_is_rejected() {
        let mut c = Craft::paper_hover();
        c.mass_kg = -0.07;
        assert!(matches!(c.validate(), Err(CraftError::NotPositive { ref field, .. }) if field == "mass_kg"));
    }
}
