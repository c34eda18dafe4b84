"""The input gate: each incoming human pose, object pose, mesh and object name is checked (stamps, frames,
jumps, joint confidence), dropped with a counted reason when it cannot be used, or kept in the history."""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass
from typing import Callable

import numpy as np

from coopdiff_core.body import NUM_JOINTS
from coopdiff_core.history import HistoryBuffer
from coopdiff_core.io.messages import template_from_mesh_cdr
from coopdiff_core.skeleton_fit import fit_rotations
from coopdiff_core.skeletons import Skeleton

STALE_INPUT_S = 1.0   # no input for this long (wall clock): the status says so
THROTTLE_S = 5.0      # at most one log line per cause this often

Log = Callable[[str, str], None]  # (level: "info", "warning" or "error", message)


def problem_kind(why: str) -> str:
    """A rejection's reason without its numbers: messages of one kind share it."""
    return "".join(c for c in why if not c.isdigit())


class ThrottledLog:
    """`log`, saying each cause at most once per THROTTLE_S (a bad stream must not flood the log).

    Args:
        log: where lines go, (level, text).
    """

    def __init__(self, log: Log):
        self._log = log
        self._last_logged: dict[tuple, float] = {}

    def __call__(self, level: str, text: str, cause: tuple | None = None) -> None:
        """Log `text` unless its `cause` (by default the text without numbers) was logged within THROTTLE_S."""
        cause = cause or (level, problem_kind(text))
        now = time.monotonic()
        if now - self._last_logged.get(cause, -np.inf) >= THROTTLE_S:
            self._last_logged[cause] = now
            self._log(level, text)


@dataclass(frozen=True)
class GateLimits:
    """What the input gate accepts; the node parameters of the same names (coopdiff_ros.parameters)."""

    stamp_tolerance: float = 0.010
    max_gap: float = 0.2
    max_future: float = 1.0
    max_human_speed: float = 10.0
    max_object_speed: float = 20.0
    min_joint_confidence: float = 0.0
    min_usable_joints: int = 8

    @classmethod
    def from_parameters(cls, p: dict) -> "GateLimits":
        return cls(**{name: p[name] for name in cls.__dataclass_fields__})


