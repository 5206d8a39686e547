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
