//! Acceptance tests of the coupling-model fits (issue 3, part 2): agreement
//! with scipy, recovery and calibration of the error bars over many seeds,
//! undamped widths, bad input, and the `fitcoupling fit` command.

use std::path::{Path, PathBuf};

use assert_cmd::Command;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use fitcoupling::coupling::{AxialField, PlaneField, XyField};
use fitcoupling::fit::coupling_fit::{
    CouplingFitError, CouplingFitOptions, FieldReport, ParamStatus, Selection, SigmaChoice, fit_field, fit_table,
};
use fitcoupling::fit::models::ModelKind;
use fitcoupling::io::json::read_coefficients;
use fitcoupling::io::pulse_file::read_pulses;
use fitcoupling::pulses::PulseTable;

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/golden")
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// scipy agreement: b's, σ's and standard errors to 1e-6 relative.
///
/// Tolerance: both fits stop at ftol = xtol = 1e-15 on the same optimum, so
/// the parameters differ by ≲ 1e-9 relative in practice; the standard errors
/// come from the Jacobian at those points and from two SVDs (≲ 1e-8). The
/// 1e-6 of the issue leaves room for platform rounding only. χ² is checked
/// to the same tolerance, and the widths must be fitted (not undamped).
#[test]
fn agrees_with_scipy_golden_values() {
    let text = std::fs::read_to_string(golden_dir().join("lorentz_golden.json")).unwrap();
    let golden: serde_json::Value = serde_json::from_str(&text).unwrap();
    let cases = golden["cases"].as_array().unwrap();
    assert!(cases.len() >= 5);
    for case in cases {
        let name = case["name"].as_str().unwrap();
        let table = read_pulses(&golden_dir().join(case["table"].as_str().unwrap())).unwrap();
        let field = case["field"].as_str().unwrap();
        let fit = fit_field(&table, field, &CouplingFitOptions::default()).unwrap();
        let r = &fit.report;
        assert!(r.stats.termination.is_converged(), "{name}: {:?}", r.stats.termination);
        assert_eq!(r.stats.n_points as u64, case["n_points"].as_u64().unwrap());
        assert_eq!(r.stats.dof as u64, case["dof"].as_u64().unwrap());
        let absolute = case["absolute_sigma"].as_bool().unwrap();
        assert_eq!(r.stats.sigma_mode == fitcoupling::fit::SigmaMode::Absolute, absolute, "{name}");
        let mut worst = (0.0f64, 0.0f64);
        for (p, v) in case["params"].as_object().unwrap() {
            let ours = r.param(p).unwrap();
            let value = ours.value.unwrap_or_else(|| panic!("{name}.{p}: undamped, scipy has {v}"));
            let g = v.as_f64().unwrap();
            assert!(rel(value, g) < 1e-6, "{name}.{p}: ours {value:e}, scipy {g:e}, rel {:e}", rel(value, g));
            let se = ours.stderr.unwrap();
            let gs = case["stderr"][p].as_f64().unwrap();
            assert!(rel(se, gs) < 1e-6, "{name}.{p} stderr: ours {se:e}, scipy {gs:e}, rel {:e}", rel(se, gs));
            worst = (worst.0.max(rel(value, g)), worst.1.max(rel(se, gs)));
        }
        eprintln!("{name}: largest relative difference to scipy: values {:.1e}, stderr {:.1e}", worst.0, worst.1);
        let chi2 = case["chi2"].as_f64().unwrap();
        assert!(rel(r.stats.chi2, chi2) < 1e-6, "{name} chi2: {} vs {chi2}", r.stats.chi2);
    }
}

// ---------------------------------------------------------------- synthetic data

struct Synth {
    rng: ChaCha8Rng,
}

impl Synth {
    fn new(seed: u64) -> Self {
        Synth { rng: ChaCha8Rng::seed_from_u64(seed) }
    }
    fn uniform(&mut self, n: usize, half: f64) -> Vec<f64> {
        (0..n).map(|_| self.rng.random_range(-half..half)).collect()
    }
    fn normal(&mut self) -> f64 {
        self.rng.sample::<f64, _>(StandardNormal)
    }
}

const PLANE_TRUTH: PlaneField = PlaneField {
    b_theta: -1.1459e-4,
    b_s: -4.0e-4,
    b_k: 3.0e-5,
    sigma_theta: Some(0.05),
    sigma_s: Some(3.0e-3),
    sigma_k: Some(5.0e-3),
};

/// A plane-model table (c_m_s) from `f` plus Gaussian noise of `noise`.
fn plane_table(seed: u64, n: usize, f: &PlaneField, noise: f64) -> PulseTable {
    let mut s = Synth::new(seed);
    let th = s.uniform(n, 0.08);
    let rs = s.uniform(n, 6e-3);
    let rk = s.uniform(n, 6e-3);
    let c: Vec<f64> = (0..n).map(|i| f.eval(th[i], rs[i], rk[i]) + noise * s.normal()).collect();
    PulseTable::new(format!("synthetic-{seed}"))
        .with_column("theta_rad", th)
        .unwrap()
        .with_column("r_s_m", rs)
        .unwrap()
        .with_column("r_k_m", rk)
        .unwrap()
        .with_column("c_m_s", c)
        .unwrap()
}

/// Coverage counts of 1σ and 95% t-intervals per parameter.
#[derive(Default)]
struct Coverage {
    one_sigma: Vec<usize>,
    ci95: Vec<usize>,
    n: usize,
}

