"""Rotations, rigid transforms and the canonical window frame.

Every rotation function is batched over leading dimensions and accepts either
numpy arrays (computed with scipy) or torch tensors (computed with roma, so
gradients flow). Quaternions are (x, y, z, w), as in ROS, scipy and roma.
6D rotations are the first two columns of the rotation matrix, column-major:
(r00, r10, r20, r01, r11, r21) (Zhou et al. 2019, as InterDiff uses).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import roma
import torch
from scipy.spatial.transform import Rotation

UP = np.array([0.0, 0.0, 1.0])  # REP-103: z up


def unit(v: np.ndarray) -> np.ndarray:
    """Vectors (..., 3) scaled to length 1 (a zero vector stays zero)."""
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)


def _scipy_apply(fn, x: np.ndarray, in_tail: tuple, out_tail: tuple) -> np.ndarray:
    """Run a scipy Rotation conversion over arbitrary leading dimensions."""
    x = np.asarray(x, dtype=np.float64)
    lead = x.shape[: x.ndim - len(in_tail)]
    if x.shape[x.ndim - len(in_tail):] != in_tail:
        raise ValueError(f"expected trailing shape {in_tail}, got {x.shape}")
    flat = x.reshape((-1,) + in_tail)
    out = fn(flat) if flat.shape[0] else np.zeros((0,) + out_tail)
    return out.reshape(lead + out_tail)


def axis_angle_to_matrix(aa):
    if isinstance(aa, torch.Tensor):
        return roma.rotvec_to_rotmat(aa)
    return _scipy_apply(lambda v: Rotation.from_rotvec(v).as_matrix(), aa, (3,), (3, 3))


def matrix_to_axis_angle(m):
    if isinstance(m, torch.Tensor):
        return roma.rotmat_to_rotvec(m)
    return _scipy_apply(lambda v: Rotation.from_matrix(v).as_rotvec(), m, (3, 3), (3,))


def matrix_to_quaternion(m):
    if isinstance(m, torch.Tensor):
        return roma.rotmat_to_unitquat(m)
    return _scipy_apply(lambda v: Rotation.from_matrix(v).as_quat(), m, (3, 3), (4,))


def quaternion_to_matrix(q):
    if isinstance(q, torch.Tensor):
        return roma.unitquat_to_rotmat(roma.quat_normalize(q))
    return _scipy_apply(lambda v: Rotation.from_quat(v).as_matrix(), q, (4,), (3, 3))


def axis_angle_to_quaternion(aa):
    if isinstance(aa, torch.Tensor):
        return roma.rotvec_to_unitquat(aa)
    return _scipy_apply(lambda v: Rotation.from_rotvec(v).as_quat(), aa, (3,), (4,))


def quaternion_to_axis_angle(q):
    if isinstance(q, torch.Tensor):
        return roma.unitquat_to_rotvec(roma.quat_normalize(q))
    return _scipy_apply(lambda v: Rotation.from_quat(v).as_rotvec(), q, (4,), (3,))


def matrix_to_6d(m):
    """(..., 3, 3) -> (..., 6): the first two columns."""
    cols = m[..., :, :2]
    if isinstance(m, torch.Tensor):
        return cols.transpose(-1, -2).reshape(*m.shape[:-2], 6)
    return np.swapaxes(cols, -1, -2).reshape(m.shape[:-2] + (6,))


def sixd_to_matrix(d6):
    """(..., 6) -> (..., 3, 3) by Gram-Schmidt, so any 6 numbers give a rotation."""
    if isinstance(d6, torch.Tensor):
        cols = d6.reshape(*d6.shape[:-1], 2, 3).transpose(-1, -2)
        return roma.special_gramschmidt(cols)
    d6 = np.asarray(d6, dtype=np.float64)
    a, b = d6[..., 0:3], d6[..., 3:6]
    x = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b - np.sum(x * b, axis=-1, keepdims=True) * x
    y = b / np.linalg.norm(b, axis=-1, keepdims=True)
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=-1)


def quaternion_distance_l1(q, q_ref):
    """min(|q - q_ref|_1, |q + q_ref|_1): quaternions q and -q are one rotation."""
    lib = torch if isinstance(q, torch.Tensor) else np
    minus = lib.abs(q - q_ref).sum(-1)
    plus = lib.abs(q + q_ref).sum(-1)
    return lib.minimum(minus, plus)


def yaw_rotation(yaw):
    """Rotation matrices about the z (up) axis, (...,) -> (..., 3, 3), numpy."""
    yaw = np.asarray(yaw, dtype=np.float64)
    c, s = np.cos(yaw), np.sin(yaw)
    z, o = np.zeros_like(yaw), np.ones_like(yaw)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def facing_yaw(left_hip: np.ndarray, right_hip: np.ndarray) -> np.ndarray:
    """Heading (rad about z) of the body's forward direction, from the hip joints.

    Forward is (left - right) x up: with x forward, y left, z up this is +x.
    """
    across = np.asarray(left_hip) - np.asarray(right_hip)
    forward = np.cross(across, UP)
    return np.arctan2(forward[..., 1], forward[..., 0])


def canonical_frame(pelvis: np.ndarray, left_hip: np.ndarray, right_hip: np.ndarray):
    """InterDiff's per-window frame: origin at the pelvis, yaw-only rotation that
    turns the body's facing to +x. Returns (R, t) such that x_canon = R @ (x - t).
    """
    rot = yaw_rotation(-facing_yaw(left_hip, right_hip))
    return rot, np.asarray(pelvis, dtype=np.float64).copy()


@dataclass(frozen=True)
class CanonicalFrame:
    """A window's canonical frame (`canonical_frame`) and the ways into it and back: the one
    place windows, predictions and scoring move arrays between the world and the model's frame.
    Points: x_c = (x - origin) @ rot.T; rotations (global, or a local pose's root): R_c = rot @ R."""

    rot: np.ndarray     # (3, 3)
    origin: np.ndarray  # (3,)

    @classmethod
    def of_pose(cls, pelvis: np.ndarray, left_hip: np.ndarray, right_hip: np.ndarray) -> "CanonicalFrame":
        return cls(*canonical_frame(pelvis, left_hip, right_hip))

    def points_in(self, points: np.ndarray) -> np.ndarray:
        return (np.asarray(points) - self.origin) @ self.rot.T

    def points_out(self, points: np.ndarray) -> np.ndarray:
        return np.asarray(points) @ self.rot + self.origin

    def rotations_in(self, rotations: np.ndarray) -> np.ndarray:
        return self.rot @ rotations

    def rotations_out(self, rotations: np.ndarray) -> np.ndarray:
        return self.rot.T @ rotations

    def local_in(self, local_rotations: np.ndarray) -> np.ndarray:
        """(..., 22, 3, 3) local rotations: only the root's (joint 0) is global, so only it turns."""
        out = np.array(local_rotations, dtype=np.float64)
        out[..., 0, :, :] = self.rot @ out[..., 0, :, :]
        return out

    def local_out(self, local_rotations: np.ndarray) -> np.ndarray:
        out = np.array(local_rotations, dtype=np.float64)
        out[..., 0, :, :] = self.rot.T @ out[..., 0, :, :]
        return out
