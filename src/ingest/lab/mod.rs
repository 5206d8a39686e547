//! The lab frame from the data: the gravity vector estimated jointly over
//! all free-flight segments of a campaign, the beam axis as a line, and the
//! beam frame in which the paper's quantities are measured.
//!
//! **Frames.** The *calibration frame* is the one the DLT coefficients (or the
//! 3D tracks) are given in; its z axis is level only as well as the wand or
//! board was. Every segment fit is done there, with the free-fall
//! acceleration **g** as a vector ([`super::segment`]). The *beam frame* has
//! its origin at the beam axis' point, its z along the beam direction d and
//! its x, y from the minimal rotation that takes d to ẑ (so that x, y stay
//! close to the calibration frame's). r_s, r_k, r_x, r_y, θ, φ, θx, θy, Δp
//! and ΔL, and so every coupling coefficient of Eqs. (17)–(21), are measured
//! in the beam frame: the offset perpendicular to the beam and the tilt
//! relative to its direction, which is what the paper's equations mean.
//! Without a given beam, the beam is the line through the calibration origin
//! along the estimated up, −ĝ (the paper's vertical beam).
//!
//! **Why carry g through the fits** rather than rotate the poses into a
//! gravity-aligned frame: the paper's frame is the beam's, not gravity's, so
//! one rotation (calibration → beam) is needed anyway; rotating the poses
//! first would add a second one and move the per-axis residual variances out
//! of the frame in which the triangulation noise was pooled. With **g** in
//! the parabola, x_j − g_j·τ²/2 stays linear in (x₀, v) per axis, the fits
//! cost the same, and for a level frame (**g** = (0, 0, −g₀)) the numbers are
//! bit-identical to the scalar-gravity fits.
//!
//! **Gravity estimate** ([`estimate_gravity`]): every segment s between
//! pulses obeys x(τ) = x₀ₛ + vₛ·τ + **g**·τ²/2 with one **g** for all segments
//! of all flights. Eliminating each segment's (x₀ₛ, vₛ) by regressing on
//! [1, τ] within the segment (τ centred) leaves q̃ = τ²/2 − â − b̂τ and
//! ỹ = x − (line fit), and **g** = Σ q̃·ỹ / Σ q̃² — a linear least-squares fit
//! of three numbers (|g| fitted) with Cov(**g**) = S / Σ q̃², S the pooled
//! 3×3 residual covariance (dof N − 2·n_seg − 3). With |g| known (the
//! default, g₀: an error δg of a fitted |g| shifts every Δv_z by δg/f, and
//! the free fit's σ(|g|)/|g| ≈ 6e-4 on hover_a is 30× c_m_z's own error),
//! the direction is kept and scaled to it (its covariance projected
//! perpendicular to **g**); the free |g| is still reported, as a check of
//! the calibration's scale. Segments whose RMS exceeds
//! `max_rms_ratio` × the pooled RMS are dropped and the fit repeated once.
//! The tilt of the calibration frame is the angle between the up, −ĝ, and
//! its z: (tilt_x, tilt_y) = (atan2(u_x, u_z), atan2(u_y, u_z)), the lab's
//! true up leaning towards +x by tilt_x.

mod alignment;
mod beam;
mod checks;
mod file;
mod gravity;
mod summary;

pub use alignment::{CampaignAlignment, CampaignMean, MISALIGNMENT_CHI2};
pub use beam::{BeamAxis, BeamFrame, rotation_to_z};
pub use checks::{LabError, UNIT_TOLERANCE, finite_point, gravity_vector, unit_direction};
pub use file::{LAB_FORMAT, LabFile};
pub use gravity::{GravityEstimate, GravitySetting, LabTilt, TILT_WARN_SIGMA, beam_gravity_angle, estimate_gravity};
pub use summary::{BEAM_GRAVITY_WARN_RAD, BeamSource, LabSummary};

/// Standard gravity, m/s² (the one constant, [`crate::units::G0_M_S2`]).
pub use crate::units::G0_M_S2 as G0;

#[cfg(test)]
#[path = "tests.rs"]
mod tests;
