//! The campaign's inputs, read: the tracks (tidy CSV/Parquet, DLTdv/Argus
//! xypts.csv or MCAP) with their sidecars found beside them (craft.json,
//! dlt.csv, laser.csv, lab.json: [`crate::io::sidecar`]), the DLTdv time
//! base, and the lens profiles (cameras.json) applied to the pixels before
//! the DLT.

use std::path::{Path, PathBuf};

use super::CampaignError;
use crate::camera::lens::CameraProfiles;
use crate::io::checks::{ReadTracks, TrackKind};
use crate::io::dltdv::shift_times;
use crate::io::flights::FlightReader;
use crate::io::lens_profiles::read_cameras;
pub use crate::io::sidecar::CAMERAS_SIDECAR;
use crate::io::sidecar::{Experiment, ExperimentSpec, beside, load_experiment, open_experiment};
use crate::tracks::{LaserSource, Tracks};

/// What a campaign reads.
#[derive(Debug, Clone, Default)]
pub struct CampaignInputs {
    /// The tracks and the sidecars named explicitly; those not named are
    /// looked for beside the tracks ([`crate::io::sidecar::discover_sidecars`]).
    pub experiment: ExperimentSpec,
    /// Lens profiles (fitcoupling-cameras/1 or an Argus profile); `None`:
    /// cameras.json beside the tracks, if there is one.
    pub cameras: Option<PathBuf>,
    /// Time of the first xypts.csv row in the laser log's clock, s (DLTdv
    /// tracks only; `None`: row N at t = (N − 1)/fps).
    pub t0_s: Option<f64>,
    /// Added to every time of the laser log, s (a log late by 10 ms takes
    /// −0.010); `None`: the log as read.
    pub laser_offset_s: Option<f64>,
}

impl CampaignInputs {
    /// The tracks at `tracks`, everything else from beside them.
    pub fn beside(tracks: impl Into<PathBuf>) -> Self {
        CampaignInputs {
            experiment: ExperimentSpec { tracks: tracks.into(), ..Default::default() },
            ..Default::default()
        }
    }
}

/// The inputs as read, ready for the ingest: build one yourself to run a
/// campaign on an experiment already in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct Loaded {
    /// Tracks (time base shifted, pixels undistorted), craft, rig, laser, lab frame and their paths.
    pub experiment: Experiment,
    /// The lens-profile file applied to the tracks, if any.
    pub cameras: Option<PathBuf>,
}

impl Loaded {
    /// Every file read, for a caller that must not overwrite an input.
    pub fn input_paths(&self) -> Vec<&Path> {
        let mut inputs = self.experiment.paths.inputs();
        inputs.extend(self.cameras.as_deref());
        inputs
    }
}

/// `name` in the folder of `tracks`, if it is a file there.
/// Read the experiment, apply the DLTdv time base and the lens profiles.
pub fn load(inputs: &CampaignInputs) -> Result<Loaded, CampaignError> {
    let mut experiment = load_experiment(&inputs.experiment)?;
    if let Some(t0_s) = inputs.t0_s {
        let tracks = experiment.paths.tracks.clone();
        if !experiment.format.has_dltdv_time_base() {
            return Err(CampaignError::TimeBaseNotDltdv { tracks });
        }
        if !t0_s.is_finite() {
            return Err(CampaignError::BadTimeBase { tracks, t0_s });
        }
        shift_times(&mut experiment.tracks.tracks, t0_s);
    }
    shift_laser(&mut experiment, inputs.laser_offset_s)?;
    let cameras = inputs.cameras.clone().or_else(|| beside(&experiment.paths.tracks, CAMERAS_SIDECAR));
    if let Some(p) = &cameras {
        read_cameras(p)?.undistort_tracks(&mut experiment.tracks.tracks, &experiment.paths.tracks)?;
    }
    Ok(Loaded { experiment, cameras })
}