class InputGate:
    """Incoming poses, meshes and object names -> the history (`buffer`), or a counted rejection.

    Args:
        past: history frames the model reads.
        fps: the model's frame rate.
        limits: what is accepted (`GateLimits`).
        skeleton: the HumanPose layout (`coopdiff_core.skeletons.Skeleton`).
        clock: the receiver's clock in seconds, for stamps too far ahead; None while it follows the stamps
            (simulated time), when no stamp can be ahead of it.
        log: where notes go, ("info" | "warning", text); each kind of note at most once per THROTTLE_S.
    """

    def __init__(self, past: int, fps: float, limits: GateLimits = GateLimits(), skeleton: Skeleton | None = None,
                 clock: Callable[[], float | None] = lambda: None, log: Log = lambda level, text: None):
        self.limits, self.clock = limits, clock
        self.note = ThrottledLog(log)
        self.skeleton = skeleton or Skeleton("smplh")
        self.buffer = HistoryBuffer(past, fps, limits.stamp_tolerance, limits.max_gap)
        self.counts = {"rejected": 0, "undecodable": 0, "mixed_frames": 0, "jumps": 0, "unseen_joints": 0}
        self.object_id, self.id_received = "object", False
        self.mesh_raw: bytes | None = None  # the latest usable mesh, serialised
        self.input_frame = "world"
        self._human_frame: str | None = None
        self._last_human: tuple | None = None    # (pelvis, stamp) of the last accepted pose
        self._last_joints: np.ndarray | None = None  # its 22 joints, to fill joints the next pose lacks
        self._last_object: tuple | None = None   # (translation, stamp)
        self._recent_rejections: deque = deque(maxlen=200)  # (wall time, message type, why)
        self._arrivals = {"HumanPose": deque(maxlen=300), "PoseStamped": deque(maxlen=300)}  # wall times
        self._accepted: dict[str, float] = {}  # message type -> wall time of the last usable one

    # ---------------------------------------------------------------- notes
    def reject(self, what: str, why: str, counter: str = "rejected") -> bool:
        """Count and log a dropped message (`what`: its type); False, as no frame was made."""
        self.counts[counter] += 1
        self._recent_rejections.append((time.monotonic(), what, why))
        self.note("warning", f"dropped {what}: {why}", (what, problem_kind(why)))
        return False

    def arrived(self, what: str) -> None:
        """A message of type `what` came in, usable or not (call before converting it)."""
        self._arrivals[what].append(time.monotonic())

    # ---------------------------------------------------------------- input
    def human(self, stamp: float, frame: str, arrays: dict) -> bool:
        """A human pose (`coopdiff_core.io.messages.tracked_pose_arrays` of a HumanPose, in `skeleton`'s
        layout); True when it completes a new history frame."""
        try:
            joints, usable, unseen = self.skeleton.to_body(arrays["positions"], arrays["confidence"],
                                                           self.limits.min_joint_confidence, self._last_joints)
        except ValueError as exc:
            return self.reject("HumanPose", str(exc))
        if usable < self.limits.min_usable_joints:
            return self.reject("HumanPose", f"{usable} usable body joints of {NUM_JOINTS} (the others NaN, inf or "
                                            f"under min_joint_confidence), fewer than min_usable_joints "
                                            f"({self.limits.min_usable_joints})")
        problem = self._stamp_problem(stamp, self._last_human[1] if self._last_human else None)
        if problem:
            return self.reject("HumanPose", problem)
        self.counts["unseen_joints"] += unseen
        rotations = arrays["local_rotations"]
        if rotations is None:  # positions only: rotations fitted on the built-in skeleton
            rotations = fit_rotations(joints[None])[0]
        if self._human_frame is not None and frame != self._human_frame:  # the whole scene moved frames
            self.buffer.reset(f"human frame changed to '{frame}'")
            self._last_object = None
        self._human_frame = self.input_frame = frame
        self._jumped("human", joints[0], stamp, self._last_human, self.limits.max_human_speed)
        self._accepted["HumanPose"] = time.monotonic()
        self._last_human, self._last_joints = (joints[0], stamp), joints
        if self.buffer.add_human(stamp, joints, rotations):
            return True
        if "PoseStamped" not in self._accepted:
            self.note("info", "waiting for hoi/object/pose")
        return False

    def object(self, stamp: float, frame: str, rotation: np.ndarray, translation: np.ndarray) -> bool:
        """An object pose; True when it completes a new history frame."""
        if not np.all(np.isfinite(translation)):
            return self.reject("PoseStamped", "position is not finite")
        if self._human_frame is not None and frame != self._human_frame:
            return self.reject("PoseStamped", f"its frame '{frame}' is not the human pose's '{self._human_frame}'",
                               "mixed_frames")
        last_human = self._last_human[1] if self._last_human else None
        if last_human is not None and stamp - last_human > self.limits.max_gap:
            # far ahead of the person: it would hold back every pairing until the humans caught up
            return self.reject("PoseStamped", f"stamp {stamp:.3f} s is {stamp - last_human:.1f} s ahead of the "
                                              f"human poses (max_gap {self.limits.max_gap:g} s)")
        problem = self._stamp_problem(stamp, self._last_object[1] if self._last_object else None)
        if problem:
            return self.reject("PoseStamped", problem)
        self._jumped("object", translation, stamp, self._last_object, self.limits.max_object_speed)
        self._accepted["PoseStamped"] = time.monotonic()
        self._last_object = (translation, stamp)
        return self.buffer.add_object(stamp, rotation, translation)

    def mesh(self, raw: bytes) -> bool:
        """A serialised shape_msgs/Mesh; True when poses that came before it complete a history now."""
        try:
            template = template_from_mesh_cdr(self.object_id, raw)
        except ValueError as exc:
            return self.reject("Mesh", str(exc))
        self.buffer.set_template(template)
        self.mesh_raw = raw
        return self.buffer.ready()

    def name_object(self, name: str) -> None:
        """The object's name (hoi/object/id). The first names the mesh already held; a later one is
        another object and restarts the history."""
        if name == self.object_id:
            return
        first_id = not self.id_received
        self.object_id, self.id_received = name, True
        if self.buffer.template is None:
            return
        if first_id:
            self.buffer.template.name = name
        elif self.mesh_raw is not None:
            self.buffer.set_template(template_from_mesh_cdr(name, self.mesh_raw))

    def _stamp_problem(self, stamp: float, last: float | None) -> str | None:
        """Why a stream's stamp cannot be used, or None; a stamp far behind the last restarts the history."""
        now = self.clock()
        if now is not None and stamp - now > self.limits.max_future:
            return f"stamp {stamp:.3f} s is {stamp - now:.1f} s ahead of the node's clock (max_future)"
        if last is not None and stamp <= last:
            if last - stamp <= self.limits.max_gap:
                return f"stamp {stamp:.3f} s is not after {last:.3f} s"
            self.buffer.reset("time jumped back")
            self.note("info", f"time jumped back to {stamp:.3f} s: history restarted")
        return None

    def _jumped(self, what: str, position: np.ndarray, stamp: float, last: tuple | None, speed: float) -> bool:
        """A move faster than `speed` m/s since the stream's last message restarts the history."""
        if last is None or stamp <= last[1]:
            return False
        moved = float(np.linalg.norm(position - last[0]))
        if moved <= speed * (stamp - last[1]):
            return False
        self.counts["jumps"] += 1
        self.buffer.reset(f"{what} jumped {moved:.2f} m")
        self.note("warning", f"{what} jumped {moved:.2f} m in {stamp - last[1]:.3f} s (faster than {speed:g} m/s): "
                             "history restarted", ("jump", what))
        return True

    # ---------------------------------------------------------------- status
    def _rejected_lately(self, what: str) -> str:
        """'rejected 30 of the last 30 HumanPose messages: <the commonest reason>' over STALE_INPUT_S."""
        since = time.monotonic() - STALE_INPUT_S
        arrived = sum(1 for t in self._arrivals[what] if t >= since)
        reasons = [why for t, w, why in self._recent_rejections if w == what and t >= since]
        if not reasons:
            return f"none of the last {arrived} {what} messages was usable"
        kinds = [problem_kind(why) for why in reasons]
        commonest = reasons[kinds.index(max(set(kinds), key=kinds.count))]
        return f"rejected {len(reasons)} of the last {arrived} {what} messages: {commonest}"

    def problem(self) -> str | None:
        """What keeps the input from making histories now, or None."""
        now = time.monotonic()
        for what, topic in (("HumanPose", "hoi/human/pose"), ("PoseStamped", "hoi/object/pose")):
            arrivals, accepted = self._arrivals[what], self._accepted.get(what)
            if not arrivals:
                return f"waiting for {topic}"
            if now - arrivals[-1] > STALE_INPUT_S:
                return f"nothing on {topic} for {now - arrivals[-1]:.1f} s: predictions stopped"
            if accepted is None or now - accepted > STALE_INPUT_S:
                since = f"for {now - accepted:.1f} s" if accepted is not None else "yet"
                return f"no usable {what} {since}: {self._rejected_lately(what)}"
            if what == "HumanPose" and self.buffer.template is None:
                return "waiting for the object mesh"
        return None
