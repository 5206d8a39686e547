//! Step 5 of the chain, per pulse: Δp = m·(v_after − v_before) and
//! ΔL = J_t·(Ω_after − Ω_before), both segment fits evaluated at the pulse
//! time (Eqs. (1), (2)); the geometry (θ, φ, θx, θy, r_s, r_k, r_x, r_y) from
//! the before-fit's state; the coefficients; their errors and the
//! correlations with the previous pulse.
//!
//! **Uncertainties.** Each segment fit's covariance (XᵀX)⁻¹, scaled by the
//! residual variance per lab axis. By default (`pool_variance`) that variance
//! is pooled over all good segments of the flight (the measurement noise is a
//! property of the rig, and pooling gives many degrees of freedom, so that 2σ
//! really covers ≈ 95%); otherwise each segment's own. The before and after
//! fits are independent of each other, but a segment is shared by the pulses
//! on either side of it, which makes their coefficient errors anticorrelated
//! (ρ ≈ −½): each pulse's correlation with the previous one is written in
//! the `<coefficient>_corr_prev` columns, for the fit's generalised least
//! squares. Angle errors come from the rotation-vector
//! covariance through the numerical Jacobian of the angles; errors of
//! s/k-projected values include the φ error. Correlations between the
//! position and attitude fits of one segment are neglected here; the joint
//! covariance of the Cartesian entries (`FitDetail::joint`, [`super::joint`])
//! carries them.

use nalgebra::{Matrix3, Rotation3, Vector3};

use super::segment::SegmentFit;
use crate::craft::Craft;
use crate::geometry::{Attitude, plane_basis, tilt_axis};
use crate::lab::BeamFrame;
use crate::pulses::{Coefficients, FitDetail, Geometry, Measured, MeasuredPulse, Pulse};

/// Angles of the axis n' = exp([δ]×)·n: (θ, φ, θx, θy).
fn angles(n: &Vector3<f64>) -> [f64; 4] {
    let a = Attitude::from_axis(n);
    [a.theta_rad, a.phi_rad, a.theta_x_rad, a.theta_y_rad]
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    a - t * (a / t).round()
}

/// Cov(v) of a segment's centre-of-mass velocity (any time: gravity is
/// known, so only the fitted rates vary), with the per-axis variances `var`.
fn velocity_cov(f: &SegmentFit, var: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::from_fn(|j, _| var[j] * f.com[j].var_rate_unscaled()))
}

/// Cov(Ω) of a segment's Ω = L/J_t. The fitted rates measure the total
/// angular velocity ω; Ω has the transverse part of ω and (J_a/J_t)·(ω·n)
/// along n (the fixed point of the spin iteration):
/// Cov(Ω) = M·diag(var ω)·Mᵀ, M = I + (J_a/J_t − 1)·n·nᵀ.
fn omega_cov(f: &SegmentFit, var: &Vector3<f64>, craft: &Craft) -> Matrix3<f64> {
    let n = f.axis(f.t_ref_s);
    let jt = craft.inertia_transverse_kg_m2;
    let mm = Matrix3::identity() + (craft.inertia_axial_kg_m2 / jt - 1.0) * n * n.transpose();
    let d = Matrix3::from_diagonal(&Vector3::from_fn(|j, _| var[j] * f.att[j].var_rate_unscaled()));
    mm * d * mm.transpose()
}

