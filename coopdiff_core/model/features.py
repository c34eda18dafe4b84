"""Flat per-frame feature vectors the networks see, packed from window dicts
(`coopdiff_core.data.windows.make_window`, batched) and unpacked again.

Human h: 22 joint positions (66) + 22 local 6D rotations (132) = 198.
Object o: centroid (3) + 6D rotation (6) = 9.
Contacts C: N = 22 regions x S points x 3 positions. A region without contact
in the window (M_i = 0) has no contact point; `contacts(..., empty="joint")`
puts its joint there, `empty="nearest"` the object point nearest that joint
at the last observed frame, carried by the object, and `empty="centroid"`
leaves the object's centroid that its zero anchor gives (the form before
2026-12-13).
No mean/std normalisation (InterDiff): canonical-frame metres and 6D values
are already of order one.
"""

from __future__ import annotations

import torch

from coopdiff_core.body import NUM_JOINTS

HUMAN_DIM = NUM_JOINTS * 3 + NUM_JOINTS * 6
OBJECT_DIM = 9


def contact_dim(points_per_region: int) -> int:
    return NUM_JOINTS * points_per_region * 3


def human(batch: dict) -> torch.Tensor:
    b, t = batch["joints"].shape[:2]
    return torch.cat([batch["joints"].reshape(b, t, -1), batch["rot6d"].reshape(b, t, -1)], dim=-1)


def object_(batch: dict) -> torch.Tensor:
    return torch.cat([batch["obj_trans"], batch["obj_rot6d"]], dim=-1)


def contacts(batch: dict) -> torch.Tensor:
    """(B, T, 22*S*3): the contact points; a region without contact (M_i = 0) holds its zero
    anchor carried by the object, i.e. the object's centroid (the module docstring of coopdiff.py)."""
    points = batch["contact_points"]
    return points.reshape(*points.shape[:2], -1)


def labels(batch: dict) -> torch.Tensor:
    return batch["contact_labels"].float()


def split_human(h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(..., 198) -> joints (..., 22, 3), rot6d (..., 22, 6)."""
    lead = h.shape[:-1]
    return h[..., : NUM_JOINTS * 3].reshape(*lead, NUM_JOINTS, 3), h[..., NUM_JOINTS * 3:].reshape(*lead, NUM_JOINTS, 6)


def split_object(o: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(..., 9) -> centroid (..., 3), rot6d (..., 6)."""
    return o[..., :3], o[..., 3:9]
