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
from rclpy.serialization import deserialize_message
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from coopdiff_core.correction import CorrectionConfig
from coopdiff_core.model.checkpoint import CheckpointError
from coopdiff_core.model.onnx_network import OnnxExportError
from coopdiff_core.model.sampler import SamplingConfig
from coopdiff_core.objects import load_template
from coopdiff_core.predictor import BASELINES, Predictor
from coopdiff_core.skeletons import Skeleton
from coopdiff_core.live import STALE_INPUT_S, THROTTLE_S, GateLimits, GuardedPredictor, InputGate
from coopdiff_core.quality import FALLBACK_MODES, SCORED, SPREAD_QUANTILE, Fallback
from coopdiff_msgs.msg import HOIPrediction, HumanPose, PredictionQuality
from coopdiff_core.io import messages as conv
from coopdiff_ros.message_types import live_types
from coopdiff_ros.markers import prediction_markers
from coopdiff_ros.mesh_gate import MeshGate
from coopdiff_ros.parameters import PARAMETERS, descriptor
from coopdiff_ros.qos import LATCHED, SENSOR

# Run-time parameters that the Predictor applies (SamplingConfig fields of the same names).
SAMPLING_PARAMETERS = ("num_samples", "sampling_steps", "correction", "seed")


def sampling_config(p: dict) -> SamplingConfig:
    """The SamplingConfig of the node's parameters (the same names)."""
    return SamplingConfig(num_samples=p["num_samples"], sampling_steps=p["sampling_steps"],
                          seed=p["seed"], correction=CorrectionConfig() if p["correction"] else None,
                          anchor=p["anchor"], runtime=p["runtime"], device=p["device"])


