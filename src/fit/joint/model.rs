//! The four Eq. (18) plane fields as one lab-frame model of a pulse, with
//! Cartesian latent regressors and analytic Jacobians.
//!
//! The latent state of a pulse is ξ = (θx, θy, r_x, r_y) in the beam frame
//! (`docs/conventions.md`). With t = (tan θx, tan θy), ρ = |t|, θ = atan ρ and
//! the plane of inclination s = t/ρ, k = ẑ × s, each field F ∈ (c_m_s, c_L_s,
//! c_m_k, c_L_k) is Eq. (18),
//! f_F = (b_θ·θ + b_s·r_s + b_k·r_k)/((1+u_θθ²)(1+u_s r_s²)(1+u_k r_k²)),
//! u = 1/σ² ≥ 0, r_s = r·s, r_k = r·k, and the lab-frame lateral vectors are
//! (c_m_x, c_m_y) = f_ms·s + f_mk·k and (c_L_x, c_L_y) = f_Ls·s + f_Lk·k
//! (c_L_x = −ΔL_y/E, c_L_y = ΔL_x/E, c_L_s = −ΔL·k/E, c_L_k = ΔL·s/E of
//! [`crate::geometry`]).
//!
//! **Written without φ.** θ·s = w·t and θ·k = w·Jt with w = atan(ρ)/ρ and
//! Jt = (−t_y, t_x); the products of the plane basis are
//! s sᵀ = ½(I + M), k kᵀ = ½(I − M), s kᵀ = ½(J′ + N), k sᵀ = ½(−J′ + N), with
//! J′ = [[0, 1], [−1, 0]], M = [[c₂, s₂], [s₂, −c₂]], N = [[−s₂, c₂], [c₂, s₂]]
//! and (c₂, s₂) = (cos 2φ, sin 2φ) = (t_x² − t_y², 2t_x t_y)/ρ². So
//! f_F·s = (b_θ w t + b_s s sᵀ r + b_k s kᵀ r)/D and f_F·k = (b_θ w Jt + b_s k sᵀ r
//! + b_k k kᵀ r)/D, r_s² = rᵀ s sᵀ r, r_k² = rᵀ k kᵀ r.
//!
//! **The plane of inclination at θ → 0.** Where b_s ≠ b_k (or σ_s ≠ σ_k)
//! Eq. (18) depends on φ, which is undefined at θ = 0: the model is
//! discontinuous there, and a latent tilt near 0 could pick its direction
//! for free, so that no optimiser converges. The direction-dependent part
//! M, N fades out below a tilt of ε ([`PLANE_FADE_RAD`]):
//! (c₂, s₂) = (t_x² − t_y², 2t_x t_y)/(ρ² + ε²). At θ ≫ ε the model is Eq. (18)
//! but for its φ-dependent part, which is scaled by θ²/(θ² + ε²) (0.99 at θ =
//! 10 mrad); at θ = 0 the basis products are their means over φ (s sᵀ and
//! k kᵀ → I/2, s kᵀ → J′/2), so that the response to an offset is
//! axisymmetric, and with undamped r-widths it is Eq. (18)'s mean over φ. An isotropic field (b_s = b_k, σ_s = σ_k, no cross
//! terms) is unchanged. ε is about the tilt's measurement error at 0.15–0.3
//! px (0.8–1.5 mrad on the foreign cameras): below it the data cannot tell the
//! plane of inclination, and a smaller ε leaves the latent tilts' optimum
//! so non-linear there that the per-chain iterations stall (measured on the
//! foreign beam-rider: 0.1 mrad stalls, 1 mrad converges).

use crate::pulses::N_JOINT;

/// Number of latent regressors per pulse.
pub const N_LATENT: usize = 4;
/// The fields of the plane model, in parameter order.
pub const FIELDS: [&str; 4] = ["c_m_s", "c_L_s", "c_m_k", "c_L_k"];
/// Number of b's (4 fields × b_θ, b_s, b_k).
pub const N_B: usize = 12;
/// Number of frame unknowns: tilt a_x, a_y (rad) and beam offset d_x, d_y (m)
/// (the pulse table's frame columns).
pub const N_FRAME: usize = crate::pulses::N_FRAME;
/// Number of global unknowns: b's, u's (4 fields × u_θ, u_s, u_k), frame.
pub const N_GLOBAL: usize = 2 * N_B + N_FRAME;
/// Index of the first frame unknown.
pub const FRAME0: usize = 2 * N_B;
/// The tilt ε below which the plane of inclination's direction-dependent
/// part fades out (module docs), rad.
pub const PLANE_FADE_RAD: f64 = 1e-3;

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

type M2 = [[f64; 2]; 2];
type V2 = [f64; 2];

fn mv(m: &M2, v: &V2) -> V2 {
    [m[0][0] * v[0] + m[0][1] * v[1], m[1][0] * v[0] + m[1][1] * v[1]]
}

fn quad(m: &M2, v: &V2) -> f64 {
    let w = mv(m, v);
    v[0] * w[0] + v[1] * w[1]
}

