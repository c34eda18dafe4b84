"""The anticipator node in its own process, a planner-like subscriber and the replay in this one,
over real Fast DDS on loopback."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray

from coopdiff_msgs.msg import HOIPrediction, HumanPose
from coopdiff_core.io import messages as conv
from coopdiff_ros.message_types import live_types
from coopdiff_core.io.bags import HUMAN_TOPIC, MESH_TOPIC, OBJECT_ID_TOPIC, OBJECT_TOPIC, write_sequence_bag
from coopdiff_ros.tools.bench_cli import rss_mb
from coopdiff_ros.qos import LATCHED, STREAM
from coopdiff_ros.replay import BagPlayer, read_bag
from coopdiff_ros.spinner import Spinner

from .processes import LoggedProcess
from .test_bags import handmade_sequence

pytestmark = pytest.mark.system

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    return write_sequence_bag(handmade_sequence(45), tmp_path_factory.mktemp("bags") / "handmade")


class NodeProcess(LoggedProcess):
    """`anticipator` started as its console script would be, with parameters."""

    def __init__(self, tmp_path, **params):
        args = [x for k, v in params.items() for x in ("-p", f"{k}:={v}")]
        super().__init__([sys.executable, "-m", "coopdiff_ros.anticipator", "--ros-args", *args],
                         tmp_path / "node.log", cwd=REPO,
                         env=dict(os.environ, PYTHONUNBUFFERED="1", RCUTILS_LOGGING_BUFFERED_STREAM="0"))

    def rss_mb(self) -> float:
        return rss_mb(self.proc.pid)


def wait_for(condition, timeout: float) -> bool:
    """Whether condition() became true within timeout seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.05)
    return condition()


def values(planner) -> dict[str, str]:
    """The key-value pairs of the planner's latest diagnostics status."""
    return {kv.key: kv.value for kv in planner.last_status().values}


class Planner:
    """A subscriber like a planner's: predictions and diagnostics, spun in a thread."""

    def __init__(self):
        self.node = rclpy.create_node("test_planner")
        self.predictions: list[HOIPrediction] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.node.create_subscription(HOIPrediction, "/hoi/prediction", self.predictions.append, 100)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, 10)
        self.spinner = Spinner(self.node)

    def wait_for(self, condition, timeout: float) -> bool:
        return wait_for(condition, timeout)

    def last_status(self):
        return self.diagnostics[-1].status[0] if self.diagnostics else None

    def close(self):
        self.spinner.shutdown()
        self.node.destroy_node()


@pytest.fixture
def ros():
    rclpy.init()
    yield
    rclpy.shutdown()


def wait_node_ready(planner: Planner, node: NodeProcess, timeout=120.0):
    ok = planner.wait_for(lambda: planner.diagnostics or node.proc.poll() is not None, timeout)
    assert ok and node.proc.poll() is None, f"node did not come up:\n{node.text()[-3000:]}"


def play(bag_messages, rate=1.0, **kwargs):
    player = BagPlayer(bag_messages, rate, **kwargs)
    spinner = Spinner(player)
    assert player.wait_for_subscribers(20.0)
    time.sleep(0.5)  # let the latched mesh reach the node first
    player.play()
    return player, spinner


def stop_playing(player, spinner) -> None:
    player.stop.set()
    spinner.shutdown()
    player.destroy_node()


