"""Calibrated regions around a published prediction: per future frame, a radius per body joint and one for
the object's centre, that hold the true position with probability at least `coverage` (split conformal
prediction, normalised by each window's expected error).

Calibration (`calibrate`), on windows of people and objects the model has not seen (the cross-group
validation split), in two halves. On the first, each future frame f gets a linear scale of the error in
the history's motion: scale_f(m) = a_f + b_f m, where m is the last speed of the joint (or of the object)
times the time to f (`motion`), fitted by least squares (pooled over the 22 joints for the body). On the
second, each window's score at f is its error over its scale, and the radius at a new window is the
scores' conformal quantile at f times that window's scale: a still person gets a tight region, a fast one
a wide one. The quantile is the ceil((n + 1) c)-th smallest of the n scores at f, for every coverage c of
`COVERAGES`; a coverage between two of them is interpolated. Each method that can publish a part (the
model, constant velocity) has its own calibration, so that the regions switch with the fallback.
Chosen on validation (research/region_difficulty.py): the floor plus speed x time as the scale made the
regions two to three times as wide, no scale at all slightly wider on the object. The K samples' spread
is left out: it barely follows the error, and without it the regions are the same at any K.

The calibration is plain data (`to_dict`, JSON in the checkpoint's info, `info["regions"]`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

COVERAGES = tuple(round(c, 2) for c in np.arange(0.50, 0.995, 0.01))  # the calibrated levels
MIN_SCALE_M = 0.005  # the smallest expected error: a still joint or object is still uncertain by some mm


def motion(history_joints: np.ndarray, history_translation: np.ndarray, future: int,
           frame_period: float) -> tuple[np.ndarray, np.ndarray]:
    """How far each body joint and the object would move by each future frame at their last speed (metres).

    Args:
        history_joints: (T, 22, 3) the history's joint positions; its last two frames give the speeds.
        history_translation: (T, 3) the history's object centre.
        future: Tf, the future frames.
        frame_period: seconds between frames.

    Returns:
        (body (Tf, 22), object (Tf,)).
    """
    t = frame_period * np.arange(1, future + 1)
    joint_speed = np.linalg.norm(history_joints[-1] - history_joints[-2], axis=-1) / frame_period  # (22,)
    object_speed = np.linalg.norm(history_translation[-1] - history_translation[-2]) / frame_period
    return t[:, None] * joint_speed, object_speed * t


def conformal_quantiles(scores: np.ndarray) -> np.ndarray:
    """(len(COVERAGES), F) quantiles of scores (n, F): for coverage c the ceil((n + 1) c)-th smallest
    score at each frame, the largest where that rank exceeds n."""
    ordered = np.sort(scores, axis=0)
    n = len(ordered)
    ranks = [min(n, math.ceil((n + 1) * c)) - 1 for c in COVERAGES]
    return ordered[ranks]


def fit_scale(errors: np.ndarray, moved: np.ndarray) -> np.ndarray:
    """(2, F): per frame the least-squares a, b of errors (n, F, ...) against motion of the same shape,
    a at least MIN_SCALE_M and b at least 0."""
    out = np.zeros((2, errors.shape[1]))
    for f in range(errors.shape[1]):
        x, y = moved[:, f].ravel(), errors[:, f].ravel()
        a, b = np.linalg.lstsq(np.stack([np.ones_like(x), x], 1), y, rcond=None)[0]
        out[:, f] = max(a, MIN_SCALE_M), max(b, 0.0)
    return out


def _scale(fit: np.ndarray, moved: np.ndarray) -> np.ndarray:
    shape = (-1,) + (1,) * (moved.ndim - 1)
    return fit[0].reshape(shape) + fit[1].reshape(shape) * moved


@dataclass
class RegionCalibration:
    """One method's calibration.

    Args:
        body_scale, object_scale: (2, Tf) each frame's a, b of the expected error a + b m (`fit_scale`).
        body, object: (len(COVERAGES), Tf) quantiles of error / expected error.
        windows: calibration windows (both halves).
    """

    body_scale: np.ndarray
    object_scale: np.ndarray
    body: np.ndarray
    object: np.ndarray
    windows: int

    def quantile(self, part: str, coverage: float) -> np.ndarray:
        """(Tf,) the score quantile of `part` ("body" or "object") at `coverage`, interpolated."""
        if not COVERAGES[0] <= coverage <= COVERAGES[-1]:
            raise ValueError(f"coverage must be in [{COVERAGES[0]}, {COVERAGES[-1]}], got {coverage}")
        table = getattr(self, part)
        return np.array([np.interp(coverage, COVERAGES, table[:, f]) for f in range(table.shape[1])])

    def radius(self, part: str, moved: np.ndarray, coverage: float) -> np.ndarray:
        """`part`'s radius (metres) at `coverage` of one history's motion of it: body (Tf, 22) -> (Tf, 22),
        object (Tf,) -> (Tf,)."""
        q = self.quantile(part, coverage)
        return (q[:, None] if part == "body" else q) * _scale(getattr(self, f"{part}_scale"), moved)

    def radii(self, body_motion: np.ndarray, object_motion: np.ndarray,
              coverage: float) -> tuple[np.ndarray, np.ndarray]:
        """(joint radius (Tf, 22), object radius (Tf,)), metres, at `coverage`, of one history's `motion`."""
        return self.radius("body", body_motion, coverage), self.radius("object", object_motion, coverage)

    def to_dict(self) -> dict:
        return {"coverages": list(COVERAGES), "windows": self.windows,
                **{k: np.round(getattr(self, k), 6).tolist() for k in ("body_scale", "object_scale", "body", "object")}}

    @classmethod
    def from_dict(cls, data: dict) -> "RegionCalibration":
        if [round(c, 2) for c in data["coverages"]] != list(COVERAGES):
            raise ValueError("region calibration of other coverage levels")
        return cls(*(np.asarray(data[k], float) for k in ("body_scale", "object_scale", "body", "object")),
                   int(data["windows"]))


