//! The studies on `fixtures/paper_eq19.json`: their key numbers against the
//! linear theory and hand derivations, through the library where the study
//! lives there (alignment, spin, beam positioning) and otherwise through its
//! command, and each command's data file and figure.

use std::path::{Path, PathBuf};

use assert_cmd::Command;
use fitcoupling::io::table_file::read_table;

pub(crate) fn bin() -> Command {
    Command::cargo_bin("fitcoupling").unwrap()
}

pub(crate) fn fixture() -> String {
    format!("{}/fixtures/paper_eq19.json", env!("CARGO_MANIFEST_DIR"))
}

pub(crate) fn run_ok(args: &[&str]) -> String {
    let out = bin().args(args).output().unwrap();
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

pub(crate) fn p(dir: &Path, name: &str) -> PathBuf {
    dir.join(name)
}

pub(crate) fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

pub(crate) fn assert_svg(path: &Path, needles: &[&str]) {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.starts_with("<svg") || text.contains("<svg"), "{} is not SVG", path.display());
    for n in needles {
        assert!(text.contains(n), "{} lacks {n:?}", path.display());
    }
}

fn assert_png(path: &Path) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{} is not PNG", path.display());
}

/// Paper Table 1: κ = 0.968 s⁻¹, so ln(10)/κ = 2.379 s per decade.
const LN10_OVER_KAPPA: f64 = 2.3787;

#[test]
fn simulate_quasi_several_launches() {
    let d = tempfile::tempdir().unwrap();
    let (csv, svg) = (p(d.path(), "traj.csv"), p(d.path(), "traj.svg"));
    let out = run_ok(&[
        "simulate",
        &fixture(),
        "--mode",
        "quasi",
        "--r0",
        "0.001,0,-0.0005",
        "--theta0",
        "0,0.01,0.005",
        "--duration",
        "4",
        "--out",
        s(&csv),
        "--plot",
        s(&svg),
    ]);
    assert_eq!(out.matches("launch ").count(), 3, "{out}");
    let t = read_table(&csv).unwrap();
    let run = t.i64("run").unwrap();
    assert_eq!(*run.iter().max().unwrap(), 2);
    // Launch values at t = 0, at rest.
    let (r, th, ts) = (t.f64("r_m").unwrap(), t.f64("theta_rad").unwrap(), t.f64("t_s").unwrap());
    assert_eq!((ts[0], r[0], th[0]), (0.0, 0.001, 0.0));
    // The paper's craft is unstable (δ < 0): every launch drops off within 4 s.
    assert!(out.matches("off-beam").count() + out.matches("tilted").count() == 3, "{out}");
    assert_svg(&svg, &["phase portrait", ">II</text>", ">IV</text>", "lateral offset r(t)"]);
}

#[test]
fn alignment_command_writes_its_table_figure_and_summary() {
    let d = tempfile::tempdir().unwrap();
    let (csv, svg) = (p(d.path(), "a.csv"), p(d.path(), "a.svg"));
    // The linear regime: launch errors far below the drop-off limits.
    let out = run_ok(&[
        "alignment",
        &fixture(),
        "--offset-m",
        "1e-10:1e-5:31",
        "--inclination-rad",
        "1e-9:1e-4:31",
        "--duration-s",
        "40",
        "--out",
        s(&csv),
        "--plot",
        s(&svg),
        "--json",
    ]);
    // The JSON is the library's summary (the physics is tested there, below).
    let report: serde_json::Value = serde_json::from_str(&out).unwrap();
    for model in ["quasi", "pulsed"] {
        assert!(report[model]["offset_gain_s_per_decade"].as_f64().is_some(), "{model}: {report}");
    }
    let t = read_table(&csv).unwrap();
    // 31 + 31 launches in each of the quasi and pulsed models.
    assert_eq!(t.n_rows(), 124);
    let (model, reason) = (t.str("model").unwrap(), t.str("reason").unwrap());
    assert!(model.iter().zip(&reason).filter(|(m, _)| *m == "quasi-linear").all(|(_, r)| r != "duration"));
    assert_svg(&svg, &["Drop-off vs launch offset", "ln(10)/κ per decade"]);
}

