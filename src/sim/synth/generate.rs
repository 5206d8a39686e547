//! The synthetic experiment: fly the truth's coupling model with the pulsed
//! simulator, rebuild each flight's exact path, and render what the cameras
//! and the laser log record.

use nalgebra::{UnitQuaternion, Vector3};
use rand::RngExt;
use rand_distr::StandardNormal;

use super::config::{FlightParams, SynthConfig};
use super::path::{Kick, PiecewiseFlight};
use super::render::{FrameClock, render_flight, round_to, stream};
use super::scene::{Pinhole, hover_craft, hover_markers};
use super::truth::{FlightTruth, LaunchTruth, PulseTruth, SynthTruth, TRUTH_FORMAT};
use super::{SynthError, invalid};
use crate::camera::Dlt;
use crate::sim::state::{BodyPose, BodyState};
use crate::tracks::Observation2d;

/// A whole synthetic experiment, ready to be written.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthExperiment {
    pub tracks: Vec<Observation2d>,
    /// Camera j (1-based) is `dlts[j − 1]`.
    pub dlts: Vec<Dlt>,
    pub laser: Vec<crate::tracks::LaserPulse>,
    pub truth: SynthTruth,
}

/// Purposes of the independent random streams.
const STREAM_LAUNCH: u64 = 1;
const STREAM_JITTER: u64 = 2;
const STREAM_RENDER: u64 = 3;

/// The pulsed simulator of the truth's craft, laser and coupling model with
/// the synthetic experiment's flight settings (J_a = 1.2·J_t when the truth
/// has none; the low-thrust drop-off off unless set).
pub fn hover_simulator(
    truth: &crate::coeffs::CoefficientFile,
    flight: &FlightParams,
) -> Result<crate::sim::pulsed::PulsedSim, SynthError> {
    use crate::sim::pulsed::{PulsedConfig, PulsedSim};
    let sim_err = |e: crate::sim::SimError| invalid("truth", "a coefficient file the pulsed simulator accepts", e);
    let mut pc = PulsedConfig::from_coefficients(truth).map_err(sim_err)?;
    let jt = pc.inertia_transverse_kg_m2;
    pc.inertia_axial_kg_m2 = Some(pc.inertia_axial_kg_m2.unwrap_or(1.2 * jt));
    pc.duration_s = flight.duration_s;
    pc.beam_radius_m = flight.beam_radius_m;
    pc.energy_jitter_rel = flight.energy_jitter_rel;
    pc.impulse_scatter_rel = flight.impulse_scatter_rel;
    pc.impulse_scatter_lever_m = flight.impulse_scatter_lever_m;
    pc.low_thrust_time_s = flight.low_thrust_time_s.unwrap_or(2.0 * flight.duration_s);
    PulsedSim::new(&truth.coupling_model(), &pc).map_err(sim_err)
}

/// A launch on the periodic hover orbit: the centre of mass at `hover_z_m`
/// and at `offset_m` from the beam axis just before the first pulse, moving
/// down at half the on-axis velocity kick c0·E_L/(2m), the axis tilted by the
/// projected angles `tilt_rad` = [θx, θy], at rest otherwise.
pub fn hover_launch(
    sim: &crate::sim::pulsed::PulsedSim,
    truth: &crate::coeffs::CoefficientFile,
    hover_z_m: f64,
    offset_m: [f64; 2],
    tilt_rad: [f64; 2],
) -> crate::sim::pulsed::Launch {
    let pc = sim.config();
    let c0 = truth.coupling_model().axial.map_or_else(|| pc.hover_c_m_z(), |a| a.c0);
    let vz = -0.5 * c0 * pc.pulse_energy_j / pc.mass_kg;
    let n0 = crate::geometry::Attitude::axis_from_theta_xy(tilt_rad[0], tilt_rad[1]);
    let att = crate::geometry::Attitude::from_axis(&n0);
    crate::sim::pulsed::Launch {
        position_m: [offset_m[0], offset_m[1], hover_z_m],
        velocity_m_per_s: [0.0, 0.0, vz],
        theta_rad: att.theta_rad,
        phi_rad: att.phi_rad,
        ..Default::default()
    }
}

