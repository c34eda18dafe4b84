#!/usr/bin/env bash
# Train the shipped model and every ablation on the synthetic train split, as
# reported in docs/results.md. CPU, two runs at a time, one thread each.
#   bash scripts/train_models.sh            # all variants
#   VARIANTS="coopdiff" bash scripts/train_models.sh
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)"
cd "$REPO_ROOT"
BIN=.venv/bin
DATA=out/synth/train
[[ -d $DATA ]] || $BIN/coopdiff-synth $DATA --sequences 200 --seed 0
VARIANTS=${VARIANTS:-"coopdiff baseline dcp cont ccc human_aligned object_aligned"}
SEED=${SEED:-0}
run() {  # variant: same total step budget (5000) for every variant
  local v=$1 steps="5000 0 0"
  [[ $v == coopdiff || $v == *_aligned ]] && steps="3000 1000 1000"
  $BIN/coopdiff-train $DATA --out runs/seed$SEED/$v --variant $v --steps $steps --seed $SEED --threads 1 \
    > runs/seed$SEED/$v.log 2>&1
}
mkdir -p runs/seed$SEED
set -- $VARIANTS
while (( $# )); do
  run "$1" & a=$!
  if (( $# > 1 )); then run "$2" & b=$!; wait $b; shift; fi
  wait $a; shift
done
if [[ -f runs/seed$SEED/coopdiff/model.safetensors && $SEED == 0 ]]; then
  cp runs/seed0/coopdiff/model.safetensors coopdiff_core/checkpoints/coopdiff_cpu.safetensors
fi
