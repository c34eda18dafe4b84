"""The interaction correction's settings, scored on the validation split (never the test split).

    .venv/bin/python research/correction_sweep.py [out/synth/val] [--sampling-steps 5] [--seeds 0 1 2] [--checkpoint CK] [--anchor off]

The validation split is made by `coopdiff-synth out/synth/val --sequences 10 --seed 2`.
Prints a markdown table (mean over sampling seeds) of a model (default: the
embedded one) with each setting, changes relative to no correction; research/results.md quotes it
(the arms of the attach options that were not adopted are at commit d51d12b).
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np
import torch

from coopdiff_core.correction import CorrectionConfig
from coopdiff_core.evaluate import evaluate
from coopdiff_core.model.sampler import DEFAULT_DDIM_STEPS, SamplingConfig
from coopdiff_core.predictor import Predictor
from coopdiff_core.io.datasets import load_sequences

FULL = CorrectionConfig(strength=1.0)
SETTINGS = {
    "no correction": None,
    "pull on, push out, full strength": FULL,
    "pull, push, strength 0.5": replace(FULL, strength=0.5),
    "pull, push, strength 0.3 (default)": CorrectionConfig(),
}
COLUMNS = ("mpjpe_h_mm", "trans_mm", "pene_permille", "contact_dist_mm")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bags", nargs="?", default="out/synth/val")
    p.add_argument("--sampling-steps", type=int, default=DEFAULT_DDIM_STEPS)
    p.add_argument("--seeds", type=int, nargs="+", default=[0])
    p.add_argument("--checkpoint", default=None, help="the model to correct (default: the embedded one)")
    p.add_argument("--anchor", default="on", choices=["on", "off"], help="anchored in-painting (default on)")
    args = p.parse_args()
    torch.set_num_threads(1)  # leaves the other core to whatever else runs
    sequences = load_sequences([args.bags], progress=False)
    rows = {}
    for name, cfg in SETTINGS.items():
        scores = []
        for seed in args.seeds:
            sampling = SamplingConfig(sampling_steps=args.sampling_steps, seed=seed, correction=cfg,
                                      anchor=args.anchor == "on")
            predictor = Predictor.from_checkpoint(args.checkpoint, sampling)
            result = evaluate({name: predictor}, sequences, predictor.cfg, seed=seed, progress=False)
            scores.append([result["methods"][name][c] for c in COLUMNS])
        rows[name] = np.mean(scores, axis=0)
        print(f"{name}: " + ", ".join(f"{c} {v:.2f}" for c, v in zip(COLUMNS, rows[name])), flush=True)
    base = rows["no correction"]
    print(f"\n{len(sequences)} sequences, {result['windows']} windows, DDIM {args.sampling_steps}, "
          f"sampling seeds {' '.join(map(str, args.seeds))}\n")
    print("| setting | " + " | ".join(COLUMNS) + " |")
    print("|---|" + "---|" * len(COLUMNS))
    for name, values in rows.items():
        cells = [f"{v:.1f}" if name == "no correction" else f"{v:.1f} ({100 * (v / b - 1):+.0f}%)"
                 for v, b in zip(values, base)]
        print(f"| {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
