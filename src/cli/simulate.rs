//! `fitcoupling simulate`: trajectories from one or more launch conditions,
//! with phase portraits θ(r) (Figs. 1/2) and time courses (Fig. 3).

use std::path::PathBuf;
use std::process::ExitCode;

use super::args::{AxialInertia, BeamRadius, StudyFlight, parse_list};

use fitcoupling::io::table_file::write_table;
use fitcoupling::plot::{Chart, Figure, Mark, color, write_figure, xy};
use fitcoupling::sim::studies::pulsed::{PulsedMap, PulsedMapOptions};
use fitcoupling::sim::{FixedBeam, QuasiOptions, QuasiParams, QuasiTrajectory, solve_linear, solve_nonlinear};
use fitcoupling::table::{ColumnData, Table};

/// Simulate flights in the plane of inclination and plot them.
///
/// Several launch conditions go in one run: --r0-m and --theta0-rad take
/// comma-separated lists (or ranges A:B:N), paired element by element (a
/// single value is repeated). The quasi mode is the exact closed form of Eq. 4 (zero initial
/// rates); each trajectory stops at drop-off (|r| > --beam-radius-m or
/// |θ| > --theta-max-rad).
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Coefficient file (fitcoupling-coefficients/1).
    pub coeffs: PathBuf,
    /// Flight model.
    #[arg(long, value_enum, default_value_t = Mode::Quasi)]
    pub mode: Mode,
    /// Launch offsets r0, m (comma-separated, or a range A:B:N).
    #[arg(long = "r0-m", alias = "r0", default_value = "0.001", allow_hyphen_values = true)]
    pub r0: String,
    /// Launch inclinations θ0, rad (comma-separated, or a range A:B:N).
    #[arg(long = "theta0-rad", alias = "theta0", default_value = "0", allow_hyphen_values = true)]
    pub theta0: String,
    /// Simulated time, s.
    #[arg(long = "duration-s", alias = "duration", default_value_t = 3.0)]
    pub duration: f64,
    /// Output sample step, s.
    #[arg(long, default_value_t = 0.002)]
    pub dt_s: f64,
    /// Mean laser power, W (default: the file's E_L·f).
    #[arg(long, alias = "power-W")]
    pub power_w: Option<f64>,
    #[command(flatten)]
    pub radius: BeamRadius,
    /// Axial spin rate at launch, rpm (pulsed mode).
    #[arg(long, default_value_t = 0.0)]
    pub spin_rpm: f64,
    #[command(flatten)]
    pub inertia: AxialInertia,
    /// Launch altitude, m (pulsed mode; the hover experiment's 6 cm).
    #[arg(long, default_value_t = 0.06)]
    pub z0_m: f64,
    /// Pulsed mode: drop off as low-thrust when c_m_z·P stays below the weight m·g this
    /// long, s. Default: off, as in the hover studies: a hover craft's thrust equals its
    /// weight only on the beam axis, so off axis it is "below the weight" while it still
    /// climbs; a flight that loses its thrust ends on the ground. (The launch map, Fig. 6,
    /// uses 0.1 s.)
    #[arg(long)]
    pub low_thrust_time_s: Option<f64>,
    /// Drop-off inclination, rad.
    #[arg(long, default_value_t = fitcoupling::sim::studies::DEFAULT_THETA_MAX_RAD)]
    pub theta_max_rad: f64,
    /// Trajectory out (CSV or Parquet by extension).
    #[arg(long, default_value = "traj.csv")]
    pub out: PathBuf,
    /// Figure out (SVG, or PNG for .png).
    #[arg(long, default_value = "traj.svg")]
    pub plot: PathBuf,
}

/// Flight model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// Quasi-continuous, linear closed form of Eq. 4.
    Quasi,
    /// Quasi-continuous, Eq. 3 with the full Lorentz fields (adaptive RK45).
    QuasiNonlinear,
    /// The pulsed 3D rigid-body simulator (laser from the file, launched at
    /// rest at --z0-m), in the x–z plane: r = x, θ = θx.
    Pulsed,
}

