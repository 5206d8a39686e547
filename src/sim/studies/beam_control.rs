//! Closed-loop beam positioning with a designed controller (paper §4.5 with
//! the attitude feedback of §4): the LQR of [`crate::stability::control`]
//! against the proportional follower of [`super::beam_positioning`], in the
//! pulsed simulator, over spin rate, latency and gain.
//!
//! Every point of the study is a set of hover flights (each launch of the
//! study, each with `seeds` noise streams) of one controller at one
//! (spin, latency, gain):
//!
//! * the proportional follower ([`crate::sim::BeamFeedback`]: position only,
//!   `gain` the fraction of the way to the delayed measurement), held to
//!   the same actuator limits ([`crate::sim::Limited`]);
//! * the designed controller ([`crate::sim::DesignedBeam`]: position and
//!   tilt, designed for that spin and that latency), with `gain` a multiple
//!   of the designed gain K̄ (1 = the design).
//!
//! Each point also carries the spectral radius of its loop on the linear
//! pulse map (noise-free): below 1 the linear model is stable.
//! [`latency_limits`] gives the largest latency at which every flight stays
//! up, against spin rate; [`compare_at`] the two controllers at one latency.

use serde::Serialize;

use super::pulsed::{PulsedMap, PulsedMapOptions, rpm_to_rad_per_s};
use super::{DropReason, StudiesError, StudySetup};
use crate::sim::{
    ActuatorLimits, BeamControl, BeamFeedback, DesignedBeam, FlightOutcome, Limited, MeasurementNoise, RigidState,
};
use crate::stability::control::{LqrDesign, PulseDrive, PulseModel, Weights, proportional_radius, spectral_radius};

/// The two controllers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
pub enum Controller {
    /// The proportional position follower.
    #[serde(rename = "proportional")]
    Proportional,
    /// The LQR on offset and tilt with the latency as delay states.
    #[serde(rename = "lqr")]
    Designed,
}

impl Controller {
    pub const ALL: [Controller; 2] = [Controller::Proportional, Controller::Designed];

    pub fn as_str(&self) -> &'static str {
        match self {
            Controller::Proportional => "proportional",
            Controller::Designed => "lqr",
        }
    }
}

impl std::fmt::Display for Controller {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The settings of the study.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlStudy<'a> {
    pub weights: Weights,
    pub noise: MeasurementNoise,
    pub limits: ActuatorLimits,
    pub spins_rpm: &'a [f64],
    pub latencies: &'a [usize],
    /// Gains of the proportional follower, per pulse.
    pub gains: &'a [f64],
    /// Multiples of the designed gain.
    pub gain_scales: &'a [f64],
    pub launches: &'a [(f64, f64)],
    /// Noise streams per launch.
    pub seeds: usize,
    pub seed: u64,
}

/// One (controller, spin, latency, gain) of the study.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ControlPoint {
    pub controller: Controller,
    pub spin_rpm: f64,
    pub latency_pulses: usize,
    /// The proportional gain per pulse, or the multiple of the designed gain.
    pub gain: f64,
    pub mean_duration_s: f64,
    pub min_duration_s: f64,
    /// Fraction of the flights still up at the end of the simulated time.
    pub fraction_full_duration: f64,
    /// RMS over all pulses of all flights of the craft's offset from the
    /// beam just before the pulse, m.
    pub rms_offset_m: f64,
    /// The largest such offset, m.
    pub max_offset_m: f64,
    /// RMS of the tilt θ just before the pulses, rad.
    pub rms_tilt_rad: f64,
    pub flights: usize,
    /// Spectral radius of the loop on the linear pulse map.
    pub linear_radius: f64,
}

