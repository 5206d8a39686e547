//! The main job, `fitcoupling TRACKS`: ingest → fit (plane, xy, axial) →
//! stability, from a flight campaign's tracks to `coefficients.json`,
//! `pulses.parquet` and a report a physicist reads (`report.md`, and
//! `report.json` for machines).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;

use fitcoupling::coeffs::{CraftSection, LaserSection};
use fitcoupling::fit::coupling_fit::{FieldReport, Selection, fit_table};
use fitcoupling::ingest::{IngestConfig, IngestPass, LaserSource, ingest_with_progress, pose_table};
use fitcoupling::io::ensure_not_input;
use fitcoupling::io::foxglove::{BeamLine, is_replay_path, write_replay};
use fitcoupling::io::json::write_json;
use fitcoupling::io::sidecar::load_experiment;
use fitcoupling::io::table::write_table;
use fitcoupling::io::write_atomic;
use fitcoupling::pulses::{self, PulseTable};
use fitcoupling::stability::headline::Headline;
use fitcoupling::stability::{self, Analysis, Uncertainty, UncertaintyOptions};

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

#[derive(Serialize)]
struct JsonReport<'a> {
    format: &'static str,
    tracks: String,
    inputs: BTreeMap<&'static str, String>,
    outputs: BTreeMap<&'static str, String>,
    ingest: IngestJson,
    fits: &'a [FieldReport],
    /// The verdict the data support, with its conditions (or `undetermined`).
    headline: &'a Headline,
    stability: &'a Analysis,
    uncertainty: Option<&'a Uncertainty>,
}

#[derive(Serialize)]
struct IngestJson {
    flights: usize,
    frames: usize,
    observations: usize,
    poses: usize,
    poses_rejected: usize,
    pulses_kept: usize,
    pulses_excluded: usize,
    /// Gravity, lab tilt, beam axis, campaign alignment (issue 11) and their warnings.
    lab: Option<fitcoupling::ingest::lab::LabSummary>,
    lab_warnings: Vec<String>,
}

/// The default output folder: `<dir>/<stem>.fitcoupling/` next to the tracks.
fn default_out_dir(tracks: &Path) -> PathBuf {
    let stem = tracks.file_stem().map_or_else(|| "tracks".into(), |s| s.to_string_lossy().into_owned());
    tracks.parent().unwrap_or(Path::new(".")).join(format!("{stem}.fitcoupling"))
}

