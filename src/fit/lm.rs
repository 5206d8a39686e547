//! The Levenberg–Marquardt engine (owned by the fit-engine work; see issue 3).
