//! Acceptance tests of the ingest core (issue 4): triangulation, pose,
//! segmentation, Δp/ΔL recovery with calibrated error bars, and bad input.
//! Constructed cameras: two, ≈ 1 m away, 90° apart, 500 fps.

use crate::support::ingest_flight as flight;

use fitcoupling::craft::Craft;
use fitcoupling::ingest::rigid::{kabsch, rotation_angle_between};
use fitcoupling::ingest::triangulate::triangulate_linear;
use fitcoupling::ingest::{
    Exclusion, IngestConfig, IngestError, LaserPulse, LaserSource, Observation2d, Observation3d, Sight, Tracks, ingest,
    pose_table, triangulate,
};
use fitcoupling::pulses::to_table as pulse_table;
use flight::{SimOptions, simulate};
use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn sights<'a>(rig: &'a fitcoupling::camera::Rig, uv: &[(f64, f64)]) -> Vec<Sight<'a>> {
    rig.cameras.iter().zip(uv).map(|(c, &(u, v))| Sight { camera: c, u_px: u, v_px: v }).collect()
}

#[test]
fn triangulation_is_exact_without_noise() {
    let rig = flight::rig();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..200 {
        let p = Vector3::new(rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1), rng.random_range(0.0..0.15));
        let uv: Vec<_> = rig.cameras.iter().map(|c| c.project(&p)).collect();
        let t = triangulate(&sights(&rig, &uv)).unwrap();
        assert!((t.position_m - p).norm() < 1e-9, "{}", (t.position_m - p).norm());
        assert!(t.residual_px < 1e-6);
        assert!((triangulate_linear(&sights(&rig, &uv)).unwrap() - p).norm() < 1e-9);
    }
}

/// The known answer of an inconsistent two-camera system: the least-squares
/// solution of all four equations, from the normal equations built here
/// independently. Dropping or mis-stacking any equation changes the answer
/// by far more than the tolerance, so this catches the known bug.
#[test]
fn two_camera_triangulation_uses_all_four_equations() {
    let rig = flight::rig();
    let p = Vector3::new(0.01, -0.02, 0.07);
    let mut uv: Vec<_> = rig.cameras.iter().map(|c| c.project(&p)).collect();
    uv[0].0 += 3.0;
    uv[1].1 -= 2.0;
    let mut a = DMatrix::zeros(4, 3);
    let mut b = DVector::zeros(4);
    for (j, (c, &(u, v))) in rig.cameras.iter().zip(&uv).enumerate() {
        let l = &c.0;
        for (row, (o, base)) in [(u, 0usize), (v, 4usize)].into_iter().enumerate() {
            let r = 2 * j + row;
            for k in 0..3 {
                a[(r, k)] = l[base + k] - l[8 + k] * o;
            }
            b[r] = o - l[base + 3];
        }
    }
    let full = (a.transpose() * &a).try_inverse().unwrap() * a.transpose() * &b;
    let ours = triangulate_linear(&sights(&rig, &uv)).unwrap();
    assert!((ours - Vector3::new(full[0], full[1], full[2])).norm() < 1e-12, "{ours} vs {full}");
    // Sensitivity: every three-equation subset gives a different solution.
    for drop in 0..4 {
        let keep: Vec<usize> = (0..4).filter(|&r| r != drop).collect();
        let a3 = a.select_rows(&keep);
        let b3 = b.select_rows(&keep);
        let x3 = a3.lu().solve(&b3).unwrap();
        assert!((Vector3::new(x3[0], x3[1], x3[2]) - ours).norm() > 1e-6, "dropping row {drop} changes nothing");
    }
    // And the residual is orthogonal to all three columns of the full system.
    let r = &a * DVector::from_column_slice(ours.as_slice()) - &b;
    assert!((a.transpose() * r).norm() < 1e-8 * b.norm() * a.norm());
}

