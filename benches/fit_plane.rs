//! Benchmark: fit the four Eq. (18) plane fields (c_m_s, c_L_s, c_m_k, c_L_k)
//! of a 2,000-pulse table, from variable-projection start values to the
//! converged LM fit with covariance and the report (`fit_table`).
//!
//! The table is `tests/data/golden/bench_plane_2000.csv`, written by
//! `scripts/golden_lorentz.py`; `scripts/bench_scipy.py` times scipy's
//! `least_squares` on the same file. Reading the file is outside the timing.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};

use fitcoupling::fit::coupling_fit::{CouplingFitOptions, Selection, fit_field, fit_table};
use fitcoupling::fit::models::ModelKind;
use fitcoupling::io::pulse_file::read_pulses;

fn bench(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/golden/bench_plane_2000.csv");
    let table = read_pulses(&path).expect("benchmark table (run scripts/golden_lorentz.py)");
    let opts = CouplingFitOptions::default();
    let fitted = fit_table(&table, Selection::Model(ModelKind::Plane), &opts).expect("plane fit");
    assert_eq!(fitted.reports.len(), 4);
    assert!(fitted.reports.iter().all(|r| r.stats.termination.is_converged()));
    let mut g = c.benchmark_group("fit_plane");
    g.sample_size(30);
    g.bench_function("four_plane_fields_2000_pulses", |b| {
        b.iter(|| fit_table(black_box(&table), Selection::Model(ModelKind::Plane), &opts).map(|f| f.reports.len()))
    });
    g.bench_function("c_m_s_2000_pulses", |b| b.iter(|| fit_field(black_box(&table), "c_m_s", &opts).is_ok()));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
