//! Settings of a pulsed simulation: the craft, the laser and the drop-off
//! limits ([`PulsedConfig`]) and the initial conditions of one flight
//! ([`Launch`]).

use serde::Serialize;

use crate::coeffs::CoefficientFile;
use crate::geometry::Attitude;
use crate::sim::SimError;
use crate::units::G0_M_S2;

/// Craft, laser and drop-off settings of a pulsed simulation, SI.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PulsedConfig {
    pub mass_kg: f64,
    /// J_t, kg·m².
    pub inertia_transverse_kg_m2: f64,
    /// J_a, kg·m². Required only when a launch has spin (or an axial
    /// angular-velocity component); otherwise J_a only sets the body's roll
    /// about its own axis in recorded frames, and J_a = J_t is used.
    pub inertia_axial_kg_m2: Option<f64>,
    /// Nominal pulse energy E_L, J.
    #[serde(rename = "pulse_energy_J")]
    pub pulse_energy_j: f64,
    /// Repetition rate f, Hz.
    #[serde(rename = "rep_rate_Hz")]
    pub rep_rate_hz: f64,
    /// Relative 1σ jitter of the pulse energy (Gaussian, seeded by
    /// [`Launch::seed`], energies clipped at 0); 0 for none.
    pub energy_jitter_rel: f64,
    /// Pulse-to-pulse process scatter of the impulse, relative (Gaussian,
    /// seeded by [`Launch::seed`], independent between pulses; 0 for none):
    /// each pulse's Δp/E gets noise of 1σ = `impulse_scatter_rel`·c_ref on
    /// each lab component, and ΔL/E gets 1σ = `impulse_scatter_rel`·c_ref·
    /// `impulse_scatter_lever_m` on each horizontal component, with
    /// c_ref = m·g/P the hover coupling: a thrust direction that wanders by
    /// `impulse_scatter_rel` rad and a thrust centre by that fraction of the
    /// lever arm. No coupling model holds this part.
    pub impulse_scatter_rel: f64,
    /// Lever arm of the angular scatter, m.
    pub impulse_scatter_lever_m: f64,
    /// Gravity along −z, m/s².
    pub g_m_s2: f64,
    /// Lateral (x, y) components of gravity, m/s²: a beam (the z axis) that is
    /// not vertical (`fitcoupling synth --beam-axis`). Zero by
    /// default, and then the flight is bit-identical to the vertical beam's.
    /// The recorded frames of [`super::PulsedSim::simulate`] move under it too
    /// ([`crate::sim::state::BodyState::advanced`]).
    pub g_lateral_m_s2: [f64; 2],
    /// c_m_z (N·s/J) used when the model has no axial field; `None` means the
    /// hover value m·g/P.
    pub c_m_z_fallback: Option<f64>,
    /// Duration limit t_s, s; pulses are fired at t_k = k/f < t_s.
    pub duration_s: f64,
    /// Drop-off when the lateral offset from the beam axis exceeds this, m
    /// (∞: never).
    pub beam_radius_m: f64,
    /// Drop-off when c_m_z·P < m·g at every pulse for this long, s (0: at
    /// the first such pulse; ∞: never); c_m_z without its altitude factor.
    pub low_thrust_time_s: f64,
    /// Beam axis (x, y) for [`super::PulsedSim::flight_summary`], m.
    pub beam_xy_m: [f64; 2],
}

impl PulsedConfig {
    /// Defaults for everything but the craft and the laser: no jitter,
    /// standard gravity, hover c_m_z fallback, 5 s, 50 mm beam radius, 0.1 s
    /// of low thrust, beam on the z axis.
    pub fn new(mass_kg: f64, inertia_transverse_kg_m2: f64, pulse_energy_j: f64, rep_rate_hz: f64) -> Self {
        PulsedConfig {
            mass_kg,
            inertia_transverse_kg_m2,
            inertia_axial_kg_m2: None,
            pulse_energy_j,
            rep_rate_hz,
            energy_jitter_rel: 0.0,
            impulse_scatter_rel: 0.0,
            impulse_scatter_lever_m: 0.01,
            g_m_s2: G0_M_S2,
            g_lateral_m_s2: [0.0, 0.0],
            c_m_z_fallback: None,
            duration_s: 5.0,
            beam_radius_m: 0.05,
            low_thrust_time_s: 0.1,
            beam_xy_m: [0.0, 0.0],
        }
    }

    /// Craft and laser from a coefficient file (`$.craft`, `$.laser`), the rest
    /// as in [`PulsedConfig::new`].
    pub fn from_coefficients(file: &CoefficientFile) -> Result<Self, SimError> {
        let craft = file.require_craft("the pulsed simulation needs the craft's mass and inertia")?;
        let laser = file.require_laser("the pulsed simulation needs the pulse energy and rate")?;
        let mut c =
            PulsedConfig::new(craft.mass_kg, craft.inertia_transverse_kg_m2, laser.pulse_energy_j, laser.rep_rate_hz);
        c.inertia_axial_kg_m2 = craft.inertia_axial_kg_m2;
        c.validate()?;
        Ok(c)
    }

