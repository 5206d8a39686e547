//! The keyword options of the Python functions, as the Python layer hands
//! them over (a JSON object with the keywords it was given), turned into the
//! library's inputs and options the way the `fitcoupling` command turns its
//! flags into them (`src/cli/ingest.rs`, `src/cli/run.rs`, `src/cli/fit.rs`).

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::Deserialize;

use fitcoupling::campaign::{CampaignInputs, CampaignOptions, LabOptions};
use fitcoupling::fit::coupling_fit::{CouplingFitOptions, Estimator, Selection, SigmaChoice};
use fitcoupling::fit::joint::{FramePrior, table_frame_prior};
use fitcoupling::fit::models::ModelKind;
use fitcoupling::ingest::IngestConfig;
use fitcoupling::io::sidecar::{ExperimentSpec, FixedLaser};
use fitcoupling::io::tidy_tracks::parse_marker_map;
use fitcoupling::io::track_formats::TrackFormat;
use fitcoupling::lab::{BeamAxis, gravity_vector};
use fitcoupling::stability::UncertaintyOptions;
use fitcoupling::units::G0_M_S2 as G0;

/// A bad option: the keyword and what was wrong with it.
#[derive(Debug, thiserror::Error)]
pub enum OptionError {
    #[error("options: {0}")]
    Json(#[from] serde_json::Error),
    #[error("{keyword}: {message}")]
    Invalid { keyword: &'static str, message: String },
    #[error(transparent)]
    Lab(#[from] fitcoupling::lab::LabError),
    #[error(transparent)]
    Tracks(#[from] fitcoupling::io::tidy_tracks::TracksError),
}

fn invalid(keyword: &'static str, message: impl Into<String>) -> OptionError {
    OptionError::Invalid { keyword, message: message.into() }
}

/// Point names → craft marker names: a mapping, or the command line's `pt1=A1,pt2=A2`.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub enum MarkerMap {
    Text(String),
    Map(BTreeMap<String, String>),
}

/// `fitcoupling.run`'s keywords: the sidecars and the main job's options
/// (the command's flags, `-` written `_`).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunOptions {
    pub craft: Option<PathBuf>,
    pub dlt: Option<PathBuf>,
    pub laser: Option<PathBuf>,
    pub lab: Option<PathBuf>,
    pub cameras: Option<PathBuf>,
    pub format: Option<String>,
    pub fps: Option<f64>,
    pub rep_rate: Option<f64>,
    pub energy: Option<f64>,
    pub marker_map: Option<MarkerMap>,
    pub t0_s: Option<f64>,
    pub gravity: Option<[f64; 3]>,
    pub gravity_magnitude: Option<f64>,
    #[serde(default)]
    pub fit_gravity_magnitude: bool,
    pub beam_point_m: Option<[f64; 3]>,
    pub beam_direction: Option<[f64; 3]>,
    pub mc_samples: Option<usize>,
    pub seed: Option<u64>,
    #[serde(default)]
    pub measurement_only: bool,
    #[serde(default)]
    pub linear: bool,
    /// The plane fields' estimator: "joint" (default) or "per-field".
    pub estimator: Option<String>,
    /// Keep the triangulated markers for a Foxglove replay (`Campaign.write(replay=…)`).
    #[serde(default)]
    pub keep_markers: bool,
}

impl RunOptions {
    /// The campaign's inputs (sidecars named here, the rest found beside `tracks`) and options.
    pub fn resolve(self, tracks: PathBuf) -> Result<(CampaignInputs, CampaignOptions), OptionError> {
        let format =
            self.format.as_deref().map(str::parse::<TrackFormat>).transpose().map_err(|e| invalid("format", e))?;
        let fixed_laser = match (self.rep_rate, self.energy) {
            (Some(rep_rate_hz), Some(energy_j)) => Some(FixedLaser { rep_rate_hz, energy_j }),
            (None, None) => None,
            _ => return Err(invalid("rep_rate", "rep_rate and energy go together (instead of a laser log)")),
        };
        if fixed_laser.is_some() && self.laser.is_some() {
            return Err(invalid("rep_rate", "a laser log and rep_rate/energy exclude each other"));
        }
        let marker_map = match self.marker_map {
            None => BTreeMap::new(),
            Some(MarkerMap::Text(s)) => parse_marker_map(&s)?,
            Some(MarkerMap::Map(m)) => m,
        };
        let experiment = ExperimentSpec {
            tracks,
            format,
            craft: self.craft,
            dlt: self.dlt,
            laser: self.laser,
            fixed_laser,
            fps: self.fps,
            marker_map,
            lab: self.lab,
        };
        let inputs = CampaignInputs { experiment, cameras: self.cameras, t0_s: self.t0_s, laser_offset_s: None };

        if self.gravity.is_some() && (self.gravity_magnitude.is_some() || self.fit_gravity_magnitude) {
            return Err(invalid(
                "gravity",
                "a given gravity vector excludes gravity_magnitude and fit_gravity_magnitude",
            ));
        }
        if self.gravity_magnitude.is_some() && self.fit_gravity_magnitude {
            return Err(invalid("gravity_magnitude", "excludes fit_gravity_magnitude"));
        }
        let gravity_m_s2 = self.gravity.map(|g| gravity_vector("gravity", g)).transpose()?;
        let gravity_magnitude_m_s2 =
            if self.fit_gravity_magnitude { None } else { Some(self.gravity_magnitude.unwrap_or(G0)) };
        let beam = match (self.beam_point_m, self.beam_direction) {
            (Some(p), Some(d)) => Some(BeamAxis::new("beam_point_m/beam_direction", p, d)?),
            (None, None) => None,
            _ => return Err(invalid("beam_point_m", "beam_point_m and beam_direction go together")),
        };
        let estimator = match self.estimator.as_deref() {
            None | Some("joint") => Estimator::Joint,
            Some("per-field") => Estimator::PerField,
            Some(other) => {
                return Err(invalid("estimator", format!("expected \"per-field\" or \"joint\", found {other:?}")));
            }
        };
        let defaults = UncertaintyOptions::default();
        let options = CampaignOptions {
            lab: LabOptions { gravity_m_s2, gravity_magnitude_m_s2, beam },
            fit: CouplingFitOptions {
                scatter: !self.measurement_only,
                linear: self.linear,
                estimator,
                ..Default::default()
            },
            ingest: IngestConfig { keep_markers: self.keep_markers, ..IngestConfig::default() },
            uncertainty: UncertaintyOptions {
                samples: self.mc_samples.unwrap_or(defaults.samples),
                seed: self.seed.unwrap_or(defaults.seed),
            },
            ..CampaignOptions::default()
        };
        Ok((inputs, options))
    }
}

/// `fitcoupling.fit`'s keywords (those of `fitcoupling fit`).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitOptions {
    pub model: Option<String>,
    pub sigma_mode: Option<String>,
    #[serde(default)]
    pub profile: bool,
    #[serde(default)]
    pub independent_pulses: bool,
    #[serde(default)]
    pub exact_geometry: bool,
    #[serde(default)]
    pub measurement_only: bool,
    #[serde(default)]
    pub linear: bool,
    /// "joint" or "per-field"; by default joint where the table has the
    /// lab-frame columns (as `fitcoupling fit`).
    pub estimator: Option<String>,
    pub frame_tilt_sd_rad: Option<f64>,
    pub beam_offset_sd_m: Option<f64>,
}

impl FitOptions {
    /// The estimator asked for (`None`: the default) and the joint fit's
    /// frame prior (`fitcoupling fit`'s defaults: 1 mrad, 2 mm).
    pub fn joint(&self) -> Result<(Option<Estimator>, FramePrior), OptionError> {
        let estimator = match self.estimator.as_deref() {
            None => None,
            Some("joint") => Some(Estimator::Joint),
            Some("per-field") => Some(Estimator::PerField),
            Some(other) => {
                return Err(invalid("estimator", format!("expected \"joint\" or \"per-field\", found {other:?}")));
            }
        };
        let (tilt, offset) = (self.frame_tilt_sd_rad.unwrap_or(1e-3), self.beam_offset_sd_m.unwrap_or(2e-3));
        let frame = table_frame_prior(tilt, offset).ok_or_else(|| {
            invalid(
                "frame_tilt_sd_rad",
                format!("frame_tilt_sd_rad and beam_offset_sd_m: expected finite numbers ≥ 0, found {tilt}, {offset}"),
            )
        })?;
        Ok((estimator, frame))
    }

