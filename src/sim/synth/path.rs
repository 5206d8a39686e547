//! The exact flight path of a synthetic flight: ballistic, torque-free
//! segments ([`crate::sim::state::BodyState`], the pulsed simulator's own
//! propagation) joined by the recorded impulses, so that the pose at any
//! recorded time is exact.

use nalgebra::Vector3;

use super::{SynthError, invalid};
use crate::sim::state::{BodyState, Gravity, MassProperties};

/// One impulse at time `t_s`: Δp and ΔL (about the centre of mass), lab frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kick {
    pub t_s: f64,
    pub dp_n_s: Vector3<f64>,
    pub dl_n_m_s: Vector3<f64>,
}

/// A flight as a sequence of exact ballistic segments: the state at the
/// start and the states just after each kick, so that the pose at any time of
/// the flight is exact.
#[derive(Debug, Clone, PartialEq)]
pub struct PiecewiseFlight {
    pub mass: MassProperties,
    pub gravity: Gravity,
    /// `segments[0]` is the initial state; `segments[k]` the state just after
    /// kick k (1-based), sorted by time.
    pub segments: Vec<BodyState>,
    pub t_end_s: f64,
}

impl PiecewiseFlight {
    /// Fly from `start` through `kicks` (in time order, after the start)
    /// until `t_end_s`.
    pub fn new(
        mass: MassProperties,
        gravity: Gravity,
        start: BodyState,
        kicks: &[Kick],
        t_end_s: f64,
    ) -> Result<Self, SynthError> {
        let mut segments = Vec::with_capacity(kicks.len() + 1);
        segments.push(start);
        for k in kicks {
            let last = segments[segments.len() - 1];
            if k.t_s.is_nan() || k.t_s < last.t_s() {
                return Err(invalid("kick time", &format!("a time after {} s", last.t_s()), k.t_s));
            }
            let mut s = last.advanced(&mass, &gravity, k.t_s - last.t_s());
            s.state.t_s = k.t_s;
            s.state.velocity_m_per_s += k.dp_n_s / mass.mass_kg;
            s.state.angular_momentum += k.dl_n_m_s;
            segments.push(s);
        }
        Ok(PiecewiseFlight { mass, gravity, segments, t_end_s })
    }

    /// The state at time `t` (clamped to the flight's start; a time at a kick
    /// gives the state just after it).
    pub fn state_at(&self, t: f64) -> BodyState {
        let i = self.segments.partition_point(|s| s.t_s() <= t).saturating_sub(1);
        let s = &self.segments[i];
        s.advanced(&self.mass, &self.gravity, (t - s.t_s()).max(0.0))
    }

    /// The state just before kick `k` (1-based), i.e. the end of segment k − 1.
    pub fn state_before_kick(&self, k: usize) -> Option<BodyState> {
        let after = self.segments.get(k)?;
        let before = self.segments.get(k - 1)?;
        Some(before.advanced(&self.mass, &self.gravity, after.t_s() - before.t_s()))
    }
}