impl Coverage {
    fn add(&mut self, r: &FieldReport, names: &[&str], truth: &[f64]) {
        if self.one_sigma.is_empty() {
            self.one_sigma = vec![0; names.len()];
            self.ci95 = vec![0; names.len()];
        }
        self.n += 1;
        for (c, (name, t)) in names.iter().zip(truth).enumerate() {
            let p = r.param(name).unwrap();
            let (v, se) = (p.value.unwrap(), p.stderr.unwrap());
            if (v - t).abs() <= se {
                self.one_sigma[c] += 1;
            }
            let [lo, hi] = p.interval.unwrap();
            if lo.unwrap() <= *t && *t <= hi.unwrap() {
                self.ci95[c] += 1;
            }
        }
    }

    /// Every parameter: 95% coverage in [93%, 97%], 1σ coverage 68% ± 4%.
    fn check(&self, what: &str, names: &[&str]) {
        for (c, name) in names.iter().enumerate() {
            let f95 = self.ci95[c] as f64 / self.n as f64;
            let f68 = self.one_sigma[c] as f64 / self.n as f64;
            eprintln!("{what} {name}: 95% coverage {f95:.3}, 1σ coverage {f68:.3} over {} seeds", self.n);
            assert!((0.93..=0.97).contains(&f95), "{what} {name}: 95% coverage {f95}");
            assert!((0.64..=0.72).contains(&f68), "{what} {name}: 1σ coverage {f68}");
        }
    }
}

/// Recovery and calibration, Eq. (18), unweighted (covariance scaled by the
/// reduced χ²). 1000 seeds rather than the minimum 200: with 200 the
/// binomial spread of a true 95% coverage is ±1.5%, so the 93–97% window
/// would be only ±1.3σ wide and pass or fail by luck; with 1000 it is ±2.9σ.
#[test]
fn plane_error_bars_are_calibrated() {
    let names = ["b_theta", "b_s", "b_k"];
    let f = PLANE_TRUTH;
    let truth = [f.b_theta, f.b_s, f.b_k];
    let mut cov = Coverage::default();
    let mut sum = [0.0; 3];
    for seed in 0..1000 {
        let t = plane_table(seed, 60, &f, 1.5e-7);
        let r = fit_field(&t, "c_m_s", &CouplingFitOptions::default()).unwrap().report;
        assert!(r.stats.termination.is_converged(), "seed {seed}: {:?}", r.stats.termination);
        cov.add(&r, &names, &truth);
        for (c, n) in names.iter().enumerate() {
            sum[c] += r.param(n).unwrap().value.unwrap();
        }
    }
    cov.check("plane c_m_s", &names);
    // Recovery: the mean over seeds is unbiased to within a few of its errors.
    for c in 0..3 {
        let mean = sum[c] / 1000.0;
        assert!(rel(mean, truth[c]) < 0.02 || (mean - truth[c]).abs() < 2e-6, "{}: mean {mean:e}", names[c]);
    }
}

/// A plane-model table whose errors are those of the ingest: each pulse's
/// coefficient is a difference of two segment estimates, e_k = a_{k+1}·ε_{k+1}
/// − a_k·ε_k (ε independent, a_k varying per segment), so neighbouring
/// pulses are anticorrelated with ρ_k = −a_k²/(σ_k·σ_{k−1}), written to
/// `c_m_s_corr_prev`. The geometry oscillates smoothly along each flight,
/// as a real flight does: that is when independence overstates the errors.
/// Optionally the θ column is measured with noise `theta_noise` (its `_err`).
fn correlated_plane_table(seed: u64, flights: usize, pulses: usize, theta_noise: Option<f64>) -> PulseTable {
    scattered_plane_table(seed, flights, pulses, theta_noise, 0.0)
}

/// [`correlated_plane_table`] with an independent pulse-to-pulse scatter of
/// 1σ `tau` added to every c_m_s (not in its `_err`).
fn scattered_plane_table(seed: u64, flights: usize, pulses: usize, theta_noise: Option<f64>, tau: f64) -> PulseTable {
    let f = PLANE_TRUTH;
    let mut s = Synth::new(seed);
    let mut cols: [Vec<f64>; 10] = Default::default();
    for fl in 0..flights {
        let a: Vec<f64> = (0..=pulses).map(|_| 1.0e-7 * s.rng.random_range(0.7..1.3)).collect();
        let eps: Vec<f64> = (0..=pulses).map(|_| s.normal()).collect();
        let (w, ph) = (s.rng.random_range(0.3..0.6), s.rng.random_range(0.0..6.3));
        let amp = s.rng.random_range(0.03..0.08);
        for k in 0..pulses {
            let t = k as f64;
            let th = amp * (w * t + ph).sin();
            let rs = 4e-3 * (w * t + ph + 1.0).sin();
            let rk = 3e-3 * (0.7 * w * t + ph).cos();
            let e = a[k + 1] * eps[k + 1] - a[k] * eps[k];
            let err = a[k + 1].hypot(a[k]);
            let rho = if k == 0 { 0.0 } else { -a[k] * a[k] / (err * a[k].hypot(a[k - 1])) };
            let th_obs = th + theta_noise.map_or(0.0, |n| n * s.normal());
            let scatter = if tau > 0.0 { tau * s.normal() } else { 0.0 };
            let row = [
                fl as f64 + 1.0,
                k as f64 + 1.0,
                th_obs,
                rs,
                rk,
                f.eval(th, rs, rk) + e + scatter,
                err,
                rho,
                theta_noise.unwrap_or(0.0),
                0.0,
            ];
            for (c, v) in cols.iter_mut().zip(row) {
                c.push(v);
            }
        }
    }
    let names = [
        "flight",
        "pulse",
        "theta_rad",
        "r_s_m",
        "r_k_m",
        "c_m_s",
        "c_m_s_err",
        "c_m_s_corr_prev",
        "theta_rad_err",
        "r_s_m_err",
    ];
    let mut t = PulseTable::new(format!("correlated-{seed}"));
    for (name, c) in names.iter().zip(cols) {
        t = t.with_column(name, c).unwrap();
    }
    t.with_column("r_k_m_err", vec![0.0; flights * pulses]).unwrap()
}