/// What the hover studies (spin, beam) check before they run: the paired
/// launches from `--r0`/`--theta0`, a positive duration and beam radius, and
/// outputs that are not the coefficient file; returns the hover options of
/// the file's craft (with that radius and duration) and the launches.
pub(crate) fn hover_study_setup(
    setup: &fitcoupling::sim::studies::StudySetup,
    l: &HoverStudyArgs<'_>,
) -> anyhow::Result<(fitcoupling::sim::studies::pulsed::PulsedMapOptions, Vec<(f64, f64)>)> {
    let launches = pair(&parse_list("r0-m", l.r0)?, &parse_list("theta0-rad", l.theta0)?)?;
    let (duration_s, beam_radius_m) = (l.flight.duration_s, l.flight.radius.beam_radius_m);
    for (name, v) in [("duration-s", duration_s), ("beam-radius-m", beam_radius_m)] {
        anyhow::ensure!(v.is_finite() && v > 0.0, "--{name}: expected a finite positive number, found {v}");
    }
    for out in [l.out, l.plot] {
        fitcoupling::io::ensure_not_input(out, &[l.coeffs])?;
    }
    let base = fitcoupling::sim::studies::pulsed::PulsedMapOptions {
        beam_radius_m,
        ..fitcoupling::sim::studies::pulsed::PulsedMapOptions::hover(setup, duration_s)
    };
    Ok((base, launches))
}

/// [`hover_study_setup`] from a hover study's flags (`spin`, `beam`,
/// `beam-control`).
pub(crate) fn hover_study(
    setup: &fitcoupling::sim::studies::StudySetup,
    coeffs: &std::path::Path,
    (r0, theta0): (&str, &str),
    flight: &StudyFlight,
    (out, plot): (&std::path::Path, &std::path::Path),
) -> anyhow::Result<(fitcoupling::sim::studies::pulsed::PulsedMapOptions, Vec<(f64, f64)>)> {
    hover_study_setup(setup, &HoverStudyArgs { coeffs, r0, theta0, flight, out, plot })
}

/// The arguments [`hover_study_setup`] checks.
pub(crate) struct HoverStudyArgs<'a> {
    pub coeffs: &'a std::path::Path,
    pub r0: &'a str,
    pub theta0: &'a str,
    pub flight: &'a StudyFlight,
    pub out: &'a std::path::Path,
    pub plot: &'a std::path::Path,
}

/// Pair two lists element by element, repeating a single value.
pub(crate) fn pair(a: &[f64], b: &[f64]) -> anyhow::Result<Vec<(f64, f64)>> {
    let n = a.len().max(b.len());
    anyhow::ensure!(
        a.len() == n || a.len() == 1,
        "--r0-m has {} values and --theta0-rad {}: give equal counts or one value",
        a.len(),
        b.len()
    );
    anyhow::ensure!(
        b.len() == n || b.len() == 1,
        "--r0-m has {} values and --theta0-rad {}: give equal counts or one value",
        a.len(),
        b.len()
    );
    Ok((0..n).map(|i| (a[i.min(a.len() - 1)], b[i.min(b.len() - 1)])).collect())
}

/// One trajectory, sampled.
pub(crate) struct Track {
    pub r0_m: f64,
    pub theta0_rad: f64,
    pub t_s: Vec<f64>,
    pub r_m: Vec<f64>,
    pub theta_rad: Vec<f64>,
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let setup = a.inertia.load_setup(&a.coeffs)?;
    let launches = pair(&parse_list("r0-m", &a.r0)?, &parse_list("theta0-rad", &a.theta0)?)?;
    for (name, v) in [
        ("duration-s", a.duration),
        ("dt-s", a.dt_s),
        ("beam-radius-m", a.radius.beam_radius_m),
        ("theta-max-rad", a.theta_max_rad),
    ] {
        anyhow::ensure!(v.is_finite() && v > 0.0, "--{name}: expected a finite positive number, found {v}");
    }
    if let Some(t) = a.low_thrust_time_s {
        anyhow::ensure!(t.is_finite() && t >= 0.0, "--low-thrust-time-s: expected a finite time ≥ 0 s, found {t}");
    }
    let power = a.power_w.unwrap_or(setup.drive.power_w);
    anyhow::ensure!(power.is_finite() && power > 0.0, "--power-w: expected a finite positive number, found {power}");
    fitcoupling::io::ensure_not_input(&a.out, &[&a.coeffs])?;
    fitcoupling::io::ensure_not_input(&a.plot, &[&a.coeffs])?;

