"""The live pipeline, without ROS: what the anticipator node runs between its subscriptions and its publishers.

`InputGate` takes each incoming human pose, object pose, mesh and object name: it checks stamps,
frames, jumps and joint confidence, drops what cannot be used (counted, with its reason) and keeps the
history. `GuardedPredictor` predicts a history with the model and constant velocity beside it, publishes
the fallback's choice of the two, and scores each prediction once its future has been seen. The node
(coopdiff_ros.anticipator) only moves messages in and out of these two; `coopdiff-evaluate --methods
guarded` runs the same `GuardedPredictor` over recorded streams.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass
from typing import Callable

import numpy as np

from coopdiff_core.body import NUM_JOINTS
from coopdiff_core.history import HistoryBuffer
from coopdiff_core.io.messages import template_from_mesh_cdr
from coopdiff_core.predictor import History, Prediction, Predictor
from coopdiff_core.quality import PART_ERRORS, ConstantVelocityParts, Fallback, QualityMonitor, combined
from coopdiff_core.skeleton_fit import fit_rotations
from coopdiff_core.skeletons import Skeleton

STALE_INPUT_S = 1.0   # no input for this long (wall clock): the status says so
THROTTLE_S = 5.0      # at most one log line per cause this often

Log = Callable[[str, str], None]  # (level: "info" or "warning", message)


def problem_kind(why: str) -> str:
    """A rejection's reason without its numbers: messages of one kind share it."""
    return "".join(c for c in why if not c.isdigit())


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
        self.limits, self.clock, self._log = limits, clock, log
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
        self._last_logged: dict[tuple, float] = {}

    # ---------------------------------------------------------------- notes
    def note(self, level: str, text: str, cause: tuple | None = None) -> None:
        """Log `text`, at most once per THROTTLE_S for its `cause` (the text without numbers by default)."""
        cause = cause or (level, problem_kind(text))
        now = time.monotonic()
        if now - self._last_logged.get(cause, -np.inf) >= THROTTLE_S:
            self._last_logged[cause] = now
            self._log(level, text)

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


@dataclass
class Step:
    """One history's predictions: what was published, and what it was made of."""

    history: History
    published: Prediction
    model: Prediction
    cv: Prediction | None            # None when skipped: the worker was behind and the model's was published
    parts: ConstantVelocityParts     # the parts constant velocity gave
    unsupported: list[int]           # contact regions of the history the model did not learn


class GuardedPredictor:
    """The model with constant velocity beside it, the quality monitor and the fallback, in one order.

    For each history: the fallback chooses by what it has scored so far, the model and constant
    velocity predict, the choice is published (`predict`); then the frames the history brings score
    the earlier predictions they complete, and the fallback updates for the next one (`assess`).

    Args:
        predictor: the model (or a baseline).
        fallback: the switch between the model and constant velocity (`quality.Fallback`).
        window_s: stream seconds of scored predictions the running means cover.
        horizon: future frames per prediction; None or the model's own: one prediction, longer: a rollout.
    """

    def __init__(self, predictor: Predictor, fallback: Fallback, window_s: float, horizon: int | None = None):
        self.predictor, self.fallback = predictor, fallback
        # deterministic, so one sample: it is scored beside the model and published under fallback
        self.cv = Predictor.baseline("constant_velocity", predictor.cfg)
        self.monitor = QualityMonitor(predictor.cfg, window_s)
        self.horizon = horizon or predictor.cfg.future
        self.unsupported: list[int] = []  # of the last history
        # what gave the last published body and object
        self.method = self.object_method = "constant_velocity" if fallback.mode == "always" else predictor.name
        self.quality: dict | None = None  # the monitor's summary after the last `assess` that made one
        self.scoring_skipped = 0
        self._seen_resets = 0

    @property
    def rolls_out(self) -> bool:
        return self.horizon != self.predictor.cfg.future

    def predict(self, history: History, behind: Callable[[], bool] = lambda: False) -> Step:
        """Predict `history` and choose what to publish. When `behind()` (a newer history waits) after the
        model's prediction, constant velocity's is made only if it is published, and nothing is scored."""
        window = self.predictor.history_window(history)  # one canonical window for all three
        parts, unsupported = self.fallback.choose(window["contact_labels"])
        model = self._predict(self.predictor, history, window)
        cv = self._predict(self.cv, history, window) if parts.any or not behind() else None
        return self._published(history, parts, unsupported, model, cv)

    def choose(self, history: History, contact_labels: np.ndarray, model: Prediction, cv: Prediction) -> Step:
        """`predict` for predictions already made (batched: offline evaluation)."""
        parts, unsupported = self.fallback.choose(contact_labels)
        return self._published(history, parts, unsupported, model, cv)

    def _published(self, history, parts, unsupported, model, cv) -> Step:
        self.method, self.object_method = ("constant_velocity" if on_cv else self.predictor.name
                                           for on_cv in (parts.body, parts.object))
        self.unsupported = unsupported
        return Step(history, combined(parts, model, cv, self.predictor, history.template), model, cv, parts,
                    unsupported)

    def _predict(self, predictor: Predictor, history: History, window: dict) -> Prediction:
        return predictor.rollout(history, self.horizon) if self.rolls_out else predictor.predict(history, window)

    def assess(self, step: Step, resets: int = 0, summarise: bool = True) -> list[str]:
        """Score the predictions this history's frames complete, update the fallback for the next
        prediction and keep this one (the model's own horizon only; not without constant velocity's)
        until its future is seen. `resets`: the history's restart count (a restart drops pending futures).
        Returns a line for each part the fallback switched; with `summarise`, `quality` is brought up to date."""
        if resets != self._seen_resets:
            self._seen_resets = resets
            self.monitor.reset()
        was = self.fallback.active
        self.monitor.observe_history(step.history)
        if not self.rolls_out:
            if step.cv is None:
                self.scoring_skipped += 1
            else:
                self.monitor.submit(step.history, step.model, step.cv)
        now = self.fallback.update(float(step.history.stamps[-1]), self.monitor.scores)
        switched = [part for part in PART_ERRORS if getattr(now, part) != getattr(was, part)]
        if summarise or switched:
            self.quality = self.monitor.summary()
        return [self._switch_line(part, getattr(now, part)) for part in switched]

    def _switch_line(self, part: str, on: bool) -> str:
        error, q = PART_ERRORS[part], self.quality
        return (f"fallback {'on' if on else 'off'} for the {part}: publishing "
                f"{'constant velocity' if on else 'the model'}'s {part} ({error} over the window: the model "
                f"{q[f'model_{error}']:.0f} against {q[f'cv_{error}']:.0f} for constant velocity; the switch judged "
                f"the predictions since the part's last switch)")

    def problem(self) -> tuple[bool, str] | None:
        """(whether it is a warning, what) when constant velocity gives a part, or None."""
        active, unproven = self.fallback.active, self.fallback.unproven
        auto = self.fallback.mode == "auto"
        worse = " and ".join(p for p in PART_ERRORS if auto and getattr(active, p) and p not in unproven)
        if worse:
            return True, (f"the model scores worse than constant velocity on the {worse}: "
                          f"publishing constant velocity's {worse}")
        if self.unsupported:
            return True, ("contact outside the model's training (" + self.fallback.support.describe(
                self.unsupported) + "): publishing constant velocity's object")
        if auto and unproven:
            return False, (f"publishing constant velocity's {' and '.join(unproven)} until the model "
                           f"has been scored better on it")
        return None
