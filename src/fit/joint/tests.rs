//! The joint estimator on a pulse-level synthetic campaign whose truth and
//! noise blocks are known exactly.
//!
//! The generator draws, per chain of K pulses, K + 1 segment noise vectors
//! s_j ~ N(0, Σ_seg) (four end values, four rates): pulse k's geometry error
//! is s_k's end values and its coefficient error the rate difference
//! s_{k+1} − s_k, as a ballistic segment fit on either side of a pulse makes
//! them. Then Cov(m_k) = [[Σ_gg, −Σ_gr], [−Σ_rg, 2Σ_rr]] and Cov(m_k, m_{k−1})
//! = [[0, Σ_gr], [0, −Σ_rr]] exactly, and the geometry errors correlate with
//! the impulse errors (the errors-in-variables case the estimator is for).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::data::{Chain, CovSource, JointData, PulseObs};
use super::model::{FRAME0, N_B, N_FRAME, N_GLOBAL, eval};
use super::*;
use crate::pulses::N_JOINT;

/// The hover truth (fixtures/truth_hover.json): b's, u = 1/σ².
fn truth() -> Vec<f64> {
    let b = [[-1.1459e-4, -4.0e-4, 0.0], [-4.0107e-6, 2.0e-5, 0.0], [0.0, 0.0, -4.0e-4], [0.0, 0.0, 4.0e-5]];
    let mut g = vec![0.0; N_GLOBAL];
    for f in 0..4 {
        for j in 0..3 {
            g[3 * f + j] = b[f][j];
        }
        g[N_B + 3 * f] = 1.0 / (0.2f64 * 0.2);
        g[N_B + 3 * f + 1] = 1.0 / (0.015f64 * 0.015);
        g[N_B + 3 * f + 2] = 1.0 / (0.015f64 * 0.015);
    }
    g[FRAME0..].copy_from_slice(&[1.0e-3, -0.7e-3, 0.2e-3, -0.1e-3]);
    g
}

struct Campaign {
    flights: usize,
    pulses: usize,
    /// Scale of the noise (1: θ 3 mrad, r 0.3 mm, c_m 3e-7, c_L 3e-8 per pulse).
    noise: f64,
    /// Pulse-to-pulse scatter (τ_m, τ_L) added to the lateral c's.
    tau: [f64; 2],
}

/// Σ_seg: sd of the end values and of the rates (so that a pulse's
/// coefficient sd is the rate sd·√2), correlation 0.6 between θx–c_L_x,
/// θy–c_L_y, r_x–c_m_x, r_y–c_m_y.
fn segment_cov(noise: f64) -> [[f64; 8]; 8] {
    let sd = [3e-3, 3e-3, 3e-4, 3e-4, 3e-7, 3e-7, 3e-8, 3e-8].map(|v: f64| v * noise);
    let rate_sd: [f64; 4] = std::array::from_fn(|i| sd[4 + i] / 2f64.sqrt());
    let all = [sd[0], sd[1], sd[2], sd[3], rate_sd[0], rate_sd[1], rate_sd[2], rate_sd[3]];
    let pair = [6usize, 7, 4, 5];
    let mut c = [[0.0; 8]; 8];
    for i in 0..8 {
        c[i][i] = all[i] * all[i];
    }
    for (gi, &ri) in pair.iter().enumerate() {
        c[gi][ri] = 0.6 * all[gi] * all[ri];
        c[ri][gi] = c[gi][ri];
    }
    c
}

fn frame_block(z: f64, cm: f64) -> [[f64; N_FRAME]; N_JOINT] {
    let mut g = [[0.0; N_FRAME]; N_JOINT];
    for ax in 0..2 {
        g[ax][ax] = -1.0;
        g[2 + ax][ax] = z;
        g[2 + ax][2 + ax] = 1.0;
        g[4 + ax][ax] = cm;
    }
    g
}

