"""Calibrated regions around a published prediction: per future frame, a radius per body joint and one for
the object's centre, that hold the true position with probability at least `coverage` (split conformal
prediction, normalised by each window's difficulty).

Calibration (`calibrate`): on windows of people and objects the model has not seen (the cross-group
validation split), each future frame f's score of a body joint is its error divided by the window's
difficulty at f (`difficulty`); the object's likewise. The radius at a new window is the score's
conformal quantile at f times that window's difficulty at f: easy windows get tight regions, hard ones
wide. The quantile is the ceil((n + 1) c)-th smallest of the n scores at f (pooled over the 22 joints for
the body), for every coverage c of `COVERAGES`; a coverage between two of them is interpolated. Each
method that can publish a part (the model, constant velocity) has its own calibration, so that the regions
switch with the fallback.

The difficulty of a window at future frame f, in metres, per body joint and for the object: a floor plus
the history's last speed of that joint (or of the object) times the time to f. A joint or an object that
moves fast is harder to place. The K samples' spread is left out: it barely follows the error (their bodies
share one prior), and leaving it out makes the regions the same at any K.

The calibration is plain data (`to_dict`, JSON in the checkpoint's info, `info["regions"]`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

COVERAGES = tuple(round(c, 2) for c in np.arange(0.50, 0.995, 0.01))  # the calibrated levels
FLOOR_M = 0.02  # the difficulty's floor: a still person or object is still uncertain by a few cm


def difficulty(history_joints: np.ndarray, history_translation: np.ndarray, future: int,
               frame_period: float) -> tuple[np.ndarray, np.ndarray]:
    """The body's and the object's difficulty (metres) at each future frame of one history.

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
    return FLOOR_M + t[:, None] * joint_speed, FLOOR_M + object_speed * t


def conformal_quantiles(scores: np.ndarray) -> np.ndarray:
    """(len(COVERAGES), F) quantiles of scores (n, F): for coverage c the ceil((n + 1) c)-th smallest
    score at each frame, the largest where that rank exceeds n."""
    ordered = np.sort(scores, axis=0)
    n = len(ordered)
    ranks = [min(n, math.ceil((n + 1) * c)) - 1 for c in COVERAGES]
    return ordered[ranks]


@dataclass
class RegionCalibration:
    """One method's calibrated score quantiles.

    Args:
        body: (len(COVERAGES), Tf) quantiles of body joint error / difficulty.
        object: (len(COVERAGES), Tf) quantiles of object centre error / difficulty.
        windows: calibration windows.
    """

    body: np.ndarray
    object: np.ndarray
    windows: int

    def quantile(self, part: str, coverage: float) -> np.ndarray:
        """(Tf,) the score quantile of `part` ("body" or "object") at `coverage`, interpolated."""
        if not COVERAGES[0] <= coverage <= COVERAGES[-1]:
            raise ValueError(f"coverage must be in [{COVERAGES[0]}, {COVERAGES[-1]}], got {coverage}")
        table = getattr(self, part)
        return np.array([np.interp(coverage, COVERAGES, table[:, f]) for f in range(table.shape[1])])

    def radii(self, body_difficulty: np.ndarray, object_difficulty: np.ndarray,
              coverage: float) -> tuple[np.ndarray, np.ndarray]:
        """(joint radius (Tf, 22), object radius (Tf,)), metres, at `coverage`, of difficulties (Tf, 22)
        and (Tf,)."""
        return (self.quantile("body", coverage)[:, None] * body_difficulty,
                self.quantile("object", coverage) * object_difficulty)

    def to_dict(self) -> dict:
        return {"coverages": list(COVERAGES), "body": np.round(self.body, 6).tolist(),
                "object": np.round(self.object, 6).tolist(), "windows": self.windows}

    @classmethod
    def from_dict(cls, data: dict) -> "RegionCalibration":
        if [round(c, 2) for c in data["coverages"]] != list(COVERAGES):
            raise ValueError("region calibration of other coverage levels")
        return cls(np.asarray(data["body"], float), np.asarray(data["object"], float), int(data["windows"]))


def calibrate(body_errors: np.ndarray, object_errors: np.ndarray, body_difficulty: np.ndarray,
              object_difficulty: np.ndarray) -> RegionCalibration:
    """The calibration of one method from its errors on calibration windows.

    Args:
        body_errors: (n, Tf, 22) joint errors, metres.
        object_errors: (n, Tf) object centre errors, metres.
        body_difficulty: (n, Tf, 22), object_difficulty: (n, Tf): the windows' `difficulty`.
    """
    n = len(body_errors)
    if n < 10:
        raise ValueError(f"{n} calibration windows: too few for a region")
    # pooled over joints: the quantile at f covers the joints of a window together
    body_scores = (body_errors / body_difficulty).transpose(0, 2, 1).reshape(n * 22, -1)
    return RegionCalibration(conformal_quantiles(body_scores), conformal_quantiles(object_errors / object_difficulty),
                             n)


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
