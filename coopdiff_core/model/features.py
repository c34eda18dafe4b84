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
from coopdiff_core.geometry import sixd_to_matrix

HUMAN_DIM = NUM_JOINTS * 3 + NUM_JOINTS * 6
OBJECT_DIM = 9


def contact_dim(points_per_region: int) -> int:
    return NUM_JOINTS * points_per_region * 3


def human(batch: dict) -> torch.Tensor:
    b, t = batch["joints"].shape[:2]
    return torch.cat([batch["joints"].reshape(b, t, -1), batch["rot6d"].reshape(b, t, -1)], dim=-1)


def object_(batch: dict) -> torch.Tensor:
    return torch.cat([batch["obj_trans"], batch["obj_rot6d"]], dim=-1)


EMPTY_CONTACTS = ("centroid", "joint", "nearest")


def contacts(batch: dict, empty: str = "centroid", past: int | None = None) -> torch.Tensor:
    """(B, T, 22*S*3): the contact points, each region without contact (M_i = 0) filled by `empty`
    ("nearest" needs `past`, the number of observed frames)."""
    points = batch["contact_points"]
    b, t = points.shape[:2]
    if empty in ("joint", "nearest"):
        fill = batch["joints"] if empty == "joint" else nearest_object_points(batch, past)
        touched = batch["contact_mask"].bool()[:, None, :, None, None]  # (B, 1, 22, 1, 1)
        points = torch.where(touched, points, fill[:, :, :, None, :].expand_as(points))
    elif empty != "centroid":
        raise ValueError(f"unknown empty-contact fill '{empty}', expected one of {EMPTY_CONTACTS}")
    return points.reshape(b, t, -1)


def nearest_object_points(batch: dict, past: int) -> torch.Tensor:
    """(B, T, 22, 3): per region, the object point (of the batch's template sample) nearest the
    region's joint at the last observed frame, carried by the object over all frames. Only the
    history picks the point, so a live predictor can fill it in the same way."""
    if not past or past > batch["joints"].shape[1]:
        raise ValueError(f"the nearest-point fill needs the number of observed frames, got {past}")
    rot, trans, points = sixd_to_matrix(batch["obj_rot6d"]), batch["obj_trans"], batch["object_points"]
    seen = torch.einsum("bij,bpj->bpi", rot[:, past - 1], points) + trans[:, past - 1, None]  # (B, P, 3)
    nearest = torch.cdist(batch["joints"][:, past - 1], seen).argmin(-1)                    # (B, 22)
    anchors = torch.gather(points, 1, nearest[..., None].expand(-1, -1, 3))                 # (B, 22, 3), object frame
    return torch.einsum("btij,bnj->btni", rot, anchors) + trans[:, :, None, :]              # as C = R c + L


def labels(batch: dict) -> torch.Tensor:
    return batch["contact_labels"].float()


def split_human(h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(..., 198) -> joints (..., 22, 3), rot6d (..., 22, 6)."""
    lead = h.shape[:-1]
    return h[..., : NUM_JOINTS * 3].reshape(*lead, NUM_JOINTS, 3), h[..., NUM_JOINTS * 3:].reshape(*lead, NUM_JOINTS, 6)


def split_object(o: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(..., 9) -> centroid (..., 3), rot6d (..., 6)."""
    return o[..., :3], o[..., 3:9]
