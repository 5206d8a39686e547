//! Assembles `report.html`: sections `verdict`, `campaign`, `fig1`, `fields`,
//! `joint` (with the joint estimator, the default), `cameras`, `criteria` (δ, Eq. 8; ε, Eq. 15) and `inputs`, each a
//! `<section id=…>`; figures are `<figure id="fig-<name>">` with the SVG
//! inline. The verdict's numbers carry `data-json` (their path in
//! `report.json`) and `data-value` (the same f64, shortest round-trip
//! form), so that a test can check the one against the other.
//!
//! The figures fill the page's width (one panel alone up to 900 px). A
//! link to a section (`report.html#fields`) shows that section alone, at
//! the top of the page (CSS `:target`), so that it is on screen even where
//! a browser does not paint far down a long page; without a fragment the
//! page shows every section.

use std::fmt::Write as _;
use std::io::Read as _;
use std::path::Path;

use sha2::{Digest, Sha256};

use super::figures::{self, flight_pulses, flights};
use super::fit_text::render_report;
use super::stability_text::render_table;
use super::{RenderOptions, Rendered, ReportError, ReportInput};
use crate::fit::coupling_fit::{FieldReport, rows_of};
use crate::fit::joint::JointSection;
use crate::plot::Figure;
pub use crate::plot::svg::esc;
use crate::plot::svg::render as figure_svg;
use crate::pose::Pose;
use crate::stability::uncertainty::{self, UncertaintyOptions};
use crate::units;

/// sha256 of a file, hex, and its size in bytes.
pub fn sha256_file(path: &Path) -> Result<(String, u64), ReportError> {
    let herr = |source| ReportError::Hash { path: path.to_path_buf(), source };
    let mut f = std::fs::File::open(path).map_err(herr)?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    let mut n_total = 0u64;
    loop {
        let n = f.read(&mut buf).map_err(herr)?;
        if n == 0 {
            break;
        }
        n_total += n as u64;
        h.update(&buf[..n]);
    }
    let d = h.finalize();
    let mut hex = String::with_capacity(64);
    for b in d.iter() {
        let _ = write!(hex, "{b:02x}");
    }
    Ok((hex, n_total))
}

