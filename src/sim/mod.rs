//! Flight simulation: quasi-continuous (Eq. (3)/(4)) and pulsed 3D flight
//! (paper §3.B.3), the substrate of the synthetic experiments and studies.
//!
//! * [`state`]: rigid-body state (with and without the full orientation) and its exact torque-free, ballistic
//!   propagation between pulses;
//! * [`pulsed`]: the pulsed simulator ([`PulsedSim`]), its fast path
//!   [`flight_summary`] for launch maps, beam control (schedule, closure,
//!   feedback, the designed controller) and the per-pulse / per-frame tables;
//! * [`quasi`]: Eq. (3) with the full Lorentz fields (RK45) and Eq. (4) in
//!   closed form;
//! * [`ode`]: the Dormand–Prince RK45 integrator.
//!
//! See `docs/simulation.md` for the physics and the tests behind it.

pub mod ode;
pub mod pulsed;
pub mod quasi;
pub mod state;
pub mod studies;
pub mod synth;

pub use ode::OdeError;
pub use pulsed::{
    ActuatorLimits, BeamControl, BeamFeedback, BeamFn, BeamSchedule, DesignedBeam, DropReason, FixedBeam, Flight,
    FlightOutcome, Frame, Launch, Limited, MeasurementNoise, PulseRecord, PulseState, PulsedConfig, PulsedSim,
    flight_summary, frames_table, pulses_table,
};
pub use quasi::{
    QuasiEnd, QuasiOptions, QuasiParams, QuasiSample, QuasiTrajectory, quasi_table, solve_linear, solve_nonlinear,
};
pub use state::{BodyPose, BodyState, Gravity, MassProperties, RigidState};

use crate::coeffs::CoeffsError;

/// Why a simulation cannot run; fields are named as in the configuration or
/// the coefficient file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error("{field}: expected {expected}, found {found}")]
    Invalid { field: String, expected: String, found: String },
    #[error("{field}: required because {why}")]
    Missing { field: String, why: String },
    #[error("beam schedule row {row}: {message}")]
    Schedule { row: usize, message: String },
    #[error(transparent)]
    Coeffs(#[from] CoeffsError),
    #[error(transparent)]
    Ode(#[from] OdeError),
}

impl SimError {
    pub(crate) fn invalid(field: &str, expected: &str, found: impl std::fmt::Display) -> Self {
        SimError::Invalid { field: field.into(), expected: expected.into(), found: found.to_string() }
    }
}
