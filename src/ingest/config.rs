//! Options of the ingest chain ([`IngestConfig`]), their checks, and the
//! errors of the chain ([`IngestError`]), each naming the
//! flight/frame/marker/camera.

use super::gravity::GravitySetting;
use super::segment;
use crate::craft::CraftError;
use crate::lab::BeamAxis;

/// Options of the ingest chain.
#[derive(Debug, Clone, PartialEq)]
pub struct IngestConfig {
    /// Gravity: estimated over all free-flight segments (default) or given ([`super::gravity`]).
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
    /// Leave out the flights that the laser log and the tracks do not both
    /// cover (instead of an error; [`super::checks::LogCoverage`]).
    pub allow_unlogged: bool,
    /// Keep every triangulated (or, for 3D tracks, given) marker position
    /// with its reprojection residual in [`super::IngestOutput::markers`],
    /// for the Foxglove replay. Off by default: it holds one record per
    /// marker per frame of the whole campaign.
    pub keep_markers: bool,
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
            allow_unlogged: false,
            keep_markers: false,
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
    /// The log's pulse times are a frame or more off the motion's velocity jumps.
    #[error("{}", laser_offset_text(.flights, *.of_flights, *.offset_s, *.frame_s))]
    LaserOffset {
        /// (flight, log − motion offset, its 1σ), s.
        flights: Vec<(u32, f64, f64)>,
        of_flights: usize,
        /// The median offset of those flights, s.
        offset_s: f64,
        frame_s: f64,
    },
    /// The log and the tracks do not cover the same flights.
    #[error("{}", unlogged_text(.without_log, .without_tracks, .without_motion))]
    Unlogged { without_log: Vec<u32>, without_tracks: Vec<u32>, without_motion: Vec<u32> },
    /// The pulses couple more than any laser-propelled craft.
    #[error(
        "laser log energies or craft mass: the pulses' median |c_m_z| = {c_m_z_n_per_w:.3e} N/W is above {limit_n_per_w:.0e} N/W, beyond any laser-propelled craft (the paper's hover craft: 2.5e-4 N/W): energy_J in kJ, or mass_kg in grams?"
    )]
    CouplingMagnitude { c_m_z_n_per_w: f64, limit_n_per_w: f64 },
    /// The template's size disagrees with the triangulated markers.
    #[error("{}", template_scale_text(*.flight, *.scale, *.n_pairs))]
    TemplateScale { flight: u32, scale: f64, n_pairs: usize },
    /// Mass, inertia and template disagree.
    #[error(
        "craft: mass_kg, inertia_transverse_kg_m2 and markers_m disagree: the radius of gyration √(J_t/m) = {radius_of_gyration_m:.3e} m is {ratio:.3}× the markers' RMS distance from the centre of mass ({marker_radius_m:.3e} m; a craft has 0.08–12): mass_kg in grams, or the inertia or markers_m in other units?"
    )]
    Gyration { radius_of_gyration_m: f64, marker_radius_m: f64, ratio: f64 },
    /// No marker of a flight was seen by two cameras.
    #[error(
        "flight {flight}: no marker is seen by two cameras in one frame (observations from camera {} only; the DLT has {n_cameras} cameras): triangulation needs two",
        list_u32(.cameras_seen)
    )]
    NoStereo { flight: u32, cameras_seen: Vec<u32>, n_cameras: usize },
    /// The DLT does not triangulate a flight's markers.
    #[error(
        "flight {flight}: the DLT does not triangulate these tracks: the median reprojection residual of {n_markers} markers is {median_px:.1} px (limit {limit_px} px)"
    )]
    NoTriangulation { flight: u32, median_px: f64, n_markers: usize, limit_px: f64 },
}

/// "1, 2, 5".
pub(crate) fn list_u32(v: &[u32]) -> String {
    v.iter().map(u32::to_string).collect::<Vec<_>>().join(", ")
}

/// "flight 3 has" / "flights 2, 3 have" (`verbs`: the singular and plural verb).
pub(crate) fn flights_verb(v: &[u32], verbs: [&str; 2]) -> String {
    match v {
        [one] => format!("flight {one} {}", verbs[0]),
        _ => format!("flights {} {}", list_u32(v), verbs[1]),
    }
}

fn laser_offset_text(flights: &[(u32, f64, f64)], of: usize, offset_s: f64, frame_s: f64) -> String {
    let list: Vec<String> =
        flights.iter().map(|(f, o, e)| format!("flight {f}: {:+.3} ms ± {:.1} µs", 1e3 * o, 1e6 * e)).take(8).collect();
    format!(
        "laser log: its pulse times are {:.3} ms ({:.2} frames of {:.3} ms) {} the velocity jumps of the motion in {} of {of} flights ({}{}); shift the log's times by {:+.6} s",
        1e3 * offset_s.abs(),
        (offset_s / frame_s).abs(),
        1e3 * frame_s,
        if offset_s > 0.0 { "after" } else { "before" },
        flights.len(),
        list.join(", "),
        if flights.len() > 8 { ", …" } else { "" },
        -offset_s
    )
}

fn unlogged_text(without_log: &[u32], without_tracks: &[u32], without_motion: &[u32]) -> String {
    let mut parts = Vec::new();
    if !without_log.is_empty() {
        parts.push(format!("{} tracks but no pulse in the log", flights_verb(without_log, ["has", "have"])));
    }
    if !without_tracks.is_empty() {
        parts.push(format!("{} in the log but not in the tracks", flights_verb(without_tracks, ["is", "are"])));
    }
    if !without_motion.is_empty() {
        parts.push(format!(
            "{} logged pulses but a motion of free fall (one parabola fits it: a wrong frame rate or time base, or a log of another flight)",
            flights_verb(without_motion, ["has", "have"])
        ));
    }
    format!("laser log: it does not cover the tracked flights: {}", parts.join("; "))
}

fn template_scale_text(flight: u32, scale: f64, n_pairs: usize) -> String {
    let guess = match scale {
        s if (5e-4..2e-3).contains(&s) => ": markers_m in mm?",
        s if (5e-3..2e-2).contains(&s) => ": markers_m in cm?",
        s if (5e2..2e3).contains(&s) => ": the DLT calibrated in mm?",
        _ => "",
    };
    format!(
        "craft: the marker template (markers_m) does not match the triangulated markers: in flight {flight} the triangulated inter-marker distances are {scale:.4e}× the template's (median of {n_pairs} pairs; expected 1 within 20%){guess}"
    )
}

pub(super) fn check_config(cfg: &IngestConfig) -> Result<(), IngestError> {
    let bad = |what: String| Err(IngestError::Config { what });
    match cfg.gravity {
        GravitySetting::Given(g) => {
            if let Err(e) = crate::lab::gravity_vector("gravity", g.into()) {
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