/// Pixel noise σ → position covariance σ²(JᵀJ)⁻¹, J = ∂(u,v)/∂(x,y,z) by finite
/// differences here; the empirical spread over 4000 trials agrees within 20%.
#[test]
fn triangulation_noise_matches_jacobian_propagation() {
    let rig = flight::rig();
    let p = Vector3::new(0.02, 0.01, 0.08);
    let sigma = 0.3;
    let mut jtj = Matrix3::zeros();
    for c in &rig.cameras {
        let h = 1e-7;
        let mut j = nalgebra::Matrix2x3::zeros();
        for k in 0..3 {
            let (mut a, mut b) = (p, p);
            a[k] += h;
            b[k] -= h;
            let (ua, va) = c.project(&a);
            let (ub, vb) = c.project(&b);
            j[(0, k)] = (ua - ub) / (2.0 * h);
            j[(1, k)] = (va - vb) / (2.0 * h);
        }
        jtj += j.transpose() * j;
    }
    let theory = jtj.try_inverse().unwrap() * sigma * sigma;
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let noise = Normal::new(0.0, sigma).unwrap();
    let n = 4000;
    let mut cov = Matrix3::zeros();
    let mut reported = Matrix3::zeros();
    for _ in 0..n {
        let uv: Vec<_> = rig
            .cameras
            .iter()
            .map(|c| {
                let (u, v) = c.project(&p);
                (u + noise.sample(&mut rng), v + noise.sample(&mut rng))
            })
            .collect();
        let t = triangulate(&sights(&rig, &uv)).unwrap();
        let d = t.position_m - p;
        cov += d * d.transpose();
        reported = t.cov_m2_per_px2 * sigma * sigma;
    }
    cov /= n as f64;
    for k in 0..3 {
        let ratio = (cov[(k, k)] / theory[(k, k)]).sqrt();
        assert!((ratio - 1.0).abs() < 0.2, "axis {k}: empirical/theory σ = {ratio}");
        assert!((reported[(k, k)] / theory[(k, k)] - 1.0).abs() < 1e-3);
    }
}

#[test]
fn pose_round_trip_rotation_error_below_1e_9() {
    let sim = simulate(&SimOptions { noise_px: 0.0, flights: 1, pulses_per_flight: 3, ..Default::default() });
    let craft = &sim.craft;
    let template: Vec<Vector3<f64>> = craft.markers_m.values().map(|p| Vector3::from(*p)).collect();
    let names: Vec<&String> = craft.markers_m.keys().collect();
    let n_frames = sim.states.len();
    let mut worst: f64 = 0.0;
    for f in 0..n_frames {
        let (_, t, r, x) = sim.states[f];
        let lab: Vec<Vector3<f64>> = names
            .iter()
            .map(|name| {
                let uv: Vec<(f64, f64)> = (1..=2)
                    .map(|cam| {
                        let o =
                            sim.tracks.iter().find(|o| o.t_s == t && o.camera == cam && &&o.marker == name).unwrap();
                        (o.u_px, o.v_px)
                    })
                    .collect();
                triangulate(&sights(&sim.rig, &uv)).unwrap().position_m
            })
            .collect();
        let fit = kabsch(&template, &lab).unwrap();
        worst = worst.max(rotation_angle_between(&fit.rotation, &r));
        let com = fit.rotation * Vector3::from(craft.com_m) + fit.translation_m;
        assert!((com - x).norm() < 1e-9);
        if f > 20 {
            break;
        }
    }
    assert!(worst < 1e-9, "rotation error {worst}");
}

fn run(sim: &flight::SimFlight, laser: &LaserSource, cfg: &IngestConfig) -> fitcoupling::ingest::IngestOutput {
    ingest(&Tracks::Image(sim.tracks.clone()), Some(&sim.rig), &sim.craft, laser, cfg).unwrap()
}

/// Count the components of Δp and ΔL within k·err of the truth.
fn coverage(out: &fitcoupling::ingest::IngestOutput, sim: &flight::SimFlight, k: f64) -> (usize, usize) {
    let (mut inside, mut total) = (0, 0);
    for rec in &out.pulses {
        let truth = sim
            .truth
            .iter()
            .filter(|t| t.flight == rec.flight)
            .min_by(|a, b| (a.t_s - rec.t_s.value).abs().total_cmp(&(b.t_s - rec.t_s.value).abs()))
            .unwrap();
        for j in 0..3 {
            for (m, tv) in [(rec.dp_n_s[j], truth.dp[j]), (rec.dl_n_m_s[j], truth.dl[j])] {
                total += 1;
                if (m.value - tv).abs() <= k * m.err {
                    inside += 1;
                }
            }
        }
    }
    (inside, total)
}