/// Generalised least squares: with the `_corr_prev` column the 1σ and 95%
/// intervals of the b's are calibrated (as in `Coverage::check`); treating
/// the same pulses as independent overstates the errors of b_θ and b_s
/// (by 1.2–1.3× here, 1.3–2× in the whole chain; 300 seeds measure the
/// ratio to ±4%), which is why the ingest writes the correlations.
#[test]
fn correlated_pulse_errors_are_fitted_by_gls_with_calibrated_error_bars() {
    let names = ["b_theta", "b_s", "b_k"];
    let f = PLANE_TRUTH;
    let truth = [f.b_theta, f.b_s, f.b_k];
    let mut cov = Coverage::default();
    let n_seeds = 1000;
    let mut ind: Vec<Vec<(f64, f64)>> = vec![Vec::new(); 3];
    // The measurement-only estimator (no scatter τ): what this test pins is
    // the GLS of the neighbour correlations; τ has its own tests.
    let gls = CouplingFitOptions { scatter: false, ..Default::default() };
    let independent = CouplingFitOptions { pulse_correlations: false, ..gls.clone() };
    for seed in 0..n_seeds {
        let t = correlated_plane_table(50_000 + seed, 6, 12, None);
        let r = fit_field(&t, "c_m_s", &gls).unwrap().report;
        assert!(r.stats.termination.is_converged(), "seed {seed}: {:?}", r.stats.termination);
        assert_eq!(r.stats.correlated_pairs, 6 * 11);
        cov.add(&r, &names, &truth);
        if seed < 300 {
            let ri = fit_field(&t, "c_m_s", &independent).unwrap().report;
            assert_eq!(ri.stats.correlated_pairs, 0);
            for (c, n) in names.iter().enumerate() {
                let p = ri.param(n).unwrap();
                ind[c].push((p.value.unwrap(), p.stderr.unwrap()));
            }
        }
    }
    cov.check("GLS plane c_m_s", &names);
    for (c, n) in names.iter().enumerate().take(2) {
        let m = ind[c].len() as f64;
        let mean = ind[c].iter().map(|e| e.0).sum::<f64>() / m;
        let spread = (ind[c].iter().map(|e| (e.0 - mean).powi(2)).sum::<f64>() / (m - 1.0)).sqrt();
        let se = ind[c].iter().map(|e| e.1).sum::<f64>() / m;
        eprintln!("independent {n}: mean stderr / spread = {:.2}", se / spread);
        assert!(se > 1.15 * spread, "{n}: independent errors {se:e} vs spread {spread:e}");
    }
}

/// Intrinsic scatter (the default): on GLS tables with a known
/// pulse-to-pulse scatter τ (0, about the measurement error, three times
/// it), the slopes' z = (b̂ − b)/σ̂ have mean ≈ 0 and sd in [0.8, 1.25]
/// (the error-model issue's limits), τ̂'s 68% Q-profile interval covers the
/// truth, and with no scatter τ̂ is consistent with 0. Measurement-only fits
/// of the scattered tables are overconfident (sd z > 1.5), which is what τ
/// fixes.
#[test]
fn scatter_is_estimated_and_the_slopes_stay_calibrated() {
    let names = ["b_theta", "b_s"];
    let truth = [PLANE_TRUTH.b_theta, PLANE_TRUTH.b_s];
    let only = CouplingFitOptions { scatter: false, ..Default::default() };
    for (tau, seeds) in [(0.0, 300u64), (1.5e-7, 300), (4.5e-7, 300)] {
        let mut z: Vec<Vec<f64>> = vec![Vec::new(); 2];
        let mut z_only: Vec<Vec<f64>> = vec![Vec::new(); 2];
        let (mut inside, mut zero_lower) = (0, 0);
        for seed in 0..seeds {
            let t = scattered_plane_table(90_000 + seed, 6, 12, None, tau);
            let r = fit_field(&t, "c_m_s", &CouplingFitOptions::default()).unwrap().report;
            let s = r.stats.scatter.expect("τ is estimated by default");
            if s.tau_interval_68[0] <= tau && tau <= s.tau_interval_68[1] {
                inside += 1;
            }
            if s.tau_interval_68[0] == 0.0 {
                zero_lower += 1;
            }
            let ro = fit_field(&t, "c_m_s", &only).unwrap().report;
            assert!(ro.stats.scatter.is_none());
            for (c, n) in names.iter().enumerate() {
                for (rep, out) in [(&r, &mut z), (&ro, &mut z_only)] {
                    let p = rep.param(n).unwrap();
                    out[c].push((p.value.unwrap() - truth[c]) / p.stderr.unwrap());
                }
            }
        }
        let stats = |v: &[f64]| {
            let m = v.iter().sum::<f64>() / v.len() as f64;
            (m, (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() as f64 - 1.0)).sqrt())
        };
        let cover = inside as f64 / seeds as f64;
        eprintln!("τ = {tau:.1e}: τ̂ 68% interval covers {cover:.3}, lower end 0 in {zero_lower}/{seeds}");
        for c in 0..2 {
            let ((m, sd), (mo, sdo)) = (stats(&z[c]), stats(&z_only[c]));
            eprintln!("  {}: z mean {m:+.3} sd {sd:.3}; measurement-only mean {mo:+.3} sd {sdo:.3}", names[c]);
            assert!(m.abs() < 0.2, "τ = {tau}: {} mean z {m}", names[c]);
            assert!((0.8..=1.25).contains(&sd), "τ = {tau}: {} sd z {sd}", names[c]);
            if tau >= 4.5e-7 {
                assert!(sdo > 1.5, "measurement-only sd z {sdo} should show the missing scatter");
            }
        }
        if tau > 0.0 {
            assert!((cover - 0.68).abs() < 0.08, "τ = {tau}: 68% interval covers {cover}");
        } else {
            assert!(zero_lower as f64 >= 0.8 * seeds as f64, "τ = 0: lower end 0 in {zero_lower}/{seeds}");
        }
    }
}

