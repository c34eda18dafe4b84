#!/usr/bin/env bash
# The real-data work, end to end: convert ../shared/realdata and the BEHAVE sample into bags, train the
# candidates, score them on the real validation split (to choose) and on the test split and the BEHAVE
# sample (to report). Each step is skipped when its output exists. research/results.md quotes these runs.
#   bash research/real_data.sh convert    # out/real/bags/{OMOMO,BallPlay-M,ParaHome}, out/real/behave
#   bash research/real_data.sh train      # runs/real/<candidate>, runs/real/scratch/<variant> (one thread each)
#   bash research/real_data.sh validate   # out/real/val/<candidate>_step<N>_k1_seed<S>.json
#   bash research/real_data.sh test       # out/real/{test,behave_eval}/<method>_k{1,8}_seed<S>.json
#   bash research/real_data.sh trust      # the fallback's settings on validation, then guarded on test and BEHAVE
#   bash research/real_data.sh prior      # the body prior's fine-tune of the model before it, its validation
#   bash research/real_data.sh noise      # the prior refitted and fine-tuned under tracker noise, its validation
#   bash research/real_data.sh rotation   # a rotation prior added to that model and fine-tuned, its validation
#   bash research/real_data.sh steps      # the body prior refitted on the history's steps alone, fine-tuned, its
#                                            # validation and the skeleton benchmark's recordings (cross-capture)
# (`test` expects the chosen checkpoint embedded, and the one shipped before it at out/real/old_embedded.safetensors:
#  git show e3f246a:coopdiff_core/checkpoints/coopdiff_cpu.safetensors > out/real/old_embedded.safetensors)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
BIN=.venv/bin
RD=../shared/realdata
BAGS=out/real/bags
REAL="$BAGS/OMOMO $BAGS/BallPlay-M $BAGS/ParaHome $BAGS/ParaHome-InterAct"
SHIP=coopdiff_core/checkpoints/coopdiff_cpu.safetensors

convert() {
  [[ -d $BAGS/OMOMO ]] || $BIN/coopdiff-convert-interact $RD/interact/OMOMO $BAGS/OMOMO
  [[ -d $BAGS/BallPlay-M ]] || $BIN/coopdiff-convert-skillmimic $RD/skillmimic/BallPlay-M $BAGS/BallPlay-M
  # the ParaHome clips whose object mesh is published; pour_kettlecup repeats pour_kettle_2's frames
  [[ -d $BAGS/ParaHome ]] || $BIN/coopdiff-convert-skillmimic --objects $RD/skillmimic/objects \
    $RD/skillmimic/ParaHome/{place_kettle,place_pan,pour_kettle,pour_kettle_2} $BAGS/ParaHome
  [[ -d $BAGS/ParaHome-InterAct ]] || $BIN/coopdiff-convert-interact $RD/interact/ParaHome $BAGS/ParaHome-InterAct \
    --objects $RD/interact/objects
  [[ -d out/real/behave ]] || $BIN/coopdiff-convert-behave ../shared/behave_sample out/real/behave
}

train() {  # fine-tunings of the synthetic-trained model (stage 3, 8,000 steps), without and with synthetic data
  local common=(--variant coopdiff --init "$SHIP" --stages 3 --steps 12000 4000 8000 --seed 0 --threads 1
                --snapshot-every 2000 --model-config '{"loss": {"contact": 0.25}}')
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
    --threads 1 --snapshot-every 1000 --model-config '{"loss": {"contact": 0.25, "object": 2.0}}' \
    > runs/real/ft_real_synth_obj.log 2>&1 &
  # the comparison at one budget from scratch on real data only: CoopDiff, the single-model Baseline and Dcp
  for v in coopdiff baseline dcp; do
    local steps="2500 0 0"; [[ $v == coopdiff ]] && steps="1500 500 500"
    [[ -f runs/real/scratch/$v/model.safetensors ]] || nice -n 10 $BIN/coopdiff-train $REAL --weights 1 1 0.1 \
      --out runs/real/scratch/$v --variant $v --steps $steps --seed 0 --threads 1 > runs/real/scratch_$v.log 2>&1 &
  done
  wait
}

