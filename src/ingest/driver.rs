//! The whole ingest chain: tracks + rig + craft + laser pulses (or the
//! repetition rate) → per-frame poses + per-pulse records + a quality
//! summary (paper §3.A, Eqs. (1), (2), (17)).
//!
//! 1. **Checks and grouping.** Observations are grouped by flight and frame.
//!    Errors ([`IngestError`]): an unknown marker, a camera missing from the
//!    rig, a non-finite time, disagreeing times within a frame, time going
//!    backwards, two frames at the same time, a repeated observation.
//!    Counted exclusions: a NaN observation (missing), a marker seen by one
//!    camera only, a frame with fewer than 3 usable markers.
//! 2. **Triangulation** ([`super::triangulate`]) of every marker seen by ≥ 2
//!    cameras, optionally after estimating constant camera time offsets.
//! 3. **Pose** ([`super::rigid`]): Kabsch fit per frame; frames with a marker
//!    deviating by more than the tolerance (by default `outlier_factor` ×
//!    the flight's median RMS residual) are repaired (label swap, dropped
//!    outliers) or rejected, and counted.
//! 4. **Segments** ([`super::segment`]) between pulses (from the log, or at
//!    the repetition rate with the phase found from the kinematics), frames
//!    within the guard window of a pulse excluded.
//! 5. **Per pulse**: Δp = m·(v_after − v_before) and ΔL = J_t·(Ω_after −
//!    Ω_before), both fits evaluated at the pulse time (Eqs. (1), (2)); the
//!    before-fit's state at the pulse time gives θ, φ, θx, θy and the offsets
//!    from the beam axis r_s, r_k, r_x, r_y; the coefficients follow
//!    `docs/conventions.md` (the paper's signs: the craft leans towards −s,
//!    and each c_L raises its angle): c_m_i = Δp_i/E, c_m_s = Δp·s/E,
//!    c_m_k = Δp·k/E, and c_L_e = ΔL·(e × ẑ)/E for e = x̂, ŷ, s, k, i.e.
//!    c_L_x = −ΔL_y/E, c_L_y = ΔL_x/E, c_L_s = −ΔL·k/E, c_L_k = ΔL·s/E.
//!

use std::collections::{BTreeMap, BTreeSet};

use nalgebra::Vector3;

use super::checks::{self, InputChecks};
use super::config::{IngestConfig, IngestError, check_config};
use super::gravity::{GravityEstimate, GravitySetting};
use super::group::group;
use super::joint::{self, PulseInputs};
use super::pulse::{neighbour_correlations, pulse_record};
use super::rigid::{self, MAX_MARKERS, PoseError};
use super::segment::{self, PhaseOptions, SegmentFit};
use super::segments;
use super::summary::{ExcludedPulse, Exclusion, FlightSummary, IngestOutput, Summary};
use super::triangulate::{self, ImageGrid, Sight};
use crate::camera::Rig;
use crate::craft::Craft;
use crate::lab::{BeamAxis, BeamFrame, BeamSource, CampaignAlignment, LabSummary};
use crate::pose::{Pose, Repairs, RigidFit};
use crate::pulses::{FrameCovariance, Measured, MeasuredPulse};
use crate::tracks::{LaserPulse, LaserSource, Tracks, TriangulatedMarker};

/// The two per-flight passes of [`ingest_with_progress`] and [`Ingest`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IngestPass {
    /// Triangulation, poses and pulse times.
    Poses,
    /// Segment fits and the per-pulse records (after the gravity estimate).
    Segments,
}

/// Run the whole chain. `rig` is needed for 2D tracks only.
pub fn ingest(
    tracks: &Tracks,
    rig: Option<&Rig>,
    craft: &Craft,
    laser: &LaserSource,
    cfg: &IngestConfig,
) -> Result<IngestOutput, IngestError> {
    ingest_with_progress(tracks, rig, craft, laser, cfg, &mut |_, _, _| {})
}

