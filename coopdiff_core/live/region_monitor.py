"""Live coverage of the published regions, and their online adaptation (adaptive conformal inference).

Each published prediction's regions are kept until the stream has shown its whole future; then the share
of its joints (over the 22 joints and the future frames) and of its object centres that fell inside their
radii is its coverage. The running coverage over the quality window is reported (hoi/prediction/quality,
/diagnostics). Adaptive conformal inference (Gibbs and Candes, 2021) moves the coverage level the next
regions are drawn at, per part: level <- level + rate (target - covered), so that a stream unlike the
calibration's (another capture system, a person moving unlike any in training) is brought back toward
the target: regions too narrow grow, regions too wide shrink.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from coopdiff_core.quality import future_indices, trim
from coopdiff_core.regions import COVERAGES

ADAPTATION_RATE = 0.005  # per scored prediction (Gibbs and Candes' step size)


@dataclass
class Region:
    """One published prediction's regions, in the world frame."""

    stamp: float                 # of the history's last frame
    joints: np.ndarray           # (Tf, 22, 3) sample 0
    object_centre: np.ndarray    # (Tf, 3) sample 0
    joint_radius: np.ndarray     # (Tf, 22)
    object_radius: np.ndarray    # (Tf,)


class RegionScore(NamedTuple):
    stamp: float   # of the prediction's history
    body: float    # share of its joints (over joints and future frames) inside their radii
    object: float  # share of its object centres inside theirs


class RegionMonitor:
    """The published regions against the frames that follow them, and the adapted coverage levels.

    Args:
        period: seconds between frames.
        future: frames per prediction.
        window_s: stream seconds of scored regions in the running coverage.
        rate: the adaptation's step; 0: no adaptation, the levels stay at the target.
    """

    def __init__(self, period: float, future: int, window_s: float, rate: float = ADAPTATION_RATE):
        self.period, self.future, self.window_s, self.rate = period, future, window_s, rate
        self.levels = {"body": None, "object": None}  # the adapted levels; None: the target
        self.pending: dict[float, Region] = {}
        self.frames: deque = deque(maxlen=future + 5)  # (stamp, joints (22, 3), object centre (3,))
        self.scored: deque[RegionScore] = deque()

    def level(self, part: str, target: float) -> float:
        """The coverage level to draw `part`'s next region at."""
        level = self.levels[part]
        return target if level is None else level

    def submit(self, region: Region) -> None:
        self.pending[region.stamp] = region

    def reset(self) -> None:
        """The stream restarted: pending futures will never be seen."""
        self.pending.clear()
        self.frames.clear()

    def observe(self, stamp: float, joints: np.ndarray, object_centre: np.ndarray, target: float) -> None:
        """A newly observed frame: score the regions it completes and adapt the levels toward `target`."""
        if self.frames and stamp <= self.frames[-1][0]:
            return
        self.frames.append((stamp, joints, object_centre))
        for first in sorted(self.pending):
            if stamp < first + self.future * self.period - self.period / 4:
                break
            region = self.pending.pop(first)
            seen = self._future(first)
            if seen is None:
                continue
            truth_joints, truth_object = seen
            body = float(np.mean(np.linalg.norm(region.joints - truth_joints, axis=-1) <= region.joint_radius))
            obj = float(np.mean(np.linalg.norm(region.object_centre - truth_object, axis=-1) <= region.object_radius))
            self.scored.append(RegionScore(first, body, obj))
            for part, covered in (("body", body), ("object", obj)):
                if self.rate:
                    level = self.level(part, target) + self.rate * (target - covered)
                    self.levels[part] = float(np.clip(level, COVERAGES[0], COVERAGES[-1]))
        trim(self.scored, self.window_s)

    def observe_history(self, stamps, joints, object_translation, target: float) -> None:
        for i, stamp in enumerate(stamps):
            self.observe(float(stamp), joints[i], object_translation[i], target)

    def restart_adaptation(self) -> None:
        """A new target (the `coverage` parameter): the levels start again from it."""
        self.levels = {"body": None, "object": None}

    def coverage(self) -> dict:
        """The running coverage over the window, per part (NaN before any), and the regions scored."""
        if not self.scored:
            return {"region_coverage_body": float("nan"), "region_coverage_object": float("nan"), "regions_scored": 0}
        body, obj = np.mean([s.body for s in self.scored]), np.mean([s.object for s in self.scored])
        return {"region_coverage_body": float(body), "region_coverage_object": float(obj),
                "regions_scored": len(self.scored)}

    def _future(self, first: float) -> tuple[np.ndarray, np.ndarray] | None:
        indices = future_indices(np.array([f[0] for f in self.frames]), first, self.future, self.period)
        if indices is None:
            return None
        return np.array([self.frames[i][1] for i in indices]), np.array([self.frames[i][2] for i in indices])
