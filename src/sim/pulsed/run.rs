//! The pulsed simulator ([`PulsedSim`]): the checked configuration, the
//! pulse loop (one pulse and the exact ballistic segment after it), the
//! recording path and the lockstep fast path of the launch maps.

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::beam::{BeamControl, FixedBeam};
use super::config::{Launch, PulsedConfig};
use super::kernel::{AnyKernel, Kernel};
use super::record::{Flight, NoObserver, Observer, Recorder};
use super::{DropReason, FlightOutcome};
use crate::coeffs::CoefficientFile;
use crate::coupling::CouplingModel;
use crate::geometry::Attitude;
use crate::sim::SimError;
use crate::sim::state::{Gravity, MassProperties, RigidState, orientation_from_angles};

/// The prepared simulator: a coupling model and a configuration, checked and
/// turned into the constants of the inner loop.
#[derive(Debug, Clone, PartialEq)]
pub struct PulsedSim {
    config: PulsedConfig,
    mass: MassProperties,
    kernel: AnyKernel,
    period_s: f64,
    n_max: u64,
    weight_threshold_n: f64,
    /// c_ref = m·g/P of the impulse scatter, N·s/J.
    scatter_ref: f64,
}

/// The allocation-free fast path: [`PulsedSim::flight_summary`].
pub fn flight_summary(sim: &PulsedSim, launch: &Launch) -> Result<FlightOutcome, SimError> {
    sim.flight_summary(launch)
}

impl PulsedSim {
    /// Prepare a simulator. The plane model is used when present, else the
    /// x/y model; with neither, the lateral and angular couplings are zero.
    pub fn new(model: &CouplingModel, config: &PulsedConfig) -> Result<Self, SimError> {
        config.validate()?;
        let kernel = AnyKernel::new(model, config.c_m_z_fallback.unwrap_or_else(|| config.hover_c_m_z()))?;
        let mass = MassProperties {
            mass_kg: config.mass_kg,
            inertia_transverse_kg_m2: config.inertia_transverse_kg_m2,
            inertia_axial_kg_m2: config.inertia_axial_kg_m2.unwrap_or(config.inertia_transverse_kg_m2),
        };
        let n_max = ((config.duration_s * config.rep_rate_hz) * (1.0 - 1e-12)).ceil() as u64;
        Ok(PulsedSim {
            config: config.clone(),
            mass,
            kernel,
            period_s: 1.0 / config.rep_rate_hz,
            n_max,
            weight_threshold_n: config.mass_kg * config.g_m_s2 * (1.0 - 1e-12),
            scatter_ref: config.hover_c_m_z(),
        })
    }

    /// From a coefficient file: its coupling model and [`PulsedConfig::from_coefficients`].
    pub fn from_coefficients(file: &CoefficientFile) -> Result<Self, SimError> {
        PulsedSim::new(&file.coupling_model(), &PulsedConfig::from_coefficients(file)?)
    }

    pub fn config(&self) -> &PulsedConfig {
        &self.config
    }

    /// The mass properties in use (J_a = J_t when the file has none).
    pub fn mass_properties(&self) -> MassProperties {
        self.mass
    }

    /// Gravity in the simulation frame ([`PulsedConfig::g_m_s2`] and
    /// [`PulsedConfig::g_lateral_m_s2`]).
    pub fn gravity(&self) -> Gravity {
        Gravity { g_m_s2: self.config.g_m_s2, lateral_m_s2: self.config.g_lateral_m_s2 }
    }

    /// Maximum number of pulses, ⌈t_s·f⌉.
    pub fn max_pulses(&self) -> u64 {
        self.n_max
    }

