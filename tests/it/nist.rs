//! NIST StRD certification of the Levenberg–Marquardt engine.
//!
//! Parses the unmodified NIST data files in `tests/data/nist/` (model
//! coefficients, both starting vectors, certified values, data `y x`),
//! fits each dataset from both starts with the engine's default options and
//! checks the log relative error LRE = −log10(|x − c|/|c|):
//! ≥ 6 on the parameters and ≥ 4 on the standard deviations (the certified
//! standard deviations are the reduced-χ²-scaled ones, the engine's default).
//!
//! Honesty rule, for every dataset and start: a fit that claims
//! `Converged` must meet the certification thresholds; a wrong answer may
//! never be reported as converged. Starts listed in [`UNSOLVED`] must not
//! claim convergence (the list documents why they stay unsolved).

use fitcoupling::fit::lm::{check_jacobian, fit};
use fitcoupling::fit::{FitOptions, Problem};
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;
use std::path::PathBuf;

/// A NIST dataset: data, starts and certified values.
struct Dataset {
    name: &'static str,
    x: Vec<f64>,
    y: Vec<f64>,
    starts: [Vec<f64>; 2],
    certified: Vec<f64>,
    certified_sd: Vec<f64>,
    certified_rss: f64,
}

fn parse_num(s: &str, file: &str, line: usize) -> f64 {
    s.parse::<f64>().unwrap_or_else(|e| panic!("{file}:{line}: cannot parse {s:?}: {e}"))
}

fn load(name: &'static str) -> Dataset {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/nist").join(format!("{name}.dat"));
    let file = path.display().to_string();
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{file}: {e}"));
    let (mut s1, mut s2, mut c, mut sd) = (vec![], vec![], vec![], vec![]);
    let (mut x, mut y) = (vec![], vec![]);
    let mut rss = f64::NAN;
    let mut in_data = false;
    for (k, line) in text.lines().enumerate() {
        let toks: Vec<&str> = line.split_whitespace().collect();
        if in_data {
            if toks.len() == 2 {
                y.push(parse_num(toks[0], &file, k + 1));
                x.push(parse_num(toks[1], &file, k + 1));
            }
            continue;
        }
        if toks.len() == 6 && toks[0].starts_with('b') && toks[1] == "=" {
            s1.push(parse_num(toks[2], &file, k + 1));
            s2.push(parse_num(toks[3], &file, k + 1));
            c.push(parse_num(toks[4], &file, k + 1));
            sd.push(parse_num(toks[5], &file, k + 1));
        } else if line.starts_with("Residual Sum of Squares:") {
            rss = parse_num(toks[toks.len() - 1], &file, k + 1);
        } else if toks.len() == 3 && toks[0] == "Data:" && toks[1] == "y" && toks[2] == "x" {
            in_data = true;
        }
    }
    assert!(!x.is_empty() && !c.is_empty() && rss.is_finite(), "{file}: incomplete NIST file");
    Dataset { name, x, y, starts: [s1, s2], certified: c, certified_sd: sd, certified_rss: rss }
}

/// A NIST model with its analytic Jacobian.
struct Nist {
    name: &'static str,
    x: Vec<f64>,
    y: Vec<f64>,
    n_params: usize,
}

