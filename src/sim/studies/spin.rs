//! Spin stabilisation (paper §4.4): flight duration of the hover craft
//! against its axial spin rate, in the pulsed 3D simulator.
//!
//! A spinning craft stores angular momentum J_a·ω_s along its axis; a
//! transverse angular impulse ΔL then only makes the axis precess, by
//! |ΔL|/(J_a·ω_s) per pulse, instead of starting a tumble. Spin therefore
//! suppresses the angular motion, and what remains is the lateral question:
//! with θ held near θ0, r̈ = (P/m)·(b_s^(m,s)·r + b_θ^(m,s)·θ0) oscillates
//! about the beam when b_s^(m,s) < 0 (the paper's −0.4 N/(MW·mm)) and
//! diverges when it is positive. The study reports, per spin rate, the
//! flight durations and the largest inclination and offset reached.

use super::pulsed::{PulsedMap, PulsedMapOptions};
use super::{DropReason, StudiesError, StudySetup};
use crate::sim::FixedBeam;

/// One spin rate of the study.
#[derive(Debug, Clone, PartialEq)]
pub struct SpinPoint {
    pub spin_rpm: f64,
    /// Mean, min and max of the flight durations over the launches, s.
    pub mean_duration_s: f64,
    pub min_duration_s: f64,
    pub max_duration_s: f64,
    /// Fraction of launches still flying at the end of the simulated time.
    pub fraction_full_duration: f64,
    /// Largest inclination before any pulse, over all launches, rad.
    pub max_theta_rad: f64,
    /// Largest lateral offset before any pulse, over all launches, m.
    pub max_offset_m: f64,
}

/// Run each launch (r0, θ0) at each spin rate.
pub fn spin_study(
    setup: &StudySetup,
    base: &PulsedMapOptions,
    spins_rpm: &[f64],
    launches: &[(f64, f64)],
    seed: u64,
) -> Result<Vec<SpinPoint>, StudiesError> {
    if launches.is_empty() {
        return Err(super::invalid("launches", "at least one (r0, θ0)", 0));
    }
    let mut out = Vec::with_capacity(spins_rpm.len());
    for &rpm in spins_rpm {
        let pm = PulsedMap::new(setup, &PulsedMapOptions { spin_rpm: rpm, ..*base })?;
        let (mut durs, mut full, mut th_max, mut r_max) = (Vec::new(), 0usize, 0.0f64, 0.0f64);
        for (i, &(r0, th0)) in launches.iter().enumerate() {
            let launch = pm.launch(r0, th0, super::map::cell_seed(seed, i as u64));
            let flight = pm.sim.simulate(&launch, &mut FixedBeam([0.0, 0.0]), None)?;
            durs.push(flight.summary.duration_s);
            if flight.summary.reason == DropReason::Duration {
                full += 1;
            }
            for p in &flight.pulses {
                th_max = th_max.max(p.geometry.theta_rad);
                r_max = r_max.max(p.geometry.r_x_m.hypot(p.geometry.r_y_m));
            }
        }
        let n = durs.len() as f64;
        out.push(SpinPoint {
            spin_rpm: rpm,
            mean_duration_s: durs.iter().sum::<f64>() / n,
            min_duration_s: durs.iter().copied().fold(f64::INFINITY, f64::min),
            max_duration_s: durs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            fraction_full_duration: full as f64 / n,
            max_theta_rad: th_max,
            max_offset_m: r_max,
        });
    }
    Ok(out)
}
