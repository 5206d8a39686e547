//! What the ingest chain reports: why a pulse was excluded, the per-flight
//! and whole-run summaries (every exclusion counted), the chain's output,
//! and the per-frame pose table.

use std::fmt;

use super::checks::InputChecks;
use super::segment::PhaseEstimate;
use super::triangulate::TimeOffsets;
use crate::lab::LabSummary;
use crate::pose::Pose;
use crate::pulses::MeasuredPulse;
use crate::table::{ColumnData, Table};
use crate::tracks::TriangulatedMarker;

/// Why a pulse was excluded.
#[derive(Debug, Clone, PartialEq)]
pub enum Exclusion {
    TooFewFramesBefore { found: usize, needed: usize },
    TooFewFramesAfter { found: usize, needed: usize },
    PoorBefore { rms_m: f64, limit_m: f64 },
    PoorAfter { rms_m: f64, limit_m: f64 },
    FitFailed { what: String },
}

impl fmt::Display for Exclusion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Exclusion::TooFewFramesBefore { found, needed } => write!(f, "{found} frames before (need {needed})"),
            Exclusion::TooFewFramesAfter { found, needed } => write!(f, "{found} frames after (need {needed})"),
            Exclusion::PoorBefore { rms_m, limit_m } => {
                write!(f, "segment before: RMS {rms_m:.3e} m > {limit_m:.3e} m")
            }
            Exclusion::PoorAfter { rms_m, limit_m } => write!(f, "segment after: RMS {rms_m:.3e} m > {limit_m:.3e} m"),
            Exclusion::FitFailed { what } => write!(f, "fit failed: {what}"),
        }
    }
}

/// A pulse flagged and excluded from the pulse table.
#[derive(Debug, Clone, PartialEq)]
pub struct ExcludedPulse {
    pub flight: u32,
    pub pulse: u32,
    pub t_s: f64,
    pub reason: Exclusion,
}

/// What happened to one flight.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FlightSummary {
    pub flight: u32,
    pub frames: usize,
    pub poses: usize,
    /// The marker deviation tolerance used for outliers, m.
    pub marker_tolerance_m: f64,
    pub pulses_kept: usize,
    pub pulses_excluded: usize,
    /// Pulse phase from the kinematics (repetition-rate mode only).
    pub phase: Option<PhaseEstimate>,
    /// Camera time offsets (when estimated).
    pub time_offsets: Option<TimeOffsets>,
    /// Pooled per-axis 1σ of the centre-of-mass positions about the fits, m.
    pub sigma_com_m: [f64; 3],
    /// Pooled per-axis 1σ of the rotation vectors about the fits, rad.
    pub sigma_rot_rad: [f64; 3],
}

/// Counts and medians of the whole run: every exclusion is counted here.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Summary {
    pub flights: Vec<FlightSummary>,
    pub frames: usize,
    /// Observations read (2D: per camera and marker; 3D: per marker).
    pub observations: usize,
    /// Observations that were NaN (treated as absent).
    pub missing_observations: usize,
    /// Markers in a frame seen by only one camera (not triangulated).
    pub single_camera_markers: usize,
    /// Markers whose triangulation failed (parallel rays).
    pub triangulation_failures: usize,
    /// Markers dropped for a reprojection residual above the limit.
    pub reprojection_outliers: usize,
    /// Frames with fewer than 3 usable markers (no pose).
    pub frames_too_few_markers: usize,
    /// Frames whose visible markers are collinear (no pose).
    pub frames_collinear: usize,
    /// Frames whose markers could not be made to fit the template (no pose).
    pub frames_inconsistent: usize,
    pub poses: usize,
    /// Frames without a pose (sum of the three above).
    pub poses_rejected: usize,
    /// Markers dropped as outliers from otherwise good frames.
    pub outlier_markers: usize,
    /// Frames repaired by exchanging two labels.
    pub label_swaps: usize,
    /// Poses excluded from the segment fits by the pulse guard window.
    pub frames_in_guard: usize,
    pub pulses_kept: usize,
    pub pulses_excluded: usize,
    pub excluded: Vec<ExcludedPulse>,
    /// Median RMS reprojection residual of the triangulated markers, px (NaN for 3D tracks).
    pub median_reprojection_px: f64,
    pub median_pose_rms_m: f64,
    pub median_segment_rms_m: f64,
    pub median_segment_rms_rad: f64,
    /// The gravity vector, lab tilt, beam axis and campaign alignment ([`crate::lab`]).
    pub lab: Option<LabSummary>,
    /// The consistency checks between the inputs ([`super::checks`]).
    pub checks: InputChecks,
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "flights: {}, frames: {}, observations: {} ({} missing)",
            self.flights.len(),
            self.frames,
            self.observations,
            self.missing_observations
        )?;
        writeln!(
            f,
            "poses: {} kept, {} rejected ({} with < 3 markers, {} collinear, {} inconsistent); {} outlier markers dropped, {} label swaps repaired",
            self.poses,
            self.poses_rejected,
            self.frames_too_few_markers,
            self.frames_collinear,
            self.frames_inconsistent,
            self.outlier_markers,
            self.label_swaps
        )?;
        writeln!(
            f,
            "markers not triangulated: {} seen by one camera, {} degenerate, {} reprojection outliers",
            self.single_camera_markers, self.triangulation_failures, self.reprojection_outliers
        )?;
        writeln!(
            f,
            "pulses: {} kept, {} excluded; {} frames in guard windows",
            self.pulses_kept, self.pulses_excluded, self.frames_in_guard
        )?;
        for e in &self.excluded {
            writeln!(f, "  excluded: flight {}, pulse {} (t = {:.6} s): {}", e.flight, e.pulse, e.t_s, e.reason)?;
        }
        writeln!(
            f,
            "median residuals: reprojection {:.3} px, pose {:.3e} m, segment {:.3e} m / {:.3e} rad",
            self.median_reprojection_px, self.median_pose_rms_m, self.median_segment_rms_m, self.median_segment_rms_rad
        )?;
        if let Some(lab) = &self.lab {
            write!(f, "{lab}")?;
        }
        write!(f, "{}", self.checks)?;
        for fl in &self.flights {
            if let Some(p) = &fl.phase {
                writeln!(
                    f,
                    "flight {}: pulse phase t0 = {:.6} s ± {:.2e} s from {} pulses (χ²/dof {:.2})",
                    fl.flight, p.t0_s, p.err_s, p.n_pulses, p.chi2_per_dof
                )?;
            }
            if let Some(o) = &fl.time_offsets {
                let list: Vec<String> =
                    o.offsets_s.iter().zip(&o.errors_s).map(|(v, e)| format!("{v:.3e} ± {e:.1e} s")).collect();
                writeln!(
                    f,
                    "flight {}: camera time offsets [{}], reprojection RMS {:.3} → {:.3} px",
                    fl.flight,
                    list.join(", "),
                    o.rms_before_px,
                    o.rms_after_px
                )?;
            }
        }
        Ok(())
    }
}