/// The linear pulse map of the study's craft at a spin rate.
pub fn pulse_model(setup: &StudySetup, base: &PulsedMapOptions, spin_rpm: f64) -> Result<PulseModel, StudiesError> {
    Ok(PulseModel::new(
        &setup.slopes,
        &PulseDrive {
            mass_kg: setup.drive.mass_kg,
            inertia_transverse_kg_m2: setup.drive.inertia_kg_m2,
            inertia_axial_kg_m2: setup.inertia_axial_kg_m2,
            pulse_energy_j: base.energy_j,
            rep_rate_hz: base.power_w / base.energy_j,
            spin_rad_per_s: rpm_to_rad_per_s(spin_rpm),
        },
    )?)
}

fn check(study: &ControlStudy<'_>) -> Result<(), StudiesError> {
    study.weights.check()?;
    if study.launches.is_empty() {
        return Err(super::invalid("launches", "at least one (r0, θ0)", 0));
    }
    if study.seeds == 0 {
        return Err(super::invalid("seeds", "at least one noise stream per launch", 0));
    }
    if study.latencies.is_empty() || study.spins_rpm.is_empty() {
        return Err(super::invalid("latencies and spins", "at least one of each", 0));
    }
    for (what, v) in
        study.gains.iter().map(|g| ("gain", *g)).chain(study.gain_scales.iter().map(|g| ("gain_scale", *g)))
    {
        if !v.is_finite() {
            return Err(super::invalid(what, "a finite number", v));
        }
    }
    Ok(())
}

/// The study: for each spin, latency, controller and gain, the flights and
/// the linear radius.
pub fn control_study(
    setup: &StudySetup,
    base: &PulsedMapOptions,
    study: &ControlStudy<'_>,
) -> Result<Vec<ControlPoint>, StudiesError> {
    check(study)?;
    let mut out = Vec::new();
    for &rpm in study.spins_rpm {
        let pm = PulsedMap::new(setup, &PulsedMapOptions { spin_rpm: rpm, ..*base })?;
        let model = pulse_model(setup, base, rpm)?;
        let phase = model.precession_rad_per_s * model.period_s;
        let (a, b) = model.matrices();
        for &lat in study.latencies {
            for &gain in study.gains {
                let fly = |seed: u64| {
                    let fb =
                        BeamFeedback::new(gain, lat, study.noise.noise_m, super::map::cell_seed(seed, 1), [0.0; 2])?;
                    Ok(Limited::new(fb, study.limits, [0.0; 2]))
                };
                let flights = flights(&pm, study, fly)?;
                out.push(point(
                    Controller::Proportional,
                    rpm,
                    lat,
                    gain,
                    &flights,
                    proportional_radius(&a, &b, gain, lat),
                ));
            }
            let design = LqrDesign::new(&model, &study.weights, lat)?;
            for &scale in study.gain_scales {
                let law = design.law(scale, phase)?;
                let fly = |seed: u64| {
                    DesignedBeam::new(&law, study.noise, study.limits, super::map::cell_seed(seed, 1), [0.0; 2])
                };
                let flights = flights(&pm, study, fly)?;
                let cl = &design.augmented.a - (&design.augmented.b * &design.gain) * scale;
                out.push(point(Controller::Designed, rpm, lat, scale, &flights, spectral_radius(&cl)));
            }
        }
    }
    Ok(out)
}

/// A beam control that also sums the craft's offset from the beam and its
/// tilt just before each pulse.
struct Tracked<B> {
    inner: B,
    sum_r2: f64,
    sum_theta2: f64,
    max_r: f64,
    n: u64,
}

impl<B: BeamControl> BeamControl for Tracked<B> {
    fn beam_xy(&mut self, index: u64, t_s: f64, st: &RigidState) -> [f64; 2] {
        let b = self.inner.beam_xy(index, t_s, st);
        let r = (st.position_m.x - b[0]).hypot(st.position_m.y - b[1]);
        let n = &st.axis;
        let theta = n.x.hypot(n.y).atan2(n.z);
        self.sum_r2 += r * r;
        self.sum_theta2 += theta * theta;
        self.max_r = self.max_r.max(r);
        self.n += 1;
        b
    }
}

/// One flight: its summary and the sums of [`Tracked`].
struct Flown {
    summary: FlightOutcome,
    sum_r2: f64,
    sum_theta2: f64,
    max_r: f64,
    n: u64,
}

