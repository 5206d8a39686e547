//! The HTML report of the main job on the hover_a fixture (issue 12): its
//! structure parsed with an HTML parser (every section and figure, no
//! external reference, the verdict's numbers equal to report.json), the
//! standalone SVGs, `--no-figures`, and the Fig. 1 portrait read back from
//! its SVG and compared with the pulse table.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::support::campaign as campaign_support;

use assert_cmd::Command;
use fitcoupling::io::table_file::read_table;

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/hover_a/tracks.csv")
}

/// The main job on hover_a into a new folder.
fn run_main(extra: &[&str]) -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    Command::cargo_bin("fitcoupling")
        .unwrap()
        .arg(fixture())
        .arg("--out-dir")
        .arg(d.path())
        .arg("--quiet")
        .args(extra)
        .assert()
        .success();
    d
}

/// One run of the main job with figures, shared by the tests.
fn run_dir() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| run_main(&[])).path()
}

fn attr(tag: &tl::HTMLTag, name: &str) -> Option<String> {
    tag.attributes().get(name).flatten().map(|v| v.as_utf8_str().into_owned())
}

/// Every element's (tag name, attributes) in document order.
fn elements(html: &str) -> Vec<(String, BTreeMap<String, String>)> {
    let dom = tl::parse(html, tl::ParserOptions::default()).expect("report.html parses");
    dom.nodes()
        .iter()
        .filter_map(|n| n.as_tag())
        .map(|t| {
            let attrs = t
                .attributes()
                .iter()
                .map(|(k, v)| (k.into_owned(), v.map(|v| v.into_owned()).unwrap_or_default()))
                .collect();
            (t.name().as_utf8_str().to_ascii_lowercase(), attrs)
        })
        .collect()
}

fn json_at<'a>(v: &'a serde_json::Value, path: &str) -> &'a serde_json::Value {
    path.split('.').fold(v, |v, k| v.get(k).unwrap_or_else(|| panic!("report.json has no {path}")))
}

