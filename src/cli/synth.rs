//! `fitcoupling synth`: a synthetic experiment from a coefficient file.
//!
//! Flies seeded pulsed hover flights of the truth's coupling model and writes
//! what the experiment would record: `tracks.csv` (tidy 2D marker tracks),
//! `dlt.csv` (11 rows × one column per camera, no header), `laser.csv` (one
//! row per pulse), `craft.json`, `truth.json` (coefficients, scene,
//! launches and per-pulse truth) and, with `--beam-axis`, `lab.json`. See `docs/synthetic.md`.
//! `--format dltdv` writes the same experiment as a campaign folder of DLTdv
//! trials instead (`docs/formats.md`, "Campaign folder"): `flightNN/` with
//! `flightNNxypts.csv` and `flightNNoffsets.csv` per flight, the points
//! named pt1…ptN (craft.json's `points` map them to the markers),
//! `synthDLTcoefs.csv`, and `laser.csv` naming the folders.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};

use fitcoupling::camera::Rig;
use fitcoupling::io::dltdv::{DltNotation, write_dlt_with};
use fitcoupling::io::ensure_not_input;
use fitcoupling::io::json::{read_coefficients, write_json};
use fitcoupling::io::lab_json::write_lab_beam;
use fitcoupling::io::laser::{laser_table, laser_table_labelled};
use fitcoupling::io::lens_profiles::write_cameras;
use fitcoupling::io::table_file::write_table;
use fitcoupling::io::tidy_tracks::image_tracks_table;
use fitcoupling::io::trials::write_trial;
use fitcoupling::sim::synth::{SynthConfig, SynthError, SynthExperiment, generate, lens_profiles, precision_estimate};
use fitcoupling::stability::{Analysis, Drive, PlaneSlopes, UncertaintyOptions, uncertainty};

/// The layout `synth` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SynthFormat {
    /// tracks.csv (tidy 2D tracks), dlt.csv, laser.csv.
    Tidy,
    /// A campaign folder of DLTdv trials: flightNN/flightNNxypts.csv, synthDLTcoefs.csv, laser.csv.
    Dltdv,
}

/// Generate a synthetic stereo-camera experiment (tracks, DLT, laser log, craft, truth).
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Truth coefficient file (fitcoupling-coefficients/1) with craft, laser,
    /// plane and axial sections.
    pub truth: PathBuf,
    /// Number of flights.
    #[arg(long, default_value_t = 30)]
    pub flights: u32,
    /// Seed of every random draw (launches, pulse energies, noise, drops).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder (created if missing).
    #[arg(long)]
    pub out_dir: PathBuf,
    /// Layout of the tracks: tidy, or dltdv (a campaign folder of DLTdv trials that the main job reads).
    #[arg(long, value_enum, default_value_t = SynthFormat::Tidy)]
    pub format: SynthFormat,
    /// Camera frame rate, Hz.
    #[arg(long, default_value_t = 500.0)]
    pub fps: f64,
    /// Gaussian pixel noise (1σ on u and v), px.
    #[arg(long, default_value_t = 0.3)]
    pub pixel_noise_px: f64,
    /// Probability that a camera drops a frame.
    #[arg(long, default_value_t = 0.01)]
    pub drop_prob: f64,
    /// Exposure offset of camera 2 relative to the frame clock (sub-frame), s.
    #[arg(long, default_value_t = 2.0e-4, allow_hyphen_values = true)]
    pub time_offset_s: f64,
    /// Distance of the cameras from the look-at point, m.
    #[arg(long, default_value_t = 1.0)]
    pub camera_distance_m: f64,
    /// Elevation of the cameras above the horizontal, rad.
    #[arg(long, default_value_t = 15.0_f64.to_radians(), allow_hyphen_values = true)]
    pub camera_elevation_rad: f64,
    /// Focal length, px.
    #[arg(long, default_value_t = 5000.0)]
    pub focal_px: f64,
    /// A marker is seen when cos(outward normal, direction to the camera) exceeds this.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub visibility_cos_min: f64,
    /// Render with radial lens distortion k1 (every camera, about the image
    /// centre, f = --focal-px) and write its profile to cameras.json.
    #[arg(long, allow_hyphen_values = true)]
    pub lens_k1: Option<f64>,
    /// The point the cameras look at, x,y,z, m (default 0,0,0.065: the hover).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub look_at_m: Option<Vec<f64>>,
    /// Height of the centre of mass at the pulses of the hover, m.
    #[arg(long, default_value_t = 0.06)]
    pub hover_z_m: f64,
    /// 1σ of the launch offsets x, y, m.
    #[arg(long, default_value_t = 2.0e-3)]
    pub launch_sigma_offset_m: f64,
    /// 1σ of the launch tilts θx, θy, rad.
    #[arg(long, default_value_t = 0.01)]
    pub launch_sigma_tilt_rad: f64,
    /// 1σ of the horizontal launch angular velocity components, rad/s.
    #[arg(long, default_value_t = 0.0)]
    pub launch_sigma_rate_rad_per_s: f64,
    /// Recording before the first pulse, s.
    #[arg(long, default_value_t = 0.04)]
    pub lead_in_s: f64,
    /// Duration limit of a flight, s.
    #[arg(long, default_value_t = 2.0)]
    pub duration_s: f64,
    /// Drop-off radius of the offset from the beam axis, m.
    #[arg(long, default_value_t = 0.03)]
    pub beam_radius_m: f64,
    /// Relative 1σ jitter of the pulse energies.
    #[arg(long, default_value_t = 0.03)]
    pub energy_jitter: f64,
    /// Pulse-to-pulse impulse scatter: 1σ noise on each pulse's Δp/E of this
    /// fraction of the hover coupling m·g/P per lab component, and on ΔL/E of
    /// that times --impulse-scatter-lever-m (docs/synthetic.md).
    #[arg(long, default_value_t = 0.0)]
    pub impulse_scatter: f64,
    /// Lever arm of the angular part of the impulse scatter, m.
    #[arg(long, default_value_t = 0.01)]
    pub impulse_scatter_lever_m: f64,
    /// Drop off when c_m_z·P stays below the weight this long, s (default: off).
    #[arg(long)]
    pub low_thrust_time_s: Option<f64>,
    /// Tilt of the calibration frame: tilt_x[,tilt_y], rad (the true up ∝ (tan tilt_x, tan tilt_y, 1)
    /// in the frame of the cameras and the DLT; default level).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub lab_tilt_rad: Option<Vec<f64>>,
    /// The beam axis px,py,pz,dx,dy,dz in the calibration frame (m; direction normalised);
    /// default: through the origin along the true up. Written to lab.json.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub beam_axis: Option<Vec<f64>>,
    /// Print nothing but errors.
    #[arg(long)]
    pub quiet: bool,
    /// Print the per-flight summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Also print the expected precision of the plane-model slopes and of δ
    /// from the scene geometry and pixel noise (fixture sizing).
    #[arg(long)]
    pub precision: bool,
}

