//! The checks that compare the laser log with the motion: the pulse phase,
//! which flights carry pulses, the free-fit gravity, and the coupling
//! magnitude and hover balance of the pulses measured.

use std::collections::BTreeSet;

use nalgebra::Vector3;

use super::{
    COUPLING_LIMIT_N_PER_W, GRAVITY_FLOOR_REL, GRAVITY_WARN_SIGMA, HOVER_BALANCE_RANGE, LASER_OFFSET_ERROR_FRAMES,
    LASER_OFFSET_WARN_GUARD, LASER_OFFSET_WARN_SIGMA, MOTION_PULSES_RATIO, flights_verb, median_of,
};
use crate::ingest::config::{IngestConfig, IngestError};
use crate::ingest::gravity::estimate_gravity;
use crate::ingest::segment::{PhaseOptions, estimate_phase, fit_com, split};
use crate::pose::Pose;
use crate::pulses::MeasuredPulse;

/// One flight's laser log against the pulse phase of its motion.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LaserPhase {
    pub flight: u32,
    /// Logged pulses within the tracked time span.
    pub n_logged: usize,
    /// The log's pulse period, s.
    pub period_s: f64,
    /// The frame interval (median), s.
    pub frame_s: f64,
    /// The guard window around each pulse, s.
    pub guard_s: f64,
    /// Log time − motion pulse time, s (NaN when not measured), and its 1σ.
    pub offset_s: f64,
    pub offset_err_s: f64,
    /// Why the offset was not measured.
    pub note: Option<String>,
}

impl LaserPhase {
    /// The offset in frame intervals.
    pub fn frames(&self) -> f64 {
        self.offset_s / self.frame_s
    }

    /// The offset in σ.
    pub fn z(&self) -> f64 {
        self.offset_s / self.offset_err_s
    }

    fn significant(&self) -> bool {
        self.offset_s.is_finite() && self.z().abs() > LASER_OFFSET_WARN_SIGMA
    }

    /// A shift that rounds to a frame or more.
    pub fn fails(&self) -> bool {
        self.significant() && self.frames().abs() >= LASER_OFFSET_ERROR_FRAMES
    }

    /// A significant sub-frame shift beyond [`LASER_OFFSET_WARN_GUARD`] of the guard.
    pub fn warns(&self) -> bool {
        self.significant() && !self.fails() && self.offset_s.abs() > LASER_OFFSET_WARN_GUARD * self.guard_s
    }

    /// "flight 3: +1.234 ms ± 2.0 µs (+0.62 frames)".
    pub fn describe(&self) -> String {
        format!(
            "flight {}: {:+.4} ms ± {:.1} µs ({:+.2} frames)",
            self.flight,
            1e3 * self.offset_s,
            1e6 * self.offset_err_s,
            self.frames()
        )
    }
}

/// The laser log's pulse period: the median spacing of the logged pulses
/// within each flight, over all flights, s (NaN with no two pulses in a flight).
pub fn log_period<'a>(flights: impl Iterator<Item = &'a [f64]>) -> f64 {
    let mut dt = Vec::new();
    for t in flights {
        dt.extend(t.windows(2).map(|w| w[1] - w[0]).filter(|d| *d > 0.0));
    }
    median_of(dt)
}

fn median_step(poses: &[Pose]) -> f64 {
    median_of(poses.windows(2).map(|w| w[1].t_s - w[0].t_s).collect())
}

/// x − p·round(x/p), in [−p/2, p/2].
fn wrap(x: f64, p: f64) -> f64 {
    x - p * (x / p).round()
}

