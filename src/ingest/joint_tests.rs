//! The Jacobians of the pulse model against central differences of
//! [`measure`], and the covariance blocks against their definition.

use nalgebra::{Matrix2, Matrix6, Rotation3, SMatrix, SVector, Vector3};

use super::*;
use crate::ingest::segments::SegmentSummary;

/// A segment with a tilted, rotating axis and a correlated residual
/// covariance (a random SPD matrix from a fixed generator).
fn segment(t_ref_s: f64, seed: u64) -> SegmentSummary {
    let mut x = seed as f64 * 0.37 + 0.1;
    let mut next = || {
        x = (x * 7.3 + 0.41).fract();
        x - 0.5
    };
    let rotation = Rotation3::from_scaled_axis(Vector3::new(0.08 * next(), 0.08 * next(), 1.5 * next()));
    let rho = rotation.scaled_axis();
    let mut state = [0.0; 12];
    let vals = [
        0.003 * next(),
        0.003 * next(),
        0.06 + 0.01 * next(),
        0.02 * next(),
        0.02 * next(),
        0.3 * next(),
        rho.x,
        rho.y,
        rho.z,
        2.0 * next(),
        2.0 * next(),
        0.5 * next(),
    ];
    state.copy_from_slice(&vals);
    let a = Matrix6::from_fn(|_, _| next());
    let scale = Matrix6::from_diagonal(&nalgebra::Vector6::new(1e-5, 1e-5, 1e-5, 1e-3, 1e-3, 1e-3));
    let residual_cov = scale * (a * a.transpose() + Matrix6::identity()) * scale;
    let n = rotation * Vector3::z();
    SegmentSummary {
        flight: 1,
        segment: seed as u32,
        t_ref_s,
        t_first_s: t_ref_s - 0.018,
        t_last_s: t_ref_s + 0.018,
        n_frames: 19,
        good: true,
        state,
        rotation,
        spin_rel_rad_per_s: 0.0,
        residual_cov,
        residual_dof: 300,
        design_cov: Matrix2::new(1.0 / 19.0, 0.0, 0.0, 1.0 / 0.0023),
        spin_map: nalgebra::Matrix3::identity() + 0.2 * n * n.transpose(),
        gravity_m_s2: [0.01, -0.02, -9.80665],
        gravity_response: [-0.5 * 0.0023 / 19.0, 1e-5],
        rms_m: 1e-5,
        rms_rad: 1e-3,
    }
}

fn inputs() -> PulseInputs {
    PulseInputs { t_s: 0.52, energy_j: 110.0, mass_kg: 0.07, inertia_transverse_kg_m2: 1e-4 }
}

#[test]
fn jacobians_match_central_differences_of_the_model() {
    let (b, a, p) = (segment(0.50, 1), segment(0.54, 2), inputs());
    let (aj, bj, c) = jacobians(&b, &p);
    let zero = SVector::<f64, 12>::zeros();
    let steps = [1e-6, 1e-6, 1e-6, 1e-5, 1e-5, 1e-5, 1e-6, 1e-6, 1e-6, 1e-5, 1e-5, 1e-5];
    for j in 0..12 {
        let mut d = zero;
        d[j] = steps[j];
        let fd_b = (measure(&b, &a, &p, &d, &zero, 0.0) - measure(&b, &a, &p, &(-d), &zero, 0.0)) / (2.0 * steps[j]);
        let fd_a = (measure(&b, &a, &p, &zero, &d, 0.0) - measure(&b, &a, &p, &zero, &(-d), 0.0)) / (2.0 * steps[j]);
        for i in 0..8 {
            assert!(
                (fd_b[i] - aj[(i, j)]).abs() <= 1e-7 * (1.0 + aj[(i, j)].abs()),
                "A[{i}][{j}]: {} vs {}",
                fd_b[i],
                aj[(i, j)]
            );
            assert!(
                (fd_a[i] - bj[(i, j)]).abs() <= 1e-7 * (1.0 + bj[(i, j)].abs()),
                "B[{i}][{j}]: {} vs {}",
                fd_a[i],
                bj[(i, j)]
            );
        }
    }
    let h = 1e-7;
    let fd_t = (measure(&b, &a, &p, &zero, &zero, h) - measure(&b, &a, &p, &zero, &zero, -h)) / (2.0 * h);
    for i in 0..8 {
        assert!((fd_t[i] - c[i]).abs() <= 1e-6 * (1.0 + c[i].abs()), "c[{i}]: {} vs {}", fd_t[i], c[i]);
    }
    // θ moves by −1 per unit rotation about the other axis (y for θx): a
    // check of the sign convention θx = atan2(−n_x, n_z) at small tilt.
    assert!((aj[(0, 7)] + 1.0).abs() < 0.05 && (aj[(1, 6)] - 1.0).abs() < 0.05, "{} {}", aj[(0, 7)], aj[(1, 6)]);
}

