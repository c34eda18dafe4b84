"""Non-learned baselines on the canonical history: zero velocity (the last
frame held) and constant velocity (the last frame-to-frame motion repeated;
rotations by repeating the last relative rotation)."""

from __future__ import annotations

import numpy as np
import torch

from coopdiff_core.geometry import axis_angle_to_matrix, matrix_to_6d, matrix_to_axis_angle, sixd_to_matrix


def _rotations(rot6d_past: torch.Tensor, future: int, constant_velocity: bool) -> torch.Tensor:
    """(B, Tp, ..., 6) -> (B, Tf, ..., 6). In numpy float64 (scipy's conversions): a few hundred
    small rotations, which torch's per-operation cost would make several times slower."""
    past = rot6d_past.detach().cpu().double().numpy()
    last = sixd_to_matrix(past[:, -1])
    if constant_velocity:
        step = matrix_to_axis_angle(last @ np.swapaxes(sixd_to_matrix(past[:, -2]), -1, -2))  # world frame, per frame
        k = np.arange(1, future + 1, dtype=np.float64).reshape(1, future, *([1] * (step.ndim - 1)))
        rots = axis_angle_to_matrix(step[:, None] * k) @ last[:, None]
    else:
        rots = np.broadcast_to(last[:, None], (last.shape[0], future, *last.shape[1:]))
    return torch.from_numpy(np.ascontiguousarray(matrix_to_6d(rots))).float().to(rot6d_past.device)


def _positions(past: torch.Tensor, future: int, constant_velocity: bool) -> torch.Tensor:
    last = past[:, -1:]
    if not constant_velocity:
        return last.expand(-1, future, *last.shape[2:])
    k = torch.arange(1, future + 1, dtype=past.dtype).reshape(1, future, *([1] * (past.dim() - 2)))
    return last + (past[:, -1:] - past[:, -2:-1]) * k


def extrapolate(batch: dict, past: int, future: int, constant_velocity: bool) -> dict[str, torch.Tensor]:
    """Future joints, local rot6d, object translation and rot6d (B, 1, Tf, ...) from the history."""
    out = {
        "joints": _positions(batch["joints"][:, :past], future, constant_velocity),
        "rot6d": _rotations(batch["rot6d"][:, :past], future, constant_velocity),
        "obj_trans": _positions(batch["obj_trans"][:, :past], future, constant_velocity),
        "obj_rot6d": _rotations(batch["obj_rot6d"][:, :past], future, constant_velocity),
    }
    return {k: v.unsqueeze(1).contiguous() for k, v in out.items()}