/// One flight's logged pulse times `log_t` against the phase of a pulse
/// train of period `period_s` found from its motion under `g`
/// ([`estimate_phase`], the same search as without a log).
pub fn laser_phase(
    flight: u32,
    poses: &[Pose],
    log_t: &[f64],
    period_s: f64,
    g: &Vector3<f64>,
    cfg: &IngestConfig,
) -> LaserPhase {
    let frame_s = median_step(poses);
    let mut out = LaserPhase {
        flight,
        n_logged: 0,
        period_s,
        frame_s,
        guard_s: cfg.guard_s,
        offset_s: f64::NAN,
        offset_err_s: f64::NAN,
        note: None,
    };
    let (Some(first), Some(last)) = (poses.first(), poses.last()) else {
        out.note = Some("no poses".into());
        return out;
    };
    let inside: Vec<f64> = log_t.iter().copied().filter(|t| *t > first.t_s && *t < last.t_s).collect();
    out.n_logged = inside.len();
    if inside.is_empty() {
        out.note = Some("no logged pulse within the tracked time".into());
        return out;
    }
    if !(period_s.is_finite() && period_s > 0.0) {
        out.note = Some("the log has no pulse period (fewer than two pulses in every flight)".into());
        return out;
    }
    let opts = PhaseOptions {
        rep_rate_hz: 1.0 / period_s,
        gravity_m_s2: *g,
        guard_s: cfg.guard_s,
        min_frames: cfg.min_frames_per_segment,
    };
    let ph = match estimate_phase(poses, &opts) {
        Ok(ph) => ph,
        Err(e) => {
            out.note = Some(format!("no phase from the motion: {e}"));
            return out;
        }
    };
    // Each logged pulse against the grid t₀ + k/f, unwrapped about the first.
    let r0 = wrap(inside[0] - ph.t0_s, period_s);
    let r: Vec<f64> = inside.iter().map(|t| r0 + wrap(t - ph.t0_s - r0, period_s)).collect();
    let mean = r.iter().sum::<f64>() / r.len() as f64;
    let spread = r.iter().map(|x| (x - mean).abs()).fold(0.0, f64::max);
    if spread > 0.25 * frame_s {
        out.note = Some(format!(
            "the logged pulses are not periodic: they stray {:.3} ms from a {:.3} ms train",
            1e3 * spread,
            1e3 * period_s
        ));
        return out;
    }
    out.offset_s = wrap(mean, period_s);
    out.offset_err_s = ph.err_s;
    out
}

/// The error of the flights whose log is shifted by a frame or more, if any.
pub fn laser_offset_error(phases: &[LaserPhase]) -> Result<(), IngestError> {
    let bad: Vec<(u32, f64, f64)> =
        phases.iter().filter(|p| p.fails()).map(|p| (p.flight, p.offset_s, p.offset_err_s)).collect();
    if bad.is_empty() {
        return Ok(());
    }
    let frame_s = median_of(phases.iter().map(|p| p.frame_s).collect());
    let offset_s = median_of(bad.iter().map(|b| b.1).collect());
    Err(IngestError::LaserOffset { flights: bad, of_flights: phases.len(), offset_s, frame_s })
}

/// One flight's motion: does it show pulses?
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FlightMotion {
    pub flight: u32,
    /// Logged pulses within the tracked time.
    pub logged_pulses: usize,
    /// RMS residual of one free-fall parabola over the whole flight, m.
    pub free_fall_rms_m: f64,
    /// RMS residual of the free-fall pieces between the logged pulses, m (NaN without a log).
    pub piecewise_rms_m: f64,
    /// free_fall_rms / (piecewise RMS, or the campaign's median without a log).
    pub ratio: f64,
}

impl FlightMotion {
    /// The motion shows pulses.
    pub fn pulsed(&self) -> bool {
        self.ratio > MOTION_PULSES_RATIO
    }
}

/// Which flights have tracks, logged pulses, and pulses in their motion.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct LogCoverage {
    /// Flights with tracks and no logged pulse within their tracked time.
    pub without_log: Vec<u32>,
    /// Flights in the log without tracks.
    pub without_tracks: Vec<u32>,
    /// Logged flights whose motion is free fall.
    pub without_motion: Vec<u32>,
    /// Flights without enough poses to tell (they give no segment and no pulse).
    pub too_few_poses: Vec<u32>,
    /// The flights left out (with `allow_unlogged`).
    pub skipped: Vec<u32>,
    pub flights: Vec<FlightMotion>,
}