/// The flights of one point: launch i, noise stream j → seed cell_seed(seed, i·seeds + j).
fn flights<B: BeamControl>(
    pm: &PulsedMap,
    study: &ControlStudy<'_>,
    make: impl Fn(u64) -> Result<B, crate::sim::SimError>,
) -> Result<Vec<Flown>, StudiesError> {
    let mut out = Vec::with_capacity(study.launches.len() * study.seeds);
    for (i, &(r0, th0)) in study.launches.iter().enumerate() {
        for j in 0..study.seeds {
            let seed = super::map::cell_seed(study.seed, (i * study.seeds + j) as u64);
            let mut beam = Tracked { inner: make(seed)?, sum_r2: 0.0, sum_theta2: 0.0, max_r: 0.0, n: 0 };
            let summary = pm.sim.flight_summary_with(&pm.launch(r0, th0, seed), &mut beam)?;
            out.push(Flown { summary, sum_r2: beam.sum_r2, sum_theta2: beam.sum_theta2, max_r: beam.max_r, n: beam.n });
        }
    }
    Ok(out)
}

fn point(c: Controller, rpm: f64, lat: usize, gain: f64, f: &[Flown], radius: f64) -> ControlPoint {
    let n = f.len() as f64;
    let pulses = f.iter().map(|x| x.n).sum::<u64>().max(1) as f64;
    ControlPoint {
        controller: c,
        spin_rpm: rpm,
        latency_pulses: lat,
        gain,
        mean_duration_s: f.iter().map(|x| x.summary.duration_s).sum::<f64>() / n,
        min_duration_s: f.iter().map(|x| x.summary.duration_s).fold(f64::INFINITY, f64::min),
        fraction_full_duration: f.iter().filter(|x| x.summary.reason == DropReason::Duration).count() as f64 / n,
        rms_offset_m: (f.iter().map(|x| x.sum_r2).sum::<f64>() / pulses).sqrt(),
        max_offset_m: f.iter().map(|x| x.max_r).fold(0.0, f64::max),
        rms_tilt_rad: (f.iter().map(|x| x.sum_theta2).sum::<f64>() / pulses).sqrt(),
        flights: f.len(),
        linear_radius: radius,
    }
}

/// The largest latency at which every flight stays up, for one spin rate and
/// controller.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LatencyLimit {
    pub spin_rpm: f64,
    pub controller: Controller,
    /// The largest latency of the study's list such that at it and at every
    /// smaller one of the list some gain keeps all flights up for the whole
    /// simulated time; `None` when already the smallest fails.
    pub largest_latency_pulses: Option<usize>,
    /// The gain that does it at that latency (the [`best_at`] point's).
    pub gain: Option<f64>,
    /// Every latency of the list stays up: the limit is at least the largest.
    pub at_list_end: bool,
}

/// The best point of a controller at a spin and latency: the largest
/// fraction up, then the largest mean duration, then the smallest RMS offset
/// from the beam.
pub fn best_at(points: &[ControlPoint], c: Controller, spin_rpm: f64, latency_pulses: usize) -> Option<ControlPoint> {
    points
        .iter()
        .filter(|p| p.controller == c && p.spin_rpm == spin_rpm && p.latency_pulses == latency_pulses)
        .max_by(|a, b| {
            a.fraction_full_duration
                .total_cmp(&b.fraction_full_duration)
                .then(a.mean_duration_s.total_cmp(&b.mean_duration_s))
                .then(b.rms_offset_m.total_cmp(&a.rms_offset_m))
        })
        .copied()
}

