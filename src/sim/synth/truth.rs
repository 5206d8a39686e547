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
use crate::sim::pulsed::PulseRecord;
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

/// The truth of one pulse: the simulator's record ([`PulseRecord`]: the pose
/// just before the pulse, the impulses it gave and its coefficients) with
/// the flight's number and the time in the files' clock. In `truth.json`
/// through [`pulse_json`], without the beam position and the angular
/// momentum.
pub type PulseTruth = PulseRecord;

/// `truth.json`'s form of a pulse: the keys (and their order) of the
/// `fitcoupling-synth-truth/1` files. The flight is the enclosing
/// [`FlightTruth`]'s.
pub mod pulse_json {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    use crate::pulses::{Coefficients, Geometry};
    use crate::sim::pulsed::{PulseRecord, PulseState};

    #[derive(Serialize, Deserialize)]
    #[allow(non_snake_case)]
    struct Json {
        /// 1-based number of the pulse in its flight (row order of laser.csv).
        pulse: u32,
        /// Time in the files' clock, s.
        t_s: f64,
        #[serde(rename = "energy_J")]
        energy_j: f64,
        /// Centre of mass and its velocity just before the pulse.
        position_m: [f64; 3],
        velocity_m_per_s: [f64; 3],
        axis: [f64; 3],
        theta_rad: f64,
        phi_rad: f64,
        theta_x_rad: f64,
        theta_y_rad: f64,
        /// Offset (x, y) of the centre of mass from the beam axis, m.
        offset_m: [f64; 2],
        r_s_m: f64,
        r_k_m: f64,
        #[serde(rename = "dp_Ns", alias = "dp_N_s")]
        dp_n_s: [f64; 3],
        #[serde(rename = "dL_Nms", alias = "dL_N_m_s")]
        dl_n_m_s: [f64; 3],
        c_m_s: f64,
        c_L_s: f64,
        c_m_k: f64,
        c_L_k: f64,
        c_m_x: f64,
        c_L_x: f64,
        c_m_y: f64,
        c_L_y: f64,
        c_m_z: f64,
    }

    impl From<&PulseRecord> for Json {
        fn from(p: &PulseRecord) -> Self {
            let (g, c) = (&p.geometry, &p.coefficients);
            Json {
                pulse: p.pulse,
                t_s: p.t_s,
                energy_j: p.energy_j,
                position_m: p.position_m,
                velocity_m_per_s: p.detail.velocity_m_per_s,
                axis: p.detail.axis,
                theta_rad: g.theta_rad,
                phi_rad: g.phi_rad,
                theta_x_rad: g.theta_x_rad,
                theta_y_rad: g.theta_y_rad,
                offset_m: [g.r_x_m, g.r_y_m],
                r_s_m: g.r_s_m,
                r_k_m: g.r_k_m,
                dp_n_s: p.dp_n_s,
                dl_n_m_s: p.dl_n_m_s,
                c_m_s: c.c_m_s,
                c_L_s: c.c_L_s,
                c_m_k: c.c_m_k,
                c_L_k: c.c_L_k,
                c_m_x: c.c_m_x,
                c_L_x: c.c_L_x,
                c_m_y: c.c_m_y,
                c_L_y: c.c_L_y,
                c_m_z: c.c_m_z,
            }
        }
    }

    impl Json {
        fn into_record(self, flight: u32) -> PulseRecord {
            PulseRecord {
                flight,
                pulse: self.pulse,
                t_s: self.t_s,
                energy_j: self.energy_j,
                position_m: self.position_m,
                geometry: Geometry {
                    theta_rad: self.theta_rad,
                    phi_rad: self.phi_rad,
                    r_s_m: self.r_s_m,
                    r_k_m: self.r_k_m,
                    theta_x_rad: self.theta_x_rad,
                    theta_y_rad: self.theta_y_rad,
                    r_x_m: self.offset_m[0],
                    r_y_m: self.offset_m[1],
                },
                dp_n_s: self.dp_n_s,
                dl_n_m_s: self.dl_n_m_s,
                coefficients: Coefficients {
                    c_m_x: self.c_m_x,
                    c_m_y: self.c_m_y,
                    c_m_z: self.c_m_z,
                    c_m_s: self.c_m_s,
                    c_m_k: self.c_m_k,
                    c_L_x: self.c_L_x,
                    c_L_y: self.c_L_y,
                    c_L_s: self.c_L_s,
                    c_L_k: self.c_L_k,
                },
                detail: PulseState {
                    velocity_m_per_s: self.velocity_m_per_s,
                    axis: self.axis,
                    beam_m: [0.0, 0.0],
                    angular_momentum: None,
                },
            }
        }
    }

    pub fn serialize<S: Serializer>(pulses: &[PulseRecord], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(pulses.iter().map(Json::from))
    }

    /// The pulses of one flight (flight 0: [`super::FlightTruth`]'s reader
    /// numbers them).
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<PulseRecord>, D::Error> {
        Ok(Vec::<Json>::deserialize(d)?.into_iter().map(|j| j.into_record(0)).collect())
    }
}

impl PulseTruth {
    /// The impulses of this pulse at its time (the files' clock).
    pub fn kick(&self) -> Kick {
        Kick { t_s: self.t_s, dp_n_s: Vector3::from(self.dp_n_s), dl_n_m_s: Vector3::from(self.dl_n_m_s) }
    }
}

/// The truth of one flight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "FlightTruthJson")]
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
    #[serde(with = "pulse_json")]
    pub pulses: Vec<PulseTruth>,
}

/// [`FlightTruth`] as read, before its pulses get the flight's number.
#[derive(Deserialize)]
struct FlightTruthJson {
    flight: u32,
    launch: LaunchTruth,
    end_reason: String,
    duration_s: f64,
    t_end_s: f64,
    n_pulses: u64,
    n_frames: usize,
    max_altitude_m: f64,
    #[serde(with = "pulse_json")]
    pulses: Vec<PulseTruth>,
}

impl From<FlightTruthJson> for FlightTruth {
    fn from(f: FlightTruthJson) -> Self {
        let pulses = f.pulses.into_iter().map(|p| PulseTruth { flight: f.flight, ..p }).collect();
        FlightTruth {
            flight: f.flight,
            launch: f.launch,
            end_reason: f.end_reason,
            duration_s: f.duration_s,
            t_end_s: f.t_end_s,
            n_pulses: f.n_pulses,
            n_frames: f.n_frames,
            max_altitude_m: f.max_altitude_m,
            pulses,
        }
    }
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
        let g = self.config.lab.sim_gravity_m_s2(crate::units::G0_M_S2);
        Gravity { g_m_s2: g[2], lateral_m_s2: [g[0], g[1]] }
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
