"""What a robot's body tracker would have given for a history, for the evaluation.

`TrackedInput.history` turns a clip's history into tracker input and back into
what the node would make of it: the 22 body joints in the tracker's skeleton
(`Skeleton.from_body`), Gaussian noise on every joint, a share of the joints
dropped at random per frame, then mapped onto the body joints frame by frame
with the node's filling (`Skeleton.to_body`), and joint rotations fitted to
the positions (`skeleton_fit`), as the node does for a pose without them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from coopdiff_core.predictor import History
from coopdiff_core.skeleton_fit import fit_rotations
from coopdiff_core.skeletons import SKELETONS, Skeleton

INPUTS = ("full", "positions")


@dataclass(frozen=True)
class TrackedInput:
    input: str = "full"       # full: positions and rotations as recorded; positions: rotations fitted
    skeleton: str = "smplh"   # the tracker's layout (skeletons.SKELETONS)
    noise_m: float = 0.0      # standard deviation of the noise on every joint, metres
    missing: float = 0.0      # share of joints dropped per frame
    seed: int = 0

    def __post_init__(self):
        if self.input not in INPUTS:
            raise ValueError(f"unknown input '{self.input}', expected one of {', '.join(INPUTS)}")
        if self.skeleton not in SKELETONS:
            raise ValueError(f"unknown skeleton '{self.skeleton}', expected one of {', '.join(SKELETONS)}")
        if self.skeleton != "smplh" and self.input == "full":
            raise ValueError(f"a {self.skeleton} tracker gives joint positions only: use input positions")
        if (self.noise_m or self.missing) and self.input == "full":
            raise ValueError("noise and missing joints apply to tracked positions: use input positions")
        if not (self.noise_m >= 0 and 0 <= self.missing < 1):
            raise ValueError(f"noise must be >= 0 and missing in [0, 1), got {self.noise_m} and {self.missing}")

    @property
    def changes_input(self) -> bool:
        return self.input != "full"

    def history(self, history: History) -> History:
        """The history as the node would hold it after this tracker (the same history when `full`).
        Each history gets its own noise, from the seed and its last stamp."""
        if not self.changes_input:
            return history
        skeleton = Skeleton(self.skeleton)
        key = 0 if history.stamps is None else int(round(float(history.stamps[-1]) * 1e6))
        rng = np.random.default_rng([self.seed, key])
        tracked = skeleton.from_body(history.joints)
        tracked = tracked + rng.normal(0.0, self.noise_m, tracked.shape) if self.noise_m else tracked
        tracked[rng.random(tracked.shape[:2]) < self.missing] = np.nan
        joints, previous = [], None
        for frame in tracked:
            body, _, _ = skeleton.to_body(frame, previous=previous)
            joints.append(body if np.isfinite(body).all() else previous)  # nothing usable: hold the last
            previous = joints[-1]
        first = next((j for j in joints if j is not None), None)
        if first is None:
            raise ValueError("no usable joint in any frame of the history")
        joints = np.stack([first if j is None else j for j in joints])  # leading unusable frames: the first usable
        return replace(history, joints=joints, local_rotations=fit_rotations(joints), contact_regions=None)
