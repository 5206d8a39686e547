//! The error model on whole synthetic campaigns (issue 14): the
//! pulse-to-pulse scatter τ is recovered where synth puts it and is
//! consistent with 0 where it does not; a scattered campaign of an unstable
//! craft is not sold as beam-riding; a flight of few pulses gets
//! `undetermined`, not a number with ± 0.

use crate::support::campaign as campaign_support;
use crate::support::chain;

use serde_json::Value;

use chain::synth_flights as synth;

fn scatter_of<'a>(report: &'a Value, field: &str) -> &'a Value {
    let f = report["fits"].as_array().unwrap().iter().find(|f| f["field"] == field).unwrap();
    &f["stats"]["scatter"]
}

fn interval95(s: &Value) -> (f64, f64, f64) {
    let i = s["tau_interval_95"].as_array().unwrap();
    (s["tau"].as_f64().unwrap(), i[0].as_f64().unwrap(), i[1].as_f64().unwrap())
}

/// The hover truth's c_ref = m·g/P (synth's scatter unit).
fn c_ref() -> f64 {
    let t = chain::truth_json("truth_hover.json");
    let (m, e, f) = (
        t["craft"]["mass_kg"].as_f64().unwrap(),
        t["laser"]["pulse_energy_J"].as_f64().unwrap(),
        t["laser"]["rep_rate_Hz"].as_f64().unwrap(),
    );
    m * fitcoupling::units::G0_M_S2 / (e * f)
}

/// 2% scatter: τ of c_m_s (truth 0.02·c_ref) and of c_L_s (truth
/// 0.02·c_ref·10 mm) inside their 95% intervals; no scatter: both 95%
/// intervals reach 0.
#[test]
fn scatter_is_recovered_and_consistent_with_zero_without_it() {
    let dir = tempfile::tempdir().unwrap();
    let rel = 0.02;
    let truth = [("c_m_s", rel * c_ref()), ("c_L_s", rel * c_ref() * 0.01)];
    for seed in [3, 4] {
        let exp = dir.path().join(format!("scatter{seed}"));
        synth("truth_hover.json", &exp, 30, seed, 0.3, &["--impulse-scatter", "0.02"]);
        let (_, rep) = campaign_support::main_job(&exp.join("tracks.csv"));
        for (field, t) in truth {
            let (tau, lo, hi) = interval95(scatter_of(&rep, field));
            eprintln!("seed {seed} {field}: τ̂ = {tau:.3e}, 95% [{lo:.3e}, {hi:.3e}], truth {t:.3e}");
            assert!(lo <= t && t <= hi, "seed {seed} {field}: truth τ {t:e} outside [{lo:e}, {hi:e}]");
            assert!(lo > 0.0, "seed {seed} {field}: a 2% scatter is detected");
        }
        let exp = dir.path().join(format!("clean{seed}"));
        synth("truth_hover.json", &exp, 30, seed, 0.3, &[]);
        let (_, rep) = campaign_support::main_job(&exp.join("tracks.csv"));
        for (field, _) in truth {
            let (tau, lo, hi) = interval95(scatter_of(&rep, field));
            eprintln!("seed {seed} {field} without scatter: τ̂ = {tau:.3e}, 95% [{lo:.3e}, {hi:.3e}]");
            assert_eq!(lo, 0.0, "seed {seed} {field}: no scatter, but τ ≥ {lo:e} at 95%");
        }
    }
}

/// The campaign the issue reports (truth unstable-oscillatory, δ < 0, with
/// pulse-to-pulse scatter) must not be headlined as beam-riding: the
/// headline gives P(unstable-oscillatory) ≥ 0.5, or calls the verdict
/// uncertain or undetermined. Here: 2% scatter at 0.3 px, three seeds.
#[test]
fn scattered_unstable_campaign_is_not_sold_as_beam_riding() {
    assert_eq!(chain::truth_analysis("truth_hover.json").verdict.as_str(), "unstable-oscillatory");
    let dir = tempfile::tempdir().unwrap();
    for seed in [1, 2, 3] {
        let exp = dir.path().join(format!("s{seed}"));
        synth("truth_hover.json", &exp, 30, seed, 0.3, &["--impulse-scatter", "0.02"]);
        let (_, rep) = campaign_support::main_job(&exp.join("tracks.csv"));
        let h = &rep["headline"];
        let p_osc = rep["uncertainty"]["p_unstable_oscillatory"].as_f64().unwrap();
        eprintln!("seed {seed}: headline {h}, P(unstable-oscillatory) = {p_osc:.3}");
        let honest = p_osc >= 0.5 || h["verdict"] == "undetermined" || h["uncertain"] == true;
        assert!(honest, "seed {seed}: {h}");
        if h["verdict"] == "beam-riding" {
            assert_eq!(h["uncertain"], true, "seed {seed}: beam-riding must be worded uncertain here");
        }
        let cond = h["conditions"].as_array().unwrap().iter().map(|c| c.as_str().unwrap()).collect::<Vec<_>>();
        assert!(cond.iter().any(|c| c.starts_with("scatter ") && c.contains("c_m_s τ")), "{cond:?}");
    }
}

