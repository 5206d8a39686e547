//! The whole ingest chain: tracks + rig + craft + laser pulses (or the
//! repetition rate) → per-frame poses + per-pulse records + a quality
//! summary (paper §3.A, Eqs. (1), (2), (17)).
//!
//! 1. **Checks and grouping.** Observations are grouped by flight and frame.
//!    Errors ([`IngestError`]): an unknown marker, a camera missing from the
//!    rig, a non-finite time, disagreeing times within a frame, time going
//!    backwards, two frames at the same time, a repeated observation.
//!    Counted exclusions: a NaN observation (missing), a marker seen by one
//!    camera only, a frame with fewer than 3 usable markers.
//! 2. **Triangulation** ([`super::triangulate`]) of every marker seen by ≥ 2
//!    cameras, optionally after estimating constant camera time offsets.
//! 3. **Pose** ([`super::pose`]): Kabsch fit per frame; frames with a marker
//!    deviating by more than the tolerance (by default `outlier_factor` ×
//!    the flight's median RMS residual) are repaired (label swap, dropped
//!    outliers) or rejected, and counted.
//! 4. **Segments** ([`super::segment`]) between pulses (from the log, or at
//!    the repetition rate with the phase found from the kinematics), frames
//!    within the guard window of a pulse excluded.
//! 5. **Per pulse**: Δp = m·(v_after − v_before) and ΔL = J_t·(Ω_after −
//!    Ω_before), both fits evaluated at the pulse time (Eqs. (1), (2)); the
//!    before-fit's state at the pulse time gives θ, φ, θx, θy and the offsets
//!    from the beam axis r_s, r_k, r_x, r_y; the coefficients follow
//!    `docs/conventions.md` (the paper's signs: the craft leans towards −s,
//!    and each c_L raises its angle): c_m_i = Δp_i/E, c_m_s = Δp·s/E,
//!    c_m_k = Δp·k/E, and c_L_e = ΔL·(e × ẑ)/E for e = x̂, ŷ, s, k, i.e.
//!    c_L_x = −ΔL_y/E, c_L_y = ΔL_x/E, c_L_s = −ΔL·k/E, c_L_k = ΔL·s/E.
//!
//! **Uncertainties.** Each segment fit's covariance (XᵀX)⁻¹, scaled by the
//! residual variance per lab axis. By default (`pool_variance`) that variance
//! is pooled over all good segments of the flight (the measurement noise is a
//! property of the rig, and pooling gives many degrees of freedom, so that 2σ
//! really covers ≈ 95%); otherwise each segment's own. The before and after
//! fits are independent of each other, but a segment is shared by the pulses
//! on either side of it, which makes their coefficient errors anticorrelated
//! (ρ ≈ −½): each pulse's correlation with the previous one is written in
//! the `<coefficient>_corr_prev` columns, for the fit's generalised least
//! squares. Angle errors come from the rotation-vector
//! covariance through the numerical Jacobian of the angles; errors of
//! s/k-projected values include the φ error. Correlations between the
//! position and attitude fits of one segment are neglected.

use std::collections::HashMap;
use std::fmt;

use nalgebra::{Matrix3, Rotation3, Vector3};

use super::camera::Rig;
use super::lab::{BeamAxis, BeamFrame, BeamSource, CampaignAlignment, GravityEstimate, GravitySetting, LabSummary};
use super::pose::{self, MAX_MARKERS, Pose, PoseError};
use super::segment::{self, PhaseEstimate, PhaseOptions, SegmentFit};
use super::triangulate::{self, ImageGrid, Sight, TimeOffsets};
use crate::craft::{Craft, CraftError};
use crate::geometry::{Attitude, plane_basis, tilt_axis};
use crate::pulses::{Coefficients, FitDetail, Geometry, Measured, MeasuredPulse, Pulse};
use crate::table::{ColumnData, Table};
use crate::tracks::{LaserPulse, LaserSource, Tracks};

pub use super::lab::G0;

/// Options of the ingest chain.
#[derive(Debug, Clone, PartialEq)]
pub struct IngestConfig {
    /// Gravity: estimated over all free-flight segments (default) or given ([`super::lab`]).
    pub gravity: GravitySetting,
    /// Frames with |t − t_pulse| < guard are excluded from the segment fits (plasma flash), s.
    pub guard_s: f64,
    /// A pulse needs at least this many frames in each adjacent segment.
    pub min_frames_per_segment: usize,
    /// A segment whose residual RMS exceeds this factor × the flight's pooled RMS is too poor.
    pub max_segment_rms_ratio: f64,
    /// An absolute limit on a segment's centre-of-mass RMS residual, m.
    pub max_segment_rms_m: Option<f64>,
    /// Marker deviation tolerance = this factor × the flight's median pose RMS (if no fixed tolerance).
    pub outlier_factor: f64,
    /// A fixed marker deviation tolerance, m (overrides `outlier_factor`).
    pub marker_tolerance_m: Option<f64>,
    /// Triangulated markers with a larger RMS reprojection residual are dropped (counted), px.
    pub max_reprojection_px: Option<f64>,
    /// Estimate and correct constant sub-frame time offsets between cameras.
    pub estimate_time_offsets: bool,
    /// Search range of the time offsets, in frame intervals (≤ 1).
    pub max_time_offset_frames: f64,
    /// The beam axis (calibration frame); `None`: the vertical −ĝ through the origin.
    pub beam: Option<BeamAxis>,
    /// Pool the residual variance over the flight's good segments (else per segment).
    pub pool_variance: bool,
}