impl Args {
    fn config(&self) -> anyhow::Result<SynthConfig> {
        let mut c = SynthConfig { flights: self.flights, seed: self.seed, ..Default::default() };
        let s = &mut c.scene;
        s.fps_hz = self.fps;
        s.pixel_noise_px = self.pixel_noise_px;
        s.drop_prob = self.drop_prob;
        s.time_offsets_s = vec![0.0, self.time_offset_s];
        s.camera_distance_m = self.camera_distance_m;
        s.camera_elevation_rad = self.camera_elevation_rad;
        s.focal_px = self.focal_px;
        s.visibility_cos_min = self.visibility_cos_min;
        s.lens_k1 = self.lens_k1;
        if let Some(v) = &self.look_at_m {
            s.look_at_m = <[f64; 3]>::try_from(v.as_slice()).map_err(|_| {
                anyhow::anyhow!("--look-at-m: expected three comma-separated numbers, found {}", v.len())
            })?;
        }
        let l = &mut c.launch;
        l.hover_z_m = self.hover_z_m;
        l.sigma_offset_m = self.launch_sigma_offset_m;
        l.sigma_tilt_rad = self.launch_sigma_tilt_rad;
        l.sigma_rate_rad_per_s = self.launch_sigma_rate_rad_per_s;
        l.lead_in_s = self.lead_in_s;
        let f = &mut c.flight;
        f.duration_s = self.duration_s;
        f.beam_radius_m = self.beam_radius_m;
        f.energy_jitter_rel = self.energy_jitter;
        f.low_thrust_time_s = self.low_thrust_time_s;
        f.impulse_scatter_rel = self.impulse_scatter;
        f.impulse_scatter_lever_m = self.impulse_scatter_lever_m;
        match self.lab_tilt_rad.as_deref() {
            None => {}
            Some([x]) => c.lab.tilt_rad = [*x, 0.0],
            Some([x, y]) => c.lab.tilt_rad = [*x, *y],
            Some(v) => bail!("--lab-tilt-rad: expected tilt_x or tilt_x,tilt_y, found {} numbers", v.len()),
        }
        match self.beam_axis.as_deref() {
            None => {}
            Some([px, py, pz, dx, dy, dz]) => {
                let d = nalgebra::Vector3::new(*dx, *dy, *dz);
                c.lab.beam_point_m = Some([*px, *py, *pz]);
                c.lab.beam_direction = Some((d / d.norm()).into());
            }
            Some(v) => bail!("--beam-axis: expected px,py,pz,dx,dy,dz, found {} numbers", v.len()),
        }
        self.check_offset()?;
        c.validate().map_err(|e| match e {
            SynthError::Invalid { field, expected, found } => {
                anyhow::anyhow!("{}: expected {expected}, found {found}", flag_of(&field))
            }
            e => e.into(),
        })?;
        Ok(c)
    }