EVAL=".venv/bin/python research/real_eval.py"  # coopdiff-evaluate's code, the bags read once per split
SCRATCH="scratch_coopdiff=runs/real/scratch/coopdiff/model.safetensors
  scratch_baseline=runs/real/scratch/baseline/model.safetensors scratch_dcp=runs/real/scratch/dcp/model.safetensors"

validate() {  # every snapshot with sampling seed 0; the last snapshot of each run with seeds 0-2
  local snaps=() finals=()
  for run in ft_real ft_real_synth; do
    for s in 2000 4000 6000; do snaps+=("${run}_step$s=runs/real/$run/model_stage3_step$s.safetensors"); done
    finals+=("${run}_step8000=runs/real/$run/model.safetensors")
  done
  for s in 1000 2000; do snaps+=("ft_real_synth_obj_step$s=runs/real/ft_real_synth_obj/model_stage3_step$s.safetensors"); done
  finals+=("ft_real_synth_obj_step3000=runs/real/ft_real_synth_obj/model.safetensors")
  $EVAL zero_velocity constant_velocity "${snaps[@]}" --split val --out out/real/val --seeds 0
  $EVAL "${finals[@]}" $SCRATCH --split val --out out/real/val --seeds 0 1 2
}

test_() {  # the shipped model (K = 1 and best of 8), the model shipped before, and the from-scratch comparison
  $EVAL zero_velocity constant_velocity embedded --split test --out out/real/test_central --num-samples 1 8
  $EVAL zero_velocity constant_velocity embedded --split behave --out out/real/behave_central --num-samples 1 8
  $EVAL zero_velocity constant_velocity embedded --split behave --input positions \
    --out out/real/behave_positions_central --num-samples 1 8
  # the model shipped before and the from-scratch comparison, K = 1 (sample 0 central: one seed)
  $EVAL constant_velocity old=out/real/old_embedded.safetensors --split behave --out out/real/behave_old_central
  $EVAL constant_velocity $SCRATCH --split test --out out/real/test_scratch_central
  $EVAL constant_velocity $SCRATCH --split behave --out out/real/behave_scratch_central
}

trust() {  # choose the fallback's settings on validation (results.md, "Trust"), then report guarded on test and BEHAVE
  local out=out/real/guarded_central grid=(--margins 0.1 --holds 0.5 1 2 --min-scored 10 30 60 --windows 10)
  mkdir -p $out
  # with the shipped model and with the one shipped before (no better than constant velocity on validation)
  .venv/bin/python research/fallback_sweep.py $REAL --split val "${grid[@]}" > $out/sweep_val_minscored.txt
  .venv/bin/python research/fallback_sweep.py $REAL --split val "${grid[@]}" \
    --checkpoint out/real/old_embedded.safetensors > $out/sweep_val_old_minscored.txt
  $BIN/coopdiff-evaluate $REAL --split test --methods constant_velocity embedded guarded --json $out/test_chosen.json
  $BIN/coopdiff-evaluate out/real/behave --split all --methods constant_velocity embedded guarded \
    --json $out/behave_chosen.json
}

prior() {  # the model shipped 2026-12-20: a body prior added to the one before it, then 8,000 steps of stage 3
  local before=out/real/before_prior.safetensors
  [[ -f $before ]] || git show 917cdcc:coopdiff_core/checkpoints/coopdiff_cpu.safetensors > $before
  [[ -f runs/real/ft_prior/model.safetensors ]] || $BIN/coopdiff-train $REAL bags/synthetic/train \
    --weights 1 1 0.1 0.7 --init $before --stages 3 --steps 12000 4000 8000 --lr 1.5e-4 --seed 3 --threads 1 \
    --snapshot-every 2000 --out runs/real/ft_prior \
    --model-config '{"loss": {"contact": 0.25, "object": 2.0}, "body_prior": true}' > runs/real/ft_prior.log 2>&1
  local snaps=(before=$before ft_prior_step8000=runs/real/ft_prior/model.safetensors)
  for s in 2000 4000 6000; do snaps+=("ft_prior_step$s=runs/real/ft_prior/model_stage3_step$s.safetensors"); done
  $EVAL constant_velocity "${snaps[@]}" --split val --out out/real/val_prior
}

