//! Uncertainty of the criteria: the delta method with the full covariance of
//! the four slopes, and a seeded Monte Carlo that also gives the probability
//! of each verdict.
//!
//! The slopes are ordered [b_θ^(m,s), b_s^(m,s), b_θ^(L,s), b_s^(L,s)]; the
//! covariance is 4×4: the joint one with the cross-field terms when the
//! coefficient file has it ([`super::CovarianceSource::Joint`]),
//! block-diagonal when c_m_s and c_L_s were fitted separately. The delta method linearises each quantity q(b) at the
//! estimate, Var q ≈ ∇qᵀ Σ ∇q, with ∇q by central differences of the robust
//! eigenvalue path. It is accurate when the relative errors are small; δ
//! balances two nearly equal terms, so for real data the Monte Carlo spread and
//! P(verdict) are the honest summary.
//!
//! The Monte Carlo draws themselves are [`draws`]: x = x̂ + L·z with L·Lᵀ = Σ
//! and z standard normal from a seeded ChaCha8 stream; [`propagate`]
//! summarises them and the report plots the same draws.

use nalgebra::{Matrix4, SymmetricEigen, Vector4};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::Serialize;

use super::{Analysis, Drive, PlaneSlopes, Verdict};

/// Monte Carlo settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UncertaintyOptions {
    pub samples: usize,
    pub seed: u64,
}

impl Default for UncertaintyOptions {
    fn default() -> Self {
        UncertaintyOptions { samples: 20_000, seed: 20_111 }
    }
}

/// One derived quantity with its uncertainty.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    pub value: f64,
    /// Delta-method standard error.
    pub stderr: f64,
    /// value ± 1.96·stderr.
    pub ci95: [f64; 2],
    pub mc_mean: f64,
    pub mc_std: f64,
    /// Monte Carlo 2.5%, 16%, 50%, 84%, 97.5% quantiles.
    pub mc_quantiles: [f64; 5],
    /// Fraction of Monte Carlo draws where the quantity is defined (T needs ω > 0).
    pub mc_defined_fraction: f64,
}

/// Uncertainty of the criteria and the verdict probabilities.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Uncertainty {
    pub delta: Estimate,
    pub epsilon: Estimate,
    pub kappa_per_s: Estimate,
    pub omega_rad_per_s: Estimate,
    /// `None` when the estimate itself has ω = 0.
    pub period_s: Option<Estimate>,
    pub p_beam_riding: f64,
    pub p_unstable_oscillatory: f64,
    pub p_unstable_divergent: f64,
    pub p_marginal: f64,
    pub mc_samples: usize,
    pub mc_seed: u64,
    /// Covariance of [b_θ^(m,s), b_s^(m,s), b_θ^(L,s), b_s^(L,s)] used.
    pub slope_covariance: [[f64; 4]; 4],
}

