#!/usr/bin/env bash
# Re-run the shipped model's recipe (coopdiff_core/checkpoints/README.md) and
# the 28,000-step Baseline's with new training seeds, two jobs at a time, one
# thread each: does "CoopDiff beats the Baseline" survive a second training
# seed? Pre-registered reading in docs/results.md, "Second training seed".
#   bash scripts/replicate_shipped.sh            # seeds 2 (stages) and 3 (fine-tuning)
#   SEED=4 FT_SEED=5 RUNS=runs/rep4 bash scripts/replicate_shipped.sh
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)"
cd "$REPO_ROOT"
BIN=.venv/bin
DATA=out/synth/train
[[ -d $DATA ]] || $BIN/coopdiff-synth $DATA --sequences 200 --seed 0
SEED=${SEED:-2}
FT_SEED=${FT_SEED:-3}
RUNS=${RUNS:-runs/rep$SEED}
mkdir -p "$RUNS"
coopdiff() {
  $BIN/coopdiff-train $DATA --out "$RUNS/coopdiff_20k" --variant coopdiff --steps 12000 4000 4000 --seed "$SEED" --threads 1
  $BIN/coopdiff-train $DATA --out "$RUNS/coopdiff" --variant coopdiff --init "$RUNS/coopdiff_20k/model.safetensors" \
      --stages 3 --steps 12000 4000 8000 --seed "$FT_SEED" --threads 1 --model-config '{"contact_weight": 0.25}'
}
baseline() {
  $BIN/coopdiff-train $DATA --out "$RUNS/baseline_20k" --variant baseline --steps 20000 0 0 --seed "$SEED" --threads 1
  $BIN/coopdiff-train $DATA --out "$RUNS/baseline" --variant baseline --init "$RUNS/baseline_20k/model.safetensors" \
      --stages 1 --steps 8000 0 0 --seed "$FT_SEED" --threads 1
}
coopdiff > "$RUNS/coopdiff.log" 2>&1 & a=$!
baseline > "$RUNS/baseline.log" 2>&1 & b=$!
wait $a; wait $b
echo "wrote $RUNS/{coopdiff,baseline}/model.safetensors"
