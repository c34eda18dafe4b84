"""The linear floor: ridge regression of the body's future residual over constant velocity.

Fitted on the canonical train windows (stride 1) of the given bags, scored on
their test (or val) windows against constant velocity, body only (mpjpe_h_mm).
The issue's floor: a learned model must clear this by a margin.

    .venv/bin/python research/linear_floor.py out/real/bags/* --split test
    .venv/bin/python research/linear_floor.py out/real/bags/OMOMO --test-bags out/real/behave --split all
    .venv/bin/python research/linear_floor.py out/real/bags/* --split test --features steps

`--body-only DIR`: also fit on the windows of body-only captures (`coopdiff-convert-bvh`'s npz files), each
body-only window weighted `--body-only-weight` against one interaction window.

`--features`: what the regression reads of the history, its joint positions and their steps (the issue's
floor) or the steps alone (the shipped model's body prior; research/results.md, "The body prior's features").
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from coopdiff_core.body import JOINT
from coopdiff_core.data.bvh import load_body_only
from coopdiff_core.data.windows import WindowConfig, WindowDataset, long_enough
from coopdiff_core.geometry import CanonicalFrame
from coopdiff_core.model import baselines
from coopdiff_core.model.body_prior import FEATURES
from coopdiff_core.io.datasets import load_sequences


def arrays(seqs, cfg: WindowConfig, test: bool, features: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(history features, future joints, constant-velocity future joints), canonical frame."""
    ds = WindowDataset(long_enough(seqs, cfg)[0], cfg, test=test)
    feats, futures, cvs = [], [], []
    for i in range(len(ds)):
        w = ds[i]
        batch = {k: v[None] for k, v in w.items()}
        cv = baselines.extrapolate(batch, cfg.past, cfg.future, True)["joints"][0, 0].numpy()
        past = w["joints"][: cfg.past].numpy()
        steps = (past[1:] - past[:-1]).reshape(-1)
        feats.append(steps if features == "steps" else np.concatenate([past.reshape(-1), steps]))
        futures.append(w["joints"][cfg.past:].numpy())
        cvs.append(cv)
    return np.array(feats), np.array(futures), np.array(cvs)


def body_only_arrays(folder: str, cfg: WindowConfig, features: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """As `arrays`, from the body-only npz files in `folder` (every window at the training stride)."""
    feats, futures, cvs = [], [], []
    for path in sorted(Path(folder).glob("*.npz")):
        clip = load_body_only(path)
        step = int(round(clip.fps / cfg.fps))
        for start in range(0, len(clip.joints) - (cfg.length - 1) * step, cfg.train_stride * step):
            world = clip.joints[start:start + cfg.length * step:step]
            j0 = world[0]
            frame = CanonicalFrame.of_pose(j0[JOINT["pelvis"]], j0[JOINT["left_hip"]], j0[JOINT["right_hip"]])
            joints = frame.points_in(world).astype(np.float32)
            past = joints[: cfg.past]
            steps = (past[1:] - past[:-1]).reshape(-1)
            feats.append(steps if features == "steps" else np.concatenate([past.reshape(-1), steps]))
            futures.append(joints[cfg.past:])
            cvs.append(past[-1] + (past[-1] - past[-2]) * np.arange(1, cfg.future + 1)[:, None, None])
    return np.array(feats), np.array(futures), np.array(cvs)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bags", nargs="+", help="bag folders: their train split fits the model")
    p.add_argument("--test-bags", nargs="+", help="score on these instead (default: the same bags)")
    p.add_argument("--split", default="test", help="split scored (test, val or all)")
    p.add_argument("--ridge", type=float, default=1.0)
    p.add_argument("--features", default=FEATURES[0], choices=FEATURES)
    p.add_argument("--body-only", help="a folder of coopdiff-convert-bvh npz files to fit on as well")
    p.add_argument("--body-only-weight", type=float, default=1.0)
    args = p.parse_args()
    torch.set_num_threads(1)
    cfg = WindowConfig()
    x, y, cv = arrays(load_sequences(args.bags, "train", progress=False), cfg, False, args.features)
    w = np.ones(len(x))
    if args.body_only:
        xb, yb, cvb = body_only_arrays(args.body_only, cfg, args.features)
        print(f"body-only windows {len(xb)}, weight {args.body_only_weight:g}")
        x, y, cv = np.concatenate([x, xb]), np.concatenate([y, yb]), np.concatenate([cv, cvb])
        w = np.concatenate([w, np.full(len(xb), args.body_only_weight)])
    mean = (w[:, None] * x).sum(0) / w.sum()
    xc = np.concatenate([x - mean, np.ones((len(x), 1))], axis=1)
    target = (y - cv).reshape(len(y), -1)
    weights = np.linalg.solve((w[:, None] * xc).T @ xc + args.ridge * np.eye(xc.shape[1]), (w[:, None] * xc).T @ target)
    split = None if args.split == "all" else args.split
    xt, yt, cvt = arrays(load_sequences(args.test_bags or args.bags, split, progress=False), cfg, True, args.features)
    pred = cvt + (np.concatenate([xt - mean, np.ones((len(xt), 1))], axis=1) @ weights).reshape(cvt.shape)
    err = lambda a: 1000 * np.linalg.norm(a - yt, axis=-1).mean()  # noqa: E731
    print(f"train windows {len(x)}, scored windows {len(xt)}")
    print(f"mpjpe_h_mm: constant velocity {err(cvt):.1f}, linear residual {err(pred):.1f} "
          f"({100 * (1 - err(pred) / err(cvt)):.1f}% better)")


if __name__ == "__main__":
    main()
