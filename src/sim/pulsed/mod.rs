//! The pulsed 3D rigid-body flight (paper §3.B.3, "Pulsed motion"): ballistic,
//! torque-free segments from pulse to pulse, with the coupling fields
//! evaluated at each laser pulse.
//!
//! At pulse k (time t_k = k/f, the first at t = 0) the attitude n and the
//! offset **r** of the centre of mass from the beam axis just before the pulse
//! give θ, φ, s, k, r_s, r_k, θx, θy (see [`crate::geometry`]); the impulses are
//!
//! * plane model, Eq. (18): Δp = E·(c_m_s·s + c_m_k·k + c_m_z·ẑ) and
//!   ΔL = E·(c_L_k·s − c_L_s·k) (the craft leans towards −s; c_L raises θ);
//! * x/y model, Eq. (21) (used only when the file has no plane model):
//!   Δp = E·(c_m_x, c_m_y, c_m_z), ΔL = E·(c_L_y, −c_L_x, 0).
//!
//! c_m_z comes from the axial field c0·f(z)/((1+(θ/σ_θ)²)(1+(|r|/σ_r)²)),
//! with the optional altitude factor f(z) of [`crate::coupling::AltitudeFactor`]
//! at the centre-of-mass altitude z just before the pulse (the paper's
//! c(x, y, z, θx, θy), §3.B.3); without an axial field it is the constant
//! [`PulsedConfig::c_m_z_fallback`], by default the hover value m·g/P
//! (P = E_L·f, the nominal mean power).
//!
//! Between pulses the state moves exactly ([`super::state`]). The flight ends
//! (drop-off, [`DropReason`]) when the craft reaches the ground (z < 0; the
//! exact crossing time of the parabola is reported), when the offset from the
//! beam axis exceeds the beam radius just before a pulse, when c_m_z·P stays
//! below the weight m·g for [`PulsedConfig::low_thrust_time_s`] (c_m_z before
//! its altitude factor: the beam acceptance in θ and r), or at the
//! duration limit. A pulse at which the flight ends is not applied.
//!
//! [`PulsedSim::flight_summary`] is the allocation-free fast path for launch
//! maps; [`PulsedSim::simulate`] also records every pulse and frames at a
//! given rate, with the full orientation (a quaternion) for marker rendering.
//!
//! The pieces: [`config`] (craft, laser and drop-off settings, the launch),
//! [`beam`] (where the beam axis is at each pulse), [`control`] (the designed
//! beam-positioning controller and actuator limits), `kernel` (the coupling
//! fields of the inner loop), [`run`] (the simulator and its pulse loop) and
//! [`record`] (the per-pulse and per-frame records and their tables).

use serde::Serialize;

pub mod beam;
pub mod config;
pub mod control;
mod kernel;
pub mod record;
pub mod run;

pub use beam::{BeamControl, BeamFeedback, BeamFn, BeamSchedule, FixedBeam};
pub use config::{Launch, PulsedConfig};
pub use control::{ActuatorLimits, DesignedBeam, Limited, MeasurementNoise};
pub use record::{Flight, Frame, PulseRecord, PulseState, frames_table, pulses_table};
pub use run::{LANES, PulsedSim, flight_summary};

/// Why a flight ended, in the pulsed simulator and in the studies' quasi-continuous model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DropReason {
    /// Still flying when the simulated duration ran out.
    Duration,
    /// The offset from the beam axis exceeded the beam radius.
    OffBeam,
    /// The inclination exceeded its limit (the quasi-continuous model only).
    Tilted,
    /// The centre of mass went below z = 0 (pulsed).
    Ground,
    /// c_m_z·P stayed below the weight m·g for the configured time (pulsed).
    LowThrust,
}

impl DropReason {
    /// All reasons, in a fixed order (for tables, summaries and legends).
    pub const ALL: [DropReason; 5] =
        [DropReason::Duration, DropReason::OffBeam, DropReason::Tilted, DropReason::Ground, DropReason::LowThrust];

    pub fn as_str(&self) -> &'static str {
        match self {
            DropReason::Duration => "duration",
            DropReason::OffBeam => "off-beam",
            DropReason::Tilted => "tilted",
            DropReason::Ground => "ground",
            DropReason::LowThrust => "low-thrust",
        }
    }

    /// The reason named by [`DropReason::as_str`].
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|r| r.as_str() == s)
    }
}

impl std::fmt::Display for DropReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// What a launch map needs from one flight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FlightOutcome {
    /// Time from launch to drop-off (or the duration limit), s.
    pub duration_s: f64,
    /// Highest centre-of-mass altitude over the flight (apexes of the
    /// ballistic segments included), m.
    pub max_altitude_m: f64,
    pub reason: DropReason,
    /// Number of pulses applied.
    pub n_pulses: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drop_reasons_serialise_in_kebab_case() {
        for r in DropReason::ALL {
            assert_eq!(serde_json::to_value(r).unwrap(), serde_json::Value::String(r.as_str().into()));
        }
        assert_eq!(DropReason::LowThrust.as_str(), "low-thrust");
    }
}