def test_replay_yields_one_prediction_per_history_frame(ros, bag, tmp_path):
    node = NodeProcess(tmp_path, checkpoint="constant_velocity", num_samples=2)
    planner = Planner()
    try:
        wait_node_ready(planner, node)
        messages = read_bag(bag)
        frames = sum(1 for m in messages if m[1] == HUMAN_TOPIC)
        # 300 ms a frame: slow enough that no history is superseded, even on a machine busy with other work
        player, spinner = play(messages, rate=0.1)
        expected = frames - 10 + 1
        planner.wait_for(lambda: len(planner.predictions) >= expected, 40.0)
        time.sleep(1.0)
        got = sorted(round(conv.stamp_seconds(m.header.stamp), 4) for m in planner.predictions)
        assert len(planner.predictions) == expected, (got, node.text()[-2000:])
        msg = planner.predictions[-1]
        assert (msg.num_samples, msg.horizon, len(msg.joint_names)) == (2, 25, 22)
        arrays = conv.prediction_arrays(msg)
        assert arrays["joints"].shape == (2, 25, 22, 3) and arrays["object_translation"].shape == (2, 25, 3)
        assert arrays["contact_probability"].shape == (2, 25, 22) and arrays["contact_points"].shape == (2, 25, 22, 3)
        assert all(np.all(np.isfinite(v)) for v in arrays.values() if isinstance(v, np.ndarray))
        assert arrays["joint_radius"] is None and msg.coverage == 0.0  # a baseline has no calibration
        assert msg.header.frame_id == "map"
        stamps = sorted(conv.stamp_seconds(m.header.stamp) for m in planner.predictions)
        seq = handmade_sequence(45)
        np.testing.assert_allclose(stamps, seq.stamps[9:], atol=1e-6)  # stamped with the last history frame
        # human stream stops: predictions stop, diagnostics say why
        count = len(planner.predictions)
        assert planner.wait_for(lambda: "nothing on hoi/human/pose" in planner.last_status().message, 5.0)
        assert len(planner.predictions) == count
        status = values(planner)
        assert int(status["predictions"]) == expected and status["dropped"] == "0"
        assert float(status["inference_latency_ms_p50"]) > 0
        spinner.shutdown()
        player.destroy_node()
    finally:
        planner.close()
        node.stop()


def test_bad_messages_are_dropped_and_the_node_keeps_running(ros, bag, tmp_path):
    node = NodeProcess(tmp_path, checkpoint="constant_velocity")
    planner = Planner()
    pub_node = rclpy.create_node("test_bad_publisher")
    try:
        wait_node_ready(planner, node)
        human = pub_node.create_publisher(HumanPose, HUMAN_TOPIC, STREAM)
        obj = pub_node.create_publisher(live_types("geometry_msgs/msg/PoseStamped"), OBJECT_TOPIC, STREAM)
        mesh = pub_node.create_publisher(live_types("shape_msgs/msg/Mesh"), MESH_TOPIC, LATCHED)
        ident = pub_node.create_publisher(live_types("std_msgs/msg/String"), OBJECT_ID_TOPIC, LATCHED)
        seq = handmade_sequence(45)
        t = live_types
        deadline = time.monotonic() + 20
        # every stream matched first (the mesh's reader is the mesh gate's own process): the phases below are timed
        while (any(p.get_subscription_count() == 0 for p in (human, obj, mesh, ident))
               and time.monotonic() < deadline):
            time.sleep(0.05)

        def human_msg(i, stamp=None, joints=None):
            return conv.human_pose_msg(t, seq.stamps[i] if stamp is None else stamp, "map", seq.body_model,
                                       seq.local_rotations[i], seq.pelvis[i],
                                       seq.joints[i] if joints is None else joints, seq.betas)

        # no object pose yet: the node waits and says so
        for i in range(12):
            human.publish(human_msg(i))
            time.sleep(0.02)
        mesh.publish(conv.mesh_msg(t, seq.template))
        ident.publish(t("std_msgs/msg/String")(data=seq.template.name))
        n_diag = len(planner.diagnostics)
        for i in range(12, 24):
            human.publish(human_msg(i))
            time.sleep(0.2)  # 2.4 s of human poses alone
        messages = [d.status[0].message for d in planner.diagnostics[n_diag:]]
        assert any("waiting for hoi/object/pose" in m for m in messages), (messages, node.text())
        assert planner.predictions == []
        # now bad messages among good ones
        for i in range(24, 45):
            obj.publish(conv.object_pose_msg(t, seq.stamps[i], "map", seq.object_rotation[i],
                                             seq.object_translation[i]))
            if i == 30:
                wrong = human_msg(i)
                wrong.joint_positions = wrong.joint_positions[:10]
                human.publish(wrong)                                   # wrong joint count
            elif i == 32:
                human.publish(human_msg(i, joints=np.full((22, 3), np.nan)))  # NaN
            elif i == 34:
                human.publish(human_msg(i, stamp=seq.stamps[i - 3]))   # stamp goes back
            else:
                human.publish(human_msg(i))
            time.sleep(0.03)
        assert planner.wait_for(lambda: len(planner.predictions) > 0, 10.0), node.text()[-3000:]
        assert planner.wait_for(lambda: int(values(planner)["rejected"]) == 3, 5.0)
        assert node.proc.poll() is None
        log = node.text()
        assert "waiting for hoi/object/pose" in log
        assert "dropped HumanPose" in log and "NaN" in log
        # a burst of 1000 messages in one second: the node survives and its memory stays flat
        def burst(offset):
            for k in range(1000):
                i = k % 45
                stamp = offset + k / 1000.0
                human.publish(human_msg(i, stamp=stamp))
                obj.publish(conv.object_pose_msg(t, stamp, "map", seq.object_rotation[i], seq.object_translation[i]))
                time.sleep(0.001)

        burst(100.0)
        time.sleep(2.0)
        before = node.rss_mb()
        burst(200.0)
        burst(300.0)
        time.sleep(2.0)
        after = node.rss_mb()
        assert node.proc.poll() is None
        assert after - before < 30, f"memory grew from {before:.0f} to {after:.0f} MB"
        planner.wait_for(lambda: False, 1.5)
        status = values(planner)
        assert int(status["predictions"]) > 0
    finally:
        pub_node.destroy_node()
        planner.close()
        node.stop()