/// Everything the chain produces.
#[derive(Debug, Clone, PartialEq)]
pub struct IngestOutput {
    /// Accepted poses, all flights, in (flight, time) order.
    pub poses: Vec<Pose>,
    /// Kept pulses, in (flight, time) order.
    pub pulses: Vec<MeasuredPulse>,
    /// Every fitted segment's summary, in (flight, segment) order.
    pub segments: Vec<super::segments::SegmentSummary>,
    /// With `IngestConfig::keep_markers`: the markers the poses were fitted
    /// to, in (flight, frame, marker) order; else empty.
    pub markers: Vec<TriangulatedMarker>,
    pub summary: Summary,
}

fn push(t: &mut Table, name: &str, data: ColumnData) {
    // Every column is built from the same slice of records: equal lengths and
    // distinct names hold by construction.
    t.push(name, data).expect("pose table columns are built with equal lengths and distinct names");
}

/// The per-frame pose table:
/// `flight, frame, t_s, x_m, y_m, z_m, theta_x_rad, theta_y_rad, rms_residual_m, n_markers`.
pub fn pose_table(poses: &[Pose]) -> Table {
    let mut t = Table::new();
    let col = |f: fn(&Pose) -> f64| ColumnData::F64(poses.iter().map(f).collect());
    push(&mut t, "flight", ColumnData::I64(poses.iter().map(|p| i64::from(p.flight)).collect()));
    push(&mut t, "frame", ColumnData::I64(poses.iter().map(|p| p.frame).collect()));
    push(&mut t, "t_s", col(|p| p.t_s));
    push(&mut t, "x_m", col(|p| p.com_m.x));
    push(&mut t, "y_m", col(|p| p.com_m.y));
    push(&mut t, "z_m", col(|p| p.com_m.z));
    push(&mut t, "theta_x_rad", col(|p| p.attitude.theta_x_rad));
    push(&mut t, "theta_y_rad", col(|p| p.attitude.theta_y_rad));
    push(&mut t, "rms_residual_m", col(|p| p.rms_residual_m));
    push(&mut t, "n_markers", ColumnData::I64(poses.iter().map(|p| p.n_markers as i64).collect()));
    t.set_units(|name| POSE_UNITS.iter().find(|(n, _)| *n == name).map(|(_, u)| u.to_string()));
    t
}

/// The unit of each column of [`pose_table`] (SI; `1` for counts and indices).
pub const POSE_UNITS: [(&str, &str); 10] = [
    ("flight", "1"),
    ("frame", "1"),
    ("t_s", "s"),
    ("x_m", "m"),
    ("y_m", "m"),
    ("z_m", "m"),
    ("theta_x_rad", "rad"),
    ("theta_y_rad", "rad"),
    ("rms_residual_m", "m"),
    ("n_markers", "1"),
];