/// The acceptance criterion: ≥ 93% of the Δp and ΔL components within 2σ,
/// over 240 simulated pulses (24 flights × 10) at 0.3 px noise; and the 1σ
/// coverage near 68%.
#[test]
fn impulses_are_recovered_within_their_error_bars() {
    let sim = simulate(&SimOptions { flights: 24, pulses_per_flight: 10, seed: 42, ..Default::default() });
    // The simulated lab is level: gravity given, so that θ is measured from the
    // true vertical (with the default estimate, θ carries the estimate's
    // common error, which the per-pulse θ errors do not hold; docs/ingest.md).
    let level = IngestConfig {
        gravity: fitcoupling::ingest::gravity::GravitySetting::Given(Vector3::new(0.0, 0.0, -flight::G)),
        ..IngestConfig::default()
    };
    let out = run(&sim, &LaserSource::Log(sim.log.clone()), &level);
    assert_eq!(out.pulses.len(), 240, "{}", out.summary);
    assert_eq!(out.summary.pulses_excluded, 0);
    let (in2, n) = coverage(&out, &sim, 2.0);
    let (in1, _) = coverage(&out, &sim, 1.0);
    let (c2, c1) = (in2 as f64 / n as f64, in1 as f64 / n as f64);
    eprintln!("Δp/ΔL coverage over {n} components: 2σ {c2:.3}, 1σ {c1:.3}");
    assert!(c2 >= 0.93, "2σ coverage {c2}");
    assert!((c1 - 0.683).abs() < 0.05, "1σ coverage {c1}");
    // The errors are not inflated: the relative error of Δp_z is small, and the
    // pre-pulse state matches the truth.
    for rec in &out.pulses {
        let truth = sim.truth.iter().find(|t| t.flight == rec.flight && (t.t_s - rec.t_s.value).abs() < 1e-9).unwrap();
        assert!(rec.dp_n_s[2].err < 0.02 * truth.dp[2].abs());
        assert!((rec.position_m[0].value - truth.com.x).abs() < 5.0 * rec.position_m[0].err + 1e-9);
        assert!((rec.geometry.theta_rad.value - truth.axis.z.acos()).abs() < 5.0 * rec.geometry.theta_rad.err);
        // Conventions (docs/conventions.md): c_m = Δp/E, c_L_x = −ΔL_y/E, c_L_y = ΔL_x/E.
        assert!((rec.coefficients.c_m_z.value - rec.dp_n_s[2].value / rec.energy_j).abs() < 1e-15);
        assert!((rec.coefficients.c_L_x.value + rec.dl_n_m_s[1].value / rec.energy_j).abs() < 1e-15);
        assert!((rec.coefficients.c_L_y.value - rec.dl_n_m_s[0].value / rec.energy_j).abs() < 1e-15);
        let (s, k) = fitcoupling::geometry::plane_basis(rec.geometry.phi_rad.value);
        let dp = Vector3::new(rec.dp_n_s[0].value, rec.dp_n_s[1].value, rec.dp_n_s[2].value);
        let dl = Vector3::new(rec.dl_n_m_s[0].value, rec.dl_n_m_s[1].value, rec.dl_n_m_s[2].value);
        assert!((rec.coefficients.c_m_s.value - dp.dot(&s) / rec.energy_j).abs() < 1e-15);
        assert!((rec.coefficients.c_L_s.value + dl.dot(&k) / rec.energy_j).abs() < 1e-15);
        assert!((rec.coefficients.c_L_k.value - dl.dot(&s) / rec.energy_j).abs() < 1e-15);
    }
}

