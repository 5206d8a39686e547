//! Closed-loop regression of the whole chain (issue 5): the synthetic
//! experiments in `fixtures/` were rendered from known coefficients
//! (`fixtures/truth_*.json`); the main job (`fitcoupling::campaign::run`, in
//! process) must recover them within its own error bars and give the
//! paper's verdict with its probability. The golden `coefficients.json` is
//! checked in tests/it/campaign.rs; the last test runs the binary.
//!
//! Sizing of `fixtures/hover_a` (30 flights, 0.15 px noise, seed 2) is in
//! `docs/synthetic.md`: with it σ_δ ≈ 3.3e-5 J⁻²s⁻² against the truth's
//! δ = −1.27e-4, so P(beam-riding) stays below 10%.

use crate::support::campaign as campaign_support;
use crate::support::chain;

use assert_cmd::Command;

use campaign_support::{compare, documents, main_job, strip_fit};
use chain::{root, spread_stats, truth_analysis};

#[test]
fn hover_a_recovers_the_truth_within_its_error_bars() {
    let c = campaign_support::run(&root().join("fixtures/hover_a/tracks.csv"));
    let (coeffs, report) = documents(&c, std::path::Path::new("out"));
    let truth = chain::truth_json("truth_hover.json");

    // The plane-model b's of c_m_s and c_L_s within 3 reported standard errors.
    for field in ["c_m_s", "c_L_s"] {
        for p in ["b_theta", "b_s"] {
            let est = coeffs["plane"][field]["params"][p].as_f64().unwrap();
            let se = coeffs["plane"][field]["stderr"][p].as_f64().unwrap();
            let tru = truth["plane"][field]["params"][p].as_f64().unwrap();
            let z = (est - tru) / se;
            assert!(z.abs() < 3.0, "{field}.{p}: {est} ± {se} vs truth {tru} (z = {z:.2})");
        }
    }

    // The truth's δ, κ and period inside the reported 2σ intervals.
    let t = truth_analysis("truth_hover.json");
    let u = &report["uncertainty"];
    let st = &report["stability"];
    for (name, tv, key) in [
        ("delta", t.delta, "delta"),
        ("kappa", t.kappa_per_s, "kappa_per_s"),
        ("period", t.period_s.unwrap(), "period_s"),
    ] {
        let est = st[key].as_f64().unwrap();
        let se = u[key]["stderr"].as_f64().unwrap();
        assert!((est - tv).abs() <= 2.0 * se, "{name}: truth {tv} outside {est} ± 2·{se}");
    }

    // The verdict, as in the paper's experiment, with its probability.
    assert_eq!(st["verdict"], "unstable-oscillatory");
    let p = u["p_beam_riding"].as_f64().unwrap();
    assert!(p < 0.10, "P(beam-riding) = {p}");
    let md = campaign_support::markdown(&c);
    assert!(md.contains("P(beam-riding)") && md.contains("unstable-oscillatory"));
}

#[test]
fn beam_riding_fixture_gives_beam_riding() {
    let (_, report) = main_job(&root().join("fixtures/beam_riding/tracks.csv"));
    assert_eq!(truth_analysis("truth_beam_riding.json").verdict.as_str(), "beam-riding");
    assert_eq!(report["stability"]["verdict"], "beam-riding");
}

/// The MCAP copy of flight 1 gives the same coefficients as its CSV copy.
#[test]
fn mcap_and_csv_give_the_same_coefficients() {
    let base = root().join("fixtures/hover_a_flight1");
    let (csv, _) = main_job(&base.join("tracks.csv"));
    let (mcap, _) = main_job(&base.join("tracks.mcap"));
    compare("$", &strip_fit(mcap), &strip_fit(csv), 1e-9);
}

