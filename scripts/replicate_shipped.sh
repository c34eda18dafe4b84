#!/usr/bin/env bash
# Re-run the shipped model's recipe (coopdiff_core/checkpoints/README.md) and
# the 28,000-step Baseline's with new training seeds, two jobs at a time, one
# thread each: does "CoopDiff beats the Baseline" survive a second training
# seed? Reading fixed in advance in docs/results.md, "Checks written down
# before they were run".
#   bash scripts/replicate_shipped.sh            # seeds 2 (first 20,000 steps) and 3 (last 8,000)
#   SEED=4 FT_SEED=5 RUNS=runs/rep4 bash scripts/replicate_shipped.sh
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)"
cd "$REPO_ROOT"
BIN=.venv/bin
SEED=${SEED:-2}
FT_SEED=${FT_SEED:-3}
RUNS=${RUNS:-runs/rep$SEED}
# the first 20,000 steps: train_models.sh's recipe (CoopDiff 12,000 + 4,000 + 4,000; Baseline 20,000)
BUDGET=20000 SEED=$SEED RUNS=$RUNS/20k VARIANTS="coopdiff baseline" bash scripts/train_models.sh
# the last 8,000: stage 3 again for CoopDiff, with the contacts weighted 0.25; the Baseline's one stage again
$BIN/coopdiff-train out/synth/train --out "$RUNS/coopdiff" --variant coopdiff --init "$RUNS/20k/coopdiff/model.safetensors" \
    --stages 3 --steps 12000 4000 8000 --seed "$FT_SEED" --threads 1 --model-config '{"contact_weight": 0.25}' \
    > "$RUNS/coopdiff.log" 2>&1 & a=$!
$BIN/coopdiff-train out/synth/train --out "$RUNS/baseline" --variant baseline --init "$RUNS/20k/baseline/model.safetensors" \
    --stages 1 --steps 8000 0 0 --seed "$FT_SEED" --threads 1 > "$RUNS/baseline.log" 2>&1 & b=$!
wait $a; wait $b
echo "wrote $RUNS/{coopdiff,baseline}/model.safetensors"
