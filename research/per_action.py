"""Error per action (carry, lift, pull, push, turn) or per object (backpack, box,
chair, cylinder) of synthetic sequences, read from their names
(synth_s<seed>_<n>_<object>_<action>); DDIM 10, one sample, sampling seed 0.
Methods as in coopdiff-evaluate. Prints a markdown table.

    .venv/bin/python research/per_action.py out/synth/test \\
        --methods constant_velocity coopdiff=runs/long/coopdiff/model.safetensors --anchor both
    .venv/bin/python research/per_action.py out/synth/test_fresh --split all --by action object \\
        --metrics mpjpe_h_mm trans_mm rot_q1e3 pene_permille \\
        --methods constant_velocity baseline=runs/ft/baseline/model.safetensors coopdiff=runs/ft2/cw025/model.safetensors
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import numpy as np
import torch

from coopdiff_core.evaluate import evaluation_windows, ground_truth, predict_windows
from coopdiff_core.metrics import window_metrics
from coopdiff_core.model.sampler import SamplingConfig
from coopdiff_core.predictor import BaselineMethod, Predictor
from coopdiff_core.io.datasets import load_sequences

GROUPS = {"object": -2, "action": -1}  # position in the name split at "_"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bags", help="synthetic bag folder")
    p.add_argument("--methods", nargs="+", required=True, help="baselines or NAME=CHECKPOINT")
    p.add_argument("--split", default="test", choices=["test", "train", "all"])
    p.add_argument("--anchor", default="on", choices=["on", "off", "both"],
                   help="anchored in-painting for learned methods; both: each learned method twice")
    p.add_argument("--by", nargs="+", default=["action"], choices=list(GROUPS))
    p.add_argument("--metrics", nargs="+", default=["trans_mm", "rot_q1e3"])
    p.add_argument("--worst-share", action="store_true",
                   help="also print the share of each mean that its worst 10%% of windows make up")
    args = p.parse_args()
    torch.set_num_threads(1)
    seqs = load_sequences([args.bags], None if args.split == "all" else args.split)
    methods = {}
    for anchor in (["on", "off"] if args.anchor == "both" else [args.anchor]):
        for name, predictor in (Predictor.from_spec(spec, SamplingConfig(sampling_steps=10, anchor=anchor == "on"))
                                for spec in args.methods):
            learned = not isinstance(predictor.method, BaselineMethod)
            if args.anchor == "both" and learned:
                name = f"{name} ({'anchored' if anchor == 'on' else 'without anchoring'})"
            methods.setdefault(name, predictor)
    cfg = next(iter(methods.values())).cfg
    windows = evaluation_windows(seqs, cfg)
    truths = [ground_truth(s, st, cfg) for s, st in windows]
    scores = {}
    for name, predictor in methods.items():
        predicted = predict_windows(predictor, windows, predictor.cfg)
        scores[name] = [window_metrics(pr, gt, points) for pr, (gt, points) in zip(predicted, truths)]
    groups = defaultdict(list)
    for i, (seq, _) in enumerate(windows):
        for by in args.by:
            groups[seq.name.split("_")[GROUPS[by]]].append(i)
    groups["all"] = list(range(len(windows)))
    print_table(f"Each cell: {' / '.join(args.metrics)}", args, groups, scores,
                lambda values: f"{np.mean(values):.1f}")
    if args.worst_share:  # a mean made mostly of a few windows moves with the draw of those windows
        print()
        print_table(f"Share of the sum from the worst 10% of windows: {' / '.join(args.metrics)}", args, groups,
                    scores, lambda values: f"{worst_share(values):.2f}")


def print_table(title: str, args, groups: dict, scores: dict, cell) -> None:
    """One row per group, one column per method; `cell` formats a metric's per-window values."""
    print(f"{title}\n")
    print(f"| {' or '.join(args.by)} | windows | {' | '.join(scores)} |")
    print("|---|---|" + "---|" * len(scores))
    for group, idx in sorted(groups.items(), key=lambda kv: (kv[0] == "all", kv[0])):
        cells = [" / ".join(cell([scores[m][i][k][0] for i in idx]) for k in args.metrics) for m in scores]
        print(f"| {group} | {len(idx)} | " + " | ".join(cells) + " |")


def worst_share(values) -> float:
    v = np.sort(np.asarray(values, dtype=float))[::-1]
    return float(v[: max(1, len(v) // 10)].sum() / max(v.sum(), 1e-12))


if __name__ == "__main__":
    main()