fn campaign(c: &Campaign, g: &[f64], seed: u64) -> JointData {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n01 = Normal::new(0.0, 1.0).unwrap();
    let sc = segment_cov(c.noise.max(1e-12));
    // The noise covariance of the weights is that of noise 1 when the data are noise-free.
    let w = segment_cov(if c.noise > 0.0 { c.noise } else { 1.0 });
    let lower = nalgebra::SMatrix::<f64, 8, 8>::from_fn(|i, j| sc[i][j]).cholesky().unwrap().l();
    let (mut cov, mut cov_prev) = ([[0.0; 8]; 8], [[0.0; 8]; 8]);
    for i in 0..8 {
        for j in 0..8 {
            let (gi, gj) = (i < 4, j < 4);
            cov[i][j] = match (gi, gj) {
                (true, true) => w[i][j],
                (true, false) | (false, true) => -w[i][j],
                (false, false) => 2.0 * w[i][j],
            };
            cov_prev[i][j] = match (gi, gj) {
                (true, false) => w[i][j],
                (false, false) => -w[i][j],
                _ => 0.0,
            };
        }
    }
    let mut chains = Vec::new();
    let mut row = 0;
    for f in 0..c.flights {
        let seg: Vec<[f64; 8]> = (0..=c.pulses)
            .map(|_| {
                let v = nalgebra::SVector::<f64, 8>::from_fn(|_, _| n01.sample(&mut rng));
                let x = lower * v;
                std::array::from_fn(|i| if c.noise > 0.0 { x[i] } else { 0.0 })
            })
            .collect();
        let mut pulses = Vec::new();
        for k in 0..c.pulses {
            let xi = [
                0.06 * n01.sample(&mut rng),
                0.06 * n01.sample(&mut rng),
                4e-3 * n01.sample(&mut rng),
                4e-3 * n01.sample(&mut rng),
            ];
            let z = 0.3 + 0.5 * (k as f64) / (c.pulses as f64);
            let frame = frame_block(z, 2e-5);
            let ev = eval(&xi, g);
            let mut m = [0.0; N_JOINT];
            for r in 0..N_JOINT {
                let fr: f64 = (0..N_FRAME).map(|q| frame[r][q] * g[FRAME0 + q]).sum();
                let noise = if r < 4 { seg[k][r] } else { seg[k + 1][r] - seg[k][r] };
                let scatter = if r >= 4 { c.tau[(r - 4) / 2] * n01.sample(&mut rng) } else { 0.0 };
                m[r] = ev.m[r] + fr + noise + scatter;
            }
            let prev = if k == 0 { [[0.0; 8]; 8] } else { cov_prev };
            pulses.push(PulseObs { row, m, cov, cov_prev: prev, frame });
            row += 1;
        }
        chains.push(Chain { flight: f as f64, pulses });
    }
    JointData { source_name: format!("synthetic seed {seed}"), chains, cov_source: CovSource::Joint, n_excluded: 0 }
}

fn perturbed(g: &[f64]) -> Vec<f64> {
    g.iter().enumerate().map(|(i, v)| if i % 2 == 0 { v * 1.3 } else { v * 0.8 }).collect()
}

fn loose_frame() -> FramePrior {
    FramePrior::Gaussian { tilt_cov_rad2: [[100.0, 0.0], [0.0, 100.0]], offset_sd_m: 10.0 }
}

/// Noise-free data return the truth to 1e-9 relative, the frame included.
#[test]
fn noise_free_returns_the_truth() {
    let g = truth();
    let c = Campaign { flights: 6, pulses: 12, noise: 0.0, tau: [0.0; 2] };
    let data = campaign(&c, &g, 1);
    let opts = JointOptions { scatter: false, frame: loose_frame(), ..Default::default() };
    let fit = fit_joint(&data, &perturbed(&g), &opts).unwrap();
    for (i, &want) in g.iter().enumerate() {
        // Relative to the size of the field's b's (a zero b is checked against them).
        let tol = 1e-9 * want.abs().max(if i < N_B { 1e-4 } else { 1e-3 });
        assert!((fit.values[i] - want).abs() <= tol, "{}: {} vs {want}", fit.names[i], fit.values[i]);
    }
    assert!(fit.chi2 < 1e-12, "χ² {}", fit.chi2);
}