noise() {  # the model shipped on 2026-12-21: the body prior refitted under tracker noise, then 6,000 steps of
  # stage 3 conditioned on noisy histories (TrainConfig.tracker_noise_m); validated clean and from noisy positions
  local before=out/real/before_noise.safetensors refit=out/real/noise_refit.safetensors
  [[ -f $before ]] || git show c77ccc1:coopdiff_core/checkpoints/coopdiff_cpu.safetensors > $before
  [[ -f $refit ]] || .venv/bin/python research/refit_body_prior.py $before $refit $REAL bags/synthetic/train \
    --weights 1 1 0.1 0.7
  [[ -f runs/real/ft_noise/model.safetensors ]] || $BIN/coopdiff-train $REAL bags/synthetic/train \
    --weights 1 1 0.1 0.7 --init $refit --stages 3 --steps 12000 4000 6000 --lr 1.5e-4 --seed 5 --threads 1 \
    --snapshot-every 2000 --out runs/real/ft_noise \
    --model-config '{"loss": {"contact": 0.25, "object": 2.0}, "body_prior": true}' > runs/real/ft_noise.log 2>&1
  local snaps=(before=$before refit=$refit ft_noise_step6000=runs/real/ft_noise/model.safetensors)
  for s in 2000 4000; do snaps+=("ft_noise_step$s=runs/real/ft_noise/model_stage3_step$s.safetensors"); done
  $EVAL constant_velocity "${snaps[@]}" --split val --out out/real/val_noise
  $EVAL constant_velocity "${snaps[@]}" --split val --input positions --noise 0.01 --missing 0.1 \
    --out out/real/val_noise_tracked
}

rotation() {  # the model shipped 2026-12-21 (evening) to 2026-12-23: a rotation prior (the object head's rotation added to
  # constant velocity's, ModelConfig.rotation_prior) added to the tracker-noise model, its rotation rows zeroed,
  # then 6,000 steps of stage 3 as `noise`; validated clean and from noisy positions
  local before=out/real/before_rotation.safetensors
  [[ -f $before ]] || git show 073162b:coopdiff_core/checkpoints/coopdiff_cpu.safetensors > $before
  [[ -f runs/real/ft_rotation/model.safetensors ]] || $BIN/coopdiff-train $REAL bags/synthetic/train \
    --weights 1 1 0.1 0.7 --init $before --stages 3 --steps 12000 4000 6000 --lr 1.5e-4 --seed 6 --threads 1 \
    --snapshot-every 2000 --out runs/real/ft_rotation \
    --model-config '{"loss": {"contact": 0.25, "object": 2.0}, "body_prior": true, "rotation_prior": true}' \
    > runs/real/ft_rotation.log 2>&1
  local snaps=(before=$before ft_rotation_step6000=runs/real/ft_rotation/model.safetensors)
  for s in 2000 4000; do snaps+=("ft_rotation_step$s=runs/real/ft_rotation/model_stage3_step$s.safetensors"); done
  $EVAL constant_velocity "${snaps[@]}" --split val --out out/real/val_rotation
  $EVAL constant_velocity "${snaps[@]}" --split val --input positions --noise 0.01 --missing 0.1 \
    --out out/real/val_rotation_tracked
}

