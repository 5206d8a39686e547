//! `fitcoupling map`: launch maps of flight duration, maximum altitude and
//! drop-off reason over (r0, θ0) (paper §3.B.3, Fig. 6), parallel, seeded,
//! shardable.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use super::args::{AxialInertia, BeamRadius, parse_range};
use fitcoupling::coupling::AltitudeFactor;
use fitcoupling::io::table_file::write_table;
use fitcoupling::plot::{HeatMap, write_heatmap};
use fitcoupling::sim::PulsedSim;
use fitcoupling::sim::studies::DropLimits;
use fitcoupling::sim::studies::map::{
    Axis, Cell, CellResult, Grid, GridShape, MapRow, Shard, ShardOf, SweepOptions, map_summary, sweep_chunks,
    to_shard_table, to_table,
};
use fitcoupling::sim::studies::pulsed::{PulsedMap, PulsedMapOptions};
use fitcoupling::sim::studies::quasi::QuasiLinear;
use fitcoupling::stability::FlightMatrix;

/// Cells per task of the sweep: whole rounds of the simulator's interleaved
/// flights, and small enough for an even load over the threads.
const MAP_CHUNK: usize = 64;

/// Launch map (Fig. 6): for each launch offset r0 and inclination θ0, the
/// flight duration, maximum altitude and drop-off reason; the butterfly
/// effect as the fraction of neighbouring cells whose durations differ by
/// more than 50%, compared with the quasi-continuous map of the same grid.
///
/// Cells are seeded from --seed and their index, and written in index order,
/// so any --threads and any set of --shard i/n runs (merged with `fitcoupling
/// merge`) give the same file.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Coefficient file (fitcoupling-coefficients/1).
    pub coeffs: PathBuf,
    /// Launch offsets r0, m: A:B:N (linear).
    #[arg(long = "r0-m", alias = "r0", default_value = "-0.002:0.002:41", allow_hyphen_values = true)]
    pub r0: String,
    /// Launch inclinations θ0, rad: A:B:N (linear).
    #[arg(long = "theta0-rad", alias = "theta0", default_value = "-0.02:0.02:41", allow_hyphen_values = true)]
    pub theta0: String,
    /// Mean laser power, W (Fig. 6: 5 kW).
    #[arg(long, alias = "power-W", default_value_t = 5000.0)]
    pub power_w: f64,
    /// Pulse energy, J (Fig. 6: 100 J, i.e. 50 Hz at 5 kW).
    #[arg(long, alias = "energy-J", default_value_t = 100.0)]
    pub energy_j: f64,
    /// Simulated time per launch, s.
    #[arg(long, default_value_t = 5.0)]
    pub duration_s: f64,
    /// Flight model per cell.
    #[arg(long, value_enum, default_value_t = Model::Pulsed)]
    pub model: Model,
    /// Axial spin rate at launch, rpm (pulsed model).
    #[arg(long, default_value_t = 0.0)]
    pub spin_rpm: f64,
    #[command(flatten)]
    pub inertia: AxialInertia,
    /// Relative 1σ pulse-energy jitter, seeded per cell (pulsed model).
    #[arg(long = "energy-jitter", alias = "jitter", default_value_t = 0.0)]
    pub jitter: f64,
    /// Launch altitude, m (Fig. 6: lift-off from the ground).
    #[arg(long, default_value_t = 0.0)]
    pub z0_m: f64,
    /// Out-of-plane launch offset y0, m (pulsed model): every launch starts at
    /// (r0, y0, z0), the beam axis moved to y = −y0. An exactly planar launch
    /// (y0 = 0, θy = 0) never excites the out-of-plane motion; a tiny y0
    /// seeds it (docs/sweeps.md, "What makes a butterfly").
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub y0_m: f64,
    /// Altitude dependence of c_m_z (pulsed model): Rayleigh range z_R, m, of
    /// f(z) = 1/(1+((z−z_f)/z_R)²), a Gaussian beam focused at --z-focus-m.
    /// Replaces the file's `axial.c_m_z` z_focus/sigma_z (docs/formats.md).
    #[arg(long)]
    pub z_rayleigh_m: Option<f64>,
    /// Focus altitude z_f of f(z), m (with --z-rayleigh-m; default 0, a beam
    /// that diverges from the ground up).
    #[arg(long, requires = "z_rayleigh_m", allow_hyphen_values = true)]
    pub z_focus_m: Option<f64>,
    #[command(flatten)]
    pub radius: BeamRadius,
    /// Drop-off inclination in the quasi mode, rad.
    #[arg(long, default_value_t = fitcoupling::sim::studies::DEFAULT_THETA_MAX_RAD)]
    pub theta_max_rad: f64,
    /// Run only shard i of n (0 ≤ i < n), for job arrays; merge with `fitcoupling merge`.
    #[arg(long)]
    pub shard: Option<String>,
    /// Map seed (per-cell seeds derive from it and the cell index).
    #[arg(long, default_value_t = 20_111)]
    pub seed: u64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar (it is also hidden when stderr is not a terminal).
    #[arg(long)]
    pub quiet: bool,
    /// Skip the quasi-continuous comparison map.
    #[arg(long)]
    pub no_quasi: bool,
    /// Data out (Parquet or CSV by extension).
    #[arg(long, default_value = "map.parquet")]
    pub out: PathBuf,
    /// Heat map out (PNG, or SVG by extension); not drawn for a single shard.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The per-cell flight model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Model {
    /// The pulsed 3D rigid-body simulator (paper §3.B.3).
    Pulsed,
    /// Quasi-continuous linear model (Eq. 4) with the drop-off limits.
    Quasi,
}

