"""HistoryBuffer: live human and object streams -> a sliding history at the model's rate.

Human and object messages arrive separately; a frame is made when both carry
stamps within `tolerance` of each other. Frames are kept at the model's
frame period: faster input is decimated, slower input is filled by
interpolation, up to `max_gap`. The history restarts on a longer gap, on time
going back, and on a new object. Pure logic, no ROS: the node feeds it.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from coopdiff_core.body import FreeBody, global_rotations
from coopdiff_core.contacts import extract_contacts
from coopdiff_core.objects import ObjectTemplate
from coopdiff_core.predictor import History


@dataclass
class Frame:
    stamp: float
    joints: np.ndarray            # (22, 3)
    local_rotations: np.ndarray   # (22, 3, 3)
    object_rotation: np.ndarray   # (3, 3)
    object_translation: np.ndarray  # (3,)
    contact_regions: np.ndarray | None = None  # (V,), filled once when the frame enters the history


def _interpolate(a: Frame, b: Frame, stamp: float) -> Frame:
    w = (stamp - a.stamp) / (b.stamp - a.stamp)
    rots = Rotation.from_matrix(np.concatenate([a.local_rotations, b.local_rotations, a.object_rotation[None],
                                                b.object_rotation[None]]))
    n = len(a.local_rotations)

    def slerp(i, j):
        return Slerp([0.0, 1.0], Rotation.concatenate([rots[i], rots[j]]))(w).as_matrix()

    local = np.stack([slerp(k, n + k) for k in range(n)])
    return Frame(stamp, (1 - w) * a.joints + w * b.joints, local, slerp(2 * n, 2 * n + 1),
                 (1 - w) * a.object_translation + w * b.object_translation)


class HistoryBuffer:
    def __init__(self, past: int, fps: float, tolerance: float = 0.01, max_gap: float = 0.2, pending: int = 30,
                 body=None):
        self.past, self.period = past, 1.0 / fps
        self.tolerance, self.max_gap = tolerance, max_gap
        self.frames: deque[Frame] = deque(maxlen=past)
        self._humans: deque = deque(maxlen=pending)   # (stamp, joints, local rotations) not yet paired
        self._objects: deque = deque(maxlen=pending)  # (stamp, rotation, translation)
        self.template: ObjectTemplate | None = None
        self.body = body or FreeBody()
        self.last_reset_reason = "started"
        self.resets = 0

    # ---------------------------------------------------------------- input
    def set_template(self, template: ObjectTemplate) -> None:
        """A different object restarts the history (its contacts were computed against the old one)."""
        old = self.template
        if old is not None and template.name == old.name and template.vertices.shape == old.vertices.shape \
                and np.allclose(template.vertices, old.vertices):
            return
        if old is not None:
            self.reset("new object")
        self.template = template

    def add_human(self, stamp: float, joints: np.ndarray, local_rotations: np.ndarray) -> bool:
        """Returns True when a new history frame was added."""
        self._humans.append((stamp, joints, local_rotations))
        return self._pair()

    def add_object(self, stamp: float, rotation: np.ndarray, translation: np.ndarray) -> bool:
        self._objects.append((stamp, rotation, translation))
        return self._pair()

    def reset(self, reason: str) -> None:
        self.frames.clear()
        self._humans.clear()
        self._objects.clear()
        self.last_reset_reason = reason
        self.resets += 1

    # ---------------------------------------------------------------- output
    @property
    def fill(self) -> float:
        return len(self.frames) / self.past

    def ready(self) -> bool:
        return len(self.frames) == self.past and self.template is not None

    def history(self) -> History:
        f = list(self.frames)
        for frame in f:
            if frame.contact_regions is None:
                self._contacts(frame)
        return History(np.stack([x.joints for x in f]), np.stack([x.local_rotations for x in f]),
                       np.stack([x.object_rotation for x in f]), np.stack([x.object_translation for x in f]),
                       self.template, np.stack([x.contact_regions for x in f]), np.array([x.stamp for x in f]))

    @property
    def last_stamp(self) -> float | None:
        return self.frames[-1].stamp if self.frames else None

    # ---------------------------------------------------------------- pairing and resampling
    def _pair(self) -> bool:
        added = False
        while self._humans and self._objects:
            hs, os_ = self._humans[0][0], self._objects[0][0]
            if abs(hs - os_) <= self.tolerance:
                (stamp, joints, local), (_, rot, trans) = self._humans.popleft(), self._objects.popleft()
                added |= self._accept(Frame(stamp, joints, local, rot, trans))
            elif hs < os_:
                self._humans.popleft()   # no object pose this close to it will come
            else:
                self._objects.popleft()
        return added

    def _contacts(self, frame: Frame) -> None:
        """Contacts are computed once per frame, not at every prediction."""
        # the body surface is posed on the joints as received (measured joints keep the subject's bones)
        posed = self.template.posed(frame.object_rotation[None], frame.object_translation[None])
        frame.contact_regions = extract_contacts(self.body, frame.joints[None],
                                                 global_rotations(frame.local_rotations[None]), posed)[0]

    def _append(self, frame: Frame) -> None:
        if self.template is not None:  # else later, once the object's shape is known
            self._contacts(frame)
        self.frames.append(frame)

    def _accept(self, frame: Frame) -> bool:
        last = self.frames[-1] if self.frames else None
        if last is not None:
            dt = frame.stamp - last.stamp
            if dt <= 0:
                self.reset("time went back" if dt < 0 else "repeated stamp")
            elif dt > self.max_gap:
                self.reset(f"gap of {dt:.3f} s")
            elif dt < self.period - self.tolerance:
                return False  # faster than the model's rate: decimate
            else:
                t = last.stamp + self.period
                while t < frame.stamp - self.tolerance:  # slower input: fill the model's frames in between
                    self._append(_interpolate(last, frame, t))
                    t += self.period
        self._append(frame)
        return True
