//! The checks against flights whose truth is known in closed form: a
//! hovering craft kicked upwards by g·P at every pulse of a 25 Hz train,
//! filmed at 500 fps with 10 µm of Gaussian noise on the centre of mass.

use std::collections::BTreeSet;

use nalgebra::{Rotation3, Vector3};

use super::*;
use crate::craft::Craft;
use crate::ingest::config::IngestConfig;
use crate::ingest::triangulate::ImageGrid;
use crate::pose::Pose;
use crate::units::G0_M_S2 as G0;

const FPS: f64 = 500.0;
const PERIOD_S: f64 = 0.04;
const NOISE_M: f64 = 1.0e-5;

/// Standard normal draws from a fixed xorshift stream (Box–Muller).
struct Noise(u64);

impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        (-2.0 * self.uniform().ln()).sqrt() * (std::f64::consts::TAU * self.uniform()).cos()
    }
}

/// 0.34 s of a flight with pulses at 0.04 + k·P (Δv_z = g·P each, `pulsed`)
/// or free fall; `time_scale` multiplies the times written (a wrong frame rate).
fn flight(id: u32, pulsed: bool, time_scale: f64, seed: u64) -> (Vec<Pose>, Vec<f64>) {
    let mut noise = Noise(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
    let kicks: Vec<f64> = (0..8).map(|k| 0.04 + k as f64 * PERIOD_S).collect();
    let poses = (0..170)
        .map(|i| {
            let t = i as f64 / FPS;
            let mut p = Vector3::new(0.001 * t, -0.002 * t, 0.06 - 0.5 * G0 * t * t);
            if pulsed {
                for &tk in kicks.iter().filter(|&&tk| tk < t) {
                    p.z += G0 * PERIOD_S * (t - tk);
                }
            }
            let n = Vector3::new(noise.normal(), noise.normal(), noise.normal()) * NOISE_M;
            Pose::upright(id, i, t * time_scale, p + n)
        })
        .collect();
    (poses, kicks)
}

fn cfg() -> IngestConfig {
    IngestConfig::default()
}

fn g() -> Vector3<f64> {
    Vector3::new(0.0, 0.0, -G0)
}

#[test]
fn an_exact_log_passes_and_its_offset_is_within_its_error() {
    let (poses, log) = flight(1, true, 1.0, 1);
    let p = laser_phase(1, &poses, &log, PERIOD_S, &g(), &cfg());
    assert_eq!(p.n_logged, 8);
    assert!(p.offset_err_s > 0.0 && p.offset_err_s < 2e-5, "{p:?}");
    assert!(p.z().abs() < 4.0, "{p:?}");
    assert!(!p.warns() && !p.fails());
    assert!(laser_offset_error(&[p]).is_ok());
}

#[test]
fn a_shifted_log_is_measured_and_a_frame_or_more_is_an_error() {
    let (poses, log) = flight(1, true, 1.0, 2);
    for shift_s in [0.010, -0.002, 7.0e-4, 2.0e-4] {
        let shifted: Vec<f64> = log.iter().map(|t| t + shift_s).collect();
        let p = laser_phase(1, &poses, &shifted, PERIOD_S, &g(), &cfg());
        assert!((p.offset_s - shift_s).abs() < 5.0 * p.offset_err_s, "{shift_s}: {p:?}");
        // 10 ms = 5 frames, 2 ms = 1 frame: errors; 0.7 ms = 0.35 frame, more
        // than half the 1 ms guard: a warning; 0.2 ms: measured, many σ, no warning.
        assert_eq!(p.fails(), shift_s.abs() >= 0.001, "{shift_s}: {p:?}");
        assert_eq!(p.warns(), shift_s == 7.0e-4, "{shift_s}: {p:?}");
        assert!(p.z().abs() > 5.0, "{shift_s}: {p:?}");
        let err = laser_offset_error(std::slice::from_ref(&p));
        match err {
            Err(IngestError::LaserOffset { flights, offset_s, .. }) => {
                assert_eq!(flights.len(), 1);
                assert!((offset_s - shift_s).abs() < 1e-4);
                let msg = IngestError::LaserOffset { flights, of_flights: 1, offset_s, frame_s: 1.0 / FPS }.to_string();
                assert!(msg.contains(&format!("{:+.6} s", -offset_s)), "{msg}");
            }
            Ok(()) => assert!(shift_s.abs() < 0.001),
            Err(e) => panic!("{e}"),
        }
    }
}

#[test]
fn coverage_names_unlogged_untracked_and_motionless_flights() {
    let (p1, log1) = flight(1, true, 1.0, 3);
    let (p2, _) = flight(2, true, 1.0, 4);
    let (p3, log3) = flight(3, false, 1.0, 5);
    let flights: Vec<(u32, &[Pose], &[f64])> = vec![(1, &p1, &log1), (2, &p2, &[]), (3, &p3, &log3)];
    let logged: BTreeSet<u32> = [1, 3, 4].into();
    let c = coverage(&flights, &logged, &g(), &cfg());
    assert_eq!(c.without_log, vec![2]);
    assert_eq!(c.without_tracks, vec![4]);
    assert_eq!(c.without_motion, vec![3]);
    assert!(c.mismatched());
    // The hovering flights leave a parabola thousands of times the noise; free fall ≈ 1.
    let ratio = |f: u32| c.flights.iter().find(|m| m.flight == f).unwrap().ratio;
    assert!(ratio(1) > 1e3 && ratio(2) > 1e3, "{:?}", c.flights);
    assert!(ratio(3) < 1.5, "{:?}", c.flights);
    let all_logged: BTreeSet<u32> = [1].into();
    assert!(!coverage(&flights[..1], &all_logged, &g(), &cfg()).mismatched());
}

#[test]
fn a_wrong_frame_rate_moves_the_free_fit_gravity_many_sigma() {
    let segments = |scale: f64| -> Vec<(u32, Vec<Pose>, Vec<f64>)> {
        (1..=4)
            .map(|f| {
                let (p, log) = flight(f, true, scale, 10 + f as u64);
                let log = log.iter().map(|t| t * scale).collect();
                (f, p, log)
            })
            .collect()
    };
    for (scale, off) in [(1.0, false), (1.05, true)] {
        let fl = segments(scale);
        let per: Vec<(u32, Vec<&[Pose]>)> = fl
            .iter()
            .map(|(f, p, log)| {
                let (r, _) = crate::ingest::segment::split(p, log, cfg().guard_s);
                (*f, r.into_iter().filter(|r| r.len() >= 5).map(|r| &p[r]).collect())
            })
            .collect();
        let c = gravity_check(&per, G0, &cfg()).expect("segments");
        // Times × 1.05 (a frame rate 5% low) make the apparent acceleration g/1.05².
        let expected = if off { G0 / (scale * scale) } else { G0 };
        assert!((c.free_m_s2 - expected).abs() < 5.0 * c.free_err_m_s2, "{c:?}");
        assert_eq!(c.warning().is_some(), off, "{c:?}");
    }
}

#[test]
fn the_craft_file_units_are_checked_against_each_other() {
    let craft = Craft::paper_hover();
    let g = gyration(&craft).expect("the paper's craft is consistent");
    assert!((0.3..3.0).contains(&g.ratio), "{g:?}");
    // Mass in grams: √(J/m) shrinks by √1000.
    let grams = Craft { mass_kg: 1e3 * craft.mass_kg, ..craft.clone() };
    let e = gyration(&grams).unwrap_err();
    assert!(matches!(e, IngestError::Gyration { ratio, .. } if (ratio - g.ratio / 1e3f64.sqrt()).abs() < 1e-9));
    assert!(e.to_string().contains("mass_kg in grams"), "{e}");
}

#[test]
fn a_template_in_mm_is_an_error_and_a_true_one_passes() {
    let craft = Craft::paper_hover();
    let template: Vec<Vector3<f64>> = craft.markers_m.values().map(|p| Vector3::from(*p)).collect();
    let r = Rotation3::from_scaled_axis(Vector3::new(0.1, -0.2, 0.3));
    let frames: Vec<Vector3<f64>> =
        (0..10).flat_map(|i| template.iter().map(move |m| r * m + Vector3::new(0.0, 0.0, 0.01 * i as f64))).collect();
    let ok = template_scale(1, &frames, &template).unwrap().unwrap();
    assert!((ok.scale - 1.0).abs() < 1e-12 && !ok.warns(), "{ok:?}");
    let mm: Vec<Vector3<f64>> = template.iter().map(|m| m * 1e3).collect();
    let e = template_scale(1, &frames, &mm).unwrap_err();
    assert!(matches!(e, IngestError::TemplateScale { scale, .. } if (scale - 1e-3).abs() < 1e-12));
    assert!(e.to_string().contains("markers_m in mm"), "{e}");
}

#[test]
fn one_camera_is_named_up_front() {
    let mut grid = ImageGrid::new(vec![0.0, 0.002], 3, 2);
    for f in 0..2 {
        for m in 0..3 {
            let i = grid.index(f, m, 0);
            grid.uv_px[i] = [100.0, 200.0];
        }
    }
    let e = camera_check(4, &grid, 2, 6, &[]).unwrap_err();
    assert!(matches!(&e, IngestError::NoStereo { flight: 4, cameras_seen, n_cameras: 2 } if cameras_seen == &[1]));
    assert!(e.to_string().contains("camera 1 only"), "{e}");
    let e = camera_check(4, &grid, 2, 0, &[30.0, 40.0, 50.0]).unwrap_err();
    assert!(matches!(e, IngestError::NoTriangulation { median_px, .. } if median_px == 40.0));
    assert!(camera_check(4, &grid, 2, 0, &[0.2, 0.3]).is_ok());
}
