//! The pulsed 3D simulator ([`crate::sim::PulsedSim`], paper §3.B.3) set up
//! for the studies: launch maps, spin and beam positioning.
//!
//! A launch of a study is at rest at (r0, 0, z0), with the axis tilted by θ0
//! in the x–z plane (θx = θ0, θy = 0), optionally spinning about its axis.
//! The coupling model is the file's, with the hover default c_m_z = m·g/P_file
//! when the file has no axial field ([`super::StudySetup`]); at the higher
//! power of Fig. 6 (5 kW against the hover's 2.75 kW) the craft lifts off.

use super::map::{Cell, CellResult};
use super::{StudiesError, StudySetup, positive};
use crate::sim::{BeamFeedback, FlightOutcome, Launch, PulsedConfig, PulsedSim};

/// Revolutions per minute → rad/s.
pub fn rpm_to_rad_per_s(rpm: f64) -> f64 {
    rpm * std::f64::consts::TAU / 60.0
}

/// Laser, duration and drop-off settings of the pulsed studies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PulsedMapOptions {
    /// Mean laser power P, W.
    pub power_w: f64,
    /// Pulse energy E_L, J (f = P/E_L).
    pub energy_j: f64,
    /// Simulated time per launch, s.
    pub duration_s: f64,
    /// Drop-off radius, m.
    pub beam_radius_m: f64,
    /// Relative 1σ pulse-energy jitter (seeded per cell), 0 for none.
    pub jitter_rel: f64,
    /// Launch altitude, m.
    pub z0_m: f64,
    /// Axial spin rate, rpm.
    pub spin_rpm: f64,
    /// Drop-off when c_m_z·P < m·g for this long, s.
    pub low_thrust_time_s: f64,
}

impl PulsedMapOptions {
    /// Fig. 6: P = 5 kW, E_L = 100 J (f = 50 Hz), t_s = 5 s, launch from the
    /// ground, no spin, the default beam radius.
    pub fn fig6() -> Self {
        PulsedMapOptions {
            power_w: 5000.0,
            energy_j: 100.0,
            duration_s: 5.0,
            beam_radius_m: super::DEFAULT_BEAM_RADIUS_M,
            jitter_rel: 0.0,
            z0_m: 0.0,
            spin_rpm: 0.0,
            low_thrust_time_s: 0.1,
        }
    }

    /// The hover experiment (§3.A.1): the file's laser, launched at the
    /// hover altitude of about 6 cm. The hover thrust balances the weight
    /// exactly on axis, so any offset makes c_m_z·P fall below m·g; the
    /// low-thrust criterion is therefore switched off (set beyond the flight
    /// time) and a craft that loses thrust drops off when it reaches the
    /// ground.
    pub fn hover(setup: &StudySetup, duration_s: f64) -> Self {
        PulsedMapOptions {
            power_w: setup.drive.power_w,
            energy_j: setup.pulse_energy_j,
            duration_s,
            z0_m: 0.06,
            low_thrust_time_s: duration_s + 1.0,
            ..Self::fig6()
        }
    }
}

/// The pulsed simulator with the study's launch conventions.
#[derive(Debug, Clone, PartialEq)]
pub struct PulsedMap {
    pub sim: PulsedSim,
    pub opts: PulsedMapOptions,
}

impl PulsedMap {
    pub fn new(setup: &StudySetup, opts: &PulsedMapOptions) -> Result<Self, StudiesError> {
        positive("power_W", opts.power_w)?;
        positive("energy_J", opts.energy_j)?;
        let mut cfg = PulsedConfig::new(
            setup.drive.mass_kg,
            setup.drive.inertia_kg_m2,
            opts.energy_j,
            opts.power_w / opts.energy_j,
        );
        cfg.inertia_axial_kg_m2 = Some(setup.inertia_axial_kg_m2);
        cfg.energy_jitter_rel = opts.jitter_rel;
        cfg.duration_s = opts.duration_s;
        cfg.beam_radius_m = opts.beam_radius_m;
        cfg.low_thrust_time_s = opts.low_thrust_time_s;
        if !(opts.z0_m.is_finite() && opts.z0_m >= 0.0) {
            return Err(super::invalid("z0_m", "a finite launch altitude ≥ 0", opts.z0_m));
        }
        if !opts.spin_rpm.is_finite() {
            return Err(super::invalid("spin_rpm", "a finite spin rate", opts.spin_rpm));
        }
        let sim = PulsedSim::new(&setup.model, &cfg)?;
        Ok(PulsedMap { sim, opts: *opts })
    }

    /// The launch of a study: at rest at (r0, 0, z0), θx = θ0.
    pub fn launch(&self, r0_m: f64, theta0_rad: f64, seed: u64) -> Launch {
        let mut l = Launch::at_rest_xy([r0_m, 0.0, self.opts.z0_m], theta0_rad, 0.0);
        l.spin_rad_per_s = rpm_to_rad_per_s(self.opts.spin_rpm);
        l.seed = seed;
        l
    }

    /// One flight with the beam fixed on the z axis.
    pub fn summary(&self, r0_m: f64, theta0_rad: f64, seed: u64) -> Result<FlightOutcome, StudiesError> {
        Ok(self.sim.flight_summary(&self.launch(r0_m, theta0_rad, seed))?)
    }

    /// One flight with beam-positioning feedback (§4.5): the beam follows the
    /// lateral position measured with noise σ = `noise_m`, `latency` pulses
    /// late, by the fraction `gain` per pulse ([`BeamFeedback`]).
    pub fn summary_with_feedback(
        &self,
        r0_m: f64,
        theta0_rad: f64,
        seed: u64,
        gain: f64,
        latency_pulses: usize,
        noise_m: f64,
    ) -> Result<FlightOutcome, StudiesError> {
        // The measurement noise gets its own stream, derived from the seed.
        let mut fb = BeamFeedback::new(gain, latency_pulses, noise_m, super::map::cell_seed(seed, 1), [0.0, 0.0])?;
        Ok(self.sim.flight_summary_with(&self.launch(r0_m, theta0_rad, seed), &mut fb)?)
    }

    /// The map cell: duration, maximum altitude, pulses and reason.
    pub fn cell(&self, c: &Cell) -> Result<CellResult, StudiesError> {
        Ok(cell_result(&self.summary(c.r0_m, c.theta0_rad, c.seed)?))
    }

    /// [`PulsedMap::cell`] of several cells at once (the same results, bit for
    /// bit), with the flights interleaved ([`crate::sim::PulsedSim::flight_summaries`]):
    /// the fast path of the launch maps.
    pub fn cells(&self, cells: &[Cell]) -> Result<Vec<CellResult>, StudiesError> {
        let launches: Vec<_> = cells.iter().map(|c| self.launch(c.r0_m, c.theta0_rad, c.seed)).collect();
        self.sim.flight_summaries(&launches).into_iter().map(|s| Ok(cell_result(&s?))).collect()
    }
}

fn cell_result(s: &FlightOutcome) -> CellResult {
    CellResult {
        duration_s: s.duration_s,
        max_altitude_m: s.max_altitude_m,
        pulses: u32::try_from(s.n_pulses).unwrap_or(u32::MAX),
        reason: s.reason,
        quasi_duration_s: f64::NAN,
    }
}
