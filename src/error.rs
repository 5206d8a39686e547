//! The library's umbrella error: every module's error, for callers that want
//! one type. Each module keeps its own structured enum.

/// Any fitcoupling error.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Io(#[from] crate::io::IoError),
    #[error(transparent)]
    Json(#[from] crate::io::json::JsonError),
    #[error(transparent)]
    Coeffs(#[from] crate::coeffs::CoeffsError),
    #[error(transparent)]
    Craft(#[from] crate::craft::CraftError),
    #[error(transparent)]
    Fit(#[from] crate::fit::FitError),
}