impl Default for IngestConfig {
    fn default() -> Self {
        IngestConfig {
            gravity: GravitySetting::default(),
            guard_s: 1.0e-3,
            min_frames_per_segment: 5,
            max_segment_rms_ratio: 3.0,
            max_segment_rms_m: None,
            outlier_factor: 6.0,
            marker_tolerance_m: None,
            max_reprojection_px: None,
            estimate_time_offsets: false,
            max_time_offset_frames: 0.5,
            beam: None,
            pool_variance: true,
        }
    }
}

/// A bad input to the ingest chain, naming the flight/frame/marker/camera.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IngestError {
    #[error("craft: {0}")]
    Craft(#[from] CraftError),
    #[error("craft: the marker template has {found} markers; a pose needs at least 3")]
    TemplateTooSmall { found: usize },
    #[error("craft: the marker template has {found} markers, more than the {max} supported")]
    TemplateTooLarge { found: usize, max: usize },
    #[error("craft: the template markers are collinear: the roll about their line is not determined")]
    TemplateCollinear,
    #[error("no observations")]
    NoTracks,
    #[error("2D tracks need a DLT calibration (rig)")]
    NoCalibration,
    #[error("flight {flight}, frame {frame}: unknown marker {marker:?}; the craft has {known}")]
    UnknownMarker { flight: u32, frame: i64, marker: String, known: String },
    #[error(
        "flight {flight}, frame {frame}, marker {marker:?}: camera {camera} is not in the rig (cameras 1..={n_cameras})"
    )]
    CameraMissing { flight: u32, frame: i64, marker: String, camera: u32, n_cameras: usize },
    #[error("flight {flight}, frame {frame}: time t_s = {t_s} is not finite")]
    NonFiniteTime { flight: u32, frame: i64, t_s: f64 },
    #[error("flight {flight}, frame {frame}: observations disagree on the frame time ({t1_s} s vs {t2_s} s)")]
    InconsistentFrameTime { flight: u32, frame: i64, t1_s: f64, t2_s: f64 },
    #[error(
        "flight {flight}, frame {frame}: time goes backwards (t_s = {t_s} after frame {previous_frame} at {previous_t_s})"
    )]
    TimeBackwards { flight: u32, frame: i64, t_s: f64, previous_frame: i64, previous_t_s: f64 },
    #[error("flight {flight}: frames {previous_frame} and {frame} have the same time {t_s} s (duplicated frame)")]
    DuplicateFrame { flight: u32, frame: i64, previous_frame: i64, t_s: f64 },
    #[error("flight {flight}, frame {frame}, marker {marker:?}{}: observed twice", .camera.map(|c| format!(", camera {c}")).unwrap_or_default())]
    DuplicateObservation { flight: u32, frame: i64, marker: String, camera: Option<u32> },
    #[error("laser log, flight {flight}, pulse {pulse}: {what}")]
    Laser { flight: u32, pulse: usize, what: String },
    #[error("laser: {what}")]
    RepRate { what: String },
    #[error("flight {flight}: the pulse phase could not be found from the kinematics: {source}")]
    Phase { flight: u32, source: segment::SegmentError },
    #[error("config: {what}")]
    Config { what: String },
}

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
    /// The gravity vector, lab tilt, beam axis and campaign alignment ([`super::lab`]).
    pub lab: Option<LabSummary>,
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
    pub summary: Summary,
}

/// Per-flight grouped input: frame numbers, times and the dense lab
/// positions (n_frames × n_markers, NaN missing) or image grid.
struct FlightInput {
    flight: u32,
    frames: Vec<i64>,
    grid2d: Option<ImageGrid>,
    lab: Vec<Vector3<f64>>,
    times: Vec<f64>,
}

/// The two per-flight passes of [`ingest_with_progress`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IngestPass {
    /// Triangulation, poses and pulse times.
    Poses,
    /// Segment fits and the per-pulse records (after the gravity estimate).
    Segments,
}

/// Run the whole chain. `rig` is needed for 2D tracks only.
pub fn ingest(
    tracks: &Tracks,
    rig: Option<&Rig>,
    craft: &Craft,
    laser: &LaserSource,
    cfg: &IngestConfig,
) -> Result<IngestOutput, IngestError> {
    ingest_with_progress(tracks, rig, craft, laser, cfg, &mut |_, _, _| {})
}