impl Nist {
    /// Model value and gradient ∂f/∂b at one x.
    fn eval(&self, b: &[f64], x: f64, g: &mut [f64]) -> f64 {
        match self.name {
            "Misra1a" | "BoxBOD" => {
                let e = (-b[1] * x).exp();
                g[0] = 1.0 - e;
                g[1] = b[0] * x * e;
                b[0] * (1.0 - e)
            }
            "Misra1b" => {
                let q = 1.0 + 0.5 * b[1] * x;
                g[0] = 1.0 - q.powi(-2);
                g[1] = b[0] * x * q.powi(-3);
                b[0] * (1.0 - q.powi(-2))
            }
            "Thurber" => {
                let num = b[0] + b[1] * x + b[2] * x * x + b[3] * x.powi(3);
                let den = 1.0 + b[4] * x + b[5] * x * x + b[6] * x.powi(3);
                let f = num / den;
                g[0] = 1.0 / den;
                g[1] = x / den;
                g[2] = x * x / den;
                g[3] = x.powi(3) / den;
                g[4] = -f * x / den;
                g[5] = -f * x * x / den;
                g[6] = -f * x.powi(3) / den;
                f
            }
            "MGH09" => {
                let num = x * x + x * b[1];
                let den = x * x + x * b[2] + b[3];
                g[0] = num / den;
                g[1] = b[0] * x / den;
                g[2] = -b[0] * num * x / (den * den);
                g[3] = -b[0] * num / (den * den);
                b[0] * num / den
            }
            "Eckerle4" => {
                let z = (x - b[2]) / b[1];
                let e = (-0.5 * z * z).exp();
                g[0] = e / b[1];
                g[1] = b[0] / (b[1] * b[1]) * e * (z * z - 1.0);
                g[2] = b[0] / (b[1] * b[1]) * e * z;
                b[0] / b[1] * e
            }
            "Lanczos1" | "Lanczos2" | "Lanczos3" => {
                let mut f = 0.0;
                for k in 0..3 {
                    let e = (-b[2 * k + 1] * x).exp();
                    g[2 * k] = e;
                    g[2 * k + 1] = -b[2 * k] * x * e;
                    f += b[2 * k] * e;
                }
                f
            }
            "Rat43" => {
                let e = (b[1] - b[2] * x).exp();
                let q = 1.0 + e;
                let qp = q.powf(-1.0 / b[3]);
                g[0] = qp;
                g[1] = -b[0] / b[3] * qp / q * e;
                g[2] = b[0] / b[3] * qp / q * e * x;
                g[3] = b[0] * qp * q.ln() / (b[3] * b[3]);
                b[0] * qp
            }
            "Chwirut2" => {
                let d = b[1] + b[2] * x;
                let f = (-b[0] * x).exp() / d;
                g[0] = -x * f;
                g[1] = -f / d;
                g[2] = -x * f / d;
                f
            }
            "DanWood" => {
                let p = x.powf(b[1]);
                g[0] = p;
                g[1] = b[0] * p * x.ln();
                b[0] * p
            }
            "Bennett5" => {
                let s = b[1] + x;
                let p = s.powf(-1.0 / b[2]);
                g[0] = p;
                g[1] = -b[0] / b[2] * p / s;
                g[2] = b[0] * p * s.ln() / (b[2] * b[2]);
                b[0] * p
            }
            "MGH10" => {
                let s = x + b[2];
                let e = (b[1] / s).exp();
                g[0] = e;
                g[1] = b[0] * e / s;
                g[2] = -b[0] * e * b[1] / (s * s);
                b[0] * e
            }
            "Rat42" => {
                let e = (b[1] - b[2] * x).exp();
                let q = 1.0 + e;
                g[0] = 1.0 / q;
                g[1] = -b[0] * e / (q * q);
                g[2] = b[0] * x * e / (q * q);
                b[0] / q
            }
            "Roszman1" => {
                // Principal-value arctan, as NIST specifies (not atan2).
                let s = x - b[3];
                let u = b[2] / s;
                let a = 1.0 / (PI * (1.0 + u * u));
                g[0] = 1.0;
                g[1] = -x;
                g[2] = -a / s;
                g[3] = -a * b[2] / (s * s);
                b[0] - b[1] * x - u.atan() / PI
            }
            other => panic!("no model for {other}"),
        }
    }
}

impl Problem for Nist {
    fn param_names(&self) -> Vec<String> {
        (1..=self.n_params).map(|k| format!("b{k}")).collect()
    }
    fn n_points(&self) -> usize {
        self.x.len()
    }
    fn residuals(&self, p: &DVector<f64>, out: &mut DVector<f64>) {
        let mut g = vec![0.0; self.n_params];
        for i in 0..self.x.len() {
            out[i] = self.eval(p.as_slice(), self.x[i], &mut g) - self.y[i];
        }
    }
    fn jacobian(&self, p: &DVector<f64>, out: &mut DMatrix<f64>) {
        let mut g = vec![0.0; self.n_params];
        for i in 0..self.x.len() {
            self.eval(p.as_slice(), self.x[i], &mut g);
            for (j, gj) in g.iter().enumerate() {
                out[(i, j)] = *gj;
            }
        }
    }
}

fn problem(d: &Dataset) -> Nist {
    Nist { name: d.name, x: d.x.clone(), y: d.y.clone(), n_params: d.certified.len() }
}

/// The datasets the issue requires, then the rest of the shipped files.
const REQUIRED: [&str; 12] = [
    "Misra1a", "Thurber", "MGH09", "Eckerle4", "Lanczos3", "Rat43", "BoxBOD", "Chwirut2", "DanWood", "Bennett5",
    "MGH10", "Rat42",
];
const EXTRA: [&str; 4] = ["Misra1b", "Lanczos1", "Lanczos2", "Roszman1"];

/// (dataset, start 1 or 2, why the restart strategy does not solve it).
const UNSOLVED: &[(&str, usize, &str)] = &[];

fn lre(x: f64, c: f64) -> f64 {
    if x == c {
        return 15.0;
    }
    (-((x - c).abs() / c.abs()).log10()).min(15.0)
}

#[test]
fn nist_analytic_jacobians_match_central_differences() {
    for name in REQUIRED.iter().chain(EXTRA.iter()) {
        let d = load(name);
        let prob = problem(&d);
        for at in [&d.starts[0], &d.starts[1], &d.certified] {
            let err = check_jacobian(&prob, at);
            assert!(err < 1e-6, "{name}: Jacobian relative error {err:.2e} at {at:?}");
        }
    }
}

#[test]
fn nist_rat43_certified_sd_use_n_minus_p_dof() {
    // README caveat: the file says 9 dof; 11 = 15 − 4 is what its residual SD uses.
    let d = load("Rat43");
    assert_eq!(d.x.len() - d.certified.len(), 11);
}