impl LogCoverage {
    /// Something does not match.
    pub fn mismatched(&self) -> bool {
        !(self.without_log.is_empty() && self.without_tracks.is_empty() && self.without_motion.is_empty())
    }

    /// What it found, in words.
    pub fn describe(&self) -> String {
        let mut parts = Vec::new();
        let motion = |f: u32| self.flights.iter().find(|m| m.flight == f);
        if !self.without_log.is_empty() {
            let pulsed: Vec<u32> =
                self.without_log.iter().copied().filter(|f| motion(*f).is_some_and(|m| m.pulsed())).collect();
            parts.push(format!(
                "{} tracks but no pulse in the laser log{}",
                flights_verb(&self.without_log, ["has", "have"]),
                if pulsed.is_empty() {
                    String::new()
                } else {
                    format!(" ({} pulses in the motion)", flights_verb(&pulsed, ["shows", "show"]))
                }
            ));
        }
        if !self.without_tracks.is_empty() {
            parts.push(format!(
                "{} in the laser log but not in the tracks",
                flights_verb(&self.without_tracks, ["is", "are"])
            ));
        }
        if !self.without_motion.is_empty() {
            parts.push(format!(
                "{} logged pulses but a motion of free fall (one parabola fits it within {MOTION_PULSES_RATIO}× the noise)",
                flights_verb(&self.without_motion, ["has", "have"])
            ));
        }
        if parts.is_empty() {
            let min = self.flights.iter().map(|m| m.ratio).fold(f64::INFINITY, f64::min);
            return format!(
                "every one of {} flights with poses is logged and its motion shows pulses (free-fall residual ≥ {min:.3e} × the noise; threshold {MOTION_PULSES_RATIO}){}",
                self.flights.len(),
                if self.too_few_poses.is_empty() {
                    String::new()
                } else {
                    format!("; {} too few poses to tell", flights_verb(&self.too_few_poses, ["has", "have"]))
                }
            );
        }
        parts.join("; ")
    }
}

/// The residual sum of squares and its dof of free-fall parabolas fitted
/// between `pulses` (pieces of ≥ `min_frames`).
fn piecewise(poses: &[Pose], pulses: &[f64], g: &Vector3<f64>, guard_s: f64, min_frames: usize) -> (f64, usize) {
    let (ranges, _) = split(poses, pulses, guard_s);
    let (mut rss, mut dof) = (0.0, 0usize);
    for r in ranges.into_iter().filter(|r| r.len() >= min_frames.max(3)) {
        let seg = &poses[r];
        let t_ref = seg.iter().map(|p| p.t_s).sum::<f64>() / seg.len() as f64;
        if let Some(f) = fit_com(seg, t_ref, g) {
            rss += f.iter().map(|l| l.rss).sum::<f64>();
            dof += 3 * (seg.len() - 2);
        }
    }
    (rss, dof)
}

fn rms((rss, dof): (f64, usize)) -> f64 {
    if dof == 0 { f64::NAN } else { (rss / dof as f64).sqrt() }
}

/// The log coverage of the tracked flights (flight, poses, logged pulse
/// times), `logged` the flights in the log, under `g`.
pub fn coverage(
    flights: &[(u32, &[Pose], &[f64])],
    logged: &BTreeSet<u32>,
    g: &Vector3<f64>,
    cfg: &IngestConfig,
) -> LogCoverage {
    let mut out = LogCoverage::default();
    for &(flight, poses, log_t) in flights {
        if poses.len() < 2 * cfg.min_frames_per_segment.max(3) {
            out.too_few_poses.push(flight);
            continue;
        }
        let inside = match (poses.first(), poses.last()) {
            (Some(a), Some(b)) => log_t.iter().filter(|t| **t > a.t_s && **t < b.t_s).count(),
            _ => 0,
        };
        let single = rms(piecewise(poses, &[], g, 0.0, 3));
        let pieces = if inside > 0 {
            rms(piecewise(poses, log_t, g, cfg.guard_s, cfg.min_frames_per_segment))
        } else {
            f64::NAN
        };
        out.flights.push(FlightMotion {
            flight,
            logged_pulses: inside,
            free_fall_rms_m: single,
            piecewise_rms_m: pieces,
            ratio: single / pieces,
        });
    }
    let noise = median_of(out.flights.iter().map(|m| m.piecewise_rms_m).collect());
    for m in &mut out.flights {
        if m.logged_pulses == 0 {
            m.ratio = m.free_fall_rms_m / noise;
            out.without_log.push(m.flight);
        } else if m.ratio.is_finite() && !m.pulsed() {
            out.without_motion.push(m.flight);
        }
    }
    let tracked: BTreeSet<u32> = flights.iter().map(|f| f.0).collect();
    out.without_tracks = logged.difference(&tracked).copied().collect();
    out
}