/// ½(σ₁·I + σ₂·A) for the basis products (module docs).
fn half(id: f64, j: f64, a: &M2) -> M2 {
    [[0.5 * (id + a[0][0]), 0.5 * (j + a[0][1])], [0.5 * (-j + a[1][0]), 0.5 * (id + a[1][1])]]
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
    eval_faded(xi, g, PLANE_FADE_RAD)
}

/// [`eval`] with the fade tilt ε given (0: Eq. 18 exactly, away from θ = 0).
pub fn eval_faded(xi: &[f64; N_LATENT], g: &[f64], eps: f64) -> Eval {
    let t = [xi[0].tan(), xi[1].tan()];
    let r = [xi[2], xi[3]];
    let rho2 = t[0] * t[0] + t[1] * t[1];
    let rho = rho2.sqrt();
    let theta = rho.atan();
    // w = atan(ρ)/ρ and w′(ρ)/ρ, by their series at small ρ.
    let (w, dw) = if rho < 1e-4 {
        (1.0 - rho2 / 3.0, -2.0 / 3.0 + 0.8 * rho2)
    } else {
        (theta / rho, (1.0 / (1.0 + rho2) - theta / rho) / rho2)
    };
    let q = (rho2 + eps * eps).max(f64::MIN_POSITIVE);
    let (c2, s2) = ((t[0] * t[0] - t[1] * t[1]) / q, 2.0 * t[0] * t[1] / q);
    let dc2 = [2.0 * t[0] / q - c2 * 2.0 * t[0] / q, -2.0 * t[1] / q - c2 * 2.0 * t[1] / q];
    let ds2 = [2.0 * t[1] / q - s2 * 2.0 * t[0] / q, 2.0 * t[0] / q - s2 * 2.0 * t[1] / q];
    let mm = |c: f64, s: f64| -> M2 { [[c, s], [s, -c]] };
    let nn = |c: f64, s: f64| -> M2 { [[-s, c], [c, s]] };
    // The basis products P = s sᵀ, Q = k kᵀ, X = s kᵀ, Y = k sᵀ and their t-derivatives.
    let pp = half(1.0, 0.0, &mm(c2, s2));
    let qq = half(1.0, 0.0, &mm(-c2, -s2));
    let xx = half(0.0, 1.0, &nn(c2, s2));
    let yy = half(0.0, -1.0, &nn(c2, s2));
    let dpp: [M2; 2] = std::array::from_fn(|c| half(0.0, 0.0, &mm(dc2[c], ds2[c])));
    let dqq: [M2; 2] = std::array::from_fn(|c| half(0.0, 0.0, &mm(-dc2[c], -ds2[c])));
    let dxx: [M2; 2] = std::array::from_fn(|c| half(0.0, 0.0, &nn(dc2[c], ds2[c])));
    let dyy = dxx;
    // θ·s = w t, θ·k = w Jt and their t-derivatives (columns).
    let jt = [-t[1], t[0]];
    let ts = [w * t[0], w * t[1]];
    let tk = [w * jt[0], w * jt[1]];
    let dts: [V2; 2] = std::array::from_fn(|c| {
        let e = if c == 0 { [1.0, 0.0] } else { [0.0, 1.0] };
        [w * e[0] + t[0] * dw * t[c], w * e[1] + t[1] * dw * t[c]]
    });
    let dtk: [V2; 2] = std::array::from_fn(|c| {
        let je = if c == 0 { [0.0, 1.0] } else { [-1.0, 0.0] };
        [w * je[0] + jt[0] * dw * t[c], w * je[1] + jt[1] * dw * t[c]]
    });
    // θ², r_s² = rᵀPr, r_k² = rᵀQr and their derivatives.
    let x2 = [theta * theta, quad(&pp, &r), quad(&qq, &r)];
    let dx2_dt: [V2; 3] = [
        [2.0 * w / (1.0 + rho2) * t[0], 2.0 * w / (1.0 + rho2) * t[1]],
        [quad(&dpp[0], &r), quad(&dpp[1], &r)],
        [quad(&dqq[0], &r), quad(&dqq[1], &r)],
    ];
    let pr = mv(&pp, &r);
    let qr = mv(&qq, &r);
    let dx2_dr: [V2; 3] = [[0.0, 0.0], [2.0 * pr[0], 2.0 * pr[1]], [2.0 * qr[0], 2.0 * qr[1]]];

    let mut out = Eval { m: [0.0; N_JOINT], d_xi: [[0.0; N_LATENT]; N_JOINT], d_g: [[0.0; 2 * N_B]; N_JOINT] };
    for (q, x) in xi.iter().enumerate() {
        out.m[q] = *x;
        out.d_xi[q][q] = 1.0;
    }
    // ∂t/∂θx = 1 + tan²θx.
    let sec2 = [1.0 + t[0] * t[0], 1.0 + t[1] * t[1]];
    // The row of each field in m: c_m at rows 4, 5; c_L at 6, 7; s-fields use (w t, P, X), k-fields (w Jt, Y, Q).
    let rows = [4usize, 6, 4, 6];
    for fi in 0..4 {
        let b = &g[3 * fi..3 * fi + 3];
        let u = &g[N_B + 3 * fi..N_B + 3 * fi + 3];
        let (a0, da0, a1, da1, a2, da2) =
            if fi < 2 { (ts, dts, pp, dpp, xx, dxx) } else { (tk, dtk, yy, dyy, qq, dqq) };
        let a1r = mv(&a1, &r);
        let a2r = mv(&a2, &r);
        let num: V2 = std::array::from_fn(|i| b[0] * a0[i] + b[1] * a1r[i] + b[2] * a2r[i]);
        let l: [f64; 3] = std::array::from_fn(|j| 1.0 + u[j] * x2[j]);
        let d = l[0] * l[1] * l[2];
        let v: V2 = [num[0] / d, num[1] / d];
        let row = rows[fi];
        for i in 0..2 {
            out.m[row + i] += v[i];
            for (j, basis) in [a0, a1r, a2r].iter().enumerate() {
                out.d_g[row + i][3 * fi + j] = basis[i] / d;
                out.d_g[row + i][N_B + 3 * fi + j] = -v[i] * x2[j] / l[j];
            }
        }
        // ∂v = ∂num/D − v·Σ_j u_j ∂x_j²/L_j.
        for c in 0..2 {
            let dnum_t: V2 = {
                let d1 = mv(&da1[c], &r);
                let d2 = mv(&da2[c], &r);
                std::array::from_fn(|i| b[0] * da0[c][i] + b[1] * d1[i] + b[2] * d2[i])
            };
            let dnum_r: V2 = std::array::from_fn(|i| b[1] * a1[i][c] + b[2] * a2[i][c]);
            let dlog_t: f64 = (0..3).map(|j| u[j] * dx2_dt[j][c] / l[j]).sum();
            let dlog_r: f64 = (0..3).map(|j| u[j] * dx2_dr[j][c] / l[j]).sum();
            for i in 0..2 {
                out.d_xi[row + i][c] += (dnum_t[i] / d - v[i] * dlog_t) * sec2[c];
                out.d_xi[row + i][2 + c] += dnum_r[i] / d - v[i] * dlog_r;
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
        let e = eval_faded(&xi, &g, 0.0);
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

    /// At θ = 0 the faded model with undamped r-widths is Eq. (18)'s mean
    /// over the plane's direction φ (by quadrature), and it is continuous
    /// there; an isotropic field is not changed by the fade at any tilt.
    #[test]
    fn the_fade_gives_the_mean_over_phi_at_zero_tilt() {
        let mut g = globals();
        for f in 0..4 {
            g[N_B + 3 * f + 1] = 0.0;
            g[N_B + 3 * f + 2] = 0.0;
        }
        let r = [0.004, -0.002];
        let at0 = eval(&[0.0, 0.0, r[0], r[1]], &g);
        let n = 720;
        let mut mean = [0.0; N_JOINT];
        for i in 0..n {
            // A tilt of 1e-9 rad along φ: the unfaded Eq. (18) in that plane.
            let phi = 2.0 * std::f64::consts::PI * (i as f64 + 0.5) / n as f64;
            let e = eval_faded(&[1e-9 * phi.cos(), 1e-9 * phi.sin(), r[0], r[1]], &g, 0.0);
            for (m, v) in mean.iter_mut().zip(e.m) {
                *m += v / n as f64;
            }
        }
        let near = eval(&[1e-7, -2e-7, r[0], r[1]], &g);
        for (row, want) in mean.iter().enumerate().skip(4) {
            let scale = at0.m[row].abs().max(1e-9);
            assert!((at0.m[row] - want).abs() < 1e-8 * scale, "row {row}: {} vs {want}", at0.m[row]);
            // Within the b_θ·θ term's change (|b_θ| ≤ 7e-3, θ = 2.2e-7).
            assert!((near.m[row] - at0.m[row]).abs() < 1e-6 * scale + 2e-9, "row {row} is not continuous at θ = 0");
        }
        // Isotropic: b_s = b_k of the s- and k-fields, σ_s = σ_k, no cross terms.
        let mut iso = vec![0.0; 2 * N_B];
        for (f, (bt, b)) in [(-2e-4, -4e-3), (-7e-3, 2e-2), (5e-5, -4e-3), (1e-3, 2e-2)].iter().enumerate() {
            iso[3 * f] = *bt;
            iso[3 * f + 1 + usize::from(f >= 2)] = *b;
            iso[N_B + 3 * f] = 30.0;
        }
        for xi in [[0.0, 0.0, 0.004, 0.002], [2e-4, -1e-4, -0.003, 0.001], [0.03, -0.05, 0.004, 0.002]] {
            let (a, b) = (eval(&xi, &iso), eval_faded(&xi, &iso, 0.0));
            for row in 4..N_JOINT {
                assert!((a.m[row] - b.m[row]).abs() < 1e-12 * a.m[row].abs().max(1e-12), "ξ {xi:?} row {row}");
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
