"""Contact support: which body regions the model saw touching objects in training.

A model conditioned on contacts it never learned from extrapolates without any
check: on the BEHAVE sample a backpack rests on the back (spine and collars),
which fewer than 1 in 100 training histories touch, and the model predicts
the body sinking where constant velocity walks on. So a checkpoint records,
per region, the share of its training histories (windows as drawn, folder
weights included) that touch it (`info["contact_support"]`), and the
fallback publishes constant velocity for a history that touches a region
below `min_share` (node parameter `fallback_min_support`).
"""

from __future__ import annotations

import numpy as np

from coopdiff_core.body import JOINT, NUM_JOINTS
from coopdiff_core.contacts import region_labels
from coopdiff_core.data.windows import window_frames

REGION_NAMES = {index: name for name, index in JOINT.items()}
# A region touched in fewer than 1 in 100 training histories counts as unseen. Set before any
# measurement: validation holds almost no such history (research/results.md "Trust").
DEFAULT_MIN_SHARE = 0.01


def training_contact_support(dataset) -> list[float]:
    """Per region, the share of `dataset`'s (a `WindowDataset`) training histories whose past frames
    touch it, each window counted with its draw weight."""
    cfg = dataset.cfg
    labels: dict[int, np.ndarray] = {}
    touched = np.zeros((len(dataset.index), NUM_JOINTS), dtype=bool)
    for row, (seq_i, start) in enumerate(dataset.index):
        seq = dataset.sequences[seq_i]
        if seq_i not in labels:
            labels[seq_i] = region_labels(seq.contact_regions, NUM_JOINTS)
        frames = window_frames(seq, start, cfg)[: cfg.past]
        touched[row] = labels[seq_i][frames].any(axis=0)
    weights = np.ones(len(touched)) if dataset.window_weights is None else np.asarray(dataset.window_weights)
    shares = (weights[:, None] * touched).sum(axis=0) / weights.sum()
    return [round(float(s), 6) for s in shares]


class ContactSupport:
    """A checkpoint's `contact_support`; `unsupported` names what a history touches beyond it."""

    def __init__(self, shares):
        shares = np.asarray(shares, dtype=np.float64)
        if shares.shape != (NUM_JOINTS,) or not np.all(np.isfinite(shares)) or np.any(shares < 0):
            raise ValueError(f"contact_support must be {NUM_JOINTS} finite shares >= 0, got shape {shares.shape}")
        self.shares = shares

    def unsupported(self, contact_labels: np.ndarray, min_share: float) -> list[int]:
        """Regions that the history's (Tp, 22) contact labels touch in any frame and that fewer than
        `min_share` of the training histories touched (0 checks nothing)."""
        touched = np.asarray(contact_labels, dtype=bool).any(axis=0)
        return [int(j) for j in np.flatnonzero(touched & (self.shares < min_share))]

    def describe(self, regions: list[int]) -> str:
        return ", ".join(f"{REGION_NAMES[j]} ({100 * self.shares[j]:.2f}% of training histories)" for j in regions)
