#!/usr/bin/env bash
# The skeleton benchmark (Wan et al. 2022's two recordings in ../shared/realdata/hoi_skeleton), end to end:
# convert them (all four 30 fps phases of the 120 fps recordings), fine-tune the shipped model on the
# first 60% of each recording's frames, score on the last 40% (and the shipped model, never trained on
# them, on all frames), with constant velocity beside. No validation part fits a window: every snapshot
# is reported, none chosen. K = 1: sample 0, which no sampling seed changes. Results: out/hoi/{all,test}.json;
# research/results.md quotes them.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
BIN=.venv/bin
BAGS=out/hoi/bags
[[ -d $BAGS ]] || $BIN/coopdiff-convert-hoi-skeleton ../shared/realdata/hoi_skeleton $BAGS --all-phases
[[ -f runs/hoi/ft/model.safetensors ]] || $BIN/coopdiff-train $BAGS --all-sequences --frames 0 0.6 \
  --out runs/hoi/ft --variant coopdiff --init coopdiff_core/checkpoints/coopdiff_cpu.safetensors --stages 3 \
  --steps 12000 4000 1200 --lr 1e-4 --seed 0 --threads 1 --snapshot-every 300 \
  --model-config '{"loss": {"contact": 0.25, "object": 2.0}}' > runs/hoi/ft.log 2>&1
EVAL="$BIN/python research/hoi_skeleton_eval.py $BAGS"
[[ -f out/hoi/all.json ]] || $EVAL --methods zero_velocity constant_velocity embedded --json out/hoi/all.json
snaps=(); for s in 300 600 900; do snaps+=("ft_step$s=runs/hoi/ft/model_stage3_step$s.safetensors"); done
[[ -f out/hoi/test.json ]] || $EVAL --frames 0.6 1 --methods zero_velocity constant_velocity embedded "${snaps[@]}" \
  ft_step1200=runs/hoi/ft/model.safetensors --json out/hoi/test.json
