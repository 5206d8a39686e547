//! `fitcoupling ingest`: marker tracks → poses → per-pulse Δp, ΔL and
//! coupling coefficients (paper §3.A, Eqs. (1), (2), (17)), written as the
//! pulse table. The reading and the ingest are the main job's
//! ([`fitcoupling::campaign::open`], [`fitcoupling::campaign::ingest_opened`]);
//! [`InputArgs`], shared with the main job, turns the flags into their inputs.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::bail;

use fitcoupling::campaign::{self, CampaignError, CampaignInputs, LabOptions};
use fitcoupling::ingest::{IngestConfig, IngestError, pose_table, segment_table};
use fitcoupling::io::dltdv::DltdvError;
use fitcoupling::io::ensure_not_input;
use fitcoupling::io::foxglove::{Replay, is_replay_path, replay_beam, write_replay};
use fitcoupling::io::mcap::McapLogError;
use fitcoupling::io::sidecar::SidecarError;
use fitcoupling::io::sidecar::{Experiment, ExperimentSpec, FixedLaser};
use fitcoupling::io::table_file::write_table;
use fitcoupling::io::tidy_tracks::{TracksError, parse_marker_map};
use fitcoupling::io::track_formats::{TRACK_READERS, TrackFormat};
use fitcoupling::io::trials::TrialsError;
use fitcoupling::lab::{BeamAxis, gravity_vector};
use fitcoupling::pulses::to_labelled_table;
use fitcoupling::units::G0_M_S2 as G0;

/// `--format`: the names of [`TRACK_READERS`], with their aliases and descriptions.
fn format_parser() -> impl clap::builder::TypedValueParser<Value = TrackFormat> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    let values = TRACK_READERS.iter().map(|r| PossibleValue::new(r.name()).aliases(&r.names[1..]).help(r.description));
    PossibleValuesParser::new(values).map(|s| s.parse::<TrackFormat>().expect("a name of the table"))
}

/// The experiment's inputs besides the tracks (shared with the main job).
#[derive(Debug, clap::Args)]
pub struct InputArgs {
    /// Craft file (default: craft.json beside TRACKS).
    #[arg(long)]
    pub craft: Option<PathBuf>,
    /// DLT coefficient file, 11 rows × n_cams (default: dlt.csv beside TRACKS).
    #[arg(long)]
    pub dlt: Option<PathBuf>,
    /// Laser log flight,t_s,energy_J (default: laser.csv beside TRACKS, or the MCAP's pulses).
    #[arg(long, conflicts_with = "rep_rate")]
    pub laser: Option<PathBuf>,
    /// Tracks layout (default: from the extension, magic bytes or header).
    #[arg(long, value_parser = format_parser())]
    pub format: Option<TrackFormat>,
    /// Frame rate, Hz: for tracks without a frame or t_s column, and for xypts.csv.
    #[arg(long)]
    pub fps: Option<f64>,
    /// Laser repetition rate, Hz, instead of a laser log (the phase is found from the kinematics).
    #[arg(long = "rep-rate-hz", alias = "rep-rate", requires = "energy")]
    pub rep_rate: Option<f64>,
    /// Pulse energy, J, with --rep-rate-hz.
    #[arg(long = "energy-j", alias = "energy", requires = "rep_rate")]
    pub energy: Option<f64>,
    /// Point names → craft marker names, e.g. pt1=A1,pt2=A2.
    #[arg(long)]
    pub marker_map: Option<String>,
    /// Time of the first xypts.csv row in the laser log's clock, s (DLTdv time
    /// base; default 0: row N at t = (N − 1)/fps). DLTdv's offsets.csv is not read.
    #[arg(long, allow_hyphen_values = true)]
    pub t0_s: Option<f64>,
    /// Lens profiles (fitcoupling-cameras/1), applied to the pixels before the
    /// DLT (default: cameras.json beside TRACKS, if any).
    #[arg(long)]
    pub cameras: Option<PathBuf>,
    /// Lab frame file fitcoupling-lab/1: beam axis, optionally gravity (default: lab.json beside TRACKS).
    #[arg(long)]
    pub lab: Option<PathBuf>,
    /// Gravity vector gx,gy,gz (free-fall acceleration in the calibration frame), m/s², e.g. 0,0,-9.80665.
    /// Default: lab.json's, else estimated jointly over all free-flight segments.
    #[arg(
        long = "gravity-m-s2",
        alias = "gravity",
        value_delimiter = ',',
        allow_hyphen_values = true,
        conflicts_with = "gravity_magnitude"
    )]
    pub gravity: Option<Vec<f64>>,
    /// |g| (m/s²) of the gravity estimate, which fits the direction only (default 9.80665);
    /// `--fit-gravity-magnitude` fits |g| too.
    #[arg(long = "gravity-magnitude-m-s2", alias = "gravity-magnitude", conflicts_with = "fit_gravity_magnitude")]
    pub gravity_magnitude: Option<f64>,
    /// Fit |g| with the direction (its error is then not propagated to c_m_z).
    #[arg(long, conflicts_with = "gravity")]
    pub fit_gravity_magnitude: bool,
    /// A point x,y,z of the beam axis (calibration frame), m; with --beam-direction, overrides lab.json.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, requires = "beam_direction")]
    pub beam_point_m: Option<Vec<f64>>,
    /// Unit beam direction dx,dy,dz (calibration frame, upwards); with --beam-point-m.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, requires = "beam_point_m")]
    pub beam_direction: Option<Vec<f64>>,
    /// Add this to every time of the laser log, s (a log 10 ms late takes -0.010). The ingest
    /// compares the log with the pulse phase of the motion and names the shift it measures.
    #[arg(long, allow_hyphen_values = true)]
    pub laser_offset_s: Option<f64>,
    /// Leave out the flights that the laser log and the tracks do not both cover (tracks without
    /// logged pulses, logged flights without tracks or without pulses in the motion) instead of
    /// stopping; they are named in the report.
    #[arg(long)]
    pub allow_unlogged: bool,
}