/// The error correlation of each coupling coefficient of `rec` (order of
/// [`COEFFICIENT_COLUMNS`]) with the same coefficient of `prev`, the pulse
/// before it. The two share the segment `shared` (variances `var`): it is
/// `prev`'s after-fit and `rec`'s before-fit, so
/// Cov(Δp_prev, Δp) = −m²·Cov(v_shared) and Cov(ΔL_prev, ΔL) = −J_t²·Cov(Ω_shared)
/// (ρ ≈ −½ for segments of equal quality). A coefficient c = e·Δ/E with the
/// unit vector e of its component (x̂, s, k, …, at each pulse's own φ) has
/// Cov(c_prev, c) = e_prevᵀ·C·e / (E_prev·E); correlations through the φ
/// errors are neglected, as between position and attitude fits.
pub(super) fn neighbour_correlations(
    prev: &MeasuredPulse,
    rec: &MeasuredPulse,
    shared: &SegmentFit,
    var: &(Vector3<f64>, Vector3<f64>),
    craft: &Craft,
    frame: &BeamFrame,
) -> [f64; 9] {
    let m = craft.mass_kg;
    let jt = craft.inertia_transverse_kg_m2;
    // In the beam frame, where the coefficients are measured.
    let cp = frame.covariance(&velocity_cov(shared, &var.0)) * (-m * m);
    let cl = frame.covariance(&omega_cov(shared, &var.1, craft)) * (-jt * jt);
    // (uses ΔL, unit vector) of each coefficient at azimuth φ.
    let dirs = |phi: f64| {
        let (s, k) = plane_basis(phi);
        let (x, y, z) = (Vector3::x(), Vector3::y(), Vector3::z());
        let t = tilt_axis;
        [
            (false, x),
            (false, y),
            (false, z),
            (false, s),
            (false, k),
            (true, t(&x)),
            (true, t(&y)),
            (true, t(&s)),
            (true, t(&k)),
        ]
    };
    let (dp, dr) = (dirs(prev.geometry.phi_rad.value), dirs(rec.geometry.phi_rad.value));
    let errs = |r: &MeasuredPulse| r.coefficients.to_array().map(|c| c.err);
    let (ep, er) = (errs(prev), errs(rec));
    std::array::from_fn(|i| {
        let c = if dp[i].0 { &cl } else { &cp };
        let cov = (dp[i].1.transpose() * c * dr[i].1)[(0, 0)] / (prev.energy_j * rec.energy_j);
        let rho = cov / (ep[i] * er[i]);
        // |ρ| < 1 holds in theory (each pulse has a second, independent segment);
        // keep rounding from producing the ±1 that the fit refuses.
        if rho.is_finite() { rho.clamp(-1.0 + 1e-12, 1.0 - 1e-12) } else { 0.0 }
    })
}

