//! The four Eq. (18) plane fields as one lab-frame model of a pulse, with
//! Cartesian latent regressors and analytic Jacobians.
//!
//! The latent state of a pulse is ξ = (θx, θy, r_x, r_y) in the beam frame
//! (`docs/conventions.md`). With t = (tan θx, tan θy) and ρ = |t|:
//!
//! * θ = atan ρ, s = t/ρ, k = ẑ × s = (−s_y, s_x) (the plane of inclination
//!   of the *latent* tilt; s = x̂ at ρ = 0), r_s = r·s, r_k = r·k;
//! * each field F ∈ (c_m_s, c_L_s, c_m_k, c_L_k) is Eq. (18),
//!   f_F = (b_θ·θ + b_s·r_s + b_k·r_k)/((1+u_θθ²)(1+u_s r_s²)(1+u_k r_k²)),
//!   u = 1/σ² ≥ 0;
//! * the lab-frame lateral vectors are (c_m_x, c_m_y) = f_ms·s + f_mk·k and
//!   (c_L_x, c_L_y) = f_Ls·s + f_Lk·k (c_L_x = −ΔL_y/E, c_L_y = ΔL_x/E,
//!   c_L_s = −ΔL·k/E, c_L_k = ΔL·s/E of [`crate::geometry`]).
//!
//! The predicted measurement of a pulse is m = (ξ, c_m_x, c_m_y, c_L_x,
//! c_L_y) + G·(a, d), G the pulse's frame sensitivity. The derivatives use
//! ∂θ/∂t = s/(1+ρ²), ∂s/∂t = k kᵀ/ρ, ∂k/∂t = −s kᵀ/ρ, ∂r_s/∂t = (r_k/ρ) kᵀ
//! and ∂r_k/∂t = −(r_s/ρ) kᵀ.

use crate::pulses::N_JOINT;

/// Number of latent regressors per pulse.
pub const N_LATENT: usize = 4;
/// The fields of the plane model, in parameter order.
pub const FIELDS: [&str; 4] = ["c_m_s", "c_L_s", "c_m_k", "c_L_k"];
/// Number of b's (4 fields × b_θ, b_s, b_k).
pub const N_B: usize = 12;
/// Number of frame unknowns: tilt a_x, a_y (rad) and beam offset d_x, d_y (m).
pub const N_FRAME: usize = 4;
/// Number of global unknowns: b's, u's (4 fields × u_θ, u_s, u_k), frame.
pub const N_GLOBAL: usize = 2 * N_B + N_FRAME;
/// Index of the first frame unknown.
pub const FRAME0: usize = 2 * N_B;

/// Name of global parameter `i` (`c_m_s.b_theta`, `c_L_k.u_s`, `frame.a_x`).
pub fn global_name(i: usize) -> String {
    const B: [&str; 3] = ["b_theta", "b_s", "b_k"];
    const U: [&str; 3] = ["u_theta", "u_s", "u_k"];
    const FR: [&str; 4] = ["a_x", "a_y", "d_x", "d_y"];
    match i {
        0..N_B => format!("{}.{}", FIELDS[i / 3], B[i % 3]),
        N_B..FRAME0 => format!("{}.{}", FIELDS[(i - N_B) / 3], U[(i - N_B) % 3]),
        _ => format!("frame.{}", FR[i - FRAME0]),
    }
}

/// The plane of inclination of a latent tilt.
#[derive(Debug, Clone, Copy)]
struct Plane {
    theta: f64,
    rho: f64,
    s: [f64; 2],
    k: [f64; 2],
    rs: f64,
    rk: f64,
}

const RHO_MIN: f64 = 1e-14;

fn plane(xi: &[f64; N_LATENT]) -> Plane {
    let t = [xi[0].tan(), xi[1].tan()];
    let rho = t[0].hypot(t[1]);
    let s = if rho > RHO_MIN { [t[0] / rho, t[1] / rho] } else { [1.0, 0.0] };
    let k = [-s[1], s[0]];
    let rs = xi[2] * s[0] + xi[3] * s[1];
    let rk = xi[2] * k[0] + xi[3] * k[1];
    Plane { theta: rho.atan(), rho: rho.max(RHO_MIN), s, k, rs, rk }
}

/// A pulse's prediction and its derivatives.
#[derive(Debug, Clone)]
pub struct Eval {
    /// The predicted measurement without the frame term.
    pub m: [f64; N_JOINT],
    /// ∂m/∂ξ.
    pub d_xi: [[f64; N_LATENT]; N_JOINT],
    /// ∂m/∂g for the b's and u's (the frame columns are the pulse's G).
    pub d_g: [[f64; 2 * N_B]; N_JOINT],
}