/// Errors in the regressor θ (`theta_rad_err`) are added to the point
/// variances (effective variance): with θ noise comparable to the data
/// noise the 1σ intervals still cover ≈ 68%; without the refit
/// (`errors_in_variables: false`) the errors are too small.
#[test]
fn theta_errors_enter_the_point_variances() {
    let names = ["b_theta"];
    let truth = [PLANE_TRUTH.b_theta];
    let (mut with, mut without) = (0usize, 0usize);
    let n_seeds = 400;
    // Measurement-only (no τ), so that the effective variance alone is tested.
    let eiv = CouplingFitOptions { scatter: false, ..Default::default() };
    let exact = CouplingFitOptions { errors_in_variables: false, ..eiv.clone() };
    for seed in 0..n_seeds {
        // |∂c/∂θ|·σ_θ ≈ 1.1e-4 · 2e-3 = 2.3e-7, about the data error.
        let t = correlated_plane_table(70_000 + seed, 6, 12, Some(2e-3));
        let r = fit_field(&t, "c_m_s", &eiv).unwrap().report;
        assert!(r.stats.errors_in_variables);
        let re = fit_field(&t, "c_m_s", &exact).unwrap().report;
        assert!(!re.stats.errors_in_variables);
        for (rep, count) in [(&r, &mut with), (&re, &mut without)] {
            let p = rep.param(names[0]).unwrap();
            if (p.value.unwrap() - truth[0]).abs() <= p.stderr.unwrap() {
                *count += 1;
            }
        }
    }
    let (fw, fo) = (with as f64 / n_seeds as f64, without as f64 / n_seeds as f64);
    eprintln!("b_theta 1σ coverage: with θ errors {fw:.3}, without {fo:.3}");
    assert!((0.62..=0.74).contains(&fw), "with θ errors: {fw}");
    assert!(fo < 0.55, "without θ errors: {fo}");
}

/// Bad correlation input: out of range, duplicated pulses, and a chain that
/// is not positive definite are errors naming the file, row and column.
#[test]
fn bad_pulse_correlations_are_errors() {
    let t = correlated_plane_table(1, 2, 6, None);
    let mut rho = t.get("c_m_s_corr_prev").unwrap().to_vec();
    rho[3] = -1.2;
    let bad = t.clone().with_column("c_m_s_corr_prev", rho).unwrap();
    let e = fit_field(&bad, "c_m_s", &CouplingFitOptions::default()).unwrap_err().to_string();
    assert!(e.contains("correlated-1") && e.contains("row 4") && e.contains("c_m_s_corr_prev"), "{e}");
    let mut pulse = t.get("pulse").unwrap().to_vec();
    pulse[2] = pulse[1];
    let dup = t.clone().with_column("pulse", pulse).unwrap();
    let e = fit_field(&dup, "c_m_s", &CouplingFitOptions::default()).unwrap_err().to_string();
    assert!(e.contains("rows 2 and 3") && e.contains("flight 1, pulse 2"), "{e}");
    let strong = t.clone().with_column("c_m_s_corr_prev", vec![-0.9; 12]).unwrap();
    let e = fit_field(&strong, "c_m_s", &CouplingFitOptions::default()).unwrap_err().to_string();
    assert!(e.contains("positive definite") && e.contains("flight 1"), "{e}");
    // Correlations without a pulse column cannot be matched.
    let mut no_pulse = PulseTable::new("np.csv");
    for name in ["theta_rad", "r_s_m", "r_k_m", "c_m_s", "c_m_s_err", "c_m_s_corr_prev"] {
        no_pulse = no_pulse.with_column(name, t.get(name).unwrap().to_vec()).unwrap();
    }
    let e = fit_field(&no_pulse, "c_m_s", &CouplingFitOptions::default()).unwrap_err().to_string();
    assert!(e.contains("np.csv") && e.contains("pulse"), "{e}");
}

/// Calibration with absolute per-pulse errors (`c_m_z_err`), axial model.
#[test]
fn axial_error_bars_with_absolute_sigma_are_calibrated() {
    let f = AxialField { c0: 3.0e-4, sigma_theta: Some(0.06), sigma_r: Some(4e-3), altitude: None };
    let mut cov = Coverage::default();
    for seed in 0..1000 {
        let mut s = Synth::new(10_000 + seed);
        let n = 40;
        let th = s.uniform(n, 0.08);
        let rs = s.uniform(n, 5e-3);
        let rk = s.uniform(n, 5e-3);
        let err: Vec<f64> = (0..n).map(|_| 6e-6 * s.rng.random_range(0.5..1.5)).collect();
        let c: Vec<f64> = (0..n).map(|i| f.eval(th[i], rs[i].hypot(rk[i])) + err[i] * s.normal()).collect();
        let t = PulseTable::new("axial")
            .with_column("theta_rad", th)
            .unwrap()
            .with_column("r_s_m", rs)
            .unwrap()
            .with_column("r_k_m", rk)
            .unwrap()
            .with_column("c_m_z", c)
            .unwrap()
            .with_column("c_m_z_err", err)
            .unwrap();
        let r = fit_field(&t, "c_m_z", &CouplingFitOptions::default()).unwrap().report;
        assert_eq!(r.stats.sigma_mode, fitcoupling::fit::SigmaMode::Absolute);
        cov.add(&r, &["c0"], &[f.c0]);
    }
    cov.check("axial c_m_z", &["c0"]);
}