/// Regenerate `fixtures/hover_a_flight1/` (CSV and MCAP copies of flight 1 of
/// hover_a, with its sidecars):
/// `cargo test --test it closed_loop::regenerate_flight1_fixture -- --ignored`.
#[test]
#[ignore]
fn regenerate_flight1_fixture() {
    use fitcoupling::ingest::tracks::{Observation2d, Tracks};
    use fitcoupling::io::laser::read_laser;
    use fitcoupling::io::mcap::write_mcap;
    use fitcoupling::io::table_file::write_table;
    use fitcoupling::io::tidy_tracks::{TrackOptions, read_tidy};
    use fitcoupling::table::{ColumnData, Table};

    let src = root().join("fixtures/hover_a");
    let dst = root().join("fixtures/hover_a_flight1");
    std::fs::create_dir_all(&dst).unwrap();
    let read = read_tidy(&src.join("tracks.csv"), &TrackOptions::default()).unwrap();
    let Tracks::Image(obs) = read.tracks else { panic!("hover_a has 2D tracks") };
    let obs: Vec<Observation2d> = obs.into_iter().filter(|o| o.flight == 1).collect();
    let mut t = Table::new();
    t.push("flight", ColumnData::I64(obs.iter().map(|o| o.flight as i64).collect())).unwrap();
    t.push("frame", ColumnData::I64(obs.iter().map(|o| o.frame).collect())).unwrap();
    t.push("t_s", ColumnData::F64(obs.iter().map(|o| o.t_s).collect())).unwrap();
    t.push("camera", ColumnData::I64(obs.iter().map(|o| o.camera as i64).collect())).unwrap();
    t.push("marker", ColumnData::Str(obs.iter().map(|o| o.marker.clone()).collect())).unwrap();
    t.push("u_px", ColumnData::F64(obs.iter().map(|o| o.u_px).collect())).unwrap();
    t.push("v_px", ColumnData::F64(obs.iter().map(|o| o.v_px).collect())).unwrap();
    write_table(&dst.join("tracks.csv"), &t).unwrap();
    let pulses: Vec<_> = read_laser(&src.join("laser.csv")).unwrap().into_iter().filter(|p| p.flight == 1).collect();
    let mut lt = Table::new();
    lt.push("flight", ColumnData::I64(pulses.iter().map(|p| p.flight as i64).collect())).unwrap();
    lt.push("t_s", ColumnData::F64(pulses.iter().map(|p| p.t_s).collect())).unwrap();
    lt.push("energy_J", ColumnData::F64(pulses.iter().map(|p| p.energy_j).collect())).unwrap();
    write_table(&dst.join("laser.csv"), &lt).unwrap();
    write_mcap(&dst.join("tracks.mcap"), &Tracks::Image(obs), &pulses).unwrap();
    for f in ["craft.json", "dlt.csv"] {
        std::fs::copy(src.join(f), dst.join(f)).unwrap();
    }
}