/// Neighbouring pulses share a segment, so their impulse errors are
/// anticorrelated; the `corr_prev` the ingest reports (≈ −½) matches the
/// empirical correlation of the normalised errors over 24 × 9 pairs and five
/// components (±0.03 expected).
#[test]
fn neighbour_correlations_match_the_empirical_ones() {
    let sim = simulate(&SimOptions { flights: 24, pulses_per_flight: 10, seed: 42, ..Default::default() });
    let out = run(&sim, &LaserSource::Log(sim.log.clone()), &IngestConfig::default());
    let truth_of = |rec: &fitcoupling::pulses::MeasuredPulse| {
        *sim.truth.iter().find(|t| t.flight == rec.flight && (t.t_s - rec.t_s.value).abs() < 1e-9).unwrap()
    };
    // (index in corr_prev, impulse component): c_m_x/y/z ↔ Δp, c_L_x ↔ ΔL_y, c_L_y ↔ ΔL_x.
    let comps: [(usize, bool, usize); 5] = [(0, false, 0), (1, false, 1), (2, false, 2), (5, true, 1), (6, true, 0)];
    let (mut prod, mut rho, mut n) = (0.0, 0.0, 0usize);
    for w in out.pulses.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        if a.flight != b.flight || a.pulse + 1 != b.pulse {
            assert!(b.detail.corr_prev.iter().all(|r| *r == 0.0));
            continue;
        }
        let (ta, tb) = (truth_of(a), truth_of(b));
        for &(c, is_l, j) in &comps {
            let z = |r: &fitcoupling::pulses::MeasuredPulse, t: &flight::TruePulse| {
                let (m, tv) = if is_l { (r.dl_n_m_s[j], t.dl[j]) } else { (r.dp_n_s[j], t.dp[j]) };
                (m.value - tv) / m.err
            };
            prod += z(a, &ta) * z(b, &tb);
            rho += b.detail.corr_prev[c];
            n += 1;
        }
    }
    let (emp, rep) = (prod / n as f64, rho / n as f64);
    eprintln!("neighbour correlation over {n} pairs: empirical {emp:.3}, reported mean {rep:.3}");
    assert!(n >= 1000);
    assert!((-0.6..-0.4).contains(&rep), "reported {rep}");
    assert!((emp - rep).abs() < 0.1, "empirical {emp} vs reported {rep}");
}

/// Without a laser log: the phase found from the velocity jumps agrees with
/// the truth within its reported error, and the impulses are still recovered.
#[test]
fn pulse_phase_from_the_kinematics() {
    let sim =
        simulate(&SimOptions { flights: 3, pulses_per_flight: 10, seed: 5, phase_s: 0.0131, ..Default::default() });
    let laser = LaserSource::RepRate { rep_rate_hz: 25.0, energy_j: 110.0 };
    let out = run(&sim, &laser, &IngestConfig::default());
    for fl in &out.summary.flights {
        let ph = fl.phase.unwrap();
        let period = 0.04;
        let d = (ph.t0_s - 0.0131) / period;
        let off = (d - d.round()) * period;
        assert!(off.abs() < 4.0 * ph.err_s, "phase off by {off} s, err {}", ph.err_s);
        assert!(ph.err_s < 2e-4, "phase err {}", ph.err_s);
    }
    let (in2, n) = coverage(&out, &sim, 2.0);
    assert!(n >= 80, "{}", out.summary);
    assert!(in2 as f64 / n as f64 >= 0.9, "coverage {in2}/{n}");
}

#[test]
fn camera_time_offset_is_estimated_and_corrected() {
    let lag = 0.3 / 500.0;
    let sim =
        simulate(&SimOptions { flights: 1, pulses_per_flight: 15, seed: 9, camera2_lag_s: lag, ..Default::default() });
    let cfg = IngestConfig { estimate_time_offsets: true, ..Default::default() };
    let out = run(&sim, &LaserSource::Log(sim.log.clone()), &cfg);
    let off = out.summary.flights[0].time_offsets.as_ref().unwrap();
    eprintln!("time offsets: {off:?}");
    assert!((off.offsets_s[1] - lag).abs() < 0.06 / 500.0, "offset {} vs {lag}", off.offsets_s[1]);
    assert!((off.offsets_s[1] - lag).abs() < 5.0 * off.errors_s[1] + 1e-6);
    assert!(off.rms_after_px < off.rms_before_px);
}

fn small_sim() -> flight::SimFlight {
    simulate(&SimOptions { flights: 1, pulses_per_flight: 3, seed: 3, ..Default::default() })
}

fn run_err(sim: &flight::SimFlight, tracks: Vec<Observation2d>) -> IngestError {
    ingest(
        &Tracks::Image(tracks),
        Some(&sim.rig),
        &sim.craft,
        &LaserSource::Log(sim.log.clone()),
        &IngestConfig::default(),
    )
    .unwrap_err()
}

#[test]
fn unknown_marker_is_an_error_naming_it() {
    let sim = small_sim();
    let mut t = sim.tracks.clone();
    t[17].marker = "Z9".into();
    let e = run_err(&sim, t);
    assert!(matches!(&e, IngestError::UnknownMarker { marker, .. } if marker == "Z9"), "{e}");
    assert!(e.to_string().contains("Z9") && e.to_string().contains("A1"));
}