/// The inputs opened for a flight-by-flight ingest ([`super::ingest_opened`],
/// what [`super::run`] does): everything read and checked but the tracks,
/// which the ingest reads, prepares (time base, lens profiles) and drops one
/// flight at a time, so that the observations of the whole campaign are never
/// in memory together.
pub struct Opened {
    /// Craft, rig, laser, lab frame and their paths. Its tracks stay empty
    /// (the observations are not kept); the ingest fills in their counts.
    pub experiment: Experiment,
    /// The lens-profile file applied to the tracks, if any.
    pub cameras: Option<PathBuf>,
    pub(super) flights: FlightReader,
    pub(super) profiles: Option<CameraProfiles>,
    pub(super) t0_s: Option<f64>,
}

impl Opened {
    /// Every file read, for a caller that must not overwrite an input.
    pub fn input_paths(&self) -> Vec<&Path> {
        let mut inputs = self.experiment.paths.inputs();
        inputs.extend(self.cameras.as_deref());
        inputs
    }

    /// One flight's tracks with the DLTdv time base and the lens profiles applied.
    pub(super) fn prepare(&self, tracks: &mut Tracks) -> Result<(), CampaignError> {
        if let Some(t0_s) = self.t0_s {
            shift_times(tracks, t0_s);
        }
        if let Some(p) = &self.profiles {
            p.undistort_tracks(tracks, &self.experiment.paths.tracks)?;
        }
        Ok(())
    }
}

fn shift_laser(e: &mut Experiment, offset_s: Option<f64>) -> Result<(), CampaignError> {
    match offset_s {
        Some(dt) => shift_log(&mut e.laser, dt, &e.paths.tracks),
        None => Ok(()),
    }
}

/// Every time of the laser log + `offset_s`.
fn shift_log(laser: &mut LaserSource, offset_s: f64, tracks: &Path) -> Result<(), CampaignError> {
    let bad = |what| Err(CampaignError::BadLaserOffset { tracks: tracks.to_path_buf(), offset_s, what });
    if !offset_s.is_finite() {
        return bad("expected a finite time");
    }
    match laser {
        LaserSource::Log(log) => {
            for p in log {
                p.t_s += offset_s;
            }
            Ok(())
        }
        LaserSource::RepRate { .. } => {
            bad("there is no laser log to shift (the pulse phase comes from the kinematics)")
        }
    }
}

/// [`load`] without reading the tracks: open them flight by flight
/// ([`crate::io::flights`]), read and check everything else.
pub fn open(inputs: &CampaignInputs) -> Result<Opened, CampaignError> {
    let mut e = open_experiment(&inputs.experiment)?;
    if let Some(t0_s) = inputs.t0_s {
        let tracks = e.paths.tracks.clone();
        if !e.format.has_dltdv_time_base() {
            return Err(CampaignError::TimeBaseNotDltdv { tracks });
        }
        if !t0_s.is_finite() {
            return Err(CampaignError::BadTimeBase { tracks, t0_s });
        }
    }
    if let Some(offset_s) = inputs.laser_offset_s {
        shift_log(&mut e.laser, offset_s, &e.paths.tracks)?;
    }
    let cameras = inputs.cameras.clone().or_else(|| beside(&e.paths.tracks, CAMERAS_SIDECAR));
    let profiles = cameras.as_deref().map(read_cameras).transpose()?;
    let empty = match e.flights.kind() {
        TrackKind::Image => Tracks::Image(Vec::new()),
        TrackKind::Lab => Tracks::Lab(Vec::new()),
    };
    let experiment = Experiment {
        format: e.format,
        tracks: ReadTracks { tracks: empty, n_rows: 0, n_missing: 0 },
        craft: e.craft,
        rig: e.rig,
        laser: e.laser,
        lab: e.lab,
        paths: e.paths,
        flight_labels: e.flight_labels,
        skipped_points: e.skipped_points,
    };
    Ok(Opened { experiment, cameras, flights: e.flights, profiles, t0_s: inputs.t0_s })
}
