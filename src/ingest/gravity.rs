//! The gravity vector of a campaign: given, or estimated jointly over all
//! free-flight segments, and the lab tilt it implies ([`crate::lab::LabTilt`]).
//! The frames (calibration, beam) are described in [`crate::lab`].
//!
//! **Why carry g through the fits** rather than rotate the poses into a
//! gravity-aligned frame: the paper's frame is the beam's, not gravity's, so
//! one rotation (calibration → beam) is needed anyway; rotating the poses
//! first would add a second one and move the per-axis residual variances out
//! of the frame in which the triangulation noise was pooled. With **g** in
//! the parabola, x_j − g_j·τ²/2 stays linear in (x₀, v) per axis, the fits
//! cost the same, and for a level frame (**g** = (0, 0, −g₀)) the numbers are
//! bit-identical to the scalar-gravity fits.
//!
//! **Gravity estimate** ([`estimate_gravity`]): every segment s between
//! pulses obeys x(τ) = x₀ₛ + vₛ·τ + **g**·τ²/2 with one **g** for all segments
//! of all flights. Eliminating each segment's (x₀ₛ, vₛ) by regressing on
//! [1, τ] within the segment (τ centred) leaves q̃ = τ²/2 − â − b̂τ and
//! ỹ = x − (line fit), and **g** = Σ q̃·ỹ / Σ q̃² — a linear least-squares fit
//! of three numbers (|g| fitted) with Cov(**g**) = S / Σ q̃², S the pooled
//! 3×3 residual covariance (dof N − 2·n_seg − 3). With |g| known (the
//! default, g₀: an error δg of a fitted |g| shifts every Δv_z by δg/f, and
//! the free fit's σ(|g|)/|g| ≈ 6e-4 on hover_a is 30× c_m_z's own error),
//! the direction is kept and scaled to it (its covariance projected
//! perpendicular to **g**); the free |g| is still reported, as a check of
//! the calibration's scale. Segments whose RMS exceeds
//! `max_rms_ratio` × the pooled RMS are dropped and the fit repeated once.
//! The tilt of the calibration frame is the angle between the up, −ĝ, and
//! its z: (tilt_x, tilt_y) = (atan2(u_x, u_z), atan2(u_y, u_z)), the lab's
//! true up leaning towards +x by tilt_x.

use nalgebra::{Matrix2, Matrix3, Vector3};

use crate::lab::{BeamAxis, LabTilt};
use crate::pose::Pose;
use crate::units::G0_M_S2 as G0;

/// The gravity vector of a campaign, estimated or given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GravityEstimate {
    /// Free-fall acceleration in the calibration frame, m/s².
    pub g_m_s2: Vector3<f64>,
    /// Its covariance, (m/s²)² (zero when given).
    pub cov: Matrix3<f64>,
    /// Segments and frames that entered the estimate (0 when given).
    pub n_segments: usize,
    pub n_frames: usize,
    /// |g| was fixed (known), only the direction estimated.
    pub magnitude_known: bool,
    /// |g| of the free fit (a check of the calibration's scale) and its 1σ, m/s².
    pub fitted_magnitude_m_s2: f64,
    pub fitted_magnitude_err_m_s2: f64,
    /// Given (`--gravity`, `lab.json`), not estimated.
    pub given: bool,
}

impl GravityEstimate {
    /// A given gravity vector.
    pub fn given(g_m_s2: Vector3<f64>) -> Self {
        GravityEstimate {
            g_m_s2,
            cov: Matrix3::zeros(),
            n_segments: 0,
            n_frames: 0,
            magnitude_known: true,
            given: true,
            fitted_magnitude_m_s2: g_m_s2.norm(),
            fitted_magnitude_err_m_s2: 0.0,
        }
    }

    /// The unit up vector, −ĝ.
    pub fn up(&self) -> Vector3<f64> {
        -self.g_m_s2.normalize()
    }

