"""The body's linear prior: the future joint positions as constant velocity plus a
linear function of the history, fitted once by ridge regression on the training
windows (closed form) and then kept fixed.

A model with `ModelConfig.body_prior` adds this prediction to its human head's
joint-position outputs (CoopDiff.forward), so the network learns only what a
linear predictor of the body misses. For the history frames the prior is the
history itself. The fit happens when training starts without a fitted prior
(`coopdiff_core.train`); the human head's joint-position rows then start at zero,
so the untrained model predicts exactly the prior. The weights are buffers, not
parameters: the optimiser never moves the closed-form fit.
"""

from __future__ import annotations

import numpy as np
import torch
from tqdm import tqdm

from coopdiff_core.body import NUM_JOINTS

POSITIONS = 3 * NUM_JOINTS  # the joint-position columns at the head of the human stream
DEFAULT_RIDGE = 1.0
# Tracker noise (standard deviation per joint, metres; one level drawn per window) on the histories the
# prior is fitted from. Constant velocity repeats the last step's noise over the whole future; a fit on
# clean histories alone keeps that amplification, one on noisy ones learns to damp it (research/experiments.md).
TRACKER_NOISE_M = (0.0, 0.01, 0.03)
# What the linear function reads of the history: its joint positions and their frame-to-frame steps, or the
# steps alone. Positions carry the skeleton's proportions and posture, which differ between capture systems;
# steps carry the motion only (research/results.md, "The body prior's features").
FEATURES = ("positions_and_steps", "steps")


def with_tracker_noise(joints_past: torch.Tensor, levels=TRACKER_NOISE_M,
                       generator: torch.Generator | None = None) -> torch.Tensor:
    """(B, Tp, 22, 3) histories with Gaussian noise on every joint, one level of `levels` drawn per window."""
    b, dtype, device = joints_past.shape[0], joints_past.dtype, joints_past.device
    pick = torch.randint(len(levels), (b,), generator=generator, device=device)
    sigma = torch.as_tensor(levels, dtype=dtype, device=device)[pick]
    noise = torch.randn(joints_past.shape, generator=generator, dtype=dtype, device=device)
    return joints_past + noise * sigma.reshape(b, 1, 1, 1)


def feature_dim(past: int, kind: str = FEATURES[0]) -> int:
    steps = (past - 1) * POSITIONS
    return steps if kind == "steps" else past * POSITIONS + steps


def features(joints_past: torch.Tensor, kind: str = FEATURES[0]) -> torch.Tensor:
    """(B, Tp, 22, 3) canonical history joints -> (B, feature_dim): the positions and their frame-to-frame
    steps, or the steps alone (`FEATURES`)."""
    b, p = joints_past.shape[:2]
    flat = joints_past.reshape(b, p, POSITIONS)
    steps = (flat[:, 1:] - flat[:, :-1]).reshape(b, -1)
    return steps if kind == "steps" else torch.cat([flat.reshape(b, -1), steps], dim=1)


def constant_velocity(joints_past: torch.Tensor, future: int) -> torch.Tensor:
    """(B, Tp, 22, 3) -> (B, Tf, 66): the last step repeated."""
    b, p = joints_past.shape[:2]
    flat = joints_past.reshape(b, p, POSITIONS)
    k = torch.arange(1, future + 1, dtype=flat.dtype, device=flat.device).reshape(1, future, 1)
    return flat[:, -1:] + (flat[:, -1:] - flat[:, -2:-1]) * k


def reference(joints_past: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor,
              kind: str = FEATURES[0]) -> torch.Tensor:
    """(B, Tp, 22, 3) history -> (B, Tp + Tf, 66): the history's joint positions, then the prior's future."""
    b, p = joints_past.shape[:2]
    future = bias.shape[0] // POSITIONS
    residual = (features(joints_past, kind) @ weight.T + bias).reshape(b, future, POSITIONS)
    return torch.cat([joints_past.reshape(b, p, POSITIONS), constant_velocity(joints_past, future) + residual], dim=1)


def fit(dataset, ridge: float = DEFAULT_RIDGE, progress: bool = True, levels=TRACKER_NOISE_M,
        seed: int = 0, kind: str = FEATURES[0]) -> tuple[torch.Tensor, torch.Tensor]:
    """(weight (Tf*66, F), bias (Tf*66,)) of the ridge regression of the true future joints' residual over
    constant velocity, from every window of `dataset` (a WindowDataset) with its history under tracker
    noise of `levels` (`with_tracker_noise`, drawn from `seed`), each row weighted by its draw weight;
    the intercept is not penalised."""
    cfg = dataset.cfg
    p, f = cfg.past, cfg.future
    n = len(dataset)
    generator = torch.Generator().manual_seed(seed)
    x = np.empty((n, feature_dim(p, kind)), dtype=np.float64)
    y = np.empty((n, f * POSITIONS), dtype=np.float64)
    for i in tqdm(range(n), desc="fitting the body prior", unit="window", disable=not progress, leave=False):
        joints = dataset[i]["joints"][None].double()
        past = with_tracker_noise(joints[:, :p], levels, generator)
        x[i] = features(past, kind)[0].numpy()
        y[i] = (joints[:, p:].reshape(1, f, POSITIONS) - constant_velocity(past, f))[0].reshape(-1).numpy()
    w = np.ones(n) if dataset.window_weights is None else np.asarray(dataset.window_weights, dtype=np.float64)
    w = w / w.mean()
    mean = (w[:, None] * x).sum(0) / w.sum()
    target_mean = (w[:, None] * y).sum(0) / w.sum()
    xc = (x - mean) * np.sqrt(w)[:, None]
    yc = (y - target_mean) * np.sqrt(w)[:, None]
    coef = np.linalg.solve(xc.T @ xc + ridge * np.eye(xc.shape[1]), xc.T @ yc)  # (F, Tf*66)
    bias = target_mean - mean @ coef
    return torch.from_numpy(coef.T.astype(np.float32).copy()), torch.from_numpy(bias.astype(np.float32))
