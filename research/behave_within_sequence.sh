#!/usr/bin/env bash
# The real-data check: train on the first 70% of the BEHAVE sample's frames, test on the last 30%
# (same person and object, so an optimistic check). Writes out/results/within_*.json.
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)"
cd "$REPO_ROOT"
BIN=.venv/bin
BAGS=out/results/behave_bags
[[ -d $BAGS ]] || $BIN/coopdiff-convert-behave ../shared/behave_sample $BAGS
VARIANTS=${VARIANTS:-"baseline coopdiff"}
for v in $VARIANTS; do
  steps="2500 0 0"; [[ $v == coopdiff || $v == *_aligned ]] && steps="1500 500 500"
  [[ -f runs/behave70/$v/model.safetensors ]] || \
    $BIN/coopdiff-train $BAGS --all-sequences --frames 0 0.7 --out runs/behave70/$v --variant $v --steps $steps \
      --threads 1 > /dev/null 2>&1 &
done
wait
methods=(zero_velocity constant_velocity)
for v in $VARIANTS; do methods+=("$v=runs/behave70/$v/model.safetensors"); done
for seed in ${SEEDS:-0 1 2}; do
  $BIN/coopdiff-evaluate $BAGS --split all --frames 0.7 1 --methods "${methods[@]}" --sampling-steps 10 --seed $seed \
    --anchor "${ANCHOR:-on}" \
    --json out/results/within_seed$seed.json --title "BEHAVE sample, last 30% (trained on the first 70%)" > /dev/null
done
echo "wrote out/results/within_seed*.json"