/// [`ingest`], calling `progress(pass, flights done, flights)` after each
/// flight of each pass (for a progress bar; it does not change the result).
/// The tracks may hold the flights in any order: they are split by flight
/// here and handed to an [`Ingest`] in ascending flight order.
pub fn ingest_with_progress(
    tracks: &Tracks,
    rig: Option<&Rig>,
    craft: &Craft,
    laser: &LaserSource,
    cfg: &IngestConfig,
    progress: &mut dyn FnMut(IngestPass, usize, usize),
) -> Result<IngestOutput, IngestError> {
    let mut ing = Ingest::new(rig, craft, laser, cfg)?;
    if tracks.is_empty() {
        return Err(IngestError::NoTracks);
    }
    // A stable order by flight; each flight's observations are copied out in turn.
    let flight_of = |i: u32| match tracks {
        Tracks::Image(o) => o[i as usize].flight,
        Tracks::Lab(o) => o[i as usize].flight,
    };
    let mut order: Vec<u32> = (0..tracks.len() as u32).collect();
    order.sort_by_key(|&i| flight_of(i));
    let runs: Vec<&[u32]> = order.chunk_by(|&a, &b| flight_of(a) == flight_of(b)).collect();
    let n = runs.len();
    for (done, run) in runs.into_iter().enumerate() {
        let flight = match tracks {
            Tracks::Image(o) => Tracks::Image(run.iter().map(|&i| o[i as usize].clone()).collect()),
            Tracks::Lab(o) => Tracks::Lab(run.iter().map(|&i| o[i as usize].clone()).collect()),
        };
        ing.add_flight(&flight)?;
        progress(IngestPass::Poses, done + 1, n);
    }
    ing.finish(progress)
}

/// One flight after the first pass: its poses and pulse times.
struct Staged {
    flight: u32,
    poses: Vec<Pose>,
    pulses: PulseTimes,
    summary: FlightSummary,
    /// With `keep_markers`: the markers the poses were fitted to.
    markers: Vec<TriangulatedMarker>,
}

/// The chain, fed flight by flight: [`Ingest::add_flight`] checks, groups,
/// triangulates and fits the poses of one flight's observations (pass 1),
/// which the caller may then drop; [`Ingest::finish`] estimates gravity over
/// all flights and runs pass 2 (segments, per-pulse records). Only the
/// poses and pulse times are kept between the two, so the memory does not
/// grow with the observations of more than one flight. Flights must come in
/// ascending flight order, each once (the order of the outputs).
pub struct Ingest<'a> {
    rig: Option<&'a Rig>,
    craft: &'a Craft,
    laser: &'a LaserSource,
    cfg: &'a IngestConfig,
    names: Vec<&'a str>,
    template: Vec<Vector3<f64>>,
    com_body: Vector3<f64>,
    nominal_g: Vector3<f64>,
    summary: Summary,
    staged: Vec<Staged>,
    reproj: Vec<f64>,
    pose_rms: Vec<f64>,
    log_index: LogIndex,
}

impl<'a> Ingest<'a> {
    /// Check the configuration, the craft and the laser setting. `rig` is
    /// needed for 2D tracks only.
    pub fn new(
        rig: Option<&'a Rig>,
        craft: &'a Craft,
        laser: &'a LaserSource,
        cfg: &'a IngestConfig,
    ) -> Result<Self, IngestError> {
        check_config(cfg)?;
        craft.validate()?;
        let names: Vec<&str> = craft.markers_m.keys().map(String::as_str).collect();
        if names.len() < 3 {
            return Err(IngestError::TemplateTooSmall { found: names.len() });
        }
        if names.len() > MAX_MARKERS {
            return Err(IngestError::TemplateTooLarge { found: names.len(), max: MAX_MARKERS });
        }
        let template: Vec<Vector3<f64>> = craft.markers_m.values().map(|p| Vector3::from(*p)).collect();
        if matches!(rigid::kabsch(&template, &template), Err(PoseError::Collinear)) {
            return Err(IngestError::TemplateCollinear);
        }
        if let LaserSource::RepRate { rep_rate_hz, energy_j } = laser {
            if !(rep_rate_hz.is_finite() && *rep_rate_hz > 0.0) {
                return Err(IngestError::RepRate { what: format!("repetition rate {rep_rate_hz} Hz is not positive") });
            }
            if !(energy_j.is_finite() && *energy_j > 0.0) {
                return Err(IngestError::RepRate { what: format!("pulse energy {energy_j} J is not positive") });
            }
        }
        Ok(Ingest {
            rig,
            craft,
            laser,
            cfg,
            names,
            template,
            com_body: Vector3::from(craft.com_m),
            nominal_g: cfg.gravity.nominal(),
            summary: Summary::default(),
            staged: Vec::new(),
            reproj: Vec::new(),
            pose_rms: Vec::new(),
            log_index: log_index(laser),
        })
    }

