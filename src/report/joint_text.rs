//! The "Joint plane fit" section of report.md and report.html (whose
//! page, `#joint`, `super::html` assembles from [`rows`]): rows of
//! (name, text) formatted from [`JointSection`] (computed by
//! [`crate::fit::joint`]; nothing is computed here).

use crate::fit::joint::{CovSource, JointSection};

fn mrad(v: f64, sd: f64) -> String {
    format!("{:+.3} ± {:.3} mrad", 1e3 * v, 1e3 * sd)
}

fn num(v: Option<f64>) -> String {
    v.map_or_else(|| "∞".to_string(), |v| format!("{v:.3e}"))
}

/// The rows of the section; a row named `warning` is a warning.
pub fn rows(j: &JointSection) -> Vec<(String, String)> {
    let mut r: Vec<(String, String)> = Vec::new();
    let mut push = |k: &str, v: String| r.push((k.to_string(), v));
    push(
        "estimator",
        format!("{} (the four plane fields together, latent regressors and the frame as unknowns)", j.estimator),
    );
    push("pulses", format!("{} fitted, {} excluded", j.n_pulses, j.n_excluded));
    push("chains", format!("{} (runs of neighbouring pulses with correlated noise)", j.n_chains));
    push(
        "covariance",
        match j.cov_source {
            CovSource::Joint => "the pulse table's joint covariance (joint)".to_string(),
            CovSource::Fallback => "the _err and _corr_prev columns (fallback, an approximation)".to_string(),
        },
    );
    push("iterations", format!("{} (τ evaluations {})", j.iterations, j.tau_evaluations));
    for (i, axis) in ["x", "y"].iter().enumerate() {
        let beside = match &j.vertical {
            Some(v) if v.given => format!("gravity given: tilt_{axis} {}", mrad(v.tilt_rad[i], v.tilt_sd_rad[i])),
            Some(v) => format!("vertical estimate: tilt_{axis} {}", mrad(v.tilt_rad[i], v.tilt_sd_rad[i])),
            None => "no vertical estimate".to_string(),
        };
        push(&format!("frame tilt a_{axis}"), format!("{} ({beside})", mrad(j.tilt_rad[i], j.tilt_sd_rad[i])));
    }
    for (i, axis) in ["x", "y"].iter().enumerate() {
        push(
            &format!("beam offset d_{axis}"),
            format!("{:+.3} ± {:.3} mm", 1e3 * j.offset_m[i], 1e3 * j.offset_sd_m[i]),
        );
    }
    push(
        "frame prior",
        match (j.prior_tilt_sd_rad, j.prior_offset_sd_m) {
            (Some(t), Some(d)) => format!(
                "Gaussian, zero mean: tilt sd ({:.3}, {:.3}) mrad (the vertical estimate's covariance), offset sd {:.3} mm per axis",
                1e3 * t[0],
                1e3 * t[1],
                1e3 * d
            ),
            _ => "fixed: the frame is known (a = d = 0)".to_string(),
        },
    );
    for w in &j.warnings {
        push("warning", w.clone());
    }
    match &j.tau {
        Some(groups) => {
            for g in groups {
                push(
                    &format!("τ {}", g.group),
                    format!(
                        "{:.3e} {}, 68% profile interval [{}, {}]; {:.0}% of the variance",
                        g.tau,
                        g.unit,
                        num(g.interval_68[0]),
                        num(g.interval_68[1]),
                        100.0 * g.share
                    ),
                );
            }
        }
        None => push("τ", "not estimated (τ = 0)".to_string()),
    }
    if j.correlations.is_empty() {
        push(
            "cross-field correlations",
            format!("none of the b's with |ρ| > {} between different fields", j.correlation_threshold),
        );
    }
    for c in &j.correlations {
        push(&format!("ρ({}, {})", c.a, c.b), format!("{:+.3}", c.value));
    }
    r
}

/// The section of report.md (`## Joint plane fit`), with a blank line after.
pub fn markdown(j: &JointSection) -> String {
    let mut o = String::from("## Joint plane fit\n\n");
    for (k, v) in rows(j) {
        o.push_str(&if k == "warning" { format!("- **warning**: {v}\n") } else { format!("- {k}: {v}\n") });
    }
    o.push('\n');
    o
}
