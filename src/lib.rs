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
//! formats are in [`io`]; [`plot`] is the one chart module (the chart model,
//! drawn as SVG or PNG) that the report and the studies draw with. The plain data that the file
//! formats and the stages share are leaf modules: [`tracks`] (observations,
//! laser pulses), [`camera`] (DLT cameras, rigs, lens profiles), [`pose`]
//! (a frame's rigid-body pose), [`lab`] (beam axis and frame, `lab.json`'s
//! settings, the lab summary), [`pulses`] (the pulse-table contract) and
//! [`coeffs`] (the coefficient file). Each module has its own
//! structured error enum (no umbrella type: callers that want one use
//! `anyhow` or `Box<dyn Error>`). Everything is SI; see `docs/conventions.md`.
//!
//! The modules below, in the order the data flows: the leaves (units,
//! conventions, models, craft, tables) → the data between the stages
//! (tracks, cameras, poses, lab frame, pulses, coefficients) → [`io`] (files
//! in and out) → [`ingest`] → [`fit`] → [`stability`] → [`sim`] → [`plot`],
//! [`report`] → [`campaign`] (the main job).

// SI constants and the paper's units.
pub mod units;

// The sign convention, attitude angles, rotations.
pub mod geometry;

// The coupling models of Eqs. 18/21 and the axial model.
pub mod coupling;

// The craft file: mass, inertia, marker template.
pub mod craft;

// A typed column table.
pub mod table;

// Marker observations (2D, 3D) and laser pulses.
pub mod tracks;

// DLT cameras, rigs and lens profiles.
pub mod camera;

// One frame's rigid-body pose.
pub mod pose;

// Beam axis and frame, lab.json's settings, the lab summary.
pub mod lab;

// The pulse records and the pulse-table contract.
pub mod pulses;

// The coefficient file (fitcoupling-coefficients/1).
pub mod coeffs;

// Every file format, read and written.
pub mod io;

// Tracks → triangulated markers → poses → per-pulse Δp, ΔL, coefficients.
pub mod ingest;

// Pulse table → fitted coupling coefficients.
pub mod fit;

// Coefficients → stability criteria and the verdict.
pub mod stability;

// Coefficients → simulated flights, synthetic data, studies.
pub mod sim;

// Figures.
pub mod plot;

// Renders the main job's result (md, json, html).
pub mod report;

// The main job: tracks → fits → criteria → headline.
pub mod campaign;