    /// The tilt angles and their errors (numerical Jacobian of the angles in **g**).
    pub fn tilt(&self) -> LabTilt {
        let angles = |g: &Vector3<f64>| {
            let u = -g.normalize();
            [u.x.atan2(u.z), u.y.atan2(u.z), u.z.clamp(-1.0, 1.0).acos()]
        };
        let a0 = angles(&self.g_m_s2);
        let h = 1e-6 * self.g_m_s2.norm();
        let mut jac = [[0.0; 3]; 3];
        for j in 0..3 {
            let mut d = Vector3::zeros();
            d[j] = h;
            let (ap, am) = (angles(&(self.g_m_s2 + d)), angles(&(self.g_m_s2 - d)));
            for q in 0..3 {
                jac[q][j] = (ap[q] - am[q]) / (2.0 * h);
            }
        }
        let cov_of = |a: usize, b: usize| {
            let mut s = 0.0;
            for i in 0..3 {
                for k in 0..3 {
                    s += jac[a][i] * self.cov[(i, k)] * jac[b][k];
                }
            }
            s
        };
        let txy = Matrix2::new(cov_of(0, 0), cov_of(0, 1), cov_of(1, 0), cov_of(1, 1));
        // The total tilt's σ: along the tilt direction (its Jacobian is
        // singular at zero tilt; there the mean of the two variances).
        let tilt_var = if a0[2] > 1e-9 {
            let e = nalgebra::Vector2::new(a0[0], a0[1]).normalize();
            (e.transpose() * txy * e)[(0, 0)]
        } else {
            0.5 * txy.trace()
        };
        LabTilt {
            tilt_xy_rad: [a0[0], a0[1]],
            tilt_xy_cov: [[txy[(0, 0)], txy[(0, 1)]], [txy[(1, 0)], txy[(1, 1)]]],
            tilt_rad: a0[2],
            tilt_err_rad: tilt_var.max(0.0).sqrt(),
            g_m_s2: self.fitted_magnitude_m_s2,
            g_err_m_s2: self.fitted_magnitude_err_m_s2,
        }
    }
}

/// Per-segment sums of the gravity regression: Σq̃², Σq̃·ỹ and the line-fit
/// residuals of y (for the residuals about the joint fit).
struct SegmentSums {
    qq: f64,
    qy: Vector3<f64>,
    q: Vec<f64>,
    y: Vec<Vector3<f64>>,
}

fn segment_sums(poses: &[Pose]) -> Option<SegmentSums> {
    let n = poses.len();
    if n < 4 {
        return None;
    }
    let t_ref = poses.iter().map(|p| p.t_s).sum::<f64>() / n as f64;
    let tau: Vec<f64> = poses.iter().map(|p| p.t_s - t_ref).collect();
    let s2: f64 = tau.iter().map(|t| t * t).sum();
    if !(s2 > 0.0 && s2.is_finite()) {
        return None;
    }
    // Residualise f against [1, τ] (τ centred: the two columns are orthogonal).
    let resid = |f: &dyn Fn(usize) -> f64| -> Vec<f64> {
        let mean = (0..n).map(f).sum::<f64>() / n as f64;
        let slope = (0..n).map(|i| tau[i] * f(i)).sum::<f64>() / s2;
        (0..n).map(|i| f(i) - mean - slope * tau[i]).collect()
    };
    let q = resid(&|i| 0.5 * tau[i] * tau[i]);
    let yj: Vec<Vec<f64>> = (0..3).map(|j| resid(&|i| poses[i].com_m[j])).collect();
    let y: Vec<Vector3<f64>> = (0..n).map(|i| Vector3::new(yj[0][i], yj[1][i], yj[2][i])).collect();
    let qq = q.iter().map(|v| v * v).sum();
    let qy = q.iter().zip(&y).map(|(a, b)| b * *a).sum();
    Some(SegmentSums { qq, qy, q, y })
}