/// Eq. (21) recovery: every b within 4σ of the truth, widths recovered.
#[test]
fn xy_model_recovers_known_coefficients() {
    let f = XyField {
        b_theta_x: -1.1459e-4,
        b_x: -4.0e-4,
        b_theta_y: 1.0e-5,
        b_y: 5.0e-5,
        sigma_theta_x: Some(0.05),
        sigma_x: Some(3e-3),
        sigma_theta_y: Some(0.08),
        sigma_y: Some(5e-3),
    };
    let names = ["b_theta_x", "b_x", "b_theta_y", "b_y", "sigma_theta_x", "sigma_x"];
    let truth = [f.b_theta_x, f.b_x, f.b_theta_y, f.b_y, 0.05, 3e-3];
    for seed in 0..20 {
        let mut s = Synth::new(500 + seed);
        let n = 300;
        let (tx, rx, ty, ry) = (s.uniform(n, 0.08), s.uniform(n, 6e-3), s.uniform(n, 0.08), s.uniform(n, 6e-3));
        let c: Vec<f64> = (0..n).map(|i| f.eval(tx[i], rx[i], ty[i], ry[i]) + 1e-7 * s.normal()).collect();
        let t = PulseTable::new("xy")
            .with_column("theta_x_rad", tx)
            .unwrap()
            .with_column("r_x_m", rx)
            .unwrap()
            .with_column("theta_y_rad", ty)
            .unwrap()
            .with_column("r_y_m", ry)
            .unwrap()
            .with_column("c_m_x", c)
            .unwrap();
        let r = fit_field(&t, "c_m_x", &CouplingFitOptions::default()).unwrap().report;
        assert!(r.stats.termination.is_converged());
        for (name, tv) in names.iter().zip(truth) {
            let p = r.param(name).unwrap();
            let (v, se) = (p.value.unwrap(), p.stderr.unwrap());
            assert!((v - tv).abs() < 4.0 * se, "seed {seed} {name}: {v:e} ± {se:e}, truth {tv:e}");
        }
    }
}

/// An undamped truth (σ_k = ∞): σ_k is reported as null with the warning
/// "unbounded (undamped)" and a one-sided lower bound; the b's stay right.
#[test]
fn undamped_width_is_reported_as_unbounded_with_a_lower_bound() {
    let f = PlaneField { sigma_k: None, ..PLANE_TRUTH };
    let mut undamped = 0;
    for seed in 0..40 {
        let t = plane_table(900 + seed, 200, &f, 1.5e-7);
        let fit = fit_field(&t, "c_m_s", &CouplingFitOptions::default()).unwrap();
        let r = &fit.report;
        assert!(r.stats.termination.is_converged(), "{:?}", r.stats.termination);
        let p = r.param("sigma_k").unwrap();
        match p.status {
            ParamStatus::Undamped => {
                undamped += 1;
                assert_eq!((p.value, p.stderr), (None, None));
                assert!(r.warnings.iter().any(|w| w.contains("sigma_k") && w.contains("unbounded (undamped)")));
                let lb = p.lower_bound.expect("a lower bound from the u interval");
                // The data span ±6 mm: the bound is of the order of that span.
                assert!(lb > 1e-3 && lb.is_finite(), "{lb}");
                assert_eq!(fit.field.params["sigma_k"], None);
                assert_eq!(fit.field.stderr.as_ref().unwrap()["sigma_k"], None);
                let cov = fit.field.covariance.as_ref().unwrap();
                assert!(!cov.params.contains(&"sigma_k".to_string()));
                assert_eq!(r.stats.dof, 200 - 5);
            }
            ParamStatus::Fitted => {
                // A finite σ_k is allowed when noise favours it, but must be large.
                assert!(p.value.unwrap() > 6e-3, "seed {seed}: {:?}", p.value);
            }
        }
        for (name, tv) in [("b_theta", f.b_theta), ("b_s", f.b_s), ("b_k", f.b_k)] {
            let q = r.param(name).unwrap();
            assert!((q.value.unwrap() - tv).abs() < 4.0 * q.stderr.unwrap(), "seed {seed} {name}");
        }
    }
    // u = 0 is the truth; about half the noise realisations want u < 0.
    assert!(undamped >= 8, "only {undamped} of 40 seeds reported undamped");
}

// ---------------------------------------------------------------- bad input

#[test]
fn missing_column_names_file_and_column() {
    let t = plane_table(1, 50, &PLANE_TRUTH, 1e-7);
    let t2 = PulseTable::new("pulses.csv")
        .with_column("theta_rad", t.get("theta_rad").unwrap().to_vec())
        .unwrap()
        .with_column("r_s_m", t.get("r_s_m").unwrap().to_vec())
        .unwrap()
        .with_column("c_m_s", t.get("c_m_s").unwrap().to_vec())
        .unwrap();
    let e = fit_field(&t2, "c_m_s", &CouplingFitOptions::default()).unwrap_err().to_string();
    assert!(e.contains("pulses.csv") && e.contains("r_k_m"), "{e}");
    // An explicit model needs all its coefficient columns; `all` skips absent ones.
    let e = fit_table(&t, Selection::Model(ModelKind::Plane), &CouplingFitOptions::default()).unwrap_err();
    assert!(e.to_string().contains("c_L_s"), "{e}");
    let all = fit_table(&t, Selection::All, &CouplingFitOptions::default()).unwrap();
    assert_eq!(all.reports.len(), 1);
    assert!(all.skipped.iter().any(|s| s.field == "c_L_s" && s.reason.contains("absent")));
    assert!(all.skipped.iter().any(|s| s.field == "c_m_x"));
}