/// Fig. 3 through the library: in the quasi-linear model each decade of
/// better alignment buys ln(10)/κ (Table 1: 2.379 s), not the paper's "less
/// than one second"; the pulsed hover flights of the unstable craft leave
/// the beam too, later for a smaller launch error.
#[test]
fn alignment_study_gains_follow_the_linear_theory() {
    use fitcoupling::sim::studies::DropLimits;
    use fitcoupling::sim::studies::alignment::{alignment_study, logspace};
    let setup = eq19_setup();
    let study = alignment_study(
        &setup,
        DropLimits::default(),
        40.0,
        &logspace(1e-10, 1e-5, 31),
        &logspace(1e-9, 1e-4, 31),
        true,
    )
    .unwrap();
    let q = &study.report.quasi;
    let theory = q.linear_theory_gain_s_per_decade.unwrap();
    assert!((theory - LN10_OVER_KAPPA).abs() < 1e-3, "{theory}");
    for g in [q.offset_gain_s_per_decade, q.inclination_gain_s_per_decade] {
        assert!((g.unwrap() / theory - 1.0).abs() < 0.05, "{g:?} vs {theory}");
    }
    assert_eq!((study.quasi.0.len(), study.quasi.1.len()), (31, 31));
    let pulsed = study.report.pulsed.as_ref().expect("asked for");
    assert!(pulsed.offset_gain_s_per_decade.unwrap() > 0.0, "{pulsed:?}");
    assert_eq!(pulsed.kappa_per_s, q.kappa_per_s);
}

#[test]
fn payload_zero_mass_is_the_original_and_bands_are_drawn() {
    use fitcoupling::sim::studies::payload::{ALUMINIUM_KG_M3, PayloadStudy, covariance_or_assumed, study};
    let setup = eq19_setup();
    let (cov5, assumed) = covariance_or_assumed(&setup, 0.1);
    assert!(assumed, "the fixture has no covariance: 10% is assumed");
    let cfg = PayloadStudy {
        craft_com_z_m: 0.025,
        platform_z_m: 0.07,
        diameter_m: 0.02,
        density_kg_m3: ALUMINIUM_KG_M3,
        pendulum_scale: 1.0,
        mc_samples: 200,
        seed: STUDY_SEED,
    };
    let masses: Vec<f64> = (0..11).map(|i| 0.01 * i as f64).collect();
    let rows = study(&setup, &cfg, &masses, cov5).unwrap();
    assert_eq!(rows.len(), 11);
    let plain = setup.slopes.to_array();
    // Zero payload: bit-identical slopes, mass and inertia, and Table 1's δ.
    assert_eq!(rows[0].slopes.to_array(), plain);
    assert_eq!((rows[0].mass_kg, rows[0].inertia_kg_m2), (0.07, 1e-4));
    assert!((rows[0].delta + 1.2676e-4).abs() < 0.0005e-4, "{}", rows[0].delta);
    // The CoM rises monotonically with the payload; b_s^(m) never changes.
    assert!(rows.windows(2).all(|w| w[1].com_z_m > w[0].com_z_m));
    assert!(rows.iter().all(|r| r.slopes.to_array()[1] == plain[1]), "b_s^(m,s)");
    // Assumed errors give non-zero bands.
    assert!(rows.iter().all(|r| r.delta_stderr > 0.0));
}

#[test]
fn payload_command_states_the_assumption_and_writes_its_files() {
    let d = tempfile::tempdir().unwrap();
    let (pq, svg) = (p(d.path(), "p.parquet"), p(d.path(), "p.svg"));
    let f = fixture();
    let out = run_ok(&[
        "payload",
        &f,
        "--mass-kg",
        "0:0.1:3",
        "--assume-rel-stderr",
        "0.1",
        "--mc-samples",
        "50",
        "--out",
        s(&pq),
        "--plot",
        s(&svg),
    ]);
    assert!(out.contains("ASSUMED 10%"), "{out}");
    let t = read_table(&pq).unwrap();
    assert_eq!(t.f64("mass_kg").unwrap()[0], 0.07);
    for c in ["b_theta_m_s_per_J_rad", "b_s_m_s_per_J_m", "delta_per_J2_s2", "delta_stderr", "com_z_m"] {
        assert_eq!(t.f64(c).map(|v| v.len()), Some(3), "{c}");
    }
    assert_svg(&svg, &["discriminant δ", "payload mass / g"]);
}