/// [`LatencyLimit`] for each spin rate and controller of the points.
pub fn latency_limits(points: &[ControlPoint], spins_rpm: &[f64], latencies: &[usize]) -> Vec<LatencyLimit> {
    let mut lats = latencies.to_vec();
    lats.sort_unstable();
    lats.dedup();
    let mut out = Vec::new();
    for &spin_rpm in spins_rpm {
        for controller in Controller::ALL {
            let mut limit =
                LatencyLimit { spin_rpm, controller, largest_latency_pulses: None, gain: None, at_list_end: false };
            for &l in &lats {
                match best_at(points, controller, spin_rpm, l) {
                    Some(p) if p.fraction_full_duration == 1.0 => {
                        limit.largest_latency_pulses = Some(l);
                        limit.gain = Some(p.gain);
                    }
                    _ => break,
                }
            }
            limit.at_list_end =
                limit.largest_latency_pulses.is_some() && limit.largest_latency_pulses == lats.last().copied();
            out.push(limit);
        }
    }
    out
}

/// The two controllers at one spin and latency: the proportional follower at
/// its best gain of the grid, the designed controller at its design gain
/// (scale 1, when in the grid) and at its best scale.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Comparison {
    pub spin_rpm: f64,
    pub latency_pulses: usize,
    pub proportional_best: Option<ControlPoint>,
    pub designed: Option<ControlPoint>,
    pub designed_best: Option<ControlPoint>,
}

/// [`Comparison`] of the points at one spin and latency.
pub fn compare_at(points: &[ControlPoint], spin_rpm: f64, latency_pulses: usize) -> Comparison {
    let designed = points
        .iter()
        .find(|p| {
            p.controller == Controller::Designed
                && p.spin_rpm == spin_rpm
                && p.latency_pulses == latency_pulses
                && p.gain == 1.0
        })
        .copied();
    Comparison {
        spin_rpm,
        latency_pulses,
        proportional_best: best_at(points, Controller::Proportional, spin_rpm, latency_pulses),
        designed,
        designed_best: best_at(points, Controller::Designed, spin_rpm, latency_pulses),
    }
}

/// One design of the study: the designed controller's gains at one spin and
/// latency, in measurement form ([`crate::stability::control::MeasurementLaw`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DesignSummary {
    pub spin_rpm: f64,
    pub latency_pulses: usize,
    /// Spectral radius of the designed loop on the linear pulse map.
    pub linear_radius: f64,
    /// K̄ rows (u_x, u_y) over ξ = [z_{k−L}, u_{k−L}, …, u_{k−1}].
    pub gain: Vec<Vec<f64>>,
    /// G_y rows over [y_{k−L−1}; y_{k−L}], y = [X, Y, θx, θy].
    pub g_y: Vec<Vec<f64>>,
    /// G_u rows over [u_{k−L−1}, …, u_{k−1}].
    pub g_u: Vec<Vec<f64>>,
}