/// The prediction of the plane fields at latent state `xi` for globals `g`
/// (b's then u's, [`global_name`] order), with its derivatives.
pub fn eval(xi: &[f64; N_LATENT], g: &[f64]) -> Eval {
    let p = plane(xi);
    let x = [p.theta, p.rs, p.rk];
    // ∂x/∂t (rows θ, r_s, r_k; columns t_x, t_y) and ∂x/∂r.
    let inv1 = 1.0 / (1.0 + p.rho * p.rho);
    let dx_dt = [
        [p.s[0] * inv1, p.s[1] * inv1],
        [p.rk / p.rho * p.k[0], p.rk / p.rho * p.k[1]],
        [-p.rs / p.rho * p.k[0], -p.rs / p.rho * p.k[1]],
    ];
    let dx_dr = [[0.0, 0.0], p.s, p.k];
    let mut f = [0.0; 4];
    let mut df_dt = [[0.0; 2]; 4];
    let mut df_dr = [[0.0; 2]; 4];
    let mut out = Eval { m: [0.0; N_JOINT], d_xi: [[0.0; N_LATENT]; N_JOINT], d_g: [[0.0; 2 * N_B]; N_JOINT] };
    // The row of each field in m and its direction: c_m = f_ms s + f_mk k at rows 4, 5; c_L at 6, 7.
    let rows = [4usize, 6, 4, 6];
    for fi in 0..4 {
        let b = &g[3 * fi..3 * fi + 3];
        let u = &g[N_B + 3 * fi..N_B + 3 * fi + 3];
        let l: [f64; 3] = std::array::from_fn(|j| 1.0 + u[j] * x[j] * x[j]);
        let d = l[0] * l[1] * l[2];
        let num = b[0] * x[0] + b[1] * x[1] + b[2] * x[2];
        let fv = num / d;
        f[fi] = fv;
        let dir = if fi < 2 { p.s } else { p.k };
        // ∂f/∂x_j = b_j/D − f·2u_j x_j/L_j.
        let df_dx: [f64; 3] = std::array::from_fn(|j| b[j] / d - fv * 2.0 * u[j] * x[j] / l[j]);
        for c in 0..2 {
            df_dt[fi][c] = (0..3).map(|j| df_dx[j] * dx_dt[j][c]).sum();
            df_dr[fi][c] = (0..3).map(|j| df_dx[j] * dx_dr[j][c]).sum();
        }
        for j in 0..3 {
            let db = x[j] / d;
            let du = -fv * x[j] * x[j] / l[j];
            for (c, d) in dir.iter().enumerate() {
                out.d_g[rows[fi] + c][3 * fi + j] = db * d;
                out.d_g[rows[fi] + c][N_B + 3 * fi + j] = du * d;
            }
        }
    }
    // ∂t/∂θx = 1 + tan²θx.
    let sec2 = [1.0 + xi[0].tan().powi(2), 1.0 + xi[1].tan().powi(2)];
    for (q, x) in xi.iter().enumerate() {
        out.m[q] = *x;
        out.d_xi[q][q] = 1.0;
    }
    for (grp, (fs, fk)) in [(0usize, 2usize), (1, 3)].into_iter().enumerate() {
        let row = 4 + 2 * grp;
        // v = f_s s + f_k k; ∂v/∂t = s ∇f_sᵀ + k ∇f_kᵀ + (f_s k − f_k s) kᵀ/ρ; ∂v/∂r = s ∇_r f_sᵀ + k ∇_r f_kᵀ.
        for c in 0..2 {
            out.m[row + c] = f[fs] * p.s[c] + f[fk] * p.k[c];
            for q in 0..2 {
                let turn = (f[fs] * p.k[c] - f[fk] * p.s[c]) * p.k[q] / p.rho;
                let dt = p.s[c] * df_dt[fs][q] + p.k[c] * df_dt[fk][q] + turn;
                out.d_xi[row + c][q] = dt * sec2[q];
                out.d_xi[row + c][2 + q] = p.s[c] * df_dr[fs][q] + p.k[c] * df_dr[fk][q];
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coupling::PlaneField;
    use crate::geometry::Attitude;

    fn globals() -> Vec<f64> {
        let mut g = vec![0.0; 2 * N_B];
        let b = [
            [-2.0e-4, -4.0e-3, 1.0e-3],
            [-7.0e-3, 2.0e-2, -3.0e-3],
            [5.0e-5, 2.0e-4, -3.0e-3],
            [1.0e-3, -2.0e-3, 1.5e-2],
        ];
        let u = [[30.0, 4000.0, 2500.0], [10.0, 0.0, 900.0], [0.0, 100.0, 50.0], [25.0, 3000.0, 0.0]];
        for f in 0..4 {
            for j in 0..3 {
                g[3 * f + j] = b[f][j];
                g[N_B + 3 * f + j] = u[f][j];
            }
        }
        g
    }

    /// The prediction is Eq. (18) at the latent pose's θ, r_s, r_k, turned
    /// into the lab by the plane basis of `crate::geometry`.
    #[test]
    fn prediction_is_eq18_in_the_plane_of_the_latent_tilt() {
        let g = globals();
        let xi = [0.03, -0.05, 0.004, 0.002];
        let e = eval(&xi, &g);
        let n = Attitude::axis_from_theta_xy(xi[0], xi[1]);
        let a = Attitude::from_axis(&n);
        let (s, k) = crate::geometry::plane_basis(a.phi_rad);
        let rs = xi[2] * s.x + xi[3] * s.y;
        let rk = xi[2] * k.x + xi[3] * k.y;
        let field = |f: usize| PlaneField {
            b_theta: g[3 * f],
            b_s: g[3 * f + 1],
            b_k: g[3 * f + 2],
            sigma_theta: Some(1.0 / g[N_B + 3 * f].sqrt()),
            sigma_s: (g[N_B + 3 * f + 1] > 0.0).then(|| 1.0 / g[N_B + 3 * f + 1].sqrt()),
            sigma_k: (g[N_B + 3 * f + 2] > 0.0).then(|| 1.0 / g[N_B + 3 * f + 2].sqrt()),
        };
        let fv: Vec<f64> = (0..4).map(|f| field(f).eval(a.theta_rad, rs, rk)).collect();
        let cm = s * fv[0] + k * fv[2];
        // ΔL/E = tilt_axis(s)·c_L_s + tilt_axis(k)·c_L_k; c_L_x = −ΔL_y/E, c_L_y = ΔL_x/E.
        let dl = crate::geometry::angular_from_plane(fv[1], fv[3], a.phi_rad);
        let want = [xi[0], xi[1], xi[2], xi[3], cm.x, cm.y, -dl.y, dl.x];
        for (i, (got, want)) in e.m.iter().zip(want).enumerate() {
            assert!((got - want).abs() <= 1e-12 * want.abs().max(1e-9), "row {i}: {got} vs {want}");
        }
    }

    /// The analytic Jacobians against central differences.
    #[test]
    fn jacobians_match_central_differences() {
        let g = globals();
        for xi in [[0.03, -0.05, 0.004, 0.002], [-0.002, 0.001, -0.003, 0.006], [0.1, 0.2, 0.01, -0.02]] {
            let e = eval(&xi, &g);
            let steps = [1e-7, 1e-7, 1e-8, 1e-8];
            for q in 0..N_LATENT {
                let (mut xp, mut xm) = (xi, xi);
                xp[q] += steps[q];
                xm[q] -= steps[q];
                let (ep, em) = (eval(&xp, &g), eval(&xm, &g));
                for r in 0..N_JOINT {
                    let fd = (ep.m[r] - em.m[r]) / (2.0 * steps[q]);
                    let scale = (0..N_LATENT).map(|c| e.d_xi[r][c].abs()).fold(1e-12, f64::max);
                    assert!(
                        (fd - e.d_xi[r][q]).abs() < 1e-5 * scale,
                        "ξ {xi:?} row {r} col {q}: {fd} vs {}",
                        e.d_xi[r][q]
                    );
                }
            }
            for j in 0..2 * N_B {
                let h = if j < N_B { 1e-6 * g[j].abs().max(1e-6) } else { 1e-5 * g[j].abs().max(1.0) };
                let (mut gp, mut gm) = (g.clone(), g.clone());
                gp[j] += h;
                gm[j] -= h;
                let (ep, em) = (eval(&xi, &gp), eval(&xi, &gm));
                for r in 0..N_JOINT {
                    let fd = (ep.m[r] - em.m[r]) / (2.0 * h);
                    let scale = e.d_g[r][j].abs().max(1e-14);
                    // The difference quotient's rounding error is about ε·|m|/h.
                    let rounding = 1e-14 * e.m[r].abs() / h;
                    let err = (fd - e.d_g[r][j]).abs();
                    assert!(err < 1e-5 * scale + rounding, "g {j} row {r}: {fd} vs {}", e.d_g[r][j]);
                }
            }
        }
    }

    #[test]
    fn names_cover_every_global() {
        assert_eq!(global_name(0), "c_m_s.b_theta");
        assert_eq!(global_name(11), "c_L_k.b_k");
        assert_eq!(global_name(13), "c_m_s.u_s");
        assert_eq!(global_name(FRAME0 + 3), "frame.d_y");
    }
}
