//! One frame's rigid-body pose of the craft ([`Pose`]: centre of mass,
//! rotation, symmetry axis, attitude) and the rigid fit it comes from
//! ([`RigidFit`], lab = R·body + t, and the [`Repairs`] the robust fit made).
//! The fits themselves are `ingest::rigid`'s.
//!
//! The centre of mass is R·com_body + t and the symmetry axis n = R·ẑ; the
//! angles follow [`crate::geometry::Attitude`].

use nalgebra::{Rotation3, Vector3};

use crate::geometry::Attitude;

/// A rigid fit lab = R·body + t.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidFit {
    /// Body → lab rotation.
    pub rotation: Rotation3<f64>,
    pub translation_m: Vector3<f64>,
    /// RMS of |R·bᵢ + t − lᵢ| over the markers used, m.
    pub rms_m: f64,
    /// Largest single-marker deviation |R·bᵢ + t − lᵢ|, m.
    pub max_deviation_m: f64,
    /// Markers used.
    pub n_markers: usize,
}

/// What the robust fit did to make the frame fit the template.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Repairs {
    /// Markers dropped as outliers.
    pub outliers: u32,
    /// A pair of marker indices whose labels were exchanged.
    pub swap: Option<(usize, usize)>,
}

/// One frame's rigid-body pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub flight: u32,
    pub frame: i64,
    pub t_s: f64,
    /// Centre of mass in the lab frame, m.
    pub com_m: Vector3<f64>,
    /// Body → lab rotation.
    pub rotation: Rotation3<f64>,
    /// Symmetry axis n = R·ẑ (body +z in the lab).
    pub axis: Vector3<f64>,
    pub attitude: Attitude,
    /// RMS marker residual of the fit, m.
    pub rms_residual_m: f64,
    /// Markers used by the fit.
    pub n_markers: usize,
    pub repairs: Repairs,
}

impl Pose {
    /// An upright pose (identity rotation, axis ẑ) with its centre of mass at
    /// `com_m`, fitted exactly to 8 markers.
    pub fn upright(flight: u32, frame: i64, t_s: f64, com_m: Vector3<f64>) -> Pose {
        Pose {
            flight,
            frame,
            t_s,
            com_m,
            rotation: Rotation3::identity(),
            axis: Vector3::z(),
            attitude: Attitude::from_axis(&Vector3::z()),
            rms_residual_m: 0.0,
            n_markers: 8,
            repairs: Repairs::default(),
        }
    }

    /// A pose from a rigid fit and the body-frame centre of mass.
    pub fn from_fit(
        flight: u32,
        frame: i64,
        t_s: f64,
        fit: &RigidFit,
        com_body_m: &Vector3<f64>,
        repairs: Repairs,
    ) -> Pose {
        let com = fit.rotation * com_body_m + fit.translation_m;
        let axis = fit.rotation * Vector3::z();
        Pose {
            flight,
            frame,
            t_s,
            com_m: com,
            rotation: fit.rotation,
            axis,
            attitude: Attitude::from_axis(&axis),
            rms_residual_m: fit.rms_m,
            n_markers: fit.n_markers,
            repairs,
        }
    }
}
