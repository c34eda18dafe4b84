#!/usr/bin/env bash
# Score trained variants (runs/seed0/<variant>/model.safetensors) and the
# non-learned baselines on the synthetic test split (seed 1) and, cross-domain,
# on the real BEHAVE sample; three sampling seeds per learned method. One JSON
# per (split, method, seed) under out/results/; scripts/results_table.py
# turns them into the tables of docs/results.md.
#   bash scripts/evaluate_models.sh                  # every trained variant
#   VARIANTS="coopdiff baseline" bash scripts/evaluate_models.sh
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)"
cd "$REPO_ROOT"
BIN=.venv/bin
TEST=out/synth/test
[[ -d $TEST ]] || $BIN/coopdiff-synth $TEST --sequences 40 --seed 1
BEHAVE=out/results/behave_bags
[[ -d $BEHAVE ]] || $BIN/coopdiff-convert-behave ../shared/behave_sample $BEHAVE
VARIANTS=${VARIANTS:-"baseline dcp cont ccc coopdiff human_aligned object_aligned"}
SEEDS=${SEEDS:-"0 1 2"}
mkdir -p out/results
evaluate() {  # split method-spec name seed
  local split=$1 spec=$2 name=$3 seed=$4 bags=$TEST extra=()
  [[ $split == behave ]] && bags=$BEHAVE && extra=(--split all)
  local out=out/results/${split}_${name}_seed$seed.json
  [[ -f $out ]] && return 0
  $BIN/coopdiff-evaluate $bags "${extra[@]}" --methods "$spec" --seed "$seed" --json "$out" > /dev/null
}
for split in synth behave; do
  for b in zero_velocity constant_velocity; do evaluate $split $b $b 0; done
  for v in $VARIANTS; do
    [[ -f runs/seed0/$v/model.safetensors ]] || continue
    for seed in $SEEDS; do evaluate $split "$v=runs/seed0/$v/model.safetensors" $v "$seed"; done
  done
done
echo "wrote out/results/"