    /// The state at launch, before the first pulse; checks the launch.
    pub fn initial_state(&self, launch: &Launch) -> Result<RigidState, SimError> {
        let all = launch
            .position_m
            .iter()
            .chain(&launch.velocity_m_per_s)
            .chain(&launch.angular_velocity_rad_per_s)
            .chain([&launch.theta_rad, &launch.phi_rad, &launch.roll_rad, &launch.spin_rad_per_s]);
        for v in all {
            if !v.is_finite() {
                return Err(SimError::invalid("launch", "finite numbers", format!("{launch:?}")));
            }
        }
        if launch.position_m[2] < 0.0 {
            return Err(SimError::invalid("launch.position_m[2]", "z ≥ 0 (above the ground)", launch.position_m[2]));
        }
        let n = Attitude::axis_from_theta_phi(launch.theta_rad, launch.phi_rad);
        let omega = Vector3::from(launch.angular_velocity_rad_per_s) + n * launch.spin_rad_per_s;
        if self.config.inertia_axial_kg_m2.is_none() && omega.dot(&n).abs() > 0.0 {
            return Err(SimError::Missing {
                field: "craft.inertia_axial_kg_m2".into(),
                why: "a launch spins about the symmetry axis".into(),
            });
        }
        Ok(RigidState {
            t_s: 0.0,
            position_m: Vector3::from(launch.position_m),
            velocity_m_per_s: Vector3::from(launch.velocity_m_per_s),
            axis: n,
            angular_momentum: self.mass.angular_momentum(&omega, &n),
        })
    }

    /// Duration, maximum altitude and drop-off reason of one flight with the
    /// beam fixed at [`PulsedConfig::beam_xy_m`]; no allocation.
    pub fn flight_summary(&self, launch: &Launch) -> Result<FlightOutcome, SimError> {
        self.flight_summary_with(launch, &mut FixedBeam(self.config.beam_xy_m))
    }

    /// [`PulsedSim::flight_summary`] with a beam controller.
    pub fn flight_summary_with<B: BeamControl>(
        &self,
        launch: &Launch,
        beam: &mut B,
    ) -> Result<FlightOutcome, SimError> {
        let st = self.initial_state(launch)?;
        Ok(match &self.kernel {
            AnyKernel::Plane(k) => self.run(k, st, launch.seed, beam, &mut NoObserver),
            AnyKernel::Xy(k) => self.run(k, st, launch.seed, beam, &mut NoObserver),
        })
    }

    /// The flight with every pulse recorded and, when `fps` is given, frames
    /// at t = j/fps (exact propagation between pulses).
    pub fn simulate<B: BeamControl>(
        &self,
        launch: &Launch,
        beam: &mut B,
        fps: Option<f64>,
    ) -> Result<Flight, SimError> {
        if let Some(f) = fps
            && !(f.is_finite() && f > 0.0)
        {
            return Err(SimError::invalid("fps", "a finite positive frame rate", f));
        }
        let st = self.initial_state(launch)?;
        let q = orientation_from_angles(launch.theta_rad, launch.phi_rad, launch.roll_rad);
        let mut rec = Recorder::new(self.mass, self.gravity(), fps, q, self.config.beam_xy_m, self.n_max);
        let summary = match &self.kernel {
            AnyKernel::Plane(k) => self.run(k, st, launch.seed, beam, &mut rec),
            AnyKernel::Xy(k) => self.run(k, st, launch.seed, beam, &mut rec),
        };
        Ok(rec.into_flight(summary))
    }

    /// The loop state of one flight at its launch.
    fn lane(&self, st: RigidState, seed: u64) -> Lane {
        let noisy = self.config.energy_jitter_rel > 0.0 || self.config.impulse_scatter_rel > 0.0;
        let rng = noisy.then(|| ChaCha8Rng::seed_from_u64(seed));
        Lane { z_max: st.position_m.z, st, rng, low_since: f64::NAN, k: 0 }
    }

    /// The inner loop, monomorphised per kernel, beam controller and observer.
    #[inline(always)]
    fn run<K: Kernel, B: BeamControl, O: Observer>(
        &self,
        kernel: &K,
        st: RigidState,
        seed: u64,
        beam: &mut B,
        obs: &mut O,
    ) -> FlightOutcome {
        let mut lane = self.lane(st, seed);
        let reason = loop {
            if let Some(r) = self.step(kernel, &mut lane, beam, obs) {
                break r;
            }
        };
        if O::ACTIVE {
            obs.end(&lane.st);
        }
        lane.summary(reason)
    }