/// Over seeds, every b and the frame tilt come back with z = (estimate −
/// truth)/stderr of mean ≈ 0 and sd ≈ 1, at a noise where the per-pulse
/// geometry errors are 5% of the regressors' spread and correlate with the
/// impulse errors.
#[test]
fn error_bars_are_calibrated_over_seeds() {
    let g = truth();
    let c = Campaign { flights: 8, pulses: 15, noise: 1.0, tau: [0.0; 2] };
    let prior = FramePrior::Gaussian { tilt_cov_rad2: [[4e-6, 0.0], [0.0, 4e-6]], offset_sd_m: 2e-3 };
    let opts = JointOptions { scatter: false, frame: prior, ..Default::default() };
    let seeds = 40;
    let checked: Vec<usize> = vec![0, 1, 3, 4, 8, 11, FRAME0, FRAME0 + 1];
    let mut z: Vec<Vec<f64>> = vec![Vec::new(); checked.len()];
    for seed in 0..seeds {
        let data = campaign(&c, &g, 100 + seed);
        let fit = fit_joint(&data, &perturbed(&g), &opts).unwrap();
        for (a, &i) in checked.iter().enumerate() {
            let sd = fit.covariance[i][i].sqrt();
            z[a].push((fit.values[i] - g[i]) / sd);
        }
    }
    let mut pooled = 0.0;
    for (a, &i) in checked.iter().enumerate() {
        let n = z[a].len() as f64;
        let mean = z[a].iter().sum::<f64>() / n;
        let sd = (z[a].iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        pooled += sd * sd / checked.len() as f64;
        // 40 seeds: the mean of z has sd 0.16, its sd about 0.11.
        assert!(mean.abs() < 0.5, "{}: mean z {mean:.2}", model::global_name(i));
        assert!((0.7..1.35).contains(&sd), "{}: sd z {sd:.2}", model::global_name(i));
    }
    assert!((0.85..1.15).contains(&pooled.sqrt()), "pooled sd z {:.2}", pooled.sqrt());
}

/// τ from the marginal likelihood: a campaign with scatter gets it back
/// within its profile interval's reach, one without gets an interval from 0.
#[test]
fn scatter_is_estimated_from_the_marginal_likelihood() {
    let g = truth();
    let tau = [6e-7, 0.0];
    let c = Campaign { flights: 12, pulses: 15, noise: 1.0, tau };
    let data = campaign(&c, &g, 7);
    let fit = fit_joint(&data, &perturbed(&g), &JointOptions::default()).unwrap();
    let t = fit.tau.as_ref().unwrap();
    let [lo, hi] = t[0].interval_68;
    let (lo, hi) = (lo.unwrap(), hi.unwrap());
    let width = hi - lo;
    assert!(lo < t[0].tau && t[0].tau < hi, "{t:?}");
    assert!((t[0].tau - tau[0]).abs() < 2.0 * width, "τ_m {} vs {} (68% [{lo}, {hi}])", t[0].tau, tau[0]);
    assert!(t[1].interval_68[0] == Some(0.0), "τ_L: {:?}", t[1]);
}

/// A campaign whose regressors carry no information on a width or the
/// frame gives `undetermined`, not a number with a zero error.
#[test]
fn an_unidentifiable_problem_is_undetermined() {
    let g = truth();
    let c = Campaign { flights: 3, pulses: 6, noise: 1.0, tau: [0.0; 2] };
    let mut data = campaign(&c, &g, 3);
    for p in data.chains.iter_mut().flat_map(|c| c.pulses.iter_mut()) {
        // Every pulse at the same pose: the slopes cannot be told apart.
        p.m[..4].copy_from_slice(&[0.01, 0.0, 0.001, 0.0]);
        // Geometry errors 1e-6 of the synthetic ones (V → D·V·D keeps V positive definite).
        for r in 0..4 {
            for q in 0..8 {
                p.cov[r][q] *= 1e-6;
                p.cov[q][r] *= 1e-6;
                p.cov_prev[r][q] *= 1e-6;
                p.cov_prev[q][r] *= 1e-6;
            }
        }
    }
    let opts = JointOptions { scatter: false, linear: true, frame: FramePrior::Fixed, ..Default::default() };
    let err = fit_joint(&data, &perturbed(&g), &opts).unwrap_err();
    assert!(matches!(err, JointError::Undetermined { .. }), "{err}");
}

/// A plane section from the fit holds σ = 1/√u and its error by dσ/du.
#[test]
fn the_plane_section_maps_u_to_sigma() {
    let g = truth();
    let c = Campaign { flights: 6, pulses: 12, noise: 1.0, tau: [0.0; 2] };
    let data = campaign(&c, &g, 5);
    let fit = fit_joint(&data, &perturbed(&g), &JointOptions { scatter: false, ..Default::default() }).unwrap();
    let plane = fit.plane_section();
    let f = plane.c_m_s.as_ref().unwrap();
    let u = fit.values[N_B];
    let sigma = f.params["sigma_theta"].unwrap();
    assert!((sigma - 1.0 / u.sqrt()).abs() < 1e-15 * sigma);
    let se = f.stderr.as_ref().unwrap()["sigma_theta"].unwrap();
    assert!((se - 0.5 * u.powf(-1.5) * fit.covariance[N_B][N_B].sqrt()).abs() < 1e-12 * se);
    let cov = f.covariance.as_ref().unwrap();
    assert_eq!(cov.params[0], "b_theta");
    assert!((cov.matrix[0][0] - fit.covariance[0][0]).abs() < 1e-30);
    let s = fit.slope_covariance();
    assert_eq!(s[0][2], fit.covariance[0][3]);
    assert_eq!(fit.field_reports().len(), 4);
}