#[allow(clippy::too_many_arguments)]
pub(super) fn pulse_record(
    flight: u32,
    pulse: u32,
    t: Measured,
    energy_j: f64,
    (before, after): (&SegmentFit, &SegmentFit),
    var_b: (Vector3<f64>, Vector3<f64>),
    var_a: (Vector3<f64>, Vector3<f64>),
    craft: &Craft,
    frame: &BeamFrame,
) -> MeasuredPulse {
    let tp = t.value;
    let var_t = t.err * t.err;
    let m = craft.mass_kg;
    let jt = craft.inertia_transverse_kg_m2;
    // Impulses (Eqs. (1), (2)): both fits at the pulse time, in the beam frame.
    let dv = after.velocity(tp) - before.velocity(tp);
    let dp = frame.vector(&(dv * m));
    let dw = after.omega_rad_per_s - before.omega_rad_per_s;
    let dl = frame.vector(&(dw * jt));
    let dp_cov = frame.covariance(&(velocity_cov(after, &var_a.0) + velocity_cov(before, &var_b.0))) * (m * m);
    let dl_cov =
        frame.covariance(&(omega_cov(after, &var_a.1, craft) + omega_cov(before, &var_b.1, craft))) * (jt * jt);
    let dp_var = dp_cov.diagonal();
    let dl_var = dl_cov.diagonal();
    // State just before the pulse.
    let pos = before.position(tp);
    let vel = before.velocity(tp);
    let pos_var = before.position_var_unscaled(tp).component_mul(&var_b.0) + vel.component_mul(&vel) * var_t;
    let rot = before.rotation(tp);
    let n = rot * Vector3::z();
    let rot_var = before.rotation_var_unscaled(tp).component_mul(&var_b.1)
        + before.omega_rad_per_s.component_mul(&before.omega_rad_per_s) * var_t;
    // The angles are relative to the beam direction (θ, φ, θx, θy in the beam frame).
    let a0 = angles(&frame.vector(&n));
    let h = 1e-7;
    let mut ang_var = [0.0; 4];
    for j in 0..3 {
        let mut d = Vector3::zeros();
        d[j] = h;
        let ap = angles(&frame.vector(&(Rotation3::from_scaled_axis(d) * n)));
        let am = angles(&frame.vector(&(Rotation3::from_scaled_axis(-d) * n)));
        for q in 0..4 {
            let g = wrap(ap[q] - am[q]) / (2.0 * h);
            ang_var[q] += g * g * rot_var[j];
        }
    }
    let [theta, phi, theta_x, theta_y] = a0;
    let var_phi = ang_var[1];
    let (s, k) = plane_basis(phi);
    // The offset from the beam axis, perpendicular to it.
    let pos_b = frame.point(&pos);
    let r = Vector3::new(pos_b.x, pos_b.y, 0.0);
    // A projection q = w·s (or w·k) with var(w_x), var(w_y) and var(φ): ds/dφ = k, dk/dφ = −s.
    let proj = |w: &Vector3<f64>, wc: &Matrix3<f64>, e: &Vector3<f64>, de: &Vector3<f64>| {
        let value = w.dot(e);
        let var = (e.transpose() * wc * e)[(0, 0)] + w.dot(de).powi(2) * var_phi;
        (value, var)
    };
    let pos_cov = frame.covariance(&Matrix3::from_diagonal(&pos_var));
    let ms = |(v, var): (f64, f64), scale: f64| Measured::new(v * scale, var.sqrt() * scale.abs());
    let e = energy_j;
    let r_s = ms(proj(&r, &pos_cov, &s, &k), 1.0);
    let r_k = ms(proj(&r, &pos_cov, &k, &(-s)), 1.0);
    let c_m_s = ms(proj(&dp, &dp_cov, &s, &k), 1.0 / e);
    let c_m_k = ms(proj(&dp, &dp_cov, &k, &(-s)), 1.0 / e);
    // c_L_s = ΔL·(s × ẑ)/E = −ΔL·k/E and c_L_k = ΔL·(k × ẑ)/E = ΔL·s/E.
    let c_l_s = ms(proj(&dl, &dl_cov, &k, &(-s)), -1.0 / e);
    let c_l_k = ms(proj(&dl, &dl_cov, &s, &k), 1.0 / e);
    let mv = |v: f64, var: f64| Measured::new(v, var.sqrt());
    Pulse {
        flight,
        pulse,
        t_s: t,
        energy_j,
        position_m: [mv(pos.x, pos_var.x), mv(pos.y, pos_var.y), mv(pos.z, pos_var.z)],
        geometry: Geometry {
            theta_rad: mv(theta, ang_var[0]),
            phi_rad: mv(phi, ang_var[1]),
            r_s_m: r_s,
            r_k_m: r_k,
            theta_x_rad: mv(theta_x, ang_var[2]),
            theta_y_rad: mv(theta_y, ang_var[3]),
            r_x_m: mv(r.x, pos_cov[(0, 0)]),
            r_y_m: mv(r.y, pos_cov[(1, 1)]),
        },
        dp_n_s: [mv(dp.x, dp_var.x), mv(dp.y, dp_var.y), mv(dp.z, dp_var.z)],
        dl_n_m_s: [mv(dl.x, dl_var.x), mv(dl.y, dl_var.y), mv(dl.z, dl_var.z)],
        coefficients: Coefficients {
            c_m_x: Measured::new(dp.x / e, dp_var.x.sqrt() / e),
            c_m_y: Measured::new(dp.y / e, dp_var.y.sqrt() / e),
            c_m_z: Measured::new(dp.z / e, dp_var.z.sqrt() / e),
            c_m_s,
            c_m_k,
            c_L_x: Measured::new(-dl.y / e, dl_var.y.sqrt() / e),
            c_L_y: Measured::new(dl.x / e, dl_var.x.sqrt() / e),
            c_L_s: c_l_s,
            c_L_k: c_l_k,
        },
        detail: FitDetail {
            corr_prev: [0.0; 9],
            n_frames_before: before.n_frames,
            n_frames_after: after.n_frames,
            rms_before_m: before.rms_m,
            rms_after_m: after.rms_m,
            rms_before_rad: before.rms_rad,
            rms_after_rad: after.rms_rad,
            joint: None,
        },
    }
}