    /// Pass 1 for the observations of one flight (all of the same flight,
    /// in any order): the checks of step 1, triangulation, poses and the
    /// pulse times (the phase search, without a log, with the nominal
    /// gravity). Returns the flight's accepted poses; empty tracks are
    /// skipped. A flight number not above the previous one is an error.
    pub fn add_flight(&mut self, tracks: &Tracks) -> Result<&[Pose], IngestError> {
        let (cfg, rig) = (self.cfg, self.rig);
        if tracks.is_empty() {
            return Ok(&[]);
        }
        let flights = group(tracks, rig, &self.names, &mut self.summary)?;
        let first = self.staged.len();
        for fl in flights {
            if let Some(prev) = self.staged.last()
                && fl.flight <= prev.flight
            {
                return Err(IngestError::FlightOrder { flight: fl.flight, previous: prev.flight });
            }
            let mut fs = FlightSummary { flight: fl.flight, frames: fl.frames.len(), ..Default::default() };
            self.summary.frames += fl.frames.len();
            // 2. Triangulation, and the checks of the cameras and the template;
            // with `keep_markers`, each slot's (residual, cameras) too.
            let mut solved = cfg.keep_markers.then(Vec::new);
            let lab = match (&fl.grid2d, rig) {
                (Some(grid), Some(rig)) => {
                    let (r0, s0) = (self.reproj.len(), self.summary.single_camera_markers);
                    let shifted;
                    let grid = if cfg.estimate_time_offsets && grid.n_cameras >= 2 {
                        match triangulate::estimate_time_offsets(grid, rig, cfg.max_time_offset_frames) {
                            Ok(o) => {
                                let mut g = grid.clone();
                                for (c, off) in o.offsets_s.iter().enumerate().skip(1) {
                                    g = g.shifted(c, *off);
                                }
                                fs.time_offsets = Some(o);
                                shifted = g;
                                &shifted
                            }
                            Err(_) => grid,
                        }
                    } else {
                        grid
                    };
                    let lab = triangulate_grid(grid, rig, cfg, &mut self.summary, &mut self.reproj, solved.as_mut());
                    let single = self.summary.single_camera_markers - s0;
                    let cams = checks::camera_check(fl.flight, grid, rig.cameras.len(), single, &self.reproj[r0..])?;
                    self.summary.checks.cameras.push(cams);
                    lab
                }
                _ => fl.lab,
            };
            let markers = if cfg.keep_markers {
                kept_markers(fl.flight, &fl.frames, &fl.times, &lab, self.template.len(), solved.as_deref())
            } else {
                Vec::new()
            };
            if let Some(s) = checks::template_scale(fl.flight, &lab, &self.template)? {
                self.summary.checks.template_scale.push(s);
            }
            // 3. Poses.
            let poses = fit_poses(
                fl.flight,
                &fl.frames,
                &fl.times,
                &lab,
                &self.template,
                &self.com_body,
                cfg,
                &mut self.summary,
                &mut fs,
            );
            self.pose_rms.extend(poses.iter().map(|p| p.rms_residual_m));
            fs.poses = poses.len();
            let pulses =
                flight_pulse_times(fl.flight, &poses, (self.laser, &self.log_index), cfg, &self.nominal_g, &mut fs)?;
            self.staged.push(Staged { flight: fl.flight, poses, pulses, summary: fs, markers });
        }
        Ok(match self.staged.get(first..) {
            Some([one]) => &one.poses,
            _ => &[],
        })
    }

    /// The flights added so far.
    pub fn n_flights(&self) -> usize {
        self.staged.len()
    }