#[test]
fn report_html_has_every_section_figure_and_no_external_reference() {
    let dir = run_dir();
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    let els = elements(&html);
    let ids: Vec<&str> = els.iter().filter_map(|(_, a)| a.get("id").map(String::as_str)).collect();
    // Every id once (a figure's is on its <figure>, not also on its inline SVG).
    let mut seen = std::collections::BTreeSet::new();
    let twice: Vec<&&str> = ids.iter().filter(|id| !seen.insert(**id)).collect();
    assert!(twice.is_empty(), "ids used more than once: {twice:?}");

    // Sections, in the order of the issue: verdict first.
    let sections: Vec<&str> = els
        .iter()
        .filter(|(t, _)| t == "section")
        .filter_map(|(_, a)| a.get("id").map(String::as_str))
        .filter(|id| !id.starts_with("field-"))
        .collect();
    assert_eq!(sections, ["verdict", "campaign", "fig1", "fields", "joint", "cameras", "criteria", "inputs"]);
    for id in [
        "verdict-numbers",
        "warnings",
        "flights",
        "excluded",
        "lab-tilt",
        "scatter-tau",
        "marker-rms",
        "rejected",
        "criteria-table",
        "input-files",
        "version",
        "command-line",
    ] {
        assert!(ids.contains(&id), "no element #{id}");
    }

    // Figures: Fig. 1, one time series per flight, three per fitted field,
    // the cameras and the criteria; each also as figures/<name>.svg.
    let flights = json["ingest"]["flights"].as_u64().unwrap() as u32;
    let mut want = vec!["fig1_portrait".to_string(), "cameras_reprojection".into()];
    want.extend((1..=flights).map(|f| format!("flight_{f:02}_time_series")));
    let fits = json["fits"].as_array().unwrap();
    assert_eq!(fits.len(), 9, "hover_a fits all nine fields");
    for f in fits {
        let name = f["field"].as_str().unwrap();
        for k in ["data", "residuals", "qq"] {
            want.push(format!("field_{name}_{k}"));
        }
        assert!(ids.contains(&format!("field-{name}").as_str()), "no section for {name}");
    }
    want.extend(["criteria_mc_cloud".into(), "criteria_delta_histogram".into()]);
    let figure_ids: Vec<&str> =
        els.iter().filter(|(t, _)| t == "figure").filter_map(|(_, a)| a.get("id").map(String::as_str)).collect();
    for w in &want {
        assert!(figure_ids.contains(&format!("fig-{w}").as_str()), "no figure {w}");
        let svg = std::fs::read_to_string(dir.join("figures").join(format!("{w}.svg"))).unwrap();
        assert!(svg.starts_with("<svg xmlns=\"http://www.w3.org/2000/svg\""), "{w}.svg is not a standalone SVG");
        assert!(svg.trim_end().ends_with("</svg>"));
    }
    assert_eq!(figure_ids.len(), want.len(), "unexpected figures: {figure_ids:?}");
    // Every figure is inline SVG.
    assert_eq!(
        els.iter().filter(|(t, a)| t == "svg" && a.get("class").is_some_and(|c| c == "figure")).count(),
        want.len()
    );
    // The lmfit-style reports fold without JavaScript.
    let details = els.iter().filter(|(t, _)| t == "details").count();
    assert!(details >= fits.len() + flights as usize, "{details} <details>");
    assert!(html.contains("lmfit-style report of c_m_s"));

    // Self-contained: no URL, no file reference, no import, no script.
    let lower = html.to_ascii_lowercase();
    for bad in ["http", "src=", "@import", "<script", "<link", "href=", "url(http", "url(file"] {
        assert!(!lower.contains(bad), "report.html contains {bad:?}");
    }
    for (t, a) in &els {
        assert!(!a.contains_key("src"), "<{t}> has a src attribute");
    }

    // Inputs: the sha256 of each input file.
    let shas: Vec<String> = {
        let dom = tl::parse(&html, tl::ParserOptions::default()).unwrap();
        let p = dom.parser();
        dom.query_selector("code.sha256").unwrap().map(|h| h.get(p).unwrap().inner_text(p).into_owned()).collect()
    };
    let inputs = json["inputs"].as_object().unwrap();
    assert_eq!(shas.len(), inputs.len());
    for (want_path, got) in inputs.values().zip(&shas) {
        use sha2::Digest;
        let bytes = std::fs::read(want_path.as_str().unwrap()).unwrap();
        let hex: String = sha2::Sha256::digest(&bytes).iter().map(|b| format!("{b:02x}")).collect();
        assert!(shas.contains(&hex), "sha256 of {want_path} ({hex}) not listed; got {got}");
    }
}

#[test]
fn verdict_numbers_equal_report_json() {
    let dir = run_dir();
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    let dom = tl::parse(&html, tl::ParserOptions::default()).unwrap();
    let p = dom.parser();
    let verdict = dom.get_element_by_id("verdict").unwrap().get(p).unwrap().as_tag().unwrap();
    let mut seen = Vec::new();
    for h in verdict.query_selector(p, "[data-json]").unwrap() {
        let tag = h.get(p).unwrap().as_tag().unwrap();
        let path = attr(tag, "data-json").unwrap();
        let value = attr(tag, "data-value").unwrap();
        let j = json_at(&json, &path);
        match j {
            serde_json::Value::Number(n) => {
                let got: f64 = value.parse().unwrap();
                assert_eq!(got, n.as_f64().unwrap(), "{path}");
            }
            serde_json::Value::String(s) => assert_eq!(&value, s, "{path}"),
            other => panic!("{path}: unexpected {other}"),
        }
        seen.push(path);
    }
    for want in [
        "stability.verdict",
        "stability.delta",
        "stability.epsilon",
        "uncertainty.delta.stderr",
        "uncertainty.epsilon.stderr",
        "uncertainty.p_unstable_oscillatory",
        "uncertainty.p_beam_riding",
    ] {
        assert!(seen.iter().any(|s| s == want), "verdict section lacks {want}; has {seen:?}");
    }
}

/// A panel of an SVG: its data → pixel map and its polylines.
struct Panel {
    x: (f64, f64),
    y: (f64, f64),
    bx: [f64; 4],
    lines: Vec<(String, Vec<(f64, f64)>)>,
    quadrant_labels: Vec<(String, f64, f64)>,
}

