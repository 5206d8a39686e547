//! The pulse table: the contract between the two halves of the pipeline.
//!
//! Ingest writes one row per laser pulse (the pose at the pulse, the
//! impulses Δp, ΔL and the per-pulse coupling coefficients of paper
//! Eq. (17), all SI, with 1σ errors); the fit reads the geometry and
//! coefficient columns. Both depend on this module and neither on the other.
//!
//! * [`columns`]: the column names, their units and suffixes (`_err`,
//!   `_corr_prev`), and [`Field`], the nine coefficients by name;
//! * [`record`]: [`Pulse`], the one per-pulse record type of ingest
//!   (values with errors, [`MeasuredPulse`]) and of the simulators (exact
//!   values), with typed views by [`Field`] and [`GeometryColumn`];
//! * [`joint`]: [`JointCov`], the joint covariance of a pulse's Cartesian
//!   measurement vector, its cross-covariance with the previous pulse and
//!   its sensitivity to the beam frame's tilt and offset;
//! * [`table`]: [`PulseTable`], the numeric columns by name as the fit reads
//!   them, made from a file's table or from ingest's records
//!   ([`PulseTable::from_records`]); [`record::to_table`] writes the records
//!   in the contract's column order. The file readers and writers are in [`crate::io`].

pub mod columns;
pub mod joint;
pub mod record;
pub mod table;

pub use columns::{
    COEFFICIENT_COLUMNS, CORR_PREV_SUFFIX, ERR_SUFFIX, Field, GEOMETRY_COLUMNS, GeometryColumn, IMPULSE_COLUMNS,
    MEASURED_COLUMNS, OPTIONAL_COLUMNS, QUALITY_COLUMNS, is_known_column,
};
pub use joint::{FRAME_COLUMNS, FrameBlock, FrameCovariance, JOINT_COLUMNS, JointBlock, JointCov, N_FRAME, N_JOINT};
pub use record::{Coefficients, FitDetail, Geometry, Measured, MeasuredPulse, Pulse, to_labelled_table, to_table};
pub use table::{PulseTable, PulseTableError};
