"""The built coopdiff_msgs package (rclpy) and the bag typestore agree, over real Fast DDS."""

import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import rclpy
from rclpy.serialization import deserialize_message, serialize_message

from coopdiff_msgs.msg import ContactSet, HOIPrediction, HumanPose, PredictionQuality
from coopdiff_core.io import bags, messages as conv
from coopdiff_ros.message_types import live_types

from .test_bags import handmade_sequence

pytestmark = pytest.mark.system


def test_live_and_bag_types_share_one_wire_format():
    seq = handmade_sequence(5)
    live = conv.human_pose_msg(live_types, seq.stamps[3], "map", seq.body_model, seq.local_rotations[3],
                               seq.pelvis[3], seq.joints[3], seq.betas)
    assert isinstance(live, HumanPose)
    raw = serialize_message(live)
    from_bag_side = bags.typestore().deserialize_cdr(raw, "coopdiff_msgs/msg/HumanPose")
    back = conv.human_pose_arrays(from_bag_side)
    np.testing.assert_allclose(back["joints"], seq.joints[3])
    np.testing.assert_allclose(back["local_rotations"], seq.local_rotations[3], atol=1e-12)
    # and the other way: bag bytes decode as live messages
    bag_msg = conv.contact_set_msg(bags.bag_types, seq.stamps[4], "map", "box", 0.02, seq.contact_regions[4],
                                   seq.object_vertices()[4])
    raw_bag = bytes(bags.typestore().serialize_cdr(bag_msg, "coopdiff_msgs/msg/ContactSet"))
    live_contact = deserialize_message(raw_bag, ContactSet)
    assert list(live_contact.template_indices) == list(bag_msg.template_indices)
    assert list(live_contact.region_names) == list(bag_msg.region_names)


def test_every_msg_field_is_known_to_both():
    for cls, name in ((HumanPose, "HumanPose"), (ContactSet, "ContactSet"), (HOIPrediction, "HOIPrediction"),
                      (PredictionQuality, "PredictionQuality")):
        live_fields = list(cls.get_fields_and_field_types())
        bag_fields = [f[0] for f in bags.typestore().fielddefs[f"coopdiff_msgs/msg/{name}"][1]]
        assert live_fields == bag_fields, name


PUBLISHER = textwrap.dedent("""
    import sys, time, rclpy
    from rclpy.qos import qos_profile_sensor_data
    from coopdiff_core.io import messages as conv
    from coopdiff_ros.message_types import live_types
    from tests.test_bags import handmade_sequence
    seq = handmade_sequence(10)
    rclpy.init()
    node = rclpy.create_node("test_pose_publisher")
    pub = node.create_publisher(live_types("coopdiff_msgs/msg/HumanPose"), "/hoi/human/pose",
                                qos_profile_sensor_data)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        for i in range(10):
            pub.publish(conv.human_pose_msg(live_types, seq.stamps[i], "map", seq.body_model,
                                            seq.local_rotations[i], seq.pelvis[i], seq.joints[i], seq.betas))
            time.sleep(0.02)
    node.destroy_node()
    rclpy.shutdown()
""")


def test_human_pose_across_processes(tmp_path):
    """A HumanPose published by another process arrives intact over Fast DDS (loopback)."""
    from rclpy.qos import qos_profile_sensor_data

    repo = Path(__file__).resolve().parents[1]
    proc = subprocess.Popen([sys.executable, "-c", PUBLISHER], cwd=repo)
    rclpy.init()
    try:
        node = rclpy.create_node("test_pose_subscriber")
        got = []
        node.create_subscription(HumanPose, "/hoi/human/pose", got.append, qos_profile_sensor_data)
        deadline = time.monotonic() + 20
        while not got and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        assert got, "no HumanPose arrived from the other process within 20 s"
        arrays = conv.human_pose_arrays(got[0])
        seq = handmade_sequence(10)
        i = int(np.argmin(np.abs(seq.stamps - conv.stamp_seconds(got[0].header.stamp))))
        np.testing.assert_allclose(arrays["joints"], seq.joints[i])
        node.destroy_node()
    finally:
        rclpy.shutdown()
        proc.kill()
        proc.wait()


def test_predictions_keep_millimetres_far_from_the_world_origin():
    """At 1e6 m a float32 keeps 6 cm; HOIPrediction's float64 origin keeps the offsets small."""
    from rclpy.serialization import deserialize_message, serialize_message

    from coopdiff_core.evaluate import history_of
    from coopdiff_core.predictor import Predictor

    seq = handmade_sequence(40)
    far = np.array([1e6, -2e6, 3e5])
    seq.joints, seq.pelvis, seq.object_translation = seq.joints + far, seq.pelvis + far, seq.object_translation + far
    predictor = Predictor.baseline("constant_velocity", num_samples=2)
    pred = predictor.predict(history_of(seq, 0, predictor.cfg))
    msg = deserialize_message(serialize_message(conv.prediction_msg(live_types, 1.0, "map", "box", pred)),
                              HOIPrediction)
    back = conv.prediction_arrays(msg)
    assert np.abs(back["joints"] - pred.joints).max() < 1e-3
    assert np.abs(back["contact_points"] - pred.contact_points).max() < 1e-3
    assert np.abs(back["object_translation"] - pred.object_translation).max() < 1e-6
    assert np.abs(pred.joints - far).max() < 5.0  # the person is there, not at the origin
    joint_r, object_r = np.linspace(0.01, 0.3, 25 * 22).reshape(25, 22), np.linspace(0.02, 0.5, 25)
    with_regions = deserialize_message(serialize_message(conv.prediction_msg(
        live_types, 1.0, "map", "box", pred, regions=(0.9, joint_r, object_r))), HOIPrediction)
    back = conv.prediction_arrays(with_regions)
    assert back["coverage"] == pytest.approx(0.9)
    np.testing.assert_allclose(back["joint_radius"], joint_r, rtol=1e-6)
    np.testing.assert_allclose(back["object_radius"], object_r, rtol=1e-6)
