"""Score methods on the skeleton benchmark (Wan et al. 2022's recordings) in the paper's terms.

    python research/hoi_skeleton_eval.py out/hoi/bags --frames 0.6 1 \
        --methods constant_velocity embedded ft=runs/hoi/ft/model.safetensors --json out/hoi/test.json

Every window of past + future frames inside the `--frames` part of each bag, one every `--stride`
frames (the recordings are too short for non-overlapping windows alone), predicted with K = 1
and scored on the dataset's own points: MPJPE-H over its 21 joints (`Skeleton("hoi21")`: the
22 body joints but spine2), MPJPE-O over the 12 object keypoints (the template's first 12
vertices, `coopdiff_core.data.hoi_skeleton`), the object's translation error and its rotation
error (rot_q1e3, as `coopdiff_core.metrics`).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from coopdiff_core.data.hoi_skeleton import NUM_KEYPOINTS
from coopdiff_core.data.windows import WindowConfig, window_starts
from coopdiff_core.evaluate import history_of
from coopdiff_core.geometry import matrix_to_quaternion, quaternion_distance_l1
from coopdiff_core.io.datasets import load_sequences
from coopdiff_core.predictor import Predictor
from coopdiff_core.skeletons import Skeleton

METRICS = ("mpjpe_h21_mm", "mpjpe_o_kp_mm", "trans_mm", "rot_q1e3")


def windows(sequences, cfg: WindowConfig, stride: int):
    """(sequence, first frame) of every window, one every `stride` frames."""
    strided = replace(cfg, train_stride=stride)
    return [(seq, int(s)) for seq in sequences for s in window_starts(seq, strided, test=False)]


def score(prediction, seq, start: int, cfg: WindowConfig) -> dict[str, float]:
    future = np.arange(start + cfg.past, start + cfg.length)
    layout = Skeleton("hoi21")
    joints, truth = layout.from_body(prediction.joints[0]), layout.from_body(seq.joints[future])
    keypoints = seq.template.vertices[:NUM_KEYPOINTS]
    posed = np.einsum("tij,vj->tvi", prediction.object_rotation[0], keypoints) + prediction.object_translation[0][:, None]
    posed_truth = (np.einsum("tij,vj->tvi", seq.object_rotation[future], keypoints)
                   + seq.object_translation[future][:, None])
    q, q_truth = matrix_to_quaternion(prediction.object_rotation[0]), matrix_to_quaternion(seq.object_rotation[future])
    return {"mpjpe_h21_mm": 1000 * np.linalg.norm(joints - truth, axis=-1).mean(),
            "mpjpe_o_kp_mm": 1000 * np.linalg.norm(posed - posed_truth, axis=-1).mean(),
            "trans_mm": 1000 * np.linalg.norm(prediction.object_translation[0] - seq.object_translation[future],
                                              axis=-1).mean(),
            "rot_q1e3": 1000 * quaternion_distance_l1(q, q_truth).mean()}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bags")
    p.add_argument("--frames", nargs=2, type=float, default=(0.0, 1.0), metavar=("FROM", "TO"))
    p.add_argument("--methods", nargs="+", default=["constant_velocity", "embedded"])
    p.add_argument("--stride", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", required=True)
    args = p.parse_args()
    sequences = load_sequences([args.bags], None, progress=False, frames=tuple(args.frames))
    cfg = WindowConfig()
    todo = windows(sequences, cfg, args.stride)
    result = {"bags": args.bags, "frames": list(args.frames), "stride": args.stride, "windows": len(todo),
              "recordings": sorted({s.name.split("_phase")[0] for s in sequences}), "methods": {}}
    for spec in args.methods:
        name, predictor = Predictor.from_spec(spec)
        predictor.configure(seed=args.seed)
        rows = []
        for i in tqdm(range(0, len(todo), 16), desc=name, leave=False):
            batch = todo[i:i + 16]
            predictions = predictor.predict_batch([history_of(seq, s, cfg) for seq, s in batch])
            rows += [score(pred, seq, s, cfg) for pred, (seq, s) in zip(predictions, batch)]
        result["methods"][name] = {m: round(float(np.mean([r[m] for r in rows])), 1) for m in METRICS}
        print(name, result["methods"][name])
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
