//! The ingest's joint per-pulse error model (`FitDetail::joint`) against the
//! truth of synthetic campaigns: the residuals m − truth of the Cartesian
//! measurement vector, whitened by each flight's block-tridiagonal
//! covariance, are white (unit variance, no same-pulse or lag-1
//! correlation); the raw correlations are the design note's
//! (`../shared/design/estimator.md`, §1) and the model's; and the frame
//! sensitivity is the derivative of the ingest re-run in a perturbed frame.

use std::path::Path;

use fitcoupling::lab::BeamAxis;

use fitcoupling::ingest::gravity::GravitySetting;

use fitcoupling::camera::Rig;
use fitcoupling::geometry::rotation_to_z;
use fitcoupling::ingest::tracks::{LaserSource, Tracks};
use fitcoupling::ingest::{IngestConfig, IngestOutput, ingest};
use fitcoupling::io::json::read_coefficients;
use fitcoupling::pulses::{JOINT_COLUMNS, MeasuredPulse, N_JOINT};
use fitcoupling::sim::synth::{SynthConfig, SynthExperiment, generate};
use nalgebra::{DMatrix, DVector, Vector3};

fn experiment(seed: u64, flights: u32, noise_px: f64) -> SynthExperiment {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/truth_hover.json");
    let truth = read_coefficients(&path).unwrap();
    let mut cfg = SynthConfig { seed, flights, ..Default::default() };
    cfg.scene.pixel_noise_px = noise_px;
    generate(&truth, &cfg).unwrap()
}

fn run(e: &SynthExperiment, cfg: &IngestConfig) -> IngestOutput {
    let rig = Rig { cameras: e.dlts.clone() };
    let laser = LaserSource::Log(e.laser.clone());
    ingest(&Tracks::Image(e.tracks.clone()), Some(&rig), &e.truth.craft, &laser, cfg).unwrap()
}

/// The level lab's gravity, given (the frame exact, as the note's table),
/// and the camera time offsets estimated (synth's camera 2 exposes 0.2 ms
/// late: left uncorrected it moves r_y by about +10 µm, a pull of +0.3 at
/// 0.3 px, which the error model does not carry).
fn gravity_given() -> IngestConfig {
    IngestConfig {
        gravity: GravitySetting::Given(Vector3::new(0.0, 0.0, -9.80665)),
        estimate_time_offsets: true,
        ..IngestConfig::default()
    }
}

fn measured(p: &MeasuredPulse) -> [f64; N_JOINT] {
    let (g, c) = (&p.geometry, &p.coefficients);
    [g.theta_x_rad, g.theta_y_rad, g.r_x_m, g.r_y_m, c.c_m_x, c.c_m_y, c.c_L_x, c.c_L_y].map(|m| m.value)
}

fn truth_of(e: &SynthExperiment, p: &MeasuredPulse) -> [f64; N_JOINT] {
    let t = &e.truth.flights[(p.flight - 1) as usize].pulses[(p.pulse - 1) as usize];
    assert!((t.t_s - p.t_s.value).abs() < 1e-6, "flight {} pulse {}", p.flight, p.pulse);
    let (g, c) = (&t.geometry, &t.coefficients);
    [g.theta_x_rad, g.theta_y_rad, g.r_x_m, g.r_y_m, c.c_m_x, c.c_m_y, c.c_L_x, c.c_L_y]
}

/// One flight's covariance: the pulses' blocks on the diagonal, the lag-1
/// blocks beside it.
fn flight_cov(ps: &[&MeasuredPulse]) -> DMatrix<f64> {
    let n = ps.len();
    let mut s = DMatrix::zeros(N_JOINT * n, N_JOINT * n);
    for (k, p) in ps.iter().enumerate() {
        let j = p.detail.joint.expect("ingest fills the joint covariance");
        for a in 0..N_JOINT {
            for b in 0..N_JOINT {
                s[(N_JOINT * k + a, N_JOINT * k + b)] = j.cov[a][b];
                if k > 0 {
                    s[(N_JOINT * k + a, N_JOINT * (k - 1) + b)] = j.cov_prev[a][b];
                    s[(N_JOINT * (k - 1) + b, N_JOINT * k + a)] = j.cov_prev[a][b];
                }
            }
        }
    }
    s
}