#[test]
fn empty_table_is_an_error() {
    let t = PulseTable::new("empty.csv").with_column("theta_rad", vec![]).unwrap();
    let e = fit_table(&t, Selection::All, &CouplingFitOptions::default()).unwrap_err();
    assert!(matches!(e, CouplingFitError::Empty { .. }) && e.to_string().contains("empty.csv"), "{e}");
    let e = fit_field(&t, "c_m_s", &CouplingFitOptions::default()).unwrap_err();
    assert!(e.to_string().contains("no rows"), "{e}");
}

#[test]
fn fewer_points_than_parameters_is_an_error() {
    let t = plane_table(2, 6, &PLANE_TRUTH, 1e-7);
    let e = fit_field(&t, "c_m_s", &CouplingFitOptions::default()).unwrap_err();
    assert!(matches!(e, CouplingFitError::TooFewPoints { n_points: 6, n_params: 6, .. }), "{e}");
    assert!(e.to_string().contains("need more rows than parameters"), "{e}");
}

#[test]
fn nan_rows_are_excluded_and_counted() {
    let t = plane_table(3, 80, &PLANE_TRUTH, 1.5e-7);
    let mut th = t.get("theta_rad").unwrap().to_vec();
    let mut c = t.get("c_m_s").unwrap().to_vec();
    th[5] = f64::NAN;
    c[9] = f64::INFINITY;
    c[5] = f64::NAN;
    let bad = PulseTable::new("nan.csv")
        .with_column("theta_rad", th.clone())
        .unwrap()
        .with_column("r_s_m", t.get("r_s_m").unwrap().to_vec())
        .unwrap()
        .with_column("r_k_m", t.get("r_k_m").unwrap().to_vec())
        .unwrap()
        .with_column("c_m_s", c.clone())
        .unwrap();
    let r = fit_field(&bad, "c_m_s", &CouplingFitOptions::default()).unwrap();
    assert_eq!(r.report.stats.n_points, 78);
    assert_eq!(r.report.stats.n_excluded, 2);
    assert_eq!(r.report.stats.excluded_by_column["theta_rad"], 1);
    assert_eq!(r.report.stats.excluded_by_column["c_m_s"], 2);
    assert_eq!(r.field.fit.as_ref().unwrap()["n_excluded"], 2);
    // Same numbers as a fit of the table without those rows.
    let keep =
        |v: &[f64]| -> Vec<f64> { v.iter().enumerate().filter(|(i, _)| *i != 5 && *i != 9).map(|x| *x.1).collect() };
    let clean = PulseTable::new("clean")
        .with_column("theta_rad", keep(&th))
        .unwrap()
        .with_column("r_s_m", keep(t.get("r_s_m").unwrap()))
        .unwrap()
        .with_column("r_k_m", keep(t.get("r_k_m").unwrap()))
        .unwrap()
        .with_column("c_m_s", keep(&c))
        .unwrap();
    let r2 = fit_field(&clean, "c_m_s", &CouplingFitOptions::default()).unwrap();
    for p in ["b_theta", "b_s", "sigma_s"] {
        assert_eq!(r.report.param(p).unwrap().value, r2.report.param(p).unwrap().value);
    }
    // All rows NaN: a clear error, not a fit.
    let all_nan = PulseTable::new("nan2.csv")
        .with_column("theta_rad", vec![f64::NAN; 20])
        .unwrap()
        .with_column("r_s_m", vec![0.0; 20])
        .unwrap()
        .with_column("r_k_m", vec![0.0; 20])
        .unwrap()
        .with_column("c_m_s", vec![0.0; 20])
        .unwrap();
    let e = fit_field(&all_nan, "c_m_s", &CouplingFitOptions::default()).unwrap_err().to_string();
    assert!(e.contains("nan2.csv") && e.contains("0 usable rows") && e.contains("20 excluded"), "{e}");
}

#[test]
fn constant_inputs_give_a_flagged_report() {
    let t = plane_table(4, 60, &PLANE_TRUTH, 1.5e-7);
    let c = PulseTable::new("const.csv")
        .with_column("theta_rad", vec![0.02; 60])
        .unwrap()
        .with_column("r_s_m", t.get("r_s_m").unwrap().to_vec())
        .unwrap()
        .with_column("r_k_m", vec![0.0; 60])
        .unwrap()
        .with_column("c_m_s", t.get("c_m_s").unwrap().to_vec())
        .unwrap();
    let r = fit_field(&c, "c_m_s", &CouplingFitOptions::default()).unwrap().report;
    assert!(!r.stats.termination.is_converged(), "{:?}", r.stats.termination);
    assert!(r.warnings.iter().any(|w| w.contains("theta_rad") && w.contains("constant")), "{:?}", r.warnings);
    assert!(r.warnings.iter().any(|w| w.contains("r_k_m") && w.contains("constant")));
    assert!(r.warnings.iter().any(|w| w.contains("undetermined") || w.contains("rank-deficient")));
    // Every coefficient column constant too: still no panic.
    let z = PulseTable::new("zero.csv")
        .with_column("theta_rad", vec![0.0; 20])
        .unwrap()
        .with_column("r_s_m", vec![0.0; 20])
        .unwrap()
        .with_column("r_k_m", vec![0.0; 20])
        .unwrap()
        .with_column("c_m_s", vec![0.0; 20])
        .unwrap();
    let r = fit_field(&z, "c_m_s", &CouplingFitOptions::default());
    if let Ok(f) = r {
        assert!(!f.report.stats.termination.is_converged() || !f.report.warnings.is_empty());
    }
}

