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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::coupling_fit::Correlation;
    use crate::fit::joint::{FramePrior, TauGroup};

    fn section() -> JointSection {
        JointSection {
            estimator: "joint",
            n_pulses: 40,
            n_chains: 3,
            n_excluded: 2,
            cov_source: CovSource::Fallback,
            iterations: 7,
            tau_evaluations: 30,
            tilt_rad: [1e-3, -2e-3],
            tilt_sd_rad: [5e-4, 6e-4],
            vertical: None,
            offset_m: [1e-4, 0.0],
            offset_sd_m: [1e-4, 2e-4],
            prior: FramePrior::Fixed,
            prior_tilt_sd_rad: None,
            prior_offset_sd_m: None,
            held_by_prior: true,
            warnings: vec![crate::fit::joint::section::HELD_BY_PRIOR.to_string()],
            tau: Some(vec![TauGroup {
                group: "c_m",
                unit: "N·s/J",
                tau: 0.0,
                interval_68: [Some(0.0), None],
                interval_95: [Some(0.0), None],
                share: 0.0,
            }]),
            correlation_threshold: 0.3,
            correlations: vec![Correlation { a: "c_m_s.b_s".into(), b: "c_L_s.b_theta".into(), value: -0.45 }],
        }
    }

    #[test]
    fn rows_say_what_the_section_holds() {
        let md = markdown(&section());
        assert!(md.starts_with("## Joint plane fit\n"), "{md}");
        for want in [
            "- pulses: 40 fitted, 2 excluded",
            "- chains: 3",
            "fallback",
            "- iterations: 7 (τ evaluations 30)",
            "- frame tilt a_x: +1.000 ± 0.500 mrad (no vertical estimate)",
            "- beam offset d_y: +0.000 ± 0.200 mm",
            "- frame prior: fixed",
            "- **warning**: the data hardly identify the frame; its prior holds it",
            "68% profile interval [0.000e0, ∞]",
            "- ρ(c_m_s.b_s, c_L_s.b_theta): -0.450",
        ] {
            assert!(md.contains(want), "{want:?} not in\n{md}");
        }
    }
}