/// [`ingest`], calling `progress(pass, flights done, flights)` after each
/// flight of each pass (for a progress bar; it does not change the result).
pub fn ingest_with_progress(
    tracks: &Tracks,
    rig: Option<&Rig>,
    craft: &Craft,
    laser: &LaserSource,
    cfg: &IngestConfig,
    progress: &mut dyn FnMut(IngestPass, usize, usize),
) -> Result<IngestOutput, IngestError> {
    check_config(cfg)?;
    craft.validate()?;
    let names: Vec<&str> = craft.markers_m.keys().map(String::as_str).collect();
    if names.len() < 3 {
        return Err(IngestError::TemplateTooSmall { found: names.len() });
    }
    if names.len() > MAX_MARKERS {
        return Err(IngestError::TemplateTooLarge { found: names.len(), max: MAX_MARKERS });
    }
    let template: Vec<Vector3<f64>> = craft.markers_m.values().map(|p| Vector3::from(*p)).collect();
    if matches!(pose::kabsch(&template, &template), Err(PoseError::Collinear)) {
        return Err(IngestError::TemplateCollinear);
    }
    let com_body = Vector3::from(craft.com_m);
    if let LaserSource::RepRate { rep_rate_hz, energy_j } = laser {
        if !(rep_rate_hz.is_finite() && *rep_rate_hz > 0.0) {
            return Err(IngestError::RepRate { what: format!("repetition rate {rep_rate_hz} Hz is not positive") });
        }
        if !(energy_j.is_finite() && *energy_j > 0.0) {
            return Err(IngestError::RepRate { what: format!("pulse energy {energy_j} J is not positive") });
        }
    }
    let mut summary = Summary::default();
    let flights = group(tracks, rig, &names, &mut summary)?;
    let mut out_poses = Vec::new();
    let mut out_pulses: Vec<MeasuredPulse> = Vec::new();
    let mut reproj = Vec::new();
    let mut pose_rms = Vec::new();
    let mut seg_rms = (Vec::new(), Vec::new());
    // Pass 1, per flight: triangulation, poses and pulse times (the phase
    // search, without a log, with the nominal gravity).
    let nominal_g = cfg.gravity.nominal();
    let mut staged = Vec::with_capacity(flights.len());
    let n_flights = flights.len();
    for fl in flights {
        let mut fs = FlightSummary { flight: fl.flight, frames: fl.frames.len(), ..Default::default() };
        summary.frames += fl.frames.len();
        // 2. Triangulation.
        let lab = match (&fl.grid2d, rig) {
            (Some(grid), Some(rig)) => {
                let grid = if cfg.estimate_time_offsets && grid.n_cameras >= 2 {
                    match triangulate::estimate_time_offsets(grid, rig, cfg.max_time_offset_frames) {
                        Ok(o) => {
                            let mut g = grid.clone();
                            for (c, off) in o.offsets_s.iter().enumerate().skip(1) {
                                g = g.shifted(c, *off);
                            }
                            fs.time_offsets = Some(o);
                            g
                        }
                        Err(_) => grid.clone(),
                    }
                } else {
                    grid.clone()
                };
                triangulate_grid(&grid, rig, cfg, &mut summary, &mut reproj)
            }
            _ => fl.lab,
        };
        // 3. Poses.
        let poses = fit_poses(fl.flight, &fl.frames, &fl.times, &lab, &template, &com_body, cfg, &mut summary, &mut fs);
        pose_rms.extend(poses.iter().map(|p| p.rms_residual_m));
        fs.poses = poses.len();
        let pulses = flight_pulse_times(fl.flight, &poses, laser, cfg, &nominal_g, &mut fs)?;
        staged.push((fl.flight, poses, pulses, fs));
        progress(IngestPass::Poses, staged.len(), n_flights);
    }
    // The gravity vector: given, or estimated over every segment of every
    // flight ([`super::lab::estimate_gravity`]); then, without a log, the
    // phases again with it.
    let gravity = match cfg.gravity {
        GravitySetting::Given(g) => GravityEstimate::given(g),
        GravitySetting::Estimate { magnitude_m_s2 } => {
            let needed = cfg.min_frames_per_segment.max(4);
            let mut segs: Vec<&[Pose]> = Vec::new();
            for (_, poses, (times, _, _), _) in &staged {
                let (ranges, _) = segment::split(poses, times, cfg.guard_s);
                segs.extend(ranges.into_iter().filter(|r| r.len() >= needed).map(|r| &poses[r]));
            }
            super::lab::estimate_gravity(&segs, magnitude_m_s2, cfg.max_segment_rms_ratio)
                .unwrap_or_else(|| GravityEstimate { given: false, ..GravityEstimate::given(nominal_g) })
        }
    };
    let g_vec = gravity.g_m_s2;
    if matches!(laser, LaserSource::RepRate { .. }) && !gravity.given && g_vec != nominal_g {
        for (flight, poses, pulses, fs) in &mut staged {
            *pulses = flight_pulse_times(*flight, poses, laser, cfg, &g_vec, fs)?;
        }
    }
    let beam_source = if cfg.beam.is_some() { BeamSource::Given } else { BeamSource::Assumed };
    let beam = cfg.beam.unwrap_or(BeamAxis { point_m: Vector3::zeros(), direction: gravity.up() });
    let frame = BeamFrame::new(&beam);
    // Pass 2: segment fits with the gravity vector, per-pulse records in the beam frame.
    for (done, (flight, poses, (times, energies, t_var), mut fs)) in staged.into_iter().enumerate() {
        if done > 0 {
            progress(IngestPass::Segments, done, n_flights);
        }
        let (segs, guarded) = segment::split(&poses, &times, cfg.guard_s);
        summary.frames_in_guard += guarded;
        let fits: Vec<Option<SegmentFit>> = segs
            .iter()
            .map(|s| {
                (s.len() >= cfg.min_frames_per_segment.max(3))
                    .then(|| {
                        segment::fit_segment(
                            &poses[s.clone()],
                            &g_vec,
                            craft.inertia_transverse_kg_m2,
                            craft.inertia_axial_kg_m2,
                        )
                        .ok()
                    })
                    .flatten()
            })
            .collect();
        for f in fits.iter().flatten() {
            seg_rms.0.push(f.rms_m);
            seg_rms.1.push(f.rms_rad);
        }
        // Pooled variances and the quality limit.
        let (pool_all, _) = pooled(fits.iter().flatten());
        let rms_pool = (pool_all.0.sum()).sqrt();
        // A 1 nm floor keeps noise-free data (rounding-level residuals) from being flagged.
        let mut limit = (cfg.max_segment_rms_ratio * rms_pool).max(1e-9);
        if let Some(abs) = cfg.max_segment_rms_m {
            limit = limit.min(abs);
        }
        if limit.is_nan() || limit <= 0.0 {
            limit = cfg.max_segment_rms_m.unwrap_or(f64::INFINITY);
        }
        let good = |f: &SegmentFit| f.rms_m <= limit;
        let (pool, _) = pooled(fits.iter().flatten().filter(|&f| good(f)));
        fs.sigma_com_m = [pool.0.x.sqrt(), pool.0.y.sqrt(), pool.0.z.sqrt()];
        fs.sigma_rot_rad = [pool.1.x.sqrt(), pool.1.y.sqrt(), pool.1.z.sqrt()];
        for (k, &tp) in times.iter().enumerate() {
            let pulse = (k + 1) as u32;
            let exclude = |reason| ExcludedPulse { flight, pulse, t_s: tp, reason };
            let needed = cfg.min_frames_per_segment.max(3);
            let (nb, na) = (segs[k].len(), segs[k + 1].len());
            let reason = match (&fits[k], &fits[k + 1]) {
                _ if nb < needed => Some(Exclusion::TooFewFramesBefore { found: nb, needed }),
                _ if na < needed => Some(Exclusion::TooFewFramesAfter { found: na, needed }),
                (None, _) | (_, None) => Some(Exclusion::FitFailed { what: "degenerate segment".into() }),
                (Some(b), _) if !good(b) => Some(Exclusion::PoorBefore { rms_m: b.rms_m, limit_m: limit }),
                (_, Some(a)) if !good(a) => Some(Exclusion::PoorAfter { rms_m: a.rms_m, limit_m: limit }),
                _ => None,
            };
            if let Some(r) = reason {
                summary.excluded.push(exclude(r));
                fs.pulses_excluded += 1;
                continue;
            }
            let (Some(b), Some(a)) = (&fits[k], &fits[k + 1]) else { continue };
            let var_of = |f: &SegmentFit| if cfg.pool_variance { pool } else { f.residual_variances() };
            let mut rec = pulse_record(
                flight,
                pulse,
                Measured::new(tp, t_var[k].sqrt()),
                energies[k],
                (b, a),
                var_of(b),
                var_of(a),
                craft,
                &frame,
            );
            if let Some(prev) = out_pulses.last()
                && prev.flight == flight
                && prev.pulse + 1 == pulse
            {
                rec.detail.corr_prev = neighbour_correlations(prev, &rec, b, &var_of(b), craft, &frame);
            }
            out_pulses.push(rec);
            fs.pulses_kept += 1;
        }
        summary.pulses_kept += fs.pulses_kept;
        summary.pulses_excluded += fs.pulses_excluded;
        summary.flights.push(fs);
        out_poses.extend(poses);
    }
    progress(IngestPass::Segments, n_flights, n_flights);
    summary.lab = Some(LabSummary {
        gravity_m_s2: g_vec.into(),
        gravity_given: gravity.given,
        gravity_segments: gravity.n_segments,
        tilt: gravity.tilt(),
        beam_point_m: beam.point_m.into(),
        beam_direction: beam.direction.into(),
        beam_source,
        beam_gravity_angle_rad: super::lab::beam_gravity_angle(&beam, &gravity),
        alignment: CampaignAlignment::from_pulses(&out_pulses),
    });
    summary.poses = out_poses.len();
    summary.poses_rejected = summary.frames_too_few_markers + summary.frames_collinear + summary.frames_inconsistent;
    summary.median_reprojection_px = median(&mut reproj);
    summary.median_pose_rms_m = median(&mut pose_rms);
    summary.median_segment_rms_m = median(&mut seg_rms.0);
    summary.median_segment_rms_rad = median(&mut seg_rms.1);
    Ok(IngestOutput { poses: out_poses, pulses: out_pulses, summary })
}

