//! Command-line interface: argument parsing and dispatch. Nothing imports it.
//!
//! Each subcommand lives in its own file with its `clap` arguments and its
//! `run` function; this file only lists them.

mod alignment;
mod args;
mod array;
mod beam;
mod beam_control;
mod design;
mod fit;
mod ingest;
mod map;
mod merge;
mod payload;
mod run;
mod simulate;
mod spin;
mod stability;
mod synth;
mod triangulate;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Beam-riding diagnostics for laser-propelled vehicles (Scharring, Eckel, Röser).
#[derive(Debug, Parser)]
#[command(name = "fitcoupling", version, about, long_about = None)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
#[command(after_help = "The main job: `fitcoupling TRACKS [options]` runs ingest → fit → stability and writes \
coefficients.json, pulses.parquet, segments.parquet and report.md.")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    /// The main job: tracks → coefficients, criteria and a report.
    #[command(flatten)]
    pub main_job: run::Args,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Flight-dynamics matrix, beam-riding criteria δ, ε, κ, ω, T and a verdict.
    Stability(stability::Args),
    /// Design margins: the slope, mass, inertia and CoM values that ride the beam; the nearest such point.
    Design(design::Args),
    /// Honeycomb nozzle array (Fig. 7): refitted coefficients, δ and ε vs outer inclination.
    Array(array::Args),
    /// Fit the Eq. 18 / Eq. 21 / axial coupling models to a pulse table.
    Fit(fit::Args),
    /// Marker tracks → poses → laser pulses → the pulse table (Δp, ΔL, coupling coefficients).
    Ingest(ingest::Args),
    /// Synthetic stereo-camera experiment: tracks, DLT, laser log, craft and truth.
    Synth(synth::Args),
    /// 2D tracks + DLT → DLTdv's xyzpts.csv/xyzres.csv or tidy 3D tracks.
    Triangulate(triangulate::Args),
    /// Trajectories (quasi-continuous or pulsed) with phase portraits and time courses.
    Simulate(simulate::Args),
    /// Time until drop-off vs launch offset and inclination (Fig. 3).
    Alignment(alignment::Args),
    /// Coefficients and criteria vs payload mass and centre-of-mass position (Fig. 4).
    Payload(payload::Args),
    /// Launch map of flight duration and altitude over (r0, θ0) (Fig. 6).
    Map(map::Args),
    /// Merge launch-map shards into one map.
    Merge(merge::Args),
    /// Flight duration vs axial spin rate (paper §4.4).
    Spin(spin::Args),
    /// Beam-positioning feedback: duration vs gain and latency (paper §4.5).
    Beam(beam::Args),
    /// Closed-loop beam positioning: an LQR on offset and tilt vs the proportional follower, over latency and spin.
    BeamControl(beam_control::Args),
}

/// The error and its causes on one line, `a: b: c`, each cause once: a
/// cause whose text its parent's message already holds (a `thiserror`
/// variant that prints its `source`, an `io::Error` under a context that
/// quotes it) is not printed again.
pub fn error_message(err: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in err.chain() {
        let text = cause.to_string();
        if out.is_empty() {
            out = text;
        } else if !out.contains(&text) {
            out.push_str(": ");
            out.push_str(&text);
        }
    }
    out
}

/// A closed pipe on stdout (`fitcoupling stability --json | head -c 600`)
/// ends the program quietly, as it does `cat`: the Rust runtime ignores
/// SIGPIPE, so that `println!` would panic on the write instead; this puts the
/// default action back.
#[cfg(unix)]
pub fn quiet_broken_pipe() {
    // SAFETY: called first thing in `main`, before any thread exists;
    // `signal` with `SIG_DFL` installs no handler code.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Elsewhere a closed pipe is an error of the write, as the runtime makes it.
#[cfg(not(unix))]
pub fn quiet_broken_pipe() {}

pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    let Some(command) = cli.command else {
        return run::run(cli.main_job);
    };
    match command {
        Command::Stability(a) => stability::run(a),
        Command::Design(a) => design::run(a),
        Command::Array(a) => array::run(a),
        Command::Fit(a) => fit::run(a),
        Command::Ingest(a) => ingest::run(a),
        Command::Synth(a) => synth::run(a),
        Command::Triangulate(a) => triangulate::run(a),
        Command::Simulate(a) => simulate::run(a),
        Command::Alignment(a) => alignment::run(a),
        Command::Payload(a) => payload::run(a),
        Command::Map(a) => map::run(a),
        Command::Merge(a) => merge::run(a),
        Command::Spin(a) => spin::run(a),
        Command::Beam(a) => beam::run(a),
        Command::BeamControl(a) => beam_control::run(a),
    }
}

#[cfg(test)]
mod tests {
    use super::error_message;

    #[derive(Debug, thiserror::Error)]
    #[error("{path}: cannot read: {source}")]
    struct Quoting {
        path: &'static str,
        source: std::io::Error,
    }

    #[test]
    fn a_cause_that_its_parent_prints_is_not_repeated() {
        let io = std::io::Error::from(std::io::ErrorKind::IsADirectory);
        let io_text = io.to_string();
        let err = anyhow::Error::new(Quoting { path: "craft.json", source: io }).context("--craft");
        let msg = error_message(&err);
        assert_eq!(msg, format!("--craft: craft.json: cannot read: {io_text}"));
        assert_eq!(msg.matches(&io_text).count(), 1, "{msg}");
    }

    #[test]
    fn a_cause_its_parent_does_not_print_is_appended() {
        let err = anyhow::anyhow!("row 3: expected a number").context("laser.csv");
        assert_eq!(error_message(&err), "laser.csv: row 3: expected a number");
    }
}
