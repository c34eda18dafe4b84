#!/usr/bin/env bash
# Re-run the shipped model's recipe (coopdiff_core/checkpoints/README.md) and
# the 28,000-step Baseline's with new training seeds, two jobs at a time, one
# thread each: does "CoopDiff beats the Baseline" survive a second training
# seed? Reading fixed in advance in research/results.md, "Checks written down
# before they were run".
#   bash research/replicate_shipped.sh            # seeds 2 (first 20,000 steps) and 3 (last 8,000)
#   SEED=4 FT_SEED=5 RUNS=runs/rep4 bash research/replicate_shipped.sh
#   VARIANTS=coopdiff MODEL_CONFIG='{"loss": {"contact": 1.0}}' RUNS=runs/cw1 SEED=0 FT_SEED=1 bash research/replicate_shipped.sh
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)"
cd "$REPO_ROOT"
BIN=.venv/bin
SEED=${SEED:-2}
FT_SEED=${FT_SEED:-3}
RUNS=${RUNS:-runs/rep$SEED}
VARIANTS=${VARIANTS:-"coopdiff baseline"}
MODEL_CONFIG=${MODEL_CONFIG:-'{}'}  # ModelConfig fields for every run (network fields must stay the same after 20,000 steps)
# the first 20,000 steps: train_models.sh's recipe (CoopDiff 12,000 + 4,000 + 4,000; Baseline 20,000)
BUDGET=20000 SEED=$SEED RUNS=$RUNS/20k VARIANTS="$VARIANTS" MODEL_CONFIG="$MODEL_CONFIG" bash research/train_models.sh
# the last 8,000: stage 3 again for CoopDiff, with the contacts weighted 0.25; the Baseline's one stage again
finetune() {  # variant
  local v=$1 stages="1" steps="8000 0 0" config=$MODEL_CONFIG
  if [[ $v == coopdiff ]]; then
    stages=3 steps="12000 4000 8000"
    config=$($BIN/python -c 'import json, sys; print(json.dumps({**json.loads(sys.argv[1]), "loss": {"contact": 0.25}}))' "$MODEL_CONFIG")
  fi
  $BIN/coopdiff-train out/synth/train --out "$RUNS/$v" --variant "$v" --init "$RUNS/20k/$v/model.safetensors" \
      --stages $stages --steps $steps --seed "$FT_SEED" --threads 1 --model-config "$config" > "$RUNS/$v.log" 2>&1
}
pids=()
for v in $VARIANTS; do finetune "$v" & pids+=($!); done
for p in "${pids[@]}"; do wait "$p"; done
for v in $VARIANTS; do echo "wrote $RUNS/$v/model.safetensors"; done
