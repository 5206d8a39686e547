//! The designed beam-positioning controller in the pulsed simulator
//! (paper §4.5 with attitude feedback; the design is
//! [`crate::stability::control`]), and actuator limits for any
//! [`BeamControl`].
//!
//! Before pulse k the craft's lateral position (X, Y) and tilts
//! θx = atan2(−n_x, n_z), θy = atan2(−n_y, n_z) are measured with seeded
//! Gaussian noise (σ = `noise_m` per position axis, `noise_rad` per tilt);
//! the beam is placed at u_k = −G_y·[y_{k−L−1}; y_{k−L}] − G_u·[u_{k−L−1},
//! …, u_{k−1}] ([`MeasurementLaw`]), then clamped to the actuator limits.
//! Until the two delayed measurements exist (k ≤ L) the beam stays at its
//! start position.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::beam::BeamControl;
use crate::sim::SimError;
use crate::sim::state::RigidState;
use crate::stability::control::{MeasurementLaw, N_INPUT, N_OUTPUT};

/// What the beam steering can do: at most `max_step_m` per pulse and at most
/// `max_offset_m` from the lab axis (lengths of the (x, y) vectors;
/// `f64::INFINITY` for no limit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorLimits {
    pub max_step_m: f64,
    pub max_offset_m: f64,
}

impl ActuatorLimits {
    /// No limits.
    pub const NONE: ActuatorLimits = ActuatorLimits { max_step_m: f64::INFINITY, max_offset_m: f64::INFINITY };

    /// Positive limits (infinite allowed); errors name the field.
    pub fn new(max_step_m: f64, max_offset_m: f64) -> Result<Self, SimError> {
        for (field, v) in [("max_step_m", max_step_m), ("max_offset_m", max_offset_m)] {
            if v.is_nan() || v <= 0.0 {
                return Err(SimError::invalid(field, "a positive length (inf for no limit)", v));
            }
        }
        Ok(ActuatorLimits { max_step_m, max_offset_m })
    }

    /// The beam position nearest to `want` reachable from `prev`: the step
    /// shortened to `max_step_m`, then the position to `max_offset_m`.
    pub fn apply(&self, prev: [f64; 2], want: [f64; 2]) -> [f64; 2] {
        let mut d = [want[0] - prev[0], want[1] - prev[1]];
        let step = d[0].hypot(d[1]);
        if step > self.max_step_m {
            let f = self.max_step_m / step;
            d = [d[0] * f, d[1] * f];
        }
        let mut u = [prev[0] + d[0], prev[1] + d[1]];
        let r = u[0].hypot(u[1]);
        if r > self.max_offset_m {
            let f = self.max_offset_m / r;
            u = [u[0] * f, u[1] * f];
        }
        u
    }
}

/// Any beam control held to actuator limits: its wanted position is
/// clamped by [`ActuatorLimits::apply`] from the last applied one (the inner
/// control is not told of the clamp).
#[derive(Debug, Clone)]
pub struct Limited<B> {
    pub inner: B,
    pub limits: ActuatorLimits,
    beam: [f64; 2],
}

impl<B> Limited<B> {
    pub fn new(inner: B, limits: ActuatorLimits, start_xy_m: [f64; 2]) -> Self {
        Limited { inner, limits, beam: start_xy_m }
    }
}

impl<B: BeamControl> BeamControl for Limited<B> {
    fn beam_xy(&mut self, index: u64, t_s: f64, state: &RigidState) -> [f64; 2] {
        let want = self.inner.beam_xy(index, t_s, state);
        self.beam = self.limits.apply(self.beam, want);
        self.beam
    }
}

/// Measurement noise of the designed controller, 1σ per axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasurementNoise {
    pub noise_m: f64,
    pub noise_rad: f64,
}

/// The designed controller for one flight (it keeps state: do not reuse).
#[derive(Debug, Clone)]
pub struct DesignedBeam {
    latency: usize,
    /// G_y row-major, 2 × 8.
    g_y: Vec<f64>,
    /// G_u row-major, 2 × 2(L+1).
    g_u: Vec<f64>,
    noise: MeasurementNoise,
    limits: ActuatorLimits,
    beam: [f64; 2],
    /// y_j at j mod (L+2).
    y_hist: Vec<[f64; N_OUTPUT]>,
    /// u_j at j mod (L+1).
    u_hist: Vec<[f64; N_INPUT]>,
    rng: ChaCha8Rng,
}

