//! The campaign's one call into [`crate::ingest`]: the lab frame resolved
//! (options first, then lab.json, else the gravity estimate and the vertical
//! beam), then tracks → poses → pulses, with the observations the readers
//! dropped counted in the summary.

use nalgebra::Vector3;

use super::{CampaignError, Loaded, Opened};
use crate::ingest::checks::CheckedInput;
use crate::ingest::gravity::GravitySetting;
use crate::ingest::{Ingest, IngestConfig, IngestError, IngestOutput, IngestPass, ingest_with_progress};
use crate::io::sidecar::{Experiment, SidecarError};
use crate::lab::{BeamAxis, LabFile, gravity_vector};
use crate::pose::Pose;
use crate::tracks::Tracks;
use crate::units::G0_M_S2 as G0;

/// The lab-frame choices that override lab.json.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabOptions {
    /// The free-fall acceleration in the calibration frame, m/s² (checked
    /// with [`gravity_vector`]); `None`: lab.json's, else estimated.
    pub gravity_m_s2: Option<Vector3<f64>>,
    /// |g| of the gravity estimate, which then fits the direction only, m/s²;
    /// `None`: |g| fitted too (its error is then not propagated to c_m_z).
    pub gravity_magnitude_m_s2: Option<f64>,
    /// The beam axis; `None`: lab.json's, else the vertical −ĝ through the origin.
    pub beam: Option<BeamAxis>,
}

impl Default for LabOptions {
    /// lab.json's, else the estimated direction with |g| = g₀.
    fn default() -> Self {
        LabOptions { gravity_m_s2: None, gravity_magnitude_m_s2: Some(G0), beam: None }
    }
}

impl LabOptions {
    /// `cfg` with the gravity and beam settings of these options over `lab` (lab.json).
    pub fn apply(&self, lab: &LabFile, cfg: &IngestConfig) -> Result<IngestConfig, CampaignError> {
        let gravity = match (self.gravity_m_s2, lab.gravity_m_s2) {
            (Some(g), _) => GravitySetting::Given(gravity_vector("gravity", g.into())?),
            (None, Some(g)) => GravitySetting::Given(g),
            (None, None) => GravitySetting::Estimate { magnitude_m_s2: self.gravity_magnitude_m_s2 },
        };
        Ok(IngestConfig { gravity, beam: self.beam.or(lab.beam), ..cfg.clone() })
    }
}

/// Tracks → poses → pulses with `cfg` (gravity and beam from `lab` over
/// lab.json); `progress` hears of each flight of each pass.
pub fn ingest(
    loaded: &Loaded,
    cfg: &IngestConfig,
    lab: &LabOptions,
    progress: &mut dyn FnMut(IngestPass, usize, usize),
) -> Result<IngestOutput, CampaignError> {
    let exp = &loaded.experiment;
    let cfg = lab.apply(&exp.lab, cfg)?;
    let mut out = ingest_with_progress(&exp.tracks.tracks, exp.rig.as_ref(), &exp.craft, &exp.laser, &cfg, progress)
        .map_err(|source| ingest_error(exp, source))?;
    // The readers drop missing (NaN) observations; count them in the summary.
    out.summary.observations += exp.tracks.n_missing;
    out.summary.missing_observations += exp.tracks.n_missing;
    Ok(out)
}

/// An ingest error, naming the input a consistency check found at fault
/// (the laser log, else the tracks that carry it; the craft file; the DLT),
/// else the tracks.
fn ingest_error(exp: &Experiment, source: IngestError) -> CampaignError {
    let p = &exp.paths;
    let file = match source.checked_input() {
        Some(CheckedInput::Laser) => Some(p.laser.clone().unwrap_or_else(|| p.tracks.clone())),
        Some(CheckedInput::Craft) => Some(p.craft.clone()),
        Some(CheckedInput::Dlt) => p.dlt.clone(),
        None => None,
    };
    match file {
        Some(file) => CampaignError::InputCheck { file, source },
        None => CampaignError::Ingest { tracks: p.tracks.clone(), source },
    }
}

/// [`ingest`] flight by flight: each flight of `opened` is read, prepared,
/// ingested (pass 1) and handed to `each` with its poses, then dropped; then
/// the gravity estimate and pass 2 over all flights.
pub fn ingest_opened(
    opened: &mut Opened,
    cfg: &IngestConfig,
    lab: &LabOptions,
    progress: &mut dyn FnMut(IngestPass, usize, usize),
    each: &mut dyn FnMut(&Tracks, &[Pose]),
) -> Result<IngestOutput, CampaignError> {
    let cfg = lab.apply(&opened.experiment.lab, cfg)?;
    let exp = &opened.experiment;
    let err = |source| ingest_error(exp, source);
    let mut ing = Ingest::new(exp.rig.as_ref(), &exp.craft, &exp.laser, &cfg).map_err(err)?;
    let n = opened.flights.n_flights().unwrap_or(0);
    let mut done = 0;
    while let Some(t) = opened.flights.next() {
        let mut t = t.map_err(SidecarError::from)?;
        opened.prepare(&mut t)?;
        let poses = ing.add_flight(&t).map_err(err)?;
        each(&t, poses);
        done += 1;
        progress(IngestPass::Poses, done, n.max(done));
    }
    let mut out = ing.finish(progress).map_err(err)?;
    let (n_rows, n_missing) = (opened.flights.n_rows(), opened.flights.n_missing());
    out.summary.observations += n_missing;
    out.summary.missing_observations += n_missing;
    opened.experiment.tracks.n_rows = n_rows;
    opened.experiment.tracks.n_missing = n_missing;
    Ok(out)
}