#[test]
fn map_is_deterministic_across_threads_and_shards() {
    let d = tempfile::tempdir().unwrap();
    // With seeded pulse-energy jitter, so that a scheduling error would show.
    let grid =
        ["--r0", "-0.002:0.002:9", "--theta0", "-0.02:0.02:7", "--duration-s", "3", "--jitter", "0.05", "--quiet"];
    let f = fixture();
    let map = |extra: &[&str]| {
        let mut a: Vec<&str> = vec!["map", &f];
        a.extend_from_slice(&grid);
        a.extend_from_slice(extra);
        run_ok(&a)
    };
    let (one, two, merged) = (p(d.path(), "one.parquet"), p(d.path(), "two.parquet"), p(d.path(), "m.parquet"));
    let png = p(d.path(), "map.png");
    let out = map(&["--threads", "1", "--out", s(&one), "--plot", s(&png), "--json"]);
    map(&["--threads", "2", "--out", s(&two)]);
    assert_eq!(std::fs::read(&one).unwrap(), std::fs::read(&two).unwrap(), "1 vs 2 threads differ");
    let mut shards = Vec::new();
    for i in [2, 0, 1] {
        let sp = p(d.path(), &format!("s{i}.parquet"));
        map(&["--threads", "2", "--shard", &format!("{i}/3"), "--out", s(&sp)]);
        shards.push(sp);
    }
    let mut args = vec!["merge".to_string()];
    args.extend(shards.iter().map(|x| s(x).to_string()));
    args.extend(["--out".to_string(), s(&merged).to_string()]);
    run_ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
    // Byte-identical files (NaN cells included, which a value comparison would miss).
    assert_eq!(std::fs::read(&merged).unwrap(), std::fs::read(&one).unwrap(), "merged shards differ from one run");
    assert_eq!(read_table(&merged).unwrap().n_rows(), 63);
    // A missing shard is an error that says so.
    let e =
        bin().args(["merge", s(&shards[0]), s(&shards[1]), "--out", s(&p(d.path(), "x.parquet"))]).output().unwrap();
    assert!(!e.status.success());
    assert!(String::from_utf8_lossy(&e.stderr).contains("missing"));
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["cells"], 63);
    assert!(v["butterfly_fraction"].as_f64().is_some());
    assert_png(&png);
}

#[test]
fn simulate_pulsed_and_nonlinear_modes() {
    let d = tempfile::tempdir().unwrap();
    let (csv, svg) = (p(d.path(), "p.csv"), p(d.path(), "p.svg"));
    let out = run_ok(&[
        "simulate",
        &fixture(),
        "--mode",
        "pulsed",
        "--r0",
        "0.001,0",
        "--theta0",
        "0,0.01",
        "--duration",
        "5",
        "--out",
        s(&csv),
        "--plot",
        s(&svg),
    ]);
    // The unstable hover craft leaves the 20 mm beam within 5 s.
    assert_eq!(out.matches("off-beam").count(), 2, "{out}");
    let t = read_table(&csv).unwrap();
    let (ts, z) = (t.f64("t_s").unwrap(), t.f64("z_m").unwrap());
    // One row per pulse at 25 Hz, launched at 6 cm.
    assert!((ts[1] - ts[0] - 0.04).abs() < 1e-12 && z[0] == 0.06);
    assert_svg(&svg, &["pulsed 3D"]);
    let (csv2, svg2) = (p(d.path(), "q.csv"), p(d.path(), "q.svg"));
    let out = run_ok(&[
        "simulate",
        &fixture(),
        "--mode",
        "quasi-nonlinear",
        "--r0",
        "0.001",
        "--duration",
        "5",
        "--out",
        s(&csv2),
        "--plot",
        s(&svg2),
    ]);
    // Without widths the nonlinear Eq. 3 is the linear Eq. 4: same drop-off as the closed form.
    let lin =
        run_ok(&["simulate", &fixture(), "--r0", "0.001", "--duration", "5", "--out", s(&csv2), "--plot", s(&svg2)]);
    let t_of = |o: &str| o.split("after ").nth(1).unwrap().split(' ').next().unwrap().parse::<f64>().unwrap();
    assert!((t_of(&out) - t_of(&lin)).abs() < 2e-3, "{out} vs {lin}");
}