/// The smallest LRE over the parameters and over the standard deviations
/// (0 for an undetermined standard deviation).
fn lres(rep: &fitcoupling::fit::FitReport, d: &Dataset) -> (f64, f64) {
    let lre_p = rep.params.iter().zip(&d.certified).map(|(x, c)| lre(*x, *c)).fold(f64::INFINITY, f64::min);
    let lre_sd = rep
        .stderr
        .iter()
        .zip(&d.certified_sd)
        .map(|(x, c)| x.map_or(0.0, |x| lre(x, *c)))
        .fold(f64::INFINITY, f64::min);
    (lre_p, lre_sd)
}

#[test]
fn nist_certified_values_from_both_starts() {
    let opts = FitOptions::default();
    let mut failures = Vec::new();
    let mut table = String::new();
    for name in REQUIRED.iter().chain(EXTRA.iter()) {
        let d = load(name);
        let prob = problem(&d);
        let required = REQUIRED.contains(name);
        for (s, start) in d.starts.iter().enumerate() {
            let start_no = s + 1;
            let unsolved = UNSOLVED.iter().find(|(n, k, _)| n == name && *k == start_no);
            let rep = match fit(&prob, start, &opts) {
                Ok(r) => r,
                Err(e) => {
                    failures.push(format!("{name} start {start_no}: error {e}"));
                    continue;
                }
            };
            let (lre_p, lre_sd) = lres(&rep, &d);
            let lre_rss = lre(rep.chi2, d.certified_rss);
            table.push_str(&format!(
                "{name:9} start {start_no}: LRE params {lre_p:5.1} sd {lre_sd:5.1} rss {lre_rss:5.1} nfev {:5} {:?}\n",
                rep.evaluations, rep.termination
            ));
            let converged = rep.termination.is_converged();
            // Lanczos1: RSS ≈ 1e-25, its SDs are not reproducible in double
            // precision beyond ~3 digits (NIST README); parameters still are.
            let sd_threshold = if *name == "Lanczos1" { 2.0 } else { 4.0 };
            // The certified RSS is a by-product; it must match too (Lanczos1: ~3 digits).
            let rss_threshold = if *name == "Lanczos1" { 2.0 } else { 6.0 };
            let certified = lre_p >= 6.0 && lre_sd >= sd_threshold && lre_rss >= rss_threshold;
            if let Some((_, _, why)) = unsolved {
                if converged {
                    failures.push(format!("{name} start {start_no}: listed unsolved ({why}) but claims convergence"));
                }
            } else if converged && !certified {
                failures.push(format!("{name} start {start_no}: claims convergence but LRE {lre_p:.1}/{lre_sd:.1}"));
            } else if required && !converged {
                failures.push(format!("{name} start {start_no}: not solved: {:?}", rep.termination));
            } else if required && !certified {
                failures.push(format!("{name} start {start_no}: LRE {lre_p:.1}/{lre_sd:.1}"));
            }
        }
    }
    println!("{table}");
    assert!(failures.is_empty(), "NIST failures:\n{}\n{table}", failures.join("\n"));
}

/// The compressed problem (`FitOptions::compress`, normal-equation R with a
/// QR fallback for ill-conditioned Jacobians, used by the coupling fits) is
/// held to the same certification from NIST start 2: every required dataset
/// converges to LRE ≥ 6 on the parameters and ≥ 4 on the standard deviations.
/// This covers both paths: the well-conditioned datasets take the Cholesky
/// one, MGH09, Bennett5, Lanczos3, … the QR one.
#[test]
fn nist_certified_values_with_the_compressed_problem() {
    let opts = FitOptions::default().with_compression(true);
    let mut failures = Vec::new();
    for name in REQUIRED {
        let d = load(name);
        let prob = problem(&d);
        let rep = fit(&prob, &d.starts[1], &opts).unwrap();
        let (lre_p, lre_sd) = lres(&rep, &d);
        println!("{name:9} compressed: LRE params {lre_p:5.1} sd {lre_sd:5.1} nfev {}", rep.evaluations);
        if !(rep.termination.is_converged() && lre_p >= 6.0 && lre_sd >= 4.0) {
            failures.push(format!("{name}: LRE {lre_p:.1}/{lre_sd:.1}, {:?}", rep.termination));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn boxbod_start1_single_run_is_not_claimed_converged() {
    // The crate alone stops at a wrong point from start 1 and calls it
    // converged; the engine's checks must refuse it, and the restart fixes it.
    let d = load("BoxBOD");
    let prob = problem(&d);
    let single = fit(&prob, &d.starts[0], &FitOptions::default().with_max_restarts(0)).unwrap();
    assert!(!single.termination.is_converged(), "{:?} at {:?}", single.termination, single.params);
    let rel = (single.chi2 - d.certified_rss) / d.certified_rss;
    assert!(rel > 0.1, "the single run's χ² {} is not the certified one", single.chi2);
    let full = fit(&prob, &d.starts[0], &FitOptions::default()).unwrap();
    assert!(matches!(full.termination, fitcoupling::fit::Termination::Converged { restarts: 1.., .. }));
}
