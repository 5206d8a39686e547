//! The main job, `fitcoupling TRACKS`: the flags parsed into
//! [`CampaignInputs`](fitcoupling::campaign::CampaignInputs) and
//! [`CampaignOptions`], [`fitcoupling::campaign`] run with a progress bar,
//! and its outputs written by [`Campaign::write_with_progress`](fitcoupling::campaign::Campaign::write_with_progress)
//! into a staging folder that becomes the output folder at the end (a
//! failed run leaves nothing):
//! `pulses.parquet`, `coefficients.json` and the reports of
//! [`fitcoupling::report`] (`report.md`, `report.json`, `report.html` and
//! `figures/`).

use std::ops::ControlFlow;
use std::path::PathBuf;
use std::process::ExitCode;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use fitcoupling::campaign::{
    self, CampaignOptions, Progress, Stage, WriteOptions, default_out_dir, ensure_outputs_not_inputs,
};
use fitcoupling::ingest::{IngestConfig, IngestPass};
use fitcoupling::io::foxglove::is_replay_path;
use fitcoupling::stability::UncertaintyOptions;

/// Options of the main job (`fitcoupling TRACKS [options]`).
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Tracks of a flight campaign: tidy CSV/Parquet, DLTdv/Argus xypts.csv, or MCAP.
    /// craft.json, dlt.csv and laser.csv beside it are used unless flags override them.
    pub tracks: Option<PathBuf>,
    #[command(flatten)]
    pub input: super::ingest::InputArgs,
    /// Output folder (default: TRACKS_STEM.fitcoupling/ next to the tracks).
    #[arg(long)]
    pub out_dir: Option<PathBuf>,
    /// Also write the per-frame poses (poses.parquet); `--poses FILE.mcap` also
    /// writes a Foxglove replay of the flights there (topics in docs/formats.md).
    #[arg(long, num_args = 0..=1, default_missing_value = "poses.parquet", value_name = "FILE.mcap")]
    pub poses: Option<PathBuf>,
    /// Monte Carlo draws for P(verdict).
    #[arg(long, default_value_t = 20_000)]
    pub mc_samples: usize,
    /// Monte Carlo seed.
    #[arg(long, default_value_t = 20_111)]
    pub seed: u64,
    /// No progress bar and no summary on stdout.
    #[arg(long, short)]
    pub quiet: bool,
    #[command(flatten)]
    pub model: super::fit::ErrorModelArgs,
    /// No figures: report.html without SVGs and no figures/ folder (batch runs).
    #[arg(long)]
    pub no_figures: bool,
}

/// The command line as typed: arguments joined with spaces, quoted where needed.
fn command_line() -> String {
    let quote =
        |s: String| if s.contains([' ', '"', '\'', '$']) { format!("'{}'", s.replace('\'', "'\\''")) } else { s };
    std::env::args().map(quote).collect::<Vec<_>>().join(" ")
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let Some(tracks) = a.tracks.clone() else {
        anyhow::bail!("no TRACKS given; see `fitcoupling --help`");
    };
    let bar = if a.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::with_draw_target(Some(5), ProgressDrawTarget::stderr())
    };
    bar.set_style(ProgressStyle::with_template("{spinner} [{pos}/{len}] {msg} ({elapsed})").expect("static template"));
    bar.enable_steady_tick(std::time::Duration::from_millis(200));

    bar.set_message("reading tracks");
    let inputs = a.input.inputs(&tracks)?;
    let opened = campaign::open(&inputs).map_err(super::ingest::with_flags)?;
    super::ingest::warn_skipped(&opened.experiment);
    if let Some(p) = a.poses.as_ref().filter(|p| !is_replay_path(p) && p.as_os_str() != "poses.parquet") {
        anyhow::bail!("--poses {}: expected no value (poses.parquet) or a .mcap file (Foxglove replay)", p.display());
    }
    let out_dir = a.out_dir.clone().unwrap_or_else(|| default_out_dir(&tracks));
    let replay = a.poses.clone().filter(|p| is_replay_path(p));
    ensure_outputs_not_inputs(&out_dir, replay.as_deref(), &opened.input_paths())?;
    // The lab options are checked after the inputs are read and the output
    // folder is checked: an input error comes first.
    let lab = a.input.lab_options()?;
    bar.inc(1);

    let options = CampaignOptions {
        lab,
        fit: a.model.options(),
        uncertainty: UncertaintyOptions { samples: a.mc_samples, seed: a.seed },
        ingest: IngestConfig {
            allow_unlogged: a.input.allow_unlogged,
            keep_markers: replay.is_some(),
            ..IngestConfig::default()
        },
        // Fit errors name the tracks ("TRACKS (pulse table)"), never an output file.
        pulse_table_name: None,
    };
    let mut on_progress = |p: Progress<'_>| {
        match p {
            Progress::Stage(stage) => bar.set_message(match stage {
                Stage::Ingest => "ingest: triangulation, poses, pulse segments",
                Stage::Fit => "fit: plane, xy and axial models",
                Stage::Stability => "stability: criteria and Monte Carlo",
            }),
            Progress::Flight { pass, done, n } => {
                let what = match pass {
                    IngestPass::Poses => "triangulation and poses",
                    IngestPass::Segments => "segments and pulses",
                };
                bar.set_message(format!("ingest, {what}: flight {done}/{n}"));
            }
            Progress::Ingested { .. } | Progress::Fitted { .. } => bar.inc(1),
        }
        ControlFlow::Continue(())
    };
    let c = campaign::run_opened(opened, &options, &mut on_progress).map_err(super::ingest::with_flags)?;
    bar.inc(1);

    bar.set_message("report: figures per flight");
    bar.inc_length(c.ingest.summary.flights.len() as u64);
    let write = WriteOptions { poses: a.poses.is_some(), replay, figures: !a.no_figures, command_line: command_line() };
    c.write_with_progress(&out_dir, &write, &mut || bar.inc(1))?;
    bar.inc(1);
    bar.finish_and_clear();

    if !a.quiet {
        let s = &c.ingest.summary;
        println!(
            "{}: {} flights, {} pulses kept ({} excluded)",
            tracks.display(),
            s.flights.len(),
            s.pulses_kept,
            s.pulses_excluded
        );
        println!("{}", c.headline.line());
        match &c.uncertainty {
            _ if c.headline.probability.is_none() => {
                println!("point estimate: δ = {:.3e} J⁻²s⁻² (no verdict drawn from it)", c.analysis.delta)
            }
            Some(u) => println!(
                "point estimate: {}; P(beam-riding) = {:.3}; δ = {:.3e} ± {:.2e} J⁻²s⁻²",
                c.analysis.verdict, u.p_beam_riding, c.analysis.delta, u.delta.stderr
            ),
            None => println!("point estimate: {} (no covariance: no probability)", c.analysis.verdict),
        }
        println!("wrote {}", out_dir.display());
    }
    Ok(ExitCode::SUCCESS)
}
