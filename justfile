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

# Regenerate the synthetic fixtures fixtures/hover_a and fixtures/beam_riding (docs/synthetic.md).
fixtures:
    cargo run --locked --quiet -- synth fixtures/truth_hover.json --flights 30 --seed 1 --out-dir fixtures/hover_a
    cargo run --locked --quiet -- synth fixtures/truth_beam_riding.json --flights 12 --seed 2 --launch-sigma-offset-m 0.003 --launch-sigma-tilt-rad 0.015 --out-dir fixtures/beam_riding