/// The study set-up of the fixture.
fn eq19_setup() -> fitcoupling::sim::studies::StudySetup {
    let file = fitcoupling::io::json::read_coefficients(Path::new(&fixture())).unwrap();
    fitcoupling::sim::studies::StudySetup::from_file(&file).unwrap()
}

/// The hover flights of the spin and beam studies (the commands' defaults:
/// 10 s → here 5 s, the default beam radius and seed).
fn hover(setup: &fitcoupling::sim::studies::StudySetup) -> fitcoupling::sim::studies::pulsed::PulsedMapOptions {
    fitcoupling::sim::studies::pulsed::PulsedMapOptions::hover(setup, 5.0)
}

const STUDY_SEED: u64 = 20_111;

#[test]
fn spin_holds_the_angle_and_extends_the_flight() {
    use fitcoupling::sim::studies::spin::spin_study;
    let setup = eq19_setup();
    let launches = [(0.001, 0.0), (0.0005, 0.005), (0.0, 0.01)];
    let pts = spin_study(&setup, &hover(&setup), &[0.0, 1500.0, 3000.0], &launches, STUDY_SEED).unwrap();
    // Without spin every launch drops off; at 3000 rpm all fly the whole 5 s
    // and the inclination stays an order of magnitude smaller.
    assert_eq!(pts[0].fraction_full_duration, 0.0);
    assert!(pts[0].mean_duration_s < 5.0);
    assert_eq!(pts[2].fraction_full_duration, 1.0);
    assert!(pts[2].max_theta_rad < 0.1 * pts[0].max_theta_rad, "{pts:?}");
}

#[test]
fn spin_command_writes_its_table_and_figure() {
    let d = tempfile::tempdir().unwrap();
    let (csv, svg) = (p(d.path(), "s.csv"), p(d.path(), "s.svg"));
    run_ok(&["spin", &fixture(), "--spin-rpm", "0:3000:2", "--duration-s", "1", "--out", s(&csv), "--plot", s(&svg)]);
    let t = read_table(&csv).unwrap();
    assert_eq!(t.f64("spin_rpm").unwrap(), [0.0, 3000.0]);
    for c in ["mean_duration_s", "min_duration_s", "max_duration_s", "fraction_full_duration", "max_theta_rad"] {
        assert!(t.f64(c).is_some(), "{c}");
    }
    assert_svg(&svg, &["spin rate / rpm"]);
}

#[test]
fn beam_positioning_with_latency_and_spin() {
    use fitcoupling::sim::studies::beam_positioning::{BeamStudy, beam_study};
    let setup = eq19_setup();
    let study = BeamStudy {
        gains: &[0.0, 1.0],
        latencies: &[0, 2],
        spins_rpm: &[0.0, 2000.0],
        noise_m: 1e-4,
        launches: &[(0.001, 0.0), (0.0005, 0.005)],
        seed: STUDY_SEED,
    };
    let pts = beam_study(&setup, &hover(&setup), &study).unwrap();
    assert_eq!(pts.len(), 8);
    let at = |sp: f64, l: usize, g: f64| {
        pts.iter().find(|p| p.spin_rpm == sp && p.latency_pulses == l && p.gain == g).unwrap().fraction_full_duration
    };
    // A fixed beam (gain 0) loses the non-spinning craft; an immediate
    // follower keeps it; two pulses of latency lose it again; spin saves it.
    assert_eq!(at(0.0, 0, 0.0), 0.0);
    assert_eq!(at(0.0, 0, 1.0), 1.0);
    assert_eq!(at(0.0, 2, 1.0), 0.0);
    assert_eq!(at(2000.0, 2, 1.0), 1.0);
}

