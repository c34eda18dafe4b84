"""The `anticipator` node: live human and object poses in, hoi/prediction out.

Subscribes  hoi/human/pose (HumanPose, sensor-data QoS), hoi/object/pose
            (PoseStamped), hoi/object/mesh (shape_msgs/Mesh, transient-local)
            and hoi/object/id (std_msgs/String, transient-local).
Publishes   hoi/prediction (HOIPrediction), hoi/prediction/markers
            (MarkerArray) and diagnostics (DiagnosticArray, 1 Hz).
All names are relative: they resolve in the node's namespace (`__ns`).
The parameters in RUNTIME_PARAMETERS may be set while the node runs; the
others are read-only.
All model work is the core `Predictor`'s; this node only moves data. Inference
runs on a worker thread holding ONE pending history: when prediction is slower
than the input, the newest history replaces the waiting one (counted as
dropped), so nothing queues without bound and callbacks return at once.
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
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from shape_msgs.msg import Mesh
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from coopdiff_core.history import HistoryBuffer
from coopdiff_core.model.checkpoint import CheckpointError
from coopdiff_core.objects import load_template
from coopdiff_core.predictor import BASELINES, DEFAULT_DDIM_STEPS, BaselineMethod, Predictor
from coopdiff_msgs.msg import HOIPrediction, HumanPose
from coopdiff_ros import conversions as conv
from coopdiff_ros.markers import prediction_markers
from coopdiff_ros.qos import LATCHED, SENSOR

STALE_INPUT_S = 1.0   # no human pose for this long (wall clock) -> diagnostics warn
THROTTLE_S = 5.0      # at most one log line per cause this often
# parameters that may change while the node runs; the rest are read-only
RUNTIME_PARAMETERS = ("num_samples", "sampling_steps", "rate", "correction", "horizon", "seed", "frame_id")


class Anticipator(Node):
    def __init__(self, **kwargs):
        super().__init__("anticipator", **kwargs)
        p = self._declare_parameters()
        if p["threads"]:
            torch.set_num_threads(p["threads"])
        if p["checkpoint"] in BASELINES:
            self.predictor = Predictor.baseline(p["checkpoint"], num_samples=p["num_samples"])
        else:
            self.predictor = Predictor.from_checkpoint(p["checkpoint"] or None, p["num_samples"], p["sampler"],
                                                       p["sampling_steps"], p["seed"], p["device"], p["correction"],
                                                       p["anchor_object"])
        self.params = p
        cfg = self.predictor.cfg
        self.horizon = p["horizon"] or cfg.future
        self.buffer = HistoryBuffer(cfg.past, cfg.fps, p["stamp_tolerance"], p["max_gap"])
        self.object_id = "object"
        self.id_received = False
        self.mesh_msg = None
        if p["template_file"]:
            template, _ = load_template(p["template_file"])
            self.buffer.set_template(template)
            self.object_id = template.name
        self.counts = {"predictions": 0, "dropped": 0, "rejected": 0}
        self._last_logged: dict[tuple, float] = {}
        self.latencies = deque(maxlen=200)
        self.last_human_wall = None
        self.last_human_stamp = None
        self.last_object_wall = None
        self.frame_id = p["frame_id"]
        self.input_frame = "world"

        self.pub_prediction = self.create_publisher(HOIPrediction, "hoi/prediction", 10)
        self.pub_markers = self.create_publisher(MarkerArray, "hoi/prediction/markers", 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, "diagnostics", 10)
        self.create_subscription(HumanPose, "hoi/human/pose", self.on_human, SENSOR)
        self.create_subscription(PoseStamped, "hoi/object/pose", self.on_object, SENSOR)
        self.create_subscription(Mesh, "hoi/object/mesh", self.on_mesh, LATCHED)
        self.create_subscription(String, "hoi/object/id", self.on_object_id, LATCHED)
        # diagnostics tick on the wall clock: they must report even while sim time stands still
        self.create_timer(1.0, self.publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.rate_timer = None
        self._set_rate(p["rate"])
        # held by the worker while it predicts and by a parameter change while it applies
        self._predict_lock = threading.Lock()
        self.add_on_set_parameters_callback(self.on_set_parameters)

        self._pending = None
        self._last_submitted = None
        self._wake = threading.Condition()
        self._running = True
        self._worker = threading.Thread(target=self._work, name="anticipator-inference", daemon=True)
        self._worker.start()
        self.get_logger().info(f"predicting with '{self.predictor.name}' ({cfg.past} past -> {self.horizon} future "
                               f"frames at {cfg.fps:g} fps, K={p['num_samples']})")

    # ------------------------------------------------------------------ parameters
    def _declare_parameters(self) -> dict:
        def desc(text, **ranges):
            return ParameterDescriptor(description=text, **ranges)

        def ints(lo, hi):
            return {"integer_range": [IntegerRange(from_value=lo, to_value=hi, step=1)]}

        def floats(lo, hi):
            return {"floating_point_range": [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]}

        specs = {
            "checkpoint": ("", desc("CoopDiff checkpoint (.safetensors); empty: the embedded default; "
                                    f"or a baseline: {', '.join(BASELINES)}")),
            "num_samples": (1, desc("K futures per prediction", **ints(1, 64))),
            "sampling_steps": (DEFAULT_DDIM_STEPS, desc("DDIM steps (ignored by ddpm, which runs all)",
                                                        **ints(1, 1000))),
            "sampler": ("ddim", desc("ddim or ddpm")),
            "device": ("cpu", desc("torch device, e.g. cpu or cuda:0")),
            "threads": (1, desc("torch CPU threads for inference; 0: torch's default. One thread avoids "
                                "OpenMP stalls when the CPU is shared", **ints(0, 256))),
            "correction": (False, desc("interaction correction during sampling (pull onto the contacted "
                                       "part, push out of the body); learned methods only")),
            "anchor_object": (True, desc("anchored in-painting: the object's predicted future continues from its "
                                         "last observed pose (learned methods only)")),
            "horizon": (0, desc("future frames per prediction; 0: the model's own (25); longer: "
                                "autoregressive rollout", **ints(0, 3000))),
            "seed": (0, desc("sampler seed; the same history gives the same samples",
                             **ints(0, 2**31 - 1))),
            "rate": (0.0, desc("predictions per second; 0: one per new history frame",
                               **floats(0.0, 200.0))),
            "stamp_tolerance": (0.010, desc("max stamp difference (s) to pair a human and an object pose",
                                            **floats(0.0, 0.1))),
            "max_gap": (0.2, desc("a longer input gap (s) restarts the history", **floats(0.01, 10.0))),
            "frame_id": ("", desc("frame_id of the outputs; empty: the input's")),
            "template_file": ("", desc("object mesh file, used until hoi/object/mesh arrives")),
        }
        values = {}
        for name, (default, descriptor) in specs.items():
            descriptor.read_only = name not in RUNTIME_PARAMETERS
            values[name] = self.declare_parameter(name, default, descriptor).value
        if values["sampler"] not in ("ddim", "ddpm"):
            raise ValueError(f"parameter sampler must be 'ddim' or 'ddpm', got '{values['sampler']}'")
        return values

    def on_set_parameters(self, params) -> SetParametersResult:
        """Apply run-time parameter changes (rclpy has already refused read-only ones and
        out-of-range values); all of a request or none of it."""
        changes = {p.name: p.value for p in params}
        if isinstance(self.predictor.method, BaselineMethod):
            if changes.get("correction"):
                return SetParametersResult(successful=False, reason=f"correction: '{self.predictor.name}' "
                                                                    "does not sample (learned methods only)")
            if "sampling_steps" in changes:
                return SetParametersResult(successful=False, reason=f"sampling_steps: '{self.predictor.name}' "
                                                                    "does not sample (learned methods only)")
        with self._predict_lock:  # never between two steps of one prediction
            for name, value in changes.items():
                if name == "num_samples":
                    self.predictor.set_num_samples(value)
                elif name == "sampling_steps":
                    self.predictor.set_sampling_steps(value)
                elif name == "correction":
                    self.predictor.set_correction(value)
                elif name == "seed":
                    self.predictor.set_seed(value)
                elif name == "horizon":
                    self.horizon = value or self.predictor.cfg.future
                elif name == "frame_id":
                    self.frame_id = value
                elif name == "rate":
                    self._set_rate(value)
            self.params.update(changes)
        self.get_logger().info("parameters set: " + ", ".join(f"{k}={v}" for k, v in changes.items()))
        return SetParametersResult(successful=True)

    def _set_rate(self, rate: float) -> None:
        if self.rate_timer is not None:
            self.destroy_timer(self.rate_timer)
            self.rate_timer = None
        if rate > 0:
            self.rate_timer = self.create_timer(1.0 / rate, self.submit_latest)

    # ------------------------------------------------------------------ input
    def _reject(self, what: str, why: str) -> None:
        """Count and log a dropped message; each kind of problem is throttled on its own."""
        self.counts["rejected"] += 1
        cause = (what, "".join(c for c in why if not c.isdigit()))
        now = time.monotonic()
        if now - self._last_logged.get(cause, -np.inf) >= THROTTLE_S:
            self._last_logged[cause] = now
            self.get_logger().warning(f"dropped {what}: {why}")

    def on_human(self, msg: HumanPose) -> None:
        self.last_human_wall = time.monotonic()
        try:
            arrays = conv.human_pose_arrays(msg)
        except ValueError as exc:
            return self._reject("HumanPose", str(exc))
        stamp = conv.stamp_seconds(msg.header.stamp)
        if self.last_human_stamp is not None and stamp <= self.last_human_stamp:
            if self.last_human_stamp - stamp <= self.params["max_gap"]:
                return self._reject("HumanPose", f"stamp {stamp:.3f} s is not after {self.last_human_stamp:.3f} s")
            self.buffer.reset("time jumped back")
            self.get_logger().info(f"time jumped back to {stamp:.3f} s: history restarted")
        self.last_human_stamp = stamp
        self.input_frame = msg.header.frame_id or self.input_frame
        if self.buffer.add_human(stamp, arrays["joints"], arrays["local_rotations"]):
            self._on_new_frame()
        elif self.last_object_wall is None:
            self.get_logger().info("waiting for hoi/object/pose", throttle_duration_sec=THROTTLE_S)

    def on_object(self, msg: PoseStamped) -> None:
        self.last_object_wall = time.monotonic()
        try:
            rot, trans = conv.pose_arrays(msg.pose)
            if not np.all(np.isfinite(trans)):
                raise ValueError("position is not finite")
        except ValueError as exc:
            return self._reject("PoseStamped", str(exc))
        if self.buffer.add_object(conv.stamp_seconds(msg.header.stamp), rot, trans):
            self._on_new_frame()

    def on_mesh(self, msg: Mesh) -> None:
        try:
            self.buffer.set_template(conv.template_from_mesh(self.object_id, msg))
        except ValueError as exc:
            return self._reject("Mesh", str(exc))
        self.mesh_msg = msg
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
        elif self.mesh_msg is not None:  # another object: restarts the history
            self.buffer.set_template(conv.template_from_mesh(self.object_id, self.mesh_msg))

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
        frame_id = self.frame_id or self.input_frame
        with self._wake:
            if self._pending is not None:
                self.counts["dropped"] += 1
            self._pending = (history, frame_id, self.object_id, self.buffer.template)
            self._wake.notify()

    def _work(self) -> None:
        while True:
            with self._wake:
                while self._running and self._pending is None:
                    self._wake.wait()
                if not self._running:
                    return
                history, frame_id, object_id, template = self._pending
                self._pending = None
            started = time.perf_counter()
            try:
                with self._predict_lock:
                    pred = (self.predictor.rollout(history, self.horizon)
                            if self.horizon != self.predictor.cfg.future else self.predictor.predict(history))
            except Exception as exc:  # a bad history must not kill the worker
                self.get_logger().error(f"prediction failed: {exc}", throttle_duration_sec=THROTTLE_S)
                continue
            self.latencies.append(1000 * (time.perf_counter() - started))
            stamp = float(history.stamps[-1])
            self.pub_prediction.publish(conv.prediction_msg(conv.live_types, stamp, frame_id, object_id, pred))
            if self.pub_markers.get_subscription_count():  # markers cost time: only when someone looks
                self.pub_markers.publish(prediction_markers(conv.live_types, stamp, frame_id, pred, template))
            self.counts["predictions"] += 1

    def destroy_node(self):
        with self._wake:
            self._running = False
            self._wake.notify()
        self._worker.join(timeout=5.0)
        return super().destroy_node()

    # ------------------------------------------------------------------ diagnostics
    def status(self) -> tuple[int, str]:
        now = time.monotonic()
        if self.last_human_wall is None:
            return DiagnosticStatus.WARN, "waiting for hoi/human/pose"
        if now - self.last_human_wall > STALE_INPUT_S:
            return DiagnosticStatus.WARN, f"no human pose for {now - self.last_human_wall:.1f} s: predictions stopped"
        if self.buffer.template is None:
            return DiagnosticStatus.WARN, "waiting for the object mesh"
        if self.last_object_wall is None:
            return DiagnosticStatus.WARN, "waiting for hoi/object/pose"
        if now - self.last_object_wall > STALE_INPUT_S:
            return DiagnosticStatus.WARN, f"no object pose for {now - self.last_object_wall:.1f} s: predictions stopped"
        if not self.buffer.ready():
            return DiagnosticStatus.OK, f"filling history ({len(self.buffer.frames)}/{self.buffer.past})"
        return DiagnosticStatus.OK, "predicting"

    def publish_diagnostics(self) -> None:
        level, message = self.status()
        lat = np.array(self.latencies)
        p50, p95 = (f"{np.percentile(lat, q):.2f}" for q in (50, 95)) if len(lat) else ("-", "-")
        values = {"inference_latency_ms_p50": p50, "inference_latency_ms_p95": p95,
                  "buffer_fill": f"{self.buffer.fill:.2f}", "history_resets": str(self.buffer.resets),
                  "last_reset_reason": self.buffer.last_reset_reason, "method": self.predictor.name,
                  **{k: str(v) for k, v in self.counts.items()}}
        status = DiagnosticStatus(level=level, name="coopdiff_ros: anticipator", message=message,
                                  hardware_id=self.get_fully_qualified_name(),
                                  values=[KeyValue(key=k, value=v) for k, v in values.items()])
        self.pub_diag.publish(DiagnosticArray(header=conv.header_msg(conv.live_types, self._now(), ""),
                                              status=[status]))

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9


def main(args=None) -> None:
    rclpy.init(args=args)
    node = None
    try:
        try:
            node = Anticipator()
        except (ValueError, CheckpointError, InvalidParameterValueException, OSError) as exc:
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