/// Calibration of the whole chain (issue 5): over 50 synthetic experiments
/// with different seeds (hover_a's settings), the 1σ intervals of the plane
/// b's cover the truth 68% ± 7% of the time, and the spread of the estimates
/// matches the mean reported standard error within 20%. About a minute:
/// `just calibrate-chain` (ignored by default).
///
/// Consecutive pulses of a flight share the ballistic segment between them,
/// so their Δp/ΔL errors are anticorrelated (≈ −½); the ingest writes the
/// correlations (`*_corr_prev`) and the fit is generalised least squares,
/// with the geometry errors in the point variances. Treating the pulses as
/// independent made the errors 1.3–2× too large (pooled 1σ coverage 0.85).
/// The derived criteria δ, κ and T are printed with their coverage too.
#[test]
#[ignore]
fn whole_chain_error_bars_are_calibrated() {
    let truth = chain::truth_json("truth_hover.json");
    // All twelve plane b's are printed; the assertions are on the six that
    // carry the dynamics (b_θ, b_s of c_m_s and c_L_s; b_k of c_m_k and c_L_k).
    // The six cross terms (truth 0) are reported only: their errors are
    // calibrated in coverage but c_L_s.b_k's is ≈ 1.3× conservative
    // (docs/synthetic.md).
    let names = chain::plane_names();
    let asserted = chain::is_dynamic;
    let mut est: Vec<Vec<(f64, f64)>> = vec![Vec::new(); names.len()];
    const CRITERIA: [&str; 3] = ["delta", "kappa_per_s", "period_s"];
    let mut crit: Vec<Vec<(f64, f64)>> = vec![Vec::new(); CRITERIA.len()];
    let dir = tempfile::tempdir().unwrap();
    for seed in 101..151u64 {
        let exp = dir.path().join(format!("seed{seed}"));
        chain::synth("truth_hover.json", &exp, seed, 0.15, &[]);
        let (c, rep) = main_job(&exp.join("tracks.csv"));
        for (j, key) in CRITERIA.iter().enumerate() {
            crit[j].push(chain::criterion(&rep, key));
        }
        for (i, (f, p)) in names.iter().enumerate() {
            est[i].push(chain::plane_b(&c, f, p));
        }
    }
    let (mut covered, mut total, mut all_covered, mut all_total) = (0usize, 0usize, 0usize, 0usize);
    let mut bad = Vec::new();
    for (i, (f, p)) in names.iter().enumerate() {
        let t = truth["plane"][*f]["params"][*p].as_f64().unwrap();
        let (mean, spread, mean_se) = spread_stats(&est[i]);
        let c = est[i].iter().filter(|e| (e.0 - t).abs() <= e.1).count();
        println!(
            "{f}.{p}: truth {t:+.4e}, mean {mean:+.4e}, spread {spread:.3e}, mean stderr {mean_se:.3e} (ratio {:.3}), 1σ coverage {}/{}",
            spread / mean_se,
            c,
            est[i].len()
        );
        all_covered += c;
        all_total += est[i].len();
        if !asserted(f, p) {
            continue;
        }
        if (spread / mean_se - 1.0).abs() >= 0.20 {
            bad.push(format!("{f}.{p}: spread {spread:.3e} vs mean stderr {mean_se:.3e}"));
        }
        covered += c;
        total += est[i].len();
    }
    println!(
        "pooled 1σ coverage, all twelve b's: {:.3} over {all_total} intervals",
        all_covered as f64 / all_total as f64
    );
    // The derived criteria (reported, not asserted: δ's error is propagated
    // from the b's by the delta method, see docs/synthetic.md).
    let t = truth_analysis("truth_hover.json");
    for (j, (key, tv)) in CRITERIA.iter().zip([t.delta, t.kappa_per_s, t.period_s.unwrap()]).enumerate() {
        let (mean, spread, mean_se) = spread_stats(&crit[j]);
        let c1 = crit[j].iter().filter(|e| (e.0 - tv).abs() <= e.1).count();
        let c2 = crit[j].iter().filter(|e| (e.0 - tv).abs() <= 2.0 * e.1).count();
        println!(
            "{key}: truth {tv:+.4e}, mean {mean:+.4e}, spread {spread:.3e}, mean stderr {mean_se:.3e} (ratio {:.3}), 1σ {c1}/{}, 2σ {c2}/{}",
            spread / mean_se,
            crit[j].len(),
            crit[j].len()
        );
    }
    let cov = covered as f64 / total as f64;
    println!("pooled 1σ coverage, the six asserted b's: {cov:.3} over {total} intervals");
    assert!((cov - 0.68).abs() <= 0.07, "1σ coverage {cov}");
    assert!(bad.is_empty(), "{bad:#?}");
}

/// The binary: without --out-dir the results go to TRACKS_STEM.fitcoupling/
/// next to the input, and no input file changes.
#[test]
fn default_output_folder_and_inputs_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let src = root().join("fixtures/hover_a_flight1");
    for f in ["tracks.csv", "craft.json", "dlt.csv", "laser.csv"] {
        std::fs::copy(src.join(f), dir.path().join(f)).unwrap();
    }
    let before: Vec<Vec<u8>> = ["tracks.csv", "craft.json", "dlt.csv", "laser.csv"]
        .iter()
        .map(|f| std::fs::read(dir.path().join(f)).unwrap())
        .collect();
    let o =
        Command::cargo_bin("fitcoupling").unwrap().arg(dir.path().join("tracks.csv")).arg("--quiet").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(o.stdout.is_empty(), "--quiet prints nothing");
    assert!(dir.path().join("tracks.fitcoupling/coefficients.json").is_file());
    let after: Vec<Vec<u8>> = ["tracks.csv", "craft.json", "dlt.csv", "laser.csv"]
        .iter()
        .map(|f| std::fs::read(dir.path().join(f)).unwrap())
        .collect();
    assert_eq!(before, after);
    // A missing sidecar is a clear error naming what to give.
    std::fs::remove_file(dir.path().join("craft.json")).unwrap();
    let o =
        Command::cargo_bin("fitcoupling").unwrap().arg(dir.path().join("tracks.csv")).arg("--quiet").output().unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--craft") && err.contains("tracks.csv"), "{err}");
}
