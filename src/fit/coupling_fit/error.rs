//! Why a coupling fit could not be made.

use crate::fit::FitError;
use crate::fit::models::ModelError;
use crate::fit::whiten::WhiteningError;
use crate::pulses::PulseTableError;

/// Why a coupling fit could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CouplingFitError {
    #[error(transparent)]
    Table(#[from] PulseTableError),
    #[error("{source_name}: the pulse table has no rows")]
    Empty { source_name: String },
    #[error("{field:?} is not a fitted coupling coefficient; expected one of {expected}")]
    UnknownField { field: String, expected: String },
    #[error(
        "{source_name}: {field}: {n_points} usable rows ({n_excluded} excluded for non-finite values) for {n_params} parameters; need more rows than parameters"
    )]
    TooFewPoints { source_name: String, field: String, n_points: usize, n_excluded: usize, n_params: usize },
    /// [`SigmaChoice::Absolute`](super::SigmaChoice::Absolute) without the
    /// field's `_err` column (a front end names the option that chose it).
    #[error("{source_name}: {field}: absolute errors need the column {column:?}")]
    NeedsErrColumn { source_name: String, field: String, column: String },
    #[error("{source_name}: {field}: {source}")]
    Model { source_name: String, field: String, source: ModelError },
    #[error("{source_name}: {field}: {source}")]
    Fit { source_name: String, field: String, source: FitError },
    #[error("{source_name}: nothing to fit: {reasons}")]
    NothingToFit { source_name: String, reasons: String },
    #[error("{source_name}: row {row}: {column} = {value}; expected {expected}")]
    BadValue { source_name: String, row: usize, column: String, value: f64, expected: &'static str },
    #[error(
        "{source_name}: rows {first} and {second} are both flight {flight}, pulse {pulse}; {column} needs each pulse once"
    )]
    DuplicatePulse { source_name: String, first: usize, second: usize, flight: i64, pulse: i64, column: String },
    #[error("{source_name}: {column}: flight {flight}, pulse {pulse} (row {row}): {source}")]
    Correlation { source_name: String, column: String, row: usize, flight: i64, pulse: i64, source: WhiteningError },
}