/// Pulse times, energies and time variances (s²) of one flight.
type PulseTimes = (Vec<f64>, Vec<f64>, Vec<f64>);

/// Pulse times, energies and time variances of one flight: from the log, or
/// at the repetition rate with the phase found from the kinematics under the
/// gravity vector `g`.
fn flight_pulse_times(
    flight: u32,
    poses: &[Pose],
    laser: &LaserSource,
    cfg: &IngestConfig,
    g: &Vector3<f64>,
    fs: &mut FlightSummary,
) -> Result<PulseTimes, IngestError> {
    Ok(match laser {
        LaserSource::Log(log) => {
            let (t, e) = flight_pulses(flight, log)?;
            let n = t.len();
            (t, e, vec![0.0; n])
        }
        LaserSource::RepRate { rep_rate_hz, energy_j } => {
            if poses.len() < 2 {
                return Err(IngestError::Phase {
                    flight,
                    source: segment::SegmentError::Phase { what: format!("only {} poses", poses.len()) },
                });
            }
            let opts = PhaseOptions {
                rep_rate_hz: *rep_rate_hz,
                gravity_m_s2: *g,
                guard_s: cfg.guard_s,
                min_frames: cfg.min_frames_per_segment,
            };
            let ph = segment::estimate_phase(poses, &opts).map_err(|source| IngestError::Phase { flight, source })?;
            let t = segment::pulse_grid(ph.t0_s, *rep_rate_hz, poses[0].t_s, poses[poses.len() - 1].t_s);
            let n = t.len();
            fs.phase = Some(ph);
            (t, vec![*energy_j; n], vec![ph.err_s * ph.err_s; n])
        }
    })
}

