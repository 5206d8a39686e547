//! The main job as a library function: a flight campaign's tracks →
//! [`ingest`](crate::ingest) (poses, per-pulse Δp, ΔL and coupling
//! coefficients, paper §3.A) → [`fit`](crate::fit) (the Eq. 18, Eq. 21 and
//! axial models) → [`stability`](crate::stability) (δ, ε, κ, ω, T and the
//! verdict, paper §2, with its Monte Carlo probability) → the headline.
//!
//! [`run`] returns a typed [`Campaign`] that holds everything the reports
//! need ([`Campaign::report_input`] lends it to [`crate::report`], which
//! renders report.md, report.json and report.html); it writes no file. The
//! `fitcoupling TRACKS` command parses its flags into [`CampaignInputs`] and
//! [`CampaignOptions`], calls [`open`] and [`run_opened`] (flight by flight) with a progress
//! callback, and writes each output as soon as it exists ([`write_pulse_outputs`],
//! [`write_reports`]); [`Campaign::write`] writes them all from a finished campaign.
//!
//! [`ingest`] is the one place that calls [`crate::ingest`]; the
//! `fitcoupling ingest` command uses it too.

mod error;
mod ingest;
mod joint;
mod load;
mod view;
mod write;

use std::collections::BTreeMap;
use std::ops::ControlFlow;

pub use error::{CampaignError, no_pulse_reasons};
pub use ingest::{LabOptions, ingest, ingest_opened};
pub use joint::{BEAM_OFFSET_PRIOR_M, frame_prior};
pub use load::{CAMERAS_SIDECAR, CampaignInputs, Loaded, Opened, load, open};
pub use write::{
    POSES_FILE, WriteOptions, default_out_dir, ensure_outputs_not_inputs, write_pulse_outputs, write_reports,
};

use crate::coeffs::{CoefficientFile, CraftSection, LaserSection};
use crate::fit::coupling_fit::{CouplingFitOptions, Estimator, Selection, TableFit, fit_table};
use crate::fit::models::ModelKind;
use crate::ingest::residuals::{MarkerResiduals, marker_residuals};
use crate::ingest::{IngestConfig, IngestOutput, IngestPass, LaserSource};
use crate::io::sidecar::Experiment;
use crate::pulses::{self, PulseTable};
use crate::stability::design::{self, DesignMargins};
use crate::stability::headline::{CameraNoise, Headline, LinearAlternative, headline, probability_of};
use crate::stability::{
    Analysis, StabilityInput, Uncertainty, UncertaintyOptions, Verdict, input_from_file, uncertainty,
};
use crate::table::Table;

/// Every choice of the main job that is not about the files it writes.
#[derive(Debug, Clone, Default)]
pub struct CampaignOptions {
    /// The ingest's settings; its gravity and beam are replaced by those
    /// that [`LabOptions::apply`] resolves from `lab` and lab.json.
    pub ingest: IngestConfig,
    /// Gravity and beam axis over lab.json's.
    pub lab: LabOptions,
    /// The error model of the fits (scatter τ, linear Eq. 17, …).
    pub fit: CouplingFitOptions,
    /// Monte Carlo draws and seed for P(verdict).
    pub uncertainty: UncertaintyOptions,
    /// What fit errors call the pulse table (e.g. the file a caller writes it
    /// to); `None`: "TRACKS (pulse table)".
    pub pulse_table_name: Option<String>,
}

/// A step of the campaign, announced as it begins.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Triangulation, poses, pulse segments.
    Ingest,
    /// The plane, xy and axial models.
    Fit,
    /// The criteria and their Monte Carlo.
    Stability,
}

/// What [`run_loaded`] tells its caller as it goes; the results of a step
/// come as soon as they exist (to be written before the next step runs).
#[derive(Debug, Clone, Copy)]
pub enum Progress<'a> {
    /// A step begins.
    Stage(Stage),
    /// The ingest finished flight `done` of `n` in `pass`.
    Flight { pass: IngestPass, done: usize, n: usize },
    /// The ingest is done: its poses, pulse records and summary.
    Ingested { experiment: &'a Experiment, ingest: &'a IngestOutput },
    /// The fits are done: the coefficient file.
    Fitted { coefficients: &'a CoefficientFile },
}

/// A progress callback: [`ControlFlow::Break`] stops the campaign with
/// [`CampaignError::Stopped`].
pub type OnProgress<'a> = dyn FnMut(Progress<'_>) -> ControlFlow<()> + 'a;

