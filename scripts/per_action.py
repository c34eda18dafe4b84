"""Error per action (carry, lift, pull, push, turn: the synthetic sequence names)
for constant velocity and one checkpoint sampled with and without anchored
in-painting; DDIM 10, one sample, sampling seed 0. Prints a markdown table.

    .venv/bin/python scripts/per_action.py out/synth/test runs/long/coopdiff/model.safetensors
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import numpy as np
import torch

from coopdiff_core.evaluate import evaluation_windows, ground_truth, predict_windows
from coopdiff_core.metrics import window_metrics
from coopdiff_core.predictor import Predictor
from coopdiff_ros.datasets import load_sequences

METRICS = ("trans_mm", "rot_q1e3")


def per_window(predictor: Predictor, windows, truths) -> list[dict]:
    predictor.seed = 0
    canonical = predict_windows(predictor, windows, predictor.cfg)
    return [window_metrics(p, gt, points) for p, (gt, points) in zip(canonical, truths)]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bags", help="synthetic bag folder (sequence names end in <object>_<action>)")
    p.add_argument("checkpoint")
    p.add_argument("--split", default="all", choices=["test", "train", "all"])
    args = p.parse_args()
    torch.set_num_threads(1)
    seqs = load_sequences([args.bags], None if args.split == "all" else args.split)
    methods = {"constant velocity": Predictor.baseline("constant_velocity"),
               "without anchoring": Predictor.from_checkpoint(args.checkpoint, steps=10, anchor_object=False),
               "anchored": Predictor.from_checkpoint(args.checkpoint, steps=10)}
    cfg = methods["anchored"].cfg
    windows = evaluation_windows(seqs, cfg)
    truths = [ground_truth(s, st, cfg) for s, st in windows]
    scores = {name: per_window(pr, windows, truths) for name, pr in methods.items()}
    groups = defaultdict(list)
    for i, (seq, _) in enumerate(windows):
        groups[seq.name.rsplit("_", 1)[-1]].append(i)
    groups["all"] = list(range(len(windows)))
    print(f"Each cell: {' / '.join(METRICS)}\n")
    print(f"| action | windows | {' | '.join(methods)} |")
    print("|---|---|" + "---|" * len(methods))
    for action, idx in sorted(groups.items(), key=lambda kv: (kv[0] == "all", kv[0])):
        cells = [" / ".join(f"{np.mean([scores[m][i][k][0] for i in idx]):.1f}" for k in METRICS) for m in methods]
        print(f"| {action} | {len(idx)} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