impl Panel {
    fn data(&self, px: f64, py: f64) -> (f64, f64) {
        let [l, t, w, h] = self.bx;
        (self.x.0 + (px - l) / w * (self.x.1 - self.x.0), self.y.0 + (t + h - py) / h * (self.y.1 - self.y.0))
    }
    /// Data units per pixel in x and y.
    fn per_px(&self) -> (f64, f64) {
        ((self.x.1 - self.x.0) / self.bx[2], (self.y.1 - self.y.0) / self.bx[3])
    }
}

fn pair(s: &str) -> (f64, f64) {
    let v: Vec<f64> = s.split_whitespace().map(|x| x.parse().unwrap()).collect();
    (v[0], v[1])
}

fn panels(svg: &str) -> Vec<Panel> {
    let dom = tl::parse(svg, tl::ParserOptions::default()).unwrap();
    let p = dom.parser();
    let mut out = Vec::new();
    for h in dom.query_selector("svg.panel").unwrap() {
        let tag = h.get(p).unwrap().as_tag().unwrap();
        let bx: Vec<f64> = attr(tag, "data-plot-box").unwrap().split_whitespace().map(|x| x.parse().unwrap()).collect();
        let mut panel = Panel {
            x: pair(&attr(tag, "data-x-range").unwrap()),
            y: pair(&attr(tag, "data-y-range").unwrap()),
            bx: [bx[0], bx[1], bx[2], bx[3]],
            lines: Vec::new(),
            quadrant_labels: Vec::new(),
        };
        for l in tag.query_selector(p, "polyline").unwrap() {
            let l = l.get(p).unwrap().as_tag().unwrap();
            let pts = attr(l, "points")
                .unwrap()
                .split_whitespace()
                .map(|xy| {
                    let (a, b) = xy.split_once(',').unwrap();
                    panel.data(a.parse().unwrap(), b.parse().unwrap())
                })
                .collect();
            panel.lines.push((attr(l, "data-series").unwrap(), pts));
        }
        for q in tag.query_selector(p, "text.quadrant").unwrap() {
            let node = q.get(p).unwrap();
            let t = node.as_tag().unwrap();
            let (x, y) = panel.data(attr(t, "x").unwrap().parse().unwrap(), attr(t, "y").unwrap().parse().unwrap());
            panel.quadrant_labels.push((node.inner_text(p).into_owned(), x, y));
        }
        out.push(panel);
    }
    out
}

#[test]
fn fig1_portrait_polylines_are_the_pulse_table_of_each_flight() {
    let dir = run_dir();
    let svg = std::fs::read_to_string(dir.join("figures/fig1_portrait.svg")).unwrap();
    let t = read_table(&dir.join("pulses.parquet")).unwrap();
    let col = |n: &str| t.f64(n).unwrap_or_else(|| panic!("pulses.parquet has no {n}"));
    let flight: Vec<i64> =
        t.i64("flight").unwrap_or_else(|| col("flight").iter().map(|x| *x as i64).collect::<Vec<_>>());
    let (ts, rx, tx, ry, ty) = (col("t_s"), col("r_x_m"), col("theta_x_rad"), col("r_y_m"), col("theta_y_rad"));
    let ps = panels(&svg);
    assert_eq!(ps.len(), 2, "θx(r_x) and θy(r_y)");
    let mut flights: Vec<i64> = flight.clone();
    flights.sort_unstable();
    flights.dedup();
    for (k, (r, th)) in [(&rx, &tx), (&ry, &ty)].into_iter().enumerate() {
        let panel = &ps[k];
        // Quadrant I is r > 0, θ > 0 (the paper's Fig. 1), II r < 0, θ > 0, …
        for (name, sx, sy) in [("I", 1.0, 1.0), ("II", -1.0, 1.0), ("III", -1.0, -1.0), ("IV", 1.0, -1.0)] {
            let q = panel.quadrant_labels.iter().find(|q| q.0 == name).unwrap_or_else(|| panic!("no quadrant {name}"));
            assert!(q.1 * sx > 0.0 && q.2 * sy > 0.0, "quadrant {name} at ({}, {})", q.1, q.2);
        }
        let (ex, ey) = panel.per_px();
        // Points are written to 0.01 px.
        let (tol_x, tol_y) = (0.006 * ex, 0.006 * ey);
        assert_eq!(panel.lines.len(), flights.len());
        for f in &flights {
            let mut rows: Vec<usize> = (0..flight.len()).filter(|&i| flight[i] == *f).collect();
            rows.sort_by(|a, b| ts[*a].total_cmp(&ts[*b]));
            let (_, line) = panel.lines.iter().find(|l| l.0 == format!("flight {f}")).expect("one line per flight");
            assert_eq!(line.len(), rows.len(), "flight {f}: one vertex per kept pulse");
            for (end, row) in [(line[0], rows[0]), (line[line.len() - 1], rows[rows.len() - 1])] {
                assert!((end.0 - r[row]).abs() <= tol_x, "flight {f}: r {} vs {}", end.0, r[row]);
                assert!((end.1 - th[row]).abs() <= tol_y, "flight {f}: θ {} vs {}", end.1, th[row]);
            }
            for (v, row) in line.iter().zip(&rows) {
                assert!((v.0 - r[*row]).abs() <= tol_x && (v.1 - th[*row]).abs() <= tol_y, "flight {f}: vertex");
            }
        }
    }
}

