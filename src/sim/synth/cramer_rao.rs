//! The expected precision of a synthetic experiment (fixture sizing): a
//! Cramér–Rao style estimate of the per-pulse impulses and the plane-model
//! slopes from the scene geometry and the pixel noise alone.

use nalgebra::Vector3;
use serde::Serialize;

use super::render::visible_markers;
use super::truth::SynthTruth;
use super::{SynthError, invalid};
use crate::camera::Dlt;

// ---------------------------------------------------------------------------
// Expected precision (fixture sizing)
// ---------------------------------------------------------------------------

/// The expected precision of the per-pulse impulses and of the plane-model
/// slopes, from the scene geometry and the pixel noise alone (a Cramér–Rao
/// style estimate; see `docs/synthetic.md`).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[allow(non_snake_case)]
pub struct PrecisionEstimate {
    pub n_pulses: usize,
    /// Median 1σ of c_m_s and c_L_s of one pulse from the tracking noise.
    pub sigma_c_m_s: f64,
    pub sigma_c_L_s: f64,
    /// rms of θ and r_s over the pulses, rad and m.
    pub rms_theta_rad: f64,
    pub rms_r_s_m: f64,
    /// Covariance of [b_θ^(m,s), b_s^(m,s), b_θ^(L,s), b_s^(L,s)] of a
    /// weighted linear fit with the truth's widths held fixed.
    pub slope_covariance: [[f64; 4]; 4],
    pub slope_stderr: [f64; 4],
}

/// d(u, v)/d(lab point) of a DLT camera.
fn dlt_jacobian(d: &Dlt, p: &Vector3<f64>) -> nalgebra::Matrix2x3<f64> {
    let l = &d.0;
    let w = l[8] * p.x + l[9] * p.y + l[10] * p.z + 1.0;
    let (u, v) = d.project(p);
    nalgebra::Matrix2x3::new(
        (l[0] - u * l[8]) / w,
        (l[1] - u * l[9]) / w,
        (l[2] - u * l[10]) / w,
        (l[4] - v * l[8]) / w,
        (l[5] - v * l[9]) / w,
        (l[6] - v * l[10]) / w,
    )
}

