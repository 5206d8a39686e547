//! Options of the ingest chain ([`IngestConfig`]), their checks, and the
//! errors of the chain ([`IngestError`]), each naming the
//! flight/frame/marker/camera.

use super::lab::{BeamAxis, GravitySetting};
use super::segment;
use crate::craft::CraftError;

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
    #[error("flight {flight} comes after flight {previous}: expected each flight once, in ascending order")]
    FlightOrder { flight: u32, previous: u32 },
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

pub(super) fn check_config(cfg: &IngestConfig) -> Result<(), IngestError> {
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