fn check_config(cfg: &IngestConfig) -> Result<(), IngestError> {
    let bad = |what: String| Err(IngestError::Config { what });
    match cfg.gravity {
        GravitySetting::Given(g) => {
            if let Err(e) = super::lab::gravity_vector("gravity", g.into()) {
                return bad(e.to_string());
            }
        }
        GravitySetting::Estimate { magnitude_m_s2: Some(m) } if !(m.is_finite() && m > 0.0) => {
            return bad(format!("gravity magnitude {m} m/s² must be finite and positive"));
        }
        GravitySetting::Estimate { .. } => {}
    }
    if !(cfg.guard_s.is_finite() && cfg.guard_s >= 0.0) {
        return bad(format!("guard window {} s must be finite and ≥ 0", cfg.guard_s));
    }
    if !(cfg.outlier_factor.is_finite() && cfg.outlier_factor > 0.0) {
        return bad(format!("outlier factor {} must be positive", cfg.outlier_factor));
    }
    if cfg.max_segment_rms_ratio.is_nan() || cfg.max_segment_rms_ratio <= 0.0 {
        return bad(format!("segment RMS ratio {} must be positive", cfg.max_segment_rms_ratio));
    }
    if let Some(b) = &cfg.beam
        && let Err(e) = BeamAxis::new("beam", b.point_m.into(), b.direction.into())
    {
        return bad(e.to_string());
    }
    Ok(())
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let n = v.len();
    let (lo, mid, _) = v.select_nth_unstable_by(n / 2, f64::total_cmp);
    let mid = *mid;
    if n % 2 == 1 { mid } else { 0.5 * (lo.iter().copied().fold(f64::NEG_INFINITY, f64::max) + mid) }
}

/// Pooled per-axis residual variances (centre of mass m², rotation rad²) and their dof.
fn pooled<'a>(fits: impl Iterator<Item = &'a SegmentFit>) -> ((Vector3<f64>, Vector3<f64>), usize) {
    let (mut c, mut r, mut dof) = (Vector3::zeros(), Vector3::zeros(), 0usize);
    for f in fits {
        c += Vector3::new(f.com[0].rss, f.com[1].rss, f.com[2].rss);
        r += Vector3::new(f.att[0].rss, f.att[1].rss, f.att[2].rss);
        dof += f.n_frames.saturating_sub(2);
    }
    if dof == 0 {
        return ((Vector3::from_element(f64::NAN), Vector3::from_element(f64::NAN)), 0);
    }
    ((c / dof as f64, r / dof as f64), dof)
}

/// The laser log's pulses of one flight, checked: finite times, strictly increasing, positive energies.
fn flight_pulses(flight: u32, log: &[LaserPulse]) -> Result<(Vec<f64>, Vec<f64>), IngestError> {
    let mut t = Vec::new();
    let mut e = Vec::new();
    for p in log.iter().filter(|p| p.flight == flight) {
        let pulse = t.len() + 1;
        let err = |what: String| IngestError::Laser { flight, pulse, what };
        if !p.t_s.is_finite() {
            return Err(err(format!("time t_s = {} is not finite", p.t_s)));
        }
        if !(p.energy_j.is_finite() && p.energy_j > 0.0) {
            return Err(err(format!("energy_J = {} is not a positive number", p.energy_j)));
        }
        if let Some(&last) = t.last()
            && p.t_s <= last
        {
            return Err(err(format!("time {} s does not come after the previous pulse at {last} s", p.t_s)));
        }
        t.push(p.t_s);
        e.push(p.energy_j);
    }
    Ok((t, e))
}

/// (flight, frame, t_s) of observation i.
type KeyFn<'a> = Box<dyn Fn(usize) -> (u32, i64, f64) + 'a>;

/// Group the observations by flight and frame, with the checks of step 1.
fn group(
    tracks: &Tracks,
    rig: Option<&Rig>,
    names: &[&str],
    summary: &mut Summary,
) -> Result<Vec<FlightInput>, IngestError> {
    let index: HashMap<&str, usize> = names.iter().enumerate().map(|(i, n)| (*n, i)).collect();
    let known = || names.join(", ");
    let nm = names.len();
    // (flight, frame, t_s) of observation i, and a sorted order.
    let (n, key): (usize, KeyFn) = match tracks {
        Tracks::Image(o) => (o.len(), Box::new(|i| (o[i].flight, o[i].frame, o[i].t_s))),
        Tracks::Lab(o) => (o.len(), Box::new(|i| (o[i].flight, o[i].frame, o[i].t_s))),
    };
    if n == 0 {
        return Err(IngestError::NoTracks);
    }
    let rig = match tracks {
        Tracks::Image(_) => Some(rig.ok_or(IngestError::NoCalibration)?),
        Tracks::Lab(_) => None,
    };
    let nc = rig.map_or(0, Rig::n_cameras);
    summary.observations = n;
    let mut order: Vec<u32> = (0..n as u32).collect();
    order.sort_unstable_by_key(|&i| {
        let (f, fr, _) = key(i as usize);
        (f, fr)
    });
    let mut flights: Vec<FlightInput> = Vec::new();
    let mut start = 0;
    while start < n {
        let (flight, frame, t0) = key(order[start] as usize);
        let mut end = start + 1;
        while end < n {
            let (f, fr, _) = key(order[end] as usize);
            if f != flight || fr != frame {
                break;
            }
            end += 1;
        }
        if !t0.is_finite() {
            return Err(IngestError::NonFiniteTime { flight, frame, t_s: t0 });
        }
        if flights.last().is_none_or(|f| f.flight != flight) {
            flights.push(FlightInput { flight, frames: Vec::new(), grid2d: None, lab: Vec::new(), times: Vec::new() });
        }
        let fl = flights.last_mut().ok_or(IngestError::NoTracks)?;
        if let (Some(&pf), Some(&pt)) = (fl.frames.last(), fl.times.last()) {
            if t0 == pt {
                return Err(IngestError::DuplicateFrame { flight, frame, previous_frame: pf, t_s: t0 });
            }
            if t0 < pt {
                return Err(IngestError::TimeBackwards {
                    flight,
                    frame,
                    t_s: t0,
                    previous_frame: pf,
                    previous_t_s: pt,
                });
            }
        }
        let fi = fl.frames.len();
        fl.frames.push(frame);
        fl.times.push(t0);
        // An observation's time must be the frame's, and its marker the craft's.
        let marker_at = |t_s: f64, marker: &str| -> Result<usize, IngestError> {
            check_time(flight, frame, t0, t_s)?;
            index.get(marker).copied().ok_or_else(|| IngestError::UnknownMarker {
                flight,
                frame,
                marker: marker.to_string(),
                known: known(),
            })
        };
        match tracks {
            Tracks::Image(obs) => {
                let Some(rig) = rig else { return Err(IngestError::NoCalibration) };
                let grid = fl.grid2d.get_or_insert_with(|| ImageGrid::new(Vec::new(), nm, nc));
                grid.times_s.push(t0);
                grid.uv_px.resize(grid.uv_px.len() + nm * nc, [f64::NAN; 2]);
                for &oi in &order[start..end] {
                    let o = &obs[oi as usize];
                    let m = marker_at(o.t_s, &o.marker)?;
                    if rig.camera(o.camera).is_none() {
                        return Err(IngestError::CameraMissing {
                            flight,
                            frame,
                            marker: o.marker.clone(),
                            camera: o.camera,
                            n_cameras: rig.n_cameras(),
                        });
                    }
                    if !(o.u_px.is_finite() && o.v_px.is_finite()) {
                        summary.missing_observations += 1;
                        continue;
                    }
                    let k = grid.index(fi, m, o.camera as usize - 1);
                    if grid.uv_px[k][0].is_finite() {
                        return Err(IngestError::DuplicateObservation {
                            flight,
                            frame,
                            marker: o.marker.clone(),
                            camera: Some(o.camera),
                        });
                    }
                    grid.uv_px[k] = [o.u_px, o.v_px];
                }
            }
            Tracks::Lab(obs) => {
                fl.lab.resize(fl.lab.len() + nm, Vector3::from_element(f64::NAN));
                for &oi in &order[start..end] {
                    let o = &obs[oi as usize];
                    let m = marker_at(o.t_s, &o.marker)?;
                    let p = Vector3::new(o.x_m, o.y_m, o.z_m);
                    if !p.iter().all(|v| v.is_finite()) {
                        summary.missing_observations += 1;
                        continue;
                    }
                    let k = fi * nm + m;
                    if fl.lab[k].x.is_finite() {
                        return Err(IngestError::DuplicateObservation {
                            flight,
                            frame,
                            marker: o.marker.clone(),
                            camera: None,
                        });
                    }
                    fl.lab[k] = p;
                }
            }
        }
        start = end;
    }
    Ok(flights)
}

