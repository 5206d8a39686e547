//! `truth.json`: the coefficients, the scene, the craft and the per-flight
//! and per-pulse truth of a synthetic experiment, and the true flight path
//! rebuilt from it.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::SynthError;
use super::config::SynthConfig;
use super::path::{Kick, PiecewiseFlight};
use super::scene::{Marker, Pinhole, hover_markers};
use crate::craft::Craft;
use crate::sim::state::{BodyState, Gravity, MassProperties, RigidState};

/// The drawn launch of one flight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LaunchTruth {
    pub position_m: [f64; 3],
    pub velocity_m_per_s: [f64; 3],
    pub theta_x_rad: f64,
    pub theta_y_rad: f64,
    pub theta_rad: f64,
    pub phi_rad: f64,
    pub angular_velocity_rad_per_s: [f64; 3],
    /// Seed of this flight's pulse-energy jitter.
    pub jitter_seed: u64,
}

/// The truth of one pulse: the pose just before it and the impulses it gave.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[allow(non_snake_case)]
pub struct PulseTruth {
    /// 1-based number of the pulse in its flight (row order of laser.csv).
    pub pulse: u64,
    /// Time in the files' clock, s.
    pub t_s: f64,
    #[serde(rename = "energy_J")]
    pub energy_j: f64,
    /// Centre of mass and its velocity just before the pulse.
    pub position_m: [f64; 3],
    pub velocity_m_per_s: [f64; 3],
    pub axis: [f64; 3],
    pub theta_rad: f64,
    pub phi_rad: f64,
    pub theta_x_rad: f64,
    pub theta_y_rad: f64,
    /// Offset (x, y) of the centre of mass from the beam axis, m.
    pub offset_m: [f64; 2],
    pub r_s_m: f64,
    pub r_k_m: f64,
    #[serde(rename = "dp_N_s")]
    pub dp_n_s: [f64; 3],
    #[serde(rename = "dL_N_m_s")]
    pub dl_n_m_s: [f64; 3],
    pub c_m_s: f64,
    pub c_L_s: f64,
    pub c_m_k: f64,
    pub c_L_k: f64,
    pub c_m_x: f64,
    pub c_L_x: f64,
    pub c_m_y: f64,
    pub c_L_y: f64,
    pub c_m_z: f64,
}

impl PulseTruth {
    /// The impulses of this pulse at its time (the files' clock).
    pub fn kick(&self) -> Kick {
        Kick { t_s: self.t_s, dp_n_s: Vector3::from(self.dp_n_s), dl_n_m_s: Vector3::from(self.dl_n_m_s) }
    }
}

/// The truth of one flight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlightTruth {
    pub flight: u32,
    pub launch: LaunchTruth,
    /// Why the simulated flight ended: ground, low-thrust, off-beam, duration.
    pub end_reason: String,
    /// Time from the first pulse to the drop-off, s (the simulator's duration).
    pub duration_s: f64,
    /// End of the recording in the files' clock, s.
    pub t_end_s: f64,
    pub n_pulses: u64,
    pub n_frames: usize,
    pub max_altitude_m: f64,
    pub pulses: Vec<PulseTruth>,
}

/// The tag of `truth.json`.
pub const TRUTH_FORMAT: &str = "fitcoupling-synth-truth/1";

/// `truth.json`: the coefficients, the scene, and the per-flight and
/// per-pulse truth. Times are in the files' clock: simulation time +
/// `launch.lead_in_s` (frame 0 at t = 0, the first pulse at the lead-in).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SynthTruth {
    pub format: String,
    pub config: SynthConfig,
    pub coefficients: crate::coeffs::CoefficientFile,
    pub craft: Craft,
    pub cameras: Vec<Pinhole>,
    pub flights: Vec<FlightTruth>,
}

impl SynthTruth {
    /// The mass properties of the truth's craft.
    pub fn mass_properties(&self) -> MassProperties {
        MassProperties {
            mass_kg: self.craft.mass_kg,
            inertia_transverse_kg_m2: self.craft.inertia_transverse_kg_m2,
            inertia_axial_kg_m2: self.craft.inertia_axial_kg_m2,
        }
    }

    /// Gravity in the simulation (beam) frame of the truth's lab.
    pub fn gravity(&self) -> Gravity {
        let g = self.config.lab.sim_gravity_m_s2(crate::units::G0_M_PER_S2);
        Gravity { g_m_per_s2: g[2], lateral_m_per_s2: [g[0], g[1]] }
    }

    /// The exact trajectory of flight `flight` (1-based) in the files' clock,
    /// rebuilt from its launch and the per-pulse Δp and ΔL: the true pose of
    /// the craft at any recorded time.
    pub fn flight_path(&self, flight: u32) -> Result<PiecewiseFlight, SynthError> {
        let f = self
            .flights
            .iter()
            .find(|f| f.flight == flight)
            .ok_or_else(|| SynthError::Flight { flight, message: "not in truth.json".into() })?;
        let (mass, gravity) = (self.mass_properties(), self.gravity());
        let lead = self.config.launch.lead_in_s;
        let l = &f.launch;
        let q = crate::sim::state::orientation_from_angles(l.theta_rad, l.phi_rad, 0.0);
        let n = q * Vector3::z();
        let w = Vector3::from(l.angular_velocity_rad_per_s);
        let state = RigidState {
            t_s: lead,
            position_m: Vector3::from(l.position_m),
            velocity_m_per_s: Vector3::from(l.velocity_m_per_s),
            axis: n,
            angular_momentum: mass.angular_momentum(&w, &n),
        };
        let mut start = BodyState { state, orientation: q }.advanced(&mass, &gravity, -lead);
        start.state.t_s = 0.0;
        let kicks: Vec<Kick> = f.pulses.iter().map(PulseTruth::kick).collect();
        PiecewiseFlight::new(mass, gravity, start, &kicks, f.t_end_s)
    }

    /// The marker layout (with normals) of this experiment's shell.
    pub fn markers(&self) -> Vec<Marker> {
        hover_markers(&self.config.shell)
    }
}