def test_markers_rate_parameter_and_sim_time(ros, bag, tmp_path):
    """At `rate` 4 Hz on bag time (/clock from the replay, use_sim_time) the node publishes fewer
    predictions than frames, and markers for RViz with one namespace per sample."""
    from rosgraph_msgs.msg import Clock
    from visualization_msgs.msg import MarkerArray

    node = NodeProcess(tmp_path, checkpoint="constant_velocity", num_samples=2, rate=4.0, use_sim_time="true")
    planner = Planner()
    markers, clocks = [], []
    planner.node.create_subscription(MarkerArray, "/hoi/prediction/markers", markers.append, 10)
    planner.node.create_subscription(Clock, "/clock", clocks.append, 10)
    try:
        wait_node_ready(planner, node)
        messages = read_bag(bag)
        frames = sum(1 for m in messages if m[1] == HUMAN_TOPIC)
        player, spinner = play(messages, rate=0.25, clock=True)  # 1.5 s of bag time over 6 s
        time.sleep(1.0)
        assert clocks, "the replay publishes /clock"
        n = len(planner.predictions)
        # 4 per second of bag time over the ~1.2 s after the history fills
        assert 2 <= n <= 8 < frames - 9, (n, node.text()[-2000:])
        assert markers, "markers are published while someone subscribes"
        spaces = {(m.ns, m.id, m.type) for m in markers[-1].markers}
        assert {ns for ns, _, _ in spaces} == {"sample_0", "sample_1"}
        types = {t for _, _, t in spaces}
        assert {0x5, 0xB, 0x7} <= types  # LINE_LIST skeleton, TRIANGLE_LIST mesh, SPHERE_LIST contacts
        assert all(m.header.frame_id == "map" for m in markers[-1].markers)
        spinner.shutdown()
        player.destroy_node()
    finally:
        planner.close()
        node.stop()


def test_correction_and_long_horizon_parameters(ros, bag, tmp_path):
    """The embedded model with correction on, anchoring off and a 40-frame horizon (a rollout past its 25)."""
    node = NodeProcess(tmp_path, correction="true", anchor="false", horizon=40, sampling_steps=2)
    planner = Planner()
    try:
        wait_node_ready(planner, node)
        player, spinner = play(read_bag(bag), rate=0.25)
        assert planner.wait_for(lambda: len(planner.predictions) >= 3, 20.0), node.text()[-2000:]
        msg = planner.predictions[-1]
        assert msg.horizon == 40 and conv.prediction_arrays(msg)["joints"].shape == (1, 40, 22, 3)
        assert "coopdiff+correction (unanchored)" in node.text() and "-> 40 future" in node.text()
        spinner.shutdown()
        player.destroy_node()
    finally:
        planner.close()
        node.stop()


def test_a_node_behind_its_input_publishes_and_leaves_scoring_out(ros, bag, tmp_path):
    """K = 32 with the correction takes several frames' time per prediction: at 30 Hz a newer history
    is always waiting, so predictions go on and the ones finished behind are not scored."""
    node = NodeProcess(tmp_path, num_samples=32, correction="true", fallback="off")
    planner = Planner()
    try:
        wait_node_ready(planner, node)
        player, spinner = play(read_bag(bag), rate=1.0)

        def counts():
            status = values(planner)
            return {k: int(status.get(k, 0)) for k in ("predictions", "dropped", "scoring_skipped", "scored")}

        assert planner.wait_for(lambda: counts()["scoring_skipped"] >= 2 and counts()["dropped"] >= 1, 20.0), (
            counts(), node.text()[-2000:])
        c = counts()
        assert c["scored"] + c["scoring_skipped"] <= c["predictions"], c
        spinner.shutdown()
        player.destroy_node()
    finally:
        planner.close()
        node.stop()


