"""The `anticipator` node: live human and object poses in, hoi/prediction out.

Subscribes  hoi/human/pose (HumanPose, sensor-data QoS), hoi/object/pose
            (PoseStamped), hoi/object/mesh (shape_msgs/Mesh, transient-local;
            received by a child process, coopdiff_ros.mesh_gate) and hoi/object/id
            (std_msgs/String, transient-local).
Publishes   hoi/prediction (HOIPrediction), hoi/prediction/markers
            (MarkerArray), hoi/prediction/quality (PredictionQuality, 1 Hz)
            and diagnostics (DiagnosticArray, 1 Hz).
All names are relative: they resolve in the node's namespace (`__ns`).
The parameters (coopdiff_ros.parameters) marked run-time may be set while the
node runs; the others are read-only.
All model work is the core `Predictor`'s; this node only moves data. Inference
runs on a worker thread holding ONE pending history: when prediction is slower
than the input, the newest history replaces the waiting one (counted as
dropped), so nothing queues without bound and callbacks return at once.
The worker also scores each published prediction once its future has been
seen (coopdiff_core.quality) and, with `fallback` auto, publishes constant
velocity's body or object instead of the model's while the model is the
worse of the two on it, and constant velocity's object for any history
touching contact regions the model did not learn (coopdiff_core.support).
"""

from __future__ import annotations

import sys
import threading
import time
from collections import deque

import numpy as np
import rclpy
import torch
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from coopdiff_core.body import NUM_JOINTS
from coopdiff_core.correction import CorrectionConfig
from coopdiff_core.history import HistoryBuffer
from coopdiff_core.model.checkpoint import CheckpointError
from coopdiff_core.model.onnx_network import OnnxExportError
from coopdiff_core.model.sampler import SamplingConfig
from coopdiff_core.objects import load_template
from coopdiff_core.predictor import BASELINES, Predictor
from coopdiff_core.skeleton_fit import fit_rotations
from coopdiff_core.skeletons import Skeleton
from coopdiff_core.quality import (FALLBACK_MODES, PART_ERRORS, SCORED, SPREAD_QUANTILE, Fallback,
                                   QualityMonitor, combined)
from coopdiff_msgs.msg import HOIPrediction, HumanPose, PredictionQuality
from coopdiff_core.io import messages as conv
from coopdiff_ros.message_types import live_types
from coopdiff_ros.markers import prediction_markers
from coopdiff_ros.mesh_gate import MeshGate
from coopdiff_ros.parameters import PARAMETERS, descriptor
from coopdiff_ros.qos import LATCHED, SENSOR

STALE_INPUT_S = 1.0   # no human pose for this long (wall clock) -> diagnostics warn
THROTTLE_S = 5.0      # at most one log line per cause this often


# Run-time parameters that the Predictor applies (SamplingConfig fields of the same names).
SAMPLING_PARAMETERS = ("num_samples", "sampling_steps", "correction", "seed")


def sampling_config(p: dict) -> SamplingConfig:
    """The SamplingConfig of the node's parameters (the same names)."""
    return SamplingConfig(num_samples=p["num_samples"], sampler=p["sampler"], sampling_steps=p["sampling_steps"],
                          seed=p["seed"], correction=CorrectionConfig() if p["correction"] else None,
                          anchor=p["anchor"], runtime=p["runtime"], device=p["device"])


def sampling_changes(changes: dict) -> dict:
    """The Predictor's share of a parameter change (SAMPLING_PARAMETERS), as configure takes it."""
    sampling = {name: value for name, value in changes.items() if name in SAMPLING_PARAMETERS}
    if "correction" in sampling:
        sampling["correction"] = CorrectionConfig() if sampling["correction"] else None
    return sampling


def problem_kind(why: str) -> str:
    """A rejection's reason without its numbers: messages of one kind share it."""
    return "".join(c for c in why if not c.isdigit())


def fallback_mode(value) -> str:
    """The `fallback` parameter's mode; False is `off` (YAML's reading of a bare off)."""
    mode = "off" if value is False else value
    if mode not in FALLBACK_MODES:
        raise ValueError(f"parameter fallback must be one of {', '.join(FALLBACK_MODES)}, got '{value}'")
    return mode