impl InputArgs {
    /// The files to read for `tracks`: flags first, sidecars otherwise.
    pub fn inputs(&self, tracks: &Path) -> anyhow::Result<CampaignInputs> {
        let marker_map = match &self.marker_map {
            Some(s) => parse_marker_map(s).map_err(hinted)?,
            None => BTreeMap::new(),
        };
        let experiment = ExperimentSpec {
            tracks: tracks.to_path_buf(),
            format: self.format,
            craft: self.craft.clone(),
            dlt: self.dlt.clone(),
            laser: self.laser.clone(),
            fixed_laser: match (self.rep_rate, self.energy) {
                (Some(rep_rate_hz), Some(energy_j)) => Some(FixedLaser { rep_rate_hz, energy_j }),
                _ => None,
            },
            fps: self.fps,
            marker_map,
            lab: self.lab.clone(),
        };
        Ok(CampaignInputs {
            experiment,
            cameras: self.cameras.clone(),
            t0_s: self.t0_s,
            laser_offset_s: self.laser_offset_s,
        })
    }

    /// The gravity and beam flags, checked (lab.json's settings apply
    /// where they are not given).
    pub fn lab_options(&self) -> anyhow::Result<LabOptions> {
        let three = |flag: &str, v: &[f64]| -> anyhow::Result<[f64; 3]> {
            <[f64; 3]>::try_from(v)
                .map_err(|_| anyhow::anyhow!("--{flag}: expected three comma-separated numbers, found {}", v.len()))
        };
        let gravity_m_s2 = match &self.gravity {
            Some(g) => Some(gravity_vector("--gravity-m-s2", three("gravity-m-s2", g)?)?),
            None => None,
        };
        let gravity_magnitude_m_s2 =
            if self.fit_gravity_magnitude { None } else { Some(self.gravity_magnitude.unwrap_or(G0)) };
        let beam = match (&self.beam_point_m, &self.beam_direction) {
            (Some(p), Some(d)) => Some(BeamAxis::new(
                "--beam-point-m/--beam-direction",
                three("beam-point-m", p)?,
                three("beam-direction", d)?,
            )?),
            _ => None,
        };
        Ok(LabOptions { gravity_m_s2, gravity_magnitude_m_s2, beam })
    }
}

