//! The beam axis as a line in the calibration frame, and the beam frame in
//! which the paper's quantities are measured.

use nalgebra::{Matrix3, Rotation3, Vector3};

use super::checks::{LabError, finite_point, fmt_vec, invalid, unit_direction};
use crate::geometry::rotation_to_z;

/// The laser beam as a line in the calibration frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamAxis {
    /// A point of the beam axis, m.
    pub point_m: Vector3<f64>,
    /// Unit propagation direction (up: positive z).
    pub direction: Vector3<f64>,
}

impl BeamAxis {
    /// A checked beam axis; `field` prefixes the names in errors (e.g. "beam").
    pub fn new(field: &str, point_m: [f64; 3], direction: [f64; 3]) -> Result<Self, LabError> {
        let point_m = finite_point(&format!("{field}.point_m"), point_m)?;
        let direction = unit_direction(&format!("{field}.direction"), direction)?;
        if direction.z <= 0.0 {
            return Err(invalid(
                &format!("{field}.direction"),
                "a beam propagating upwards (positive z)",
                fmt_vec(&direction.into()),
            ));
        }
        Ok(BeamAxis { point_m, direction })
    }
}

/// The beam frame: origin on the beam axis, z along the beam (module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamFrame {
    /// Calibration → beam frame.
    pub rotation: Rotation3<f64>,
    pub origin_m: Vector3<f64>,
}

impl BeamFrame {
    /// The frame of `beam`: the minimal rotation taking its direction to ẑ.
    pub fn new(beam: &BeamAxis) -> Self {
        BeamFrame { rotation: rotation_to_z(&beam.direction), origin_m: beam.point_m }
    }

    /// A calibration-frame point in the beam frame.
    pub fn point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * (p - self.origin_m)
    }

    /// A calibration-frame vector (or a covariance, [`Self::covariance`]) in the beam frame.
    pub fn vector(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * v
    }

    pub fn covariance(&self, c: &Matrix3<f64>) -> Matrix3<f64> {
        let r = self.rotation.matrix();
        r * c * r.transpose()
    }
}