pub(crate) fn parse_shard(s: &str) -> anyhow::Result<Shard> {
    let (i, n) = s.split_once('/').with_context(|| format!("--shard {s:?}: expected i/n, e.g. 0/8"))?;
    let i: usize = i.trim().parse().with_context(|| format!("--shard {s:?}: i is not a non-negative integer"))?;
    let n: usize = n.trim().parse().with_context(|| format!("--shard {s:?}: n is not a positive integer"))?;
    Ok(Shard::new(i, n)?)
}

fn progress_bar(n: u64, quiet: bool) -> ProgressBar {
    let target = if quiet || !std::io::stderr().is_terminal() {
        ProgressDrawTarget::hidden()
    } else {
        ProgressDrawTarget::stderr()
    };
    let pb = ProgressBar::with_draw_target(Some(n), target);
    if let Ok(style) = ProgressStyle::default_bar().template("{elapsed_precise} [{bar:40}] {pos}/{len} cells ({eta})") {
        pb.set_style(style);
    }
    pb
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let mut setup = a.inertia.load_setup(&a.coeffs)?;
    if let Some(z_rayleigh_m) = a.z_rayleigh_m {
        let z_focus_m = a.z_focus_m.unwrap_or(0.0);
        anyhow::ensure!(
            z_rayleigh_m.is_finite() && z_rayleigh_m > 0.0,
            "--z-rayleigh-m: expected a finite positive Rayleigh range, found {z_rayleigh_m}"
        );
        anyhow::ensure!(z_focus_m.is_finite(), "--z-focus-m: expected a finite altitude, found {z_focus_m}");
        if let Some(ax) = setup.model.axial.as_mut() {
            ax.altitude = Some(AltitudeFactor { z_focus_m, z_rayleigh_m });
        }
    }
    anyhow::ensure!(
        a.jitter.is_finite() && a.jitter >= 0.0,
        "--energy-jitter: expected a finite non-negative number, found {}",
        a.jitter
    );
    let (r_a, r_b, r_n) = parse_range("r0-m", &a.r0)?;
    let (t_a, t_b, t_n) = parse_range("theta0-rad", &a.theta0)?;
    let grid = Grid { r0_m: Axis::new(r_a, r_b, r_n)?, theta0_rad: Axis::new(t_a, t_b, t_n)? };
    for (name, v) in [
        ("power-w", a.power_w),
        ("energy-j", a.energy_j),
        ("duration-s", a.duration_s),
        ("beam-radius-m", a.radius.beam_radius_m),
        ("theta-max-rad", a.theta_max_rad),
    ] {
        anyhow::ensure!(v.is_finite() && v > 0.0, "--{name}: expected a finite positive number, found {v}");
    }
    let shard = match &a.shard {
        Some(s) => parse_shard(s)?,
        None => Shard::ALL,
    };
    fitcoupling::io::ensure_not_input(&a.out, &[&a.coeffs])?;
    let limits = DropLimits { r_max_m: a.radius.beam_radius_m, theta_max_rad: a.theta_max_rad };
    let rep_rate_hz = a.power_w / a.energy_j;
    let m = FlightMatrix::new(&setup.slopes, setup.drive.mass_kg, setup.drive.inertia_kg_m2);
    let quasi = QuasiLinear::new(&m, a.power_w, limits, a.duration_s);
    let with_quasi = !a.no_quasi;
    let pulsed = match a.model {
        Model::Pulsed => Some(PulsedMap::new(
            &setup,
            &PulsedMapOptions {
                power_w: a.power_w,
                energy_j: a.energy_j,
                duration_s: a.duration_s,
                beam_radius_m: a.radius.beam_radius_m,
                jitter_rel: a.jitter,
                z0_m: a.z0_m,
                spin_rpm: a.spin_rpm,
                ..PulsedMapOptions::fig6()
            },
        )?),
        Model::Quasi => None,
    };
    anyhow::ensure!(a.y0_m.is_finite(), "--y0-m: expected a finite offset, found {}", a.y0_m);
    let pulsed = match pulsed {
        Some(mut pm) if a.y0_m != 0.0 => {
            let mut cfg = pm.sim.config().clone();
            cfg.beam_xy_m = [0.0, -a.y0_m];
            pm.sim = PulsedSim::new(&setup.model, &cfg)?;
            Some(pm)
        }
        other => other,
    };

    // The quasi-continuous drop-off, from a precomputed scan when a quasi map is drawn.
    let scan = (with_quasi || pulsed.is_none()).then(|| quasi.scan());
    let quasi_drop = |c: &Cell| match &scan {
        Some(s) => s.drop(c.r0_m, c.theta0_rad),
        None => quasi.drop(c.r0_m, c.theta0_rad),
    };
    let n_shard = shard.range(grid.n_cells()).len() as u64;
    let pb = progress_bar(n_shard, a.quiet);
    let opts = SweepOptions { seed: a.seed, threads: a.threads, shard };
    let rows = sweep_chunks(&grid, &opts, &|d| pb.set_position(d), MAP_CHUNK, |cells| match &pulsed {
        Some(pm) => {
            let mut rs = pm.cells(cells)?;
            if with_quasi {
                for (r, c) in rs.iter_mut().zip(cells) {
                    r.quasi_duration_s = quasi_drop(c).t_s;
                }
            }
            Ok(rs)
        }
        None => Ok(cells
            .iter()
            .map(|c| {
                let d = quasi_drop(c);
                CellResult {
                    duration_s: d.t_s,
                    max_altitude_m: f64::NAN,
                    pulses: (d.t_s * rep_rate_hz).floor() as u32,
                    reason: d.reason,
                    quasi_duration_s: if with_quasi { d.t_s } else { f64::NAN },
                }
            })
            .collect()),
    })?;
    pb.finish_and_clear();
    let table = match a.shard {
        Some(_) => to_shard_table(&rows, ShardOf { shard, shape: GridShape { n_r0: r_n, n_theta0: t_n } }),
        None => to_table(&rows),
    };
    write_table(&a.out, &table)?;

    if shard != Shard::ALL {
        println!(
            "shard {}/{}: cells {:?} of {} written to {}",
            shard.index,
            shard.count,
            shard.range(grid.n_cells()),
            grid.n_cells(),
            a.out.display()
        );
        return Ok(ExitCode::SUCCESS);
    }
    let shape = GridShape { n_r0: grid.r0_m.n, n_theta0: grid.theta0_rad.n };
    finish(&rows, shape, a.plot.as_deref(), &a.out, a.json)
}