impl DesignedBeam {
    pub fn new(
        law: &MeasurementLaw,
        noise: MeasurementNoise,
        limits: ActuatorLimits,
        seed: u64,
        start_xy_m: [f64; 2],
    ) -> Result<Self, SimError> {
        for (field, v) in [("noise_m", noise.noise_m), ("noise_rad", noise.noise_rad)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(SimError::invalid(field, "a finite non-negative number", v));
            }
        }
        if start_xy_m.iter().any(|v| !v.is_finite()) {
            return Err(SimError::invalid("start_xy_m", "finite numbers", format!("{start_xy_m:?}")));
        }
        let l = law.latency_pulses;
        if law.g_y.shape() != (N_INPUT, 2 * N_OUTPUT) || law.g_u.shape() != (N_INPUT, N_INPUT * (l + 1)) {
            return Err(SimError::invalid(
                "control law",
                "G_y of 2×8 and G_u of 2×2(L+1)",
                format!("{:?} and {:?}", law.g_y.shape(), law.g_u.shape()),
            ));
        }
        let row_major = |m: &nalgebra::DMatrix<f64>| m.transpose().as_slice().to_vec();
        Ok(DesignedBeam {
            latency: l,
            g_y: row_major(&law.g_y),
            g_u: row_major(&law.g_u),
            noise,
            limits,
            beam: start_xy_m,
            y_hist: vec![[0.0; N_OUTPUT]; l + 2],
            u_hist: vec![start_xy_m; l + 1],
            rng: ChaCha8Rng::seed_from_u64(seed),
        })
    }

    fn measure(&mut self, state: &RigidState) -> [f64; N_OUTPUT] {
        let n = &state.axis;
        let mut y = [state.position_m.x, state.position_m.y, (-n.x).atan2(n.z), (-n.y).atan2(n.z)];
        let sig = [self.noise.noise_m, self.noise.noise_m, self.noise.noise_rad, self.noise.noise_rad];
        for (v, s) in y.iter_mut().zip(sig) {
            if s > 0.0 {
                let z: f64 = StandardNormal.sample(&mut self.rng);
                *v += s * z;
            }
        }
        y
    }
}

impl BeamControl for DesignedBeam {
    fn beam_xy(&mut self, index: u64, _t_s: f64, state: &RigidState) -> [f64; 2] {
        let (k, l) = (index as usize, self.latency);
        let y = self.measure(state);
        self.y_hist[k % (l + 2)] = y;
        if k > l {
            let (y1, y2) = (self.y_hist[(k - l - 1) % (l + 2)], self.y_hist[(k - l) % (l + 2)]);
            let ny = 2 * N_OUTPUT;
            let nu = N_INPUT * (l + 1);
            let mut want = [0.0; N_INPUT];
            for (r, w) in want.iter_mut().enumerate() {
                let gy = &self.g_y[r * ny..(r + 1) * ny];
                let mut acc: f64 = y1.iter().chain(&y2).zip(gy).map(|(a, g)| a * g).sum();
                let gu = &self.g_u[r * nu..(r + 1) * nu];
                for i in 0..=l {
                    let u = self.u_hist[(k - l - 1 + i) % (l + 1)];
                    acc += gu[N_INPUT * i] * u[0] + gu[N_INPUT * i + 1] * u[1];
                }
                *w = -acc;
            }
            self.beam = self.limits.apply(self.beam, want);
        }
        // u_{k−L−1} is no longer needed: u_k takes its slot.
        self.u_hist[k % (l + 1)] = self.beam;
        self.beam
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_clamp_the_step_then_the_offset() {
        let lim = ActuatorLimits::new(1.0, 2.5).unwrap();
        let u = lim.apply([0.0, 0.0], [3.0, 4.0]);
        assert!((u[0] - 0.6).abs() < 1e-15 && (u[1] - 0.8).abs() < 1e-15, "{u:?}");
        let u = lim.apply([2.0, 0.0], [3.0, 0.0]);
        assert_eq!(u, [2.5, 0.0]);
        assert_eq!(ActuatorLimits::NONE.apply([1.0, 1.0], [-7.0, 9.0]), [-7.0, 9.0]);
        for bad in [0.0, -1.0, f64::NAN] {
            assert!(
                matches!(ActuatorLimits::new(bad, 1.0), Err(SimError::Invalid { field, .. }) if field == "max_step_m")
            );
        }
    }
}