    /// The gravity estimate over all flights, then pass 2 per flight (segment
    /// fits, per-pulse records in the beam frame), calling
    /// `progress(IngestPass::Segments, flights done, flights)`.
    pub fn finish(self, progress: &mut dyn FnMut(IngestPass, usize, usize)) -> Result<IngestOutput, IngestError> {
        let Ingest {
            craft, laser, cfg, nominal_g, mut summary, mut staged, mut reproj, mut pose_rms, log_index, ..
        } = self;
        if staged.is_empty() {
            return Err(IngestError::NoTracks);
        }
        // The checks of the craft file and of the log against the motion.
        summary.checks.craft = Some(checks::gyration(craft)?);
        let period_s = match laser {
            LaserSource::Log(_) => check_log(&mut staged, &log_index, &nominal_g, cfg, &mut summary.checks)?,
            LaserSource::RepRate { rep_rate_hz, .. } => 1.0 / rep_rate_hz,
        };
        let n_flights = staged.len();
        // Reserved once: the flights' poses move in without the copies of a growing vector.
        let mut out_poses = Vec::with_capacity(staged.iter().map(|st| st.poses.len()).sum());
        let mut out_pulses: Vec<MeasuredPulse> = Vec::new();
        let mut out_segments = Vec::new();
        let mut out_markers = Vec::new();
        let mut seg_rms = (Vec::new(), Vec::new());
        // The gravity vector: given, or estimated over every segment of every
        // flight ([`super::gravity::estimate_gravity`]); then, without a log, the
        // phases again with it.
        // The free-fit |g| of every flight's segments is checked against the known |g|.
        let gravity = {
            let needed = cfg.min_frames_per_segment.max(4);
            let per_flight: Vec<(u32, Vec<&[Pose]>)> = staged
                .iter()
                .map(|st| {
                    let (ranges, _) = segment::split(&st.poses, &st.pulses.0, cfg.guard_s);
                    (st.flight, ranges.into_iter().filter(|r| r.len() >= needed).map(|r| &st.poses[r]).collect())
                })
                .collect();
            let known = match cfg.gravity {
                GravitySetting::Given(g) => g.norm(),
                GravitySetting::Estimate { magnitude_m_s2 } => magnitude_m_s2.unwrap_or(crate::units::G0_M_S2),
            };
            summary.checks.gravity = checks::gravity_check(&per_flight, known, cfg);
            match cfg.gravity {
                GravitySetting::Given(g) => GravityEstimate::given(g),
                GravitySetting::Estimate { magnitude_m_s2 } => {
                    let segs: Vec<&[Pose]> = per_flight.iter().flat_map(|f| f.1.iter().copied()).collect();
                    super::gravity::estimate_gravity(&segs, magnitude_m_s2, cfg.max_segment_rms_ratio)
                        .unwrap_or_else(|| GravityEstimate { given: false, ..GravityEstimate::given(nominal_g) })
                }
            }
        };
        let g_vec = gravity.g_m_s2;
        if matches!(laser, LaserSource::RepRate { .. }) && !gravity.given && g_vec != nominal_g {
            for st in &mut staged {
                st.pulses =
                    flight_pulse_times(st.flight, &st.poses, (laser, &log_index), cfg, &g_vec, &mut st.summary)?;
            }
        }
        let beam_source = if cfg.beam.is_some() { BeamSource::Given } else { BeamSource::Assumed };
        let beam = cfg.beam.unwrap_or(BeamAxis { point_m: Vector3::zeros(), direction: gravity.up() });
        let frame = BeamFrame::new(&beam);
        // Pass 2: segment fits with the gravity vector, per-pulse records in the beam frame.
        for (done, st) in staged.into_iter().enumerate() {
            if done > 0 {
                progress(IngestPass::Segments, done, n_flights);
            }
            let Staged { flight, poses, pulses: (times, energies, t_var), summary: mut fs, markers } = st;
            out_markers.extend(markers);
            let (segs, guarded) = segment::split(&poses, &times, cfg.guard_s);
            summary.frames_in_guard += guarded;
            let fits: Vec<Option<SegmentFit>> = segs
                .iter()
                .map(|s| {
                    (s.len() >= cfg.min_frames_per_segment.max(3))
                        .then(|| {
                            segment::fit_segment(
                                &poses[s.clone()],
                                &g_vec,
                                craft.inertia_transverse_kg_m2,
                                craft.inertia_axial_kg_m2,
                            )
                            .ok()
                        })
                        .flatten()
                })
                .collect();
            for f in fits.iter().flatten() {
                seg_rms.0.push(f.rms_m);
                seg_rms.1.push(f.rms_rad);
            }
            // Pooled variances and the quality limit.
            let (pool_all, _) = pooled(fits.iter().flatten());
            let rms_pool = (pool_all.0.sum()).sqrt();
            // A 1 nm floor keeps noise-free data (rounding-level residuals) from being flagged.
            let mut limit = (cfg.max_segment_rms_ratio * rms_pool).max(1e-9);
            if let Some(abs) = cfg.max_segment_rms_m {
                limit = limit.min(abs);
            }
            if limit.is_nan() || limit <= 0.0 {
                limit = cfg.max_segment_rms_m.unwrap_or(f64::INFINITY);
            }
            let good = |f: &SegmentFit| f.rms_m <= limit;
            let (pool, _) = pooled(fits.iter().flatten().filter(|&f| good(f)));
            fs.sigma_com_m = [pool.0.x.sqrt(), pool.0.y.sqrt(), pool.0.z.sqrt()];
            fs.sigma_rot_rad = [pool.1.x.sqrt(), pool.1.y.sqrt(), pool.1.z.sqrt()];
            let ratio = craft.inertia_axial_kg_m2 / craft.inertia_transverse_kg_m2;
            let sums = segments::summarise(flight, &poses, &segs, &fits, good, cfg.pool_variance, &frame, ratio);
            for (k, &tp) in times.iter().enumerate() {
                let pulse = (k + 1) as u32;
                let exclude = |reason| ExcludedPulse { flight, pulse, t_s: tp, reason };
                let needed = cfg.min_frames_per_segment.max(3);
                let (nb, na) = (segs[k].len(), segs[k + 1].len());
                let reason = match (&fits[k], &fits[k + 1]) {
                    _ if nb < needed => Some(Exclusion::TooFewFramesBefore { found: nb, needed }),
                    _ if na < needed => Some(Exclusion::TooFewFramesAfter { found: na, needed }),
                    (None, _) | (_, None) => Some(Exclusion::FitFailed { what: "degenerate segment".into() }),
                    (Some(b), _) if !good(b) => Some(Exclusion::PoorBefore { rms_m: b.rms_m, limit_m: limit }),
                    (_, Some(a)) if !good(a) => Some(Exclusion::PoorAfter { rms_m: a.rms_m, limit_m: limit }),
                    _ => None,
                };
                if let Some(r) = reason {
                    summary.excluded.push(exclude(r));
                    fs.pulses_excluded += 1;
                    continue;
                }
                let (Some(b), Some(a)) = (&fits[k], &fits[k + 1]) else { continue };
                let var_of = |f: &SegmentFit| if cfg.pool_variance { pool } else { f.residual_variances() };
                let mut rec = pulse_record(
                    flight,
                    pulse,
                    Measured::new(tp, t_var[k].sqrt()),
                    energies[k],
                    (b, a),
                    var_of(b),
                    var_of(a),
                    craft,
                    &frame,
                );
                let prev = out_pulses.last().filter(|p| p.flight == flight && p.pulse + 1 == pulse);
                if let Some(prev) = prev {
                    rec.detail.corr_prev = neighbour_correlations(prev, &rec, b, &var_of(b), craft, &frame);
                }
                if let (Some(sb), Some(sa)) = (&sums[k], &sums[k + 1]) {
                    let inputs = PulseInputs {
                        t_s: tp,
                        energy_j: energies[k],
                        mass_kg: craft.mass_kg,
                        inertia_transverse_kg_m2: craft.inertia_transverse_kg_m2,
                    };
                    let coupled = beam_source == BeamSource::Assumed;
                    let prev_e = prev.map(|p| p.energy_j);
                    rec.detail.joint = Some(joint::joint_cov(sb, sa, &inputs, t_var[k], prev_e, coupled));
                }
                out_pulses.push(rec);
                fs.pulses_kept += 1;
            }
            summary.pulses_kept += fs.pulses_kept;
            summary.pulses_excluded += fs.pulses_excluded;
            summary.flights.push(fs);
            out_segments.extend(sums.into_iter().flatten());
            out_poses.extend(poses);
        }
        progress(IngestPass::Segments, n_flights, n_flights);
        if let Some(c) = checks::coupling_check(&out_pulses, craft.mass_kg, g_vec.norm(), 1.0 / period_s) {
            if c.fails() {
                return Err(IngestError::CouplingMagnitude {
                    c_m_z_n_per_w: c.median_abs_c_m_z_n_per_w,
                    limit_n_per_w: checks::COUPLING_LIMIT_N_PER_W,
                });
            }
            summary.checks.coupling = Some(c);
        }
        summary.lab = Some(LabSummary {
            gravity_m_s2: g_vec.into(),
            gravity_given: gravity.given,
            gravity_segments: gravity.n_segments,
            tilt: gravity.tilt(),
            beam_point_m: beam.point_m.into(),
            beam_direction: beam.direction.into(),
            beam_source,
            beam_gravity_angle_rad: super::gravity::beam_gravity_angle(&beam, &gravity),
            alignment: CampaignAlignment::from_pulses(&out_pulses),
            frame_prior: frame_prior(&gravity, &frame, beam_source),
        });
        summary.poses = out_poses.len();
        summary.poses_rejected =
            summary.frames_too_few_markers + summary.frames_collinear + summary.frames_inconsistent;
        summary.median_reprojection_px = median(&mut reproj);
        summary.median_pose_rms_m = median(&mut pose_rms);
        summary.median_segment_rms_m = median(&mut seg_rms.0);
        summary.median_segment_rms_rad = median(&mut seg_rms.1);
        Ok(IngestOutput { poses: out_poses, pulses: out_pulses, segments: out_segments, markers: out_markers, summary })
    }
}