def test_the_quality_topic_agrees_with_offline_scores_and_the_fallback_switches(ros, bag, tmp_path):
    """Zero velocity as the node's "model" on the handmade bag, where the box slides at constant
    speed: the node scores each prediction once its future is seen (11 of the 36 histories have
    their whole future in the bag), as the offline evaluation scores the same windows. The object starts
    on constant velocity (STARTS_ON_CV) and stays there, zero velocity never scored better on it; the
    person stands still, so zero velocity's body is as good as constant velocity's and stays."""
    from coopdiff_core.data.windows import WindowConfig
    from coopdiff_core.evaluate import ground_truth, history_of
    from coopdiff_core.metrics import window_metrics
    from coopdiff_core.predictor import Predictor
    from coopdiff_msgs.msg import PredictionQuality

    node = NodeProcess(tmp_path, checkpoint="zero_velocity", fallback="auto", fallback_hold=0.0,
                       fallback_min_scored=10, quality_window=100.0)
    planner = Planner()
    quality: list[PredictionQuality] = []
    planner.node.create_subscription(PredictionQuality, "/hoi/prediction/quality", quality.append, 10)
    try:
        wait_node_ready(planner, node)
        # 300 ms a frame: slow enough that no history is superseded, even on a machine busy with other work
        player, spinner = play(read_bag(bag), rate=0.1)
        assert planner.wait_for(lambda: quality and quality[-1].scored == 11, 40.0), (
            [q.scored for q in quality][-8:], node.text()[-2000:])
        q = quality[-1]
        cfg, seq = WindowConfig(), handmade_sequence(45)
        zero, cv = Predictor.baseline("zero_velocity", cfg), Predictor.baseline("constant_velocity", cfg)
        offline = {"model": [], "cv": []}
        for start in range(11):
            gt, points = ground_truth(seq, start, cfg)
            history = history_of(seq, start, cfg)
            offline["model"].append(window_metrics(zero.predict(history).canonical, gt, points))
            offline["cv"].append(window_metrics(cv.predict(history).canonical, gt, points))
        for side in ("model", "cv"):
            for key in ("mpjpe_h_mm", "trans_mm", "rot_q1e3"):
                expected = np.mean([m[key][0] for m in offline[side]])
                assert getattr(q, f"{side}_{key}") == pytest.approx(expected, rel=1e-4, abs=1e-3), (side, key)
        assert q.cv_trans_mm < 1.0 < 50 < q.model_trans_mm
        assert q.fallback == "auto" and q.fallback_active and q.fallback_switches == 0
        assert q.object_method == "constant_velocity" and q.method == q.model == "zero_velocity"
        assert {m.object_method for m in planner.predictions} == {"constant_velocity"}
        assert {m.method for m in planner.predictions} == {"zero_velocity"}
        assert planner.wait_for(lambda: "publishing constant velocity's object until the model has been scored "
                                        "better" in planner.last_status().message, 3.0)
        assert "fallback on for the object" not in node.text()
        stop_playing(player, spinner)
    finally:
        planner.close()
        node.stop()


