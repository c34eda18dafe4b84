"""A checkpoint whose network's body residual is scaled: the human head's joint-position outputs (weights
and bias), which the body prior's prediction is added to, times BETA. BETA = 0 is the body prior alone for
the joints' x0 estimate at every denoising step; 1 the checkpoint as it is (research/experiments.md row 154).

    .venv/bin/python research/scale_body_residual.py IN.safetensors OUT.safetensors BETA
"""

from __future__ import annotations

import argparse

import torch

from coopdiff_core.model import body_prior
from coopdiff_core.model.checkpoint import load_checkpoint, save_checkpoint


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoint")
    p.add_argument("out")
    p.add_argument("beta", type=float)
    args = p.parse_args()
    model, _, info = load_checkpoint(args.checkpoint)
    if not model.cfg.body_prior:
        p.error(f"{args.checkpoint}: has no body prior (ModelConfig.body_prior)")
    head, rows = model.human_head, slice(0, body_prior.POSITIONS)
    with torch.no_grad():
        head.weight[rows] *= args.beta
        head.bias[rows] *= args.beta
    info = {**info, "body_residual_scale": {"from": args.checkpoint, "beta": args.beta}}
    print(f"wrote {save_checkpoint(args.out, model, info)}: body residual x {args.beta}")


if __name__ == "__main__":
    main()
