//! Tests of the gravity estimate.

use super::*;
use crate::pose::Pose;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

fn pose(t: f64, p: Vector3<f64>) -> Pose {
    Pose::upright(1, 0, t, p)
}

/// 200 segments of 18 frames at 500 fps (hover_a's), each with its own
/// start and velocity, under `g`, with per-axis noise `sigma`.
fn segments(g: &Vector3<f64>, sigma: f64, seed: u64) -> Vec<Vec<Pose>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let n = Normal::new(0.0, 1.0).unwrap();
    (0..200)
        .map(|s| {
            let x0 = Vector3::new(0.001 * s as f64, -0.002, 0.06);
            let v0 = Vector3::new(0.01, -0.02, 0.2 - 0.001 * s as f64);
            (0..18)
                .map(|i| {
                    let tau = i as f64 / 500.0;
                    let e = Vector3::new(n.sample(&mut rng), n.sample(&mut rng), n.sample(&mut rng)) * sigma;
                    pose(0.04 * s as f64 + tau, x0 + v0 * tau + 0.5 * g * tau * tau + e)
                })
                .collect()
        })
        .collect()
}

fn tilted_g(tx: f64, ty: f64) -> Vector3<f64> {
    -Vector3::new(tx.tan(), ty.tan(), 1.0).normalize() * G0
}

#[test]
fn noise_free_segments_give_the_gravity_vector_exactly() {
    let g = tilted_g(0.003, -0.001);
    let segs = segments(&g, 0.0, 1);
    let refs: Vec<&[Pose]> = segs.iter().map(Vec::as_slice).collect();
    let est = estimate_gravity(&refs, None, 3.0).unwrap();
    assert!((est.g_m_s2 - g).norm() < 1e-9 * G0, "{} vs {g}", est.g_m_s2);
    let t = est.tilt();
    assert!((t.tilt_xy_rad[0] - 0.003).abs() < 1e-9 && (t.tilt_xy_rad[1] + 0.001).abs() < 1e-9, "{t:?}");
    // |g| known: the same direction at that magnitude.
    let known = estimate_gravity(&refs, Some(9.8), 3.0).unwrap();
    assert!((known.g_m_s2 - g.normalize() * 9.8).norm() < 1e-9, "{}", known.g_m_s2);
}

/// Over 300 noisy campaigns the tilt's z-scores against the truth have
/// mean 0 and sd 1 (the reported covariance is the estimate's spread).
#[test]
fn gravity_estimate_errors_are_calibrated() {
    let g = tilted_g(0.002, 0.0);
    let (mut zx, mut zg) = (Vec::new(), Vec::new());
    for seed in 0..300 {
        let segs = segments(&g, 3e-5, seed);
        let refs: Vec<&[Pose]> = segs.iter().map(Vec::as_slice).collect();
        let est = estimate_gravity(&refs, None, 3.0).unwrap();
        let t = est.tilt();
        zx.push((t.tilt_xy_rad[0] - 0.002) / t.tilt_xy_cov[0][0].sqrt());
        zg.push((t.g_m_s2 - G0) / t.g_err_m_s2);
    }
    for (name, z) in [("tilt_x", &zx), ("|g|", &zg)] {
        let m = z.iter().sum::<f64>() / z.len() as f64;
        let sd = (z.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (z.len() - 1) as f64).sqrt();
        assert!(m.abs() < 0.2 && (sd - 1.0).abs() < 0.12, "{name}: mean z {m}, sd z {sd}");
    }
}