    /// The models to fit and the fit options.
    pub fn resolve(&self) -> Result<(Selection, CouplingFitOptions), OptionError> {
        let selection = match self.model.as_deref().unwrap_or("plane") {
            "plane" => Selection::Model(ModelKind::Plane),
            "xy" => Selection::Model(ModelKind::Xy),
            "axial" => Selection::Model(ModelKind::Axial),
            "all" => Selection::All,
            other => {
                return Err(invalid(
                    "model",
                    format!("expected \"plane\", \"xy\", \"axial\" or \"all\", found {other:?}"),
                ));
            }
        };
        let sigma = match self.sigma_mode.as_deref().unwrap_or("auto") {
            "auto" => SigmaChoice::Auto,
            "absolute" => SigmaChoice::Absolute,
            "scaled" => SigmaChoice::Scaled,
            other => {
                return Err(invalid(
                    "sigma_mode",
                    format!("expected \"auto\", \"absolute\" or \"scaled\", found {other:?}"),
                ));
            }
        };
        Ok((
            selection,
            CouplingFitOptions {
                sigma,
                profile: self.profile,
                pulse_correlations: !self.independent_pulses,
                errors_in_variables: !self.exact_geometry,
                scatter: !self.measurement_only,
                linear: self.linear,
                ..Default::default()
            },
        ))
    }
}

/// `fitcoupling.stability`'s keywords (those of `fitcoupling stability`).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StabilityOptions {
    pub mc_samples: Option<usize>,
    pub seed: Option<u64>,
    pub r0_m: Option<f64>,
    pub theta0_rad: Option<f64>,
}

impl StabilityOptions {
    pub fn uncertainty(&self) -> UncertaintyOptions {
        let d = UncertaintyOptions::default();
        UncertaintyOptions { samples: self.mc_samples.unwrap_or(d.samples), seed: self.seed.unwrap_or(d.seed) }
    }
}
