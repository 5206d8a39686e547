//! The integration tests, one crate (issue 24, item 5): each module is what
//! used to be a test crate of its own (`tests/NAME.rs`), so that polars and
//! the library are linked once. `cargo test --test it` runs them all,
//! `cargo test --test it campaign::` one module; shared helpers are in
//! `support/`. The tests share one process: none may set environment
//! variables or change the working folder (give them to the child process).

mod architecture;
mod array;
mod beam_control;
mod campaign;
mod cli_messages;
mod cli_stability;
mod closed_loop;
mod convention;
mod error_model;
mod fit_models;
mod flights_stream;
mod foreign;
mod foxglove;
mod headline;
mod ingest_core;
mod ingest_io;
mod input_checks;
mod joint_cov;
mod joint_report;
mod lab_frame;
mod nist;
mod report_html;
mod sim;
mod studies;
mod support;
mod synth;
mod trials;
mod triangulate;