#[test]
fn left_jacobian_linearises_the_exponential() {
    let rho = Vector3::new(0.3, -0.2, 0.5);
    let d = Vector3::new(1e-6, 2e-6, -1.5e-6);
    let lhs = Rotation3::from_scaled_axis(rho + d);
    let rhs = Rotation3::from_scaled_axis(left_jacobian(&rho) * d) * Rotation3::from_scaled_axis(rho);
    assert!((lhs.matrix() - rhs.matrix()).norm() < 1e-11);
    assert!((left_jacobian(&Vector3::new(1e-8, 0.0, 0.0)) - nalgebra::Matrix3::identity()).norm() < 1e-8);
}

/// The blocks are those of the linear map: Cov(m_k) = A·S_b·Aᵀ + B·S_a·Bᵀ
/// (+ c·cᵀ·σ_t²), the lag-1 block A_k·S_k·B_{k−1}ᵀ, checked against a
/// sampled covariance of the linearised model of three pulses and four
/// segments; the assembled 24×24 matrix is positive definite.
#[test]
fn blocks_are_the_linear_maps_of_the_segment_covariances() {
    let segs: Vec<SegmentSummary> = (0..4).map(|i| segment(0.46 + 0.04 * i as f64, 10 + i)).collect();
    let ts = [0.48, 0.52, 0.56];
    let es = [100.0, 120.0, 95.0];
    let p = |k: usize| PulseInputs { t_s: ts[k], energy_j: es[k], ..inputs() };
    let var_t = 1e-10;
    let j: Vec<JointCov> =
        (0..3).map(|k| joint_cov(&segs[k], &segs[k + 1], &p(k), var_t, (k > 0).then(|| es[k - 1]), true)).collect();
    let mut big = SMatrix::<f64, 24, 24>::zeros();
    for k in 0..3 {
        let (aj, bj, c) = jacobians(&segs[k], &p(k));
        let want =
            aj * segs[k].cov() * aj.transpose() + bj * segs[k + 1].cov() * bj.transpose() + c * c.transpose() * var_t;
        for r in 0..8 {
            for s in 0..8 {
                let scale = (want[(r, r)] * want[(s, s)]).sqrt();
                assert!((j[k].cov[r][s] - want[(r, s)]).abs() <= 1e-12 * scale, "pulse {k} ({r}, {s})");
                big[(8 * k + r, 8 * k + s)] = j[k].cov[r][s];
                if k > 0 {
                    big[(8 * k + r, 8 * (k - 1) + s)] = j[k].cov_prev[r][s];
                    big[(8 * (k - 1) + s, 8 * k + r)] = j[k].cov_prev[r][s];
                }
            }
        }
        if k > 0 {
            let (_, bprev, _) = jacobians(&segs[k - 1], &p(k - 1));
            let want = aj * segs[k].cov() * bprev.transpose();
            for r in 0..8 {
                for s in 0..8 {
                    let scale = (j[k].cov[r][r] * j[k - 1].cov[s][s]).sqrt();
                    assert!((j[k].cov_prev[r][s] - want[(r, s)]).abs() <= 1e-12 * scale, "lag ({r}, {s})");
                }
            }
        }
    }
    assert!(j[0].cov_prev.iter().flatten().all(|v| *v == 0.0));
    let d = SMatrix::<f64, 24, 24>::from_diagonal(&big.diagonal().map(|v| 1.0 / v.sqrt()));
    let corr = d * big * d;
    let min_eig = corr.symmetric_eigenvalues().min();
    assert!(min_eig > 1e-6, "smallest eigenvalue of the correlation matrix {min_eig:e}");
}

