//! The honeycomb array (Fig. 7, `stability::array`): one design point of
//! the scan flown in the pulsed simulator, and `fitcoupling array` end to
//! end (JSON keys, the figure, the table, the array's coefficient file,
//! clear errors).

use assert_cmd::Command;
use fitcoupling::sim::{DropReason, Launch, PulsedConfig, PulsedSim};
use fitcoupling::stability::Verdict;
use fitcoupling::stability::array::{ArrayGeometry, NozzleFields, coefficient_file};
use fitcoupling::stability::array_scan::{ArrayOptions, array_point};

fn fixture(name: &str) -> String {
    format!("{}/fixtures/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// The array of `truth_beam_riding.json` at outer inclination θ_o, as a
/// coefficient file, with its verdict.
fn array_file(theta_o_rad: f64) -> (fitcoupling::coeffs::CoefficientFile, Verdict) {
    let file =
        fitcoupling::io::json::read_coefficients(std::path::Path::new(&fixture("truth_beam_riding.json"))).unwrap();
    let fields = NozzleFields::from_file(&file).unwrap();
    let g = ArrayGeometry::fig7(6).with_inclination(theta_o_rad);
    let opts =
        ArrayOptions { geometry: g, grid: Default::default(), mass_kg: None, inertia_kg_m2: None, scan_rad: vec![] };
    let (array, point) = array_point(&file, &fields, &g, &opts).unwrap();
    let out = coefficient_file(&array, &point.refit, None, &point.craft);
    out.validate().unwrap();
    (out, point.criteria.verdict)
}

/// The scan of `truth_beam_riding.json` rides the beam at θ_o = 7.2° (its
/// optimum) and diverges with the ring uninclined (θ_o = 0); flown from a
/// 1 mm offset, the first stays on the beam for the whole 20 s run, the
/// second leaves it early.
#[test]
fn an_array_inside_the_beam_riding_range_flies_longer_than_one_outside() {
    let fly = |theta_o: f64, want: Verdict| {
        let (f, verdict) = array_file(theta_o);
        assert_eq!(verdict, want, "θ_o = {theta_o}");
        let mut cfg = PulsedConfig::from_coefficients(&f).unwrap();
        cfg.duration_s = 20.0;
        let sim = PulsedSim::new(&f.coupling_model(), &cfg).unwrap();
        sim.flight_summary(&Launch::at_rest([1e-3, 0.0, 0.1], 0.0, 0.0)).unwrap()
    };
    let inside = fly(0.125, Verdict::BeamRiding);
    let outside = fly(0.0, Verdict::UnstableDivergent);
    eprintln!("inside {inside:?}\noutside {outside:?}");
    assert_eq!(inside.reason, DropReason::Duration, "{inside:?}");
    assert_ne!(outside.reason, DropReason::Duration, "{outside:?}");
    assert!(inside.duration_s > 2.0 * outside.duration_s, "{inside:?} vs {outside:?}");
}

#[test]
fn the_command_writes_json_the_figure_the_table_and_the_array_file() {
    let d = tempfile::tempdir().unwrap();
    let p = |n: &str| d.path().join(n).display().to_string();
    let out = Command::cargo_bin("fitcoupling")
        .unwrap()
        .args(["array", &fixture("truth_beam_riding.json"), "--json", "--scan-rad", "0,0.1,0.2"])
        .args(["--inclination-deg", "10", "--plot", &p("a.svg"), "--out", &p("a.csv"), "--coeffs-out", &p("c.json")])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!((v["array"]["geometry"]["inclination_rad"].as_f64().unwrap() - 10f64.to_radians()).abs() < 1e-15);
    assert_eq!(v["array"]["geometry"]["n_outer"], 6);
    assert_eq!(v["array"]["geometry"]["radius_m"], 0.01);
    for key in ["b_theta", "b_s", "b_k", "sigma_theta", "sigma_s", "sigma_k"] {
        assert!(v["array"]["refit"]["c_L_s"]["params"].get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["array"]["criteria"]["verdict"], "beam-riding");
    assert_eq!(v["scan"].as_array().unwrap().len(), 3);
    assert_eq!(v["optimum"]["criterion"], "max-margin");
    assert!(v["claim"]["b_s_m_array"].as_f64().unwrap() > v["claim"]["b_s_m_single"].as_f64().unwrap());
    assert!(v["spin"]["array"]["restoring"].as_bool().unwrap());
    assert!(v["array"]["craft"]["pulse_energy_J"].as_f64().unwrap() > 0.0);
    assert!(std::fs::read_to_string(p("a.svg")).unwrap().contains("<svg"));
    assert!(std::fs::read_to_string(p("a.csv")).unwrap().starts_with("inclination_rad,"));
    let c = fitcoupling::io::json::read_coefficients(std::path::Path::new(&p("c.json"))).unwrap();
    assert!((c.craft.unwrap().mass_kg - 7.0 * 0.07).abs() < 1e-15);
    assert!(c.xy.unwrap().c_m_x.unwrap().params["b_x"].unwrap() < 0.0);
    assert!(v["array_xy"]["c_L_y"]["params"]["b_theta_y"].is_number());
    // Text output names the claim and the optimum.
    let text = Command::cargo_bin("fitcoupling")
        .unwrap()
        .args(["array", &fixture("paper_eq19.json"), "--scan-rad", "0:0.2:3"])
        .output()
        .unwrap();
    let text = String::from_utf8(text.stdout).unwrap();
    assert!(text.contains("Fig. 7's claim") && text.contains("optimum (min-kappa)"), "{text}");
}

#[test]
fn bad_options_and_files_are_named() {
    let run = |args: &[&str]| {
        let out = Command::cargo_bin("fitcoupling").unwrap().arg("array").args(args).output().unwrap();
        assert!(!out.status.success());
        String::from_utf8(out.stderr).unwrap()
    };
    let e = run(&[&fixture("paper_eq19.json"), "--n-outer", "1"]);
    assert!(e.contains("number of outer nozzles") && e.contains("paper_eq19.json"), "{e}");
    let e = run(&[&fixture("paper_eq19.json"), "--outer-energy-share", "2"]);
    assert!(e.contains("outer energy share") && e.contains("[0, 1]"), "{e}");
    let e = run(&[&fixture("paper_eq19.json"), "--grid-n", "1"]);
    assert!(e.contains("refit grid points"), "{e}");
    let e = run(&[&fixture("paper_eq19.json"), "--scan-rad", "a:b"]);
    assert!(e.contains("--scan-rad"), "{e}");
    let e = run(&[&fixture("paper_eq19.json"), "--inclination-rad", "0.1", "--inclination-deg", "10"]);
    assert!(e.contains("cannot be used with"), "{e}");
    let d = tempfile::tempdir().unwrap();
    let f = d.path().join("no_ck.json");
    std::fs::write(
        &f,
        r#"{"format": "fitcoupling-coefficients/1", "craft": {"mass_kg": 0.07, "inertia_transverse_kg_m2": 1e-4},
            "laser": {"pulse_energy_J": 110, "rep_rate_Hz": 25},
            "plane": {"c_m_s": {"params": {"b_theta": -1e-4, "b_s": -4e-4}},
                      "c_L_s": {"params": {"b_theta": -4e-6, "b_s": 2e-5}}}}"#,
    )
    .unwrap();
    let e = run(&[&f.display().to_string()]);
    assert!(e.contains("no_ck.json") && e.contains("$.plane.c_m_k"), "{e}");
}