/// Generate a synthetic experiment: fly `config.flights` pulsed flights of
/// the truth's coupling model with [`crate::sim::pulsed::PulsedSim`], and
/// render what the cameras and the laser log record.
pub fn generate(truth: &crate::coeffs::CoefficientFile, config: &SynthConfig) -> Result<SynthExperiment, SynthError> {
    use crate::sim::pulsed::FixedBeam;
    config.validate()?;
    let sim_err = |e: crate::sim::SimError| invalid("truth", "a coefficient file the pulsed simulator accepts", e);
    let mut sim = hover_simulator(truth, &config.flight)?;
    if !config.lab.is_level() {
        // Gravity in the beam frame (lateral when the beam is not vertical).
        let mut pc = sim.config().clone();
        let g = config.lab.sim_gravity_m_s2(pc.g_m_s2);
        pc.g_m_s2 = g[2];
        pc.g_lateral_m_s2 = [g[0], g[1]];
        sim = crate::sim::pulsed::PulsedSim::new(&truth.coupling_model(), &pc).map_err(sim_err)?;
    }
    let mass = sim.mass_properties();
    let gravity = sim.gravity();
    let level = config.lab.is_level();
    let (r_cb, p_cb) = config.lab.to_calibration();
    let q_cb = UnitQuaternion::from_rotation_matrix(&r_cb);
    let to_cal = |p: BodyPose| {
        if level { p } else { BodyPose { com_m: p_cb + r_cb * p.com_m, orientation: q_cb * p.orientation } }
    };

    let mut craft = hover_craft(&config.shell);
    craft.mass_kg = mass.mass_kg;
    craft.inertia_transverse_kg_m2 = mass.inertia_transverse_kg_m2;
    craft.inertia_axial_kg_m2 = mass.inertia_axial_kg_m2;
    let markers = hover_markers(&config.shell);
    let com_body = Vector3::from(craft.com_m);
    // The cameras stand in the world (gravity-aligned) frame; their DLT is
    // in the calibration frame, rotated from it by the lab tilt, so that the
    // images of a tilted campaign are those of the level one.
    let cams = config.scene.cameras()?;
    let cams: Vec<Pinhole> =
        if level { cams } else { cams.iter().map(|c| c.rotated(&config.lab.world_to_calibration())).collect() };
    let dlts = cams.iter().enumerate().map(|(j, c)| c.dlt(j + 1)).collect::<Result<Vec<_>, _>>()?;

    let lead = config.launch.lead_in_s;
    let mut tracks = Vec::new();
    let mut laser = Vec::new();
    let mut flights = Vec::with_capacity(config.flights as usize);
    for flight in 1..=config.flights {
        let mut rl = stream(config.seed, STREAM_LAUNCH, flight);
        let mut normal = || -> f64 { rl.sample(StandardNormal) };
        let l = &config.launch;
        let (ox, oy) = (l.sigma_offset_m * normal(), l.sigma_offset_m * normal());
        let (tx, ty) = (l.sigma_tilt_rad * normal(), l.sigma_tilt_rad * normal());
        let (wx, wy) = (l.sigma_rate_rad_per_s * normal(), l.sigma_rate_rad_per_s * normal());
        let jitter_seed = stream(config.seed, STREAM_JITTER, flight).random::<u64>();
        let mut launch = hover_launch(&sim, truth, l.hover_z_m, [ox, oy], [tx, ty]);
        launch.angular_velocity_rad_per_s = [wx, wy, 0.0];
        launch.seed = jitter_seed;
        let flown = sim.simulate(&launch, &mut FixedBeam([0.0, 0.0]), None).map_err(sim_err)?;
        let st0 = sim.initial_state(&launch).map_err(sim_err)?;
        let q0 = crate::sim::state::orientation_from_angles(launch.theta_rad, launch.phi_rad, launch.roll_rad);
        let mut start = BodyState { state: st0, orientation: q0 }.advanced(&mass, &gravity, -lead);
        start.state.t_s = -lead;
        let kicks: Vec<Kick> = flown
            .pulses
            .iter()
            .map(|p| Kick { t_s: p.t_s, dp_n_s: Vector3::from(p.dp_n_s), dl_n_m_s: Vector3::from(p.dl_n_m_s) })
            .collect();
        let t_end = flown.summary.duration_s;
        let path = PiecewiseFlight::new(mass, gravity, start, &kicks, t_end)?;
        // The reconstruction must agree with the simulator at every pulse.
        for (k, p) in flown.pulses.iter().enumerate() {
            let before = path.state_before_kick(k + 1).ok_or_else(|| SynthError::Flight {
                flight,
                message: format!("pulse {} is missing from the reconstruction", k + 1),
            })?;
            let dn = (before.pose().axis() - Vector3::from(p.detail.axis)).norm();
            let dx = (before.state.position_m - Vector3::from(p.position_m)).norm();
            if !(dn < 1e-9 && dx < 1e-9) {
                return Err(SynthError::Flight {
                    flight,
                    message: format!(
                        "the reconstructed pose before pulse {} differs from the simulator's (axis {dn:e}, position {dx:e} m)",
                        k + 1
                    ),
                });
            }
        }
        let n_frames = ((t_end + lead) * config.scene.fps_hz * (1.0 - 1e-12)).ceil().max(0.0) as usize;
        let mut rr = stream(config.seed, STREAM_RENDER, flight);
        let obs = render_flight(
            &config.scene,
            &cams,
            &markers,
            &com_body,
            flight,
            FrameClock { t0_s: 0.0, n_frames },
            |t| to_cal(path.state_at(t - lead).pose()),
            &mut rr,
        );
        tracks.extend(obs);
        let mut pulses = Vec::with_capacity(flown.pulses.len());
        for p in &flown.pulses {
            let t = round_to(p.t_s + lead, 1e-9);
            laser.push(crate::tracks::LaserPulse { flight, t_s: t, energy_j: p.energy_j });
            pulses.push(PulseTruth { flight, t_s: t, ..*p });
        }
        flights.push(FlightTruth {
            flight,
            launch: LaunchTruth {
                position_m: launch.position_m,
                velocity_m_per_s: launch.velocity_m_per_s,
                theta_x_rad: tx,
                theta_y_rad: ty,
                theta_rad: launch.theta_rad,
                phi_rad: launch.phi_rad,
                angular_velocity_rad_per_s: launch.angular_velocity_rad_per_s,
                jitter_seed,
            },
            end_reason: flown.summary.reason.as_str().to_string(),
            duration_s: flown.summary.duration_s,
            t_end_s: t_end + lead,
            n_pulses: flown.summary.n_pulses,
            n_frames,
            max_altitude_m: flown.summary.max_altitude_m,
            pulses,
        });
    }
    Ok(SynthExperiment {
        tracks,
        dlts,
        laser,
        truth: SynthTruth {
            format: TRUTH_FORMAT.into(),
            config: config.clone(),
            coefficients: truth.clone(),
            craft,
            cameras: cams,
            flights,
        },
    })
}
