//! # fitcoupling
//!
//! Beam-riding diagnostics for beamed-energy (laser-propelled) vehicles,
//! after Scharring, Eckel and Röser, *Beam-Riding Simulation and Diagnostics
//! for Beamed-Energy Vehicles*.
//!
//! The pipeline: [`ingest`] (tracks → poses → per-pulse coupling
//! coefficients) → [`fit`] (Levenberg–Marquardt on the Eq. (18)/(21) models)
//! → [`stability`] (flight-dynamics matrix, δ, ε, κ, ω, T and a verdict) →
//! [`sim`] (quasi-continuous and pulsed flight, and studies). [`campaign`] is
//! the main job (tracks → fits → criteria → headline) as one call, and
//! [`report`] renders its result (report.md, report.json, report.html). File
//! formats are in [`io`], figures in [`plot`]. Each module has its own
//! structured error enum (no umbrella type: callers that want one use
//! `anyhow` or `Box<dyn Error>`). Everything is SI; see `docs/conventions.md`.

pub mod campaign;
pub mod coeffs;
pub mod coupling;
pub mod craft;
pub mod fit;
pub mod geometry;
pub mod ingest;
pub mod io;
pub mod plot;
pub mod pulses;
pub mod report;
pub mod sim;
pub mod stability;
pub mod table;
pub mod tracks;
pub mod units;