/// Expected precision of an experiment's slopes: for each ballistic segment
/// the Fisher information of the linear and angular velocity from every
/// visible marker of every frame (pose parameters: centre of mass and a small
/// rotation; velocities from the lever arm t − t̄ of each frame), the
/// per-pulse impulse covariance as the sum of the segments before and after
/// the pulse, and a weighted linear least-squares fit of c_m_s and c_L_s to
/// (θ, r_s, r_k) with the Lorentz widths of the truth held fixed. Neither the
/// correlation of neighbouring pulses (they share a segment) nor the errors
/// of θ and r, nor the fit of the widths are included, so real fits scatter
/// somewhat more.
pub fn precision_estimate(truth: &SynthTruth, dlts: &[Dlt]) -> Result<PrecisionEstimate, SynthError> {
    use nalgebra::{Matrix6, Vector6};
    let scene = &truth.config.scene;
    let markers = truth.markers();
    let com = Vector3::from(truth.craft.com_m);
    let cams = &truth.cameras;
    let sig2 = scene.pixel_noise_px.max(1e-12).powi(2);
    let m = truth.craft.mass_kg;
    let jt = truth.craft.inertia_transverse_kg_m2;
    let plane = truth.coefficients.coupling_model().plane.unwrap_or_default();
    // Rows of the two fits: (jacobian row, value variance).
    let mut rows_m: Vec<([f64; 2], f64)> = Vec::new();
    let mut rows_l: Vec<([f64; 2], f64)> = Vec::new();
    let (mut sm, mut sl) = (Vec::new(), Vec::new());
    let (mut th2, mut rs2) = (0.0, 0.0);
    for f in &truth.flights {
        let path = truth.flight_path(f.flight)?;
        // Segment boundaries in the files' clock.
        let mut bounds = vec![0.0];
        bounds.extend(f.pulses.iter().map(|p| p.t_s));
        bounds.push(f.t_end_s);
        let mut seg_cov = Vec::with_capacity(bounds.len() - 1);
        for w in bounds.windows(2) {
            let (a, b) = (w[0], w[1]);
            let i0 = (a * scene.fps_hz).ceil() as i64;
            let i1 = ((b * scene.fps_hz) - 1e-9).ceil() as i64;
            let times: Vec<f64> = (i0..i1).map(|i| i as f64 / scene.fps_hz).collect();
            if times.len() < 3 {
                seg_cov.push(None);
                continue;
            }
            let tbar = times.iter().sum::<f64>() / times.len() as f64;
            let mut info = Matrix6::<f64>::zeros();
            for &t in &times {
                for (j, cam) in cams.iter().enumerate() {
                    let pose = path.state_at(t + scene.time_offsets_s[j]).pose();
                    for (mi, _) in visible_markers(cam, &markers, &com, &pose, scene.visibility_cos_min) {
                        let q = pose.orientation * (markers[mi].body_m - com);
                        let p = pose.com_m + q;
                        let jp = dlt_jacobian(&dlts[j], &p);
                        // d p / d(c, δ) = [I, −[q]×], times the lever arm for velocities.
                        let qx = q.cross_matrix();
                        let mut jj = nalgebra::Matrix2x6::<f64>::zeros();
                        jj.fixed_view_mut::<2, 3>(0, 0).copy_from(&jp);
                        jj.fixed_view_mut::<2, 3>(0, 3).copy_from(&(-(jp * qx)));
                        let jj = jj * (t - tbar);
                        info += jj.transpose() * jj / sig2 * (1.0 - scene.drop_prob);
                    }
                }
            }
            seg_cov.push(info.try_inverse());
        }
        for (k, p) in f.pulses.iter().enumerate() {
            let (Some(Some(cb)), Some(Some(ca))) = (seg_cov.get(k), seg_cov.get(k + 1)) else { continue };
            let c: Matrix6<f64> = cb + ca;
            let (s, kv) = crate::geometry::plane_basis(p.geometry.phi_rad);
            let e = p.energy_j;
            let vs = Vector6::new(s.x, s.y, s.z, 0.0, 0.0, 0.0);
            let wk = Vector6::new(0.0, 0.0, 0.0, kv.x, kv.y, kv.z);
            let var_m = (vs.transpose() * c * vs)[(0, 0)] * (m / e).powi(2);
            let var_l = (wk.transpose() * c * wk)[(0, 0)] * (jt / e).powi(2);
            let (th, rs, rk) = (p.geometry.theta_rad, p.geometry.r_s_m, p.geometry.r_k_m);
            let dm = |f: &crate::coupling::PlaneField| {
                let d = crate::coupling::lorentz(th, f.sigma_theta)
                    * crate::coupling::lorentz(rs, f.sigma_s)
                    * crate::coupling::lorentz(rk, f.sigma_k);
                [th / d, rs / d]
            };
            rows_m.push((dm(&plane.c_m_s), var_m));
            rows_l.push((dm(&plane.c_L_s), var_l));
            sm.push(var_m.sqrt());
            sl.push(var_l.sqrt());
            th2 += th * th;
            rs2 += rs * rs;
        }
    }
    let n = rows_m.len();
    if n < 3 {
        return Err(invalid("flights", "at least three pulses with recorded segments", n));
    }
    let fit_cov = |rows: &[([f64; 2], f64)]| -> Result<nalgebra::Matrix2<f64>, SynthError> {
        let mut a = nalgebra::Matrix2::<f64>::zeros();
        for (j, var) in rows {
            let v = nalgebra::Vector2::new(j[0], j[1]);
            a += v * v.transpose() / *var;
        }
        a.try_inverse().ok_or_else(|| invalid("pulses", "a range of θ and r_s that constrains the slopes", "none"))
    };
    let cm = fit_cov(&rows_m)?;
    let cl = fit_cov(&rows_l)?;
    let mut cov = [[0.0; 4]; 4];
    for i in 0..2 {
        for j in 0..2 {
            cov[i][j] = cm[(i, j)];
            cov[2 + i][2 + j] = cl[(i, j)];
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    Ok(PrecisionEstimate {
        n_pulses: n,
        sigma_c_m_s: median(&mut sm),
        sigma_c_L_s: median(&mut sl),
        rms_theta_rad: (th2 / n as f64).sqrt(),
        rms_r_s_m: (rs2 / n as f64).sqrt(),
        slope_covariance: cov,
        slope_stderr: [cov[0][0].sqrt(), cov[1][1].sqrt(), cov[2][2].sqrt(), cov[3][3].sqrt()],
    })
}