fn check_time(flight: u32, frame: i64, t0: f64, t: f64) -> Result<(), IngestError> {
    if !t.is_finite() {
        return Err(IngestError::NonFiniteTime { flight, frame, t_s: t });
    }
    if (t - t0).abs() > 1e-6 {
        return Err(IngestError::InconsistentFrameTime { flight, frame, t1_s: t0, t2_s: t });
    }
    Ok(())
}

/// Triangulate every marker of every frame seen by ≥ 2 cameras.
fn triangulate_grid(
    grid: &ImageGrid,
    rig: &Rig,
    cfg: &IngestConfig,
    summary: &mut Summary,
    reproj: &mut Vec<f64>,
) -> Vec<Vector3<f64>> {
    let (nf, nm) = (grid.n_frames(), grid.n_markers);
    let mut lab = vec![Vector3::from_element(f64::NAN); nf * nm];
    let mut sights: Vec<Sight> = Vec::with_capacity(grid.n_cameras);
    // Each marker's last triangulated position seeds the next frame's weights.
    let mut seed = vec![Vector3::from_element(f64::NAN); nm];
    for i in 0..nf {
        for m in 0..nm {
            sights.clear();
            for (c, cam) in rig.cameras.iter().enumerate().take(grid.n_cameras) {
                let p = grid.get(i, m, c);
                if p[0].is_finite() && p[1].is_finite() {
                    sights.push(Sight { camera: cam, u_px: p[0], v_px: p[1] });
                }
            }
            match sights.len() {
                0 => {}
                1 => summary.single_camera_markers += 1,
                _ => match triangulate::triangulate_seeded(&sights, |_| 1.0, Some(&seed[m])).map(|(t, _)| t) {
                    Ok(t) => {
                        if cfg.max_reprojection_px.is_some_and(|mx| t.residual_px.is_nan() || t.residual_px > mx) {
                            summary.reprojection_outliers += 1;
                        } else {
                            reproj.push(t.residual_px);
                            lab[i * nm + m] = t.position_m;
                            seed[m] = t.position_m;
                        }
                    }
                    Err(_) => summary.triangulation_failures += 1,
                },
            }
        }
    }
    lab
}

#[allow(clippy::too_many_arguments)]
fn fit_poses(
    flight: u32,
    frames: &[i64],
    times: &[f64],
    lab: &[Vector3<f64>],
    template: &[Vector3<f64>],
    com_body: &Vector3<f64>,
    cfg: &IngestConfig,
    summary: &mut Summary,
    fs: &mut FlightSummary,
) -> Vec<Pose> {
    let nm = template.len();
    let first: Vec<Result<pose::RigidFit, PoseError>> =
        (0..frames.len()).map(|i| pose::kabsch(template, &lab[i * nm..(i + 1) * nm])).collect();
    let tol = cfg.marker_tolerance_m.unwrap_or_else(|| {
        let mut r: Vec<f64> = first.iter().filter_map(|f| f.as_ref().ok().map(|f| f.rms_m)).collect();
        (cfg.outlier_factor * median(&mut r)).max(1e-9)
    });
    fs.marker_tolerance_m = tol;
    let mut poses = Vec::with_capacity(frames.len());
    for (i, f) in first.into_iter().enumerate() {
        let obs = &lab[i * nm..(i + 1) * nm];
        let fit = match f {
            Ok(f) if f.max_deviation_m <= tol => Ok((f, pose::Repairs::default())),
            Ok(_) => pose::fit_robust(template, obs, tol).map(|r| (r.fit, r.repairs)),
            Err(e) => Err(e),
        };
        match fit {
            Ok((f, rep)) => {
                summary.outlier_markers += rep.outliers as usize;
                summary.label_swaps += usize::from(rep.swap.is_some());
                poses.push(Pose::from_fit(flight, frames[i], times[i], &f, com_body, rep));
            }
            Err(PoseError::TooFewMarkers { .. }) => summary.frames_too_few_markers += 1,
            Err(PoseError::Collinear) => summary.frames_collinear += 1,
            Err(_) => summary.frames_inconsistent += 1,
        }
    }
    poses
}