/// A single flight of 9 pulses cannot carry six parameters per field: the
/// headline is `undetermined` with the reason. With `--linear` (three
/// parameters) the headline names the model it rests on.
#[test]
fn a_nine_pulse_flight_is_undetermined() {
    let dir = tempfile::tempdir().unwrap();
    let exp = dir.path().join("one");
    // Pulses at t = k/25 < 0.36 s: nine.
    synth("truth_hover.json", &exp, 1, 7, 0.3, &["--duration-s", "0.36"]);
    let (_, rep) = chain::main_job(&exp.join("tracks.csv"), &exp.join("out"));
    let h = &rep["headline"];
    eprintln!("{h}");
    assert_eq!(h["verdict"], "undetermined", "{h}");
    assert!(h["probability"].is_null());
    let reasons = h["reasons"].as_array().unwrap();
    assert!(reasons.iter().any(|r| r.as_str().unwrap().contains("free parameters")), "{reasons:?}");
    let md = std::fs::read_to_string(exp.join("out/report.md")).unwrap();
    assert!(md.contains("verdict: undetermined"), "report.md states it");
    let (_, lin) = chain::main_job_with(&exp.join("tracks.csv"), &exp.join("lin"), &["--linear"]);
    let hl = &lin["headline"];
    eprintln!("--linear: {hl}");
    assert!(hl["model"].as_str().unwrap().starts_with("linear Eq. 17"));
    for f in lin["fits"].as_array().unwrap() {
        for p in f["params"].as_array().unwrap() {
            let name = p["name"].as_str().unwrap();
            if name.starts_with("sigma") {
                assert_eq!(p["status"], "undamped", "{}: {name} is fixed with --linear", f["field"]);
            }
        }
    }
}

/// One condition of the calibration matrix (docs/synthetic.md).
#[derive(Debug, Clone, Copy)]
struct Condition {
    noise_px: f64,
    scatter_rel: f64,
    /// Paper regime: 80 flights of at most 8 pulses, wider launches; else
    /// the hover regime of the fixtures (30 flights of up to 2 s).
    paper: bool,
}

impl Condition {
    fn name(&self) -> String {
        format!(
            "{} {:.2} px, scatter {:.0}%",
            if self.paper { "paper" } else { "hover" },
            self.noise_px,
            100.0 * self.scatter_rel
        )
    }
    fn synth_flags(&self) -> (u32, Vec<String>) {
        let mut f = vec!["--impulse-scatter".to_string(), self.scatter_rel.to_string()];
        if self.paper {
            f.extend(
                ["--duration-s", "0.32", "--launch-sigma-offset-m", "0.003", "--launch-sigma-tilt-rad", "0.015"]
                    .map(String::from),
            );
            (80, f)
        } else {
            (30, f)
        }
    }
}

/// z = (estimate − truth)/stderr of the six dynamic b's and δ over `seeds`,
/// and P(the truth's verdict) per campaign.
fn calibrate(c: Condition, seeds: std::ops::Range<u64>) -> (Vec<(String, Vec<f64>)>, Vec<f64>) {
    use rayon::prelude::*;
    let truth = chain::truth_json("truth_hover.json");
    let t_an = chain::truth_analysis("truth_hover.json");
    let names: Vec<(&str, &str)> = chain::plane_names().into_iter().filter(|(f, p)| chain::is_dynamic(f, p)).collect();
    let dir = tempfile::tempdir().unwrap();
    let (flights, flags) = c.synth_flags();
    let flags: Vec<&str> = flags.iter().map(String::as_str).collect();
    // FITCOUPLING_MAIN_ARGS: extra flags of the main job (e.g. `--estimator joint`).
    let main_args = std::env::var("FITCOUPLING_MAIN_ARGS").unwrap_or_default();
    let main_args: Vec<&str> = main_args.split_whitespace().collect();
    let per_seed: Vec<(Vec<f64>, f64)> = seeds
        .into_par_iter()
        .map(|seed| {
            let exp = dir.path().join(format!("seed{seed}"));
            synth("truth_hover.json", &exp, flights, seed, c.noise_px, &flags);
            let (co, rep) = chain::main_job_with(&exp.join("tracks.csv"), &exp.join("out"), &main_args);
            // NaN where a campaign leaves an error undetermined (its headline
            // is `undetermined`); counted apart from the z statistics.
            let num = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
            let mut z: Vec<f64> = names
                .iter()
                .map(|(f, p)| {
                    let (e, s) = (num(&co["plane"][*f]["params"][*p]), num(&co["plane"][*f]["stderr"][*p]));
                    (e - truth["plane"][*f]["params"][*p].as_f64().unwrap()) / s
                })
                .collect();
            let (d, sd) = (num(&rep["stability"]["delta"]), num(&rep["uncertainty"]["delta"]["stderr"]));
            z.push((d - t_an.delta) / sd);
            let _ = std::fs::remove_dir_all(&exp);
            (z, num(&rep["uncertainty"]["p_unstable_oscillatory"]))
        })
        .collect();
    let mut cols: Vec<(String, Vec<f64>)> = names
        .iter()
        .map(|(f, p)| (format!("{f}.{p}"), Vec::new()))
        .chain([("delta".to_string(), Vec::new())])
        .collect();
    let mut p_truth = Vec::new();
    for (z, p) in per_seed {
        for (c, v) in cols.iter_mut().zip(z) {
            c.1.push(v);
        }
        p_truth.push(p);
    }
    (cols, p_truth)
}

