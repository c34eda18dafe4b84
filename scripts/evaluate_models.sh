#!/usr/bin/env bash
# Score every trained variant (runs/seed0/*) and the baselines on the synthetic
# test split (seed 1) and, cross-domain, on the real BEHAVE sample; three
# sampling seeds each. Writes out/results/*.json for docs/results.md.
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)"
cd "$REPO_ROOT"
BIN=.venv/bin
TEST=out/synth/test
[[ -d $TEST ]] || $BIN/coopdiff-synth $TEST --sequences 40 --seed 1
BEHAVE=out/demo/behave
[[ -d $BEHAVE ]] || $BIN/coopdiff-convert-behave ../shared/behave_sample $BEHAVE
VARIANTS=${VARIANTS:-"baseline dcp cont ccc coopdiff human_aligned object_aligned"}
methods=()
for v in $VARIANTS; do
  [[ -f runs/seed0/$v/model.safetensors ]] && methods+=("$v=runs/seed0/$v/model.safetensors")
done
mkdir -p out/results
for seed in 0 1 2; do
  $BIN/coopdiff-evaluate $TEST --methods zero_velocity constant_velocity "${methods[@]}" --samples 1 \
    --seed $seed --json out/results/synth_seed$seed.json --title "synthetic test split, seed $seed" > /dev/null
  $BIN/coopdiff-evaluate $BEHAVE --split all --methods zero_velocity constant_velocity "${methods[@]}" \
    --samples 1 --seed $seed --json out/results/behave_seed$seed.json --title "BEHAVE sample (cross-domain), seed $seed" > /dev/null
done
$BIN/coopdiff-evaluate $TEST --methods constant_velocity "${methods[@]}" --samples 8 --seed 0 \
  --json out/results/synth_k8.json --title "synthetic test split, K = 8" > /dev/null
echo "wrote out/results/"