#[test]
fn beam_command_writes_its_table_and_figure() {
    let d = tempfile::tempdir().unwrap();
    let (csv, svg) = (p(d.path(), "b.csv"), p(d.path(), "b.svg"));
    let args = ["--gain", "0:1:2", "--latency", "0,2", "--spin-rpm", "0", "--duration-s", "1"];
    let f = fixture();
    let mut all = vec!["beam", f.as_str()];
    all.extend(args);
    all.extend(["--out", s(&csv), "--plot", s(&svg)]);
    run_ok(&all);
    let t = read_table(&csv).unwrap();
    assert_eq!(t.n_rows(), 4);
    assert_eq!(t.i64("latency_pulses").unwrap(), [0, 0, 2, 2]);
    assert!(t.f64("fraction_full_duration").is_some());
    assert_svg(&svg, &["beam positioning, no spin", "latency 2 pulses"]);
}

#[test]
fn bad_input_is_named() {
    let err = |args: &[&str]| {
        let out = bin().args(args).output().unwrap();
        assert!(!out.status.success(), "{args:?} succeeded");
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let e = err(&["map", &fixture(), "--r0", "1:2", "--out", "/tmp/never.parquet"]);
    assert!(e.contains("--r0") && e.contains("A:B:N"), "{e}");
    let e = err(&["map", &fixture(), "--shard", "3/2", "--out", "/tmp/never.parquet"]);
    assert!(e.contains("shard 3/2"), "{e}");
    let e = err(&["payload", &fixture(), "--mass-kg", "-1:0:3"]);
    assert!(e.contains("--mass-kg"), "{e}");
    let e = err(&["alignment", "/nonexistent/c.json"]);
    assert!(e.contains("/nonexistent/c.json"), "{e}");
    // The input is never overwritten.
    let e = err(&["simulate", &fixture(), "--out", &fixture()]);
    assert!(e.contains("refusing to overwrite"), "{e}");
}

/// Acceptance: a craft with ε < 0 stays bounded in the quasi mode over 100
/// oscillation periods (T = 3.118 s for docs/figures/beam_riding_coeffs.json,
/// Eq. 19 with b_s^(L,s) = −10 mN·m/(MW·mm)), in the nonlinear RK45 mode.
#[test]
fn beam_riding_configuration_is_bounded_over_100_periods() {
    let d = tempfile::tempdir().unwrap();
    let coeffs = format!("{}/docs/figures/beam_riding_coeffs.json", env!("CARGO_MANIFEST_DIR"));
    let st: serde_json::Value = serde_json::from_str(&run_ok(&["stability", &coeffs, "--json"])).unwrap();
    assert_eq!(st["verdict"], "beam-riding");
    let period = st["period_s"].as_f64().unwrap();
    let (csv, svg) = (p(d.path(), "b.csv"), p(d.path(), "b.svg"));
    let dur = format!("{}", 100.0 * period);
    let out = run_ok(&[
        "simulate",
        &coeffs,
        "--mode",
        "quasi-nonlinear",
        "--r0",
        "0.002",
        "--theta0",
        "0.01",
        "--duration",
        &dur,
        "--dt-s",
        "0.05",
        "--out",
        s(&csv),
        "--plot",
        s(&svg),
    ]);
    assert!(out.contains("duration after"), "{out}");
    let t = read_table(&csv).unwrap();
    let (ts, r) = (t.f64("t_s").unwrap(), t.f64("r_m").unwrap());
    let max_in = |a: f64, b: f64| {
        ts.iter().zip(&r).filter(|(t, _)| **t >= a && **t <= b).map(|(_, r)| r.abs()).fold(0.0, f64::max)
    };
    let (early, late) = (max_in(0.0, 10.0 * period), max_in(90.0 * period, 100.0 * period));
    // No growth: the late amplitude does not exceed the early one (sampling
    // of the fast mode allows a few percent), and |r| stays well inside the beam.
    assert!(late < 1.05 * early && early < 0.01, "early {early}, late {late}");
}

/// Every study command also runs on the coefficients fitted from the hover_a
/// fixture by the main job (the golden file of tests/it/closed_loop.rs: widths,
/// axial field, covariances), and writes its data and its figure; the
/// alignment gain is checked against ln(10)/κ of the fitted matrix.
#[test]
fn every_study_runs_on_the_fitted_hover_a_coefficients() {
    let c = format!("{}/tests/data/golden/hover_a_coefficients.json", env!("CARGO_MANIFEST_DIR"));
    let d = tempfile::tempdir().unwrap();
    let f = |n: &str| p(d.path(), n);
    run_ok(&[
        "simulate",
        &c,
        "--mode",
        "quasi-nonlinear",
        "--r0",
        "0.001,0",
        "--theta0",
        "0,0.01",
        "--duration",
        "3",
        "--out",
        s(&f("q.csv")),
        "--plot",
        s(&f("q.svg")),
    ]);
    run_ok(&[
        "simulate",
        &c,
        "--mode",
        "pulsed",
        "--r0",
        "0.001",
        "--duration",
        "3",
        "--out",
        s(&f("p.csv")),
        "--plot",
        s(&f("p.svg")),
    ]);
    let out = run_ok(&[
        "alignment",
        &c,
        "--offset-m",
        "1e-10:1e-5:11",
        "--inclination-rad",
        "1e-9:1e-4:11",
        "--duration-s",
        "60",
        "--out",
        s(&f("a.csv")),
        "--plot",
        s(&f("a.svg")),
        "--json",
    ]);
    let report: serde_json::Value = serde_json::from_str(&out).unwrap();
    let file = fitcoupling::io::json::read_coefficients(Path::new(&c)).unwrap();
    let input = fitcoupling::stability::input_from_file(&file).unwrap();
    let kappa = fitcoupling::stability::Analysis::new(&input.slopes, &input.drive).kappa_per_s;
    let theory = report["quasi"]["linear_theory_gain_s_per_decade"].as_f64().unwrap();
    assert!((theory - std::f64::consts::LN_10 / kappa).abs() < 1e-3 * theory, "{theory} vs κ = {kappa}");
    let g = report["quasi"]["offset_gain_s_per_decade"].as_f64().unwrap();
    assert!((g / theory - 1.0).abs() < 0.05, "{g} vs {theory}");
    run_ok(&[
        "payload",
        &c,
        "--mass-kg",
        "0:0.1:5",
        "--z-m",
        "0.07",
        "--diameter-m",
        "0.02",
        "--out",
        s(&f("pay.csv")),
        "--plot",
        s(&f("pay.svg")),
    ]);
    run_ok(&[
        "map",
        &c,
        "--r0",
        "-0.002:0.002:5",
        "--theta0",
        "-0.02:0.02:5",
        "--duration-s",
        "2",
        "--quiet",
        "--out",
        s(&f("m.parquet")),
        "--plot",
        s(&f("m.png")),
    ]);
    assert_eq!(read_table(&f("m.parquet")).unwrap().n_rows(), 25);
    run_ok(&[
        "spin",
        &c,
        "--spin-rpm",
        "0:3000:2",
        "--duration-s",
        "3",
        "--out",
        s(&f("s.csv")),
        "--plot",
        s(&f("s.svg")),
    ]);
    run_ok(&[
        "beam",
        &c,
        "--gain",
        "0:1:2",
        "--latency",
        "0",
        "--duration-s",
        "3",
        "--out",
        s(&f("b.csv")),
        "--plot",
        s(&f("b.svg")),
    ]);
    for svg in ["q.svg", "p.svg", "a.svg", "pay.svg", "s.svg", "b.svg"] {
        assert_svg(&f(svg), &[]);
    }
    assert_png(&f("m.png"));
    for data in ["q.csv", "p.csv", "a.csv", "pay.csv", "s.csv", "b.csv"] {
        assert!(read_table(&f(data)).unwrap().n_rows() > 0, "{data}");
    }
}

/// Fig. 4 in the paper's sign convention (issue 10): the standard run of the
/// `figures` recipe. Reference numbers: an independent Python evaluation
/// (central differences of ΔL′ = ΔL − d·n × Δp with n = −sin θ·s + cos θ·ẑ,
/// bisection on the payload mass; `docs/payload.md`, "Reading Fig. 4").
#[test]
fn payload_fig4_reading_and_the_assumptions_that_open_a_window() {
    let d = tempfile::tempdir().unwrap();
    let (csv, svg) = (p(d.path(), "p.csv"), p(d.path(), "p.svg"));
    let base = [
        "payload",
        &fixture(),
        "--mass-kg",
        "0:0.3:61",
        "--z-m",
        "0.07",
        "--diameter-m",
        "0.02",
        "--mc-samples",
        "200",
        "--out",
        s(&csv),
        "--plot",
        s(&svg),
    ];
    let run = |extra: &[&str]| run_ok(&[&base[..], extra].concat());
    let out = run(&[]);
    // δ turns positive at 63.905 mm; no window; at 65 mm ε = +4.3567e-3 (δ = +9.5395e-6).
    assert!(out.contains("δ turns positive at z_CoM = 63.90 mm"), "{out}");
    assert!(out.contains("beam-riding window (δ ≥ 0, ε < 0): none on the grid"), "{out}");
    assert!(out.contains("(payload 64.81 g): δ = 9.5395e-6") && out.contains("ε = 4.3567e-3"), "{out}");
    let t = read_table(&csv).unwrap();
    let col = |n: &str| t.f64(n).unwrap();
    let (btm, bsm, btl, bsl, dz) = (
        col("b_theta_m_s_per_J_rad"),
        col("b_s_m_s_per_J_m"),
        col("b_theta_L_m_s_per_J_rad"),
        col("b_s_L_s_per_J"),
        col("com_shift_m"),
    );
    // b_s^(m,s) stays constant; b_θ^(m,s)′ = b_θ^(m,s) + d·b_s^(m,s) grows in
    // magnitude (1.146e-4 → 1.865e-4 at 300 g); b_θ^(L,s) changes sign (at
    // 52.9 mm) and grows; b_s^(L,s)′ = b_s^(L,s) + d·b_s^(m,s) crosses zero at d = 50 mm.
    assert!(bsm.iter().all(|v| *v == bsm[0]));
    assert!(btm.windows(2).all(|w| w[1] < w[0]));
    for i in 0..btm.len() {
        assert!((btm[i] - (btm[0] + dz[i] * bsm[0])).abs() < 1e-12 * btm[0].abs());
        assert!((bsl[i] - (bsl[0] + dz[i] * bsm[0])).abs() < 1e-12 * bsl[0].abs());
    }
    assert!((btm[60] + 1.8654e-4).abs() < 0.0001e-4, "{}", btm[60]);
    assert!(btl[0] < 0.0 && btl[60] > 2.0 * btl[0].abs(), "{} {}", btl[0], btl[60]);
    // A halved pendulum term opens a window from 65.34 mm; a bare CoM at
    // 15 mm with F = 0.75 opens a narrow one around 65 mm.
    let out = run(&["--pendulum-scale", "0.5"]);
    assert!(out.contains("ASSUMED pendulum term scaled by F = 0.5"), "{out}");
    assert!(out.contains("δ turns positive at z_CoM = 65.34 mm"), "{out}");
    assert!(out.contains("window (δ ≥ 0, ε < 0): z_CoM 65.34 mm–103.04 mm"), "{out}");
    assert!(out.contains("a + d (δ < 0, not Eq. 15) = -1.2368e-2"), "{out}");
    let out = run(&["--pendulum-scale", "0.75", "--com-z-m", "0.015"]);
    assert!(out.contains("window (δ ≥ 0, ε < 0): z_CoM 63.86 mm–67.03 mm"), "{out}");
    assert!(out.contains("(payload 72.93 g): δ = 4.0959e-6") && out.contains("ε = -1.5494e-3"), "{out}");
    // Bad values are named.
    let e = bin().args([&base[..], &["--pendulum-scale=-1"]].concat()).output().unwrap();
    assert!(!e.status.success());
    assert!(String::from_utf8_lossy(&e.stderr).contains("--pendulum-scale"));
}

/// Issue 10 (Fig. 6): a beam diverging from the ground, f(z) = 1/(1+(z/z_R)²),
/// set on the map command or in the coefficient file. At 5 kW the hover craft
/// (c0 = m·g/2.75 kW) lifts off from rest and climbs until the work of the
/// thrust equals the potential energy: (c0·P/m)·z_R·atan(z/z_R) = g·z, i.e.
/// atan(x)/x = m·g/(c0·P) = 0.55 for x = z_max/z_R (quasi-continuous).
#[test]
fn lift_off_under_a_diverging_beam_climbs_to_the_energy_balance_altitude() {
    let dir = tempfile::tempdir().unwrap();
    let one = |coeffs: &str, extra: &[&str], name: &str| {
        let out = p(dir.path(), name);
        let mut args = vec!["map", coeffs, "--r0=0:0:1", "--theta0=0:0:1", "--no-quasi", "--quiet", "--out", s(&out)];
        args.extend_from_slice(extra);
        run_ok(&args);
        read_table(&out).unwrap()
    };
    let col = |t: &fitcoupling::table::Table, c: &str| t.f64(c).unwrap()[0];
    let (z_r, ratio) = (1.0, 2750.0 / 5000.0);
    let (mut lo, mut hi) = (0.5f64, 5.0f64);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if mid.atan() / mid > ratio { lo = mid } else { hi = mid }
    }
    let z_max = lo * z_r;
    let flag = one(&fixture(), &["--z-rayleigh-m", "1", "--z-focus-m", "0"], "flag.csv");
    let got = col(&flag, "max_altitude_m");
    assert!((got / z_max - 1.0).abs() < 0.01, "z_max {got} m, energy balance {z_max} m");
    // Without the factor the craft accelerates at g·(1/0.55 − 1) for 5 s.
    let plain = one(&fixture(), &[], "plain.csv");
    assert!(col(&plain, "max_altitude_m") > 50.0);
    // The same factor in the coefficient file: the same flight, bit for bit.
    let text = std::fs::read_to_string(fixture()).unwrap();
    let mut json: serde_json::Value = serde_json::from_str(&text).unwrap();
    json["axial"] =
        serde_json::json!({"c_m_z": {"params": {"c0": 0.07 * 9.80665 / 2750.0, "z_focus": 0.0, "sigma_z": 1.0}}});
    let file = p(dir.path(), "diverging.json");
    std::fs::write(&file, serde_json::to_string(&json).unwrap()).unwrap();
    let from_file = one(s(&file), &[], "file.csv");
    for c in ["duration_s", "max_altitude_m"] {
        assert_eq!(col(&from_file, c).to_bits(), col(&flag, c).to_bits(), "{c}");
    }
}