/// The results of a campaign, all that its reports show.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// The inputs as read (tracks, craft, rig, laser, lab frame, their paths).
    /// After [`run`], which reads the tracks flight by flight, its tracks are
    /// empty (only their counts are kept); after [`run_loaded`], as loaded.
    pub experiment: Experiment,
    /// The lens-profile file applied to the tracks, if any.
    pub cameras: Option<std::path::PathBuf>,
    /// Poses, pulse records and the ingest summary (data quality, lab frame).
    pub ingest: IngestOutput,
    /// The residuals of every observed marker against its frame's pose (the report's camera section).
    pub residuals: MarkerResiduals,
    /// The pulse records (`ingest.pulses`) as the fits read them
    /// ([`PulseTable::from_records`]); pulses.parquet is
    /// [`Campaign::pulse_table`].
    pub table: PulseTable,
    /// The options the fits were made with.
    pub fit_options: CouplingFitOptions,
    /// The fits: sections, per-field reports, skipped fields.
    pub fits: TableFit,
    /// The fitted fitcoupling-coefficients/1 file (coefficients.json).
    pub coefficients: CoefficientFile,
    /// The plane slopes, the drive and their covariance.
    pub stability: StabilityInput,
    /// The flight-dynamics analysis of the point estimate (paper §2).
    pub analysis: Analysis,
    /// δ, ε, κ, ω, T with errors and P(verdict), when the slopes have a covariance.
    pub uncertainty: Option<Uncertainty>,
    /// The verdict the data support, with its conditions (or `undetermined`).
    pub headline: Headline,
    /// What it would take for the point estimate to ride the beam.
    pub design: DesignMargins,
}

impl Campaign {
    /// The pulse table (pulses.parquet): the records with the flights'
    /// labels ([`pulses::to_labelled_table`]).
    pub fn pulse_table(&self) -> Table {
        pulses::to_labelled_table(&self.ingest.pulses, &self.experiment.flight_labels)
    }

    /// The lab-frame warnings (tilt, beam against gravity, campaign alignment).
    pub fn lab_warnings(&self) -> Vec<String> {
        self.ingest.summary.lab.as_ref().map(|l| l.warnings()).unwrap_or_default()
    }
}

/// Run the main job on the files `inputs` names.
pub fn run(inputs: &CampaignInputs, options: &CampaignOptions) -> Result<Campaign, CampaignError> {
    run_with_progress(inputs, options, &mut |_| ControlFlow::Continue(()))
}

/// [`run`], telling `progress` of each step and its results.
pub fn run_with_progress(
    inputs: &CampaignInputs,
    options: &CampaignOptions,
    progress: &mut OnProgress<'_>,
) -> Result<Campaign, CampaignError> {
    run_opened(open(inputs)?, options, progress)
}

/// The main job on inputs opened flight by flight ([`open`]): only one
/// flight's observations are in memory at a time.
pub fn run_opened(
    mut opened: Opened,
    options: &CampaignOptions,
    progress: &mut OnProgress<'_>,
) -> Result<Campaign, CampaignError> {
    tell(progress, Progress::Stage(Stage::Ingest))?;
    let mut stop = false;
    let mut residuals = MarkerResiduals::default();
    let (rig, craft) = (opened.experiment.rig.clone(), opened.experiment.craft.clone());
    let ing = ingest_opened(
        &mut opened,
        &options.ingest,
        &options.lab,
        &mut |pass, done, n| {
            stop |= progress(Progress::Flight { pass, done, n }).is_break();
        },
        &mut |tracks, poses| residuals.add(tracks, poses, rig.as_ref(), &craft),
    )?;
    if stop {
        return Err(CampaignError::Stopped);
    }
    finish(opened.experiment, opened.cameras, ing, residuals, options, progress)
}

fn tell(progress: &mut OnProgress<'_>, p: Progress<'_>) -> Result<(), CampaignError> {
    match progress(p) {
        ControlFlow::Continue(()) => Ok(()),
        ControlFlow::Break(()) => Err(CampaignError::Stopped),
    }
}

/// The main job on inputs already read: ingest → fit → stability → headline.
pub fn run_loaded(
    loaded: Loaded,
    options: &CampaignOptions,
    progress: &mut OnProgress<'_>,
) -> Result<Campaign, CampaignError> {
    tell(progress, Progress::Stage(Stage::Ingest))?;
    let mut stop = false;
    let ing = ingest(&loaded, &options.ingest, &options.lab, &mut |pass, done, n| {
        stop |= progress(Progress::Flight { pass, done, n }).is_break();
    })?;
    if stop {
        return Err(CampaignError::Stopped);
    }
    let Loaded { experiment, cameras } = loaded;
    let t = &experiment;
    let residuals = marker_residuals(&t.tracks.tracks, &ing.poses, t.rig.as_ref(), &t.craft);
    finish(experiment, cameras, ing, residuals, options, progress)
}

