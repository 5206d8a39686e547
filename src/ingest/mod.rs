//! Ingest: marker tracks → triangulated markers → rigid-body poses → laser
//! pulses → per-pulse Δp, ΔL and coupling coefficients (paper §3.A,
//! Eqs. (1), (2), (17)).

pub mod camera;
pub mod tracks;