/// One flight's free-fit |g|.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FlightGravity {
    pub flight: u32,
    pub g_m_s2: f64,
    pub err_m_s2: f64,
}

impl FlightGravity {
    /// (|g| − known)/σ, σ with the systematic floor.
    pub fn z(&self, known: f64) -> f64 {
        (self.g_m_s2 - known) / self.err_m_s2.hypot(GRAVITY_FLOOR_REL * known)
    }
}

/// The free-fit |g| of the campaign and of each flight against the known |g|.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GravityCheck {
    /// The |g| the segments are fitted with, m/s².
    pub known_m_s2: f64,
    /// The free fit over every free-flight segment of the campaign, m/s², and its 1σ.
    pub free_m_s2: f64,
    pub free_err_m_s2: f64,
    pub segments: usize,
    pub flights: Vec<FlightGravity>,
}

impl GravityCheck {
    /// The campaign's z, σ with the systematic floor [`GRAVITY_FLOOR_REL`].
    pub fn z(&self) -> f64 {
        (self.free_m_s2 - self.known_m_s2) / self.free_err_m_s2.hypot(GRAVITY_FLOOR_REL * self.known_m_s2)
    }

    fn off_flights(&self) -> Vec<&FlightGravity> {
        self.flights.iter().filter(|f| f.z(self.known_m_s2).abs() > GRAVITY_WARN_SIGMA).collect()
    }

    /// In words.
    pub fn describe(&self) -> String {
        let worst =
            self.flights.iter().max_by(|a, b| a.z(self.known_m_s2).abs().total_cmp(&b.z(self.known_m_s2).abs()));
        format!(
            "{:.5} ± {:.1e} m/s² from {} segments against {:.5} m/s² (z = {:+.1} with a {}% floor){}; warning beyond {GRAVITY_WARN_SIGMA} σ",
            self.free_m_s2,
            self.free_err_m_s2,
            self.segments,
            self.known_m_s2,
            self.z(),
            100.0 * GRAVITY_FLOOR_REL,
            match worst {
                Some(f) => format!(", largest |z| of a flight {:+.1} (flight {})", f.z(self.known_m_s2), f.flight),
                None => String::new(),
            }
        )
    }

    /// The warning, if the campaign or a flight is off.
    pub fn warning(&self) -> Option<String> {
        let off = self.off_flights();
        if self.z().abs() <= GRAVITY_WARN_SIGMA && off.is_empty() {
            return None;
        }
        let flights: Vec<String> =
            off.iter().map(|f| format!("flight {}: {:.4} ± {:.1e}", f.flight, f.g_m_s2, f.err_m_s2)).collect();
        Some(format!(
            "the free-flight segments fall at {:.4} ± {:.1e} m/s² (z = {:+.1} against {:.5} m/s²){}: the pulse times (laser log) or the frame rate (tracks) are wrong",
            self.free_m_s2,
            self.free_err_m_s2,
            self.z(),
            self.known_m_s2,
            if flights.is_empty() {
                String::new()
            } else {
                format!("; off by more than {GRAVITY_WARN_SIGMA} σ: {}", flights.join(", "))
            }
        ))
    }
}

