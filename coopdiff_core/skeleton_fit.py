"""Joint rotations fitted to measured joint positions (closed-form inverse kinematics).

Real captures give the 22 body joint positions of their own subject; the model
also reads SMPL-H local rotations. Each joint's global rotation is fitted so
that the free body's rest bones (`FREE_REST_JOINTS`) point where the measured
bones point:
  - a joint with several children (pelvis, spine3): the rotation that best
    aligns all its child bones (Wahba's problem, `roma.rigid_vectors_registration`);
  - a joint with one child: the parent's rotation followed by the smallest
    swing that turns the bone onto the measured one (twist carried down);
  - a leaf (head, feet, wrists): the parent's rotation.
The joint positions themselves are kept as measured: the body surface used for
contacts is posed on them, so it follows the subject's own bone lengths.
"""

from __future__ import annotations

import numpy as np
import roma
import torch
from scipy.spatial.transform import Rotation

from coopdiff_core.body import FREE_REST_JOINTS, NUM_JOINTS, PARENTS, global_rotations

CHILDREN = tuple(tuple(c for c in range(NUM_JOINTS) if PARENTS[c] == j) for j in range(NUM_JOINTS))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)


def _swing(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """(..., 3, 3): the smallest rotation turning unit vectors src onto dst."""
    axis = np.cross(src, dst)
    sin, cos = np.linalg.norm(axis, axis=-1), np.einsum("...d,...d->...", src, dst)
    angle = np.arctan2(sin, cos)
    rotvec = _unit(axis) * angle[..., None]
    shape = src.shape[:-1]
    return Rotation.from_rotvec(rotvec.reshape(-1, 3)).as_matrix().reshape(*shape, 3, 3)


def fit_rotations(joints: np.ndarray, rest: np.ndarray = FREE_REST_JOINTS) -> np.ndarray:
    """(T, 22, 3) measured joint positions -> (T, 22, 3, 3) local rotations (joint 0 global)."""
    joints = np.asarray(joints, dtype=np.float64)
    if joints.ndim != 3 or joints.shape[1:] != (NUM_JOINTS, 3):
        raise ValueError(f"joint positions must be (T, {NUM_JOINTS}, 3), got {joints.shape}")
    if not np.all(np.isfinite(joints)):
        raise ValueError("joint positions contain NaN or inf")
    t = len(joints)
    glob = np.empty((t, NUM_JOINTS, 3, 3))
    for j in range(NUM_JOINTS):  # parents come before children in PARENTS
        kids, parent = CHILDREN[j], PARENTS[j]
        if len(kids) > 1:
            rest_dirs = torch.from_numpy(np.broadcast_to(_unit(rest[list(kids)] - rest[j]), (t, len(kids), 3)).copy())
            data_dirs = torch.from_numpy(_unit(joints[:, list(kids)] - joints[:, j:j + 1]))
            glob[:, j] = roma.rigid_vectors_registration(rest_dirs, data_dirs).numpy()
        elif len(kids) == 1:
            g_parent = glob[:, parent] if parent >= 0 else np.broadcast_to(np.eye(3), (t, 3, 3))
            posed_rest = np.einsum("tij,j->ti", g_parent, _unit(rest[kids[0]] - rest[j]))
            glob[:, j] = _swing(posed_rest, _unit(joints[:, kids[0]] - joints[:, j])) @ g_parent
        else:
            glob[:, j] = glob[:, parent]
    local = glob.copy()
    for j in range(1, NUM_JOINTS):
        local[:, j] = np.swapaxes(glob[:, PARENTS[j]], -1, -2) @ glob[:, j]
    return local


def bone_direction_error_deg(joints: np.ndarray, local_rotations: np.ndarray,
                             rest: np.ndarray = FREE_REST_JOINTS) -> np.ndarray:
    """(T, 21) angle, degrees, between each measured bone and the same bone posed by the
    rotations on the rest skeleton (forward kinematics' bone directions)."""
    glob = global_rotations(np.asarray(local_rotations, dtype=np.float64))
    errors = []
    for c in range(1, NUM_JOINTS):
        p = PARENTS[c]
        posed = _unit(np.einsum("tij,j->ti", glob[:, p], rest[c] - rest[p]))
        data = _unit(joints[:, c] - joints[:, p])
        errors.append(np.degrees(np.arccos(np.clip(np.einsum("td,td->t", posed, data), -1.0, 1.0))))
    return np.stack(errors, axis=1)