    /// Nominal mean power P = E_L·f, W.
    pub fn power_w(&self) -> f64 {
        self.pulse_energy_j * self.rep_rate_hz
    }

    /// The hover coupling m·g/P, N·s/J.
    pub fn hover_c_m_z(&self) -> f64 {
        self.mass_kg * self.g_m_s2 / self.power_w()
    }

    /// Check every setting; errors name the field.
    pub fn validate(&self) -> Result<(), SimError> {
        let pos = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 { Ok(()) } else { Err(SimError::invalid(field, "a finite positive number", v)) }
        };
        let nonneg = |field: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(SimError::invalid(field, "a finite non-negative number", v))
            }
        };
        pos("mass_kg", self.mass_kg)?;
        pos("inertia_transverse_kg_m2", self.inertia_transverse_kg_m2)?;
        if let Some(ja) = self.inertia_axial_kg_m2 {
            pos("inertia_axial_kg_m2", ja)?;
        }
        pos("pulse_energy_J", self.pulse_energy_j)?;
        pos("rep_rate_Hz", self.rep_rate_hz)?;
        nonneg("energy_jitter_rel", self.energy_jitter_rel)?;
        nonneg("impulse_scatter_rel", self.impulse_scatter_rel)?;
        nonneg("impulse_scatter_lever_m", self.impulse_scatter_lever_m)?;
        nonneg("g_m_s2", self.g_m_s2)?;
        for (i, v) in self.g_lateral_m_s2.iter().enumerate() {
            if !v.is_finite() {
                return Err(SimError::invalid(&format!("g_lateral_m_s2[{i}]"), "a finite number", v));
            }
        }
        if let Some(c) = self.c_m_z_fallback
            && !c.is_finite()
        {
            return Err(SimError::invalid("c_m_z_fallback", "a finite number or null (hover)", c));
        }
        pos("duration_s", self.duration_s)?;
        if self.beam_radius_m.is_nan() || self.beam_radius_m <= 0.0 {
            return Err(SimError::invalid("beam_radius_m", "a positive number (inf for no limit)", self.beam_radius_m));
        }
        if self.low_thrust_time_s.is_nan() || self.low_thrust_time_s < 0.0 {
            return Err(SimError::invalid(
                "low_thrust_time_s",
                "a non-negative time (inf for never)",
                self.low_thrust_time_s,
            ));
        }
        for (i, v) in self.beam_xy_m.iter().enumerate() {
            if !v.is_finite() {
                return Err(SimError::invalid(&format!("beam_xy_m[{i}]"), "a finite number", v));
            }
        }
        Ok(())
    }
}

/// Initial conditions of one flight, SI, lab frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Launch {
    /// Centre-of-mass position, m (z ≥ 0).
    pub position_m: [f64; 3],
    pub velocity_m_per_s: [f64; 3],
    /// Inclination θ0 of the symmetry axis, rad.
    pub theta_rad: f64,
    /// Azimuth φ0 of the plane of inclination, rad.
    pub phi_rad: f64,
    /// Roll of the body about its own axis (affects only marker positions), rad.
    pub roll_rad: f64,
    /// Lab-frame angular velocity, rad/s (the spin below is added along n).
    pub angular_velocity_rad_per_s: [f64; 3],
    /// Axial spin rate ω_s about n, rad/s; adds J_a·ω_s·n to L.
    pub spin_rad_per_s: f64,
    /// Seed of the pulse-energy jitter.
    pub seed: u64,
}

impl Default for Launch {
    fn default() -> Self {
        Launch {
            position_m: [0.0; 3],
            velocity_m_per_s: [0.0; 3],
            theta_rad: 0.0,
            phi_rad: 0.0,
            roll_rad: 0.0,
            angular_velocity_rad_per_s: [0.0; 3],
            spin_rad_per_s: 0.0,
            seed: 0,
        }
    }
}

impl Launch {
    /// At rest at `position_m`, axis inclined by θ0 in the direction φ0.
    pub fn at_rest(position_m: [f64; 3], theta_rad: f64, phi_rad: f64) -> Self {
        Launch { position_m, theta_rad, phi_rad, ..Default::default() }
    }

    /// At rest, with the axis given by its projected angles θx, θy.
    pub fn at_rest_xy(position_m: [f64; 3], theta_x_rad: f64, theta_y_rad: f64) -> Self {
        let n = Attitude::axis_from_theta_xy(theta_x_rad, theta_y_rad);
        let a = Attitude::from_axis(&n);
        Launch::at_rest(position_m, a.theta_rad, a.phi_rad)
    }
}