/// After the ingest: fit → stability → headline.
fn finish(
    experiment: Experiment,
    cameras: Option<std::path::PathBuf>,
    ing: IngestOutput,
    residuals: MarkerResiduals,
    options: &CampaignOptions,
    progress: &mut OnProgress<'_>,
) -> Result<Campaign, CampaignError> {
    if ing.pulses.is_empty() {
        let reasons = no_pulse_reasons(&ing.summary);
        return Err(CampaignError::NoPulses { tracks: experiment.paths.tracks.clone(), reasons });
    }
    tell(progress, Progress::Ingested { experiment: &experiment, ingest: &ing })?;

    tell(progress, Progress::Stage(Stage::Fit))?;
    let tracks = &experiment.paths.tracks;
    let name = options.pulse_table_name.clone().unwrap_or_else(|| format!("{} (pulse table)", tracks.display()));
    let table = PulseTable::from_records(name, &ing.pulses);
    let mut fits = fit_table(&table, Selection::All, &options.fit)?;
    if options.fit.estimator == Estimator::Joint && fits.plane.is_some() {
        let (scatter, linear) = (options.fit.scatter, options.fit.linear);
        joint::joint_plane(&mut fits, &table, &ing, experiment.craft.mass_kg, scatter, linear)
            .map_err(|source| CampaignError::Joint { tracks: tracks.clone(), source })?;
    }
    let coefficients = coefficient_file(&fits, &experiment, &table)?;
    tell(progress, Progress::Fitted { coefficients: &coefficients })?;

    tell(progress, Progress::Stage(Stage::Stability))?;
    let stability =
        input_from_file(&coefficients).map_err(|source| CampaignError::Stability { tracks: tracks.clone(), source })?;
    let analysis = Analysis::new(&stability.slopes, &stability.drive);
    let unc = stability
        .covariance
        .map(|c| uncertainty::propagate(&stability.slopes, c, &stability.drive, &options.uncertainty));
    let noise = CameraNoise {
        median_reprojection_px: ing.summary.median_reprojection_px,
        n_cameras: experiment.rig.as_ref().map_or(0, |r| r.cameras.len()),
    };
    let mut headline = headline(&fits.reports, &analysis, unc.as_ref(), options.fit.linear, Some(noise));
    if !headline.widths_at_bound.is_empty()
        && headline.probability.is_some()
        && let Some(alt) = linear_alternative(&table, &experiment, options, analysis.verdict)
    {
        headline = headline.with_linear(alt);
    }
    let design = design::axial_c0(&coefficients, &stability.drive)
        .map_err(design::DesignError::from)
        .and_then(|c0| design::design(&stability, c0, &options.uncertainty))
        .map_err(|source| CampaignError::Design { tracks: tracks.clone(), source })?;
    Ok(Campaign {
        experiment,
        cameras,
        ingest: ing,
        residuals,
        table,
        fit_options: options.fit.clone(),
        fits,
        coefficients,
        stability,
        analysis,
        uncertainty: unc,
        headline,
        design,
    })
}

/// The plane model refitted with every width fixed at σ = ∞ (the linear
/// Eq. 17, `--linear`), its verdict and P(`verdict`); `None` when that fit
/// or its stability input fails (the alternative is advice, not a result).
fn linear_alternative(
    table: &PulseTable,
    exp: &Experiment,
    options: &CampaignOptions,
    verdict: Verdict,
) -> Option<LinearAlternative> {
    let fit = CouplingFitOptions { linear: true, ..options.fit.clone() };
    let fits = fit_table(table, Selection::Model(ModelKind::Plane), &fit).ok()?;
    let input = input_from_file(&coefficient_file(&fits, exp, table).ok()?).ok()?;
    let an = Analysis::new(&input.slopes, &input.drive);
    let u = uncertainty::propagate(&input.slopes, input.covariance?, &input.drive, &options.uncertainty);
    Some(LinearAlternative {
        verdict: an.verdict.as_str().to_string(),
        probability_of_headline_verdict: probability_of(&u, verdict),
        probability: probability_of(&u, an.verdict),
    })
}

/// The fits as a coefficient file, with the craft and, when the pulse
/// energy and the rep rate are known, the laser section; validated.
fn coefficient_file(fits: &TableFit, exp: &Experiment, table: &PulseTable) -> Result<CoefficientFile, CampaignError> {
    let craft = CraftSection {
        mass_kg: exp.craft.mass_kg,
        inertia_transverse_kg_m2: exp.craft.inertia_transverse_kg_m2,
        inertia_axial_kg_m2: Some(exp.craft.inertia_axial_kg_m2),
    };
    let laser = match (table.median_energy_j(), rep_rate_from_log(&exp.laser)) {
        (Some(e), Some(f)) => Some(LaserSection { pulse_energy_j: e, rep_rate_hz: f }),
        _ => None,
    };
    let coefficients = fits.coefficient_file(Some(craft), laser);
    coefficients.validate().map_err(|source| CampaignError::InvalidCoefficients { source })?;
    Ok(coefficients)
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
