//! Consistency checks between the inputs, run by the ingest before any fit
//! (`docs/ingest.md`, "Input checks"). Each check keeps its statistic in
//! [`InputChecks`] (the summary's `checks`, report.json's `ingest.checks`);
//! a check that finds an input that cannot be right stops the ingest with an
//! [`IngestError`] naming the input, one that finds an input that is
//! doubtful adds a warning ([`InputChecks::warnings`]).
//!
//! * **laser log against the motion** ([`LaserPhase`], per flight): the
//!   pulse phase found from the velocity jumps of the motion (as without a
//!   log, [`super::segment::estimate_phase`]) against the log's times. A
//!   shift that rounds to a frame or more is an error, a significant
//!   sub-frame shift a warning.
//! * **log coverage** ([`LogCoverage`]): flights with tracks but no logged
//!   pulse, logged flights without tracks, and logged flights whose motion
//!   is free fall (a single parabola, Eq. (1) with Δp = 0, fits it) are
//!   errors; with `allow_unlogged` they are left out and named.
//! * **gravity** ([`GravityCheck`]): the free-fit |g| of the campaign's
//!   free-flight segments, and of each flight's, against the known |g|.
//! * **coupling magnitude and hover balance** ([`CouplingCheck`]): the
//!   median c_m_z against a physical bound (mass in grams, energies in kJ
//!   raise it 1000-fold), and ⟨c_m_z·E⟩·f/(m·g), the mean thrust over the
//!   weight (the time base).
//! * **craft** ([`CraftGyration`], [`TemplateScale`]): the radius of
//!   gyration √(J_t/m) against the marker template's size, and the template
//!   against the triangulated inter-marker distances.
//! * **cameras** ([`CameraCheck`], per flight): markers seen by two cameras,
//!   and the reprojection residual of the triangulated ones.

mod craft;
mod motion;

pub use craft::{CameraCheck, CraftGyration, TemplateScale, camera_check, gyration, template_scale};
pub use motion::{
    CouplingCheck, FlightGravity, FlightMotion, GravityCheck, LaserPhase, LogCoverage, coupling_check, coverage,
    gravity_check, laser_offset_error, laser_phase, log_period,
};

use super::config::IngestError;
pub(crate) use super::config::{flights_verb, list_u32};

/// A laser-log shift of this many frames or more (it rounds to a frame) is an error.
pub const LASER_OFFSET_ERROR_FRAMES: f64 = 0.5;
/// A smaller shift is a warning when it is this many σ of the phase estimate
/// and more than [`LASER_OFFSET_WARN_GUARD`] of the guard window.
pub const LASER_OFFSET_WARN_SIGMA: f64 = 5.0;
/// The fraction of the guard window (the frames excluded around a pulse)
/// that a shift must exceed to warn: by then frames that near the true
/// pulse enter the segment fits. Below it the shift only moves the time at
/// which the pulse's geometry is evaluated (Δp and ΔL of two ballistic fits
/// do not depend on it), and our synthetic cameras' own exposure offset
/// (camera 2 0.2 ms after camera 1) shows as 0.1 ms.
pub const LASER_OFFSET_WARN_GUARD: f64 = 0.5;
/// A flight's motion shows pulses when one free-fall parabola over the whole
/// flight leaves this many times the noise of the piecewise fits (free fall
/// gives ≈ 1; the pulsed flights of every fixture and campaign measured ≥ 15).
pub const MOTION_PULSES_RATIO: f64 = 3.0;
/// A free-fit |g| this many σ from the known |g| is a warning, σ including
/// [`GRAVITY_FLOOR_REL`].
pub const GRAVITY_WARN_SIGMA: f64 = 5.0;
/// A systematic floor on the free-fit |g|'s σ, relative to |g|: the free fit
/// of noisy poses runs low (−0.9% at 0.6 px, −2.5% at 1 px on our synthetic
/// cameras, −1.9% on the foreign 0.6 px campaign), which its statistical σ
/// does not hold. A wrong frame rate or pulse times move it by far more (a
/// 5% error of the frame rate, 10%).
pub const GRAVITY_FLOOR_REL: f64 = 0.01;
/// Above this median |c_m_z|, N/W, the coupling is not physical (an error).
pub const COUPLING_LIMIT_N_PER_W: f64 = 1.0e-2;
/// The hover balance ⟨c_m_z·E⟩·f/(m·g) outside this range is a warning.
/// A hovering craft has 1; one that climbs or sinks under the pulses
/// legitimately departs from it (fixtures/ingest, a sinking flight, 0.49).
pub const HOVER_BALANCE_RANGE: [f64; 2] = [0.25, 4.0];
/// √(J_t/m) over the RMS marker distance from the centre of mass, outside
/// this range, is an error (mass, inertia or markers in other units).
pub const GYRATION_RANGE: [f64; 2] = [0.08, 12.0];
/// A triangulated/template distance ratio further than this from 1 is an error.
pub const TEMPLATE_SCALE_ERROR: f64 = 0.2;
/// … and further than this a warning.
pub const TEMPLATE_SCALE_WARN: f64 = 0.03;
/// A flight's median reprojection residual above this, px, is an error: the
/// DLT does not triangulate the tracks.
pub const REPROJECTION_LIMIT_PX: f64 = 20.0;

/// The statistics of every input check the ingest ran.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct InputChecks {
    /// Per flight: the log's times against the motion's pulse phase.
    pub laser_phase: Vec<LaserPhase>,
    /// Which flights have tracks, logged pulses and pulses in the motion.
    pub coverage: Option<LogCoverage>,
    /// The free-fit |g| against the known |g|.
    pub gravity: Option<GravityCheck>,
    /// The coupling magnitude and the hover balance.
    pub coupling: Option<CouplingCheck>,
    /// The craft file's mass, inertia and marker template against each other.
    pub craft: Option<CraftGyration>,
    /// Per flight: the template against the triangulated distances.
    pub template_scale: Vec<TemplateScale>,
    /// Per flight of 2D tracks: stereo coverage and reprojection residual.
    pub cameras: Vec<CameraCheck>,
}