#[test]
fn absolute_sigma_without_err_column_is_an_error() {
    let t = plane_table(5, 50, &PLANE_TRUTH, 1e-7);
    let opts = CouplingFitOptions { sigma: SigmaChoice::Absolute, ..Default::default() };
    let e = fit_field(&t, "c_m_s", &opts).unwrap_err().to_string();
    assert!(e.contains("c_m_s_err"), "{e}");
}

// ---------------------------------------------------------------- CLI

fn cmd() -> Command {
    Command::cargo_bin("fitcoupling").unwrap()
}

#[test]
fn cli_fit_writes_coefficients_and_report() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("coeffs.json");
    let pulses = golden_dir().join("plane_pulses.csv");
    let a = cmd()
        .args(["fit", pulses.to_str().unwrap(), "--model", "all", "--energy", "110", "--rep-rate", "25", "--out"])
        .arg(&out)
        .assert()
        .success();
    let stdout = String::from_utf8(a.get_output().stdout.clone()).unwrap();
    for s in ["[[Fit c_m_s]]", "[[Variables]]", "N/(MW·deg)", "N/(MW·mm)", "mN·m/(MW·deg)", "[[Correlations]]"] {
        assert!(stdout.contains(s), "missing {s:?} in\n{stdout}");
    }
    assert!(stdout.contains("skipped c_L_k"), "{stdout}");
    let file = read_coefficients(&out).unwrap();
    let laser = file.laser.unwrap();
    assert_eq!((laser.pulse_energy_j, laser.rep_rate_hz), (110.0, 25.0));
    let f = file.plane.as_ref().unwrap().c_m_s.as_ref().unwrap();
    assert!(f.params["b_theta"].unwrap() < 0.0);
    let fit = f.fit.as_ref().unwrap();
    for k in ["n_points", "n_excluded", "dof", "chi2", "reduced_chi2", "termination", "evaluations"] {
        assert!(fit.get(k).is_some(), "fit.{k} missing");
    }
    assert_eq!(f.covariance.as_ref().unwrap().params.len(), 6);
    // --json prints the same report as JSON.
    let a = cmd()
        .args(["fit", pulses.to_str().unwrap(), "--model", "plane", "--json", "--out"])
        .arg(dir.path().join("c2.json"))
        .assert();
    let out2 = a.get_output();
    // c_L_k is absent: an explicit model requires it.
    assert_eq!(out2.status.code(), Some(2));
    let err = String::from_utf8(out2.stderr.clone()).unwrap();
    assert!(err.contains("plane_pulses.csv") && err.contains("c_L_k"), "{err}");
    let a = cmd()
        .args(["fit", pulses.to_str().unwrap(), "--model", "all", "--json", "--out"])
        .arg(dir.path().join("c3.json"))
        .assert()
        .success();
    let v: serde_json::Value = serde_json::from_slice(&a.get_output().stdout).unwrap();
    assert_eq!(v["fields"].as_array().unwrap().len(), 3);
    assert!(v["fields"][0]["params"][0]["paper"]["unit"].as_str().unwrap().contains("MW"));
}

#[test]
fn cli_fit_refuses_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let pulses = golden_dir().join("plane_pulses.csv");
    // Never overwrite the input.
    let copy = dir.path().join("p.csv");
    std::fs::copy(&pulses, &copy).unwrap();
    cmd().args(["fit", copy.to_str().unwrap(), "--out", copy.to_str().unwrap()]).assert().code(2);
    assert_eq!(std::fs::read(&copy).unwrap(), std::fs::read(&pulses).unwrap());
    // Empty table.
    let empty = dir.path().join("empty.csv");
    std::fs::write(&empty, "theta_rad,r_s_m,r_k_m,c_m_s\n").unwrap();
    let a = cmd().args(["fit", empty.to_str().unwrap(), "--out"]).arg(dir.path().join("o.json")).assert().code(2);
    let err = String::from_utf8(a.get_output().stderr.clone()).unwrap();
    assert!(err.contains("empty.csv") && err.contains("no rows"), "{err}");
    // Nothing fittable.
    let odd = dir.path().join("odd.csv");
    std::fs::write(&odd, "theta_rad,c_m_s\n0.1,1e-7\n0.2,2e-7\n").unwrap();
    let a = cmd().args(["fit", odd.to_str().unwrap(), "--out"]).arg(dir.path().join("o.json")).assert().code(2);
    let err = String::from_utf8(a.get_output().stderr.clone()).unwrap();
    assert!(err.contains("nothing to fit"), "{err}");
    assert!(!dir.path().join("o.json").exists());
}

/// `--profile`: profile-likelihood intervals beside the t-intervals. For the
/// b's (nearly linear directions) they must bracket the value and be close
/// to the t-interval; for the widths they follow σ = 1/√u and are asymmetric.
#[test]
fn profile_intervals_are_reported_in_si() {
    let t = plane_table(77, 120, &PLANE_TRUTH, 1.5e-7);
    let opts = CouplingFitOptions { profile: true, ..Default::default() };
    let r = fit_field(&t, "c_m_s", &opts).unwrap().report;
    for name in ["b_theta", "b_s", "b_k", "sigma_theta", "sigma_s"] {
        let p = r.param(name).unwrap();
        let v = p.value.unwrap();
        let [plo, phi] = p.profile_interval.unwrap_or_else(|| panic!("{name}: no profile interval"));
        let (plo, phi) = (plo.unwrap(), phi.unwrap());
        assert!(plo < v && v < phi, "{name}: {plo} < {v} < {phi}");
        let [tlo, thi] = p.interval.unwrap();
        let (tlo, thi) = (tlo.unwrap(), thi.unwrap());
        if name.starts_with("b_") {
            // Within 30% of the t-interval's half-widths.
            assert!(
                rel(v - plo, v - tlo) < 0.3 && rel(phi - v, thi - v) < 0.3,
                "{name}: [{plo}, {phi}] vs [{tlo}, {thi}]"
            );
        }
    }
}