/// Median spacing of the logged pulses within each flight → rep rate, Hz.
fn rep_rate_from_log(laser: &LaserSource) -> Option<f64> {
    match laser {
        LaserSource::RepRate { rep_rate_hz, .. } => Some(*rep_rate_hz),
        LaserSource::Log(pulses) => {
            let mut by_flight: BTreeMap<u32, Vec<f64>> = BTreeMap::new();
            for p in pulses {
                by_flight.entry(p.flight).or_default().push(p.t_s);
            }
            let mut dt: Vec<f64> = Vec::new();
            for ts in by_flight.values_mut() {
                ts.sort_by(f64::total_cmp);
                dt.extend(ts.windows(2).map(|w| w[1] - w[0]).filter(|d| *d > 0.0));
            }
            dt.sort_by(f64::total_cmp);
            dt.get(dt.len() / 2).map(|d| 1.0 / d)
        }
    }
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
    let spec = a.input.spec(&tracks)?;
    let mut exp = load_experiment(&spec)?;
    let cameras = super::ingest::prepare_tracks(&a.input, &mut exp)?;
    if let Some(p) = a.poses.as_ref().filter(|p| !is_replay_path(p) && p.as_os_str() != "poses.parquet") {
        anyhow::bail!("--poses {}: expected no value (poses.parquet) or a .mcap file (Foxglove replay)", p.display());
    }
    let out_dir = a.out_dir.clone().unwrap_or_else(|| default_out_dir(&tracks));
    std::fs::create_dir_all(&out_dir)
        .with_context(|| format!("{}: cannot create the output folder", out_dir.display()))?;
    let mut inputs = exp.paths.inputs();
    inputs.extend(cameras.as_deref());
    if let Some(p) = a.poses.as_ref().filter(|p| is_replay_path(p)) {
        ensure_not_input(p, &inputs)?;
    }
    let out = |name: &str| out_dir.join(name);
    for name in ["coefficients.json", "pulses.parquet", "report.md", "report.json", "report.html", "poses.parquet"] {
        ensure_not_input(&out(name), &inputs)?;
    }
    bar.inc(1);

    bar.set_message("ingest: triangulation, poses, pulse segments");
    let mut ing_cfg = IngestConfig::default();
    a.input.lab_config(&exp.lab, &mut ing_cfg)?;
    let mut per_flight = |pass: IngestPass, done: usize, n: usize| {
        let what = match pass {
            IngestPass::Poses => "triangulation and poses",
            IngestPass::Segments => "segments and pulses",
        };
        bar.set_message(format!("ingest, {what}: flight {done}/{n}"));
    };
    let mut ing =
        ingest_with_progress(&exp.tracks.tracks, exp.rig.as_ref(), &exp.craft, &exp.laser, &ing_cfg, &mut per_flight)
            .with_context(|| format!("{}: ingest", exp.paths.tracks.display()))?;
    ing.summary.observations += exp.tracks.n_missing;
    ing.summary.missing_observations += exp.tracks.n_missing;
    let ptable = pulses::to_table(&ing.pulses);
    write_table(&out("pulses.parquet"), &ptable)?;
    if let Some(p) = &a.poses {
        write_table(&out("poses.parquet"), &pose_table(&ing.poses))?;
        if is_replay_path(p) {
            write_replay(p, &ing.poses, &ptable, &exp.craft, &BeamLine::from_lab(ing.summary.lab.as_ref()))?;
        }
    }
    bar.inc(1);

    bar.set_message("fit: plane, xy and axial models");
    let table = PulseTable::from_table(out("pulses.parquet").display().to_string(), &ptable)?;
    let fit_options = a.model.options();
    let fitted = fit_table(&table, Selection::All, &fit_options)?;
    let craft = CraftSection {
        mass_kg: exp.craft.mass_kg,
        inertia_transverse_kg_m2: exp.craft.inertia_transverse_kg_m2,
        inertia_axial_kg_m2: Some(exp.craft.inertia_axial_kg_m2),
    };
    let energy = table.median_energy_j();
    let rep_rate = rep_rate_from_log(&exp.laser);
    let laser = match (energy, rep_rate) {
        (Some(e), Some(f)) => Some(LaserSection { pulse_energy_j: e, rep_rate_hz: f }),
        _ => None,
    };
    let coeffs = fitted.coefficient_file(Some(craft), laser);
    coeffs.validate().context("internal: the fitted coefficient file does not validate")?;
    write_json(&out("coefficients.json"), &coeffs)?;
    bar.inc(1);

    bar.set_message("stability: criteria and Monte Carlo");
    let input = stability::input_from_file(&coeffs).with_context(|| out("coefficients.json").display().to_string())?;
    let analysis = Analysis::new(&input.slopes, &input.drive);
    let unc = input.covariance.map(|c| {
        stability::uncertainty::propagate(
            &input.slopes,
            c,
            &input.drive,
            &UncertaintyOptions { samples: a.mc_samples, seed: a.seed },
        )
    });
    bar.inc(1);

    bar.set_message("writing the report");
    let mut paths_in = BTreeMap::new();
    paths_in.insert("tracks", exp.paths.tracks.display().to_string());
    paths_in.insert("craft", exp.paths.craft.display().to_string());
    if let Some(d) = &exp.paths.dlt {
        paths_in.insert("dlt", d.display().to_string());
    }
    if let Some(l) = &exp.paths.laser {
        paths_in.insert("laser", l.display().to_string());
    }
    let mut paths_out = BTreeMap::new();
    for name in ["coefficients.json", "pulses.parquet", "report.md", "report.json", "report.html"] {
        paths_out.insert(name, out(name).display().to_string());
    }
    let headline = stability::headline::headline(&fitted.reports, &analysis, unc.as_ref(), fit_options.linear);
    let md = render_markdown(
        &tracks,
        &paths_in,
        &ing.summary,
        &fitted.reports,
        &headline,
        &analysis,
        &input.slopes,
        unc.as_ref(),
    );
    write_atomic(&out("report.md"), md.as_bytes())?;
    let s = &ing.summary;
    let json = JsonReport {
        format: "fitcoupling-report/1",
        tracks: tracks.display().to_string(),
        inputs: paths_in,
        outputs: paths_out,
        ingest: IngestJson {
            flights: s.flights.len(),
            frames: s.frames,
            observations: s.observations,
            poses: s.poses,
            poses_rejected: s.poses_rejected,
            pulses_kept: s.pulses_kept,
            pulses_excluded: s.pulses_excluded,
            lab: s.lab.clone(),
            lab_warnings: s.lab.as_ref().map(|l| l.warnings()).unwrap_or_default(),
        },
        fits: &fitted.reports,
        headline: &headline,
        stability: &analysis,
        uncertainty: unc.as_ref(),
    };
    write_json(&out("report.json"), &json)?;
    write_html_report(
        &a,
        &tracks,
        &exp,
        &ing,
        &table,
        &fitted,
        &analysis,
        &input,
        unc.as_ref(),
        &headline,
        &out_dir,
        &bar,
    )?;
    bar.inc(1);
    bar.finish_and_clear();

    if !a.quiet {
        println!(
            "{}: {} flights, {} pulses kept ({} excluded)",
            tracks.display(),
            s.flights.len(),
            s.pulses_kept,
            s.pulses_excluded
        );
        println!("{}", headline.line());
        match &unc {
            Some(u) => println!(
                "point estimate: {}; P(beam-riding) = {:.3}; δ = {:.3e} ± {:.2e} J⁻²s⁻²",
                analysis.verdict, u.p_beam_riding, analysis.delta, u.delta.stderr
            ),
            None => println!("point estimate: {} (no covariance: no probability)", analysis.verdict),
        }
        println!("wrote {}", out_dir.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// report.html and, unless `--no-figures`, `figures/*.svg` (issue 12); the
/// bar counts the flights drawn.
#[allow(clippy::too_many_arguments)]
fn write_html_report(
    a: &Args,
    tracks: &Path,
    exp: &fitcoupling::io::sidecar::Experiment,
    ing: &fitcoupling::ingest::IngestOutput,
    table: &PulseTable,
    fitted: &fitcoupling::fit::coupling_fit::TableFit,
    analysis: &Analysis,
    input: &stability::StabilityInput,
    unc: Option<&Uncertainty>,
    headline: &Headline,
    out_dir: &Path,
    bar: &ProgressBar,
) -> anyhow::Result<()> {
    use fitcoupling::report::{RenderOptions, ReportInput, render};
    let p = &exp.paths;
    let mut inputs = vec![("tracks".to_string(), p.tracks.clone()), ("craft".to_string(), p.craft.clone())];
    inputs.extend(p.dlt.iter().map(|d| ("dlt".to_string(), d.clone())));
    inputs.extend(p.laser.iter().map(|l| ("laser".to_string(), l.clone())));
    let outputs = ["coefficients.json", "pulses.parquet", "report.md", "report.json", "report.html"]
        .map(|n| (n.to_string(), out_dir.join(n)))
        .to_vec();
    let quote =
        |s: String| if s.contains([' ', '"', '\'', '$']) { format!("'{}'", s.replace('\'', "'\\''")) } else { s };
    let ri = ReportInput {
        tracks_path: tracks.to_path_buf(),
        command_line: std::env::args().map(quote).collect::<Vec<_>>().join(" "),
        inputs,
        outputs,
        summary: &ing.summary,
        pulses: &ing.pulses,
        poses: &ing.poses,
        tracks: &exp.tracks.tracks,
        rig: exp.rig.as_ref(),
        craft: &exp.craft,
        pose_frame: ing.summary.lab.as_ref().map_or_else(fitcoupling::report::figures::PoseFrame::default, |l| {
            let f = l.beam_frame();
            fitcoupling::report::figures::PoseFrame { rotation: f.rotation, origin_m: f.origin_m }
        }),
        table,
        fit_options: &a.model.options(),
        fits: &fitted.reports,
        fit_texts: fitted.reports.iter().map(super::fit::render_report).collect(),
        skipped: &fitted.skipped,
        analysis,
        slopes: &input.slopes,
        drive: &input.drive,
        uncertainty: unc,
        headline: Some(headline),
        stability_text: super::stability::render_table(analysis, &input.slopes, None, unc),
        lab_tilt: ing.summary.lab.as_ref().map(fitcoupling::ingest::lab::LabSummary::rows),
    };
    bar.set_message("report: figures per flight");
    bar.inc_length(ing.summary.flights.len() as u64);
    let opts = RenderOptions { figures: !a.no_figures, ..RenderOptions::default() };
    let r = render(&ri, &opts, &mut || bar.inc(1))?;
    write_atomic(&out_dir.join("report.html"), r.html.as_bytes())?;
    if !r.figures.is_empty() {
        let dir = out_dir.join("figures");
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("{}: cannot create the figures folder", dir.display()))?;
        // In parallel: each atomic write waits for its own fsync.
        use rayon::prelude::*;
        r.figures
            .par_iter()
            .try_for_each(|(name, svg)| write_atomic(&dir.join(format!("{name}.svg")), svg.as_bytes()))?;
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn render_markdown(
    tracks: &Path,
    inputs: &BTreeMap<&'static str, String>,
    summary: &fitcoupling::ingest::Summary,
    fits: &[FieldReport],
    headline: &Headline,
    an: &Analysis,
    slopes: &stability::PlaneSlopes,
    unc: Option<&Uncertainty>,
) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "# fitcoupling report: {}\n", tracks.display());
    let _ = writeln!(o, "fitcoupling {}\n", env!("CARGO_PKG_VERSION"));
    let _ = writeln!(o, "## Inputs\n");
    for (k, v) in inputs {
        let _ = writeln!(o, "- {k}: `{v}`");
    }
    let _ = writeln!(o, "\n## Verdict\n");
    let _ = writeln!(o, "**{}**\n", headline.line());
    for r in &headline.reasons {
        let _ = writeln!(o, "- undetermined because {r}");
    }
    if !headline.reasons.is_empty() {
        let _ = writeln!(o);
    }
    let _ = writeln!(o, "Point estimate of the plane-of-inclination slopes: {}.\n", an.verdict);
    if let Some(u) = unc {
        let _ = writeln!(
            o,
            "P(beam-riding) = {:.3}, P(unstable-oscillatory) = {:.3}, P(unstable-divergent) = {:.3} \
             (Monte Carlo over the fitted covariance, {} draws, seed {}).\n",
            u.p_beam_riding, u.p_unstable_oscillatory, u.p_unstable_divergent, u.mc_samples, u.mc_seed
        );
        let _ = writeln!(
            o,
            "δ balances two nearly equal terms, (a−d)² and −4bc: read the verdict with its probability. \
             δ = {:.3e} ± {:.2e} J⁻²s⁻² (delta method), Monte Carlo 95% [{:.3e}, {:.3e}].\n",
            an.delta, u.delta.stderr, u.delta.mc_quantiles[0], u.delta.mc_quantiles[4]
        );
    }
    if let Some(lab) = &summary.lab {
        let _ = writeln!(o, "## Lab frame\n");
        for (k, v) in lab.rows() {
            let _ = if k == "warning" { writeln!(o, "- **warning**: {v}") } else { writeln!(o, "- {k}: {v}") };
        }
        let _ = writeln!(o);
    }
    let _ = writeln!(o, "## Beam-riding criteria (paper §2)\n");
    let _ = writeln!(o, "```text");
    o.push_str(&super::stability::render_table(an, slopes, None, unc));
    let _ = writeln!(o, "```\n");
    let _ = writeln!(o, "## Fits (paper Eqs. 18, 21 and the axial model)\n");
    let _ = writeln!(o, "```text");
    for r in fits {
        o.push_str(&super::fit::render_report(r));
    }
    let _ = writeln!(o, "```\n");
    let _ = writeln!(o, "## Data quality\n");
    let _ = writeln!(o, "```text\n{summary}```");
    o
}
