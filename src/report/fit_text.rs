//! The lmfit-style text report of one coupling fit (paper Eqs. 18, 21 and
//! the axial model), as `fitcoupling fit` prints it and report.md and
//! report.html quote it.

use crate::fit::coupling_fit::{FieldReport, ParamStatus};
use crate::fit::models::ModelKind;

fn fmt_opt(v: Option<f64>) -> String {
    v.map_or_else(|| "∞".to_string(), |x| format!("{x:.5e}"))
}

/// The lmfit-style report of one field, as text.
pub fn render_report(r: &FieldReport) -> String {
    use std::fmt::Write;
    let mut o = String::new();
    let s = &r.stats;
    let eq = match s.model {
        ModelKind::Plane => "Eq. 18",
        ModelKind::Xy => "Eq. 21",
        ModelKind::Axial => "axial",
    };
    let n_free = r.params.iter().filter(|p| p.status == ParamStatus::Fitted).count();
    let _ = writeln!(o, "[[Fit {}]] {} model ({eq})", r.field, s.model.name());
    let _ = writeln!(o, "    # data points      = {} (excluded: {})", s.n_points, s.n_excluded);
    for (c, n) in &s.excluded_by_column {
        let _ = writeln!(o, "      excluded: {n} non-finite in {c}");
    }
    let _ = writeln!(o, "    # variables        = {n_free}");
    let _ = writeln!(
        o,
        "    # evaluations      = {} ({} LM runs, {} grid points)",
        s.evaluations, s.lm_runs, s.grid_points
    );
    let _ = writeln!(o, "    chi-square         = {:.6e}", s.chi2);
    let _ = writeln!(o, "    reduced chi-square = {:.6e}", s.reduced_chi2);
    let _ = writeln!(o, "    Akaike info crit   = {:.4}", s.aic);
    let _ = writeln!(o, "    Bayesian info crit = {:.4}", s.bic);
    let _ = writeln!(o, "    rank / condition   = {} / {:.3e}", s.rank, s.condition_number);
    let _ = writeln!(o, "    sigma mode         = {:?}", s.sigma_mode);
    if s.correlated_pairs > 0 {
        let _ =
            writeln!(o, "    correlated pulses  = {} neighbour pairs (generalised least squares)", s.correlated_pairs);
    }
    if s.errors_in_variables {
        let _ = writeln!(o, "    geometry errors    = in the point variances (effective variance)");
    }
    match &s.scatter {
        Some(sc) => {
            let _ = writeln!(
                o,
                "    scatter τ          = {:.4e} (68%: [{:.3e}, {:.3e}]; {:.1}% of the residual variance; \
                 measurement-only reduced χ² = {:.3})",
                sc.tau,
                sc.tau_interval_68[0],
                sc.tau_interval_68[1],
                100.0 * sc.share,
                sc.reduced_chi2_measurement_only
            );
        }
        None => {
            let _ = writeln!(o, "    scatter τ          = not estimated (measurement errors only)");
        }
    }
    let _ = writeln!(o, "    termination        = {}", serde_json::to_string(&s.termination).unwrap_or_default());
    let _ = writeln!(o, "[[Variables]]");
    for p in &r.params {
        match p.status {
            ParamStatus::Undamped => {
                let b = p.lower_bound.map_or_else(String::new, |b| {
                    format!(
                        " (σ ≥ {b:.4e} {}, {:.0}% one-sided; = {:.4} {})",
                        p.unit,
                        100.0 * s.confidence_level,
                        b * paper_factor(p.paper.unit),
                        p.paper.unit
                    )
                });
                let _ = writeln!(o, "    {:<14} = undamped{b}", p.name);
            }
            ParamStatus::Fitted => {
                let v = p.value.unwrap_or(f64::NAN);
                let se = p.stderr.map_or_else(|| "(undetermined)".to_string(), |e| format!("{e:.4e}"));
                let rel = match p.stderr {
                    Some(e) if v != 0.0 => format!(" ({:.2}%)", 100.0 * e / v.abs()),
                    _ => String::new(),
                };
                let pv = p.paper.value.unwrap_or(f64::NAN);
                let pse = p.paper.stderr.map_or_else(|| "?".to_string(), |e| format!("{e:.4}"));
                let _ = writeln!(
                    o,
                    "    {:<14} = {v:+.6e} +/- {se}{rel} {}   = {pv:+.4} +/- {pse} {}",
                    p.name, p.unit, p.paper.unit
                );
                if let Some([lo, hi]) = p.interval {
                    let _ = writeln!(
                        o,
                        "    {:<14}   {:.0}% t-interval [{}, {}]",
                        "",
                        100.0 * s.confidence_level,
                        fmt_opt(lo),
                        fmt_opt(hi)
                    );
                }
                if let Some([lo, hi]) = p.profile_interval {
                    let _ = writeln!(o, "    {:<14}   profile interval [{}, {}]", "", fmt_opt(lo), fmt_opt(hi));
                }
            }
        }
    }
    if !r.correlations.is_empty() {
        let _ = writeln!(o, "[[Correlations]] (|ρ| > 0.1)");
        for c in &r.correlations {
            let _ = writeln!(o, "    C({}, {}) = {:+.4}", c.a, c.b, c.value);
        }
    }
    if !r.warnings.is_empty() {
        let _ = writeln!(o, "[[Warnings]]");
        for w in &r.warnings {
            let _ = writeln!(o, "    {w}");
        }
    }
    let _ = writeln!(o);
    o
}

/// SI → paper factor for the printed lower bound of a width.
fn paper_factor(unit: &str) -> f64 {
    match unit {
        "deg" => 1.0 / crate::units::RAD_PER_DEG,
        "mm" => 1.0e3,
        _ => 1.0,
    }
}
