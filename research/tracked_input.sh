#!/usr/bin/env bash
# Skeleton input (the skeleton-input issue): the shipped model and constant velocity on the real
# validation and test clips with full input, positions only, each tracker layout, and tracker
# noise of 1 and 3 cm with 10% of the joints missing (K = 1, seed 0). Needs the converted real
# bags of research/real_data.sh under out/real/bags. Results: out/tracked/<split>/<name>.json,
# summed up by research/tracked_input_table.py.
set -euo pipefail
cd "$(dirname "$0")/.."
BAGS=out/real/bags
REAL="$BAGS/OMOMO $BAGS/BallPlay-M $BAGS/ParaHome"
declare -A RUNS=(
  [full]="--input full"
  [positions]="--input positions"
  [coco17]="--input positions --skeleton coco17"
  [blazepose33]="--input positions --skeleton blazepose33"
  [azure_kinect32]="--input positions --skeleton azure_kinect32"
  [zed34]="--input positions --skeleton zed34"
  [zed38]="--input positions --skeleton zed38"
  [openpose25]="--input positions --skeleton openpose25"
  [noise1cm_missing10]="--input positions --noise 0.01 --missing 0.1"
  [noise3cm_missing10]="--input positions --noise 0.03 --missing 0.1"
)
for split in ${SPLITS:-val test}; do
  mkdir -p out/tracked/$split
  for name in full positions coco17 blazepose33 azure_kinect32 zed34 zed38 openpose25 noise1cm_missing10 noise3cm_missing10; do
    out=out/tracked/$split/$name.json
    [[ -f $out ]] && continue
    # shellcheck disable=SC2086
    .venv/bin/coopdiff-evaluate $REAL --split $split --methods constant_velocity embedded ${RUNS[$name]} \
      --json "$out" > /dev/null 2>&1
    echo "$split $name done"
  done
done
