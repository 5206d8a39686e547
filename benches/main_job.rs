//! The main job from a file, and the CSV reader alone, on synthetic hover
//! campaigns (`fitcoupling synth fixtures/truth_hover.json`, 0.3 px, seed 9)
//! of 30 and 300 flights (and 3,000 with `FITCOUPLING_BENCH_LARGE=1`: a
//! 450 MB CSV); throughput in marker observations.
//!
//! * `csv_reader`: the tidy CSV read flight by flight (`io::flights`), every
//!   flight's observations built, nothing ingested;
//! * `main_job`: `campaign::run` (ingest, fits, stability, headline, no
//!   file written) with the per-field estimator, and with the joint one
//!   (the default) at 30 flights only unless `FITCOUPLING_BENCH_LARGE` is set
//!   (≈ 34 s a run at 300 flights).
//!
//! Record the results in docs/performance.md ("The main job from a file").

use std::path::{Path, PathBuf};
use std::process::Command;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use fitcoupling::campaign::{self, CampaignInputs, CampaignOptions};
use fitcoupling::fit::coupling_fit::Estimator;
use fitcoupling::io::flights::read_tidy_flights;
use fitcoupling::io::tidy_tracks::TrackOptions;
use std::hint::black_box;

/// A synthetic campaign of `flights` flights in `dir`: its tracks.csv.
fn synth(dir: &Path, flights: u32) -> PathBuf {
    let out = dir.join(format!("s{flights}"));
    let truth = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/truth_hover.json");
    let status = Command::new(env!("CARGO_BIN_EXE_fitcoupling"))
        .arg("synth")
        .arg(&truth)
        .args(["--flights", &flights.to_string(), "--seed", "9", "--pixel-noise-px", "0.3", "--out-dir"])
        .arg(&out)
        .output()
        .expect("fitcoupling synth runs");
    assert!(status.status.success(), "synth: {}", String::from_utf8_lossy(&status.stderr));
    out.join("tracks.csv")
}

/// The number of observations in a tracks file (its rows).
fn n_observations(path: &Path) -> u64 {
    let text = std::fs::read_to_string(path).expect("tracks.csv");
    text.lines().count() as u64 - 1
}

fn bench_main_job(c: &mut Criterion) {
    let large = std::env::var_os("FITCOUPLING_BENCH_LARGE").is_some();
    let sizes: &[u32] = if large { &[30, 300, 3000] } else { &[30, 300] };
    let dir = tempfile::tempdir().expect("a temporary folder");
    let files: Vec<(u32, PathBuf, u64)> = sizes
        .iter()
        .map(|&n| {
            let p = synth(dir.path(), n);
            let obs = n_observations(&p);
            (n, p, obs)
        })
        .collect();

    let mut group = c.benchmark_group("csv_reader");
    group.sample_size(10);
    for (n, path, obs) in &files {
        group.throughput(Throughput::Elements(*obs));
        group.bench_with_input(BenchmarkId::new("flight_by_flight", n), path, |b, path| {
            b.iter(|| {
                let flights = read_tidy_flights(black_box(path), &TrackOptions::default()).expect("readable");
                flights.map(|t| t.expect("valid tracks").len()).sum::<usize>()
            })
        });
    }
    group.finish();

    let mut group = c.benchmark_group("main_job");
    group.sample_size(10);
    for (n, path, obs) in &files {
        group.throughput(Throughput::Elements(*obs));
        for (name, estimator) in [("per_field", Estimator::PerField), ("joint", Estimator::Joint)] {
            if estimator == Estimator::Joint && *n > 30 && !large {
                continue;
            }
            let mut options = CampaignOptions::default();
            options.fit.estimator = estimator;
            group.bench_with_input(BenchmarkId::new(name, n), path, |b, path| {
                b.iter(|| {
                    campaign::run(&CampaignInputs::beside(black_box(path)), &options)
                        .expect("the campaign runs")
                        .ingest
                        .pulses
                        .len()
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench_main_job);
criterion_main!(benches);
