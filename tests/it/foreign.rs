//! The main job, with its defaults, on the independent simulator's campaigns
//! in `../shared/foreign/` (read from there; `score.py` beside them prints the
//! same table): out of the 30 dynamic-slope z's = (estimate − truth)/stderr,
//! none beyond 3.5 and at most 4 beyond 2 (a calibrated estimator exceeds 2
//! about 3% of the time), and no campaign confidently wrong (P ≥ 0.9 for a
//! verdict other than the truth's). Without the folder the test says so and
//! passes.

use crate::support::chain::root;

use fitcoupling::campaign::{self, CampaignInputs, CampaignOptions};
use fitcoupling::stability::headline::CONFIDENT_P;
use serde_json::Value;

const SLOPES: [(&str, &str); 6] = [
    ("c_m_s", "b_theta"),
    ("c_m_s", "b_s"),
    ("c_L_s", "b_theta"),
    ("c_L_s", "b_s"),
    ("c_m_k", "b_k"),
    ("c_L_k", "b_k"),
];

/// The truth's verdict from its own slopes (Eqs. 8 and 15 with the 2×2
/// matrix [[a, b], [c, d]] of Eqs. 3–4: a = b_s^(m)/m, b = b_θ^(m)/m,
/// c = b_s^(L)/J, d = b_θ^(L)/J).
fn truth_verdict(t: &Value) -> &'static str {
    let m = t["craft"]["mass_kg"].as_f64().unwrap();
    let j = t["craft"]["inertia_transverse_kg_m2"].as_f64().unwrap();
    let p = |f: &str, k: &str| t["plane"][f]["params"][k].as_f64().unwrap();
    let (a, b) = (p("c_m_s", "b_s") / m, p("c_m_s", "b_theta") / m);
    let (c, d) = (p("c_L_s", "b_s") / j, p("c_L_s", "b_theta") / j);
    let delta = (a - d).powi(2) + 4.0 * b * c;
    if delta < 0.0 {
        "unstable-oscillatory"
    } else if a + d + delta.sqrt() < 0.0 {
        "beam-riding"
    } else {
        "unstable-divergent"
    }
}

#[test]
fn foreign_campaigns_are_calibrated_and_never_confidently_wrong() {
    let dir = root().join("../shared/foreign");
    let Ok(entries) = std::fs::read_dir(&dir) else {
        eprintln!("{}: absent, nothing to check", dir.display());
        return;
    };
    let mut names: Vec<_> =
        entries.filter_map(|e| e.ok()).map(|e| e.path()).filter(|p| p.join("truth.json").is_file()).collect();
    names.sort();
    let (mut beyond_2, mut zs) = (Vec::new(), Vec::new());
    for d in &names {
        let name = d.file_name().unwrap().to_string_lossy().to_string();
        let truth: Value = serde_json::from_str(&std::fs::read_to_string(d.join("truth.json")).unwrap()).unwrap();
        let c = campaign::run(&CampaignInputs::beside(d.join("tracks.csv")), &CampaignOptions::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let got = serde_json::to_value(&c.coefficients).unwrap();
        for (f, k) in SLOPES {
            let t = truth["plane"][f]["params"][k].as_f64().unwrap();
            let v = got["plane"][f]["params"][k].as_f64().unwrap_or_else(|| panic!("{name}: {f}.{k} missing"));
            let e = got["plane"][f]["stderr"][k].as_f64().unwrap_or_else(|| panic!("{name}: {f}.{k} has no error"));
            let z = (v - t) / e;
            eprintln!("{name} {f}.{k}: {:.3}× the truth, z = {z:+.2}", v / t);
            if z.abs() > 2.0 {
                beyond_2.push(format!("{name} {f}.{k} z = {z:+.2}"));
            }
            zs.push((format!("{name} {f}.{k}"), z));
        }
        let h = &c.headline;
        let want = truth_verdict(&truth);
        eprintln!("{name}: {} P = {:?} (truth {want})", h.verdict, h.probability);
        if h.verdict != want && h.verdict != "undetermined" {
            let p = h.probability.unwrap_or(0.0);
            assert!(p < CONFIDENT_P || h.uncertain, "{name}: confidently {} (P = {p}), truth {want}", h.verdict);
        }
    }
    assert!(names.len() >= 5, "{}: expected the five shared campaigns, found {}", dir.display(), names.len());
    let worst = zs.iter().max_by(|a, b| a.1.abs().total_cmp(&b.1.abs())).unwrap();
    assert!(worst.1.abs() <= 3.5, "{}: z = {:+.2}", worst.0, worst.1);
    assert!(beyond_2.len() <= 4, "{} of {} z's beyond 2: {beyond_2:?}", beyond_2.len(), zs.len());
}