/// The prior of the frame unknowns: where the beam is the vertical, the up
/// −ĝ's covariance Cov(g)/|g|² turned into the beam frame (its lateral
/// block is that of the tilt a); none for a given beam axis.
fn frame_prior(gravity: &GravityEstimate, frame: &BeamFrame, source: BeamSource) -> FrameCovariance {
    if source == BeamSource::Given {
        return FrameCovariance::default();
    }
    let c = frame.covariance(&gravity.cov) / gravity.g_m_s2.norm_squared();
    FrameCovariance { tilt_cov_rad2: Some([[c[(0, 0)], c[(0, 1)]], [c[(1, 0)], c[(1, 1)]]]), offset_cov_m2: None }
}

/// Pulse times, energies and time variances (s²) of one flight.
type PulseTimes = (Vec<f64>, Vec<f64>, Vec<f64>);

/// The laser log against the tracked flights ([`checks::coverage`]; with
/// `allow_unlogged` the flights that do not match are dropped from `staged`)
/// and against each flight's motion ([`checks::laser_phase`]). Returns the
/// log's pulse period, s.
fn check_log(
    staged: &mut Vec<Staged>,
    index: &LogIndex,
    g: &Vector3<f64>,
    cfg: &IngestConfig,
    out: &mut InputChecks,
) -> Result<f64, IngestError> {
    let flights: Vec<(u32, &[Pose], &[f64])> =
        staged.iter().map(|st| (st.flight, &st.poses[..], &st.pulses.0[..])).collect();
    let logged: BTreeSet<u32> = index.keys().copied().collect();
    let mut cov = checks::coverage(&flights, &logged, g, cfg);
    if cov.mismatched() {
        let err = IngestError::Unlogged {
            without_log: cov.without_log.clone(),
            without_tracks: cov.without_tracks.clone(),
            without_motion: cov.without_motion.clone(),
        };
        let mut skipped: Vec<u32> =
            cov.without_log.iter().chain(&cov.without_tracks).chain(&cov.without_motion).copied().collect();
        skipped.sort_unstable();
        staged.retain(|st| !skipped.contains(&st.flight));
        if !cfg.allow_unlogged || staged.is_empty() {
            return Err(err);
        }
        cov.skipped = skipped;
    }
    out.coverage = Some(cov);
    let period_s = checks::log_period(staged.iter().map(|st| &st.pulses.0[..]));
    out.laser_phase =
        staged.iter().map(|st| checks::laser_phase(st.flight, &st.poses, &st.pulses.0, period_s, g, cfg)).collect();
    checks::laser_offset_error(&out.laser_phase)?;
    Ok(period_s)
}