#[test]
fn no_figures_writes_the_report_without_figures() {
    let d = run_main(&["--no-figures"]);
    let html = std::fs::read_to_string(d.path().join("report.html")).unwrap();
    assert!(!d.path().join("figures").exists());
    assert!(!html.contains("<svg"));
    assert!(html.contains("figures off (--no-figures)"));
    let els = elements(&html);
    let n_sections = els.iter().filter(|(t, a)| t == "section" && !a["id"].starts_with("field-")).count();
    // verdict, campaign, fig1, fields, joint, cameras, criteria, inputs.
    assert_eq!(n_sections, 8);
    // The same verdict numbers with and without figures.
    let with = std::fs::read_to_string(run_dir().join("report.json")).unwrap();
    let without = std::fs::read_to_string(d.path().join("report.json")).unwrap();
    let strip = |s: &str| -> serde_json::Value {
        let mut v: serde_json::Value = serde_json::from_str(s).unwrap();
        v["outputs"] = serde_json::Value::Null;
        v
    };
    assert_eq!(strip(&with), strip(&without));
}

#[test]
fn normalised_residuals_match_the_fits_reduced_chi2() {
    use fitcoupling::fit::coupling_fit::field_data;
    use fitcoupling::report::figures::normalised_residuals;
    // In process: the campaign's own pulse table and fits.
    let c = campaign_support::run(&fixture());
    for r in &c.fits.reports {
        // The rows the fit kept are those of the table under the fit's options.
        let data = c.fits.data_of(&r.field).expect("every fitted field keeps its rows");
        assert_eq!(data, &field_data(&c.table, &r.field, &c.fit_options).unwrap(), "{}", r.field);
        let (fitted_values, z) = normalised_residuals(r, data);
        assert_eq!(fitted_values.len(), data.design.n_points());
        let n = z.len() as f64;
        let mean = z.iter().sum::<f64>() / n;
        let rms = (z.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
        // The plotted residuals are pointwise (not whitened for the neighbour
        // correlations), so their mean square matches the fit's reduced χ²
        // only to ~15% on hover_a (c_L_x: 0.86 against 1.00). A plane field
        // of the joint fit is plotted at the measured regressors with its
        // per-field effective variance, while its reduced χ² is the joint
        // fit's, of all four fields' lab-frame vectors with latent
        // regressors: they agree to ~25% (c_L_k: 0.78 against 1.00).
        let joint = c.fits.joint.is_some() && r.stats.model == fitcoupling::fit::models::ModelKind::Plane;
        let ratio = rms * rms / r.stats.reduced_chi2;
        let range = if joint { 0.7..1.3 } else { 0.8..1.2 };
        assert!(
            range.contains(&ratio),
            "{}: rms² {:.3} against reduced χ² {:.3}",
            r.field,
            rms * rms,
            r.stats.reduced_chi2
        );
        assert!(mean.abs() < 4.0 / n.sqrt(), "{}: mean {mean}", r.field);
    }
}