/// Per pulse: the whitened residual w, the residual scaled by its own σ z,
/// the model's correlation matrix, and whether the previous row is the
/// previous pulse of the flight.
struct Residuals {
    w: Vec<[f64; N_JOINT]>,
    z: Vec<[f64; N_JOINT]>,
    corr: Vec<[[f64; N_JOINT]; N_JOINT]>,
    corr_prev: Vec<[[f64; N_JOINT]; N_JOINT]>,
    follows: Vec<bool>,
    flights: usize,
    longest_flight: usize,
}

fn residuals(seeds: &[u64], flights: u32, noise_px: f64) -> Residuals {
    let mut out = Residuals {
        w: vec![],
        z: vec![],
        corr: vec![],
        corr_prev: vec![],
        follows: vec![],
        flights: 0,
        longest_flight: 0,
    };
    for &seed in seeds {
        let e = experiment(seed, flights, noise_px);
        let ing = run(&e, &gravity_given());
        for flight in 1..=flights {
            let ps: Vec<&MeasuredPulse> = ing.pulses.iter().filter(|p| p.flight == flight).collect();
            if ps.is_empty() {
                continue;
            }
            let s = flight_cov(&ps);
            let chol = s.clone().cholesky().unwrap_or_else(|| {
                panic!("seed {seed} flight {flight}: the {}-pulse covariance is not positive definite", ps.len())
            });
            out.flights += 1;
            out.longest_flight = out.longest_flight.max(ps.len());
            let r = DVector::from_iterator(
                N_JOINT * ps.len(),
                ps.iter().flat_map(|p| {
                    let (m, t) = (measured(p), truth_of(&e, p));
                    (0..N_JOINT).map(move |a| m[a] - t[a])
                }),
            );
            let w = chol.l().solve_lower_triangular(&r).unwrap();
            let prev_sd = |k: usize, b: usize| s[(N_JOINT * (k - 1) + b, N_JOINT * (k - 1) + b)].sqrt();
            for (k, p) in ps.iter().enumerate() {
                let j = p.detail.joint.unwrap();
                let sd: [f64; N_JOINT] = std::array::from_fn(|a| j.cov[a][a].sqrt());
                out.w.push(std::array::from_fn(|a| w[N_JOINT * k + a]));
                out.z.push(std::array::from_fn(|a| r[N_JOINT * k + a] / sd[a]));
                out.corr.push(std::array::from_fn(|a| std::array::from_fn(|b| j.cov[a][b] / (sd[a] * sd[b]))));
                let follows = k > 0 && ps[k - 1].pulse + 1 == p.pulse;
                out.follows.push(follows);
                out.corr_prev.push(std::array::from_fn(|a| {
                    std::array::from_fn(|b| if follows { j.cov_prev[a][b] / (sd[a] * prev_sd(k, b)) } else { 0.0 })
                }));
            }
        }
    }
    out
}

/// Sample correlation of x[i][a] and y[i][b] over the index pairs `pairs` (zero-mean data).
fn corr(pairs: &[(usize, usize)], x: &[[f64; N_JOINT]], a: usize, b: usize) -> f64 {
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for &(i, j) in pairs {
        sab += x[i][a] * x[j][b];
        saa += x[i][a] * x[i][a];
        sbb += x[j][b] * x[j][b];
    }
    sab / (saa * sbb).sqrt()
}