impl InputChecks {
    /// The doubts the checks found (the errors stop the ingest instead).
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        let shifted: Vec<&LaserPhase> = self.laser_phase.iter().filter(|p| p.warns()).collect();
        if !shifted.is_empty() {
            let list: Vec<String> = shifted.iter().map(|p| p.describe()).collect();
            w.push(format!(
                "the laser log's times are shifted by less than a frame from the velocity jumps of the motion ({}): the pulse geometry is evaluated off the true pulse times",
                list.join("; ")
            ));
        }
        if let Some(c) = &self.coverage
            && !c.skipped.is_empty()
        {
            w.push(format!("flights {} left out: {}", list_u32(&c.skipped), c.describe()));
        }
        if let Some(g) = &self.gravity {
            w.extend(g.warning());
        }
        if let Some(c) = &self.coupling {
            w.extend(c.warning());
        }
        for s in &self.template_scale {
            if s.warns() {
                w.push(format!(
                    "flight {}: the triangulated marker distances are {:.4} × the craft template's (median of {} pairs): the DLT's scale or the template is off by {:+.1}%",
                    s.flight,
                    s.scale,
                    s.n_pairs,
                    100.0 * (s.scale - 1.0)
                ));
            }
        }
        w
    }

    /// (name, value) rows for a report table, one per check that ran.
    pub fn rows(&self) -> Vec<(String, String)> {
        let mut r = Vec::new();
        if !self.laser_phase.is_empty() {
            let measured: Vec<&LaserPhase> = self.laser_phase.iter().filter(|p| p.offset_s.is_finite()).collect();
            let worst = measured.iter().max_by(|a, b| a.z().abs().total_cmp(&b.z().abs()));
            r.push((
                "laser log − motion pulse times".into(),
                match worst {
                    Some(p) => format!(
                        "{} of {} flights measured; largest |z| in flight {}: {:+.1} µs ± {:.1} µs ({:+.3} frames, z = {:+.1}; warning above {} σ and {:.0} µs, error from {} frame)",
                        measured.len(),
                        self.laser_phase.len(),
                        p.flight,
                        1e6 * p.offset_s,
                        1e6 * p.offset_err_s,
                        p.frames(),
                        p.z(),
                        LASER_OFFSET_WARN_SIGMA,
                        1e6 * LASER_OFFSET_WARN_GUARD * p.guard_s,
                        LASER_OFFSET_ERROR_FRAMES
                    ),
                    None => format!("not measured in any of {} flights", self.laser_phase.len()),
                },
            ));
        }
        if let Some(c) = &self.coverage {
            r.push(("log coverage".into(), c.describe()));
        }
        if let Some(g) = &self.gravity {
            r.push(("free-fit |g| against the known |g|".into(), g.describe()));
        }
        if let Some(c) = &self.coupling {
            r.push(("median c_m_z (physical bound)".into(), c.describe_magnitude()));
            r.push(("hover balance ⟨c_m_z·E⟩·f/(m·g)".into(), c.describe_balance()));
        }
        if let Some(g) = &self.craft {
            r.push(("craft radius of gyration / marker radius".into(), g.describe()));
        }
        if !self.template_scale.is_empty() {
            let (lo, hi) = self
                .template_scale
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), s| (lo.min(s.scale), hi.max(s.scale)));
            r.push((
                "triangulated / template marker distances".into(),
                format!(
                    "{lo:.4} to {hi:.4} over {} flights (warning beyond ±{:.0}%, error beyond ±{:.0}%)",
                    self.template_scale.len(),
                    100.0 * TEMPLATE_SCALE_WARN,
                    100.0 * TEMPLATE_SCALE_ERROR
                ),
            ));
        }
        if !self.cameras.is_empty() {
            let worst =
                self.cameras.iter().map(|c| c.median_reprojection_px).filter(|v| v.is_finite()).fold(0.0, f64::max);
            r.push((
                "cameras".into(),
                format!(
                    "every flight triangulated; largest median reprojection residual of a flight {worst:.3} px (error above {REPROJECTION_LIMIT_PX} px)"
                ),
            ));
        }
        for w in self.warnings() {
            r.push(("warning".into(), w));
        }
        r
    }
}

impl std::fmt::Display for InputChecks {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for (k, v) in self.rows() {
            if k == "warning" {
                writeln!(f, "warning: {v}")?;
            } else {
                writeln!(f, "check, {k}: {v}")?;
            }
        }
        Ok(())
    }
}

/// Which input an error of a check concerns, for a caller that knows the files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CheckedInput {
    /// The laser log.
    Laser,
    /// The craft file (mass, inertia, marker template).
    Craft,
    /// The DLT calibration.
    Dlt,
}

impl IngestError {
    /// The input that a check's error names, if it is a check's error.
    pub fn checked_input(&self) -> Option<CheckedInput> {
        match self {
            IngestError::LaserOffset { .. } | IngestError::Unlogged { .. } | IngestError::CouplingMagnitude { .. } => {
                Some(CheckedInput::Laser)
            }
            IngestError::TemplateScale { .. } | IngestError::Gyration { .. } => Some(CheckedInput::Craft),
            IngestError::NoTriangulation { .. } => Some(CheckedInput::Dlt),
            _ => None,
        }
    }
}

/// The median of finite values (NaN when there is none).
pub(crate) fn median_of(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

#[cfg(test)]
mod tests;
