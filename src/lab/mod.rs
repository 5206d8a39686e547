//! The lab frame as plain data: the beam axis as a line ([`BeamAxis`]) and
//! the beam frame in which the paper's quantities are measured
//! ([`BeamFrame`]), the lab-frame settings of `lab.json` ([`LabFile`], read
//! by [`crate::io::lab_json`]) with their checks, and what the ingest found
//! and used of the lab frame ([`LabSummary`]: gravity, tilt, beam, the
//! campaign alignment, warnings). The gravity estimate itself is the
//! ingest's.
//!
//! **Frames.** The *calibration frame* is the one the DLT coefficients (or the
//! 3D tracks) are given in; its z axis is level only as well as the wand or
//! board was. The ingest's segment fits are done there, with the free-fall
//! acceleration **g** as a vector. The *beam frame* has its origin at the
//! beam axis' point, its z along the beam direction d and its x, y from the
//! minimal rotation that takes d to ẑ (so that x, y stay close to the
//! calibration frame's). r_s, r_k, r_x, r_y, θ, φ, θx, θy, Δp
//! and ΔL, and so every coupling coefficient of Eqs. (17)–(21), are measured
//! in the beam frame: the offset perpendicular to the beam and the tilt
//! relative to its direction, which is what the paper's equations mean.
//! Without a given beam, the beam is the line through the calibration origin
//! along the estimated up, −ĝ (the paper's vertical beam).

mod alignment;
mod beam;
mod checks;
mod summary;

use nalgebra::Vector3;

pub use alignment::{CampaignAlignment, CampaignMean, MISALIGNMENT_CHI2};
pub use beam::{BeamAxis, BeamFrame};
pub(crate) use checks::invalid;
pub use checks::{LabError, UNIT_TOLERANCE, finite_point, gravity_vector, unit_direction};
pub use summary::{BEAM_GRAVITY_WARN_RAD, BeamSource, LabSummary, LabTilt, TILT_WARN_SIGMA};

/// What `lab.json` (or the flags) say about the lab, checked.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LabFile {
    pub beam: Option<BeamAxis>,
    /// The free-fall acceleration, calibration frame, m/s².
    pub gravity_m_s2: Option<Vector3<f64>>,
}

#[cfg(test)]
mod tests;
