//! Launch-map speed (issue: 1000×1000 cells, 5 s at 50 Hz = 250 pulses per
//! launch, target < 10 s on the 2-core CI machine, ≈ 25 M pulse
//! evaluations/s). A full 1000×1000 map is too long to repeat here, so the
//! bench runs smaller grids with the same per-cell work and reports pulse
//! evaluations per second (criterion's throughput); docs/performance.md
//! extrapolates to 1000×1000.
//!
//! The beam radius is set wide so that every launch flies all 250 pulses.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};

use fitcoupling::io::json::read_coefficients;
use fitcoupling::sim::studies::StudySetup;
use fitcoupling::sim::studies::map::{Axis, Grid, Shard, SweepOptions, sweep_chunks};
use fitcoupling::sim::studies::pulsed::{PulsedMap, PulsedMapOptions};

fn bench_map(c: &mut Criterion) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/paper_eq19.json");
    let file = read_coefficients(&path).expect("fixture");
    let setup = StudySetup::from_file(&file).expect("fixture setup");
    let opts = PulsedMapOptions { beam_radius_m: 10.0, ..PulsedMapOptions::fig6() };
    let pm = PulsedMap::new(&setup, &opts).expect("pulsed map");
    let mut g = c.benchmark_group("map");
    g.sample_size(10);
    for n in [100usize, 200] {
        let grid = Grid {
            r0_m: Axis::new(-0.002, 0.002, n).expect("axis"),
            theta0_rad: Axis::new(-0.02, 0.02, n).expect("axis"),
        };
        let pulses = (n * n) as u64 * 250;
        g.throughput(Throughput::Elements(pulses));
        g.bench_function(format!("pulsed_{n}x{n}_250_pulses"), |b| {
            b.iter(|| {
                let opts = SweepOptions { seed: 1, threads: None, shard: Shard::ALL };
                let rows = sweep_chunks(&grid, &opts, &|_| {}, 64, |cells| pm.cells(cells)).expect("sweep");
                assert!(rows.iter().all(|r| r.result.pulses == 250));
                rows.len()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench_map);
criterion_main!(benches);