#[test]
fn camera_missing_from_the_rig_is_an_error() {
    let sim = small_sim();
    let mut t = sim.tracks.clone();
    t[5].camera = 3;
    let e = run_err(&sim, t);
    assert!(matches!(e, IngestError::CameraMissing { camera: 3, n_cameras: 2, .. }), "{e}");
}

#[test]
fn time_going_backwards_and_duplicated_frames_are_errors() {
    let sim = small_sim();
    let mut t = sim.tracks.clone();
    for o in t.iter_mut().filter(|o| o.frame == 10) {
        o.t_s = 0.001; // frame 10 earlier than frame 9
    }
    let e = run_err(&sim, t);
    assert!(matches!(e, IngestError::TimeBackwards { frame: 10, previous_frame: 9, .. }), "{e}");
    let mut t = sim.tracks.clone();
    for o in t.iter_mut().filter(|o| o.frame == 10) {
        o.t_s = 9.0 / 500.0; // frame 10 duplicates frame 9
    }
    let e = run_err(&sim, t);
    assert!(matches!(e, IngestError::DuplicateFrame { frame: 10, previous_frame: 9, .. }), "{e}");
    let mut t = sim.tracks.clone();
    let dup = t[40].clone();
    t.push(dup);
    let e = run_err(&sim, t);
    assert!(matches!(e, IngestError::DuplicateObservation { camera: Some(_), .. }), "{e}");
    let mut t = sim.tracks.clone();
    t[3].t_s += 1e-4;
    assert!(matches!(run_err(&sim, t), IngestError::InconsistentFrameTime { frame: 0, .. }));
    let mut t = sim.tracks.clone();
    t[3].t_s = f64::NAN;
    assert!(matches!(run_err(&sim, t), IngestError::NonFiniteTime { .. }));
}

/// A marker seen by one camera only is not triangulated (counted); a frame
/// left with fewer than 3 markers has no pose (counted); NaN observations
/// count as missing. The other frames and pulses are unaffected.
#[test]
fn single_camera_markers_and_sparse_frames_are_counted_exclusions() {
    let sim = small_sim();
    let mut t = sim.tracks.clone();
    // Frame 12: camera 2 sees only A1..A2 → 6 markers seen by one camera, 2 triangulated.
    t.retain(|o| !(o.frame == 12 && o.camera == 2 && !["A1", "A2"].contains(&o.marker.as_str())));
    // Frame 13: one camera-2 marker is NaN.
    for o in t.iter_mut().filter(|o| o.frame == 13 && o.camera == 2 && o.marker == "B4") {
        o.u_px = f64::NAN;
    }
    let out = run(
        &flight::SimFlight { tracks: t, ..small_sim() },
        &LaserSource::Log(sim.log.clone()),
        &IngestConfig::default(),
    );
    let s = &out.summary;
    assert_eq!(s.single_camera_markers, 6 + 1);
    assert_eq!(s.missing_observations, 1);
    assert_eq!(s.frames_too_few_markers, 1);
    assert_eq!(s.poses_rejected, 1);
    assert_eq!(s.poses, s.frames - 1);
    assert!(!out.poses.iter().any(|p| p.frame == 12));
    assert_eq!(out.poses.iter().find(|p| p.frame == 13).unwrap().n_markers, 7);
    assert_eq!(out.pulses.len(), 3);
}

/// A label swap (both cameras) and a displaced marker are repaired and counted.
#[test]
fn label_swaps_and_outliers_are_repaired_and_counted() {
    let sim = small_sim();
    let mut t = sim.tracks.clone();
    for o in t.iter_mut().filter(|o| o.frame == 20) {
        if o.marker == "A1" {
            o.marker = "B3".into();
        } else if o.marker == "B3" {
            o.marker = "A1".into();
        }
    }
    for o in t.iter_mut().filter(|o| o.frame == 30 && o.marker == "A2") {
        o.u_px += 25.0;
    }
    let out = run(
        &flight::SimFlight { tracks: t, ..small_sim() },
        &LaserSource::Log(sim.log.clone()),
        &IngestConfig::default(),
    );
    assert_eq!(out.summary.label_swaps, 1, "{}", out.summary);
    assert_eq!(out.summary.outlier_markers, 1, "{}", out.summary);
    let p30 = out.poses.iter().find(|p| p.frame == 30).unwrap();
    assert_eq!(p30.n_markers, 7);
    let (_, _, r, _) = sim.states[30];
    // Seven markers at 0.3 px noise: the attitude is good to ~1.5 mrad (1σ).
    assert!(rotation_angle_between(&p30.rotation, &r) < 1e-2);
    assert!(p30.rms_residual_m < 3.0 * out.summary.median_pose_rms_m);
}

