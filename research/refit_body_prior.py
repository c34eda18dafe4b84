"""Refit a checkpoint's body prior (coopdiff_core.model.body_prior.fit, histories under tracker noise)
on the training split of some bag folders, everything else kept; the start of the shipped model's
tracker-noise fine-tune (`bash research/real_data.sh noise`).

    .venv/bin/python research/refit_body_prior.py IN.safetensors OUT.safetensors BAG... --weights W...
"""

from __future__ import annotations

import argparse

import torch

from coopdiff_core.io.datasets import weighted_windows
from coopdiff_core.model import body_prior
from coopdiff_core.model.checkpoint import load_checkpoint, save_checkpoint


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoint")
    p.add_argument("out")
    p.add_argument("bags", nargs="+")
    p.add_argument("--weights", nargs="+", type=float, required=True, help="one per bag folder, as coopdiff-train")
    args = p.parse_args()
    if len(args.weights) != len(args.bags):
        p.error(f"--weights: {len(args.weights)} weights for {len(args.bags)} bag folders")
    model, window, info = load_checkpoint(args.checkpoint)
    if not model.cfg.body_prior:
        p.error(f"{args.checkpoint}: has no body prior (ModelConfig.body_prior)")
    dataset = weighted_windows(args.bags, "train", window, args.weights, progress=False)[0]
    weight, bias = body_prior.fit(dataset, kind=model.cfg.body_prior_features)
    with torch.no_grad():
        model.prior_weight.copy_(weight)
        model.prior_bias.copy_(bias)
    info = {**info, "body_prior_refit": {"from": args.checkpoint, "bags": args.bags, "weights": args.weights,
                                         "tracker_noise_m": list(body_prior.TRACKER_NOISE_M)}}
    print(f"wrote {save_checkpoint(args.out, model, info)}: prior refitted on {len(dataset)} windows")


if __name__ == "__main__":
    main()
