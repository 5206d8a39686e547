//! Ingest throughput: marker observations per second through triangulation,
//! pose and segmentation (the whole core chain, one core), on a simulated
//! pulsed flight: two cameras, eight markers, 500 fps, 25 Hz pulses.
//! The `ingest_file` group adds the reader: the same observations from a
//! tidy CSV file, read flight by flight (`io::flights`) and ingested with
//! `ingest::Ingest`, as the main job and `fitcoupling ingest` do, beside the
//! whole-file read (`io::tidy_tracks::read_tidy`, then `ingest::ingest`).
//! Record the results in docs/performance.md ("Ingest").

// The tests' simulated flight (tests/it/support); the truth it returns
// beside the observations is read by the tests only.
#[allow(dead_code)]
#[path = "../tests/it/support/ingest_flight.rs"]
mod flight;

use std::io::Write;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use fitcoupling::ingest::{Ingest, IngestConfig, LaserSource, Tracks, ingest};
use fitcoupling::io::flights::read_tidy_flights;
use fitcoupling::io::tidy_tracks::{TrackOptions, read_tidy};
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

    // The same observations as a tidy CSV file (sorted by flight, as synth writes it).
    let dir = tempfile::tempdir().expect("a temporary folder");
    let path = dir.path().join("tracks.csv");
    let mut f = std::io::BufWriter::new(std::fs::File::create(&path).expect("tracks.csv"));
    writeln!(f, "flight,frame,t_s,camera,marker,u_px,v_px").expect("write");
    for o in &sim.tracks {
        writeln!(f, "{},{},{:?},{},{},{:?},{:?}", o.flight, o.frame, o.t_s, o.camera, o.marker, o.u_px, o.v_px)
            .expect("write");
    }
    drop(f);
    let opts = TrackOptions {
        markers: Some(sim.craft.markers_m.keys().cloned().collect()),
        n_cameras: Some(sim.rig.cameras.len()),
        ..Default::default()
    };
    let mut group = c.benchmark_group("ingest_file");
    group.throughput(Throughput::Elements(n_obs));
    group.sample_size(20);
    group.bench_function("csv_flight_by_flight", |b| {
        b.iter(|| {
            let flights = read_tidy_flights(black_box(&path), &opts).expect("readable");
            let mut ing = Ingest::new(Some(&sim.rig), &sim.craft, &log, &cfg).expect("valid");
            for t in flights {
                ing.add_flight(&t.expect("valid tracks")).expect("ingests");
            }
            ing.finish(&mut |_, _, _| {}).map(|o| o.pulses.len())
        })
    });
    group.bench_function("csv_whole_file", |b| {
        b.iter(|| {
            let t = read_tidy(black_box(&path), &opts).expect("readable");
            ingest(&t.tracks, Some(&sim.rig), &sim.craft, &log, &cfg).map(|o| o.pulses.len())
        })
    });
    group.finish();
}

criterion_group!(benches, bench_ingest);
criterion_main!(benches);
