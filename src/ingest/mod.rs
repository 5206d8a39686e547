//! Ingest: marker tracks → triangulated markers → rigid-body poses → laser
//! pulses → per-pulse Δp, ΔL and coupling coefficients (paper §3.A,
//! Eqs. (1), (2), (17)).
//!
//! * [`triangulate`]: DLT least-squares triangulation, camera time offsets
//!   (the cameras and lens profiles are [`crate::camera`]'s);
//! * [`rigid`]: Kabsch/Umeyama fit per frame, outliers and label swaps (the
//!   pose it gives is [`crate::pose::Pose`]);
//! * [`segment`]: ballistic/torque-free segment fits, pulse phase;
//! * [`segments`]: each segment's state with its 12×12 covariance
//!   (`segments.parquet`), from the pooled 6×6 residual covariance;
//! * [`joint`]: the joint covariance of a pulse's Cartesian measurement
//!   vector, its lag-1 block and its frame sensitivity, from the segments;
//! * [`checks`]: consistency checks between the inputs (laser log against
//!   the motion, log coverage, gravity, coupling magnitude, craft file,
//!   cameras), run before any fit;
//! * [`gravity`]: the gravity vector from the campaign and the lab tilt (the
//!   beam axis, beam frame and lab summary are [`crate::lab`]'s);
//! * [`driver`]: the whole chain ([`ingest`]), flight by flight, with
//!   [`config`] (options, errors), `group` (checks and grouping), `pulse`
//!   (per-pulse Δp, ΔL, geometry and errors) and [`summary`] (what it
//!   reports, and the pose table); the pulse records and their table are the
//!   contract of [`crate::pulses`];
//! * [`tracks`]: a re-export of [`crate::tracks`], the plain data the readers
//!   in [`crate::io`] produce.
//!
//! The method and its choices are described in `docs/ingest.md`.

pub mod checks;
pub mod config;
pub mod driver;
pub mod gravity;
mod group;
pub mod joint;

mod pulse;
pub mod residuals;
pub mod rigid;
pub mod segment;
pub mod segments;
pub mod summary;
pub mod triangulate;

pub use crate::tracks;
pub use crate::tracks::{LaserPulse, LaserSource, Observation2d, Observation3d, Tracks};
pub use config::{IngestConfig, IngestError};
pub use driver::{Ingest, IngestPass, ingest, ingest_with_progress};
pub use rigid::PoseError;
pub use segment::{PhaseEstimate, SegmentError, SegmentFit};
pub use segments::{SegmentSummary, segment_table};
pub use summary::{ExcludedPulse, Exclusion, FlightSummary, IngestOutput, Summary, pose_table};
pub use triangulate::{Sight, TimeOffsets, TriangulateError, Triangulated, triangulate};