    /// `--time-offset-s` against the frame of `--fps`: the limit comes from
    /// another flag, so the message names both.
    fn check_offset(&self) -> anyhow::Result<()> {
        let frame_s = 1.0 / self.fps;
        let below = self.time_offset_s.abs().partial_cmp(&frame_s) == Some(std::cmp::Ordering::Less);
        if self.fps.is_finite() && self.fps > 0.0 && !below {
            bail!(
                "--time-offset-s {} s: expected an exposure offset of camera 2 below one frame, \
                 1/fps = {frame_s:e} s at --fps {}: give a smaller --time-offset-s (e.g. 0) or a lower --fps",
                self.time_offset_s,
                self.fps
            );
        }
        Ok(())
    }
}

/// The flag that sets a field of [`SynthConfig`] (`scene.`, `launch.`,
/// `flight.`, `lab.` fields and their `[i]` components).
fn flag_of(field: &str) -> String {
    let name = field.rsplit('.').next().unwrap_or(field);
    let name = name.split('[').next().unwrap_or(name);
    let flag = match name {
        "fps_hz" => "fps",
        "time_offsets_s" => "time-offset-s",
        "drop_prob" => "drop-prob",
        "hover_z_m" => "hover-z-m",
        "sigma_offset_m" => "launch-sigma-offset-m",
        "sigma_tilt_rad" => "launch-sigma-tilt-rad",
        "sigma_rate_rad_per_s" => "launch-sigma-rate-rad-per-s",
        "energy_jitter_rel" => "energy-jitter",
        "impulse_scatter_rel" => "impulse-scatter",
        "tilt_rad" => "lab-tilt-rad",
        "beam_point_m" | "beam_direction" => "beam-axis",
        other => return format!("--{}", other.replace('_', "-")),
    };
    format!("--{flag}")
}

/// The folder name of flight `f` of `n`: `flight01`, zero-padded to the digits of `n` (at least two).
fn trial_label(f: u32, n: u32) -> String {
    let width = n.to_string().len().max(2);
    format!("flight{f:0width$}")
}

