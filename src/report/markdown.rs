//! report.md: the campaign for a physicist reading a terminal or a
//! repository — the verdict with its probability, the lab frame, the joint
//! plane fit (the default estimator), the
//! criteria table (paper §2), the design margins (§4), every fit (Eqs. 18, 21 and the axial model)
//! and the data quality.

use std::fmt::Write as _;

use super::ReportInput;
use super::design_text::render_design;
use super::fit_text::render_report;
use super::stability_text::render_table;

/// The text of report.md.
pub fn render(inp: &ReportInput) -> String {
    let (an, unc, summary) = (inp.analysis, inp.uncertainty, inp.summary);
    let mut o = String::new();
    let _ = writeln!(o, "# fitcoupling report: {}\n", inp.tracks_path.display());
    let _ = writeln!(o, "fitcoupling {}\n", env!("CARGO_PKG_VERSION"));
    let _ = writeln!(o, "## Inputs\n");
    for (k, v) in super::input_map(inp) {
        let _ = writeln!(o, "- {k}: `{v}`");
    }
    let _ = writeln!(o, "\n## Verdict\n");
    let determined = inp.headline.is_none_or(|h| h.probability.is_some());
    if let Some(headline) = inp.headline {
        let _ = writeln!(o, "**{}**\n", headline.line());
        for r in &headline.reasons {
            let _ = writeln!(o, "- undetermined because {r}");
        }
        if !headline.reasons.is_empty() {
            let _ = writeln!(o);
        }
    }
    match unc {
        Some(u) if determined => {
            let _ = writeln!(o, "Point estimate of the plane-of-inclination slopes: {}.\n", an.verdict);
            let _ = writeln!(
                o,
                "P(beam-riding) = {:.3}, P(unstable-oscillatory) = {:.3}, P(unstable-divergent) = {:.3} \
                 (Monte Carlo over the fitted covariance, {} draws, seed {}).\n",
                u.p_beam_riding, u.p_unstable_oscillatory, u.p_unstable_divergent, u.mc_samples, u.mc_seed
            );
            if inp.headline.is_some_and(|h| h.delta_terms_cancel) {
                let _ = writeln!(
                    o,
                    "δ balances two nearly equal terms, (a−d)² and −4bc: read the verdict with its probability.\n"
                );
            }
            let _ = writeln!(
                o,
                "δ = {:.3e} ± {:.2e} J⁻²s⁻² (delta method), Monte Carlo 95% [{:.3e}, {:.3e}].\n",
                an.delta, u.delta.stderr, u.delta.mc_quantiles[0], u.delta.mc_quantiles[4]
            );
        }
        None if determined => {
            let _ = writeln!(o, "Point estimate of the plane-of-inclination slopes: {}.\n", an.verdict);
        }
        _ => {
            let _ = writeln!(
                o,
                "No verdict is drawn from the point estimate of the slopes (δ = {:.3e} J⁻²s⁻², ε = {:.3e} J⁻¹s⁻¹).\n",
                an.delta, an.epsilon
            );
        }
    }
    if let Some(lab) = &summary.lab {
        let _ = writeln!(o, "## Lab frame\n");
        for (k, v) in lab.rows() {
            let _ = if k == "warning" { writeln!(o, "- **warning**: {v}") } else { writeln!(o, "- {k}: {v}") };
        }
        let _ = writeln!(o);
    }
    if let Some(j) = &inp.joint {
        o.push_str(&super::joint_text::markdown(j));
    }
    let checks = summary.checks.rows();
    if !checks.is_empty() {
        let _ = writeln!(o, "## Input checks\n");
        for (k, v) in checks {
            let _ = if k == "warning" { writeln!(o, "- **warning**: {v}") } else { writeln!(o, "- {k}: {v}") };
        }
        let _ = writeln!(o);
    }
    let _ = writeln!(o, "## Beam-riding criteria (paper §2)\n");
    let _ = writeln!(o, "```text");
    o.push_str(&render_table(an, inp.slopes, None, unc));
    let _ = writeln!(o, "```\n");
    if let Some(d) = inp.design {
        let _ = writeln!(o, "## Design margins (paper §4, `docs/design.md`)\n");
        let _ = writeln!(o, "```text");
        o.push_str(&render_design(d));
        let _ = writeln!(o, "```\n");
    }
    let _ = writeln!(o, "## Fits (paper Eqs. 18, 21 and the axial model)\n");
    let _ = writeln!(o, "```text");
    for r in inp.fits {
        o.push_str(&render_report(r));
    }
    let _ = writeln!(o, "```\n");
    let _ = writeln!(o, "## Data quality\n");
    let _ = writeln!(o, "```text\n{summary}```");
    o
}