class Anticipator(Node):
    def __init__(self, **kwargs):
        super().__init__("anticipator", **kwargs)
        p = self._declare_parameters()
        # in a child process, started first to come up while the model loads: a huge mesh is refused
        # there, without holding this process's threads
        self.mesh_gate = MeshGate(self, "hoi/object/mesh", p["max_mesh_vertices"], self.on_mesh,
                                  lambda why: self._reject("Mesh", why))
        try:
            self._set_up(p)
        except BaseException:
            self.mesh_gate.close()
            raise
        if not self.mesh_gate.wait_ready():
            self.get_logger().error("the mesh receiver did not start: hoi/object/mesh is not received")
        self.get_logger().info(f"predicting with '{self.predictor.name}' ({self.predictor.cfg.past} past -> "
                               f"{self.horizon} future frames at {self.predictor.cfg.fps:g} fps, K={p['num_samples']})")

    def _set_up(self, p: dict) -> None:
        """Everything but the mesh receiver."""
        if p["threads"]:
            torch.set_num_threads(p["threads"])
        if p["checkpoint"] in BASELINES:
            self.predictor = Predictor.baseline(p["checkpoint"], num_samples=p["num_samples"])
        else:
            self.predictor = Predictor.from_checkpoint(p["checkpoint"] or None, sampling_config(p))
        self.params = p
        cfg = self.predictor.cfg
        # deterministic, so one sample: it is scored beside the model and published under fallback
        self.cv = Predictor.baseline("constant_velocity", cfg)
        self.monitor = QualityMonitor(cfg, p["quality_window"])
        self.fallback = Fallback(p["fallback"], p["fallback_margin"], p["fallback_hold"], p["fallback_min_scored"],
                                 self.predictor.support, p["fallback_min_support"])
        self.unsupported: list[int] = []  # the last history's regions unseen in training (fallback auto)
        # what gave the last published body and object
        self.method = self.object_method = "constant_velocity" if p["fallback"] == "always" else self.predictor.name
        self.quality: dict | None = None  # the monitor's latest summary, written by the worker
        self._seen_resets = 0
        self.horizon = p["horizon"] or cfg.future
        self.buffer = HistoryBuffer(cfg.past, cfg.fps, p["stamp_tolerance"], p["max_gap"])
        self.object_id = "object"
        self.id_received = False
        self.mesh_raw = None  # the latest usable mesh, serialised
        if p["template_file"]:
            template, _ = load_template(p["template_file"])
            self.buffer.set_template(template)
            self.object_id = template.name
        self.counts = {"predictions": 0, "dropped": 0, "rejected": 0, "mixed_frames": 0, "jumps": 0,
                       "unseen_joints": 0, "scoring_skipped": 0}
        self.recent_rejections: deque = deque(maxlen=200)  # (wall time, message type, why)
        self._last_logged: dict[tuple, float] = {}
        self.latencies = deque(maxlen=200)
        self.last_human_wall = None      # last accepted pose (wall clock)
        self.last_human_arrival = None   # last pose received, usable or not
        self.last_human_stamp = None
        self.last_human = None           # (pelvis, stamp) of the last accepted pose
        self.last_joints = None          # its 22 body joints, for filling joints the next pose lacks
        self.skeleton = Skeleton(p["skeleton"])
        self.human_frame = None
        self.last_object_wall = None
        self.last_object_arrival = None
        self.last_object = None          # (translation, stamp)
        self.arrivals = {"HumanPose": deque(maxlen=300), "PoseStamped": deque(maxlen=300)}  # wall times
        self.last_prediction_wall = None
        self.first_submit_wall = None
        self.frame_id = p["frame_id"]
        self.input_frame = "world"

        self.pub_prediction = self.create_publisher(HOIPrediction, "hoi/prediction", 10)
        self.pub_markers = self.create_publisher(MarkerArray, "hoi/prediction/markers", 10)
        self.pub_quality = self.create_publisher(PredictionQuality, "hoi/prediction/quality", 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, "diagnostics", 10)
        self.create_subscription(HumanPose, "hoi/human/pose", self.on_human, SENSOR)
        self.create_subscription(PoseStamped, "hoi/object/pose", self.on_object, SENSOR)
        self.create_subscription(String, "hoi/object/id", self.on_object_id, LATCHED)
        # diagnostics tick on the wall clock: they must report even while sim time stands still
        self.create_timer(1.0, self.publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.rate_timer = None
        self._set_rate(p["rate"])
        # held by the worker while it predicts and by a parameter change while it applies
        self._predict_lock = threading.Lock()
        self.add_on_set_parameters_callback(self.check_parameters)
        self.add_post_set_parameters_callback(self.apply_parameters)

        self._pending = None
        self._last_submitted = None
        self._wake = threading.Condition()
        self._running = True
        self._worker = threading.Thread(target=self._work, name="anticipator-inference", daemon=True)
        self._worker.start()

    # ------------------------------------------------------------------ parameters
    def _declare_parameters(self) -> dict:
        values = {}
        for p in PARAMETERS:
            values[p.name] = self.declare_parameter(p.name, p.default, descriptor(p)).value
        values["fallback"] = fallback_mode(values["fallback"])
        sampling_config(values)  # a bad sampling value ends the start-up here, with its reason
        return values

    def check_parameters(self, params) -> SetParametersResult:
        """Refuse a run-time change the node cannot apply (rclpy has already refused read-only ones and
        out-of-range values); all of a request or none of it. Nothing is applied here."""
        changes = {p.name: p.value for p in params}
        try:
            if "fallback" in changes:
                fallback_mode(changes["fallback"])
            sampling = sampling_changes(changes)
            if sampling:
                self.predictor.check(**sampling)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=f"{exc} ('{self.predictor.name}')")
        return SetParametersResult(successful=True)

    def apply_parameters(self, params) -> None:
        """Apply a change that check_parameters accepted, between two predictions."""
        changes = {p.name: p.value for p in params}
        if "fallback" in changes:
            changes["fallback"] = fallback_mode(changes["fallback"])
        with self._predict_lock:  # never between two steps of one prediction
            sampling = sampling_changes(changes)
            if sampling:
                self.predictor.configure(**sampling)
            for name, value in changes.items():
                if name == "horizon":
                    self.horizon = value or self.predictor.cfg.future
                elif name == "frame_id":
                    self.frame_id = value
                elif name == "rate":
                    self._set_rate(value)
                elif name == "quality_window":
                    self.monitor.window_s = value
                elif name == "max_mesh_vertices":
                    self.mesh_gate.set_limit(value)
            self.params.update(changes)
            if {"fallback", "fallback_margin", "fallback_hold", "fallback_min_scored",
                    "fallback_min_support"} & set(changes):
                self.fallback.set(self.params["fallback"], self.params["fallback_margin"], self.params["fallback_hold"],
                                  self.params["fallback_min_scored"], self.params["fallback_min_support"])
        self.get_logger().info("parameters set: " + ", ".join(f"{k}={v}" for k, v in changes.items()))

    def _set_rate(self, rate: float) -> None:
        if self.rate_timer is not None:
            self.destroy_timer(self.rate_timer)
            self.rate_timer = None
        if rate > 0:
            self.rate_timer = self.create_timer(1.0 / rate, self.submit_latest)

    # ------------------------------------------------------------------ input
    def _reject(self, what: str, why: str, counter: str = "rejected") -> None:
        """Count and log a dropped message; each kind of problem is throttled on its own."""
        self.counts[counter] += 1
        self.recent_rejections.append((time.monotonic(), what, why))
        cause = (what, problem_kind(why))
        now = time.monotonic()
        if now - self._last_logged.get(cause, -np.inf) >= THROTTLE_S:
            self._last_logged[cause] = now
            self.get_logger().warning(f"dropped {what}: {why}")

    def _stamp_problem(self, stamp: float, last: float | None) -> str | None:
        """Why a stream's stamp cannot be used, or None; a stamp far behind the last restarts the history."""
        if not self._sim_time():
            ahead = stamp - self._now()
            if ahead > self.params["max_future"]:
                return f"stamp {stamp:.3f} s is {ahead:.1f} s ahead of the node's clock (max_future)"
        if last is not None and stamp <= last:
            if last - stamp <= self.params["max_gap"]:
                return f"stamp {stamp:.3f} s is not after {last:.3f} s"
            self.buffer.reset("time jumped back")
            self.get_logger().info(f"time jumped back to {stamp:.3f} s: history restarted")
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
        self.get_logger().warning(f"{what} jumped {moved:.2f} m in {stamp - last[1]:.3f} s (faster than {speed:g} m/s):"
                                  " history restarted", throttle_duration_sec=THROTTLE_S)
        return True

    def _rejected_lately(self, what: str) -> str:
        """'rejected 30 of the last 30 HumanPose messages: <the commonest reason>' over STALE_INPUT_S."""
        since = time.monotonic() - STALE_INPUT_S
        arrived = sum(1 for t in self.arrivals[what] if t >= since)
        reasons = [why for t, w, why in self.recent_rejections if w == what and t >= since]
        if not reasons:
            return f"none of the last {arrived} {what} messages was usable"
        kinds = [problem_kind(why) for why in reasons]
        commonest = reasons[kinds.index(max(set(kinds), key=kinds.count))]
        return f"rejected {len(reasons)} of the last {arrived} {what} messages: {commonest}"

    def on_human(self, msg: HumanPose) -> None:
        self.last_human_arrival = time.monotonic()
        self.arrivals["HumanPose"].append(self.last_human_arrival)
        try:
            arrays = conv.tracked_pose_arrays(msg, self.skeleton)
            joints, usable, unseen = self.skeleton.to_body(arrays["positions"], arrays["confidence"],
                                                   self.params["min_joint_confidence"], self.last_joints)
        except ValueError as exc:
            return self._reject("HumanPose", str(exc))
        if usable < self.params["min_usable_joints"]:
            return self._reject("HumanPose", f"{usable} usable body joints of {NUM_JOINTS} (the others NaN, inf or "
                                             f"under min_joint_confidence), fewer than min_usable_joints "
                                             f"({self.params['min_usable_joints']})")
        self.counts["unseen_joints"] += unseen
        rotations = arrays["local_rotations"]
        if rotations is None:  # positions only: rotations fitted on the built-in skeleton
            rotations = fit_rotations(joints[None])[0]
        stamp = conv.stamp_seconds(msg.header.stamp)
        problem = self._stamp_problem(stamp, self.last_human_stamp)
        if problem:
            return self._reject("HumanPose", problem)
        frame = msg.header.frame_id or "world"
        if self.human_frame is not None and frame != self.human_frame:  # the whole scene moved frames
            self.buffer.reset(f"human frame changed to '{frame}'")
            self.last_object = None
        self.human_frame = frame
        self._jumped("human", joints[0], stamp, self.last_human, self.params["max_human_speed"])
        self.last_human_wall = time.monotonic()
        self.last_human_stamp = stamp
        self.last_human = (joints[0], stamp)
        self.last_joints = joints
        self.input_frame = frame
        if self.buffer.add_human(stamp, joints, rotations):
            self._on_new_frame()
        elif self.last_object_wall is None:
            self.get_logger().info("waiting for hoi/object/pose", throttle_duration_sec=THROTTLE_S)

    def on_object(self, msg: PoseStamped) -> None:
        self.last_object_arrival = time.monotonic()
        self.arrivals["PoseStamped"].append(self.last_object_arrival)
        try:
            rot, trans = conv.pose_arrays(msg.pose)
            if not np.all(np.isfinite(trans)):
                raise ValueError("position is not finite")
        except ValueError as exc:
            return self._reject("PoseStamped", str(exc))
        stamp = conv.stamp_seconds(msg.header.stamp)
        frame = msg.header.frame_id or "world"
        problem = (f"its frame '{frame}' is not the human pose's '{self.human_frame}'"
                   if self.human_frame is not None and frame != self.human_frame else None)
        if problem is None and self.last_human_stamp is not None \
                and stamp - self.last_human_stamp > self.params["max_gap"]:
            # far ahead of the person: it would hold back every pairing until the humans caught up
            problem = (f"stamp {stamp:.3f} s is {stamp - self.last_human_stamp:.1f} s ahead of the human poses "
                       f"(max_gap {self.params['max_gap']:g} s)")
        problem = problem or self._stamp_problem(stamp, self.last_object[1] if self.last_object else None)
        if problem:
            return self._reject("PoseStamped", problem, "mixed_frames" if "frame" in problem else "rejected")
        self._jumped("object", trans, stamp, self.last_object, self.params["max_object_speed"])
        self.last_object_wall = time.monotonic()
        self.last_object = (trans, stamp)
        if self.buffer.add_object(stamp, rot, trans):
            self._on_new_frame()

    def on_mesh(self, raw: bytes) -> None:
        """A serialised mesh within max_mesh_vertices (the mesh gate refused larger ones), decoded with
        numpy: not per-point message objects, so a large mesh costs milliseconds, not seconds."""
        try:
            template = conv.template_from_mesh_cdr(self.object_id, raw)
        except ValueError as exc:
            return self._reject("Mesh", str(exc))
        self.buffer.set_template(template)
        self.mesh_raw = raw
        if self.buffer.ready():  # poses that came before the mesh complete a history now
            self._on_new_frame()

    def on_object_id(self, msg: String) -> None:
        if msg.data == self.object_id:
            return
        first_id = not self.id_received
        self.object_id, self.id_received = msg.data, True
        if self.buffer.template is None:
            return
        if first_id:  # the mesh came first under a placeholder name: it is the same object
            self.buffer.template.name = msg.data
        elif self.mesh_raw is not None:  # another object: restarts the history
            self.buffer.set_template(conv.template_from_mesh_cdr(self.object_id, self.mesh_raw))

    def _sim_time(self) -> bool:
        return bool(self.get_parameter("use_sim_time").value)

    def _on_new_frame(self) -> None:
        if self.params["rate"] == 0:
            self.submit_latest()

    # ------------------------------------------------------------------ inference
    def submit_latest(self) -> None:
        """Hand the current history to the worker; a history still waiting is replaced.
        A history is predicted once: with `rate` set and the input stopped, nothing is repeated."""
        if self.buffer.ready() and self.buffer.last_stamp == self._last_submitted:
            return
        if not self.buffer.ready():
            if self.buffer.template is None:
                self.get_logger().info("waiting for the object mesh (hoi/object/mesh or template_file)",
                                       throttle_duration_sec=THROTTLE_S)
            return
        history = self.buffer.history()
        self._last_submitted = self.buffer.last_stamp
        self.first_submit_wall = self.first_submit_wall or time.monotonic()
        frame_id = self.frame_id or self.input_frame
        with self._wake:
            if self._pending is not None:
                self.counts["dropped"] += 1
            self._pending = (history, frame_id, self.object_id, self.buffer.template, self.buffer.resets)
            self._wake.notify()

    def _work(self) -> None:
        while True:
            with self._wake:
                while self._running and self._pending is None:
                    self._wake.wait()
                if not self._running:
                    return
                history, frame_id, object_id, template, resets = self._pending
                self._pending = None
            stamp = float(history.stamps[-1])
            try:
                with self._predict_lock:
                    started = time.perf_counter()
                    # one canonical window for the model, constant velocity and the fallback's contact check
                    window = self.predictor.history_window(history)
                    parts, self.unsupported = self.fallback.choose(window["contact_labels"])
                    pred = self._predict(self.predictor, history, None if self._rolls_out() else window)
                    self.latencies.append(1000 * (time.perf_counter() - started))
                    # behind: a newer history already waits. Then this one is left unscored, and constant
                    # velocity (scored beside the model, published under fallback) is made only if published
                    behind = self._pending is not None
                    cv = (self._predict(self.cv, history, None if self._rolls_out() else window)
                          if parts.any or not behind else None)
                    published = combined(parts, pred, cv, self.predictor, template)
            except Exception as exc:  # a bad history must not kill the worker
                self.get_logger().error(f"prediction failed: {exc}", throttle_duration_sec=THROTTLE_S)
                continue
            # the fallback state as of the previous history: scoring comes after publishing, off the latency
            self.method, self.object_method = ("constant_velocity" if on_cv else self.predictor.name
                                               for on_cv in (parts.body, parts.object))
            if self.unsupported:
                self.get_logger().warning(
                    f"publishing constant velocity's object: the history touches contact regions the model did not "
                    f"learn: {self.fallback.support.describe(self.unsupported)}", throttle_duration_sec=THROTTLE_S)
            self.pub_prediction.publish(conv.prediction_msg(live_types, stamp, frame_id, object_id, published,
                                                            self.method, self.object_method))
            if self.pub_markers.get_subscription_count():  # markers cost time: only when someone looks
                self.pub_markers.publish(prediction_markers(stamp, frame_id, published, template))
            self.counts["predictions"] += 1
            self.last_prediction_wall = time.monotonic()
            try:
                with self._predict_lock:
                    self._assess(history, resets, pred, None if behind else cv)
            except Exception as exc:  # scoring must not stop the predictions either
                self.get_logger().error(f"scoring failed: {exc}", throttle_duration_sec=THROTTLE_S)

    def _rolls_out(self) -> bool:
        return self.horizon != self.predictor.cfg.future

    def _predict(self, predictor: Predictor, history, window: dict | None):
        return predictor.rollout(history, self.horizon) if self._rolls_out() else predictor.predict(history, window)

    def _assess(self, history, resets: int, pred, cv) -> None:
        """Score the predictions this history's frames complete, update the fallback for the next
        prediction, and keep this one's (the model's own horizon only; not without `cv`, when the
        worker was behind) until its future is seen."""
        if resets != self._seen_resets:  # the history restarted: pending futures will not come
            self._seen_resets = resets
            self.monitor.reset()
        was = self.fallback.active
        self.monitor.observe_history(history)
        if not self._rolls_out():
            if cv is None:
                self.counts["scoring_skipped"] += 1
            else:
                self.monitor.submit(history, pred, cv)
        summary = self.monitor.summary()
        now = self.fallback.update(float(history.stamps[-1]), self.monitor.scores)
        for part, error in PART_ERRORS.items():
            if getattr(now, part) != getattr(was, part):
                self.get_logger().warning(
                    f"fallback {'on' if getattr(now, part) else 'off'} for the {part}: publishing "
                    f"{'constant velocity' if getattr(now, part) else 'the model'}'s {part} ({error} over the "
                    f"window: the model {summary[f'model_{error}']:.0f} against {summary[f'cv_{error}']:.0f} for "
                    f"constant velocity; the switch judged the predictions since the part's last switch)")
        self.quality = summary

    def destroy_node(self):
        self.mesh_gate.close()
        with self._wake:
            self._running = False
            self._wake.notify()
        self._worker.join(timeout=5.0)
        return super().destroy_node()

    # ------------------------------------------------------------------ diagnostics
    def status(self) -> tuple[int, str]:
        now = time.monotonic()
        for what, topic, arrival, accepted in (("HumanPose", "hoi/human/pose", self.last_human_arrival,
                                                self.last_human_wall),
                                               ("PoseStamped", "hoi/object/pose", self.last_object_arrival,
                                                self.last_object_wall)):
            if arrival is None:
                return DiagnosticStatus.WARN, f"waiting for {topic}"
            if now - arrival > STALE_INPUT_S:
                return DiagnosticStatus.WARN, f"nothing on {topic} for {now - arrival:.1f} s: predictions stopped"
            if accepted is None or now - accepted > STALE_INPUT_S:
                since = f"for {now - accepted:.1f} s" if accepted is not None else "yet"
                return DiagnosticStatus.WARN, f"no usable {what} {since}: {self._rejected_lately(what)}"
            if what == "HumanPose" and self.buffer.template is None:
                return DiagnosticStatus.WARN, "waiting for the object mesh"
        if not self.buffer.ready():
            return DiagnosticStatus.OK, f"filling history ({len(self.buffer.frames)}/{self.buffer.past})"
        last = self.last_prediction_wall or self.first_submit_wall
        if last is not None and now - last > STALE_INPUT_S:
            waited = f"for {now - last:.1f} s" if self.last_prediction_wall else "yet"
            return DiagnosticStatus.WARN, (f"no prediction {waited} while input arrives "
                                           f"(last history restart: {self.buffer.last_reset_reason})")
        active, unproven = self.fallback.active, self.fallback.unproven
        auto = self.fallback.mode == "auto"
        worse = " and ".join(p for p in PART_ERRORS if auto and getattr(active, p) and p not in unproven)
        if worse:
            return DiagnosticStatus.WARN, (f"the model scores worse than constant velocity on the {worse}: "
                                           f"publishing constant velocity's {worse}")
        if self.unsupported:
            return DiagnosticStatus.WARN, ("contact outside the model's training (" + self.fallback.support.describe(
                self.unsupported) + "): publishing constant velocity's object")
        if auto and unproven:
            return DiagnosticStatus.OK, (f"publishing constant velocity's {' and '.join(unproven)} until the model "
                                         f"has been scored better on it")
        return DiagnosticStatus.OK, "predicting"

    def publish_quality(self) -> None:
        q = self.quality
        if q is None:
            return
        stamp = q["stamp"] if q["stamp"] == q["stamp"] else self._now()
        fields = {f"{side}_{k}": q[f"{side}_{k}"] for side in ("model", "model_best", "cv") for k in SCORED}
        msg = PredictionQuality(
            header=conv.header_msg(live_types, stamp, self.frame_id or self.input_frame),
            window=conv.duration_msg(live_types, self.monitor.window_s),
            method=self.method, object_method=self.object_method,
            model=self.predictor.name, fallback=self.fallback.mode, fallback_active=self.fallback.active.any,
            fallback_switches=self.fallback.switches, scored=q["scored"], unscored=q["unscored"],
            num_samples=self.predictor.num_samples, spread_quantile=SPREAD_QUANTILE,
            joint_coverage=q["joint_coverage"], object_coverage=q["object_coverage"], spread_mm=q["spread_mm"],
            spread_error_correlation=q["spread_error_correlation"], **fields)
        self.pub_quality.publish(msg)

    def publish_diagnostics(self) -> None:
        self.publish_quality()
        level, message = self.status()
        lat = np.array(self.latencies)
        p50, p95 = (f"{np.percentile(lat, q):.2f}" for q in (50, 95)) if len(lat) else ("-", "-")
        values = {"inference_latency_ms_p50": p50, "inference_latency_ms_p95": p95,
                  "buffer_fill": f"{self.buffer.fill:.2f}", "history_resets": str(self.buffer.resets),
                  "last_reset_reason": self.buffer.last_reset_reason, "method": self.predictor.name,
                  "fallback": self.fallback.mode, "fallback_body": str(self.fallback.active.body),
                  "fallback_object": str(self.fallback.active.object),
                  "fallback_switches": str(self.fallback.switches),
                  "unsupported_histories": str(self.fallback.unsupported_histories),
                  **{k: str(v) for k, v in self.counts.items()}}
        if self.quality is not None:  # the running scores, as on hoi/prediction/quality
            values.update({k: f"{v:.1f}" if isinstance(v, float) else str(v) for k, v in self.quality.items()
                           if k != "stamp"})
        status = DiagnosticStatus(level=level, name="coopdiff_ros: anticipator", message=message,
                                  hardware_id=self.get_fully_qualified_name(),
                                  values=[KeyValue(key=k, value=v) for k, v in values.items()])
        self.pub_diag.publish(DiagnosticArray(header=conv.header_msg(live_types, self._now(), ""),
                                              status=[status]))

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9


def main(args=None) -> None:
    rclpy.init(args=args)
    node = None
    try:
        try:
            node = Anticipator()
        except (ValueError, CheckpointError, OnnxExportError, InvalidParameterValueException,
                InvalidParameterTypeException, OSError) as exc:
            # bad start-up parameters: one line and exit code 2, as the other tools do
            print(f"error: anticipator: {' '.join(str(exc).split())}", file=sys.stderr)
            raise SystemExit(2) from None
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    main()