steps() {  # the shipped model since 2026-12-23: the body prior reading the history's steps alone
  # (ModelConfig.body_prior_features "steps"), refitted under tracker noise when the run starts, the human head's
  # joint-position rows zeroed, then 6,000 steps of stage 3 as `rotation` (the 4,000-step snapshot ships); validated
  # clean, from noisy positions, and on the skeleton benchmark's recordings. Seed 8 (runs/real/ft_steps) was row 149.
  local before=out/real/before_steps.safetensors hoi=out/hoi/bags
  [[ -f $before ]] || git show 419740b:coopdiff_core/checkpoints/coopdiff_cpu.safetensors > $before
  [[ -d $hoi ]] || $BIN/coopdiff-convert-hoi-skeleton $RD/hoi_skeleton $hoi --all-phases
  [[ -f runs/real/ft_steps2/model.safetensors ]] || $BIN/coopdiff-train $REAL bags/synthetic/train \
    --weights 1 1 0.1 0.7 --init $before --stages 3 --steps 12000 4000 6000 --lr 1.5e-4 --seed 9 --threads 1 \
    --snapshot-every 2000 --out runs/real/ft_steps2 \
    --model-config '{"loss": {"contact": 0.25, "object": 2.0}, "body_prior": true, "rotation_prior": true,
                     "body_prior_features": "steps"}' > runs/real/ft_steps2.log 2>&1
  local snaps=(before=$before ft_steps2_step6000=runs/real/ft_steps2/model.safetensors)
  for s in 2000 4000; do snaps+=("ft_steps2_step$s=runs/real/ft_steps2/model_stage3_step$s.safetensors"); done
  $EVAL constant_velocity "${snaps[@]}" --split val --out out/real/val_steps
  $EVAL constant_velocity "${snaps[@]}" --split val --input positions --noise 0.01 --missing 0.1 \
    --out out/real/val_steps_tracked
  .venv/bin/python research/hoi_skeleton_eval.py $hoi --methods constant_velocity "${snaps[@]}" \
    --json out/real/val_steps_hoi.json
}

general() {  # the cross-group recipe (2026-12-23): the split that holds out whole subjects, scenes and objects
  # (coopdiff_core/data/real_split.json), the InterAct dict ParaHome clips added, and a translation prior (the
  # object head's translation added to constant velocity's, its rows zeroed at the start) on the shipped model;
  # 4,000 steps of stage 3, snapshots every 1,000, chosen on the cross-group validation split
  [[ -f runs/real/ft_general/model.safetensors ]] || $BIN/coopdiff-train $REAL bags/synthetic/train \
    --weights 1 1 0.1 1 0.7 --init out/real/shipped_1223.safetensors --stages 3 --steps 12000 4000 4000 --lr 1.5e-4 --seed 10 --threads 1 \
    --snapshot-every 1000 --out runs/real/ft_general \
    --model-config '{"loss": {"contact": 0.25, "object": 2.0}, "body_prior": true, "rotation_prior": true,
                     "body_prior_features": "steps", "translation_prior": true}' > runs/real/ft_general.log 2>&1
}

paper() {  # the paper's claim on the cross-group recipe: CoopDiff against the single-model Baseline, the same data,
  # weights, model options and budget (2,500 steps from scratch; CoopDiff's split over its three stages)
  for v in coopdiff baseline; do
    local steps="2500 0 0"; [[ $v == coopdiff ]] && steps="1500 500 500"
    [[ -f runs/real/xg_scratch/$v/model.safetensors ]] || nice -n 10 $BIN/coopdiff-train $REAL bags/synthetic/train \
      --weights 1 1 0.1 1 0.7 --out runs/real/xg_scratch/$v --variant $v --steps $steps --seed 0 --threads 1 \
      --model-config '{"loss": {"contact": 0.25, "object": 2.0}, "body_prior": true, "rotation_prior": true,
                       "body_prior_features": "steps", "translation_prior": true}' > runs/real/xg_scratch_$v.log 2>&1 &
  done
  wait
}

case "${1:-}" in
  convert) convert ;;
  train) mkdir -p runs/real; train ;;
  validate) validate ;;
  test) test_ ;;
  trust) trust ;;
  prior) mkdir -p runs/real; prior ;;
  noise) mkdir -p runs/real; noise ;;
  rotation) mkdir -p runs/real; rotation ;;
  steps) mkdir -p runs/real; steps ;;
  general) mkdir -p runs/real; general ;;
  paper) mkdir -p runs/real; paper ;;
  *) echo "usage: $0 convert|train|validate|test|trust|prior|noise|rotation|steps|general|paper" >&2; exit 2 ;;
esac
