# fitcoupling recipes. `just --list` shows them.

# Run the main job on the shipped fixture.
demo:
    cargo run --locked --release -- stability fixtures/paper_eq19.json

# The test suite (what CI runs).
test:
    cargo test --locked --all-targets

# Benchmarks (criterion).
bench:
    cargo bench --locked

# Formatting and lint, as in CI.
lint:
    cargo fmt --all -- --check
    cargo clippy --locked --all-targets -- -D warnings

# Pulsed-simulator benchmark (flight_summary; see docs/performance.md).
bench-pulsed:
    cargo bench --locked --bench pulsed
