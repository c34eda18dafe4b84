#!/usr/bin/env bash
# The real-data work, end to end: convert ../shared/realdata and the BEHAVE sample into bags, train the
# candidates, score them on the real validation split (to choose) and on the test split and the BEHAVE
# sample (to report). Each step is skipped when its output exists. docs/results.md quotes these runs.
#   bash experiments/real_data.sh convert    # out/real/bags/{OMOMO,BallPlay-M,ParaHome}, out/real/behave
#   bash experiments/real_data.sh train      # runs/real/<candidate>, runs/real/scratch/<variant> (one thread each)
#   bash experiments/real_data.sh validate   # out/real/val/<candidate>_step<N>_seed<S>.json
#   bash experiments/real_data.sh test       # out/real/{test,behave}/<method>_k{1,8}_seed<S>.json
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
BIN=.venv/bin
RD=../shared/realdata
BAGS=out/real/bags
REAL="$BAGS/OMOMO $BAGS/BallPlay-M $BAGS/ParaHome"
SHIP=coopdiff_core/checkpoints/coopdiff_cpu.safetensors
SEEDS=${SEEDS:-"0 1 2"}

convert() {
  [[ -d $BAGS/OMOMO ]] || $BIN/coopdiff-convert-interact $RD/interact/OMOMO $BAGS/OMOMO
  [[ -d $BAGS/BallPlay-M ]] || $BIN/coopdiff-convert-skillmimic $RD/skillmimic/BallPlay-M $BAGS/BallPlay-M
  # the ParaHome clips whose object mesh is published; pour_kettlecup repeats pour_kettle_2's frames
  [[ -d $BAGS/ParaHome ]] || $BIN/coopdiff-convert-skillmimic \
    $RD/skillmimic/ParaHome/{place_kettle,place_pan,pour_kettle,pour_kettle_2} $BAGS/ParaHome
  [[ -d out/real/behave ]] || $BIN/coopdiff-convert-behave ../shared/behave_sample out/real/behave
}

train() {  # fine-tunings of the synthetic-trained model (stage 3, 8,000 steps), without and with synthetic data
  local common=(--variant coopdiff --init "$SHIP" --stages 3 --steps 12000 4000 8000 --seed 0 --threads 1
                --snapshot-every 2000 --model-config '{"contact_weight": 0.25}')
  [[ -f runs/real/ft_real/model.safetensors ]] || \
    $BIN/coopdiff-train $REAL --weights 1 1 0.1 --out runs/real/ft_real "${common[@]}" > runs/real/ft_real.log 2>&1 &
  [[ -f runs/real/ft_real_synth/model.safetensors ]] || \
    $BIN/coopdiff-train $REAL bags/synthetic/train --weights 1 1 0.1 0.7 --out runs/real/ft_real_synth \
      "${common[@]}" > runs/real/ft_real_synth.log 2>&1 &
  wait
  # then 3,000 more steps of the one with synthetic data, the object loss weighted twice, at half the learning rate
  [[ -f runs/real/ft_real_synth_obj/model.safetensors ]] || $BIN/coopdiff-train $REAL bags/synthetic/train \
    --weights 1 1 0.1 0.7 --out runs/real/ft_real_synth_obj --variant coopdiff \
    --init runs/real/ft_real_synth/model.safetensors --stages 3 --steps 12000 4000 3000 --seed 1 --lr 1.5e-4 \
    --threads 1 --snapshot-every 1000 --model-config '{"contact_weight": 0.25, "lambda_object": 2.0}' \
    > runs/real/ft_real_synth_obj.log 2>&1 &
  # the comparison at one budget from scratch on real data only: CoopDiff, the single-model Baseline and Dcp
  for v in coopdiff baseline dcp; do
    local steps="2500 0 0"; [[ $v == coopdiff ]] && steps="1500 500 500"
    [[ -f runs/real/scratch/$v/model.safetensors ]] || nice -n 10 $BIN/coopdiff-train $REAL --weights 1 1 0.1 \
      --out runs/real/scratch/$v --variant $v --steps $steps --seed 0 --threads 1 > runs/real/scratch_$v.log 2>&1 &
  done
  wait
}

evaluate() {  # split out name spec samples seed
  local split=$1 out=$2 spec=$3 samples=$4 seed=$5 bags=$REAL extra=()
  [[ $split == behave ]] && { bags=out/real/behave; split=all; }
  [[ -f $out ]] || $BIN/coopdiff-evaluate $bags --split "$split" --methods "$spec" --samples "$samples" \
    --seed "$seed" --json "$out" > /dev/null
}

validate() {  # every snapshot of the fine-tunings, one sampling seed; the finished runs, three
  mkdir -p out/real/val
  shopt -s nullglob
  for b in zero_velocity constant_velocity; do evaluate val out/real/val/$b.json $b 1 0; done
  for run in runs/real/ft_real runs/real/ft_real_synth runs/real/ft_real_synth_obj; do
    for ckpt in "$run"/model_stage3_step*.safetensors; do
      local tag; tag=$(basename "$run")_$(basename "$ckpt" .safetensors | sed 's/model_stage3_//')
      evaluate val "out/real/val/${tag}_seed0.json" "$tag=$ckpt" 1 0
    done
  done
  for run in runs/real/ft_real runs/real/ft_real_synth runs/real/ft_real_synth_obj runs/real/scratch/{coopdiff,baseline,dcp}; do
    local tag; tag=$(echo "${run#runs/real/}" | tr / _)
    for seed in $SEEDS; do evaluate val "out/real/val/${tag}_seed$seed.json" "$tag=$run/model.safetensors" 1 "$seed"; done
  done
}

test_() {  # the shipped model (K = 1 and best of 8) and the from-scratch comparison, on the test split and BEHAVE
  for split in test behave; do
    mkdir -p out/real/$split
    for b in zero_velocity constant_velocity; do evaluate $split out/real/$split/$b.json $b 1 0; done
    for seed in $SEEDS; do
      for k in 1 8; do evaluate $split "out/real/$split/embedded_k${k}_seed$seed.json" embedded $k "$seed"; done
      for v in coopdiff baseline dcp; do
        evaluate $split "out/real/$split/scratch_${v}_k1_seed$seed.json" "$v=runs/real/scratch/$v/model.safetensors" 1 "$seed"
      done
    done
  done
}

case "${1:-}" in
  convert) convert ;;
  train) mkdir -p runs/real; train ;;
  validate) validate ;;
  test) test_ ;;
  *) echo "usage: $0 convert|train|validate|test" >&2; exit 2 ;;
esac