/// Summarise a complete map, draw it, print the summary.
pub(crate) fn finish(
    rows: &[MapRow],
    shape: GridShape,
    plot: Option<&Path>,
    out: &Path,
    json: bool,
) -> anyhow::Result<ExitCode> {
    let s = map_summary(rows, shape);
    if let Some(p) = plot {
        write_heatmap(p, &heatmaps(rows, shape))?;
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&s)?);
    } else {
        let f = |v: Option<f64>| v.map_or("—".to_string(), |x| format!("{x:.4}"));
        println!("Launch map {}×{} (r0 × θ0), {} cells", s.n_r0, s.n_theta0, s.cells);
        println!("  duration: mean {:.3} s, max {:.3} s", s.mean_duration_s, s.max_duration_s);
        println!(
            "  neighbours differing by > 50% in duration: {} (quasi-continuous: {})",
            f(s.butterfly_fraction),
            f(s.quasi_butterfly_fraction)
        );
        for (r, n) in &s.reasons {
            println!("  drop-off {r}: {n} cells");
        }
        match plot {
            Some(p) => println!("wrote {} and {}", out.display(), p.display()),
            None => println!("wrote {}", out.display()),
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn heatmaps(rows: &[MapRow], shape: GridShape) -> Vec<HeatMap> {
    let x: Vec<f64> = rows[..shape.n_r0].iter().map(|r| r.cell.r0_m * 1e3).collect();
    let y: Vec<f64> = rows.iter().step_by(shape.n_r0).map(|r| r.cell.theta0_rad.to_degrees()).collect();
    let map = |title: &str, bar: &str, v: Vec<f64>| HeatMap {
        title: title.into(),
        x_label: "initial offset r0 / mm".into(),
        y_label: "initial inclination θ0 / deg".into(),
        colorbar_label: bar.into(),
        x: x.clone(),
        y: y.clone(),
        values: v,
        range: None,
    };
    let mut out = vec![map("(a) flight duration", "t / s", rows.iter().map(|r| r.result.duration_s).collect())];
    if rows.iter().any(|r| r.result.max_altitude_m.is_finite()) {
        out.push(map("(b) maximum altitude", "z_max / m", rows.iter().map(|r| r.result.max_altitude_m).collect()));
    }
    if rows.iter().any(|r| r.result.quasi_duration_s.is_finite())
        && rows.iter().any(|r| r.result.quasi_duration_s.to_bits() != r.result.duration_s.to_bits())
    {
        out.push(map(
            "(c) quasi-continuous duration",
            "t / s",
            rows.iter().map(|r| r.result.quasi_duration_s).collect(),
        ));
    }
    out
}