#[test]
fn cli_fit_copies_craft_and_median_energy() {
    let dir = tempfile::tempdir().unwrap();
    let craft = dir.path().join("craft.json");
    std::fs::write(
        &craft,
        r#"{"name": "parabolic", "mass_kg": 0.07, "inertia_transverse_kg_m2": 1e-4, "inertia_axial_kg_m2": 1.2e-4, "com_m": [0, 0, 0.01]}"#,
    )
    .unwrap();
    let out = dir.path().join("c.json");
    let pulses = golden_dir().join("bench_plane_2000.csv");
    cmd()
        .args(["fit", pulses.to_str().unwrap(), "--model", "plane", "--rep-rate", "25", "--craft"])
        .arg(&craft)
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let file = read_coefficients(&out).unwrap();
    let c = file.craft.unwrap();
    assert_eq!((c.mass_kg, c.inertia_transverse_kg_m2, c.inertia_axial_kg_m2), (0.07, 1e-4, Some(1.2e-4)));
    // Median of the energy_J column (110 J ± 3 J noise in the generator).
    let e = file.laser.unwrap().pulse_energy_j;
    assert!((e - 110.0).abs() < 0.5, "{e}");
    let table = read_pulses(&pulses).unwrap();
    // (serde_json's default float parsing may differ from the written value by an ulp.)
    assert!(rel(e, table.median_energy_j().unwrap()) < 1e-14);
    let plane = file.plane.unwrap();
    assert!(plane.c_m_s.is_some() && plane.c_L_s.is_some() && plane.c_m_k.is_some() && plane.c_L_k.is_some());
}

/// The one-sided lower bound of an undamped width is a claim too: with a
/// finite but wide true σ_k (100 mm, seventeen times the ±6 mm span of r_k), the
/// fits that come out undamped must have σ_lower ≤ σ_true in ≥ 95% of cases
/// (the bound is built from u = 0, which is conservative when the
/// unconstrained estimate is negative). Fitted cases must cover the truth
/// with their σ interval, whose upper end may be open (∞).
#[test]
fn undamped_lower_bound_covers_a_wide_true_width() {
    let sigma_true = 0.1;
    let f = PlaneField { sigma_k: Some(sigma_true), ..PLANE_TRUTH };
    let (mut undamped, mut covered, mut fitted, mut fitted_covered) = (0, 0, 0, 0);
    for seed in 0..200 {
        let t = plane_table(7000 + seed, 150, &f, 1.5e-7);
        let r = fit_field(&t, "c_m_s", &CouplingFitOptions::default()).unwrap().report;
        let p = r.param("sigma_k").unwrap();
        match p.status {
            ParamStatus::Undamped => {
                undamped += 1;
                if p.lower_bound.is_some_and(|b| b <= sigma_true) {
                    covered += 1;
                }
            }
            ParamStatus::Fitted => {
                fitted += 1;
                let [lo, hi] = p.interval.unwrap();
                if lo.unwrap() <= sigma_true && hi.is_none_or(|h| sigma_true <= h) {
                    fitted_covered += 1;
                }
            }
        }
    }
    eprintln!("undamped {undamped} (bound covers {covered}), fitted {fitted} (interval covers {fitted_covered})");
    assert!(undamped >= 20, "{undamped}");
    assert!(covered as f64 >= 0.95 * undamped as f64, "{covered}/{undamped}");
    assert!(fitted_covered as f64 >= 0.90 * fitted as f64, "{fitted_covered}/{fitted}");
}

/// The ingest's pulse table (one hover_a flight) carries the neighbour
/// correlations and geometry errors: `fitcoupling fit` uses them by default
/// (GLS and effective variance, in the report and in `fit`), and
/// `--independent-pulses` / `--exact-geometry` switch them off.
#[test]
fn cli_fit_uses_pulse_correlations_and_geometry_errors_unless_told_not_to() {
    let dir = tempfile::tempdir().unwrap();
    let tracks = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/hover_a_flight1/tracks.csv");
    let pulses = dir.path().join("pulses.csv");
    cmd().arg("ingest").arg(&tracks).arg("--out").arg(&pulses).assert().success();
    let run = |extra: &[&str], name: &str| {
        let out = dir.path().join(name);
        let a = cmd().arg("fit").arg(&pulses).args(["--model", "axial"]).args(extra).arg("--out").arg(&out).assert();
        let stdout = String::from_utf8(a.get_output().stdout.clone()).unwrap();
        let file = read_coefficients(&out).unwrap();
        let fit = file.axial.unwrap().c_m_z.unwrap().fit.unwrap();
        (stdout, fit["correlated_pairs"].as_u64().unwrap(), fit["errors_in_variables"].as_bool().unwrap())
    };
    let (stdout, pairs, eiv) = run(&[], "gls.json");
    assert!(pairs > 10 && eiv, "{pairs} {eiv}");
    assert!(stdout.contains("generalised least squares") && stdout.contains("effective variance"), "{stdout}");
    let (stdout, pairs, eiv) = run(&["--independent-pulses", "--exact-geometry"], "ols.json");
    assert_eq!((pairs, eiv), (0, false));
    assert!(!stdout.contains("generalised least squares"), "{stdout}");
}