/// Angles of the axis n' = exp([δ]×)·n: (θ, φ, θx, θy).
fn angles(n: &Vector3<f64>) -> [f64; 4] {
    let a = Attitude::from_axis(n);
    [a.theta_rad, a.phi_rad, a.theta_x_rad, a.theta_y_rad]
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    a - t * (a / t).round()
}

/// Cov(v) of a segment's centre-of-mass velocity (any time: gravity is
/// known, so only the fitted rates vary), with the per-axis variances `var`.
fn velocity_cov(f: &SegmentFit, var: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::from_fn(|j, _| var[j] * f.com[j].var_rate_unscaled()))
}

/// Cov(Ω) of a segment's Ω = L/J_t. The fitted rates measure the total
/// angular velocity ω; Ω has the transverse part of ω and (J_a/J_t)·(ω·n)
/// along n (the fixed point of the spin iteration):
/// Cov(Ω) = M·diag(var ω)·Mᵀ, M = I + (J_a/J_t − 1)·n·nᵀ.
fn omega_cov(f: &SegmentFit, var: &Vector3<f64>, craft: &Craft) -> Matrix3<f64> {
    let n = f.axis(f.t_ref_s);
    let jt = craft.inertia_transverse_kg_m2;
    let mm = Matrix3::identity() + (craft.inertia_axial_kg_m2 / jt - 1.0) * n * n.transpose();
    let d = Matrix3::from_diagonal(&Vector3::from_fn(|j, _| var[j] * f.att[j].var_rate_unscaled()));
    mm * d * mm.transpose()
}

/// The error correlation of each coupling coefficient of `rec` (order of
/// [`COEFFICIENT_COLUMNS`]) with the same coefficient of `prev`, the pulse
/// before it. The two share the segment `shared` (variances `var`): it is
/// `prev`'s after-fit and `rec`'s before-fit, so
/// Cov(Δp_prev, Δp) = −m²·Cov(v_shared) and Cov(ΔL_prev, ΔL) = −J_t²·Cov(Ω_shared)
/// (ρ ≈ −½ for segments of equal quality). A coefficient c = e·Δ/E with the
/// unit vector e of its component (x̂, s, k, …, at each pulse's own φ) has
/// Cov(c_prev, c) = e_prevᵀ·C·e / (E_prev·E); correlations through the φ
/// errors are neglected, as between position and attitude fits.
fn neighbour_correlations(
    prev: &MeasuredPulse,
    rec: &MeasuredPulse,
    shared: &SegmentFit,
    var: &(Vector3<f64>, Vector3<f64>),
    craft: &Craft,
    frame: &BeamFrame,
) -> [f64; 9] {
    let m = craft.mass_kg;
    let jt = craft.inertia_transverse_kg_m2;
    // In the beam frame, where the coefficients are measured.
    let cp = frame.covariance(&velocity_cov(shared, &var.0)) * (-m * m);
    let cl = frame.covariance(&omega_cov(shared, &var.1, craft)) * (-jt * jt);
    // (uses ΔL, unit vector) of each coefficient at azimuth φ.
    let dirs = |phi: f64| {
        let (s, k) = plane_basis(phi);
        let (x, y, z) = (Vector3::x(), Vector3::y(), Vector3::z());
        let t = tilt_axis;
        [
            (false, x),
            (false, y),
            (false, z),
            (false, s),
            (false, k),
            (true, t(&x)),
            (true, t(&y)),
            (true, t(&s)),
            (true, t(&k)),
        ]
    };
    let (dp, dr) = (dirs(prev.geometry.phi_rad.value), dirs(rec.geometry.phi_rad.value));
    let errs = |r: &MeasuredPulse| r.coefficients.to_array().map(|c| c.err);
    let (ep, er) = (errs(prev), errs(rec));
    std::array::from_fn(|i| {
        let c = if dp[i].0 { &cl } else { &cp };
        let cov = (dp[i].1.transpose() * c * dr[i].1)[(0, 0)] / (prev.energy_j * rec.energy_j);
        let rho = cov / (ep[i] * er[i]);
        // |ρ| < 1 holds in theory (each pulse has a second, independent segment);
        // keep rounding from producing the ±1 that the fit refuses.
        if rho.is_finite() { rho.clamp(-1.0 + 1e-12, 1.0 - 1e-12) } else { 0.0 }
    })
}