/// The experiment as a campaign folder of DLTdv trials.
fn write_trials(e: &SynthExperiment, dir: &Path, out: &dyn Fn(&str) -> anyhow::Result<PathBuf>) -> anyhow::Result<()> {
    let mut craft = e.truth.craft.clone();
    let points: Vec<(String, String)> =
        craft.markers_m.keys().enumerate().map(|(i, m)| (format!("pt{}", i + 1), m.clone())).collect();
    craft.points = points.iter().cloned().collect();
    write_json(&out("craft.json")?, &craft)?;
    write_dlt_with(&out("synthDLTcoefs.csv")?, &Rig::new(e.dlts.clone()), DltNotation::Exponent)?;
    let n = e.truth.flights.iter().map(|f| f.flight).max().unwrap_or(1);
    write_table(&out("laser.csv")?, &laser_table_labelled(&e.laser, |f| trial_label(f, n))?)?;
    for f in &e.truth.flights {
        let obs: Vec<_> = e.tracks.iter().filter(|o| o.flight == f.flight).cloned().collect();
        write_trial(dir, &trial_label(f.flight, n), &obs, &points, e.dlts.len())?;
    }
    Ok(())
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let truth = read_coefficients(&args.truth)?;
    let config = args.config()?;
    let exp = generate(&truth, &config).with_context(|| format!("{}", args.truth.display()))?;
    let dir = &args.out_dir;
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create the output folder", dir.display()))?;
    let out = |name: &str| -> anyhow::Result<PathBuf> {
        let p = dir.join(name);
        ensure_not_input(&p, &[args.truth.as_path()])?;
        Ok(p)
    };
    if exp.tracks.is_empty() {
        bail!("no marker was visible in any frame; check the scene parameters");
    }
    match args.format {
        SynthFormat::Tidy => {
            write_table(&out("tracks.csv")?, &image_tracks_table(&exp.tracks)?)?;
            write_dlt_with(&out("dlt.csv")?, &Rig::new(exp.dlts.clone()), DltNotation::Exponent)?;
            write_table(&out("laser.csv")?, &laser_table(&exp.laser)?)?;
            write_json(&out("craft.json")?, &exp.truth.craft)?;
        }
        SynthFormat::Dltdv => write_trials(&exp, dir, &out)?,
    }
    write_json(&out("truth.json")?, &exp.truth)?;
    if let Some(lens) = lens_profiles(&config.scene) {
        write_cameras(&out("cameras.json")?, &lens)?;
    }
    // The beam axis, as the experimenter would give it (gravity is left to the estimate).
    if let (Some(p), Some(d)) = (config.lab.beam_point_m, config.lab.beam_direction) {
        write_lab_beam(&out("lab.json")?, p, d)?;
    }
    if args.json {
        let flights: Vec<serde_json::Value> = exp
            .truth
            .flights
            .iter()
            .map(|f| {
                serde_json::json!({
                    "flight": f.flight, "duration_s": f.duration_s, "n_pulses": f.n_pulses,
                    "end_reason": f.end_reason, "launch_offset_m": [f.launch.position_m[0], f.launch.position_m[1]],
                    "launch_tilt_rad": [f.launch.theta_x_rad, f.launch.theta_y_rad],
                })
            })
            .collect();
        println!("{}", serde_json::to_string_pretty(&serde_json::json!({ "flights": flights }))?);
    } else if !args.quiet {
        print_summary(&exp, dir);
        if args.precision {
            print_precision(&exp)?;
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn print_summary(exp: &SynthExperiment, dir: &Path) {
    let f = &exp.truth.flights;
    let d: Vec<f64> = f.iter().map(|x| x.duration_s).collect();
    let n_pulses: u64 = f.iter().map(|x| x.n_pulses).sum();
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    let min = d.iter().copied().fold(f64::INFINITY, f64::min);
    let max = d.iter().copied().fold(0.0, f64::max);
    println!("synth: {} flights, {} pulses, {} observations → {}", f.len(), n_pulses, exp.tracks.len(), dir.display());
    println!("flight durations: mean {mean:.3} s, min {min:.3} s, max {max:.3} s");
    let mut reasons: std::collections::BTreeMap<&str, usize> = Default::default();
    for x in f {
        *reasons.entry(x.end_reason.as_str()).or_default() += 1;
    }
    let r: Vec<String> = reasons.iter().map(|(k, v)| format!("{k}: {v}")).collect();
    println!("drop-off: {}", r.join(", "));
}

fn print_precision(exp: &SynthExperiment) -> anyhow::Result<()> {
    let est = precision_estimate(&exp.truth, &exp.dlts)?;
    let c = &exp.truth.coefficients;
    let craft = c.require_craft("the precision estimate")?;
    let laser = c.require_laser("the precision estimate")?;
    let ms = c.require_plane_field("c_m_s", "the precision estimate")?;
    let ls = c.require_plane_field("c_L_s", "the precision estimate")?;
    let slopes =
        PlaneSlopes { b_theta_m: ms.b("b_theta"), b_s_m: ms.b("b_s"), b_theta_l: ls.b("b_theta"), b_s_l: ls.b("b_s") };
    let drive =
        Drive { mass_kg: craft.mass_kg, inertia_kg_m2: craft.inertia_transverse_kg_m2, power_w: laser.power_w() };
    let truth = Analysis::new(&slopes, &drive);
    let u = uncertainty::propagate(&slopes, est.slope_covariance, &drive, &UncertaintyOptions::default());
    println!(
        "expected precision ({} pulses; per pulse σ(c_m_s) = {:.3e} N·s/J, σ(c_L_s) = {:.3e} N·m·s/J; rms θ = {:.4} rad, rms r_s = {:.2e} m):",
        est.n_pulses, est.sigma_c_m_s, est.sigma_c_L_s, est.rms_theta_rad, est.rms_r_s_m
    );
    for (name, v, se) in [
        ("b_theta c_m_s", slopes.b_theta_m, est.slope_stderr[0]),
        ("b_s     c_m_s", slopes.b_s_m, est.slope_stderr[1]),
        ("b_theta c_L_s", slopes.b_theta_l, est.slope_stderr[2]),
        ("b_s     c_L_s", slopes.b_s_l, est.slope_stderr[3]),
    ] {
        println!("  {name}: truth {v:+.4e}, σ {se:.3e} ({:.1}%)", 100.0 * se / v.abs());
    }
    println!(
        "  δ: truth {:+.3e} J⁻²s⁻², σ {:.3e} (delta method), MC std {:.3e}; verdict {}; P(beam-riding) = {:.3}, P(unstable-oscillatory) = {:.3}",
        truth.delta, u.delta.stderr, u.delta.mc_std, truth.verdict, u.p_beam_riding, u.p_unstable_oscillatory
    );
    println!("  ε: truth {:+.3e} J⁻¹s⁻¹, σ {:.3e} (delta method)", truth.epsilon, u.epsilon.stderr);
    Ok(())
}
