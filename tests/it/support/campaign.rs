//! The main job in process ([`fitcoupling::campaign::run`]) and the golden
//! comparison of its numbers. Shared by tests/it/campaign.rs and
//! tests/it/closed_loop.rs.

use std::path::Path;

use serde_json::Value;

use fitcoupling::campaign::{self, Campaign, CampaignInputs, CampaignOptions};

/// The main job on `tracks` with its sidecars and the default options.
pub fn run(tracks: &Path) -> Campaign {
    campaign::run(&CampaignInputs::beside(tracks), &CampaignOptions::default())
        .unwrap_or_else(|e| panic!("{}: {e}", tracks.display()))
}

/// (coefficients.json, report.json) of a campaign as JSON values, as the
/// main job writes them (its outputs named in `out_dir`).
pub fn documents(c: &Campaign, out_dir: &Path) -> (Value, Value) {
    let coefficients = serde_json::to_value(&c.coefficients).unwrap();
    let report =
        serde_json::to_value(fitcoupling::report::json::report(&c.report_input(out_dir, String::new()))).unwrap();
    (coefficients, report)
}

/// report.md of a campaign.
pub fn markdown(c: &Campaign) -> String {
    fitcoupling::report::markdown::render(&c.report_input(Path::new("out"), String::new()))
}

/// [`run`] and [`documents`]: (coefficients, report).
pub fn main_job(tracks: &Path) -> (Value, Value) {
    documents(&run(tracks), Path::new("out"))
}

/// Every number of the golden file, compared with a relative tolerance.
/// `TOL_REL` = 1e-9: the chain is deterministic, so only a change of code or
/// platform arithmetic moves the numbers; any such change must be looked at
/// and the golden regenerated
/// (`FITCOUPLING_BLESS=1 cargo test --test it campaign::hover_a_matches`).
pub const TOL_REL: f64 = 1e-9;

pub fn compare(path: &str, a: &Value, b: &Value, tol: f64) {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            let scale = x.abs().max(y.abs()).max(1e-300);
            assert!((x - y).abs() <= tol * scale, "{path}: {x} vs golden {y}");
        }
        (Value::Object(x), Value::Object(y)) => {
            let (kx, ky): (Vec<_>, Vec<_>) = (x.keys().collect(), y.keys().collect());
            assert_eq!(kx, ky, "{path}: keys differ");
            for (k, v) in x {
                compare(&format!("{path}.{k}"), v, &y[k], tol);
            }
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{path}: lengths differ");
            for (i, (u, v)) in x.iter().zip(y).enumerate() {
                compare(&format!("{path}[{i}]"), u, v, tol);
            }
        }
        _ => assert_eq!(a, b, "{path}"),
    }
}

/// The `fit` statistics (evaluation counts, termination reasons) are kept out
/// of the comparison: they describe the optimiser's path, not the result.
pub fn strip_fit(mut v: Value) -> Value {
    for section in ["plane", "xy", "axial"] {
        if let Some(obj) = v.get_mut(section).and_then(Value::as_object_mut) {
            for field in obj.values_mut() {
                if let Some(f) = field.as_object_mut() {
                    f.remove("fit");
                }
            }
        }
    }
    v
}
