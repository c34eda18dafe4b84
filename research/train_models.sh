#!/usr/bin/env bash
# Train CoopDiff and every ablation on the synthetic train split, as reported
# in research/results.md. CPU, two runs at a time, one thread each. Every variant
# gets the same step budget; CoopDiff and the symmetric variants split it
# 60/20/20 over their three stages.
#   bash research/train_models.sh                       # 5,000 steps each, runs/seed0/
#   VARIANTS="coopdiff" SEED=1 bash research/train_models.sh
#   BUDGET=20000 RUNS=runs/long VARIANTS="coopdiff" bash research/train_models.sh   # step 1 of the shipped model (coopdiff_core/checkpoints/README.md)
#   MODEL_CONFIG='{"loss": {"consistency": 1.0}}' VARIANTS=coopdiff bash research/train_models.sh   # ModelConfig fields for every run
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)"
cd "$REPO_ROOT"
BIN=.venv/bin
DATA=out/synth/train
[[ -d $DATA ]] || $BIN/coopdiff-synth $DATA --sequences 200 --seed 0
VARIANTS=${VARIANTS:-"coopdiff baseline dcp cont ccc human_aligned object_aligned"}
SEED=${SEED:-0}
BUDGET=${BUDGET:-5000}
RUNS=${RUNS:-runs/seed$SEED}
MODEL_CONFIG=${MODEL_CONFIG:-'{}'}
run() {  # variant
  local v=$1 steps="$BUDGET 0 0"
  [[ $v == coopdiff || $v == *_aligned ]] && steps="$((BUDGET * 3 / 5)) $((BUDGET / 5)) $((BUDGET / 5))"
  $BIN/coopdiff-train $DATA --out $RUNS/$v --variant $v --steps $steps --seed $SEED --threads 1 \
      --model-config "$MODEL_CONFIG" > $RUNS/$v.log 2>&1
}
mkdir -p $RUNS
set -- $VARIANTS
while (( $# )); do
  run "$1" & a=$!
  if (( $# > 1 )); then run "$2" & b=$!; wait $b; shift; fi
  wait $a; shift
done