    /// Several flights with the beam fixed at [`PulsedConfig::beam_xy_m`]:
    /// the results of [`PulsedSim::flight_summary`] for each launch, bit for
    /// bit, in order. The flights are advanced [`LANES`] at a time in
    /// lockstep, one pulse each per round: a single flight is a chain of
    /// dependent operations (atan2, the Lorentz divisions, sin/cos of the
    /// precession), and interleaving independent chains lets the CPU overlap
    /// them (the launch maps' fast path).
    pub fn flight_summaries(&self, launches: &[Launch]) -> Vec<Result<FlightOutcome, SimError>> {
        let mut out = Vec::with_capacity(launches.len());
        for chunk in launches.chunks(LANES) {
            match &self.kernel {
                AnyKernel::Plane(k) => self.lockstep(k, chunk, &mut out),
                AnyKernel::Xy(k) => self.lockstep(k, chunk, &mut out),
            }
        }
        out
    }

    fn lockstep<K: Kernel>(&self, kernel: &K, chunk: &[Launch], out: &mut Vec<Result<FlightOutcome, SimError>>) {
        let mut lanes: [Option<Lane>; LANES] = Default::default();
        let mut results: [Option<Result<FlightOutcome, SimError>>; LANES] = Default::default();
        for (i, l) in chunk.iter().enumerate().take(LANES) {
            match self.initial_state(l) {
                Ok(st) => lanes[i] = Some(self.lane(st, l.seed)),
                Err(e) => results[i] = Some(Err(e)),
            }
        }
        let mut beam = FixedBeam(self.config.beam_xy_m);
        let mut active = lanes.iter().filter(|l| l.is_some()).count();
        while active > 0 {
            for (slot, result) in lanes.iter_mut().zip(results.iter_mut()) {
                let Some(lane) = slot.as_mut() else { continue };
                if let Some(r) = self.step(kernel, lane, &mut beam, &mut NoObserver) {
                    *result = Some(Ok(lane.summary(r)));
                    *slot = None;
                    active -= 1;
                }
            }
        }
        for r in results.into_iter().take(chunk.len()) {
            // Every lane of the chunk ends with a result or its launch error.
            out.push(r.unwrap_or_else(|| Err(SimError::invalid("lockstep lane", "a finished flight", "none"))));
        }
    }

