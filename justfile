# fitcoupling recipes. `just --list` shows them.

# Run the main job on the shipped fixture.
demo:
    cargo run --locked -- stability fixtures/paper_eq19.json

# The test suite (what CI runs).
test:
    cargo test --locked

# Benchmarks (criterion).
bench:
    cargo bench --locked

# Formatting and lint, as in CI.
lint:
    cargo fmt --all -- --check
    cargo clippy --locked --all-targets -- -D warnings

# Regenerate the scipy golden values and the benchmark table (pip-installs numpy+scipy under /tmp).
golden:
    python3 scripts/golden_lorentz.py

# The fit benchmark beside scipy's least_squares on the same table (docs/performance.md).
bench-fit:
    cargo bench --locked --bench fit_plane
    python3 scripts/bench_scipy.py
# Fuzz the tidy CSV and MCAP readers, 60 s each (needs cargo-fuzz; not in CI).
# Only a stable toolchain exists here: RUSTC_BOOTSTRAP=1 lets cargo-fuzz use
# the nightly-only sanitizer flags.
fuzz:
    RUSTC_BOOTSTRAP=1 cargo fuzz run tidy_csv -- -max_total_time=60
    RUSTC_BOOTSTRAP=1 cargo fuzz run mcap_reader -- -max_total_time=60
# Regenerate the synthetic fixtures fixtures/hover_a and fixtures/beam_riding (docs/synthetic.md).
fixtures:
    cargo run --locked --quiet -- synth fixtures/truth_hover.json --flights 30 --seed 1 --out-dir fixtures/hover_a
    cargo run --locked --quiet -- synth fixtures/truth_beam_riding.json --flights 12 --seed 2 --launch-sigma-offset-m 0.003 --launch-sigma-tilt-rad 0.015 --out-dir fixtures/beam_riding
# Pulsed-simulator benchmark (flight_summary; see docs/performance.md).
bench-pulsed:
    cargo bench --locked --bench pulsed