fn rows(m: &nalgebra::DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

/// [`DesignSummary`] of each spin rate (outer) and latency (inner): the
/// design at the design gain (scale 1), its law at the pulse's precession
/// phase.
pub fn design_summaries(
    setup: &StudySetup,
    base: &PulsedMapOptions,
    spins_rpm: &[f64],
    latencies: &[usize],
    weights: &Weights,
) -> Result<Vec<DesignSummary>, StudiesError> {
    let mut out = Vec::new();
    for &spin_rpm in spins_rpm {
        let model = pulse_model(setup, base, spin_rpm)?;
        for &latency_pulses in latencies {
            let d = LqrDesign::new(&model, weights, latency_pulses)?;
            let law = d.law(1.0, model.precession_rad_per_s * model.period_s)?;
            out.push(DesignSummary {
                spin_rpm,
                latency_pulses,
                linear_radius: spectral_radius(&d.closed_loop()),
                gain: rows(&d.gain),
                g_y: rows(&law.g_y),
                g_u: rows(&law.g_u),
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::BeamFn;

    fn setup(name: &str) -> StudySetup {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures").join(name);
        StudySetup::from_file(&crate::io::json::read_coefficients(&path).unwrap()).unwrap()
    }

    fn z_of(st: &RigidState, jt: f64) -> nalgebra::DMatrix<f64> {
        let n = &st.axis;
        let (p, v, l) = (&st.position_m, &st.velocity_m_per_s, &st.angular_momentum);
        let z = [p.x, p.y, v.x, v.y, (-n.x).atan2(n.z), (-n.y).atan2(n.z), -l.y / jt, l.x / jt];
        nalgebra::DMatrix::from_column_slice(8, 1, &z)
    }

    /// Each design stabilises the linear pulse map at its own latency, and
    /// its measurement law has one column per delayed measurement and per
    /// buffered command: [y_{k−L−1}; y_{k−L}] (8) and L + 1 commands (2 each).
    #[test]
    fn design_summaries_stabilise_the_linear_map_at_each_latency() {
        let s = setup("paper_eq19.json");
        let base = PulsedMapOptions::hover(&s, 2.0);
        let w = Weights::default();
        let d = design_summaries(&s, &base, &[0.0, 600.0], &[0, 2], &w).unwrap();
        let order: Vec<(f64, usize)> = d.iter().map(|x| (x.spin_rpm, x.latency_pulses)).collect();
        assert_eq!(order, [(0.0, 0), (0.0, 2), (600.0, 0), (600.0, 2)]);
        for x in &d {
            assert!(x.linear_radius < 1.0, "{x:?}");
            assert_eq!((x.gain.len(), x.g_y.len(), x.g_u.len()), (2, 2, 2));
            assert_eq!(x.g_y[0].len(), 8);
            assert_eq!(x.g_u[0].len(), 2 * (x.latency_pulses + 1));
        }
    }

    #[test]
    fn the_linear_pulse_map_is_the_pulsed_simulator_to_first_order() {
        // The truth craft's fields are isotropic (k-plane slopes = s-plane
        // ones); at micro-radian amplitudes the Lorentz widths do not count.
        // With spin the tilt precesses into y: the map's signs and Λ.
        let s = setup("truth_beam_riding.json");
        for rpm in [0.0, 600.0] {
            let base = PulsedMapOptions { duration_s: 2.0, ..PulsedMapOptions::hover(&s, 2.0) };
            let pm = PulsedMap::new(&s, &PulsedMapOptions { spin_rpm: rpm, ..base }).unwrap();
            let (a, b) = pulse_model(&s, &base, rpm).unwrap().matrices();
            let mut states = Vec::new();
            let mut beam = BeamFn(|_k: u64, _t: f64, st: &RigidState| {
                states.push(z_of(st, s.drive.inertia_kg_m2));
                [0.0, 0.0]
            });
            pm.sim.flight_summary_with(&pm.launch(1e-6, 2e-6, 1), &mut beam).unwrap();
            assert!(states.len() >= 40, "{}", states.len());
            let mut z = states[0].clone();
            let u = nalgebra::DMatrix::<f64>::zeros(2, 1);
            for (k, sim) in states.iter().enumerate().skip(1) {
                z = &a * &z + &b * &u;
                let scale = sim.abs().max().max(z.abs().max());
                // Componentwise, scaled per kind (m, m/s, rad, rad/s).
                for i in 0..8 {
                    let kind: Vec<usize> = (0..8).filter(|j| j / 2 == i / 2).collect();
                    let s_kind = kind.iter().map(|&j| sim[(j, 0)].abs()).fold(1e-300, f64::max);
                    assert!(
                        (z[(i, 0)] - sim[(i, 0)]).abs() <= 1e-4 * s_kind,
                        "rpm {rpm}, pulse {k}, {i}: {} vs {} ({scale})",
                        z[(i, 0)],
                        sim[(i, 0)]
                    );
                }
            }
            if rpm > 0.0 {
                assert!(states.last().unwrap()[(5, 0)].abs() > 0.1 * states.last().unwrap()[(4, 0)].abs());
            }
        }
    }

    fn run(file: &str, latencies: &[usize], scales: &[f64], gains: &[f64]) -> Vec<ControlPoint> {
        let s = setup(file);
        let base = PulsedMapOptions::hover(&s, 10.0);
        let study = ControlStudy {
            weights: Weights::default(),
            noise: MeasurementNoise { noise_m: 1e-4, noise_rad: 1e-3 },
            limits: ActuatorLimits::new(0.005, 0.05).unwrap(),
            spins_rpm: &[0.0],
            latencies,
            gains,
            gain_scales: scales,
            launches: &[(0.001, 0.0), (0.0005, 0.005)],
            seeds: 4,
            seed: 20_111,
        };
        control_study(&s, &base, &study).unwrap()
    }

    #[test]
    fn at_one_pulse_of_latency_the_design_outflies_the_proportional_follower() {
        // Eight flights per point (two launches, four noise streams) of 10 s
        // without spin. Eq. (19): the follower loses every flight at its best
        // gain (its linear loop is unstable), the design keeps every one.
        let gains = [0.2, 0.4, 0.6, 0.8, 1.0];
        let pts = run("paper_eq19.json", &[1], &[1.0], &gains);
        let c = compare_at(&pts, 0.0, 1);
        let (p, d) = (c.proportional_best.unwrap(), c.designed.unwrap());
        assert_eq!(d.flights, 8);
        assert_eq!((d.fraction_full_duration, p.fraction_full_duration), (1.0, 0.0), "{d:?} vs {p:?}");
        assert!(d.mean_duration_s > p.mean_duration_s + 2.0, "{d:?} vs {p:?}");
        assert!(d.linear_radius < 1.0 && p.linear_radius > 1.0, "{d:?} vs {p:?}");
        assert!(d.max_offset_m < 0.25 * p.max_offset_m && d.rms_tilt_rad < 0.1 * p.rms_tilt_rad, "{d:?} vs {p:?}");
        // The truth craft rides the beam by itself: both keep every flight,
        // so flight time does not tell them apart; the design holds the tilt
        // lower and lets the beam stray further from the craft (its cost also
        // holds the craft near the lab axis).
        let pts = run("truth_beam_riding.json", &[1], &[1.0], &gains);
        let c = compare_at(&pts, 0.0, 1);
        let (p, d) = (c.proportional_best.unwrap(), c.designed.unwrap());
        assert_eq!((d.fraction_full_duration, p.fraction_full_duration), (1.0, 1.0), "{d:?} vs {p:?}");
        assert!(d.rms_tilt_rad < p.rms_tilt_rad && d.rms_offset_m > p.rms_offset_m, "{d:?} vs {p:?}");
    }

    #[test]
    fn limits_and_comparisons_read_the_points() {
        let mk = |c, lat, gain, full| ControlPoint {
            controller: c,
            spin_rpm: 0.0,
            latency_pulses: lat,
            gain,
            mean_duration_s: 1.0 + gain,
            min_duration_s: 1.0,
            fraction_full_duration: full,
            rms_offset_m: 1e-3,
            max_offset_m: 2e-3,
            rms_tilt_rad: 1e-2,
            flights: 1,
            linear_radius: 0.5,
        };
        let pts = [
            mk(Controller::Proportional, 0, 1.0, 1.0),
            mk(Controller::Proportional, 1, 1.0, 0.0),
            mk(Controller::Proportional, 2, 1.0, 1.0),
            mk(Controller::Designed, 0, 1.0, 1.0),
            mk(Controller::Designed, 1, 0.5, 1.0),
            mk(Controller::Designed, 1, 1.0, 0.5),
            mk(Controller::Designed, 2, 1.0, 1.0),
        ];
        let l = latency_limits(&pts, &[0.0], &[2, 0, 1]);
        assert_eq!(l[0].largest_latency_pulses, Some(0));
        assert!(!l[0].at_list_end);
        assert_eq!((l[1].largest_latency_pulses, l[1].gain, l[1].at_list_end), (Some(2), Some(1.0), true));
        let c = compare_at(&pts, 0.0, 1);
        assert_eq!(c.designed.unwrap().gain, 1.0);
        assert_eq!(c.designed_best.unwrap().gain, 0.5);
        assert_eq!(c.proportional_best.unwrap().fraction_full_duration, 0.0);
    }
}