    /// One pulse and the ballistic segment after it; `Some(reason)` when the
    /// flight ends (before the pulse, or on the ground during the segment).
    #[inline(always)]
    fn step<K: Kernel, B: BeamControl, O: Observer>(
        &self,
        kernel: &K,
        lane: &mut Lane,
        beam: &mut B,
        obs: &mut O,
    ) -> Option<DropReason> {
        let cfg = &self.config;
        let g = cfg.g_m_s2;
        let jt = self.mass.inertia_transverse_kg_m2;
        let Lane { st, rng, z_max, low_since, k } = lane;
        if *k >= self.n_max {
            return Some(DropReason::Duration);
        }
        let t_k = st.t_s;
        let b = beam.beam_xy(*k, t_k, st);
        let ox = st.position_m.x - b[0];
        let oy = st.position_m.y - b[1];
        if ox * ox + oy * oy > cfg.beam_radius_m * cfg.beam_radius_m {
            return Some(DropReason::OffBeam);
        }
        let mut c = kernel.eval(&st.axis, ox, oy);
        // The low-thrust drop-off looks at the beam acceptance only (c_m_z
        // before its altitude factor): thrust lost to altitude is what holds
        // the craft at its equilibrium altitude, not a drop-off.
        if c.cm[2] * cfg.power_w() < self.weight_threshold_n {
            if low_since.is_nan() {
                *low_since = t_k;
            }
            // (a rounding allowance of 1e-9 period on the pulse times)
            if t_k - *low_since >= cfg.low_thrust_time_s - 1e-9 * self.period_s {
                return Some(DropReason::LowThrust);
            }
        } else {
            *low_since = f64::NAN;
        }
        c.cm[2] = kernel.axial().at_altitude(c.cm[2], st.position_m.z);
        let e0 = cfg.pulse_energy_j;
        let energy = match rng.as_mut() {
            None => e0,
            Some(r) => {
                let e = if cfg.energy_jitter_rel > 0.0 {
                    let z: f64 = StandardNormal.sample(r);
                    (e0 * (1.0 + cfg.energy_jitter_rel * z)).max(0.0)
                } else {
                    e0
                };
                if cfg.impulse_scatter_rel > 0.0 {
                    let s = cfg.impulse_scatter_rel * self.scatter_ref;
                    for v in c.cm.iter_mut() {
                        let z: f64 = StandardNormal.sample(r);
                        *v += s * z;
                    }
                    for v in c.cl.iter_mut() {
                        let z: f64 = StandardNormal.sample(r);
                        *v += s * cfg.impulse_scatter_lever_m * z;
                    }
                }
                e
            }
        };
        if O::ACTIVE {
            obs.pulse(*k, st, b, &c, energy);
        }
        let dv = energy * (1.0 / self.mass.mass_kg);
        st.velocity_m_per_s.x += c.cm[0] * dv;
        st.velocity_m_per_s.y += c.cm[1] * dv;
        st.velocity_m_per_s.z += c.cm[2] * dv;
        st.angular_momentum.x += c.cl[0] * energy;
        st.angular_momentum.y += c.cl[1] * energy;
        *k += 1;
        // The ballistic segment up to the next pulse or the duration limit.
        let t_stop = if *k >= self.n_max { cfg.duration_s } else { *k as f64 * self.period_s };
        let dt = t_stop - t_k;
        let (z, vz) = (st.position_m.z, st.velocity_m_per_s.z);
        let z_end = z + vz * dt - 0.5 * g * dt * dt;
        if vz > 0.0 && vz < g * dt {
            *z_max = z_max.max(z + 0.5 * vz * vz / g);
        }
        if z_end < 0.0 {
            let tau = ground_time(z, vz, g, dt);
            if O::ACTIVE {
                obs.segment(st, tau);
            }
            st.drift(tau, g, jt);
            st.drift_lateral(tau, cfg.g_lateral_m_s2);
            st.t_s = t_k + tau;
            st.position_m.z = 0.0;
            return Some(DropReason::Ground);
        }
        if O::ACTIVE {
            obs.segment(st, dt);
        }
        st.drift(dt, g, jt);
        st.drift_lateral(dt, cfg.g_lateral_m_s2);
        st.t_s = t_stop;
        *z_max = z_max.max(st.position_m.z);
        None
    }
}

/// Flights advanced together by [`PulsedSim::flight_summaries`].
pub const LANES: usize = 4;

/// The pulse-loop state of one flight.
struct Lane {
    st: RigidState,
    rng: Option<ChaCha8Rng>,
    z_max: f64,
    low_since: f64,
    k: u64,
}

impl Lane {
    fn summary(&self, reason: DropReason) -> FlightOutcome {
        FlightOutcome { duration_s: self.st.t_s, max_altitude_m: self.z_max, reason, n_pulses: self.k }
    }
}

/// First τ in (0, dt] with z + vz·τ − ½gτ² = 0, given z ≥ 0 and a negative
/// end value.
#[inline]
fn ground_time(z: f64, vz: f64, g: f64, dt: f64) -> f64 {
    let tau = if g > 0.0 {
        // Larger root of ½gτ² − vz·τ − z = 0; stable form.
        let disc = (vz * vz + 2.0 * g * z).sqrt();
        if vz >= 0.0 { (vz + disc) / g } else { 2.0 * z / (disc - vz) }
    } else {
        -z / vz
    };
    tau.clamp(0.0, dt)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ground_time_is_the_root_of_the_parabola() {
        for (z, vz, g, dt) in
            [(0.3, 2.0, 9.8, 1.0), (0.3, -2.0, 9.8, 1.0), (1e-3, -1e-4, 9.8, 0.04), (0.5, -1.0, 0.0, 1.0)]
        {
            let tau = ground_time(z, vz, g, dt);
            let at = z + vz * tau - 0.5 * g * tau * tau;
            assert!(at.abs() < 1e-15, "z({tau}) = {at}");
            assert!(tau > 0.0 && tau <= dt);
        }
    }
}