def sampling_changes(changes: dict) -> dict:
    """The Predictor's share of a parameter change (SAMPLING_PARAMETERS), as configure takes it."""
    sampling = {name: value for name, value in changes.items() if name in SAMPLING_PARAMETERS}
    if "correction" in sampling:
        sampling["correction"] = CorrectionConfig() if sampling["correction"] else None
    return sampling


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
                                  lambda why: self.gate.reject("Mesh", why))
        try:
            self._set_up(p)
        except BaseException:
            self.mesh_gate.close()
            raise
        if not self.mesh_gate.wait_ready():
            self.get_logger().error("the mesh receiver did not start: hoi/object/mesh is not received")
        self.get_logger().info(f"predicting with '{self.predictor.name}' ({self.predictor.cfg.past} past -> "
                               f"{self.guarded.horizon} future frames at {self.predictor.cfg.fps:g} fps, K={p['num_samples']})")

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
        fallback = Fallback(p["fallback"], p["fallback_margin"], p["fallback_hold"], p["fallback_min_scored"],
                            self.predictor.support, p["fallback_min_support"])
        self.guarded = GuardedPredictor(self.predictor, fallback, p["quality_window"], p["horizon"] or None)
        self.gate = InputGate(cfg.past, cfg.fps, GateLimits.from_parameters(p), Skeleton(p["skeleton"]),
                              self._clock_for_stamps, self._log_note)
        if p["template_file"]:
            template, _ = load_template(p["template_file"])
            self.gate.buffer.set_template(template)
            self.gate.object_id = template.name
        self.counts = {"predictions": 0, "dropped": 0}
        self.latencies = deque(maxlen=200)
        self.last_prediction_wall = None
        self.first_submit_wall = None
        self.frame_id = p["frame_id"]

        self.pub_prediction = self.create_publisher(HOIPrediction, "hoi/prediction", 10)
        self.pub_markers = self.create_publisher(MarkerArray, "hoi/prediction/markers", 10)
        self.pub_quality = self.create_publisher(PredictionQuality, "hoi/prediction/quality", 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, "diagnostics", 10)
        # taken as bytes and deserialized here, so that bytes of another message definition are counted and said
        self.create_subscription(HumanPose, "hoi/human/pose", self.on_human, SENSOR, raw=True)
        self.create_subscription(PoseStamped, "hoi/object/pose", self.on_object, SENSOR, raw=True)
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
                    self.guarded.horizon = value or self.predictor.cfg.future
                elif name == "frame_id":
                    self.frame_id = value
                elif name == "rate":
                    self._set_rate(value)
                elif name == "quality_window":
                    self.guarded.monitor.window_s = value
                elif name == "max_mesh_vertices":
                    self.mesh_gate.set_limit(value)
            self.params.update(changes)
            if set(GateLimits.__dataclass_fields__) & set(changes):
                self.gate.limits = GateLimits.from_parameters(self.params)
            if {"fallback", "fallback_margin", "fallback_hold", "fallback_min_scored",
                    "fallback_min_support"} & set(changes):
                self.guarded.fallback.set(self.params["fallback"], self.params["fallback_margin"], self.params["fallback_hold"],
                                  self.params["fallback_min_scored"], self.params["fallback_min_support"])
        self.get_logger().info("parameters set: " + ", ".join(f"{k}={v}" for k, v in changes.items()))

    def _set_rate(self, rate: float) -> None:
        if self.rate_timer is not None:
            self.destroy_timer(self.rate_timer)
            self.rate_timer = None
        if rate > 0:
            self.rate_timer = self.create_timer(1.0 / rate, self.submit_latest)

    # ------------------------------------------------------------------ input: the gate checks, counts and keeps
    def _log_note(self, level: str, text: str) -> None:
        # one call site per severity: rclpy refuses a call site whose severity changes
        if level == "warning":
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)

    def _clock_for_stamps(self) -> float | None:
        """The node's clock for stamps too far ahead; None under sim time, which follows the stamps."""
        return None if self.get_parameter("use_sim_time").value else self._now()

    def _deserialized(self, raw: bytes, msg_type, what: str):
        """The message, or None when its bytes are not today's definition of its type (counted, said): a bag
        recorded with an older definition and played as recorded would otherwise be dropped unseen."""
        try:
            return deserialize_message(raw, msg_type)
        except Exception:  # rclpy raises RMWError (Fast CDR's reason) for bytes of another definition
            self.gate.reject(what, f"{len(raw)} bytes that are not a {what} of today's definition (recorded with an "
                                   "older one? remake the bag: bags/README.md)", "undecodable")
            return None

    def on_human(self, raw: bytes) -> None:
        self.gate.arrived("HumanPose")
        msg = self._deserialized(raw, HumanPose, "HumanPose")
        if msg is None:
            return
        try:
            arrays = conv.tracked_pose_arrays(msg, self.gate.skeleton)
        except ValueError as exc:
            return self.gate.reject("HumanPose", str(exc))
        if self.gate.human(conv.stamp_seconds(msg.header.stamp), msg.header.frame_id or "world", arrays):
            self._on_new_frame()

    def on_object(self, raw: bytes) -> None:
        self.gate.arrived("PoseStamped")
        msg = self._deserialized(raw, PoseStamped, "PoseStamped")
        if msg is None:
            return
        try:
            rotation, translation = conv.pose_arrays(msg.pose)
        except ValueError as exc:
            return self.gate.reject("PoseStamped", str(exc))
        if self.gate.object(conv.stamp_seconds(msg.header.stamp), msg.header.frame_id or "world", rotation,
                            translation):
            self._on_new_frame()

    def on_mesh(self, raw: bytes) -> None:
        """A serialised mesh within max_mesh_vertices (the mesh gate refused larger ones)."""
        if self.gate.mesh(raw):
            self._on_new_frame()

    def on_object_id(self, msg: String) -> None:
        self.gate.name_object(msg.data)

    def _on_new_frame(self) -> None:
        if self.params["rate"] == 0:
            self.submit_latest()

    # ------------------------------------------------------------------ inference
    def submit_latest(self) -> None:
        """Hand the current history to the worker; a history still waiting is replaced.
        A history is predicted once: with `rate` set and the input stopped, nothing is repeated."""
        buffer = self.gate.buffer
        if not buffer.ready():
            if buffer.template is None:
                self.get_logger().info("waiting for the object mesh (hoi/object/mesh or template_file)",
                                       throttle_duration_sec=THROTTLE_S)
            return
        if buffer.last_stamp == self._last_submitted:
            return
        self._last_submitted = buffer.last_stamp
        self.first_submit_wall = self.first_submit_wall or time.monotonic()
        with self._wake:
            if self._pending is not None:
                self.counts["dropped"] += 1
            self._pending = (buffer.history(), self.frame_id or self.gate.input_frame, self.gate.object_id,
                             buffer.resets)
            self._wake.notify()

    def _work(self) -> None:
        while True:
            with self._wake:
                while self._running and self._pending is None:
                    self._wake.wait()
                if not self._running:
                    return
                history, frame_id, object_id, resets = self._pending
                self._pending = None
            try:
                with self._predict_lock:
                    started = time.perf_counter()
                    step = self.guarded.predict(history, behind=lambda: self._pending is not None)
                    self.latencies.append(1000 * (time.perf_counter() - started))
            except Exception as exc:  # a bad history must not kill the worker
                self.get_logger().error(f"prediction failed: {exc}", throttle_duration_sec=THROTTLE_S)
                continue
            if step.unsupported:
                self.get_logger().warning(
                    f"publishing constant velocity's object: the history touches contact regions the model did not "
                    f"learn: {self.guarded.fallback.support.describe(step.unsupported)}",
                    throttle_duration_sec=THROTTLE_S)
            stamp = float(history.stamps[-1])
            self.pub_prediction.publish(conv.prediction_msg(live_types, stamp, frame_id, object_id, step.published,
                                                            self.guarded.method, self.guarded.object_method))
            if self.pub_markers.get_subscription_count():  # markers cost time: only when someone looks
                self.pub_markers.publish(prediction_markers(stamp, frame_id, step.published, history.template))
            self.counts["predictions"] += 1
            self.last_prediction_wall = time.monotonic()
            try:  # scoring after publishing: off the latency
                with self._predict_lock:
                    for line in self.guarded.assess(step, resets):
                        self.get_logger().warning(line)
            except Exception as exc:  # scoring must not stop the predictions either
                self.get_logger().error(f"scoring failed: {exc}", throttle_duration_sec=THROTTLE_S)

    def destroy_node(self):
        self.mesh_gate.close()
        with self._wake:
            self._running = False
            self._wake.notify()
        self._worker.join(timeout=5.0)
        return super().destroy_node()

    # ------------------------------------------------------------------ diagnostics
    def status(self) -> tuple[int, str]:
        problem = self.gate.problem()
        if problem:
            return DiagnosticStatus.WARN, problem
        buffer = self.gate.buffer
        if not buffer.ready():
            return DiagnosticStatus.OK, f"filling history ({len(buffer.frames)}/{buffer.past})"
        now, last = time.monotonic(), self.last_prediction_wall or self.first_submit_wall
        if last is not None and now - last > STALE_INPUT_S:
            waited = f"for {now - last:.1f} s" if self.last_prediction_wall else "yet"
            return DiagnosticStatus.WARN, (f"no prediction {waited} while input arrives "
                                           f"(last history restart: {buffer.last_reset_reason})")
        fallback = self.guarded.problem()
        if fallback:
            return DiagnosticStatus.WARN if fallback[0] else DiagnosticStatus.OK, fallback[1]
        return DiagnosticStatus.OK, "predicting"

    def publish_quality(self) -> None:
        q, guarded, fallback = self.guarded.quality, self.guarded, self.guarded.fallback
        if q is None:
            return
        stamp = q["stamp"] if q["stamp"] == q["stamp"] else self._now()
        fields = {f"{side}_{k}": q[f"{side}_{k}"] for side in ("model", "model_best", "cv") for k in SCORED}
        msg = PredictionQuality(
            header=conv.header_msg(live_types, stamp, self.frame_id or self.gate.input_frame),
            window=conv.duration_msg(live_types, guarded.monitor.window_s),
            method=guarded.method, object_method=guarded.object_method,
            model=self.predictor.name, fallback=fallback.mode, fallback_active=fallback.active.any,
            fallback_switches=fallback.switches, scored=q["scored"], unscored=q["unscored"],
            num_samples=self.predictor.num_samples, spread_quantile=SPREAD_QUANTILE,
            joint_coverage=q["joint_coverage"], object_coverage=q["object_coverage"], spread_mm=q["spread_mm"],
            spread_error_correlation=q["spread_error_correlation"], **fields)
        self.pub_quality.publish(msg)

    def publish_diagnostics(self) -> None:
        self.publish_quality()
        level, message = self.status()
        lat, buffer, fallback = np.array(self.latencies), self.gate.buffer, self.guarded.fallback
        p50, p95 = (f"{np.percentile(lat, q):.2f}" for q in (50, 95)) if len(lat) else ("-", "-")
        counts = {**self.counts, **self.gate.counts, "scoring_skipped": self.guarded.scoring_skipped}
        values = {"inference_latency_ms_p50": p50, "inference_latency_ms_p95": p95,
                  "buffer_fill": f"{buffer.fill:.2f}", "history_resets": str(buffer.resets),
                  "last_reset_reason": buffer.last_reset_reason, "method": self.predictor.name,
                  "fallback": fallback.mode, "fallback_body": str(fallback.active.body),
                  "fallback_object": str(fallback.active.object), "fallback_switches": str(fallback.switches),
                  "unsupported_histories": str(fallback.unsupported_histories),
                  **{k: str(v) for k, v in counts.items()}}
        quality = self.guarded.quality
        if quality is not None:  # the running scores, as on hoi/prediction/quality
            values.update({k: f"{v:.1f}" if isinstance(v, float) else str(v) for k, v in quality.items()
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