    let mut tracks = Vec::new();
    let mut table = TableBuilder::default();
    let model_name = match a.mode {
        Mode::Quasi => "quasi-continuous, linear (Eq. 4)",
        Mode::QuasiNonlinear => "quasi-continuous, nonlinear (Eq. 3)",
        Mode::Pulsed => "pulsed 3D",
    };
    let pulsed = match a.mode {
        Mode::Pulsed => Some(PulsedMap::new(
            &setup,
            &PulsedMapOptions {
                power_w: power,
                energy_j: setup.pulse_energy_j,
                duration_s: a.duration,
                beam_radius_m: a.radius.beam_radius_m,
                z0_m: a.z0_m,
                spin_rpm: a.spin_rpm,
                low_thrust_time_s: a.low_thrust_time_s.unwrap_or(a.duration + 1.0),
                ..PulsedMapOptions::fig6()
            },
        )?),
        _ => None,
    };
    let params = QuasiParams {
        mass_kg: setup.drive.mass_kg,
        inertia_kg_m2: setup.drive.inertia_kg_m2,
        power_w: power,
        c_m_s: setup.model.plane.map(|p| p.c_m_s).unwrap_or_default(),
        c_L_s: setup.model.plane.map(|p| p.c_L_s).unwrap_or_default(),
    };
    let qopts = QuasiOptions {
        duration_s: a.duration,
        sample_dt_s: a.dt_s,
        r_limit_m: a.radius.beam_radius_m,
        theta_limit_rad: a.theta_max_rad,
        ..QuasiOptions::default()
    };
    for (run, &(r0, th0)) in launches.iter().enumerate() {
        let mut tr = Track { r0_m: r0, theta0_rad: th0, t_s: vec![], r_m: vec![], theta_rad: vec![] };
        let (end_t, reason) = match (&pulsed, a.mode) {
            (Some(pm), _) => {
                let launch = pm.launch(r0, th0, run as u64);
                let flight = pm.sim.simulate(&launch, &mut FixedBeam([0.0, 0.0]), None)?;
                for p in &flight.pulses {
                    let g = &p.geometry;
                    table.push(run, r0, th0, p.t_s, g.r_x_m, g.theta_x_rad, p.detail.velocity_m_per_s[0], f64::NAN);
                    table.push_3d(p.position_m, g.r_y_m, g.theta_y_rad);
                    tr.t_s.push(p.t_s);
                    tr.r_m.push(g.r_x_m);
                    tr.theta_rad.push(g.theta_x_rad);
                }
                (flight.summary.duration_s, flight.summary.reason.as_str())
            }
            (None, Mode::QuasiNonlinear) => {
                let traj = solve_nonlinear(&params, r0, th0, &qopts)?;
                push_quasi(&mut table, &mut tr, run, &traj);
                (traj.end_t_s, traj.end.as_str())
            }
            _ => {
                let traj = solve_linear(&params, r0, th0, &qopts)?;
                push_quasi(&mut table, &mut tr, run, &traj);
                (traj.end_t_s, traj.end.as_str())
            }
        };
        println!("launch {run}: r0 = {r0} m, θ0 = {th0} rad → {reason} after {end_t:.3} s");
        tracks.push(tr);
    }
    write_table(&a.out, &table.finish()?)?;
    write_figure(&a.plot, &figure(&tracks, model_name))?;
    println!("wrote {} and {}", a.out.display(), a.plot.display());
    Ok(ExitCode::SUCCESS)
}

