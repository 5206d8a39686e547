# fitcoupling recipes. `just --list` shows them.

# Run the main job on the shipped fixture.
demo:
    cargo run --locked -- fixtures/hover_a/tracks.csv --out-dir out/hover_a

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
    cargo run --locked --quiet -- synth fixtures/truth_hover.json --flights 30 --seed 2 --pixel-noise-px 0.15 --out-dir fixtures/hover_a
    cargo run --locked --quiet -- synth fixtures/truth_beam_riding.json --flights 12 --seed 2 --launch-sigma-offset-m 0.003 --launch-sigma-tilt-rad 0.015 --out-dir fixtures/beam_riding
# Pulsed-simulator benchmark (flight_summary; see docs/performance.md).
bench-pulsed:
    cargo bench --locked --bench pulsed
# Paper figures (docs/paper-reproduction.md): every figure under docs/figures/
# is written by this recipe, never by hand.
figures:
    #!/usr/bin/env bash
    set -euo pipefail
    # FITCOUPLING_BIN=path/to/fitcoupling reuses an existing build.
    f="${FITCOUPLING_BIN:-}"
    if [ -z "$f" ]; then
        cargo build --locked --release
        f="${CARGO_TARGET_DIR:-target}/release/fitcoupling"
    fi
    c=fixtures/paper_eq19.json
    o=docs/figures
    mkdir -p "$o"
    "$f" stability "$c" > "$o/table1.txt"
    "$f" simulate "$c" --mode quasi --r0=0.001,0.0005,0,-0.001 --theta0=0,0.0087,0.0175,0.0087 \
        --duration 3 --out "$o/fig2_trajectories.csv" --plot "$o/fig2_trajectories.svg"
    "$f" simulate "$c" --mode pulsed --r0=0.001,0.0005,0 --theta0=0,0.0087,0.0175 \
        --duration 3 --low-thrust-time-s 0.1 --out "$o/fig2_pulsed.csv" --plot "$o/fig2_pulsed.svg"
    "$f" alignment "$c" --out "$o/fig3_alignment.csv" --plot "$o/fig3_alignment.svg" | tee "$o/fig3_alignment.txt"
    "$f" payload "$c" --mass-kg 0:0.3:61 --z-m 0.07 --diameter-m 0.02 --assume-rel-stderr 0.1 \
        --out "$o/fig4_payload.csv" --plot "$o/fig4_payload.svg" | tee "$o/fig4_payload.txt"
    "$f" stability "$o/beam_riding_coeffs.json" > "$o/fig5_stability.txt"
    "$f" simulate "$o/beam_riding_coeffs.json" --mode quasi-nonlinear --r0=0.001,0.002,0 --theta0=0,0.0087,0.0175 \
        --duration 30 --dt-s 0.01 --out "$o/fig5_beam_riding.csv" --plot "$o/fig5_beam_riding.svg"
    "$f" map "$c" --model pulsed --r0=-0.002:0.002:201 --theta0=-0.02:0.02:201 --power-W 5000 --energy-J 100 \
        --duration-s 5 --quiet --out "$o/fig6_map.parquet" --plot "$o/fig6_map.png" | tee "$o/fig6_map.txt"
    "$f" spin "$c" --out "$o/spin.csv" --plot "$o/spin.svg" | tee "$o/spin.txt"
    "$f" beam "$c" --out "$o/beam.csv" --plot "$o/beam.svg" | tee "$o/beam.txt"
    "$f" array "$c" --out "$o/fig7_array.csv" --plot "$o/fig7_array.svg" --coeffs-out "$o/fig7_array_coeffs.json" \
        | tee "$o/fig7_array.txt"
    "$f" spin "$o/fig7_array_coeffs.json" --out "$o/fig7_array_spin.csv" --plot "$o/fig7_array_spin.svg" \
        | tee "$o/fig7_array_spin.txt"
    "$f" array fixtures/truth_beam_riding.json --out "$o/fig7_array_truth.csv" --plot "$o/fig7_array_truth.svg" \
        | tee "$o/fig7_array_truth.txt"
    # The README's report screenshot (hover_a's report.html in headless Chromium).
    FITCOUPLING_BIN="$f" bash scripts/report_check.sh "" "$o/report_screenshot.png"

# The real-browser check of hover_a's report.html, as in CI (issue 12): headless
# Chromium (Debian's, installed with apt-get if missing), no console message,
# not blank. The screenshot lands in target/report_check/report.png.
report-check:
    bash scripts/report_check.sh
# Calibration of the whole chain over 50 synthetic experiments (about a minute; not in CI).
calibrate-chain:
    cargo test --locked --test it closed_loop::whole_chain_error_bars_are_calibrated -- --ignored --nocapture
# Issue 11 acceptance: lab tilts 0/1/3/10 mrad at 0.15 and 0.3 px, 50 seeds each, and the 5 mrad / 2 mm beam via lab.json (several minutes; not in CI).
# FITCOUPLING_BIN=path runs a private copy of the binary.
lab-frame:
    cargo test --locked --test it lab_frame::lab_frame_acceptance -- --ignored --nocapture
# Issue 14's calibration matrix: noise 0.15/0.3/0.6/1.0 px x scatter 0/2% x hover/paper regimes,
# FITCOUPLING_SEEDS (default 100) seeds each; a markdown table (about 15 min on 2 cores; not in CI).
# FITCOUPLING_BIN=path runs a private copy of the binary.
calibrate-matrix:
    cargo test --locked --test it error_model::calibration_matrix -- --ignored --nocapture