/// A pulse without enough frames on one side is flagged, excluded and counted.
#[test]
fn short_segments_exclude_the_pulse() {
    let sim = small_sim();
    let mut log = sim.log.clone();
    // A spurious pulse 4 ms after the second: the segment between has 1 frame.
    log.insert(2, LaserPulse { flight: 1, t_s: sim.log[1].t_s + 0.004, energy_j: 110.0 });
    let out = ingest(
        &Tracks::Image(sim.tracks.clone()),
        Some(&sim.rig),
        &sim.craft,
        &LaserSource::Log(log),
        &IngestConfig::default(),
    )
    .unwrap();
    assert_eq!(out.summary.pulses_excluded, 2, "{}", out.summary);
    assert!(matches!(out.summary.excluded[0].reason, Exclusion::TooFewFramesAfter { .. }));
    assert!(matches!(out.summary.excluded[1].reason, Exclusion::TooFewFramesBefore { .. }));
    assert_eq!(out.pulses.len(), 2);
    assert!(out.summary.to_string().contains("excluded: flight 1, pulse 2"));
}

#[test]
fn laser_log_and_craft_problems_are_errors() {
    let sim = small_sim();
    let mut log = sim.log.clone();
    log.swap(0, 1);
    let tr = Tracks::Image(sim.tracks.clone());
    let e = ingest(&tr, Some(&sim.rig), &sim.craft, &LaserSource::Log(log), &IngestConfig::default()).unwrap_err();
    assert!(matches!(e, IngestError::Laser { flight: 1, pulse: 2, .. }), "{e}");
    let e = ingest(&tr, None, &sim.craft, &LaserSource::Log(sim.log.clone()), &IngestConfig::default()).unwrap_err();
    assert_eq!(e, IngestError::NoCalibration);
    let mut craft = Craft::paper_hover();
    craft.markers_m.retain(|k, _| k == "A1" || k == "A2");
    let e =
        ingest(&tr, Some(&sim.rig), &craft, &LaserSource::Log(sim.log.clone()), &IngestConfig::default()).unwrap_err();
    assert_eq!(e, IngestError::TemplateTooSmall { found: 2 });
    let e = ingest(
        &tr,
        Some(&sim.rig),
        &sim.craft,
        &LaserSource::RepRate { rep_rate_hz: 0.0, energy_j: 1.0 },
        &IngestConfig::default(),
    )
    .unwrap_err();
    assert!(matches!(e, IngestError::RepRate { .. }));
    let e =
        ingest(&Tracks::Image(vec![]), Some(&sim.rig), &sim.craft, &LaserSource::Log(vec![]), &IngestConfig::default())
            .unwrap_err();
    assert_eq!(e, IngestError::NoTracks);
}

/// 3D tracks skip triangulation; the same checks apply.
#[test]
fn lab_tracks_give_the_same_poses() {
    let sim = simulate(&SimOptions { flights: 1, pulses_per_flight: 3, seed: 3, noise_px: 0.0, ..Default::default() });
    let craft = &sim.craft;
    let mut obs = Vec::new();
    for (i, &(flight, t, r, x)) in sim.states.iter().enumerate() {
        for (name, b) in &craft.markers_m {
            let p = r * (Vector3::from(*b) - Vector3::from(craft.com_m)) + x;
            obs.push(Observation3d {
                flight,
                frame: i as i64,
                t_s: t,
                marker: name.clone(),
                x_m: p.x,
                y_m: p.y,
                z_m: p.z,
            });
        }
    }
    // Frame 5 loses all but two markers.
    obs.retain(|o| o.frame != 5 || ["A1", "B1"].contains(&o.marker.as_str()));
    let out =
        ingest(&Tracks::Lab(obs.clone()), None, craft, &LaserSource::Log(sim.log.clone()), &IngestConfig::default())
            .unwrap();
    assert_eq!(out.summary.frames_too_few_markers, 1);
    for p in &out.poses {
        let (_, _, r, x) = sim.states[p.frame as usize];
        assert!(rotation_angle_between(&p.rotation, &r) < 1e-9);
        assert!((p.com_m - x).norm() < 1e-9);
    }
    // Noise-free: the impulses are exact.
    for (rec, truth) in out.pulses.iter().zip(&sim.truth) {
        for j in 0..3 {
            assert!((rec.dp_n_s[j].value - truth.dp[j]).abs() < 1e-9 * truth.dp.norm());
            assert!((rec.dl_n_m_s[j].value - truth.dl[j]).abs() < 1e-7 * truth.dl.norm());
        }
    }
    obs[0].marker = "nope".into();
    let e = ingest(&Tracks::Lab(obs), None, craft, &LaserSource::Log(sim.log.clone()), &IngestConfig::default())
        .unwrap_err();
    assert!(matches!(e, IngestError::UnknownMarker { .. }));
}