/// Pulse times, energies and time variances of one flight: from the log, or
/// at the repetition rate with the phase found from the kinematics under the
/// gravity vector `g`.
fn flight_pulse_times(
    flight: u32,
    poses: &[Pose],
    (laser, index): (&LaserSource, &LogIndex),
    cfg: &IngestConfig,
    g: &Vector3<f64>,
    fs: &mut FlightSummary,
) -> Result<PulseTimes, IngestError> {
    Ok(match laser {
        LaserSource::Log(log) => {
            let (t, e) = flight_pulses(flight, log, index)?;
            let n = t.len();
            (t, e, vec![0.0; n])
        }
        LaserSource::RepRate { rep_rate_hz, energy_j } => {
            if poses.len() < 2 {
                return Err(IngestError::Phase {
                    flight,
                    source: segment::SegmentError::Phase { what: format!("only {} poses", poses.len()) },
                });
            }
            let opts = PhaseOptions {
                rep_rate_hz: *rep_rate_hz,
                gravity_m_s2: *g,
                guard_s: cfg.guard_s,
                min_frames: cfg.min_frames_per_segment,
            };
            let ph = segment::estimate_phase(poses, &opts).map_err(|source| IngestError::Phase { flight, source })?;
            let t = segment::pulse_grid(ph.t0_s, *rep_rate_hz, poses[0].t_s, poses[poses.len() - 1].t_s);
            let n = t.len();
            fs.phase = Some(ph);
            (t, vec![*energy_j; n], vec![ph.err_s * ph.err_s; n])
        }
    })
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let n = v.len();
    let (lo, mid, _) = v.select_nth_unstable_by(n / 2, f64::total_cmp);
    let mid = *mid;
    if n % 2 == 1 { mid } else { 0.5 * (lo.iter().copied().fold(f64::NEG_INFINITY, f64::max) + mid) }
}

