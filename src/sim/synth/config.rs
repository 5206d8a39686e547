//! The settings of a synthetic experiment besides the truth file: the seeded
//! launch distribution, the flight settings handed to the pulsed simulator,
//! and the lab (calibration-frame tilt and beam axis).

use nalgebra::{Rotation3, Vector3};
use serde::{Deserialize, Serialize};

use super::scene::{SceneParams, Shell};
use super::{SynthError, check, invalid};

/// The seeded launch distribution. The launch sequence of the real
/// experiment is skipped: each flight starts hovering at `hover_z_m` (the
/// centre of mass at the pulses of the periodic hover orbit, with the
/// vertical velocity −c0·E_L/(2m) just before the first pulse) with a lateral
/// offset and a tilt drawn from independent Gaussians.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaunchParams {
    /// Height of the centre of mass at the pulses, m.
    pub hover_z_m: f64,
    /// 1σ of the offsets x and y of the centre of mass from the beam axis, m.
    pub sigma_offset_m: f64,
    /// 1σ of the projected tilts θx and θy, rad.
    pub sigma_tilt_rad: f64,
    /// 1σ of the two horizontal components of the launch angular velocity, rad/s.
    pub sigma_rate_rad_per_s: f64,
    /// Recording time before the first pulse, s (the frames that give the
    /// velocity before pulse 1).
    pub lead_in_s: f64,
}

impl Default for LaunchParams {
    fn default() -> Self {
        LaunchParams {
            hover_z_m: 0.06,
            sigma_offset_m: 2.0e-3,
            sigma_tilt_rad: 0.01,
            sigma_rate_rad_per_s: 0.0,
            lead_in_s: 0.04,
        }
    }
}

/// The flight settings handed to the pulsed simulator (besides the craft and
/// laser of the truth file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightParams {
    /// Duration limit, s.
    pub duration_s: f64,
    /// Drop-off radius of the offset from the beam axis, m.
    pub beam_radius_m: f64,
    /// Relative 1σ jitter of the pulse energies.
    pub energy_jitter_rel: f64,
    /// Drop-off when c_m_z·P stays below the weight this long, s. `None`
    /// (default) disables it: with c0·P = m·g any misalignment is below the
    /// weight, and the craft then sinks until it reaches the ground.
    pub low_thrust_time_s: Option<f64>,
    /// Pulse-to-pulse impulse scatter, relative to the hover coupling
    /// ([`crate::sim::pulsed::PulsedConfig::impulse_scatter_rel`]); 0 (the
    /// default, not written) for none.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub impulse_scatter_rel: f64,
    /// Lever arm of the angular part of the scatter, m (written only with scatter).
    #[serde(default = "default_scatter_lever_m", skip_serializing_if = "is_default_lever")]
    pub impulse_scatter_lever_m: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn default_scatter_lever_m() -> f64 {
    0.01
}

fn is_default_lever(v: &f64) -> bool {
    *v == default_scatter_lever_m()
}

impl Default for FlightParams {
    fn default() -> Self {
        FlightParams {
            duration_s: 2.0,
            beam_radius_m: 0.03,
            energy_jitter_rel: 0.03,
            low_thrust_time_s: None,
            impulse_scatter_rel: 0.0,
            impulse_scatter_lever_m: default_scatter_lever_m(),
        }
    }
}

/// Everything `fitcoupling synth` needs besides the truth file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SynthConfig {
    pub flights: u32,
    pub seed: u64,
    pub scene: SceneParams,
    pub launch: LaunchParams,
    pub flight: FlightParams,
    pub shell: Shell,
    /// The calibration frame's tilt and the beam axis; absent from
    /// `truth.json` when level with a vertical beam through the origin.
    #[serde(default, skip_serializing_if = "LabParams::is_level")]
    pub lab: LabParams,
}

/// The lab of a synthetic campaign. The flights are simulated in the *beam
/// frame* B (the beam along +z through the origin, the pulsed simulator's
/// frame, where `truth.json`'s positions and angles are); the cameras stand
/// where the scene puts them in the *world frame* W (level, z up); the DLT
/// coefficients are in the *calibration frame* C, rotated from W by the
/// minimal rotation that takes ẑ to the true up ∝ (tan tilt_x, tan tilt_y, 1)
/// (so a tilted campaign has the level one's images, only its DLT differs).
/// In C the beam is the line through `beam_point_m` along `beam_direction`
/// (default: the origin and the up, i.e. B = W).
/// A point maps as x_C = p + R_CB·x_B, R_CB the inverse of the minimal
/// rotation taking the beam direction to ẑ (the ingest's beam frame,
/// [`crate::lab::BeamFrame`]). A beam that is not along the up gives
/// gravity a lateral part in B ([`crate::sim::pulsed::PulsedConfig::g_lateral_m_s2`]).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabParams {
    /// (tilt_x, tilt_y) of the true up in the calibration frame, rad.
    #[serde(default)]
    pub tilt_rad: [f64; 2],
    /// A point of the beam axis (calibration frame), m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub beam_point_m: Option<[f64; 3]>,
    /// The beam direction (calibration frame; normalised when used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub beam_direction: Option<[f64; 3]>,
}