/// A campaign error with the flag it concerns, where one does.
pub fn with_flags(err: CampaignError) -> anyhow::Error {
    let check_hint = match &err {
        CampaignError::InputCheck { source: IngestError::LaserOffset { offset_s, .. }, .. } => {
            Some(format!("--laser-offset-s {:.6} applies the measured shift", -offset_s))
        }
        CampaignError::InputCheck { source: IngestError::Unlogged { .. }, .. } => {
            Some("--allow-unlogged fits the flights that the log and the tracks both cover".to_string())
        }
        _ => None,
    };
    if let Some(hint) = check_hint {
        return anyhow::Error::from(err).context(hint);
    }
    match err {
        CampaignError::TimeBaseNotDltdv { .. } => {
            anyhow::anyhow!("--t0-s: only for DLTdv/Argus xypts.csv tracks (tidy and MCAP tracks carry their own t_s)")
        }
        CampaignError::BadTimeBase { t0_s, .. } => anyhow::anyhow!("--t0-s: expected a finite time in s, found {t0_s}"),
        CampaignError::Experiment(e) => hinted(e),
        e => e.into(),
    }
}

/// The flag that settles a library error about the experiment's inputs, if
/// one does: the library says what is wrong and what was expected, the
/// command line adds which of its flags gives it.
pub fn flag_hint(e: &SidecarError) -> Option<&'static str> {
    match e {
        SidecarError::NoCraft { .. } => Some("--craft"),
        SidecarError::NoDlt { .. } => Some("--dlt"),
        SidecarError::NoLaser { .. } => Some("--laser LOG, or --rep-rate-hz HZ --energy-j J"),
        SidecarError::BadLaserSetting { .. } => Some("--rep-rate-hz/--energy-j"),
        SidecarError::Tracks(t) => tracks_flag_hint(t),
        SidecarError::Dltdv(d) => match d.as_ref() {
            DltdvError::Tracks(t) => tracks_flag_hint(t),
            DltdvError::NoMappedPoint { .. } => Some("--marker-map"),
            _ => None,
        },
        SidecarError::Mcap(m) => match m.as_ref() {
            McapLogError::Tracks(t) => tracks_flag_hint(t),
            _ => None,
        },
        SidecarError::Trials(t) => match t.as_ref() {
            TrialsError::Dltdv(d) => match d.as_ref() {
                DltdvError::Tracks(t) => tracks_flag_hint(t),
                DltdvError::NoMappedPoint { .. } => Some("--marker-map"),
                _ => None,
            },
            _ => None,
        },
        _ => None,
    }
}

/// [`flag_hint`] for a tracks reader's error.
pub fn tracks_flag_hint(e: &TracksError) -> Option<&'static str> {
    match e {
        TracksError::NeedFps { .. } | TracksError::BadFps { .. } => Some("--fps"),
        TracksError::MarkerMap { .. } | TracksError::UnknownMarker { .. } => Some("--marker-map"),
        _ => None,
    }
}

/// A library error about the inputs, with its flag hint in front.
pub fn hinted(e: impl Into<SidecarError>) -> anyhow::Error {
    let e = e.into();
    match flag_hint(&e) {
        Some(flag) => anyhow::Error::from(e).context(flag),
        None => e.into(),
    }
}

/// Marker tracks → poses → laser pulses → the pulse table (paper §3.A).
///
/// TRACKS is a tidy CSV/Parquet file, a DLTdv/Argus xypts.csv or an MCAP log
/// (see docs/formats.md). craft.json, dlt.csv, laser.csv and lab.json beside TRACKS are
/// used unless --craft, --dlt, --laser (or --rep-rate-hz/--energy-j), --lab are given.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Tracks file (tidy CSV/Parquet, xypts.csv, or .mcap).
    pub tracks: PathBuf,
    #[command(flatten)]
    pub input: InputArgs,
    /// Pulse table to write (.parquet, or CSV otherwise).
    #[arg(long)]
    pub out: PathBuf,
    /// Optional per-frame pose table to write (.parquet or .csv), or a Foxglove
    /// replay of the flights (.mcap; topics in docs/formats.md).
    #[arg(long)]
    pub poses: Option<PathBuf>,
    /// Optional segment table to write (.parquet or .csv): each ballistic
    /// segment's state at its reference time with its 12×12 covariance
    /// (docs/formats.md).
    #[arg(long)]
    pub segments: Option<PathBuf>,
    /// Estimate and correct constant sub-frame time offsets between cameras.
    #[arg(long)]
    pub time_offsets: bool,
    /// Guard window around each pulse excluded from the fits (plasma flash), s.
    #[arg(long)]
    pub guard_s: Option<f64>,
    /// Frames needed in each segment next to a pulse.
    #[arg(long)]
    pub min_frames: Option<usize>,
}