/// The free-fit |g| of the segments of each flight (flight, segments) and of
/// all of them, against `known_m_s2`.
pub fn gravity_check(flights: &[(u32, Vec<&[Pose]>)], known_m_s2: f64, cfg: &IngestConfig) -> Option<GravityCheck> {
    let all: Vec<&[Pose]> = flights.iter().flat_map(|f| f.1.iter().copied()).collect();
    let campaign = estimate_gravity(&all, None, cfg.max_segment_rms_ratio)?;
    let per_flight = flights
        .iter()
        .filter_map(|(flight, segs)| {
            let e = estimate_gravity(segs, None, cfg.max_segment_rms_ratio)?;
            Some(FlightGravity {
                flight: *flight,
                g_m_s2: e.fitted_magnitude_m_s2,
                err_m_s2: e.fitted_magnitude_err_m_s2,
            })
        })
        .collect();
    Some(GravityCheck {
        known_m_s2,
        free_m_s2: campaign.fitted_magnitude_m_s2,
        free_err_m_s2: campaign.fitted_magnitude_err_m_s2,
        segments: campaign.n_segments,
        flights: per_flight,
    })
}

/// The pulses' coupling magnitude and the campaign's hover balance.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CouplingCheck {
    pub n_pulses: usize,
    /// Median |c_m_z| of the kept pulses, N/W.
    pub median_abs_c_m_z_n_per_w: f64,
    /// ⟨c_m_z·E⟩·f/(m·g): the mean thrust over the weight.
    pub hover_balance: f64,
    pub rep_rate_hz: f64,
}

impl CouplingCheck {
    /// The magnitude is not physical.
    pub fn fails(&self) -> bool {
        self.median_abs_c_m_z_n_per_w > COUPLING_LIMIT_N_PER_W
    }

    fn balance_off(&self) -> bool {
        !(HOVER_BALANCE_RANGE[0]..=HOVER_BALANCE_RANGE[1]).contains(&self.hover_balance)
    }

    /// The magnitude, in words.
    pub fn describe_magnitude(&self) -> String {
        format!(
            "{:.3e} N/W over {} pulses (error above {COUPLING_LIMIT_N_PER_W:.0e} N/W)",
            self.median_abs_c_m_z_n_per_w, self.n_pulses
        )
    }

    /// The balance, in words.
    pub fn describe_balance(&self) -> String {
        format!(
            "{:.4} at {:.4} Hz (warning outside {}–{})",
            self.hover_balance, self.rep_rate_hz, HOVER_BALANCE_RANGE[0], HOVER_BALANCE_RANGE[1]
        )
    }

    /// The hover-balance warning.
    pub fn warning(&self) -> Option<String> {
        self.balance_off().then(|| {
            format!(
                "hover balance ⟨c_m_z·E⟩·f/(m·g) = {:.3} (expected {}–{} for a craft that hovers or climbs gently): the mean thrust is not the weight; mass and energy units cancel from this ratio, so the repetition rate ({:.4} Hz, from the laser log) or the frame rate is wrong, or the craft does not hover",
                self.hover_balance, HOVER_BALANCE_RANGE[0], HOVER_BALANCE_RANGE[1], self.rep_rate_hz
            )
        })
    }
}

/// The coupling check of the kept pulses, for a craft of `mass_kg` under
/// |g| = `g_m_s2` at `rep_rate_hz`.
pub fn coupling_check(pulses: &[MeasuredPulse], mass_kg: f64, g_m_s2: f64, rep_rate_hz: f64) -> Option<CouplingCheck> {
    if pulses.is_empty() {
        return None;
    }
    let n = pulses.len();
    let thrust = pulses.iter().map(|p| p.coefficients.c_m_z.value * p.energy_j).sum::<f64>() / n as f64;
    Some(CouplingCheck {
        n_pulses: n,
        median_abs_c_m_z_n_per_w: median_of(pulses.iter().map(|p| p.coefficients.c_m_z.value.abs()).collect()),
        hover_balance: thrust * rep_rate_hz / (mass_kg * g_m_s2),
        rep_rate_hz,
    })
}