/// Pooled per-axis residual variances (centre of mass m², rotation rad²) and their dof.
fn pooled<'a>(fits: impl Iterator<Item = &'a SegmentFit>) -> ((Vector3<f64>, Vector3<f64>), usize) {
    let (mut c, mut r, mut dof) = (Vector3::zeros(), Vector3::zeros(), 0usize);
    for f in fits {
        c += Vector3::new(f.com[0].rss, f.com[1].rss, f.com[2].rss);
        r += Vector3::new(f.att[0].rss, f.att[1].rss, f.att[2].rss);
        dof += f.n_frames.saturating_sub(2);
    }
    if dof == 0 {
        return ((Vector3::from_element(f64::NAN), Vector3::from_element(f64::NAN)), 0);
    }
    ((c / dof as f64, r / dof as f64), dof)
}

/// The log's pulses of each flight (indices in log order).
type LogIndex = BTreeMap<u32, Vec<usize>>;

fn log_index(laser: &LaserSource) -> LogIndex {
    let mut index = LogIndex::new();
    if let LaserSource::Log(log) = laser {
        for (i, p) in log.iter().enumerate() {
            index.entry(p.flight).or_default().push(i);
        }
    }
    index
}

/// The laser log's pulses of one flight, checked: finite times, strictly increasing, positive energies.
fn flight_pulses(flight: u32, log: &[LaserPulse], index: &LogIndex) -> Result<(Vec<f64>, Vec<f64>), IngestError> {
    let mut t = Vec::new();
    let mut e = Vec::new();
    for p in index.get(&flight).into_iter().flatten().map(|&i| &log[i]) {
        let pulse = t.len() + 1;
        let err = |what: String| IngestError::Laser { flight, pulse, what };
        if !p.t_s.is_finite() {
            return Err(err(format!("time t_s = {} is not finite", p.t_s)));
        }
        if !(p.energy_j.is_finite() && p.energy_j > 0.0) {
            return Err(err(format!("energy_J = {} is not a positive number", p.energy_j)));
        }
        if let Some(&last) = t.last()
            && p.t_s <= last
        {
            return Err(err(format!("time {} s does not come after the previous pulse at {last} s", p.t_s)));
        }
        t.push(p.t_s);
        e.push(p.energy_j);
    }
    Ok((t, e))
}

/// Triangulate every marker of every frame seen by ≥ 2 cameras; `solved`,
/// when given, gets each slot's (RMS reprojection residual px, cameras),
/// (NaN, 0) where no position was kept.
fn triangulate_grid(
    grid: &ImageGrid,
    rig: &Rig,
    cfg: &IngestConfig,
    summary: &mut Summary,
    reproj: &mut Vec<f64>,
    mut solved: Option<&mut Vec<(f64, u32)>>,
) -> Vec<Vector3<f64>> {
    let (nf, nm) = (grid.n_frames(), grid.n_markers);
    let mut lab = vec![Vector3::from_element(f64::NAN); nf * nm];
    if let Some(s) = solved.as_deref_mut() {
        *s = vec![(f64::NAN, 0); nf * nm];
    }
    let mut sights: Vec<Sight> = Vec::with_capacity(grid.n_cameras);
    // Each marker's last triangulated position seeds the next frame's weights.
    let mut seed = vec![Vector3::from_element(f64::NAN); nm];
    for i in 0..nf {
        for m in 0..nm {
            sights.clear();
            for (c, cam) in rig.cameras.iter().enumerate().take(grid.n_cameras) {
                let p = grid.get(i, m, c);
                if p[0].is_finite() && p[1].is_finite() {
                    sights.push(Sight { camera: cam, u_px: p[0], v_px: p[1] });
                }
            }
            match sights.len() {
                0 => {}
                1 => summary.single_camera_markers += 1,
                _ => match triangulate::triangulate_seeded(&sights, |_| 1.0, Some(&seed[m])).map(|(t, _)| t) {
                    Ok(t) => {
                        if cfg.max_reprojection_px.is_some_and(|mx| t.residual_px.is_nan() || t.residual_px > mx) {
                            summary.reprojection_outliers += 1;
                        } else {
                            reproj.push(t.residual_px);
                            lab[i * nm + m] = t.position_m;
                            seed[m] = t.position_m;
                            if let Some(s) = solved.as_deref_mut() {
                                s[i * nm + m] = (t.residual_px, t.n_cameras as u32);
                            }
                        }
                    }
                    Err(_) => summary.triangulation_failures += 1,
                },
            }
        }
    }
    lab
}