impl LabParams {
    /// Level, with the beam vertical through the origin: no transform at all.
    pub fn is_level(&self) -> bool {
        *self == LabParams::default()
    }

    /// The true up in the calibration frame.
    pub fn up(&self) -> Vector3<f64> {
        Vector3::new(self.tilt_rad[0].tan(), self.tilt_rad[1].tan(), 1.0).normalize()
    }

    /// The beam axis in the calibration frame (point, unit direction).
    pub fn beam(&self) -> (Vector3<f64>, Vector3<f64>) {
        let p = self.beam_point_m.map_or_else(Vector3::zeros, Vector3::from);
        let d = self.beam_direction.map_or_else(|| self.up(), |d| Vector3::from(d).normalize());
        (p, d)
    }

    /// World (gravity-aligned) frame → calibration frame: the minimal
    /// rotation taking ẑ to the up.
    pub fn world_to_calibration(&self) -> Rotation3<f64> {
        crate::geometry::rotation_to_z(&self.up()).inverse()
    }

    /// Beam frame → calibration frame: (R_CB, p).
    pub fn to_calibration(&self) -> (Rotation3<f64>, Vector3<f64>) {
        let (p, d) = self.beam();
        (crate::geometry::rotation_to_z(&d).inverse(), p)
    }

    /// Gravity in the simulation (beam) frame for |g| = `g`: (g_x, g_y, |g_z|);
    /// exactly (0, 0, g) when no beam direction is given.
    pub fn sim_gravity_m_s2(&self, g: f64) -> [f64; 3] {
        if self.beam_direction.is_none() {
            return [0.0, 0.0, g];
        }
        let (r_cb, _) = self.to_calibration();
        let gb = r_cb.inverse() * (-g * self.up());
        [gb.x, gb.y, -gb.z]
    }
}

impl Default for SynthConfig {
    fn default() -> Self {
        SynthConfig {
            flights: 30,
            seed: 1,
            scene: SceneParams::default(),
            launch: LaunchParams::default(),
            flight: FlightParams::default(),
            shell: Shell::default(),
            lab: LabParams::default(),
        }
    }
}

impl SynthConfig {
    pub fn validate(&self) -> Result<(), SynthError> {
        self.scene.validate()?;
        if self.flights == 0 {
            return Err(invalid("flights", "at least one flight", 0));
        }
        let l = &self.launch;
        check("launch.hover_z_m", l.hover_z_m, l.hover_z_m > 0.0, "a positive height")?;
        check("launch.sigma_offset_m", l.sigma_offset_m, l.sigma_offset_m >= 0.0, "a non-negative width")?;
        check("launch.sigma_tilt_rad", l.sigma_tilt_rad, l.sigma_tilt_rad >= 0.0, "a non-negative width")?;
        check(
            "launch.sigma_rate_rad_per_s",
            l.sigma_rate_rad_per_s,
            l.sigma_rate_rad_per_s >= 0.0,
            "a non-negative width",
        )?;
        check("launch.lead_in_s", l.lead_in_s, l.lead_in_s >= 0.0, "a non-negative time")?;
        let f = &self.flight;
        check("flight.duration_s", f.duration_s, f.duration_s > 0.0, "a positive duration")?;
        check("flight.beam_radius_m", f.beam_radius_m, f.beam_radius_m > 0.0, "a positive radius")?;
        check("flight.energy_jitter_rel", f.energy_jitter_rel, f.energy_jitter_rel >= 0.0, "a non-negative jitter")?;
        check(
            "flight.impulse_scatter_rel",
            f.impulse_scatter_rel,
            f.impulse_scatter_rel >= 0.0,
            "a non-negative relative scatter",
        )?;
        check(
            "flight.impulse_scatter_lever_m",
            f.impulse_scatter_lever_m,
            f.impulse_scatter_lever_m >= 0.0,
            "a non-negative lever arm",
        )?;
        if let Some(t) = f.low_thrust_time_s {
            check("flight.low_thrust_time_s", t, t >= 0.0, "a non-negative time")?;
        }
        for (i, t) in self.lab.tilt_rad.iter().enumerate() {
            check(&format!("lab.tilt_rad[{i}]"), *t, t.abs() < 0.5, "a tilt below 0.5 rad")?;
        }
        if let Some(p) = self.lab.beam_point_m {
            for (i, v) in p.iter().enumerate() {
                check(&format!("lab.beam_point_m[{i}]"), *v, true, "a finite coordinate")?;
            }
        }
        if let Some(d) = self.lab.beam_direction {
            let n = Vector3::from(d).norm();
            if !(n.is_finite() && n > 0.0 && d[2] > 0.0) {
                return Err(invalid("lab.beam_direction", "a non-zero direction with positive z", format!("{d:?}")));
            }
        }
        let s = &self.shell;
        check("shell.apex_height_m", s.apex_height_m, s.apex_height_m > 0.0, "a positive height")?;
        check("shell.aperture_radius_m", s.aperture_radius_m, s.aperture_radius_m > 0.0, "a positive radius")?;
        Ok(())
    }
}
