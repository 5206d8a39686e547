//! Ingest throughput: marker observations per second through triangulation,
//! pose and segmentation (the whole core chain, one core), on a simulated
//! pulsed flight: two cameras, eight markers, 500 fps, 25 Hz pulses.
//! Record the result in docs/performance.md ("Ingest").

#[path = "../tests/support/ingest_flight.rs"]
mod flight;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use fitcoupling::ingest::{IngestConfig, LaserSource, Tracks, ingest};
use std::hint::black_box;

fn bench_ingest(c: &mut Criterion) {
    let sim =
        flight::simulate(&flight::SimOptions { flights: 4, pulses_per_flight: 25, seed: 1, ..Default::default() });
    let tracks = Tracks::Image(sim.tracks.clone());
    let n_obs = sim.tracks.len() as u64;
    let cfg = IngestConfig::default();
    let mut group = c.benchmark_group("ingest");
    group.throughput(Throughput::Elements(n_obs));
    group.sample_size(20);
    let log = LaserSource::Log(sim.log.clone());
    group.bench_function("laser_log", |b| {
        b.iter(|| ingest(black_box(&tracks), Some(&sim.rig), &sim.craft, &log, &cfg).map(|o| o.pulses.len()))
    });
    let rep = LaserSource::RepRate { rep_rate_hz: 25.0, energy_j: 110.0 };
    group.bench_function("rep_rate_phase_search", |b| {
        b.iter(|| ingest(black_box(&tracks), Some(&sim.rig), &sim.craft, &rep, &cfg).map(|o| o.pulses.len()))
    });
    group.finish();
}

criterion_group!(benches, bench_ingest);
criterion_main!(benches);