def calibrate(body_errors: np.ndarray, object_errors: np.ndarray, body_motion: np.ndarray,
              object_motion: np.ndarray) -> RegionCalibration:
    """The calibration of one method from its errors on calibration windows: the scale fitted on the
    even windows, the quantiles taken on the odd ones.

    Args:
        body_errors: (n, Tf, 22) joint errors, metres.
        object_errors: (n, Tf) object centre errors, metres.
        body_motion: (n, Tf, 22), object_motion: (n, Tf): the windows' `motion`.
    """
    n = len(body_errors)
    if n < 20:
        raise ValueError(f"{n} calibration windows: too few for a region (at least 20)")
    fit, cal = slice(0, None, 2), slice(1, None, 2)
    body_scale, object_scale = fit_scale(body_errors[fit], body_motion[fit]), fit_scale(object_errors[fit],
                                                                                         object_motion[fit])
    body_scores = body_errors[cal] / _scale(body_scale, body_motion[cal].transpose(1, 0, 2)).transpose(1, 0, 2)
    object_scores = object_errors[cal] / _scale(object_scale, object_motion[cal].T).T
    # pooled over joints: the quantile at f covers the joints of a window together
    body_scores = body_scores.transpose(0, 2, 1).reshape(-1, body_scores.shape[1])
    return RegionCalibration(body_scale, object_scale, conformal_quantiles(body_scores),
                             conformal_quantiles(object_scores), n)


def coverage_and_radius(body_errors: np.ndarray, object_errors: np.ndarray, joint_radius: np.ndarray,
                        object_radius: np.ndarray) -> dict:
    """Per future frame: the share of joints (pooled over windows) and of objects inside their regions,
    and the mean radius in mm.

    Args:
        body_errors: (n, Tf, 22); object_errors: (n, Tf); joint_radius: (n, Tf, 22); object_radius: (n, Tf).
    """
    return {"coverage": {"body": np.mean(body_errors <= joint_radius, axis=(0, 2)).round(4).tolist(),
                         "object": np.mean(object_errors <= object_radius, axis=0).round(4).tolist()},
            "radius_mm": {"body": (1000 * joint_radius.mean(axis=(0, 2))).round(1).tolist(),
                          "object": (1000 * object_radius.mean(axis=0)).round(1).tolist()}}
