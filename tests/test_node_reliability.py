"""The node under bad input it must survive, over real Fast DDS: each bad message is dropped or
restarts the history, is counted in diagnostics, and predictions go on (the issue's defect list)."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus

from coopdiff_core.body import JOINT_NAMES
from coopdiff_core.skeletons import Skeleton
from coopdiff_core.io import messages as conv
from coopdiff_ros.message_types import live_types
from coopdiff_core.io.bags import HUMAN_TOPIC, MESH_TOPIC, OBJECT_ID_TOPIC, OBJECT_TOPIC
from coopdiff_ros.qos import LATCHED, STREAM
from coopdiff_ros.tools.recovery import huge_mesh_cdr

from .test_bags import handmade_sequence
from .test_node import NodeProcess, Planner, values, wait_node_ready

pytestmark = pytest.mark.system


@pytest.fixture
def ros():
    rclpy.init()
    yield
    rclpy.shutdown()


class Stream:
    """Publishes the handmade sequence at 30 Hz, frame by frame, with a hook to spoil a frame."""

    def __init__(self, node):
        t = live_types
        self.t, self.seq = t, handmade_sequence(300)
        self.human = node.create_publisher(t("coopdiff_msgs/msg/HumanPose"), HUMAN_TOPIC, STREAM)
        self.obj = node.create_publisher(t("geometry_msgs/msg/PoseStamped"), OBJECT_TOPIC, STREAM)
        self.mesh = node.create_publisher(t("shape_msgs/msg/Mesh"), MESH_TOPIC, LATCHED)
        self.ident = node.create_publisher(t("std_msgs/msg/String"), OBJECT_ID_TOPIC, LATCHED)
        self.mesh.publish(conv.mesh_msg(t, self.seq.template))
        self.ident.publish(t("std_msgs/msg/String")(data=self.seq.template.name))
        self.i = 0

    def human_msg(self, i, stamp=None, joints=None, frame="map"):
        s = self.seq
        return conv.human_pose_msg(self.t, s.stamps[i] if stamp is None else stamp, frame, s.body_model,
                                   s.local_rotations[i], s.pelvis[i], s.joints[i] if joints is None else joints,
                                   s.betas)

    def object_msg(self, i, stamp=None, frame="map", translation=None):
        s = self.seq
        return conv.object_pose_msg(self.t, s.stamps[i] if stamp is None else stamp, frame, s.object_rotation[i],
                                    s.object_translation[i] if translation is None else translation)

    def frames(self, n, human=None, obj=None):
        """n good frames at 30 Hz; human(i) / obj(i) may return a replacement message (or None: skip)."""
        for _ in range(n):
            i = self.i % len(self.seq.stamps)
            self.human.publish(human(i) if human else self.human_msg(i))
            o = obj(i) if obj else self.object_msg(i)
            if o is not None:
                self.obj.publish(o)
            self.i += 1
            time.sleep(1 / 30)

    def until(self, condition, timeout: float, human=None) -> bool:
        """Good frames until condition() holds: the node predicts only once the latched mesh has come
        through its receiver process, which on a loaded machine takes a while."""
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                return False
            self.frames(5, human)
        return True


def test_bad_input_is_counted_and_predictions_go_on(ros, tmp_path):
    node = NodeProcess(tmp_path, checkpoint="constant_velocity", fallback="off")
    planner = Planner()
    stream = Stream(planner.node)
    try:
        wait_node_ready(planner, node)
        assert stream.until(lambda: len(planner.predictions) > 5, 20.0), node.text()[-2000:]

        # every human pose NaN for 2 s: diagnostics say so (not "predicting")
        bad = np.full((22, 3), np.nan)
        stream.frames(60, human=lambda i: stream.human_msg(i, joints=bad))
        status = planner.last_status()
        assert status.level == DiagnosticStatus.WARN and "rejected" in status.message and "NaN" in status.message, status.message

        # an object pose in another frame: dropped, counted, named
        stream.frames(15)
        stream.frames(3, obj=lambda i: stream.object_msg(i, frame="odom"))
        stream.frames(15)
        assert planner.wait_for(lambda: int(values(planner)["mixed_frames"]) == 3, 3.0), values(planner)
        assert "'odom' is not the human pose's 'map'" in node.text()

        # one object pose stamped 1000 s later: dropped, and pairing is not held back
        count = len(planner.predictions)
        stream.frames(1, obj=lambda i: stream.object_msg(i, stamp=stream.seq.stamps[i] + 1000))
        stream.frames(30)
        assert planner.wait_for(lambda: len(planner.predictions) >= count + 15, 3.0), (
            len(planner.predictions) - count, node.text()[-1500:])
        assert "ahead of the human poses" in node.text()

        # a stamp 1000 s ahead of the node's (wall) clock: dropped as too far in the future
        stream.frames(1, human=lambda i: stream.human_msg(i, stamp=time.time() + 1000))
        stream.frames(5)
        assert "ahead of the node's clock" in node.text()

        # the person jumps 1e6 m for one frame: the history restarts on both sides, counted
        before = int(values(planner)["history_resets"])
        far = stream.seq.joints + np.array([1e6, 0, 0])
        stream.frames(1, human=lambda i: stream.human_msg(i, joints=far[i]), obj=lambda i: None)
        stream.frames(30)
        assert planner.wait_for(lambda: int(values(planner)["jumps"]) >= 2, 3.0), values(planner)
        assert int(values(planner)["history_resets"]) >= before + 2
        last = planner.predictions[-1]
        assert np.abs(conv.prediction_arrays(last)["joints"]).max() < 100, "a prediction mixed both sides"

        # a 2,000,000-vertex mesh: refused from its size, without stopping the predictions
        count, started = len(planner.predictions), time.monotonic()
        # from another thread: publishing 48 MB takes a while, and the stream must go on meanwhile
        sender = threading.Thread(target=stream.mesh.publish, args=(huge_mesh_cdr(2_000_000),))
        sender.start()
        stream.frames(30)
        sender.join()
        assert time.monotonic() - started < 5.0
        assert len(planner.predictions) >= count + 15, len(planner.predictions) - count
        # the receiver process takes the 48 MB message at its own pace: on a loaded machine the
        # refusal may come after the 30 frames have gone
        assert planner.wait_for(lambda: "more than max_mesh_vertices" in node.text(), 15.0), node.text()[-1500:]
        # decoded as message objects it stalled the node for seconds; a loaded machine may still drop a
        # frame or two (newest history wins), so this checks for a stall, not for the 30 Hz target
        stamps = sorted(conv.stamp_seconds(m.header.stamp) for m in planner.predictions[count:])
        assert max(np.diff(stamps)) < 0.5, "the node stalled while the mesh came in"
        assert node.proc.poll() is None
        assert planner.wait_for(lambda: planner.last_status().message == "predicting", 3.0), planner.last_status()
    finally:
        planner.close()
        node.stop()


def test_tracker_skeleton_input_with_missing_and_unconfident_joints(ros, tmp_path):
    """skeleton:=coco17: positions only in the tracker's own joints, some NaN, some under
    min_joint_confidence; the node fills them and predicts the 22 body joints. A pose with
    too few usable joints is rejected and counted."""
    node = NodeProcess(tmp_path, skeleton="coco17", min_joint_confidence=0.5, fallback="off")
    planner = Planner()
    stream = Stream(planner.node)
    coco = Skeleton("coco17")
    index = {n: i for i, n in enumerate(coco.joint_names)}

    def tracked(i, unseen=("nose", "left_eye"), unsure=("right_ear", "left_wrist")):
        positions = coco.from_body(stream.seq.joints[i])
        positions[[index[n] for n in unseen]] = np.nan
        confidence = np.ones(17, np.float32)
        confidence[[index[n] for n in unsure]] = 0.2
        return conv.human_pose_msg(stream.t, stream.seq.stamps[i], "map", "measured", None, np.zeros(3),
                                   positions, [], joint_names=coco.joint_names, confidence=confidence)

    try:
        wait_node_ready(planner, node)
        assert stream.until(lambda: len(planner.predictions) > 10, 20.0, tracked), node.text()[-2000:]
        arrays = conv.prediction_arrays(planner.predictions[-1])
        assert arrays["joints"].shape[-2:] == (22, 3) and np.isfinite(arrays["joints"]).all()
        assert tuple(planner.predictions[-1].joint_names) == JOINT_NAMES
        assert int(values(planner)["rejected"]) == 0
        legs_only = tuple(n for n in coco.joint_names if "knee" not in n and "ankle" not in n)
        stream.frames(5, human=lambda i: tracked(i, unseen=legs_only))  # 4 body joints: too few
        assert planner.wait_for(lambda: int(values(planner)["rejected"]) >= 5, 3.0), values(planner)
        assert "fewer than min_usable_joints" in node.text()
        # the SMPL-H names are not the coco17 layout: refused with the reason
        stream.frames(1)
        assert "must be the coco17 joints in order" in node.text()
    finally:
        planner.close()
        node.stop()


def test_positions_only_poses_get_fitted_rotations(ros, tmp_path):
    node = NodeProcess(tmp_path, fallback="off")
    planner = Planner()
    stream = Stream(planner.node)
    s = stream.seq

    def positions_only(i):
        return conv.human_pose_msg(stream.t, s.stamps[i], "map", "measured", None, s.pelvis[i], s.joints[i], s.betas)

    try:
        wait_node_ready(planner, node)
        assert stream.until(lambda: len(planner.predictions) > 10, 20.0, positions_only), node.text()[-2000:]
        assert int(values(planner)["rejected"]) == 0
        arrays = conv.prediction_arrays(planner.predictions[-1])
        assert np.isfinite(arrays["joints"]).all()
    finally:
        planner.close()
        node.stop()