#[test]
fn tables_have_the_documented_columns() {
    let sim = small_sim();
    let out = run(&sim, &LaserSource::Log(sim.log.clone()), &IngestConfig::default());
    let pt = pulse_table(&out.pulses);
    assert_eq!(pt.n_rows(), out.pulses.len());
    for name in [
        "flight",
        "pulse",
        "t_s",
        "energy_J",
        "x_m",
        "y_m",
        "z_m",
        "dp_x_Ns",
        "dp_y_Ns",
        "dp_z_Ns",
        "dL_x_Nms",
        "dL_y_Nms",
        "dL_z_Nms",
        "n_frames_before",
        "n_frames_after",
        "rms_before_m",
        "rms_after_m",
    ] {
        assert!(pt.has(name), "missing {name}");
    }
    for name in fitcoupling::pulses::MEASURED_COLUMNS {
        assert!(pt.has(name) && pt.has(&format!("{name}_err")), "missing {name}");
        let v = pt.f64(name).unwrap();
        let e = pt.f64(&format!("{name}_err")).unwrap();
        assert!(v.iter().chain(&e).all(|x| x.is_finite()), "{name}");
    }
    assert_eq!(pt.f64("c_L_x").unwrap()[0], out.pulses[0].coefficients.c_L_x.value);
    let poses = pose_table(&out.poses);
    let expected =
        ["flight", "frame", "t_s", "x_m", "y_m", "z_m", "theta_x_rad", "theta_y_rad", "rms_residual_m", "n_markers"];
    assert_eq!(poses.names(), expected.map(String::from).as_slice());
    assert_eq!(poses.n_rows(), out.poses.len());
}

#[test]
fn nothing_panics_on_random_garbage() {
    let sim = small_sim();
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    for _ in 0..30 {
        let mut t: Vec<Observation2d> = sim.tracks.iter().take(400).cloned().collect();
        for o in t.iter_mut() {
            match rng.random_range(0..20) {
                0 => o.u_px = f64::NAN,
                1 => o.u_px = 1e300,
                2 => o.v_px = -1e12,
                3 => o.frame = rng.random_range(0..5),
                _ => {}
            }
        }
        let _ = ingest(
            &Tracks::Image(t),
            Some(&sim.rig),
            &sim.craft,
            &LaserSource::Log(sim.log.clone()),
            &IngestConfig::default(),
        );
    }
    let _ = Rotation3::<f64>::identity();
}

/// The progress hook of the main job's bar: each pass reports every flight
/// once, in order, ending at n/n, and the result is the plain ingest's.
#[test]
fn ingest_progress_reports_each_flight_of_each_pass() {
    use fitcoupling::ingest::{IngestPass, ingest_with_progress};
    let sim = simulate(&SimOptions { flights: 3, pulses_per_flight: 6, seed: 5, ..Default::default() });
    let laser = LaserSource::Log(sim.log.clone());
    let tracks = Tracks::Image(sim.tracks.clone());
    let cfg = IngestConfig::default();
    let mut seen = Vec::new();
    let out =
        ingest_with_progress(&tracks, Some(&sim.rig), &sim.craft, &laser, &cfg, &mut |p, d, n| seen.push((p, d, n)))
            .unwrap();
    let want: Vec<_> =
        [IngestPass::Poses, IngestPass::Segments].into_iter().flat_map(|p| (1..=3).map(move |d| (p, d, 3))).collect();
    assert_eq!(seen, want);
    let plain = run(&sim, &laser, &cfg);
    assert_eq!(out.pulses, plain.pulses);
}