#[derive(Default)]
struct TableBuilder {
    run: Vec<i64>,
    cols: [Vec<f64>; 7],
    /// Pulsed mode: x, y, z, r_y, θy at each pulse.
    cols3d: [Vec<f64>; 5],
}

fn push_quasi(table: &mut TableBuilder, tr: &mut Track, run: usize, traj: &QuasiTrajectory) {
    for s in &traj.samples {
        table.push(run, tr.r0_m, tr.theta0_rad, s.t_s, s.r_m, s.theta_rad, s.r_dot_m_per_s, s.theta_dot_rad_per_s);
        tr.t_s.push(s.t_s);
        tr.r_m.push(s.r_m);
        tr.theta_rad.push(s.theta_rad);
    }
}

impl TableBuilder {
    #[allow(clippy::too_many_arguments)]
    fn push(&mut self, run: usize, r0: f64, th0: f64, t: f64, r: f64, th: f64, rd: f64, thd: f64) {
        self.run.push(run as i64);
        for (c, v) in self.cols.iter_mut().zip([r0, th0, t, r, th, rd, thd]) {
            c.push(v);
        }
    }

    fn push_3d(&mut self, pos: [f64; 3], r_y: f64, theta_y: f64) {
        for (c, v) in self.cols3d.iter_mut().zip([pos[0], pos[1], pos[2], r_y, theta_y]) {
            c.push(v);
        }
    }

    fn finish(self) -> anyhow::Result<Table> {
        let mut t = Table::new();
        let pulsed = !self.cols3d[0].is_empty();
        t.push("run", ColumnData::I64(self.run))?;
        let names = if pulsed {
            ["r0_m", "theta0_rad", "t_s", "r_x_m", "theta_x_rad", "v_x_m_per_s", "unused"]
        } else {
            ["r0_m", "theta0_rad", "t_s", "r_m", "theta_rad", "r_dot_m_per_s", "theta_dot_rad_per_s"]
        };
        for (name, c) in names.iter().zip(self.cols) {
            if *name != "unused" {
                t.push(*name, ColumnData::F64(c))?;
            }
        }
        if pulsed {
            for (name, c) in ["x_m", "y_m", "z_m", "r_y_m", "theta_y_rad"].iter().zip(self.cols3d) {
                t.push(*name, ColumnData::F64(c))?;
            }
        }
        Ok(t)
    }
}

pub(crate) fn figure(tracks: &[Track], model: &str) -> Figure {
    let label = |t: &Track| format!("r0 = {:.3} mm, θ0 = {:.3}°", t.r0_m * 1e3, t.theta0_rad.to_degrees());
    let mm = |t: &Track| t.r_m.iter().map(|v| v * 1e3).collect::<Vec<f64>>();
    let deg = |t: &Track| t.theta_rad.iter().map(|v| v.to_degrees()).collect::<Vec<f64>>();
    let mut phase = Chart::new(format!("phase portrait θ(r), {model}"), "lateral offset r / mm", "inclination θ / deg")
        .sized(640.0, 460.0);
    phase.quadrants = true;
    // One legend for the three panels (the same launches in the same colours), on r(t).
    let line = |t: &Track, pts: Vec<(f64, f64)>, i: usize, legend: bool| Mark::Line {
        name: label(t),
        pts,
        color: color(i),
        dashed: false,
        dots: false,
        legend,
    };
    for (i, t) in tracks.iter().enumerate() {
        phase.marks.push(line(t, xy(&mm(t), &deg(t)), i, false));
    }
    let course = |title: &str, yl: &str, f: &dyn Fn(&Track) -> Vec<f64>, legend: bool| {
        let mut c = Chart::new(title, "time t / s", yl).sized(640.0, 460.0).mark(Mark::hline(0.0, ""));
        for (i, t) in tracks.iter().enumerate() {
            c.marks.push(line(t, xy(&t.t_s, &f(t)), i, legend));
        }
        c
    };
    Figure::grid(
        vec![
            phase,
            course("lateral offset r(t)", "r / mm", &mm, true),
            course("inclination θ(t)", "θ / deg", &deg, false),
        ],
        3,
    )
}