/// Estimate the gravity vector jointly over `segments` (each the poses of one
/// free-flight segment, ≥ 4 frames; see the module doc). `known_magnitude`
/// fixes |g|. `None` when fewer than 2 usable segments.
pub fn estimate_gravity(
    segments: &[&[Pose]],
    known_magnitude: Option<f64>,
    max_rms_ratio: f64,
) -> Option<GravityEstimate> {
    let sums: Vec<SegmentSums> = segments.iter().filter_map(|s| segment_sums(s)).collect();
    let mut use_seg = vec![true; sums.len()];
    let mut result = None;
    for pass in 0..2 {
        let (mut qq, mut qy, mut nf, mut ns) = (0.0, Vector3::zeros(), 0usize, 0usize);
        for (s, _) in sums.iter().zip(&use_seg).filter(|(_, u)| **u) {
            qq += s.qq;
            qy += s.qy;
            nf += s.q.len();
            ns += 1;
        }
        let dof = nf as f64 - 2.0 * ns as f64 - 3.0;
        if ns < 2 || qq.is_nan() || qq <= 0.0 || dof < 1.0 {
            return result;
        }
        let g = qy / qq;
        let mut scatter = Matrix3::zeros();
        let mut seg_ms = Vec::with_capacity(sums.len());
        for s in &sums {
            let mut ss = 0.0;
            for (q, y) in s.q.iter().zip(&s.y) {
                let e = y - g * *q;
                ss += e.norm_squared();
                if use_seg[seg_ms.len()] {
                    scatter += e * e.transpose();
                }
            }
            seg_ms.push(ss / s.q.len() as f64);
        }
        let s_cov = scatter / dof;
        let mut cov = s_cov / qq;
        let mut g_out = g;
        let gh0 = g.normalize();
        let free = (g.norm(), (gh0.transpose() * cov * gh0)[(0, 0)].max(0.0).sqrt());
        if let Some(m) = known_magnitude {
            let gh = g.normalize();
            let p = Matrix3::identity() - gh * gh.transpose();
            let k = m / g.norm();
            cov = p * cov * p.transpose() * (k * k);
            g_out = gh * m;
        }
        result = Some(GravityEstimate {
            g_m_s2: g_out,
            cov,
            n_segments: ns,
            n_frames: nf,
            magnitude_known: known_magnitude.is_some(),
            given: false,
            fitted_magnitude_m_s2: free.0,
            fitted_magnitude_err_m_s2: free.1,
        });
        if pass == 0 {
            let limit = max_rms_ratio * s_cov.trace().sqrt();
            let before = use_seg.iter().filter(|u| **u).count();
            for (u, ms) in use_seg.iter_mut().zip(&seg_ms) {
                *u = ms.sqrt() <= limit;
            }
            if use_seg.iter().filter(|u| **u).count() == before {
                break;
            }
        }
    }
    result
}

/// The angle between the beam direction and the up −ĝ, rad.
pub fn beam_gravity_angle(beam: &BeamAxis, gravity: &GravityEstimate) -> f64 {
    beam.direction.dot(&gravity.up()).clamp(-1.0, 1.0).acos()
}

/// How the ingest gets the gravity vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GravitySetting {
    /// Estimated from the campaign's free-flight segments (the default);
    /// `magnitude_m_s2` fixes |g| (default g₀; `None`: fitted).
    Estimate { magnitude_m_s2: Option<f64> },
    /// Given: the free-fall acceleration in the calibration frame, m/s².
    Given(Vector3<f64>),
}

impl Default for GravitySetting {
    /// The direction estimated, |g| = g₀.
    fn default() -> Self {
        GravitySetting::Estimate { magnitude_m_s2: Some(G0) }
    }
}

impl GravitySetting {
    /// The vector to start from (the phase search before the estimate): the
    /// given one, or straight down at the known magnitude or g₀.
    pub fn nominal(&self) -> Vector3<f64> {
        match self {
            GravitySetting::Given(g) => *g,
            GravitySetting::Estimate { magnitude_m_s2 } => Vector3::new(0.0, 0.0, -magnitude_m_s2.unwrap_or(G0)),
        }
    }
}

#[cfg(test)]
#[path = "gravity_tests.rs"]
mod tests;
