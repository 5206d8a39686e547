//! Synthetic experiments: what two high-speed cameras and a laser log would
//! record of simulated pulsed hover flights.
//!
//! The pure core of `fitcoupling synth`: the scene (cameras as pinholes and
//! their DLT coefficients, the marker layout on the shell and its occlusion),
//! the true flight path rebuilt from the pulses with the full rigid-body
//! rotation (the markers need the roll about the axis, which the axis n alone
//! does not give), and the rendering of marker tracks with pixel noise, dropped frames
//! and an inter-camera time offset. File writing is in `src/cli/synth.rs`.
//!
//! Conventions are those of `docs/conventions.md`: lab z up, gravity −z, the
//! beam along +z through the origin, body +z along the symmetry axis from the
//! aperture to the apex, the centre of mass on that axis. The DLT convention
//! is that of [`crate::camera::Dlt`]:
//! u = (L1x+L2y+L3z+L4)/(L9x+L10y+L11z+1), v = (L5x+L6y+L7z+L8)/(…).
//!
//! Between pulses the motion is exact (paper §3.B.3, "pulsed motion"): the
//! centre of mass flies a parabola and the axisymmetric body rotates torque
//! free, R(t) = Rot(L̂, |L|/J_t·t)·R₀·Rot(ẑ, Ω_b·t) with
//! Ω_b = (L·n)(1/J_a − 1/J_t), so that the axis precesses about the fixed L
//! at |L|/J_t (the simulator's axis motion) and the body spins about its axis
//! relative to the precessing frame at Ω_b. That motion is the pulsed
//! simulator's own ([`crate::sim::state`]), so the ground truth of the
//! calibration tests and the simulator cannot drift apart.
//!
//! The pieces: [`scene`] (shell, markers, cameras, scene parameters),
//! [`config`] (launch, flight and lab settings), [`path`] (the exact flight
//! path through the pulses), [`render`] (marker tracks), [`truth`]
//! (`truth.json`), [`generate`](mod@generate) (the experiment) and [`cramer_rao`] (the
//! expected precision).

pub mod config;
pub mod cramer_rao;
pub mod generate;
pub mod path;
pub mod render;
pub mod scene;
pub mod truth;

pub use crate::sim::state::BodyPose;
pub use config::{FlightParams, LabParams, LaunchParams, SynthConfig};
pub use cramer_rao::{PrecisionEstimate, precision_estimate};
pub use generate::{SynthExperiment, generate, hover_launch, hover_simulator};
pub use path::{Kick, PiecewiseFlight};
pub use render::{FrameClock, lens_profiles, render_flight, stream, visible_markers};
pub use scene::{Marker, Pinhole, SceneParams, Shell, hover_craft, hover_markers};
pub use truth::{FlightTruth, LaunchTruth, PulseTruth, SynthTruth, TRUTH_FORMAT};

/// Why a synthetic scene cannot be built or rendered.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SynthError {
    #[error("{field}: expected {expected}, found {found}")]
    Invalid { field: String, expected: String, found: String },
    #[error("camera {camera}: {message}")]
    Camera { camera: usize, message: String },
    #[error("flight {flight}: {message}")]
    Flight { flight: u32, message: String },
}

pub(crate) fn invalid(field: &str, expected: &str, found: impl std::fmt::Display) -> SynthError {
    SynthError::Invalid { field: field.into(), expected: expected.into(), found: found.to_string() }
}

pub(crate) fn check(field: &str, v: f64, ok: bool, expected: &str) -> Result<(), SynthError> {
    if v.is_finite() && ok { Ok(()) } else { Err(invalid(field, expected, v)) }
}