fn same_path(a: &Path, b: &Path) -> bool {
    a == b || matches!((std::fs::canonicalize(a), std::fs::canonicalize(b)), (Ok(x), Ok(y)) if x == y)
}

/// One warning on stderr per digitised point that maps to no craft marker.
pub fn warn_skipped(exp: &Experiment) {
    for s in &exp.skipped_points {
        eprintln!("warning: {}: {s}", exp.paths.tracks.display());
    }
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let mut opened = campaign::open(&a.input.inputs(&a.tracks)?).map_err(with_flags)?;
    warn_skipped(&opened.experiment);
    let inputs = opened.input_paths();
    ensure_not_input(&a.out, &inputs)?;
    if let Some(p) = &a.poses {
        ensure_not_input(p, &inputs)?;
        if same_path(p, &a.out) {
            bail!("--poses {}: the same file as --out", p.display());
        }
    }
    if let Some(p) = &a.segments {
        ensure_not_input(p, &inputs)?;
        if same_path(p, &a.out) || a.poses.as_deref().is_some_and(|q| same_path(p, q)) {
            bail!("--segments {}: the same file as --out or --poses", p.display());
        }
    }
    let mut cfg = IngestConfig {
        estimate_time_offsets: a.time_offsets,
        allow_unlogged: a.input.allow_unlogged,
        keep_markers: a.poses.as_deref().is_some_and(is_replay_path),
        ..IngestConfig::default()
    };
    if let Some(g) = a.guard_s {
        cfg.guard_s = g;
    }
    if let Some(n) = a.min_frames {
        cfg.min_frames_per_segment = n;
    }
    // The lab options are checked once the inputs are read: an input error
    // comes first.
    let lab = a.input.lab_options()?;
    let out =
        campaign::ingest_opened(&mut opened, &cfg, &lab, &mut |_, _, _| {}, &mut |_, _| {}).map_err(with_flags)?;
    let exp = &opened.experiment;
    if out.pulses.is_empty() {
        // As the main job: the reasons, and no empty pulse table.
        let reasons = campaign::no_pulse_reasons(&out.summary);
        return Err(campaign::CampaignError::NoPulses { tracks: exp.paths.tracks.clone(), reasons }.into());
    }
    write_table(&a.out, &to_labelled_table(&out.pulses, &exp.flight_labels))?;
    if let Some(p) = &a.poses {
        if is_replay_path(p) {
            // No fit here: the replay has no prediction (docs/formats.md).
            let r = Replay {
                poses: &out.poses,
                pulses: &out.pulses,
                flight_labels: &exp.flight_labels,
                craft: &exp.craft,
                beam: replay_beam(out.summary.lab.as_ref()),
                markers: &out.markers,
                coefficients: None,
            };
            write_replay(p, &r)?;
        } else {
            write_table(p, &pose_table(&out.poses))?;
        }
    }
    if let Some(p) = &a.segments {
        write_table(p, &segment_table(&out.segments))?;
    }
    let used = |p: &Option<PathBuf>| p.as_ref().map_or("-".to_string(), |p| p.display().to_string());
    println!(
        "ingest {} ({}): craft {}, dlt {}, laser {}",
        exp.paths.tracks.display(),
        exp.format.name(),
        exp.paths.craft.display(),
        used(&exp.paths.dlt),
        match &exp.paths.laser {
            Some(p) => p.display().to_string(),
            None => match &exp.laser {
                fitcoupling::ingest::LaserSource::Log(_) => "MCAP /laser/pulses".into(),
                fitcoupling::ingest::LaserSource::RepRate { rep_rate_hz, energy_j } => {
                    format!("{rep_rate_hz} Hz × {energy_j} J (phase from the kinematics)")
                }
            },
        }
    );
    print!("{}", out.summary);
    println!(
        "wrote {} ({} pulses){}",
        a.out.display(),
        out.pulses.len(),
        match &a.poses {
            Some(p) => format!(", {} ({} poses)", p.display(), out.poses.len()),
            None => String::new(),
        }
    );
    if let Some(p) = &a.segments {
        println!("wrote {} ({} segments)", p.display(), out.segments.len());
    }
    Ok(ExitCode::SUCCESS)
}
