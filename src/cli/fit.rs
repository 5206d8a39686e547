//! `fitcoupling fit`: the Eq. (18)/(21)/axial coupling models fitted to a
//! pulse table, written as a fitcoupling-coefficients/1 file.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};

use fitcoupling::coeffs::{CraftSection, LaserSection};
use fitcoupling::fit::coupling_fit::{
    CouplingFitError, CouplingFitOptions, Estimator, Selection, SigmaChoice, fit_table,
};
use fitcoupling::fit::joint::{FrameInputs, JointOptions, estimator_for, fit_table_joint, table_frame_prior};
use fitcoupling::fit::models::ModelKind;
use fitcoupling::io::ensure_not_input;
use fitcoupling::io::json::{read_craft, write_json};
use fitcoupling::io::pulse_file::read_pulses;
use fitcoupling::pulses::JOINT_COLUMNS;
use fitcoupling::report::fit_text::render_report;
use fitcoupling::report::json::FitJson;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModelArg {
    /// Eq. 18 to c_m_s, c_L_s, c_m_k, c_L_k.
    Plane,
    /// Eq. 21 to c_m_x, c_L_x, c_m_y, c_L_y.
    Xy,
    /// c_m_z = c0/((1+(θ/σθ)²)(1+(r/σr)²)).
    Axial,
    /// Every model and field whose columns are present.
    All,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum EstimatorArg {
    /// Each plane field by its own generalised least squares.
    PerField,
    /// The four plane fields together as lab-frame vectors, latent regressors
    /// and the frame (tilt, beam offset) fitted, τ by marginal likelihood.
    Joint,
}

impl From<EstimatorArg> for Estimator {
    fn from(a: EstimatorArg) -> Self {
        match a {
            EstimatorArg::PerField => Estimator::PerField,
            EstimatorArg::Joint => Estimator::Joint,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SigmaArg {
    /// `<field>_err` as absolute 1σ when present; else scale by the reduced χ².
    Auto,
    /// `<field>_err` is an absolute 1σ (required).
    Absolute,
    /// Weights from `<field>_err` if present; covariance scaled by the reduced χ².
    Scaled,
}

/// Fit the paper's coupling models to a pulse table (paper §3, Eqs. 18, 21).
///
/// Reads a CSV or Parquet pulse table (columns theta_rad, r_s_m, r_k_m,
/// theta_x_rad, theta_y_rad, r_x_m, r_y_m, c_m_*, c_L_*, optional *_err,
/// energy_J), fits each coefficient column, prints a fit report and writes
/// the coefficients, errors, covariances and fit statistics. Exit status 1
/// when a fit did not converge cleanly (the file is still written, flagged).
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Pulse table, .csv or .parquet.
    pub pulses: PathBuf,
    /// Which model to fit.
    #[arg(long, value_enum, default_value_t = ModelArg::All)]
    pub model: ModelArg,
    /// craft.json, copied into the craft section.
    #[arg(long)]
    pub craft: Option<PathBuf>,
    /// Laser pulse energy, J (default: the median of the energy_J column).
    #[arg(long = "energy-j", alias = "energy")]
    pub energy: Option<f64>,
    /// Laser repetition rate, Hz (with the energy it makes the laser section).
    #[arg(long = "rep-rate-hz", alias = "rep-rate")]
    pub rep_rate: Option<f64>,
    /// Output coefficient file (fitcoupling-coefficients/1).
    #[arg(long)]
    pub out: PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Also compute profile-likelihood intervals.
    #[arg(long)]
    pub profile: bool,
    /// How `_err` columns enter the covariance.
    #[arg(long, value_enum, default_value_t = SigmaArg::Auto)]
    pub sigma_mode: SigmaArg,
    /// Treat the pulses as independent: ignore the `<field>_corr_prev`
    /// columns (neighbouring pulses share a ballistic segment; by default
    /// the fit uses those correlations, generalised least squares).
    #[arg(long)]
    pub independent_pulses: bool,
    /// Ignore the geometry `_err` columns (θ, r, …): no errors-in-variables
    /// refit (by default their effect is added to each point's variance).
    #[arg(long)]
    pub exact_geometry: bool,
    /// With the joint estimator: the prior sd of the frame tilt per axis,
    /// rad (the vertical estimate's error; 0 holds the tilt fixed).
    #[arg(long, default_value_t = 1e-3)]
    pub frame_tilt_sd_rad: f64,
    /// With the joint estimator: the prior sd of the beam offset per axis, m
    /// (0 holds it fixed).
    #[arg(long, default_value_t = 2e-3)]
    pub beam_offset_sd_m: f64,
    #[command(flatten)]
    pub model_opts: ErrorModelArgs,
}

/// The error-model choices shared by `fit` and the main job.
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct ErrorModelArgs {
    /// Measurement errors only: no pulse-to-pulse scatter τ (by default τ is
    /// estimated, per group of plane fields by the joint estimator's marginal
    /// likelihood and per field (Paule–Mandel) in the per-field fits, and
    /// added to every point's variance; see docs/fitting.md).
    #[arg(long)]
    pub measurement_only: bool,
    /// Fixed (undamped) widths: the linear Eq. 17 instead of Eq. 18's
    /// fitted Lorentz widths; the fallback for flights of few pulses.
    #[arg(long)]
    pub linear: bool,
    /// The estimator of the Eq. 18 plane fields: `joint` (the default: the
    /// four fields together as lab-frame vectors, with latent regressors and
    /// the frame tilt and beam offset as unknowns; docs/fitting.md) or
    /// `per-field` (each field by its own generalised least squares). By
    /// default `fit` falls back to `per-field` for a pulse table without the
    /// lab-frame columns (theta_x_rad, …, c_L_y), and says so. The x/y and
    /// axial models are always fitted per field.
    #[arg(long, value_enum)]
    pub estimator: Option<EstimatorArg>,
}

impl ErrorModelArgs {
    /// The default fit options with these choices.
    pub fn options(&self) -> CouplingFitOptions {
        CouplingFitOptions {
            scatter: !self.measurement_only,
            linear: self.linear,
            estimator: self.estimator.map_or(Estimator::Joint, Estimator::from),
            ..Default::default()
        }
    }
}

fn positive(flag: &str, v: f64) -> anyhow::Result<f64> {
    if v.is_finite() && v > 0.0 { Ok(v) } else { bail!("--{flag}: expected a finite positive number, found {v}") }
}

fn display(p: &Path) -> String {
    p.display().to_string()
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let mut inputs: Vec<&Path> = vec![&a.pulses];
    if let Some(c) = &a.craft {
        inputs.push(c);
    }
    ensure_not_input(&a.out, &inputs)?;
    let table = read_pulses(&a.pulses)?;
    let craft = match &a.craft {
        Some(p) => {
            let c = read_craft(p)?;
            Some(CraftSection {
                mass_kg: c.mass_kg,
                inertia_transverse_kg_m2: c.inertia_transverse_kg_m2,
                inertia_axial_kg_m2: Some(c.inertia_axial_kg_m2),
            })
        }
        None => None,
    };
    let mut notes = Vec::new();
    let energy = match a.energy {
        Some(e) => Some(positive("energy", e)?),
        None => table.median_energy_j(),
    };
    let rep_rate = a.rep_rate.map(|f| positive("rep-rate", f)).transpose()?;
    let laser = match (energy, rep_rate) {
        (Some(e), Some(f)) => Some(LaserSection { pulse_energy_j: e, rep_rate_hz: f }),
        (None, Some(_)) => {
            notes.push("laser section omitted: no --energy-j and no energy_J column".into());
            None
        }
        (Some(_), None) => {
            notes.push("laser section omitted: --rep-rate-hz not given".into());
            None
        }
        (None, None) => None,
    };
    let selection = match a.model {
        ModelArg::Plane => Selection::Model(ModelKind::Plane),
        ModelArg::Xy => Selection::Model(ModelKind::Xy),
        ModelArg::Axial => Selection::Model(ModelKind::Axial),
        ModelArg::All => Selection::All,
    };
    let mut opts = CouplingFitOptions {
        sigma: match a.sigma_mode {
            SigmaArg::Auto => SigmaChoice::Auto,
            SigmaArg::Absolute => SigmaChoice::Absolute,
            SigmaArg::Scaled => SigmaChoice::Scaled,
        },
        profile: a.profile,
        pulse_correlations: !a.independent_pulses,
        errors_in_variables: !a.exact_geometry,
        ..a.model_opts.options()
    };
    opts.estimator = estimator_for(a.model_opts.estimator.map(Estimator::from), &table);
    if a.model_opts.estimator.is_none() && opts.estimator == Estimator::PerField {
        notes.push(format!(
            "plane fields fitted per field: the table has not every lab-frame column the joint estimator needs ({})",
            JOINT_COLUMNS.join(", ")
        ));
    }
    let mut fitted = fit_table(&table, selection, &opts).map_err(|e| match e {
        CouplingFitError::NeedsErrColumn { .. } => anyhow::Error::new(e).context("--sigma-mode absolute"),
        e => e.into(),
    })?;
    if opts.estimator == Estimator::Joint && fitted.plane.is_some() {
        let (tilt, offset) = (a.frame_tilt_sd_rad, a.beam_offset_sd_m);
        let Some(frame) = table_frame_prior(tilt, offset) else {
            bail!("--frame-tilt-sd-rad, --beam-offset-sd-m: expected finite numbers ≥ 0, found {tilt}, {offset}");
        };
        let joint = JointOptions { scatter: opts.scatter, linear: opts.linear, frame, ..Default::default() };
        let inputs = FrameInputs { mass_kg: craft.as_ref().map(|c| c.mass_kg), g_m_s2: fitcoupling::units::G0_M_S2 };
        fit_table_joint(&table, &mut fitted, None, inputs, &joint).context("the joint plane fit")?;
    }
    let file = fitted.coefficient_file(craft.clone(), laser.clone());
    file.validate().context("internal: the fitted coefficient file does not validate")?;
    write_json(&a.out, &file)?;
    let clean = fitted.reports.iter().all(|r| r.stats.termination.is_converged());
    if a.json {
        let out = FitJson {
            input: display(&a.pulses),
            output: display(&a.out),
            fields: &fitted.reports,
            skipped: &fitted.skipped,
            craft: &craft,
            laser: &laser,
            notes: &notes,
        };
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        for r in &fitted.reports {
            print!("{}", render_report(r));
        }
        for s in &fitted.skipped {
            println!("skipped {}: {}", s.field, s.reason);
        }
        for n in &notes {
            println!("note: {n}");
        }
        println!("wrote {}", display(&a.out));
    }
    Ok(if clean { ExitCode::SUCCESS } else { ExitCode::from(1) })
}