/// (mean, sd, 1σ coverage) of the finite z-scores.
fn z_summary(z: &[f64]) -> (f64, f64, f64) {
    let z: Vec<f64> = z.iter().copied().filter(|x| x.is_finite()).collect();
    let n = z.len() as f64;
    let m = z.iter().sum::<f64>() / n;
    let sd = (z.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    (m, sd, z.iter().filter(|x| x.abs() <= 1.0).count() as f64 / n)
}

/// Print one condition's row and return the quantities outside the limits.
fn report_condition(c: Condition, seeds: u64, mean_limit: f64, sd_limits: (f64, f64)) -> Vec<String> {
    let (cols, p) = calibrate(c, 1..seeds + 1);
    let mut bad = Vec::new();
    let undetermined = cols.iter().map(|(_, z)| z.iter().filter(|x| !x.is_finite()).count()).max().unwrap_or(0);
    let mut line = if undetermined > 0 {
        format!("| {} ({undetermined} of {seeds} undetermined) |", c.name())
    } else {
        format!("| {} |", c.name())
    };
    for (name, z) in &cols {
        let (m, sd, cov) = z_summary(z);
        line.push_str(&format!(" {m:+.2} / {sd:.2} / {:.0}% |", 100.0 * cov));
        if m.abs() > mean_limit || sd < sd_limits.0 || sd > sd_limits.1 {
            bad.push(format!("{}: {name} mean z {m:+.3}, sd z {sd:.3}", c.name()));
        }
    }
    let p: Vec<f64> = p.into_iter().filter(|p| p.is_finite()).collect();
    let mean_p = p.iter().sum::<f64>() / p.len() as f64;
    let wrong = p.iter().filter(|p| **p < 0.05).count();
    line.push_str(&format!(" {mean_p:.2} ({wrong} < 5%) |"));
    println!("{line}");
    bad
}

const MATRIX_HEADER: &str =
    "| condition | c_m_s.b_θ | c_m_s.b_s | c_L_s.b_θ | c_L_s.b_s | c_m_k.b_k | c_L_k.b_k | δ | mean P(truth) |";

/// CI's small version of the calibration matrix: hover regime, 0.3 px, 2%
/// scatter, 12 seeds, loose limits (|mean z| ≤ 0.75, sd z in [0.5, 1.8],
/// about 3σ of the sampling noise of 12 seeds).
#[test]
fn calibration_small_hover_with_scatter() {
    println!("{MATRIX_HEADER}");
    let c = Condition { noise_px: 0.3, scatter_rel: 0.02, paper: false };
    let bad = report_condition(c, 12, 0.75, (0.5, 1.8));
    assert!(bad.is_empty(), "{bad:#?}");
}

/// The calibration matrix of issue 14 (`just calibrate-matrix`, about 15
/// minutes on two cores): noise {0.15, 0.3, 0.6, 1.0} px × scatter {0, 2%}
/// × {hover, paper} regimes, `FITCOUPLING_SEEDS` (default 100) seeds each.
/// Prints a markdown table (entries: mean z / sd z / 1σ coverage) and fails
/// listing every quantity outside |mean z| ≤ 0.3, sd z ∈ [0.8, 1.25].
#[test]
#[ignore]
fn calibration_matrix() {
    let seeds: u64 = std::env::var("FITCOUPLING_SEEDS").ok().and_then(|s| s.parse().ok()).unwrap_or(100);
    println!("{MATRIX_HEADER}");
    println!("|---|---|---|---|---|---|---|---|---|");
    // FITCOUPLING_MATRIX_FILTER=text runs only the conditions whose name contains it.
    let filter = std::env::var("FITCOUPLING_MATRIX_FILTER").unwrap_or_default();
    let mut bad = Vec::new();
    for paper in [false, true] {
        for noise_px in [0.15, 0.3, 0.6, 1.0] {
            for scatter_rel in [0.0, 0.02] {
                let c = Condition { noise_px, scatter_rel, paper };
                if c.name().contains(&filter) {
                    bad.extend(report_condition(c, seeds, 0.3, (0.8, 1.25)));
                }
            }
        }
    }
    assert!(bad.is_empty(), "{} outside the limits:\n{}", bad.len(), bad.join("\n"));
}
