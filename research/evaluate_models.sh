#!/usr/bin/env bash
# Score trained variants ($RUNS/<variant>/model.safetensors), CoopDiff
# with the interaction correction, and the non-learned baselines on the
# synthetic test split (seed 1) and, cross-domain, on the real BEHAVE sample;
# and 100-frame rollouts (rollout100_*); DDIM 10 steps, three sampling seeds
# per learned method. One JSON
# per (split, method, seed) under $RESULTS; research/results_table.py
# turns them into the tables of research/results.md.
#   bash research/evaluate_models.sh                  # every variant of the 5,000-step budget
#   VARIANTS="coopdiff baseline" bash research/evaluate_models.sh
#   RUNS=runs/long RESULTS=out/results_20k bash research/evaluate_models.sh   # the 20,000-step budget
#   ANCHOR=off ...                                   # without anchored in-painting (the earlier tables)
#   TEST=out/synth/test_fresh SYNTH_SPLIT=all SPLITS=synth ROLLOUT=off ...   # another synthetic draw (all its bags), no BEHAVE or rollouts
#   CORRECTION=off ...                               # without the correction rows
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)"
cd "$REPO_ROOT"
BIN=.venv/bin
TEST=${TEST:-out/synth/test}
if [[ ! -d $TEST ]]; then  # only the test split is made here; another draw must exist
  [[ $TEST == out/synth/test ]] || { echo "$TEST: no such folder" >&2; exit 2; }
  $BIN/coopdiff-synth $TEST --sequences 40 --seed 1
fi
SPLITS=${SPLITS:-"synth behave"}
SYNTH_SPLIT=${SYNTH_SPLIT:-test}  # coopdiff-evaluate --split: only seed-1 bags count as "test"
ROLLOUT=${ROLLOUT:-on}
CORRECTION=${CORRECTION:-on}  # also score CoopDiff with the interaction correction
RUNS=${RUNS:-runs/seed0}
RESULTS=${RESULTS:-out/results}
BEHAVE=out/results/behave_bags
[[ -d $BEHAVE ]] || $BIN/coopdiff-convert-behave ../shared/behave_sample $BEHAVE
VARIANTS=${VARIANTS:-"baseline dcp cont ccc coopdiff human_aligned object_aligned"}
SEEDS=${SEEDS:-"0 1 2"}
ANCHOR=${ANCHOR:-on}  # anchored in-painting of the object (coopdiff-evaluate --anchor); the tables before it: off
mkdir -p "$RESULTS"
evaluate() {  # split method-spec name seed [extra coopdiff-evaluate arguments]
  local split=$1 spec=$2 name=$3 seed=$4 bags=$TEST extra=("${@:5}")
  if [[ $split == behave ]]; then bags=$BEHAVE; extra+=(--split all); else extra+=(--split "$SYNTH_SPLIT"); fi
  local out=$RESULTS/${split}_${name}_seed$seed.json
  [[ -f $out ]] && return 0
  $BIN/coopdiff-evaluate $bags "${extra[@]}" --methods "$spec" --sampling-steps 10 --seed "$seed" --anchor "$ANCHOR" --json "$out" > /dev/null
}
for split in $SPLITS; do
  for b in zero_velocity constant_velocity; do evaluate $split $b $b 0; done
  for v in $VARIANTS; do
    [[ -f $RUNS/$v/model.safetensors ]] || continue
    for seed in $SEEDS; do evaluate $split "$v=$RUNS/$v/model.safetensors" $v "$seed"; done
  done
  if [[ $split == synth && $RUNS == runs/seed0 && -f runs/seed1/coopdiff/model.safetensors ]]; then  # training-seed spread
    for seed in $SEEDS; do  # trained by: SEED=1 VARIANTS=coopdiff bash research/train_models.sh
      evaluate $split "coopdiff (training seed 1)=runs/seed1/coopdiff/model.safetensors" coopdiff_trainseed1 "$seed"
    done
  fi
  if [[ $CORRECTION == on && -f $RUNS/coopdiff/model.safetensors ]]; then  # the interaction correction's row
    for seed in $SEEDS; do
      evaluate $split coopdiff=$RUNS/coopdiff/model.safetensors coopdiff_correction "$seed" --correction on
    done
  fi
done
# long horizon: 100-frame autoregressive rollouts on the synthetic test split
if [[ $ROLLOUT == on ]]; then
  evaluate rollout100 constant_velocity constant_velocity 0 --horizon 100
  if [[ -f $RUNS/coopdiff/model.safetensors ]]; then
    for seed in $SEEDS; do evaluate rollout100 coopdiff=$RUNS/coopdiff/model.safetensors coopdiff "$seed" --horizon 100; done
  fi
fi
echo "wrote $RESULTS/"