fn quantities(s: &PlaneSlopes, drive: &Drive) -> ([f64; 4], Option<f64>, Verdict) {
    let an = Analysis::new(s, drive);
    ([an.delta, an.epsilon, an.kappa_per_s, an.omega_rad_per_s], an.period_s, an.verdict)
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

fn summarise(value: f64, grad: &Vector4<f64>, cov: &Matrix4<f64>, draws: &mut [f64], n_total: usize) -> Estimate {
    let var = (grad.transpose() * cov * grad)[(0, 0)].max(0.0);
    let se = var.sqrt();
    draws.sort_by(f64::total_cmp);
    let n = draws.len().max(1) as f64;
    let mean = draws.iter().sum::<f64>() / n;
    let std = (draws.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt();
    Estimate {
        value,
        stderr: se,
        ci95: [value - 1.96 * se, value + 1.96 * se],
        mc_mean: mean,
        mc_std: std,
        mc_quantiles: [0.025, 0.16, 0.5, 0.84, 0.975].map(|q| quantile(draws, q)),
        mc_defined_fraction: draws.len() as f64 / n_total.max(1) as f64,
    }
}

/// A square root L of a positive semi-definite Σ with L·Lᵀ = Σ (eigen-based,
/// so exact zeros and rank deficiency are fine).
fn psd_sqrt(cov: &Matrix4<f64>) -> Matrix4<f64> {
    let eig = SymmetricEigen::new(*cov);
    let mut l = eig.eigenvectors;
    for j in 0..4 {
        let s = eig.eigenvalues[j].max(0.0).sqrt();
        for i in 0..4 {
            l[(i, j)] *= s;
        }
    }
    l
}

/// One Monte Carlo draw: the slopes and what Eqs. (3)–(15) make of them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Draw {
    pub slopes: PlaneSlopes,
    /// δ, Eq. (8), J⁻²s⁻².
    pub delta: f64,
    /// ε, Eq. (15) (a + d for δ < 0), J⁻¹s⁻¹.
    pub epsilon: f64,
    pub kappa_per_s: f64,
    pub omega_rad_per_s: f64,
    /// `None` when ω = 0.
    pub period_s: Option<f64>,
    pub verdict: Verdict,
}

/// The seeded Monte Carlo draws of the slopes, x = x̂ + L·z with L·Lᵀ = Σ
/// (Σ symmetrised; its eigen square root, so a singular Σ is fine) and z
/// four standard normals per draw from ChaCha8 seeded with `opts.seed`;
/// `max(opts.samples, 2)` of them. [`propagate`]'s Monte Carlo summary and
/// P(verdict) are these draws'.
pub fn draws(
    slopes: &PlaneSlopes,
    cov: [[f64; 4]; 4],
    drive: &Drive,
    opts: &UncertaintyOptions,
) -> impl Iterator<Item = Draw> + use<> {
    let cov_m = Matrix4::from_fn(|i, j| 0.5 * (cov[i][j] + cov[j][i]));
    let l = psd_sqrt(&cov_m);
    let x0 = Vector4::from(slopes.to_array());
    let drive = *drive;
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    (0..opts.samples.max(2)).map(move |_| {
        let z = Vector4::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal));
        let x = x0 + l * z;
        let s = PlaneSlopes::from_array([x[0], x[1], x[2], x[3]]);
        let an = Analysis::new(&s, &drive);
        Draw {
            slopes: s,
            delta: an.delta,
            epsilon: an.epsilon,
            kappa_per_s: an.kappa_per_s,
            omega_rad_per_s: an.omega_rad_per_s,
            period_s: an.period_s,
            verdict: an.verdict,
        }
    })
}