def test_the_node_publishes_constant_velocity_for_contacts_beyond_its_models_training(ros, bag, tmp_path):
    """The shipped model, its recorded contact support changed to say the right arm never touched
    anything in training: every history of the handmade bag touches the right elbow or wrist, so the
    node publishes constant velocity from its first prediction, counts the histories, warns in
    /diagnostics and logs why."""
    import json

    from safetensors import safe_open
    from safetensors.torch import load_file, save_file

    from coopdiff_core.body import JOINT
    from coopdiff_core.predictor import EMBEDDED_CHECKPOINT

    with safe_open(str(EMBEDDED_CHECKPOINT), framework="pt") as f:
        meta = f.metadata()
    info = json.loads(meta["info"])
    for name in ("right_shoulder", "right_elbow", "right_wrist"):
        info["contact_support"][JOINT[name]] = 0.0
    checkpoint = tmp_path / "no_right_arm.safetensors"
    save_file(load_file(str(EMBEDDED_CHECKPOINT)), str(checkpoint), metadata={**meta, "info": json.dumps(info)})
    node = NodeProcess(tmp_path, checkpoint=str(checkpoint), fallback="auto")
    planner = Planner()
    try:
        wait_node_ready(planner, node)
        player, spinner = play(read_bag(bag), rate=1.0)
        assert planner.wait_for(lambda: len(planner.predictions) >= 10 and planner.last_status() is not None
                                and int(values(planner).get("unsupported_histories", 0)) >= 10, 20.0), node.text()[-2000:]
        assert {m.object_method for m in planner.predictions} == {"constant_velocity"}
        assert {m.method for m in planner.predictions} == {"coopdiff"}  # the body: the model's
        # the calibrated regions travel with the checkpoint and come with every prediction
        last = conv.prediction_arrays(planner.predictions[-1])
        assert last["coverage"] == pytest.approx(0.9) and last["joint_radius"].shape == (25, 22)
        assert np.all(last["joint_radius"] > 0) and np.all(last["object_radius"] > 0)
        assert last["object_radius"][-1] > last["object_radius"][0]
        assert planner.wait_for(lambda: "contact outside the model's training" in planner.last_status().message, 3.0)
        assert "(0.00% of training histories)" in planner.last_status().message
        assert values(planner)["fallback_switches"] == "0"  # not the running scores: the contacts
        assert "contact regions the model did not learn" in node.text()
        stop_playing(player, spinner)
    finally:
        planner.close()
        node.stop()


def test_poses_of_an_older_message_definition_played_as_recorded_are_counted_and_said(ros, tmp_path):
    from rosbags.rosbag2 import Reader
    old = REPO / "tests" / "fixtures" / "bag_before_joint_confidence"
    with Reader(old) as reader:  # the bytes as recorded, as `ros2 bag play` publishes them
        raw = [data for conn, _, data in reader.messages() if conn.topic == HUMAN_TOPIC][:60]
    node = NodeProcess(tmp_path, checkpoint="constant_velocity")
    planner = Planner()
    pub_node = rclpy.create_node("test_old_publisher")
    try:
        wait_node_ready(planner, node)
        human = pub_node.create_publisher(HumanPose, HUMAN_TOPIC, STREAM)
        assert wait_for(lambda: human.get_subscription_count() > 0, 20.0)
        for data in raw:
            human.publish(data)
            time.sleep(1 / 30)
        assert planner.wait_for(lambda: int(values(planner).get("undecodable", 0)) > 0, 5.0), node.text()[-2000:]
        said = [d.status[0].message for d in planner.diagnostics if "today's definition" in d.status[0].message]
        assert said and said[0].startswith("no usable HumanPose yet: rejected"), said
        assert "remake the bag" in node.text() and node.proc.poll() is None
    finally:
        pub_node.destroy_node()
        planner.close()
        node.stop()


def test_an_input_limit_set_at_run_time_applies_to_the_next_pose(ros, tmp_path):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    node = NodeProcess(tmp_path, checkpoint="constant_velocity")
    planner = Planner()
    pub_node = rclpy.create_node("test_limit_publisher")
    try:
        wait_node_ready(planner, node)
        client = pub_node.create_client(SetParameters, "/anticipator/set_parameters")
        assert client.wait_for_service(timeout_sec=20.0)
        value = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=22)
        future = client.call_async(SetParameters.Request(parameters=[Parameter(name="min_usable_joints", value=value)]))
        rclpy.spin_until_future_complete(pub_node, future, timeout_sec=10.0)
        assert future.done() and future.result().results[0].successful
        human = pub_node.create_publisher(HumanPose, HUMAN_TOPIC, STREAM)
        assert wait_for(lambda: human.get_subscription_count() > 0, 20.0)
        seq = handmade_sequence(5)
        joints = seq.joints[0].copy()
        joints[20] = np.nan  # one hand not seen: 21 usable joints, fewer than 22
        human.publish(conv.human_pose_msg(live_types, seq.stamps[0], "map", seq.body_model, seq.local_rotations[0],
                                          seq.pelvis[0], joints, seq.betas))
        assert planner.wait_for(lambda: "fewer than min_usable_joints (22)" in node.text(), 10.0), node.text()[-2000:]
    finally:
        pub_node.destroy_node()
        planner.close()
        node.stop()