const STYLE: &str = "
body{font-family:'DejaVu Sans',Verdana,sans-serif;margin:0 auto;max-width:1400px;padding:0 24px 48px;color:#222;line-height:1.4}
h1{font-size:1.5em;margin-top:24px}h2{border-bottom:2px solid #1f77b4;padding-bottom:4px;margin-top:36px}
table{border-collapse:collapse;margin:8px 0 16px}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right;font-size:.92em}
th{background:#f0f4f8}td.l,th.l{text-align:left}
.verdict{font-size:1.3em;font-weight:bold;padding:10px 16px;border-radius:6px;display:inline-block}
.v-beam-riding{background:#dff3df;color:#1b5e20}.v-unstable-oscillatory{background:#ffe9d2;color:#8a4b00}
.v-unstable-divergent{background:#fde0e0;color:#8b1a1a}.v-marginal{background:#eee;color:#333}
.warn{background:#fff7e0;border-left:4px solid #ff9800;padding:4px 10px;margin:4px 0}
figure{margin:12px 0}figcaption{font-size:.9em;color:#444}
svg.figure{display:block;width:100%;height:auto}figure.single svg.figure{max-width:900px}
body:has(:target)>section:not(:target):not(:has(:target)){display:none}
pre{background:#f7f7f7;padding:8px;overflow-x:auto;font-size:.85em}
details{margin:6px 0}summary{cursor:pointer;font-weight:bold}
.na{color:#777;font-style:italic}dl.nums{display:grid;grid-template-columns:max-content auto;gap:2px 16px}
dl.nums dt{font-weight:bold}dl.nums dd{margin:0}
";

fn figure_html(o: &mut String, fig: &Figure, figs: &mut Vec<(String, String)>) {
    // One panel keeps a readable size; a row of panels fills the page's width.
    let class = if fig.shape().0 == 1 { r#" class="single""# } else { "" };
    let _ = writeln!(o, r#"<figure id="fig-{}"{class}>"#, esc(&fig.name));
    let svg = figure_svg(fig);
    // Inline: no namespace attribute needed (and no URL in the page).
    o.push_str(&svg.replacen(r#" xmlns="http://www.w3.org/2000/svg""#, "", 1));
    let _ = writeln!(
        o,
        "<figcaption>{} (<code>figures/{}.svg</code>)</figcaption></figure>",
        esc(&fig.caption),
        esc(&fig.name)
    );
    figs.push((fig.name.clone(), svg));
}

fn no_figures(o: &mut String, what: &str) {
    let _ = writeln!(o, r#"<p class="na">{} — figures off (--no-figures).</p>"#, esc(what));
}

fn num(o: &mut String, label: &str, json: &str, v: f64, shown: String) {
    let _ = writeln!(o, r#"<dt>{}</dt><dd data-json="{json}" data-value="{v:e}">{}</dd>"#, esc(label), esc(&shown));
}

fn opt_rows(o: &mut String, title: &str, rows: &super::Optional) {
    let _ = write!(o, "<h3>{}</h3>", esc(title));
    match rows {
        Some(r) if !r.is_empty() => {
            let _ = writeln!(o, "<table>");
            for (k, v) in r {
                let _ = writeln!(o, r#"<tr><td class="l">{}</td><td>{}</td></tr>"#, esc(k), esc(v));
            }
            let _ = writeln!(o, "</table>");
        }
        _ => {
            let _ = writeln!(o, r#"<p class="na">not estimated</p>"#);
        }
    }
}

fn opt_num(v: Option<f64>) -> String {
    v.map_or_else(|| "—".into(), |v| format!("{v:.4e}"))
}

/// Five significant digits, plain where 10⁻³ ≤ |v| < 10⁵ (`11.588`), else
/// scientific (`1.2346e-5`): the paper's units, which are chosen to make
/// the numbers plain.
fn paper_num(v: Option<f64>) -> String {
    match v {
        Some(v) if v != 0.0 && (1e-3..1e5).contains(&v.abs()) => {
            let dec = (4 - v.abs().log10().floor() as i32).max(0) as usize;
            format!("{v:.dec$}")
        }
        _ => opt_num(v),
    }
}

/// The joint plane fit's section (`<section id="joint">`): the rows, the
/// frame's numbers carrying `data-json` (their path in report.json) and
/// `data-value`.
fn joint_html(j: &JointSection) -> String {
    let mut o = String::from("<section id=\"joint\"><h2>Joint plane fit</h2>\n");
    for w in &j.warnings {
        o.push_str(&format!("<p class=\"warn\">{}</p>\n", esc(w)));
    }
    o.push_str("<table>\n");
    for (k, v) in super::joint_text::rows(j).into_iter().filter(|(k, _)| k != "warning") {
        o.push_str(&format!("<tr><td class=\"l\">{}</td><td>{}</td></tr>\n", esc(&k), esc(&v)));
    }
    o.push_str("</table>\n<dl class=\"nums\">\n");
    for (i, axis) in ["x", "y"].iter().enumerate() {
        for (name, json, v) in [
            (format!("a_{axis} [rad]"), format!("joint.tilt_rad[{i}]"), j.tilt_rad[i]),
            (format!("sd a_{axis} [rad]"), format!("joint.tilt_sd_rad[{i}]"), j.tilt_sd_rad[i]),
            (format!("d_{axis} [m]"), format!("joint.offset_m[{i}]"), j.offset_m[i]),
            (format!("sd d_{axis} [m]"), format!("joint.offset_sd_m[{i}]"), j.offset_sd_m[i]),
        ] {
            o.push_str(&format!("<dt>{}</dt><dd data-json=\"{json}\" data-value=\"{v:e}\">{v:.4e}</dd>\n", esc(&name)));
        }
    }
    o.push_str("</dl></section>\n");
    o
}

/// Render the report. `tick` is called once per flight drawn (for a progress bar).
pub fn render(inp: &ReportInput, opts: &RenderOptions, tick: &mut dyn FnMut()) -> Result<Rendered, ReportError> {
    let mut figs: Vec<(String, String)> = Vec::new();
    let mut o = String::with_capacity(1 << 20);
    let an = inp.analysis;
    let s = inp.summary;
    let _ = writeln!(
        o,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><meta name=\"viewport\" content=\"width=device-width\">\n<title>fitcoupling report: {}</title><style>{STYLE}</style></head><body>",
        esc(&inp.tracks_path.display().to_string())
    );
    let _ = writeln!(
        o,
        "<h1>fitcoupling report: <code>{}</code></h1><p>fitcoupling {}; Scharring, Eckel and Röser, <i>Beam-Riding Simulation and Diagnostics for Beamed-Energy Vehicles</i>.</p>",
        esc(&inp.tracks_path.display().to_string()),
        env!("CARGO_PKG_VERSION")
    );

    // ── Verdict ──
    let _ = writeln!(o, r#"<section id="verdict"><h2>Verdict</h2>"#);
    // An undetermined headline gets no verdict badge, and the point
    // estimate's verdict and probabilities are not shown under it.
    let determined = inp.headline.is_none_or(|h| h.probability.is_some());
    if let Some(h) = inp.headline {
        let _ = if determined {
            writeln!(
                o,
                r#"<p><span class="verdict v-{v}" data-json="headline.verdict" data-value="{v}">{}</span></p>"#,
                esc(&h.line()),
                v = esc(&h.verdict)
            )
        } else {
            writeln!(
                o,
                r#"<p class="warn"><b data-json="headline.verdict" data-value="{v}">{}</b></p>"#,
                esc(&h.line()),
                v = esc(&h.verdict)
            )
        };
        for r in &h.reasons {
            let _ = writeln!(o, r#"<p class="warn">undetermined because {}</p>"#, esc(r));
        }
        if !h.conditions.is_empty() {
            let _ = writeln!(o, "<p>It stands on these conditions ({} model):</p><ul>", esc(&h.model));
            for c in &h.conditions {
                let _ = writeln!(o, "<li>{}</li>", esc(c));
            }
            let _ = writeln!(o, "</ul>");
        }
    }
    if determined {
        let _ = writeln!(
            o,
            r#"<p>Point estimate of the plane-of-inclination slopes: <span class="verdict v-{v}" data-json="stability.verdict" data-value="{v}">{v}</span></p>"#,
            v = an.verdict.as_str()
        );
    } else {
        let _ = writeln!(o, "<p>No verdict is drawn from the point estimate of the slopes.</p>");
    }
    let _ = writeln!(o, r#"<dl class="nums" id="verdict-numbers">"#);
    let u = inp.uncertainty;
    if let Some(u) = u.filter(|_| determined) {
        let p_of = match an.verdict {
            crate::stability::Verdict::BeamRiding => ("p_beam_riding", u.p_beam_riding),
            crate::stability::Verdict::UnstableOscillatory => ("p_unstable_oscillatory", u.p_unstable_oscillatory),
            crate::stability::Verdict::UnstableDivergent => ("p_unstable_divergent", u.p_unstable_divergent),
            crate::stability::Verdict::Marginal => ("p_marginal", u.p_marginal),
        };
        num(
            &mut o,
            &format!("P({})", an.verdict),
            &format!("uncertainty.{}", p_of.0),
            p_of.1,
            format!("{:.3}", p_of.1),
        );
        for (k, v) in [
            ("p_beam_riding", u.p_beam_riding),
            ("p_unstable_oscillatory", u.p_unstable_oscillatory),
            ("p_unstable_divergent", u.p_unstable_divergent),
        ] {
            if k != p_of.0 {
                num(
                    &mut o,
                    &format!("P({})", k[2..].replace('_', "-")),
                    &format!("uncertainty.{k}"),
                    v,
                    format!("{v:.3}"),
                );
            }
        }
    }
    num(&mut o, "δ (Eq. 8)", "stability.delta", an.delta, format!("{:.4e} J⁻²s⁻²", an.delta));
    if let Some(u) = u {
        num(
            &mut o,
            "σ(δ), delta method",
            "uncertainty.delta.stderr",
            u.delta.stderr,
            format!("{:.3e} J⁻²s⁻²", u.delta.stderr),
        );
    }
    let eps_label = if an.delta < 0.0 { "ε (Eq. 15; a + d since δ < 0)" } else { "ε (Eq. 15)" };
    num(&mut o, eps_label, "stability.epsilon", an.epsilon, format!("{:.4e} J⁻¹s⁻¹", an.epsilon));
    if let Some(u) = u {
        num(
            &mut o,
            "σ(ε), delta method",
            "uncertainty.epsilon.stderr",
            u.epsilon.stderr,
            format!("{:.3e} J⁻¹s⁻¹", u.epsilon.stderr),
        );
    }
    let _ = writeln!(o, "</dl>");
    let mut warnings: Vec<String> = Vec::new();
    match u {
        Some(u) => {
            let _ = writeln!(
                o,
                "<p>Monte Carlo over the fitted covariance: {} draws, seed {}; δ 95% [{:.3e}, {:.3e}] J⁻²s⁻².</p>",
                u.mc_samples, u.mc_seed, u.delta.mc_quantiles[0], u.delta.mc_quantiles[4]
            );
            let p = [u.p_beam_riding, u.p_unstable_oscillatory, u.p_unstable_divergent, u.p_marginal];
            if p.iter().cloned().fold(0.0, f64::max) < 0.95 {
                warnings.push(
                    "no verdict has 95% of the Monte Carlo probability: read the verdict with its probability".into(),
                );
            }
        }
        None => warnings.push("no slope covariance: the verdict has no probability".into()),
    }
    if an.delta < 0.0 {
        warnings.push(
            "δ < 0: μ is complex and the motion oscillates with growing amplitude whatever ε; the ε row is the trace a + d".into(),
        );
    }
    let fit_warnings: Vec<String> =
        inp.fits.iter().flat_map(|r| r.warnings.iter().map(move |w| format!("{}: {w}", r.field))).collect();
    for sk in inp.skipped {
        warnings.push(format!("{} not fitted: {}", sk.field, sk.reason));
    }
    if s.pulses_excluded > 0 {
        warnings.push(format!("{} pulses excluded by the ingest (see the campaign)", s.pulses_excluded));
    }
    warnings.extend(s.checks.warnings());
    let _ = writeln!(o, r#"<h3>Warnings</h3><div id="warnings">"#);
    if warnings.is_empty() && fit_warnings.is_empty() {
        let _ = writeln!(o, r#"<p class="na">none</p>"#);
    }
    for w in &warnings {
        let _ = writeln!(o, r#"<p class="warn">{}</p>"#, esc(w));
    }
    if !fit_warnings.is_empty() {
        let _ = writeln!(o, "<details><summary>{} warnings from the fits</summary>", fit_warnings.len());
        for w in &fit_warnings {
            let _ = writeln!(o, r#"<p class="warn">{}</p>"#, esc(w));
        }
        let _ = writeln!(o, "</details>");
    }
    let _ = writeln!(o, "</div></section>");

    // ── Campaign ──
    let fl = flights(inp.pulses, inp.poses);
    let _ = writeln!(o, r#"<section id="campaign"><h2>The campaign</h2>"#);
    let _ = writeln!(
        o,
        "<p>{} flights, {} frames, {} poses ({} rejected), <b>{} pulses kept</b>, <b>{} excluded</b>.</p>",
        s.flights.len(),
        s.frames,
        s.poses,
        s.poses_rejected,
        s.pulses_kept,
        s.pulses_excluded
    );
    let _ = writeln!(
        o,
        "<details{}><summary>per-flight duration and pulse count ({} flights)</summary>",
        if s.flights.len() <= 10 { " open" } else { "" },
        s.flights.len()
    );
    let _ = writeln!(
        o,
        r#"<table id="flights"><tr><th>flight</th><th>frames</th><th>poses</th><th>duration [s]</th><th>pulses kept</th><th>pulses excluded</th></tr>"#
    );
    let mut poses_by: std::collections::BTreeMap<u32, Vec<&Pose>> = std::collections::BTreeMap::new();
    for p in inp.poses {
        poses_by.entry(p.flight).or_default().push(p);
    }
    for f in &s.flights {
        let dur = poses_by.get(&f.flight).and_then(|v| Some(v.last()?.t_s - v.first()?.t_s));
        let _ = writeln!(
            o,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            esc(&inp.flight_name(f.flight)),
            f.frames,
            f.poses,
            dur.map_or_else(|| "—".into(), |d| format!("{d:.3}")),
            f.pulses_kept,
            f.pulses_excluded
        );
    }
    let _ = writeln!(o, "</table></details>");
    let _ = writeln!(o, r#"<h3>Excluded pulses</h3>"#);
    if s.excluded.is_empty() {
        let _ = writeln!(o, r#"<p class="na">none</p>"#);
    } else {
        let _ = writeln!(
            o,
            r#"<table id="excluded"><tr><th>flight</th><th>pulse</th><th>t [s]</th><th class="l">reason</th></tr>"#
        );
        for e in &s.excluded {
            let _ = writeln!(
                o,
                r#"<tr><td>{}</td><td>{}</td><td>{:.6}</td><td class="l">{}</td></tr>"#,
                esc(&inp.flight_name(e.flight)),
                e.pulse,
                e.t_s,
                esc(&e.reason.to_string())
            );
        }
        let _ = writeln!(o, "</table>");
    }
    // LAB TILT: from the CLI (the ingest's lab frame); SCATTER τ: from the fits.
    let _ = writeln!(o, r#"<div id="lab-tilt">"#);
    opt_rows(&mut o, "Lab tilt (gravity direction)", &inp.lab_tilt);
    let _ = writeln!(o, r#"</div><div id="input-checks">"#);
    opt_rows(&mut o, "Input checks", &Some(s.checks.rows()));
    let _ = writeln!(o, r#"</div><div id="scatter-tau">"#);
    let tau: super::Optional = {
        let rows: Vec<(String, String)> = inp
            .fits
            .iter()
            .filter_map(|r| {
                let sc = r.stats.scatter.as_ref()?;
                let u = figures::field_unit(&r.field);
                Some((
                    r.field.clone(),
                    format!(
                        "τ = {:.3e} {u}, 68% [{:.2e}, {:.2e}]; {:.0}% of the residual variance; χ²/dof without τ {:.2}",
                        sc.tau,
                        sc.tau_interval_68[0],
                        sc.tau_interval_68[1],
                        100.0 * sc.share,
                        sc.reduced_chi2_measurement_only
                    ),
                ))
            })
            .collect();
        (!rows.is_empty()).then_some(rows)
    };
    opt_rows(&mut o, "Pulse-to-pulse scatter τ", &tau);
    let _ = writeln!(o, "</div></section>");

    // ── Fig. 1 ──
    let _ = writeln!(o, r#"<section id="fig1"><h2>Fig. 1 from the data</h2>"#);
    let _ = writeln!(
        o,
        "<p>Quadrants as in the paper: I (r &gt; 0, θ &gt; 0): the craft is on the right of the beam and points to the beam centre; II: it has crossed the centre and points away; III: on the left, pointing to the centre again; IV: back on the right, pointing away.</p>"
    );
    if opts.figures {
        figure_html(&mut o, &figures::portrait(inp.pulses, &fl), &mut figs);
        let _ = writeln!(o, "<h3>Per flight: r(t), θ(t), z(t)</h3>");
        for (i, f) in fl.iter().enumerate() {
            let poses: Vec<&Pose> = poses_by.get(f).cloned().unwrap_or_default();
            let ps = flight_pulses(inp.pulses, *f);
            let ex: Vec<_> = s.excluded.iter().filter(|e| e.flight == *f).collect();
            let _ = writeln!(
                o,
                "<details{}><summary>flight {}: {} pulses kept, {} excluded</summary>",
                if i == 0 { " open" } else { "" },
                esc(&inp.flight_name(*f)),
                ps.len(),
                ex.len()
            );
            figure_html(
                &mut o,
                &figures::flight_time_series(*f, &inp.flight_name(*f), &poses, &ps, &ex, &inp.pose_frame),
                &mut figs,
            );
            let _ = writeln!(o, "</details>");
            tick();
        }
    } else {
        no_figures(&mut o, "Fig. 1 and the per-flight time series");
    }
    let _ = writeln!(o, "</section>");

    // ── Fields ──
    let _ = writeln!(o, r#"<section id="fields"><h2>Fitted fields (Eqs. 18, 21 and the axial model)</h2>"#);
    for r in inp.fits {
        field_html(&mut o, inp, r, &render_report(r), opts, &mut figs);
    }
    let _ = writeln!(o, "</section>");
    if let Some(j) = &inp.joint {
        o.push_str(&joint_html(j));
    }

    // ── Cameras ──
    cameras_html(&mut o, inp, opts, &mut figs);

    // ── Criteria ──
    criteria_html(&mut o, inp, opts, &mut figs);

    // ── Inputs ──
    let _ = writeln!(o, r#"<section id="inputs"><h2>Inputs</h2>"#);
    let _ = writeln!(
        o,
        r#"<table id="input-files"><tr><th class="l">input</th><th class="l">path</th><th>bytes</th><th class="l">sha256</th></tr>"#
    );
    for (role, path) in &inp.inputs {
        let (hex, n) = sha256_file(path)?;
        let _ = writeln!(
            o,
            r#"<tr><td class="l">{}</td><td class="l"><code>{}</code></td><td>{n}</td><td class="l"><code class="sha256">{hex}</code></td></tr>"#,
            esc(role),
            esc(&path.display().to_string())
        );
    }
    let _ = writeln!(o, "</table>");
    let _ = writeln!(o, r#"<p>version: <code id="version">fitcoupling {}</code></p>"#, env!("CARGO_PKG_VERSION"));
    let _ = writeln!(o, r#"<p>command line:</p><pre id="command-line">{}</pre>"#, esc(&inp.command_line));
    let _ = writeln!(o, "<p>outputs:</p><ul>");
    for (name, path) in &inp.outputs {
        let _ = writeln!(o, "<li>{}: <code>{}</code></li>", esc(name), esc(&path.display().to_string()));
    }
    let _ = writeln!(o, "</ul></section></body></html>");
    Ok(Rendered { html: o, figures: figs })
}

fn field_html(
    o: &mut String,
    inp: &ReportInput,
    r: &FieldReport,
    text: &str,
    opts: &RenderOptions,
    figs: &mut Vec<(String, String)>,
) {
    let f = &r.field;
    let st = &r.stats;
    let _ = writeln!(o, r#"<section class="field" id="field-{}"><h3>{}</h3>"#, esc(f), esc(f));
    let _ = writeln!(
        o,
        "<p>{} model, {} pulses ({} excluded), χ²/dof = {:.3} ({} dof){}</p>",
        st.model.name(),
        st.n_points,
        st.n_excluded,
        st.reduced_chi2,
        st.dof,
        if st.correlated_pairs > 0 {
            format!(", generalised least squares over {} neighbouring pairs", st.correlated_pairs)
        } else {
            String::new()
        }
    );
    let _ = writeln!(
        o,
        r#"<table><tr><th class="l">parameter</th><th>value (SI)</th><th>stderr</th><th class="l">unit</th><th>paper's units</th><th class="l">unit</th></tr>"#
    );
    for p in &r.params {
        let _ = writeln!(
            o,
            r#"<tr><td class="l">{}</td><td>{}</td><td>{}</td><td class="l">{}</td><td>{}</td><td class="l">{}</td></tr>"#,
            esc(&p.name),
            p.value.map_or_else(|| "undamped".into(), |v| format!("{v:.4e}")),
            opt_num(p.stderr),
            p.unit,
            paper_num(p.paper.value),
            p.paper.unit
        );
    }
    let _ = writeln!(o, "</table>");
    if opts.figures {
        match rows_of(inp.field_data, f) {
            Some(data) => {
                for fig in figures::field_figures(r, data) {
                    figure_html(o, &fig, figs);
                }
            }
            None => {
                let _ = writeln!(o, r#"<p class="na">figures not available: no rows kept for {}</p>"#, esc(f));
            }
        }
    } else {
        no_figures(o, "data, residuals and Q–Q");
    }
    let _ =
        writeln!(o, "<details><summary>lmfit-style report of {}</summary><pre>{}</pre></details>", esc(f), esc(text));
    let _ = writeln!(o, "</section>");
}

fn cameras_html(o: &mut String, inp: &ReportInput, opts: &RenderOptions, figs: &mut Vec<(String, String)>) {
    let s = inp.summary;
    let _ = writeln!(o, r#"<section id="cameras"><h2>Cameras</h2>"#);
    let res = inp.residuals;
    let _ = writeln!(
        o,
        "<p>Residuals of each observed marker against the craft template placed by its frame's fitted pose{}. The ingest's median triangulation reprojection residual: {}.</p>",
        if res.unit == "px" { ", reprojected into its camera" } else { " (3D tracks: in the lab, m)" },
        if s.median_reprojection_px.is_finite() {
            format!("{:.3} px", s.median_reprojection_px)
        } else {
            "not available (3D tracks)".into()
        }
    );
    let _ = writeln!(o, "<h3>Reprojection residuals per camera</h3>");
    if opts.figures {
        match figures::camera_histograms(res) {
            Some(fig) => figure_html(o, &fig, figs),
            None => {
                let _ = writeln!(o, r#"<p class="na">not available</p>"#);
            }
        }
    } else {
        no_figures(o, "residual histograms");
    }
    let _ = writeln!(o, "<h3>RMS per marker</h3>");
    if res.by_marker.is_empty() {
        let _ = writeln!(o, r#"<p class="na">not available</p>"#);
    } else {
        let _ = writeln!(
            o,
            r#"<table id="marker-rms"><tr><th class="l">marker</th><th>camera</th><th>observations</th><th>RMS [{}]</th></tr>"#,
            res.unit
        );
        for ((m, c), (ss, n)) in &res.by_marker {
            let cam = if res.unit == "px" { c.to_string() } else { "—".into() };
            let _ = writeln!(
                o,
                r#"<tr><td class="l">{}</td><td>{cam}</td><td>{n}</td><td>{:.4}</td></tr>"#,
                esc(m),
                (ss / *n as f64).sqrt()
            );
        }
        let _ = writeln!(o, "</table>");
    }
    let _ = writeln!(o, "<h3>Camera time offsets</h3>");
    let offs: Vec<_> = s.flights.iter().filter_map(|f| f.time_offsets.as_ref().map(|t| (f.flight, t))).collect();
    if offs.is_empty() {
        let _ = writeln!(o, r#"<p class="na">not estimated</p>"#);
    } else {
        let _ = writeln!(
            o,
            r#"<table id="time-offsets"><tr><th>flight</th><th class="l">offsets [s] (camera 1 is the reference)</th><th>RMS before [px]</th><th>after [px]</th></tr>"#
        );
        for (f, t) in offs {
            let list: Vec<String> =
                t.offsets_s.iter().zip(&t.errors_s).map(|(v, e)| format!("{v:.3e} ± {e:.1e}")).collect();
            let _ = writeln!(
                o,
                r#"<tr><td>{f}</td><td class="l">{}</td><td>{:.3}</td><td>{:.3}</td></tr>"#,
                list.join(", "),
                t.rms_before_px,
                t.rms_after_px
            );
        }
        let _ = writeln!(o, "</table>");
    }
    let _ = writeln!(o, "<h3>Rejected poses and markers</h3>");
    let _ = writeln!(o, r#"<table id="rejected"><tr><th class="l">what</th><th>count</th></tr>"#);
    for (k, v) in [
        ("frames without a pose: fewer than 3 usable markers", s.frames_too_few_markers),
        ("frames without a pose: collinear markers", s.frames_collinear),
        ("frames without a pose: markers inconsistent with the template", s.frames_inconsistent),
        ("frames without a pose, total", s.poses_rejected),
        ("outlier markers dropped from good frames", s.outlier_markers),
        ("frames repaired by exchanging two labels", s.label_swaps),
        ("markers seen by one camera only (not triangulated)", s.single_camera_markers),
        ("markers with a degenerate triangulation", s.triangulation_failures),
        ("markers over the reprojection limit", s.reprojection_outliers),
        ("poses in pulse guard windows (not in the segment fits)", s.frames_in_guard),
    ] {
        let _ = writeln!(o, r#"<tr><td class="l">{}</td><td>{v}</td></tr>"#, esc(k));
    }
    let _ = writeln!(o, "</table></section>");
}

/// A conversion to the paper's units and the unit's name.
type PaperUnit = Option<(fn(f64) -> f64, &'static str)>;

fn criteria_html(o: &mut String, inp: &ReportInput, opts: &RenderOptions, figs: &mut Vec<(String, String)>) {
    let an = inp.analysis;
    let u = inp.uncertainty;
    let sl = inp.slopes;
    let _ = writeln!(o, r#"<section id="criteria"><h2>Beam-riding criteria (paper §2)</h2>"#);
    if opts.figures {
        match u {
            Some(u) => {
                let mc = UncertaintyOptions { samples: u.mc_samples, seed: u.mc_seed };
                let draws: Vec<_> = uncertainty::draws(sl, u.slope_covariance, inp.drive, &mc).collect();
                for fig in figures::criteria_figures(&draws, an.delta, an.epsilon, opts.cloud_points) {
                    figure_html(o, &fig, figs);
                }
            }
            None => {
                let _ = writeln!(o, r#"<p class="na">Monte Carlo cloud not available: no slope covariance.</p>"#);
            }
        }
    } else {
        no_figures(o, "Monte Carlo cloud and δ histogram");
    }
    let _ = writeln!(
        o,
        r#"<table id="criteria-table"><tr><th class="l">quantity</th><th>SI</th><th>± stderr</th><th class="l">SI unit</th><th>paper's units</th><th>± stderr</th><th class="l">unit</th></tr>"#
    );
    let sd = |i: usize| u.map(|u| u.slope_covariance[i][i].max(0.0).sqrt());
    let row = |o: &mut String, q: &str, v: f64, e: Option<f64>, unit: &str, conv: PaperUnit| {
        let (pv, pe, pu) = match conv {
            Some((c, pu)) => {
                (format!("{:.4}", c(v)), e.map_or_else(|| "—".into(), |e| format!("{:.4}", c(e).abs())), pu)
            }
            None => ("".into(), "".into(), ""),
        };
        let _ = writeln!(
            o,
            r#"<tr><td class="l">{}</td><td>{v:.4e}</td><td>{}</td><td class="l">{unit}</td><td>{pv}</td><td>{pe}</td><td class="l">{pu}</td></tr>"#,
            esc(q),
            opt_num(e)
        );
    };
    row(o, "b_θ^(m,s)", sl.b_theta_m, sd(0), "N/(W·rad)", Some((units::si_to_n_per_mw_deg, "N/(MW·deg)")));
    row(o, "b_s^(m,s)", sl.b_s_m, sd(1), "N/(W·m)", Some((units::si_to_n_per_mw_mm, "N/(MW·mm)")));
    row(o, "b_θ^(L,s)", sl.b_theta_l, sd(2), "N·m/(W·rad)", Some((units::si_to_mnm_per_mw_deg, "mN·m/(MW·deg)")));
    row(o, "b_s^(L,s)", sl.b_s_l, sd(3), "N·m/(W·m)", Some((units::si_to_mnm_per_mw_mm, "mN·m/(MW·mm)")));
    row(o, "a", an.a, None, "J⁻¹s⁻¹", None);
    row(o, "b", an.b, None, "J⁻¹s⁻¹", None);
    row(o, "c", an.c, None, "J⁻¹s⁻¹", None);
    row(o, "d", an.d, None, "J⁻¹s⁻¹", None);
    row(o, "δ (Eq. 8)", an.delta, u.map(|u| u.delta.stderr), "J⁻²s⁻²", None);
    row(o, "ε (Eq. 15)", an.epsilon, u.map(|u| u.epsilon.stderr), "J⁻¹s⁻¹", None);
    row(o, "κ", an.kappa_per_s, u.map(|u| u.kappa_per_s.stderr), "s⁻¹", None);
    row(o, "ω", an.omega_rad_per_s, u.map(|u| u.omega_rad_per_s.stderr), "rad/s", None);
    if let Some(t) = an.period_s {
        row(o, "T = 2π/ω", t, u.and_then(|u| u.period_s.map(|p| p.stderr)), "s", None);
    }
    let _ = writeln!(o, "</table>");
    let _ = writeln!(
        o,
        "<p>m = {:.6} kg, J = {:.4e} kg·m², P = {:.1} W. δ and ε are the same in both unit systems (J⁻²s⁻², J⁻¹s⁻¹).</p>",
        an.mass_kg, an.inertia_kg_m2, an.power_w
    );
    let _ = writeln!(
        o,
        "<details><summary>Table 1 (as printed by <code>fitcoupling stability</code>)</summary><pre>{}</pre></details>",
        esc(&render_table(an, inp.slopes, None, inp.uncertainty))
    );
    let _ = writeln!(o, "</section>");
}
