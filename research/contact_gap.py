"""Which side of a predicted contact is off? On the future frames where the
ground truth has contact, the gap (mm, 0 when touching or inside) between
  predicted body and predicted object  (what contact_dist_mm averages),
  predicted body and true object       (the body placed for the object),
  true body and predicted object       (the object placed for the body),
and the share of those frames where each gap is above InterDiff's 2 cm
contact threshold. DDIM 10, one sample, anchored, sampling seed 0.

    .venv/bin/python research/contact_gap.py out/synth/test \\
        --methods baseline=runs/ft/baseline/model.safetensors shipped=runs/ft2/cw025/model.safetensors
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from coopdiff_core.body import FreeBody, global_rotations
from coopdiff_core.evaluate import evaluation_windows, ground_truth, predict_windows
from coopdiff_core.model.sampler import SamplingConfig
from coopdiff_core.predictor import Predictor
from coopdiff_core.io.datasets import load_sequences

THRESHOLD_MM = 20.0


def gap_mm(body, joints, glob, rot, trans, points) -> np.ndarray:
    """(T,) gap between the body and the posed object per frame, mm."""
    posed = np.einsum("tab,pb->tpa", rot, points) + trans[:, None]
    return 1000 * np.maximum(body.signed_distance(joints, glob, posed).min(-1), 0.0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bags", help="synthetic bag folder")
    p.add_argument("--methods", nargs="+", required=True, help="baselines or NAME=CHECKPOINT")
    p.add_argument("--split", default="test", choices=["test", "train", "all"])
    args = p.parse_args()
    torch.set_num_threads(1)
    body = FreeBody()
    seqs = load_sequences([args.bags], None if args.split == "all" else args.split)
    predictors = dict(Predictor.from_spec(spec, SamplingConfig(sampling_steps=10)) for spec in args.methods)
    cfg = next(iter(predictors.values())).cfg
    windows = evaluation_windows(seqs, cfg)
    truths = [ground_truth(s, start, cfg) for s, start in windows]
    print("| method | contact frames | pred body - pred object | pred body - true object | true body - pred object |")
    print("|---|---|---|---|---|")
    for name, predictor in predictors.items():
        gaps = {"pp": [], "pt": [], "tp": []}
        for pred, (gt, points) in zip(predict_windows(predictor, windows, predictor.cfg), truths):
            frames = gt["contact_labels"].any(-1)
            if not frames.any():
                continue
            joints, glob = pred["joints"][0], pred["global_rotations"][0]
            rot, trans = pred["object_rotation"][0], pred["object_translation"][0]
            true_glob = global_rotations(gt["local_rotations"])
            gaps["pp"].append(gap_mm(body, joints, glob, rot, trans, points)[frames])
            gaps["pt"].append(gap_mm(body, joints, glob, gt["object_rotation"], gt["object_translation"], points)[frames])
            gaps["tp"].append(gap_mm(body, gt["joints"], true_glob, rot, trans, points)[frames])
        cells = {k: np.concatenate(v) for k, v in gaps.items()}
        row = " | ".join(f"{g.mean():.1f} mm ({np.mean(g > THRESHOLD_MM):.1%} > 2 cm)" for g in cells.values())
        print(f"| {name} | {len(cells['pp'])} | {row} |")


if __name__ == "__main__":
    main()