/// Each segment covariance is Σ ⊗ (XᵀX)⁻¹ with the Ω rows mapped: the
/// variance of a position value is Σ_xx/n, of a rate Σ/Στ², and the
/// position–rotation cross terms are Σ's.
#[test]
fn the_state_covariance_is_the_kronecker_product() {
    let mut s = segment(0.5, 3);
    s.spin_map = nalgebra::Matrix3::identity();
    let c = s.cov();
    let (n, s2) = (19.0, 0.0023);
    for i in 0..3 {
        for j in 0..3 {
            let sig = |a: usize, b: usize| s.residual_cov[(a, b)];
            assert!((c[(i, j)] - sig(i, j) / n).abs() < 1e-12 * sig(i, i) / n);
            assert!((c[(3 + i, 3 + j)] - sig(i, j) / s2).abs() < 1e-12 * sig(i, i) / s2);
            assert!((c[(i, 6 + j)] - sig(i, 3 + j) / n).abs() < 1e-12 * (sig(i, i) * sig(3 + j, 3 + j)).sqrt() / n);
            assert!(
                (c[(9 + i, 3 + j)] - sig(3 + i, j) / s2).abs() < 1e-12 * (sig(j, j) * sig(3 + i, 3 + i)).sqrt() / s2
            );
            assert_eq!(c[(i, 3 + j)], 0.0, "centred τ: value and rate are uncorrelated");
        }
    }
}

/// The frame sensitivity's closed forms: θ by −a, r by z·a − d, the
/// impulses by the rotation of their z parts, and the gravity term only
/// where gravity turns with the frame.
#[test]
fn frame_sensitivity_has_the_closed_forms() {
    let (b, a, p) = (segment(0.50, 1), segment(0.54, 2), inputs());
    let free = frame_sensitivity(&b, &a, &p, false);
    let tied = frame_sensitivity(&b, &a, &p, true);
    assert!((free[0][0] + 1.0).abs() < 1e-2 && (free[1][1] + 1.0).abs() < 1e-2);
    let tau = p.t_s - b.t_ref_s;
    let z = b.state[2] + b.state[5] * tau + 0.5 * b.gravity_m_s2[2] * tau * tau;
    assert!((free[2][0] - z).abs() < 1e-15 && (free[3][1] - z).abs() < 1e-15);
    assert_eq!((free[2][2], free[3][3], free[2][3], free[3][2]), (-1.0, -1.0, 0.0, 0.0));
    let dp_z = p.mass_kg * (a.state[5] - b.state[5] + b.gravity_m_s2[2] * (b.t_ref_s - a.t_ref_s));
    assert!((free[4][0] - dp_z / p.energy_j).abs() < 1e-15);
    let dl_z = p.inertia_transverse_kg_m2 * (a.state[11] - b.state[11]);
    assert!((free[7][0] - dl_z / p.energy_j).abs() < 1e-18 && (free[6][1] + dl_z / p.energy_j).abs() < 1e-18);
    let g = 9.80665f64.hypot(0.01f64.hypot(0.02));
    let want_r = g * (b.gravity_response[0] + b.gravity_response[1] * tau + 0.5 * tau * tau);
    assert!((tied[2][0] - free[2][0] - want_r).abs() < 1e-12);
    let vel = |s: &SegmentSummary, tau: f64| s.gravity_response[1] + tau;
    let want_v = g * p.mass_kg * (vel(&a, p.t_s - a.t_ref_s) - vel(&b, tau)) / p.energy_j;
    assert!((tied[4][0] - free[4][0] - want_v).abs() < 1e-12);
    for (i, row) in tied.iter().enumerate() {
        if !(2..6).contains(&i) {
            assert_eq!(row, &free[i]);
        }
    }
}