/// Propagate the slope covariance to δ, ε, κ, ω, T, and estimate
/// P(verdict) by Monte Carlo ([`draws`]).
pub fn propagate(slopes: &PlaneSlopes, cov: [[f64; 4]; 4], drive: &Drive, opts: &UncertaintyOptions) -> Uncertainty {
    let cov_m = Matrix4::from_fn(|i, j| 0.5 * (cov[i][j] + cov[j][i]));
    let x0 = slopes.to_array();
    let (q0, t0, _) = quantities(slopes, drive);

    // Delta method: central differences with steps small against σ_i.
    let mut grads = [Vector4::<f64>::zeros(); 5];
    for i in 0..4 {
        let sd = cov_m[(i, i)].max(0.0).sqrt();
        if sd == 0.0 {
            continue;
        }
        let h = 1e-4 * sd;
        let (mut xp, mut xm) = (x0, x0);
        xp[i] += h;
        xm[i] -= h;
        let (qp, tp, _) = quantities(&PlaneSlopes::from_array(xp), drive);
        let (qm, tm, _) = quantities(&PlaneSlopes::from_array(xm), drive);
        for k in 0..4 {
            grads[k][i] = (qp[k] - qm[k]) / (2.0 * h);
        }
        if let (Some(tp), Some(tm)) = (tp, tm) {
            grads[4][i] = (tp - tm) / (2.0 * h);
        }
    }

    // Monte Carlo.
    let n = opts.samples.max(2);
    let mut draws_q: [Vec<f64>; 5] = Default::default();
    let mut counts = [0usize; 4];
    for d in draws(slopes, cov, drive, opts) {
        for (k, q) in [d.delta, d.epsilon, d.kappa_per_s, d.omega_rad_per_s].into_iter().enumerate() {
            draws_q[k].push(q);
        }
        if let Some(t) = d.period_s {
            draws_q[4].push(t);
        }
        counts[match d.verdict {
            Verdict::BeamRiding => 0,
            Verdict::UnstableOscillatory => 1,
            Verdict::UnstableDivergent => 2,
            Verdict::Marginal => 3,
        }] += 1;
    }
    let [d_delta, d_eps, d_kappa, d_omega, d_t] = &mut draws_q;
    let frac = |c: usize| c as f64 / n as f64;
    Uncertainty {
        delta: summarise(q0[0], &grads[0], &cov_m, d_delta, n),
        epsilon: summarise(q0[1], &grads[1], &cov_m, d_eps, n),
        kappa_per_s: summarise(q0[2], &grads[2], &cov_m, d_kappa, n),
        omega_rad_per_s: summarise(q0[3], &grads[3], &cov_m, d_omega, n),
        period_s: t0.map(|t| summarise(t, &grads[4], &cov_m, d_t, n)),
        p_beam_riding: frac(counts[0]),
        p_unstable_oscillatory: frac(counts[1]),
        p_unstable_divergent: frac(counts[2]),
        p_marginal: frac(counts[3]),
        mc_samples: n,
        mc_seed: opts.seed,
        slope_covariance: cov,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::*;

    fn paper() -> (PlaneSlopes, Drive) {
        (
            PlaneSlopes {
                b_theta_m: n_per_mw_deg_to_si(-2.0),
                b_s_m: n_per_mw_mm_to_si(-0.4),
                b_theta_l: mnm_per_mw_deg_to_si(-70.0),
                b_s_l: mnm_per_mw_mm_to_si(20.0),
            },
            Drive { mass_kg: 0.07, inertia_kg_m2: 1e-4, power_w: 2750.0 },
        )
    }

    fn cov_with_rel(s: &PlaneSlopes, rel: f64, rho: f64) -> [[f64; 4]; 4] {
        let x = s.to_array();
        let sd: Vec<f64> = x.iter().map(|v| rel * v.abs()).collect();
        let mut c = [[0.0; 4]; 4];
        for i in 0..4 {
            c[i][i] = sd[i] * sd[i];
        }
        // Within-field correlation (b_θ, b_s of the same fit).
        c[0][1] = rho * sd[0] * sd[1];
        c[1][0] = c[0][1];
        c[2][3] = -rho * sd[2] * sd[3];
        c[3][2] = c[2][3];
        c
    }

    #[test]
    fn delta_method_matches_monte_carlo_for_small_errors() {
        let (s, d) = paper();
        // 0.5% relative errors with correlations: the linearisation is good,
        // so the delta-method σ and the Monte Carlo spread agree within 10%.
        let u = propagate(&s, cov_with_rel(&s, 0.005, 0.4), &d, &UncertaintyOptions { samples: 20_000, seed: 7 });
        for (name, e) in [("delta", u.delta), ("epsilon", u.epsilon), ("kappa", u.kappa_per_s)] {
            let r = e.mc_std / e.stderr;
            assert!((r - 1.0).abs() < 0.10, "{name}: mc {} vs delta {}", e.mc_std, e.stderr);
        }
        let t = u.period_s.unwrap();
        assert!((t.mc_std / t.stderr - 1.0).abs() < 0.10);
        assert_eq!(u.p_unstable_oscillatory, 1.0);
    }

    #[test]
    fn delta_method_variance_of_delta_matches_analytic_gradient() {
        // δ = (a−d)² + 4bc with a = b_s^m/m, b = b_θ^m/m, c = b_s^L/J, d = b_θ^L/J.
        let (s, d) = paper();
        let cov = cov_with_rel(&s, 0.01, 0.3);
        let u = propagate(&s, cov, &d, &UncertaintyOptions { samples: 100, seed: 1 });
        let (m, j) = (d.mass_kg, d.inertia_kg_m2);
        let (a, b, c, dd) = (s.b_s_m / m, s.b_theta_m / m, s.b_s_l / j, s.b_theta_l / j);
        // ∂δ/∂[b_θ^m, b_s^m, b_θ^L, b_s^L]
        let g = [4.0 * c / m, 2.0 * (a - dd) / m, -2.0 * (a - dd) / j, 4.0 * b / j];
        let mut var = 0.0;
        for i in 0..4 {
            for k in 0..4 {
                var += g[i] * cov[i][k] * g[k];
            }
        }
        assert!((u.delta.stderr - var.sqrt()).abs() < 1e-6 * var.sqrt());
    }

    #[test]
    fn probabilities_sum_to_one_and_are_seeded() {
        let (s, d) = paper();
        let cov = cov_with_rel(&s, 0.3, 0.0);
        let o = UncertaintyOptions { samples: 4000, seed: 99 };
        let u1 = propagate(&s, cov, &d, &o);
        let u2 = propagate(&s, cov, &d, &o);
        assert_eq!(u1, u2);
        let sum = u1.p_beam_riding + u1.p_unstable_oscillatory + u1.p_unstable_divergent + u1.p_marginal;
        assert!((sum - 1.0).abs() < 1e-12);
        // With 30% errors δ straddles zero: both signs occur.
        assert!(u1.p_unstable_oscillatory > 0.05 && u1.p_unstable_oscillatory < 0.95);
    }

    /// A full covariance with cross-field terms: 1% relative errors, the
    /// within-field correlations of `cov_with_rel` and correlations `rho_x`
    /// between every c_m_s and every c_L_s slope.
    fn cov_full(s: &PlaneSlopes, rel: f64, rho_x: f64) -> [[f64; 4]; 4] {
        let mut c = cov_with_rel(s, rel, 0.3);
        let sd: Vec<f64> = (0..4).map(|i| c[i][i].sqrt()).collect();
        for i in 0..2 {
            for j in 2..4 {
                c[i][j] = rho_x * sd[i] * sd[j];
                c[j][i] = c[i][j];
            }
        }
        c
    }

    /// ∂δ/∂[b_θ^m, b_s^m, b_θ^L, b_s^L] of δ = (a−d)² + 4bc, a = b_s^m/m,
    /// b = b_θ^m/m, c = b_s^L/J, d = b_θ^L/J (Eq. 8).
    fn delta_gradient(s: &PlaneSlopes, d: &Drive) -> [f64; 4] {
        let (m, j) = (d.mass_kg, d.inertia_kg_m2);
        let (a, b, c, dd) = (s.b_s_m / m, s.b_theta_m / m, s.b_s_l / j, s.b_theta_l / j);
        [4.0 * c / m, 2.0 * (a - dd) / m, -2.0 * (a - dd) / j, 4.0 * b / j]
    }

    fn quad(g: &[f64; 4], c: &[[f64; 4]; 4]) -> f64 {
        (0..4).flat_map(|i| (0..4).map(move |k| (i, k))).map(|(i, k)| g[i] * c[i][k] * g[k]).sum()
    }

    #[test]
    fn delta_method_uses_the_cross_field_covariance() {
        // σ_δ² = gᵀΣg with the cross-field blocks of Σ, and σ_ε² likewise with
        // ε = a + d (δ < 0 here), ∇ε = [0, 1/m, 1/J, 0].
        let (s, d) = paper();
        let cov = cov_full(&s, 0.01, 0.3);
        let u = propagate(&s, cov, &d, &UncertaintyOptions { samples: 100, seed: 1 });
        let var = quad(&delta_gradient(&s, &d), &cov);
        assert!((u.delta.stderr - var.sqrt()).abs() < 1e-6 * var.sqrt(), "{} vs {}", u.delta.stderr, var.sqrt());
        let ge = [0.0, 1.0 / d.mass_kg, 1.0 / d.inertia_kg_m2, 0.0];
        let var_e = quad(&ge, &cov);
        assert!((u.epsilon.stderr - var_e.sqrt()).abs() < 1e-6 * var_e.sqrt());
        assert_eq!(u.slope_covariance, cov);
    }

    #[test]
    fn a_cross_field_correlation_changes_sigma_delta_as_the_formula_says() {
        // Only b_θ^(m,s) and b_s^(L,s) correlate (ρ), the two slopes of 4bc:
        // Var δ(ρ) − Var δ(0) = 2·g₀·g₃·ρ·σ₀·σ₃. For Eq. 19, b < 0 < c, so
        // g₀ = 4c/m > 0 > g₃ = 4b/J and a positive ρ shrinks σ_δ.
        let (s, d) = paper();
        let g = delta_gradient(&s, &d);
        let base = cov_with_rel(&s, 0.005, 0.0);
        let (s0, s3) = (base[0][0].sqrt(), base[3][3].sqrt());
        let opts = UncertaintyOptions { samples: 40_000, seed: 3 };
        let u0 = propagate(&s, base, &d, &opts);
        for rho in [0.3, 0.6, -0.5] {
            let mut cov = base;
            cov[0][3] = rho * s0 * s3;
            cov[3][0] = cov[0][3];
            let u = propagate(&s, cov, &d, &opts);
            let want = u0.delta.stderr.powi(2) + 2.0 * g[0] * g[3] * rho * s0 * s3;
            assert!((u.delta.stderr.powi(2) - want).abs() < 1e-6 * want, "ρ = {rho}");
            assert_eq!(u.delta.stderr < u0.delta.stderr, rho > 0.0, "ρ = {rho}");
            // The Monte Carlo spread moves the same way: at 0.5% errors δ is
            // near linear, so its ratio follows the formula to the MC's
            // sampling error (≈ 1/√(2n) ≈ 0.4% per σ; 3% allowed).
            let r_mc = u.delta.mc_std / u0.delta.mc_std;
            let r_dm = u.delta.stderr / u0.delta.stderr;
            assert!((r_mc / r_dm - 1.0).abs() < 0.03, "ρ = {rho}: MC ratio {r_mc} vs formula {r_dm}");
        }
    }

    #[test]
    fn drawn_slopes_reproduce_the_covariance() {
        // The sample covariance of 100,000 draws equals Σ to within 5 of its
        // standard errors, √((Σᵢᵢ·Σⱼⱼ + Σᵢⱼ²)/n) per entry; their mean is x̂.
        let (s, d) = paper();
        let cov = cov_full(&s, 0.2, 0.25);
        let n = 100_000;
        let x: Vec<[f64; 4]> =
            draws(&s, cov, &d, &UncertaintyOptions { samples: n, seed: 11 }).map(|d| d.slopes.to_array()).collect();
        assert_eq!(x.len(), n);
        let nf = n as f64;
        let mean: [f64; 4] = std::array::from_fn(|i| x.iter().map(|v| v[i]).sum::<f64>() / nf);
        let x0 = s.to_array();
        for i in 0..4 {
            assert!((mean[i] - x0[i]).abs() < 5.0 * (cov[i][i] / nf).sqrt(), "mean {i}");
            for j in 0..4 {
                let c = x.iter().map(|v| (v[i] - mean[i]) * (v[j] - mean[j])).sum::<f64>() / (nf - 1.0);
                let se = ((cov[i][i] * cov[j][j] + cov[i][j] * cov[i][j]) / nf).sqrt();
                assert!((c - cov[i][j]).abs() < 5.0 * se, "cov[{i}][{j}] = {c} vs {} (se {se})", cov[i][j]);
            }
        }
        // The cross-field terms are there: corr(b_θ^m, b_s^L) ≈ 0.25.
        let r03 = x.iter().map(|v| (v[0] - mean[0]) * (v[3] - mean[3])).sum::<f64>()
            / (nf - 1.0)
            / (cov[0][0] * cov[3][3]).sqrt();
        assert!((r03 - 0.25).abs() < 0.02, "{r03}");
    }

    #[test]
    fn draws_are_the_draws_of_propagate() {
        // Slopes near δ = 0 so that both signs of δ occur: the verdict
        // fractions and the median of δ of `draws` are propagate's.
        let slopes = PlaneSlopes { b_theta_m: -1.146e-4, b_s_m: -0.4e-3, b_theta_l: -4.0e-6, b_s_l: 2.0e-5 };
        let drive = Drive { mass_kg: 0.07, inertia_kg_m2: 1e-4, power_w: 2750.0 };
        let cov = cov_full(&slopes, 0.2, 0.2);
        let opts = UncertaintyOptions { samples: 4000, seed: 7 };
        let u = propagate(&slopes, cov, &drive, &opts);
        let d: Vec<Draw> = draws(&slopes, cov, &drive, &opts).collect();
        let frac = |v: Verdict| d.iter().filter(|x| x.verdict == v).count() as f64 / d.len() as f64;
        assert!(u.p_beam_riding > 0.0 && u.p_unstable_oscillatory > 0.0, "the test needs both verdicts: {u:?}");
        assert_eq!(frac(Verdict::BeamRiding), u.p_beam_riding);
        assert_eq!(frac(Verdict::UnstableOscillatory), u.p_unstable_oscillatory);
        assert_eq!(frac(Verdict::UnstableDivergent), u.p_unstable_divergent);
        let mut ds: Vec<f64> = d.iter().map(|x| x.delta).collect();
        ds.sort_by(f64::total_cmp);
        let n = ds.len();
        assert_eq!(ds[n / 2 - 1] + (ds[n / 2] - ds[n / 2 - 1]) * 0.5, u.delta.mc_quantiles[2]);
        // Each draw's criteria are Eqs. (8), (15) of its own slopes.
        for x in d.iter().take(50) {
            let an = Analysis::new(&x.slopes, &drive);
            assert_eq!((x.delta, x.epsilon, x.verdict), (an.delta, an.epsilon, an.verdict));
        }
    }
}
