"""How precisely a trained network gives back a state it is shown almost clean.

    .venv/bin/python research/precision_floor.py CHECKPOINT... [--bags out/synth/val]

For 64 validation windows (fixed seed), the state is noised to step t and the
network's x0 estimate is compared with the truth, before any in-painting:
mean joint error (mm) on the past frames, the first future frame and the
last. At t = 0 the input is the answer, so the error there is the network's
precision floor (research/results.md).
"""

from __future__ import annotations

import argparse

import torch
from torch.utils.data import DataLoader

from coopdiff_core.data.windows import WindowDataset
from coopdiff_core.model import features as feat
from coopdiff_core.model.checkpoint import load_checkpoint
from coopdiff_core.io.datasets import load_sequences

STEPS = (0, 100, 500, 999)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoints", nargs="+")
    parser.add_argument("--bags", default="out/synth/val")
    args = parser.parse_args()
    torch.set_num_threads(1)
    sequences = load_sequences([args.bags], progress=False)
    print("| checkpoint | t | past frames | first future frame | last frame |")
    print("|---|---|---|---|---|")
    for path in args.checkpoints:
        model, window_cfg, _ = load_checkpoint(path)
        model.eval()
        loader = DataLoader(WindowDataset(sequences, window_cfg), batch_size=64, shuffle=True,
                            generator=torch.Generator().manual_seed(0))
        batch = next(iter(loader))
        past = model.cfg.window.past
        with torch.no_grad():
            state = model.pack(batch)
            ref = model.reference_path(state[:, :past])
            x0, cond = state - ref, model.encode(batch)
            for step in STEPS:
                t = torch.full((x0.shape[0],), step)
                noise = torch.randn(x0.shape, generator=torch.Generator().manual_seed(1))
                x_t = model.with_known_past(model.schedule.q_sample(x0, t, noise), x0[:, :past])
                joints = feat.split_human((model(x_t, t, cond) + ref)[..., :feat.HUMAN_DIM])[0]
                err = 1000 * (joints - feat.split_human(state[..., :feat.HUMAN_DIM])[0]).norm(dim=-1).mean(dim=(0, 2))
                print(f"| {path} | {step} | {err[:past].mean():.0f} | {err[past]:.0f} | {err[-1]:.0f} |", flush=True)


if __name__ == "__main__":
    main()
