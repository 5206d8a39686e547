//! Track data types: what the cameras saw, or what was triangulated, and the
//! laser pulses.
//!
//! A leaf module: the readers in [`crate::io`] (tidy CSV/Parquet, DLTdv/Argus,
//! MCAP) produce these plain data and [`crate::ingest`] consumes them, and
//! neither imports the other for them.

/// One 2D observation of a marker by a camera.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation2d {
    pub flight: u32,
    pub frame: i64,
    pub t_s: f64,
    /// Camera number, 1-based, matching the DLT file's column.
    pub camera: u32,
    pub marker: String,
    pub u_px: f64,
    pub v_px: f64,
}

/// One already-triangulated 3D marker position.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation3d {
    pub flight: u32,
    pub frame: i64,
    pub t_s: f64,
    pub marker: String,
    pub x_m: f64,
    pub y_m: f64,
    pub z_m: f64,
}

/// A set of tracks, either 2D (needs a DLT calibration) or 3D.
#[derive(Debug, Clone, PartialEq)]
pub enum Tracks {
    Image(Vec<Observation2d>),
    Lab(Vec<Observation3d>),
}

impl Tracks {
    /// The number of observations.
    pub fn len(&self) -> usize {
        match self {
            Tracks::Image(v) => v.len(),
            Tracks::Lab(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One laser pulse from a laser log.
#[derive(Debug, Clone, PartialEq)]
pub struct LaserPulse {
    pub flight: u32,
    pub t_s: f64,
    pub energy_j: f64,
}

/// Where the pulse times and energies come from.
#[derive(Debug, Clone, PartialEq)]
pub enum LaserSource {
    /// A laser log: one entry per pulse (any flight; the pipeline picks each flight's).
    Log(Vec<LaserPulse>),
    /// Only the repetition rate and the pulse energy: the pulse phase is found
    /// from the kinematics, per flight.
    RepRate { rep_rate_hz: f64, energy_j: f64 },
}

/// One marker of one frame as the ingest solved it: triangulated from 2D
/// tracks, or read from 3D tracks. These are the positions the frame's pose
/// was fitted to (kept when `IngestConfig::keep_markers` is set, for the
/// Foxglove replay of [`crate::io::foxglove`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriangulatedMarker {
    pub flight: u32,
    pub frame: i64,
    pub t_s: f64,
    /// The marker's index in the craft's template: its markers in name order
    /// (the keys of `Craft::markers_m`).
    pub marker: u32,
    /// Position in the calibration (lab) frame, m.
    pub position_m: [f64; 3],
    /// RMS reprojection distance over the cameras that saw it,
    /// √(Σ(δu²+δv²)/n_cameras), px; NaN for 3D tracks.
    pub residual_px: f64,
    /// The cameras that saw it (0 for 3D tracks).
    pub n_cameras: u32,
}
