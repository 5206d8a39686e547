#!/usr/bin/env bash
# Regenerates the committed fixtures and docs/figures (except the report
# screenshot) with the dev-profile binary, then lists every file that
# changed. A refactor that must not change behaviour leaves the list empty.
# Usage: bash scripts/same_outputs.sh [BASELINE_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --locked --quiet
f="${CARGO_TARGET_DIR:-target}/debug/fitcoupling"
# (relative, so that the command line in report.html is the same everywhere)
"$f" synth fixtures/truth_hover.json --flights 30 --seed 2 --pixel-noise-px 0.15 --out-dir fixtures/hover_a >/dev/null
"$f" synth fixtures/truth_beam_riding.json --flights 12 --seed 2 --launch-sigma-offset-m 0.003 --launch-sigma-tilt-rad 0.015 --out-dir fixtures/beam_riding >/dev/null
c=fixtures/paper_eq19.json
o=docs/figures
"$f" stability "$c" > "$o/table1.txt"
"$f" simulate "$c" --mode quasi --r0=0.001,0.0005,0,-0.001 --theta0=0,0.0087,0.0175,0.0087 \
    --duration 3 --out "$o/fig2_trajectories.csv" --plot "$o/fig2_trajectories.svg" >/dev/null
"$f" simulate "$c" --mode pulsed --r0=0.001,0.0005,0 --theta0=0,0.0087,0.0175 \
    --duration 3 --out "$o/fig2_pulsed.csv" --plot "$o/fig2_pulsed.svg" >/dev/null
"$f" alignment "$c" --out "$o/fig3_alignment.csv" --plot "$o/fig3_alignment.svg" > "$o/fig3_alignment.txt"
"$f" payload "$c" --mass-kg 0:0.3:61 --z-m 0.07 --diameter-m 0.02 --assume-rel-stderr 0.1 \
    --out "$o/fig4_payload.csv" --plot "$o/fig4_payload.svg" > "$o/fig4_payload.txt"
"$f" stability "$o/beam_riding_coeffs.json" > "$o/fig5_stability.txt"
"$f" simulate "$o/beam_riding_coeffs.json" --mode quasi-nonlinear --r0=0.001,0.002,0 --theta0=0,0.0087,0.0175 \
    --duration 30 --dt-s 0.01 --out "$o/fig5_beam_riding.csv" --plot "$o/fig5_beam_riding.svg" >/dev/null
"$f" map "$c" --model pulsed --r0=-0.002:0.002:201 --theta0=-0.02:0.02:201 --power-W 5000 --energy-J 100 \
    --duration-s 5 --quiet --out "$o/fig6_map.parquet" --plot "$o/fig6_map.png" > "$o/fig6_map.txt"
"$f" spin "$c" --out "$o/spin.csv" --plot "$o/spin.svg" > "$o/spin.txt"
"$f" beam "$c" --out "$o/beam.csv" --plot "$o/beam.svg" > "$o/beam.txt"
"$f" array "$c" --out "$o/fig7_array.csv" --plot "$o/fig7_array.svg" --coeffs-out "$o/fig7_array_coeffs.json" \
    > "$o/fig7_array.txt"
"$f" spin "$o/fig7_array_coeffs.json" --out "$o/fig7_array_spin.csv" --plot "$o/fig7_array_spin.svg" \
    > "$o/fig7_array_spin.txt"
"$f" array fixtures/truth_beam_riding.json --out "$o/fig7_array_truth.csv" --plot "$o/fig7_array_truth.svg" \
    > "$o/fig7_array_truth.txt"
# The main job on both fixtures. With a folder argument, its outputs are
# compared with (or, the first time, saved to) that folder: run it once on
# the base commit, then on the change.
base="${1:-}"
status=0
for fx in hover_a beam_riding; do
    out="/tmp/fitcoupling-same-outputs/$fx"
    rm -rf "$out"
    "$f" "fixtures/$fx/tracks.csv" --out-dir "$out" >/dev/null 2>&1
    if [ -n "$base" ]; then
        if [ -d "$base/$fx" ]; then
            diff -r -q "$base/$fx" "$out" || status=1
        else
            mkdir -p "$base" && cp -r "$out" "$base/$fx"
            echo "saved the main job's outputs on $fx to $base/$fx"
        fi
    fi
done
changed=$(git status --porcelain -- fixtures docs/figures)
if [ -n "$changed" ]; then
    echo "changed:"; echo "$changed"; status=1
fi
[ "$status" = 0 ] && echo "fixtures, docs/figures and the main job's outputs unchanged"
exit "$status"
