//! Helpers shared by several test modules.

pub mod campaign;
pub mod chain;
pub mod ingest_flight;
