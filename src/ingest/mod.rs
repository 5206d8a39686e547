//! Ingest: marker tracks → triangulated markers → rigid-body poses → laser
//! pulses → per-pulse Δp, ΔL and coupling coefficients (paper §3.A,
//! Eqs. (1), (2), (17)).
//!
//! * [`camera`]: DLT cameras and rigs ([`Dlt::from_pinhole`] for synthetic cameras);
//! * [`distortion`]: per-camera lens profiles (`cameras.json`) and undistortion;
//! * [`triangulate`]: DLT least-squares triangulation, camera time offsets;
//! * [`pose`]: Kabsch/Umeyama pose per frame, outliers and label swaps;
//! * [`segment`]: ballistic/torque-free segment fits, pulse phase;
//! * [`lab`]: the gravity vector from the campaign, the beam axis and frame;
//! * [`pipeline`]: the whole chain ([`ingest`]) and the pose table (the pulse
//!   records and their table are the contract of [`crate::pulses`]);
//! * [`tracks`]: a re-export of [`crate::tracks`], the plain data the readers
//!   in [`crate::io`] produce.
//!
//! The method and its choices are described in `docs/ingest.md`.

pub mod camera;
pub mod distortion;
pub mod lab;
pub mod pipeline;
pub mod pose;
pub mod segment;
pub mod triangulate;

pub use crate::tracks;
pub use crate::tracks::{LaserPulse, LaserSource, Observation2d, Observation3d, Tracks};
pub use camera::{CameraError, Dlt, Rig};
pub use pipeline::{
    ExcludedPulse, Exclusion, FlightSummary, IngestConfig, IngestError, IngestOutput, IngestPass, Summary, ingest,
    ingest_with_progress, pose_table,
};
pub use pose::{Pose, PoseError};
pub use segment::{PhaseEstimate, SegmentError, SegmentFit};
pub use triangulate::{Sight, TimeOffsets, TriangulateError, Triangulated, triangulate};