#[allow(clippy::too_many_arguments)]
fn pulse_record(
    flight: u32,
    pulse: u32,
    t: Measured,
    energy_j: f64,
    (before, after): (&SegmentFit, &SegmentFit),
    var_b: (Vector3<f64>, Vector3<f64>),
    var_a: (Vector3<f64>, Vector3<f64>),
    craft: &Craft,
    frame: &BeamFrame,
) -> MeasuredPulse {
    let tp = t.value;
    let var_t = t.err * t.err;
    let m = craft.mass_kg;
    let jt = craft.inertia_transverse_kg_m2;
    // Impulses (Eqs. (1), (2)): both fits at the pulse time, in the beam frame.
    let dv = after.velocity(tp) - before.velocity(tp);
    let dp = frame.vector(&(dv * m));
    let dw = after.omega_rad_s - before.omega_rad_s;
    let dl = frame.vector(&(dw * jt));
    let dp_cov = frame.covariance(&(velocity_cov(after, &var_a.0) + velocity_cov(before, &var_b.0))) * (m * m);
    let dl_cov =
        frame.covariance(&(omega_cov(after, &var_a.1, craft) + omega_cov(before, &var_b.1, craft))) * (jt * jt);
    let dp_var = dp_cov.diagonal();
    let dl_var = dl_cov.diagonal();
    // State just before the pulse.
    let pos = before.position(tp);
    let vel = before.velocity(tp);
    let pos_var = before.position_var_unscaled(tp).component_mul(&var_b.0) + vel.component_mul(&vel) * var_t;
    let rot = before.rotation(tp);
    let n = rot * Vector3::z();
    let rot_var = before.rotation_var_unscaled(tp).component_mul(&var_b.1)
        + before.omega_rad_s.component_mul(&before.omega_rad_s) * var_t;
    // The angles are relative to the beam direction (θ, φ, θx, θy in the beam frame).
    let a0 = angles(&frame.vector(&n));
    let h = 1e-7;
    let mut ang_var = [0.0; 4];
    for j in 0..3 {
        let mut d = Vector3::zeros();
        d[j] = h;
        let ap = angles(&frame.vector(&(Rotation3::from_scaled_axis(d) * n)));
        let am = angles(&frame.vector(&(Rotation3::from_scaled_axis(-d) * n)));
        for q in 0..4 {
            let g = wrap(ap[q] - am[q]) / (2.0 * h);
            ang_var[q] += g * g * rot_var[j];
        }
    }
    let [theta, phi, theta_x, theta_y] = a0;
    let var_phi = ang_var[1];
    let (s, k) = plane_basis(phi);
    // The offset from the beam axis, perpendicular to it.
    let pos_b = frame.point(&pos);
    let r = Vector3::new(pos_b.x, pos_b.y, 0.0);
    // A projection q = w·s (or w·k) with var(w_x), var(w_y) and var(φ): ds/dφ = k, dk/dφ = −s.
    let proj = |w: &Vector3<f64>, wc: &Matrix3<f64>, e: &Vector3<f64>, de: &Vector3<f64>| {
        let value = w.dot(e);
        let var = (e.transpose() * wc * e)[(0, 0)] + w.dot(de).powi(2) * var_phi;
        (value, var)
    };
    let pos_cov = frame.covariance(&Matrix3::from_diagonal(&pos_var));
    let ms = |(v, var): (f64, f64), scale: f64| Measured::new(v * scale, var.sqrt() * scale.abs());
    let e = energy_j;
    let r_s = ms(proj(&r, &pos_cov, &s, &k), 1.0);
    let r_k = ms(proj(&r, &pos_cov, &k, &(-s)), 1.0);
    let c_m_s = ms(proj(&dp, &dp_cov, &s, &k), 1.0 / e);
    let c_m_k = ms(proj(&dp, &dp_cov, &k, &(-s)), 1.0 / e);
    // c_L_s = ΔL·(s × ẑ)/E = −ΔL·k/E and c_L_k = ΔL·(k × ẑ)/E = ΔL·s/E.
    let c_l_s = ms(proj(&dl, &dl_cov, &k, &(-s)), -1.0 / e);
    let c_l_k = ms(proj(&dl, &dl_cov, &s, &k), 1.0 / e);
    let mv = |v: f64, var: f64| Measured::new(v, var.sqrt());
    Pulse {
        flight,
        pulse,
        t_s: t,
        energy_j,
        position_m: [mv(pos.x, pos_var.x), mv(pos.y, pos_var.y), mv(pos.z, pos_var.z)],
        geometry: Geometry {
            theta_rad: mv(theta, ang_var[0]),
            phi_rad: mv(phi, ang_var[1]),
            r_s_m: r_s,
            r_k_m: r_k,
            theta_x_rad: mv(theta_x, ang_var[2]),
            theta_y_rad: mv(theta_y, ang_var[3]),
            r_x_m: mv(r.x, pos_cov[(0, 0)]),
            r_y_m: mv(r.y, pos_cov[(1, 1)]),
        },
        dp_n_s: [mv(dp.x, dp_var.x), mv(dp.y, dp_var.y), mv(dp.z, dp_var.z)],
        dl_n_m_s: [mv(dl.x, dl_var.x), mv(dl.y, dl_var.y), mv(dl.z, dl_var.z)],
        coefficients: Coefficients {
            c_m_x: Measured::new(dp.x / e, dp_var.x.sqrt() / e),
            c_m_y: Measured::new(dp.y / e, dp_var.y.sqrt() / e),
            c_m_z: Measured::new(dp.z / e, dp_var.z.sqrt() / e),
            c_m_s,
            c_m_k,
            c_L_x: Measured::new(-dl.y / e, dl_var.y.sqrt() / e),
            c_L_y: Measured::new(dl.x / e, dl_var.x.sqrt() / e),
            c_L_s: c_l_s,
            c_L_k: c_l_k,
        },
        detail: FitDetail {
            corr_prev: [0.0; 9],
            n_frames_before: before.n_frames,
            n_frames_after: after.n_frames,
            rms_before_m: before.rms_m,
            rms_after_m: after.rms_m,
            rms_before_rad: before.rms_rad,
            rms_after_rad: after.rms_rad,
        },
    }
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
    t
}
