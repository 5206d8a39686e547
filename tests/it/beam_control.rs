//! `fitcoupling beam-control` end to end: the map, the JSON summary and both
//! figures on `fixtures/paper_eq19.json`, and its errors naming the flag.

use crate::studies::{assert_svg, bin, fixture, p, run_ok, s};
use fitcoupling::io::table_file::read_table;

#[test]
fn beam_control_writes_the_map_the_summary_and_the_figures() {
    let d = tempfile::tempdir().unwrap();
    let (csv, svg, lat, json) =
        (p(d.path(), "c.csv"), p(d.path(), "c.svg"), p(d.path(), "l.svg"), p(d.path(), "c.json"));
    let out = run_ok(&[
        "beam-control",
        &fixture(),
        "--latency-pulses",
        "0,1",
        "--spin-rpm",
        "0",
        "--gain",
        "0.5:1:2",
        "--gain-scale",
        "1:1:1",
        "--seeds",
        "2",
        "--duration-s",
        "3",
        "--out",
        s(&csv),
        "--plot",
        s(&svg),
        "--plot-latency",
        s(&lat),
        "--json",
        s(&json),
    ]);
    let t = read_table(&csv).unwrap();
    // 2 latencies × (2 proportional gains + 1 designed scale).
    assert_eq!(t.n_rows(), 6);
    let flights = t.i64("flights").unwrap();
    assert!(flights.iter().all(|&n| n == 4), "{flights:?}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["format"], "fitcoupling-beam-control/1");
    assert_eq!(v["designs"].as_array().unwrap().len(), 2);
    for d in v["designs"].as_array().unwrap() {
        assert!(d["linear_radius"].as_f64().unwrap() < 1.0, "{d}");
        let l = d["latency_pulses"].as_u64().unwrap() as usize;
        assert_eq!(d["g_u"][0].as_array().unwrap().len(), 2 * (l + 1));
        assert_eq!(d["g_y"][0].as_array().unwrap().len(), 8);
    }
    let c = &v["latency_1"][0];
    assert_eq!(c["designed"]["controller"], "lqr");
    assert_eq!(c["proportional_best"]["controller"], "proportional");
    assert_eq!(v["latency_limits"].as_array().unwrap().len(), 2);
    assert!(out.contains("At one pulse of latency"), "{out}");
    assert_svg(&svg, &["proportional, spin 0 rpm", "lqr, spin 0 rpm", "latency / pulses"]);
    assert_svg(&lat, &["spin rate / rpm", "largest latency / pulses"]);
}

#[test]
fn beam_control_names_the_bad_flag() {
    let f = fixture();
    let err = |extra: &[&str]| {
        let mut args = vec!["beam-control", f.as_str(), "--out", "/tmp/never_bc.csv"];
        args.extend_from_slice(extra);
        let out = bin().args(&args).output().unwrap();
        assert!(!out.status.success(), "{args:?} succeeded");
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let e = err(&["--max-step-m", "0"]);
    assert!(e.contains("--max-step-m: expected a positive length"), "{e}");
    let e = err(&["--tilt-ref-rad", "-1", "--latency-pulses", "0", "--spin-rpm", "0"]);
    assert!(e.contains("--tilt-ref-rad: expected a finite positive number"), "{e}");
    let e = err(&["--latency-pulses", "1,x"]);
    assert!(e.contains("--latency-pulses") && e.contains("\"x\""), "{e}");
    let e = err(&["--seeds", "0"]);
    assert!(e.contains("--seeds"), "{e}");
}
