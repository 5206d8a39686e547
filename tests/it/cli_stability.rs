//! `fitcoupling stability` end to end: Table 1 from the shipped fixture and
//! from the typed-in Eq. 19 numbers, JSON keys, and clear errors.

use assert_cmd::Command;
use predicates::prelude::*;

fn bin() -> Command {
    Command::cargo_bin("fitcoupling").unwrap()
}

fn fixture(name: &str) -> String {
    format!("{}/fixtures/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn json_of(args: &[&str]) -> serde_json::Value {
    let out = bin().args(args).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

/// |x − want| ≤ half a unit in the third significant digit.
fn sig3(x: f64, want: f64) -> bool {
    (x - want).abs() <= 0.5 * 10f64.powf(want.abs().log10().floor() - 2.0)
}

fn check_table1(v: &serde_json::Value) {
    assert!(sig3(v["delta"].as_f64().unwrap(), -1.27e-4), "{}", v["delta"]);
    assert!(sig3(v["period_s"].as_f64().unwrap(), 0.786), "{}", v["period_s"]);
    assert!(sig3(v["kappa_per_s"].as_f64().unwrap(), 0.968), "{}", v["kappa_per_s"]);
    assert_eq!(v["verdict"], "unstable-oscillatory");
    for key in
        ["a", "b", "c", "d", "power_W", "epsilon", "mu_per_s2", "lambda_per_s", "omega_rad_per_s", "phase_shift_rad"]
    {
        assert!(!v[key].is_null(), "missing {key}");
    }
    assert_eq!(v["lambda_per_s"].as_array().unwrap().len(), 4);
    assert_eq!(v["mu_per_s2"][0].as_array().unwrap().len(), 2);
    assert_eq!(v["power_W"].as_f64().unwrap(), 2750.0);
}

#[test]
fn fixture_reproduces_table1_as_json() {
    check_table1(&json_of(&["stability", &fixture("paper_eq19.json"), "--json"]));
}

#[test]
fn typed_in_paper_units_reproduce_table1() {
    let v = json_of(&[
        "stability",
        "--b-theta-m",
        "-2",
        "--b-s-m",
        "-0.4",
        "--b-theta-l",
        "-70",
        "--b-s-l",
        "20",
        "--mass-kg",
        "0.07",
        "--inertia-kg-m2",
        "1e-4",
        "--power-w",
        "2750",
        "--json",
    ]);
    check_table1(&v);
}

#[test]
fn table_output_is_readable() {
    bin()
        .args(["stability", &fixture("paper_eq19.json")])
        .assert()
        .success()
        .stdout(predicate::str::contains("verdict: unstable-oscillatory"))
        .stdout(predicate::str::contains("-1.2676e-4"));
}

#[test]
fn bad_file_gets_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.json");
    std::fs::write(
        &p,
        r#"{"format": "fitcoupling-coefficients/1", "craft": {"mass_kg": -0.07, "inertia_transverse_kg_m2": 1e-4}}"#,
    )
    .unwrap();
    bin()
        .args(["stability", p.to_str().unwrap()])
        .assert()
        .failure()
        .stderr(predicate::str::contains("bad.json").and(predicate::str::contains("$.craft.mass_kg")));
}

#[test]
fn uncertainty_appears_with_covariances() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("cov.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fixture("paper_eq19.json")).unwrap()).unwrap();
    v["plane"]["c_m_s"]["stderr"] = serde_json::json!({"b_theta": 1e-5, "b_s": 4e-5});
    v["plane"]["c_L_s"]["covariance"] =
        serde_json::json!({"params": ["b_theta", "b_s"], "matrix": [[1e-13, 0.0], [0.0, 4e-12]]});
    std::fs::write(&p, v.to_string()).unwrap();
    let out = json_of(&["stability", p.to_str().unwrap(), "--json", "--mc-samples", "2000"]);
    let u = &out["uncertainty"];
    assert!(u["delta"]["stderr"].as_f64().unwrap() > 0.0);
    let p_br = u["p_beam_riding"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&p_br));
}
