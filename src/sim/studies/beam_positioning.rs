//! Beam positioning (Takahashi and Ohnishi, paper §4.5): the beam axis
//! follows the measured lateral position of the craft.
//!
//! The controller is the simulator's [`crate::sim::BeamFeedback`]: before
//! each pulse the lateral position is measured with Gaussian noise σ; the
//! beam moves by `gain` × (the measurement taken `latency` pulses earlier −
//! the beam). The study gives the flight duration against gain and latency,
//! with and without spin. Only the offset is corrected, not the inclination,
//! so without spin the angular instability of the hover craft remains; with
//! spin holding the angle, following the craft removes the lateral question.

use super::pulsed::{PulsedMap, PulsedMapOptions};
use super::{DropReason, StudiesError, StudySetup};

/// One (gain, latency, spin) of the study.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamPoint {
    pub gain: f64,
    pub latency_pulses: usize,
    pub spin_rpm: f64,
    pub mean_duration_s: f64,
    pub min_duration_s: f64,
    /// Fraction of launches still flying at the end of the simulated time.
    pub fraction_full_duration: f64,
}

/// The feedback settings shared by every run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamStudy<'a> {
    pub gains: &'a [f64],
    pub latencies: &'a [usize],
    pub spins_rpm: &'a [f64],
    /// Measurement noise σ per axis, m.
    pub noise_m: f64,
    pub launches: &'a [(f64, f64)],
    pub seed: u64,
}

pub fn beam_study(
    setup: &StudySetup,
    base: &PulsedMapOptions,
    study: &BeamStudy<'_>,
) -> Result<Vec<BeamPoint>, StudiesError> {
    if study.launches.is_empty() {
        return Err(super::invalid("launches", "at least one (r0, θ0)", 0));
    }
    if !(study.noise_m.is_finite() && study.noise_m >= 0.0) {
        return Err(super::invalid("noise_m", "a finite non-negative noise", study.noise_m));
    }
    let mut out = Vec::new();
    for &rpm in study.spins_rpm {
        let pm = PulsedMap::new(setup, &PulsedMapOptions { spin_rpm: rpm, ..*base })?;
        for &lat in study.latencies {
            for &gain in study.gains {
                let (mut sum, mut min, mut full) = (0.0, f64::INFINITY, 0usize);
                for (i, &(r0, th0)) in study.launches.iter().enumerate() {
                    let seed = super::map::cell_seed(study.seed, i as u64);
                    let s = pm.summary_with_feedback(r0, th0, seed, gain, lat, study.noise_m)?;
                    sum += s.duration_s;
                    min = min.min(s.duration_s);
                    if s.reason == DropReason::Duration {
                        full += 1;
                    }
                }
                let n = study.launches.len() as f64;
                out.push(BeamPoint {
                    gain,
                    latency_pulses: lat,
                    spin_rpm: rpm,
                    mean_duration_s: sum / n,
                    min_duration_s: min,
                    fraction_full_duration: full as f64 / n,
                });
            }
        }
    }
    Ok(out)
}