/// Issue 10 (Fig. 6): `map --y0-m` seeds the out-of-plane motion. The Fig. 5
/// substitute configuration rides the beam in the plane of inclination
/// (δ > 0 with b_s^(L,s) = −10 mN·m/(MW·mm)) but keeps Eq. (20)'s
/// b_k^(L,k) = +40: an offset across the plane tilts the axis out of it. A
/// planar launch (y0 = 0) never leaves the plane and flies the whole 20 s; a
/// 1 µm offset across it grows until the craft leaves the beam, the same for
/// ±y0 (mirror symmetry); with b_k^(L,k) = b_s^(L,s) = −10 (an isotropic
/// upright craft) the same seed does nothing.
#[test]
fn out_of_plane_seed_unseats_the_planar_beam_rider() {
    let dir = tempfile::tempdir().unwrap();
    let fig5 = format!("{}/docs/figures/beam_riding_coeffs.json", env!("CARGO_MANIFEST_DIR"));
    let mut json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&fig5).unwrap()).unwrap();
    json["plane"]["c_L_k"]["params"]["b_k"] = serde_json::json!(-1e-5);
    let iso = p(dir.path(), "isotropic.json");
    std::fs::write(&iso, serde_json::to_string(&json).unwrap()).unwrap();
    let flight = |coeffs: &str, y0: &str| {
        let out = p(dir.path(), "one.csv");
        let y0 = format!("--y0-m={y0}");
        let args = ["map", coeffs, "--r0=0.006:0.006:1", "--theta0=0:0:1", "--duration-s", "20", &y0, "--no-quasi"];
        run_ok(&[&args[..], &["--quiet", "--out", s(&out)]].concat());
        let t = read_table(&out).unwrap();
        (t.f64("duration_s").unwrap()[0], t.str("reason").unwrap()[0].clone())
    };
    let (planar, _) = flight(&fig5, "0");
    assert_eq!(planar, 20.0);
    let (up, why) = flight(&fig5, "1e-6");
    let (down, _) = flight(&fig5, "-1e-6");
    assert!(up < 10.0 && why == "off-beam", "{up} s, {why}");
    assert!((up - down).abs() < 1e-9, "mirror y → −y: {up} vs {down}");
    let (isotropic, _) = flight(s(&iso), "1e-6");
    assert_eq!(isotropic, 20.0);
}
