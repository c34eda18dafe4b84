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

from coopdiff_core.body import FREE_REST_JOINTS, NUM_JOINTS, PARENTS, global_rotations
from coopdiff_core.geometry import unit

CHILDREN = tuple(tuple(c for c in range(NUM_JOINTS) if PARENTS[c] == j) for j in range(NUM_JOINTS))


def _swing(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """(..., 3, 3): the smallest rotation turning unit vectors src onto dst (Rodrigues' formula;
    opposite vectors, where that rotation is not unique, give the identity)."""
    axis = np.cross(src, dst)
    sin = np.linalg.norm(axis, axis=-1)
    cos = np.einsum("...d,...d->...", src, dst)
    angle = np.arctan2(sin, cos)
    k = axis / np.maximum(sin, 1e-9)[..., None]
    k[sin < 1e-12] = 0.0
    cross = np.zeros((*k.shape[:-1], 3, 3))
    cross[..., 0, 1], cross[..., 0, 2], cross[..., 1, 2] = -k[..., 2], k[..., 1], -k[..., 0]
    cross[..., 1, 0], cross[..., 2, 0], cross[..., 2, 1] = k[..., 2], -k[..., 1], k[..., 0]
    return (np.eye(3) + np.sin(angle)[..., None, None] * cross
            + (1 - np.cos(angle))[..., None, None] * cross @ cross)


def _depths() -> list[list[int]]:
    """The joints level by level down the tree (a level's parents are all in earlier levels)."""
    depth = [0] * NUM_JOINTS
    for j in range(1, NUM_JOINTS):
        depth[j] = depth[PARENTS[j]] + 1
    return [[j for j in range(NUM_JOINTS) if depth[j] == d] for d in range(max(depth) + 1)]


LEVELS = _depths()


def fit_rotations(joints: np.ndarray, rest: np.ndarray = FREE_REST_JOINTS) -> np.ndarray:
    """(T, 22, 3) measured joint positions -> (T, 22, 3, 3) local rotations (joint 0 global).
    The joints of one tree level are fitted together (their parents are done)."""
    joints = np.asarray(joints, dtype=np.float64)
    if joints.ndim != 3 or joints.shape[1:] != (NUM_JOINTS, 3):
        raise ValueError(f"joint positions must be (T, {NUM_JOINTS}, 3), got {joints.shape}")
    if not np.all(np.isfinite(joints)):
        raise ValueError("joint positions contain NaN or inf")
    t = len(joints)
    glob = np.empty((t, NUM_JOINTS, 3, 3))
    for level in LEVELS:
        chains = [j for j in level if len(CHILDREN[j]) == 1]
        for j in level:
            kids = CHILDREN[j]
            if len(kids) > 1:  # several child bones: the rotation that aligns them best
                rest_dirs = torch.from_numpy(np.broadcast_to(unit(rest[list(kids)] - rest[j]),
                                                             (t, len(kids), 3)).copy())
                data_dirs = torch.from_numpy(unit(joints[:, list(kids)] - joints[:, j:j + 1]))
                glob[:, j] = roma.rigid_vectors_registration(rest_dirs, data_dirs).numpy()
            elif not kids:  # a leaf: its parent's rotation
                glob[:, j] = glob[:, PARENTS[j]]
        if chains:  # one child bone: the parent's rotation, then the smallest swing onto the bone
            kid = [CHILDREN[j][0] for j in chains]
            parents = [PARENTS[j] for j in chains]
            g_parent = glob[:, parents]  # the pelvis, the only joint without a parent, has three children
            posed_rest = np.einsum("tnij,nj->tni", g_parent, unit(rest[kid] - rest[chains]))
            glob[:, chains] = _swing(posed_rest, unit(joints[:, kid] - joints[:, chains])) @ g_parent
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
        posed = unit(np.einsum("tij,j->ti", glob[:, p], rest[c] - rest[p]))
        data = unit(joints[:, c] - joints[:, p])
        errors.append(np.degrees(np.arccos(np.clip(np.einsum("td,td->t", posed, data), -1.0, 1.0))))
    return np.stack(errors, axis=1)