/// Three seeds of the hover campaign at 0.3 px, 30 flights each (about
/// 1,900 pulses; flights of up to 50 pulses), gravity given. The residuals
/// whitened by each flight's covariance have sd 0.9–1.1 per entry and no
/// same-pulse or lag-1 correlation beyond 0.1 (≈ 4 standard errors; the
/// largest of the 92, −0.09, is r_x–r_y at the same pulse: the per-flight
/// camera time-offset estimate, whose error the model does not carry, is a
/// likely cause); every flight's covariance is positive definite.
#[test]
fn whitened_residuals_are_white() {
    let res = residuals(&[1, 2, 3], 30, 0.3);
    let n = res.w.len();
    eprintln!("{n} pulses in {} flights (longest {} pulses)", res.flights, res.longest_flight);
    assert!(n > 1500 && res.longest_flight >= 40, "{n} pulses, longest flight {}", res.longest_flight);
    let same: Vec<(usize, usize)> = (0..n).map(|i| (i, i)).collect();
    let lag: Vec<(usize, usize)> = (1..n).filter(|&i| res.follows[i]).map(|i| (i, i - 1)).collect();
    let mut worst = (0.0f64, String::new());
    for a in 0..N_JOINT {
        let sd = (res.w.iter().map(|w| w[a] * w[a]).sum::<f64>() / n as f64).sqrt();
        let mean = res.w.iter().map(|w| w[a]).sum::<f64>() / n as f64;
        eprintln!("{:>12}: whitened sd {sd:.3}, mean {mean:+.3}", JOINT_COLUMNS[a]);
        assert!((0.9..=1.1).contains(&sd), "{}: whitened sd {sd}", JOINT_COLUMNS[a]);
        assert!(mean.abs() < 0.1, "{}: whitened mean {mean}", JOINT_COLUMNS[a]);
        for (b, name_b) in JOINT_COLUMNS.iter().enumerate() {
            for (what, pairs) in [("same pulse", &same), ("lag 1", &lag)] {
                if what == "same pulse" && a == b {
                    continue;
                }
                let c = corr(pairs, &res.w, a, b);
                if c.abs() > worst.0.abs() {
                    worst = (c, format!("{what} {}–{name_b}", JOINT_COLUMNS[a]));
                }
            }
        }
    }
    eprintln!("largest whitened correlation: {:+.3} ({})", worst.0, worst.1);
    assert!(worst.0.abs() < 0.1, "{worst:?}");
}

