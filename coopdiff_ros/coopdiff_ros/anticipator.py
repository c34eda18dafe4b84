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
This node is an adapter: it converts messages into calls of the core's live
pipeline (coopdiff_core.live.LivePipeline: input gate, guarded predictor,
worker thread) and publishes what the pipeline gives.
"""

from __future__ import annotations

import sys

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from coopdiff_core.io import messages as conv
from coopdiff_core.live import LivePipeline, Step
from coopdiff_core.model.checkpoint import CheckpointError
from coopdiff_core.model.onnx_network import OnnxExportError
from coopdiff_msgs.msg import HOIPrediction, HumanPose, PredictionQuality
from coopdiff_ros.markers import prediction_markers
from coopdiff_ros.mesh_gate import MeshGate
from coopdiff_ros.message_types import live_types
from coopdiff_ros.parameters import PARAMETERS, descriptor
from coopdiff_ros.qos import LATCHED, SENSOR


class Anticipator(Node):
    def __init__(self, **kwargs):
        super().__init__("anticipator", **kwargs)
        p = {q.name: self.declare_parameter(q.name, q.default, descriptor(q)).value for q in PARAMETERS}
        # in a child process, started first to come up while the model loads: a huge mesh is refused
        # there, without holding this process's threads
        self.mesh_gate = MeshGate(self, "hoi/object/mesh", p["max_mesh_vertices"], self.on_mesh,
                                  lambda why: self.live.gate.reject("Mesh", why))
        try:
            self.live = LivePipeline(p, self.publish_prediction, self._clock_for_stamps, self._log)
        except BaseException:
            self.mesh_gate.close()
            raise
        self.pub_prediction = self.create_publisher(HOIPrediction, "hoi/prediction", 10)
        self.pub_markers = self.create_publisher(MarkerArray, "hoi/prediction/markers", 10)
        self.pub_quality = self.create_publisher(PredictionQuality, "hoi/prediction/quality", 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, "diagnostics", 10)
        # taken as bytes and deserialized here, so that bytes of another message definition are counted and said
        self.create_subscription(HumanPose, "hoi/human/pose", self.on_human, SENSOR, raw=True)
        self.create_subscription(PoseStamped, "hoi/object/pose", self.on_object, SENSOR, raw=True)
        self.create_subscription(String, "hoi/object/id", lambda msg: self.live.gate.name_object(msg.data), LATCHED)
        # diagnostics tick on the wall clock: they must report even while sim time stands still
        self.create_timer(1.0, self.publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.rate_timer = None
        self._set_rate(p["rate"])
        self.add_on_set_parameters_callback(self.check_parameters)
        self.add_post_set_parameters_callback(self.apply_parameters)
        if not self.mesh_gate.wait_ready():
            self.get_logger().error("the mesh receiver did not start: hoi/object/mesh is not received")
        predictor = self.live.predictor
        self.get_logger().info(f"predicting with '{predictor.name}' ({predictor.cfg.past} past -> "
                               f"{self.live.guarded.horizon} future frames at {predictor.cfg.fps:g} fps, "
                               f"K={p['num_samples']})")

    # ------------------------------------------------------------------ parameters
    def check_parameters(self, params) -> SetParametersResult:
        """Refuse a run-time change the pipeline cannot apply (rclpy has already refused read-only ones and
        out-of-range values); all of a request or none of it. Nothing is applied here."""
        try:
            self.live.check({p.name: p.value for p in params})
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def apply_parameters(self, params) -> None:
        """Apply a change that check_parameters accepted: the pipeline's share between two predictions."""
        changes = {p.name: p.value for p in params}
        self.live.apply(changes)
        if "rate" in changes:
            self._set_rate(changes["rate"])
        if "max_mesh_vertices" in changes:
            self.mesh_gate.set_limit(changes["max_mesh_vertices"])
        self.get_logger().info("parameters set: " + ", ".join(f"{k}={v}" for k, v in changes.items()))

    def _set_rate(self, rate: float) -> None:
        if self.rate_timer is not None:
            self.destroy_timer(self.rate_timer)
            self.rate_timer = None
        if rate > 0:
            self.rate_timer = self.create_timer(1.0 / rate, self.live.submit)

    # ------------------------------------------------------------------ input
    def _log(self, level: str, text: str) -> None:
        # one call site per severity: rclpy refuses a call site whose severity changes
        if level == "error":
            self.get_logger().error(text)
        elif level == "warning":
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
            self.live.gate.reject(what, f"{len(raw)} bytes that are not a {what} of today's definition (recorded "
                                        "with an older one? remake the bag: bags/README.md)", "undecodable")
            return None

    def on_human(self, raw: bytes) -> None:
        gate = self.live.gate
        gate.arrived("HumanPose")
        msg = self._deserialized(raw, HumanPose, "HumanPose")
        if msg is None:
            return
        try:
            arrays = conv.tracked_pose_arrays(msg, gate.skeleton)
        except ValueError as exc:
            return gate.reject("HumanPose", str(exc))
        if gate.human(conv.stamp_seconds(msg.header.stamp), msg.header.frame_id or "world", arrays):
            self._on_new_frame()

    def on_object(self, raw: bytes) -> None:
        gate = self.live.gate
        gate.arrived("PoseStamped")
        msg = self._deserialized(raw, PoseStamped, "PoseStamped")
        if msg is None:
            return
        try:
            rotation, translation = conv.pose_arrays(msg.pose)
        except ValueError as exc:
            return gate.reject("PoseStamped", str(exc))
        if gate.object(conv.stamp_seconds(msg.header.stamp), msg.header.frame_id or "world", rotation, translation):
            self._on_new_frame()

    def on_mesh(self, raw: bytes) -> None:
        """A serialised mesh within max_mesh_vertices (the mesh gate refused larger ones)."""
        if self.live.gate.mesh(raw):
            self._on_new_frame()

    def _on_new_frame(self) -> None:
        if self.live.settings["rate"] == 0:
            self.live.submit()

    # ------------------------------------------------------------------ output
    def publish_prediction(self, step: Step, frame_id: str, object_id: str) -> None:
        """The pipeline's step as HOIPrediction (and markers), on the pipeline's worker thread."""
        stamp, guarded = float(step.history.stamps[-1]), self.live.guarded
        self.pub_prediction.publish(conv.prediction_msg(live_types, stamp, frame_id, object_id, step.published,
                                                        guarded.method, guarded.object_method, step.regions))
        if self.pub_markers.get_subscription_count():  # markers cost time: only when someone looks
            self.pub_markers.publish(prediction_markers(stamp, frame_id, step.published, step.history.template,
                                                        step.regions, self.live.settings["region_frame"]))

    def publish_diagnostics(self) -> None:
        fields = self.live.quality_fields()
        if fields is not None:
            stamp = fields.pop("stamp")
            self.pub_quality.publish(PredictionQuality(
                header=conv.header_msg(live_types, stamp if stamp == stamp else self._now(), self.live.frame_id),
                window=conv.duration_msg(live_types, self.live.guarded.monitor.window_s), **fields))
        warn, message = self.live.status()
        status = DiagnosticStatus(level=DiagnosticStatus.WARN if warn else DiagnosticStatus.OK,
                                  name="coopdiff_ros: anticipator", message=message,
                                  hardware_id=self.get_fully_qualified_name(),
                                  values=[KeyValue(key=k, value=v) for k, v in self.live.diagnostic_values().items()])
        self.pub_diag.publish(DiagnosticArray(header=conv.header_msg(live_types, self._now(), ""), status=[status]))

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def destroy_node(self):
        self.mesh_gate.close()
        self.live.close()
        return super().destroy_node()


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
