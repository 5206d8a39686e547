//! A simulated pulsed flight seen by two cameras, with the truth behind it:
//! ballistic centre of mass and constant angular velocity ω ⊥ n between
//! pulses, known impulses Δp and transverse ΔL at the pulse times, both
//! cameras rendered at `fps` with Gaussian pixel noise. Shared by
//! tests/it/ingest_core.rs and benches/ingest.rs.

use fitcoupling::camera::{Dlt, Rig};
use fitcoupling::craft::Craft;
use fitcoupling::ingest::{LaserPulse, Observation2d};
use nalgebra::{Rotation3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

pub const G: f64 = 9.80665;

/// Two cameras ≈ 1 m from the craft, 90° apart, f = 2000 px.
pub fn rig() -> Rig {
    let target = Vector3::new(0.0, 0.0, 0.06);
    Rig::new(vec![
        Dlt::look_at(Vector3::new(1.0, 0.05, 0.10), target, Vector3::z(), 2000.0, [512.0, 512.0]).unwrap(),
        Dlt::look_at(Vector3::new(-0.05, 1.0, 0.12), target, Vector3::z(), 2000.0, [512.0, 512.0]).unwrap(),
    ])
}

/// The true impulse and pre-pulse state of one pulse.
#[derive(Debug, Clone, Copy)]
pub struct TruePulse {
    pub flight: u32,
    pub t_s: f64,
    pub dp: Vector3<f64>,
    pub dl: Vector3<f64>,
    pub com: Vector3<f64>,
    pub axis: Vector3<f64>,
}

pub struct SimFlight {
    pub craft: Craft,
    pub rig: Rig,
    pub tracks: Vec<Observation2d>,
    pub log: Vec<LaserPulse>,
    pub truth: Vec<TruePulse>,
    /// True body → lab rotation and CoM at every frame time (frame order, all flights).
    pub states: Vec<(u32, f64, Rotation3<f64>, Vector3<f64>)>,
}

#[derive(Debug, Clone, Copy)]
pub struct SimOptions {
    pub flights: u32,
    pub pulses_per_flight: usize,
    pub fps: f64,
    pub rep_rate_hz: f64,
    pub energy_j: f64,
    pub noise_px: f64,
    /// First pulse time after the first frame, s.
    pub phase_s: f64,
    /// Camera 2 exposes this much later than the nominal frame time, s.
    pub camera2_lag_s: f64,
    pub seed: u64,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            flights: 1,
            pulses_per_flight: 10,
            fps: 500.0,
            rep_rate_hz: 25.0,
            energy_j: 110.0,
            noise_px: 0.3,
            phase_s: 0.0213,
            camera2_lag_s: 0.0,
            seed: 1,
        }
    }
}

/// Piecewise free flight of one craft: state at the start of each segment.
struct Segment {
    t0: f64,
    x0: Vector3<f64>,
    v0: Vector3<f64>,
    r0: Rotation3<f64>,
    w: Vector3<f64>,
}

impl Segment {
    fn at(&self, t: f64) -> (Vector3<f64>, Rotation3<f64>) {
        let tau = t - self.t0;
        let x = self.x0 + self.v0 * tau - Vector3::new(0.0, 0.0, 0.5 * G * tau * tau);
        (x, Rotation3::from_scaled_axis(self.w * tau) * self.r0)
    }
}

pub fn simulate(o: &SimOptions) -> SimFlight {
    let craft = Craft::paper_hover();
    let rig = rig();
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed);
    let unit = Normal::new(0.0, 1.0).unwrap();
    let noise = Normal::new(0.0, o.noise_px.max(1e-300)).unwrap();
    let body: Vec<(String, Vector3<f64>)> =
        craft.markers_m.iter().map(|(k, v)| (k.clone(), Vector3::from(*v) - Vector3::from(craft.com_m))).collect();
    let (m, jt) = (craft.mass_kg, craft.inertia_transverse_kg_m2);
    let period = 1.0 / o.rep_rate_hz;
    let mut tracks = Vec::new();
    let mut log = Vec::new();
    let mut truth = Vec::new();
    let mut states = Vec::new();
    for flight in 1..=o.flights {
        // Initial state: near the beam axis, slightly tilted, ω ⊥ n.
        let r0 =
            Rotation3::from_scaled_axis(Vector3::new(0.02 * unit.sample(&mut rng), 0.02 * unit.sample(&mut rng), 0.5));
        let n0 = r0 * Vector3::z();
        let w0 = Vector3::new(0.5 * unit.sample(&mut rng), 0.5 * unit.sample(&mut rng), 0.0);
        let mut segs = vec![Segment {
            t0: 0.0,
            x0: Vector3::new(0.002, -0.001, 0.06),
            v0: Vector3::new(0.01, -0.02, 0.1),
            r0,
            w: w0 - n0 * w0.dot(&n0),
        }];
        for k in 0..o.pulses_per_flight {
            let tp = o.phase_s + k as f64 * period;
            let s = segs.last().unwrap();
            let (x, r) = s.at(tp);
            let v = s.v0 - Vector3::new(0.0, 0.0, G * (tp - s.t0));
            let n = r * Vector3::z();
            // Hover: reset v_z to +0.2 m/s, damp the lateral motion, random lateral kicks.
            let dv = Vector3::new(
                -0.5 * v.x - 5.0 * x.x + 0.02 * unit.sample(&mut rng),
                -0.5 * v.y - 5.0 * x.y + 0.02 * unit.sample(&mut rng),
                0.2 - v.z + 0.01 * unit.sample(&mut rng),
            );
            let dw_wanted =
                -0.5 * s.w + Vector3::new(unit.sample(&mut rng), unit.sample(&mut rng), unit.sample(&mut rng));
            let dw = dw_wanted - n * dw_wanted.dot(&n); // transverse only: no spin
            let dp = dv * m;
            let dl = dw * jt;
            truth.push(TruePulse { flight, t_s: tp, dp, dl, com: x, axis: n });
            log.push(LaserPulse { flight, t_s: tp, energy_j: o.energy_j });
            segs.push(Segment { t0: tp, x0: x, v0: v + dv, r0: r, w: s.w + dw });
        }
        let t_end = o.phase_s + o.pulses_per_flight as f64 * period;
        let n_frames = (t_end * o.fps).floor() as i64;
        for frame in 0..n_frames {
            let t = frame as f64 / o.fps;
            let state_at = |t: f64| {
                let s = segs.iter().rev().find(|s| s.t0 <= t).unwrap_or(&segs[0]);
                s.at(t)
            };
            let (x, r) = state_at(t);
            states.push((flight, t, r, x));
            for (cam, dlt) in rig.cameras.iter().enumerate() {
                let (xc, rc) = if cam == 1 { state_at(t + o.camera2_lag_s) } else { (x, r) };
                for (name, b) in &body {
                    let p = rc * b + xc;
                    let (u, v) = dlt.project(&p);
                    tracks.push(Observation2d {
                        flight,
                        frame,
                        t_s: t,
                        camera: cam as u32 + 1,
                        marker: name.clone(),
                        u_px: u + noise.sample(&mut rng) * f64::from(o.noise_px > 0.0),
                        v_px: v + noise.sample(&mut rng) * f64::from(o.noise_px > 0.0),
                    });
                }
            }
        }
    }
    SimFlight { craft, rig, tracks, log, truth, states }
}