/// The raw correlations of the residuals (each scaled by its own σ) are the
/// model's (within 0.06) and the closed form of the design note: the value
/// and the rate of a 19-frame line fit, taken at its end, correlate by
/// 0.877, and the impulse holds the rate of two segments, so the tilt and
/// the angular impulse about the other axis (θx–c_L_x, θy–c_L_y) and the
/// offset and the impulse along it (r_x–c_m_x, r_y–c_m_y) correlate by
/// ∓0.877/√2 = ∓0.62 at the same pulse and lag 1 (within 0.05). The note's
/// table has θ–c_L_s −0.60/+0.54; its r_s–c_m_s −0.42/+0.37 is of the
/// s/k projections, which carry the φ error.
#[test]
fn raw_correlations_are_the_models_and_the_design_notes() {
    let res = residuals(&[4, 5], 30, 0.3);
    let n = res.z.len();
    let same: Vec<(usize, usize)> = (0..n).map(|i| (i, i)).collect();
    let lag_idx: Vec<usize> = (1..n).filter(|&i| res.follows[i]).collect();
    let lag: Vec<(usize, usize)> = lag_idx.iter().map(|&i| (i, i - 1)).collect();
    let mean = |f: &dyn Fn(usize) -> f64, idx: &mut dyn Iterator<Item = usize>| {
        let v: Vec<f64> = idx.map(f).collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    // (a, b, the note's same-pulse and lag-1 values).
    let c = 0.877 / 2f64.sqrt();
    for (a, b, note_same, note_lag) in [(0, 6, -c, c), (1, 7, -c, c), (2, 4, -c, c), (3, 5, -c, c)] {
        let emp_same = corr(&same, &res.z, a, b);
        let emp_lag = corr(&lag, &res.z, a, b);
        let model_same = mean(&|i| res.corr[i][a][b], &mut (0..n));
        let model_lag = mean(&|i| res.corr_prev[i][a][b], &mut lag_idx.iter().copied());
        eprintln!(
            "{}–{}: same pulse {emp_same:+.3} (model {model_same:+.3}, closed form {note_same:+.2}), lag 1 {emp_lag:+.3} (model {model_lag:+.3}, closed form {note_lag:+.2})",
            JOINT_COLUMNS[a], JOINT_COLUMNS[b]
        );
        assert!((emp_same - model_same).abs() < 0.06 && (emp_lag - model_lag).abs() < 0.06);
        assert!((model_same - note_same).abs() < 0.05 && (model_lag - note_lag).abs() < 0.05);
    }
}

/// The frame sensitivity is the derivative of the ingest re-run with the
/// frame moved by each unknown (central differences, ±1e-4 rad or m): with
/// the beam the estimated vertical (gravity re-given along the turned axis,
/// so the segment fits move with it) and with a given beam (gravity as
/// estimated).
#[test]
fn frame_sensitivity_is_the_derivative_of_a_rerun() {
    let e = experiment(11, 3, 0.3);
    let given_beam = IngestConfig {
        beam: Some(BeamAxis { point_m: Vector3::new(0.001, -0.002, 0.0), direction: Vector3::z() }),
        ..IngestConfig::default()
    };
    for (what, cfg) in [("beam = estimated vertical", IngestConfig::default()), ("beam given", given_beam)] {
        let base = run(&e, &cfg);
        let lab = base.summary.lab.clone().unwrap();
        let g = Vector3::from(lab.gravity_m_s2);
        let frame = lab.beam_frame();
        let inv = frame.rotation.inverse();
        // The re-run's frame is the minimal rotation from the calibration
        // frame, which differs from the beam frame turned minimally by a
        // rotation ψ about the beam (second order: the lab tilt times a), a
        // choice of the x, y axes that the unknowns do not carry: the pairs
        // (x, y) of m are turned back by it.
        let moved = |f: usize, h: f64| {
            let mut u = [0.0; 4];
            u[f] = h;
            let dir_beam = Vector3::new(-u[0].tan(), -u[1].tan(), 1.0).normalize();
            let dir = inv * dir_beam;
            let point = frame.origin_m + inv * Vector3::new(u[2], u[3], 0.0);
            let gravity =
                if cfg.beam.is_none() { GravitySetting::Given(-g.norm() * dir) } else { GravitySetting::Given(g) };
            let c = IngestConfig { gravity, beam: Some(BeamAxis { point_m: point, direction: dir }), ..cfg.clone() };
            let twist = rotation_to_z(&dir) * (rotation_to_z(&dir_beam) * frame.rotation).inverse();
            let psi = twist[(1, 0)].atan2(twist[(0, 0)]);
            let (s, c_) = (-psi).sin_cos();
            let out = run(&e, &c);
            out.pulses
                .iter()
                .map(|p| {
                    let mut m = measured(p);
                    for i in (0..N_JOINT).step_by(2) {
                        let (x, y) = (m[i], m[i + 1]);
                        m[i] = c_ * x - s * y;
                        m[i + 1] = s * x + c_ * y;
                    }
                    ((p.flight, p.pulse), m)
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(rotation_to_z(&Vector3::from(lab.beam_direction)), frame.rotation);
        let h = 1e-4;
        let mut worst = [0.0f64; N_JOINT];
        for f in 0..4 {
            let (plus, minus) = (moved(f, h), moved(f, -h));
            assert_eq!(plus.len(), base.pulses.len());
            assert_eq!(minus.len(), base.pulses.len());
            for ((p0, (idp, mp)), (idm, mm)) in base.pulses.iter().zip(&plus).zip(&minus) {
                assert_eq!((*idp, *idm), ((p0.flight, p0.pulse), (p0.flight, p0.pulse)));
                let fr = p0.detail.joint.unwrap().frame;
                for a in 0..N_JOINT {
                    let fd = (mp[a] - mm[a]) / (2.0 * h);
                    let scale = fr[a].iter().fold(0.0f64, |m, v| m.max(v.abs()));
                    let err = (fd - fr[a][f]).abs() / scale;
                    worst[a] = worst[a].max(err);
                    assert!(
                        err < 2e-3,
                        "{what}: flight {} pulse {} ∂{}/∂{}: re-run {fd:e}, model {:e}",
                        p0.flight,
                        p0.pulse,
                        JOINT_COLUMNS[a],
                        fitcoupling::pulses::FRAME_COLUMNS[f],
                        fr[a][f]
                    );
                }
            }
        }
        let worst: Vec<String> = worst.iter().map(|w| format!("{w:.1e}")).collect();
        eprintln!("{what}: largest |re-run − model| / row scale per entry: {}", worst.join(", "));
    }
}