/// The finite marker positions of a flight's frames (`lab[i·n_markers + m]`),
/// with their (residual, cameras) from [`triangulate_grid`] for 2D tracks
/// (NaN and 0 for 3D tracks, `solved` = `None`).
fn kept_markers(
    flight: u32,
    frames: &[i64],
    times: &[f64],
    lab: &[Vector3<f64>],
    nm: usize,
    solved: Option<&[(f64, u32)]>,
) -> Vec<TriangulatedMarker> {
    let mut out = Vec::new();
    for (i, (&frame, &t_s)) in frames.iter().zip(times).enumerate() {
        for m in 0..nm {
            let p = lab[i * nm + m];
            if !p.iter().all(|v| v.is_finite()) {
                continue;
            }
            let (residual_px, n_cameras) = solved.map_or((f64::NAN, 0), |s| s[i * nm + m]);
            out.push(TriangulatedMarker {
                flight,
                frame,
                t_s,
                marker: m as u32,
                position_m: p.into(),
                residual_px,
                n_cameras,
            });
        }
    }
    out
}

#[allow(clippy::too_many_arguments)]
fn fit_poses(
    flight: u32,
    frames: &[i64],
    times: &[f64],
    lab: &[Vector3<f64>],
    template: &[Vector3<f64>],
    com_body: &Vector3<f64>,
    cfg: &IngestConfig,
    summary: &mut Summary,
    fs: &mut FlightSummary,
) -> Vec<Pose> {
    let nm = template.len();
    let first: Vec<Result<RigidFit, PoseError>> =
        (0..frames.len()).map(|i| rigid::kabsch(template, &lab[i * nm..(i + 1) * nm])).collect();
    let tol = cfg.marker_tolerance_m.unwrap_or_else(|| {
        let mut r: Vec<f64> = first.iter().filter_map(|f| f.as_ref().ok().map(|f| f.rms_m)).collect();
        (cfg.outlier_factor * median(&mut r)).max(1e-9)
    });
    fs.marker_tolerance_m = tol;
    let mut poses = Vec::with_capacity(frames.len());
    for (i, f) in first.into_iter().enumerate() {
        let obs = &lab[i * nm..(i + 1) * nm];
        let fit = match f {
            Ok(f) if f.max_deviation_m <= tol => Ok((f, Repairs::default())),
            Ok(_) => rigid::fit_robust(template, obs, tol).map(|r| (r.fit, r.repairs)),
            Err(e) => Err(e),
        };
        match fit {
            Ok((f, rep)) => {
                summary.outlier_markers += rep.outliers as usize;
                summary.label_swaps += usize::from(rep.swap.is_some());
                poses.push(Pose::from_fit(flight, frames[i], times[i], &f, com_body, rep));
            }
            Err(PoseError::TooFewMarkers { .. }) => summary.frames_too_few_markers += 1,
            Err(PoseError::Collinear) => summary.frames_collinear += 1,
            Err(_) => summary.frames_inconsistent += 1,
        }
    }
    poses
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The finite slots only, in (frame, marker) order, with the
    /// triangulation's residual and cameras (2D) or NaN and 0 (3D).
    #[test]
    fn kept_markers_are_the_finite_slots() {
        let nan = Vector3::from_element(f64::NAN);
        let lab = vec![Vector3::new(0.1, 0.2, 0.3), nan, Vector3::new(0.4, 0.5, 0.6), Vector3::new(0.7, 0.8, 0.9)];
        let solved = vec![(0.25, 2), (f64::NAN, 0), (0.5, 3), (0.75, 2)];
        let got = kept_markers(4, &[10, 11], &[1.0, 1.002], &lab, 2, Some(&solved));
        let key: Vec<(i64, f64, u32, [f64; 3], f64, u32)> =
            got.iter().map(|m| (m.frame, m.t_s, m.marker, m.position_m, m.residual_px, m.n_cameras)).collect();
        assert_eq!(
            key,
            [
                (10, 1.0, 0, [0.1, 0.2, 0.3], 0.25, 2),
                (11, 1.002, 0, [0.4, 0.5, 0.6], 0.5, 3),
                (11, 1.002, 1, [0.7, 0.8, 0.9], 0.75, 2)
            ]
        );
        assert!(got.iter().all(|m| m.flight == 4));
        let got = kept_markers(4, &[10, 11], &[1.0, 1.002], &lab, 2, None);
        assert_eq!(got.len(), 3);
        assert!(got.iter().all(|m| m.residual_px.is_nan() && m.n_cameras == 0));
    }
}
