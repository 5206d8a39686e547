//! Beam control: where the beam axis is at each pulse (fixed, a closure, a
//! schedule, or the beam-positioning feedback of paper §4.5).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::sim::SimError;
use crate::sim::state::RigidState;

/// Where the beam axis is at each pulse: the hook for beam positioning.
pub trait BeamControl {
    /// Beam axis (x, y), m, for pulse `index` at `t_s`, given the true state
    /// just before the pulse.
    fn beam_xy(&mut self, index: u64, t_s: f64, state: &RigidState) -> [f64; 2];
}

/// A beam that stays put.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedBeam(pub [f64; 2]);

impl BeamControl for FixedBeam {
    #[inline(always)]
    fn beam_xy(&mut self, _index: u64, _t_s: f64, _state: &RigidState) -> [f64; 2] {
        self.0
    }
}

/// A beam position from a closure `(pulse index, t_s, state) → [x, y]`.
pub struct BeamFn<F>(pub F);

impl<F: FnMut(u64, f64, &RigidState) -> [f64; 2]> BeamControl for BeamFn<F> {
    #[inline]
    fn beam_xy(&mut self, index: u64, t_s: f64, state: &RigidState) -> [f64; 2] {
        (self.0)(index, t_s, state)
    }
}

/// A beam position schedule: rows (t_s, x_m, y_m), linearly interpolated,
/// held constant before the first and after the last row.
#[derive(Debug, Clone, PartialEq)]
pub struct BeamSchedule {
    rows: Vec<[f64; 3]>,
    cursor: usize,
}

impl BeamSchedule {
    /// Rows must be finite with strictly increasing times; errors name the row.
    pub fn new(rows: Vec<[f64; 3]>) -> Result<Self, SimError> {
        if rows.is_empty() {
            return Err(SimError::Schedule { row: 0, message: "the schedule has no rows".into() });
        }
        for (i, r) in rows.iter().enumerate() {
            if r.iter().any(|v| !v.is_finite()) {
                return Err(SimError::Schedule { row: i, message: format!("expected finite t, x, y, found {r:?}") });
            }
            if i > 0 && r[0] <= rows[i - 1][0] {
                return Err(SimError::Schedule {
                    row: i,
                    message: format!("times must increase strictly, found {} after {}", r[0], rows[i - 1][0]),
                });
            }
        }
        Ok(BeamSchedule { rows, cursor: 0 })
    }

    /// The interpolated position at `t_s`.
    pub fn at(&mut self, t_s: f64) -> [f64; 2] {
        let rows = &self.rows;
        let n = rows.len();
        if t_s <= rows[0][0] {
            return [rows[0][1], rows[0][2]];
        }
        if t_s >= rows[n - 1][0] {
            return [rows[n - 1][1], rows[n - 1][2]];
        }
        if rows[self.cursor][0] > t_s {
            self.cursor = 0;
        }
        while rows[self.cursor + 1][0] < t_s {
            self.cursor += 1;
        }
        let (a, b) = (rows[self.cursor], rows[self.cursor + 1]);
        let w = (t_s - a[0]) / (b[0] - a[0]);
        [a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2])]
    }
}

impl BeamControl for BeamSchedule {
    fn beam_xy(&mut self, _index: u64, t_s: f64, _state: &RigidState) -> [f64; 2] {
        self.at(t_s)
    }
}

/// Beam-positioning feedback (Takahashi and Ohnishi, paper §4.5): before each
/// pulse the lateral centre-of-mass position is measured with Gaussian noise
/// (σ = `noise_m` per axis); the beam moves towards the measurement taken
/// `latency_pulses` pulses earlier by the fraction `gain`:
/// b_k = b_{k−1} + gain·(m_{k−latency} − b_{k−1}); before the first delayed
/// measurement exists the beam stays at its start position. Gain 1 with
/// latency 0 and no noise puts the beam on the craft at every pulse.
#[derive(Debug, Clone)]
pub struct BeamFeedback {
    gain: f64,
    latency: usize,
    noise_m: f64,
    beam: [f64; 2],
    history: Vec<[f64; 2]>,
    rng: ChaCha8Rng,
}

impl BeamFeedback {
    /// A fresh controller for one flight (it keeps state: do not reuse).
    pub fn new(
        gain: f64,
        latency_pulses: usize,
        noise_m: f64,
        seed: u64,
        start_xy_m: [f64; 2],
    ) -> Result<Self, SimError> {
        if !gain.is_finite() {
            return Err(SimError::invalid("gain", "a finite number", gain));
        }
        if !(noise_m.is_finite() && noise_m >= 0.0) {
            return Err(SimError::invalid("noise_m", "a finite non-negative number", noise_m));
        }
        if start_xy_m.iter().any(|v| !v.is_finite()) {
            return Err(SimError::invalid("start_xy_m", "finite numbers", format!("{start_xy_m:?}")));
        }
        Ok(BeamFeedback {
            gain,
            latency: latency_pulses,
            noise_m,
            beam: start_xy_m,
            history: vec![[0.0; 2]; latency_pulses + 1],
            rng: ChaCha8Rng::seed_from_u64(seed),
        })
    }
}

impl BeamControl for BeamFeedback {
    fn beam_xy(&mut self, index: u64, _t_s: f64, state: &RigidState) -> [f64; 2] {
        let len = self.history.len();
        let mut meas = [state.position_m.x, state.position_m.y];
        if self.noise_m > 0.0 {
            for m in &mut meas {
                let z: f64 = StandardNormal.sample(&mut self.rng);
                *m += self.noise_m * z;
            }
        }
        self.history[(index as usize) % len] = meas;
        if index as usize >= self.latency {
            let used = self.history[(index as usize - self.latency) % len];
            self.beam[0] += self.gain * (used[0] - self.beam[0]);
            self.beam[1] += self.gain * (used[1] - self.beam[1]);
        }
        self.beam
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule_cursor_survives_going_back_in_time() {
        let mut s = BeamSchedule::new(vec![[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [2.0, 1.0, 2.0]]).unwrap();
        assert_eq!(s.at(1.5), [1.0, 1.0]);
        assert_eq!(s.at(0.5), [0.5, 0.0]);
        assert_eq!(s.at(-1.0), [0.0, 0.0]);
        assert_eq!(s.at(1.75), [1.0, 1.5]);
        assert!(matches!(BeamSchedule::new(vec![]), Err(SimError::Schedule { row: 0, .. })));
        assert!(matches!(BeamSchedule::new(vec![[0.0, f64::NAN, 0.0]]), Err(SimError::Schedule { row: 0, .. })));
    }
}
