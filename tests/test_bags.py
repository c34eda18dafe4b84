"""In-memory Sequence -> rosbag2/MCAP bag -> in-memory, read by rosbags and by the mcap library."""

from pathlib import Path

import numpy as np
import yaml
import pytest
import trimesh
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from scipy.spatial.transform import Rotation

from coopdiff_core.objects import ObjectTemplate
from coopdiff_core.sequence import build_sequence
from coopdiff_core.io import bags

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[1]


def handmade_sequence(frames=40):
    """A person standing still, facing +x, while a box slides into the right hand."""
    t = np.arange(frames) / 30.0 + 12.5
    up = Rotation.from_matrix([[0, 0, 1], [1, 0, 0], [0, 1, 0]]).as_matrix()
    local = np.broadcast_to(np.eye(3), (frames, 22, 3, 3)).copy()
    local[:, 0] = up
    pelvis = np.tile([0.0, 0.0, 1.0], (frames, 1))
    box = trimesh.creation.box(extents=(0.2, 0.2, 0.2)).subdivide().subdivide()
    template = ObjectTemplate("handmade_box", box.vertices - box.vertices.mean(0), box.faces)
    obj_rot = Rotation.from_euler("z", np.linspace(0, 0.5, frames)[:, None]).as_matrix()
    # right hand (rest T-pose) reaches world y -0.77 .. -0.96 m, its top at z ~1.45 m
    obj_trans = np.stack([np.zeros(frames), np.linspace(-0.3, -0.9, frames), np.full(frames, 1.56)], axis=1)
    return build_sequence("handmade", t, local, pelvis, obj_rot, obj_trans, template, frame_id="map")


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    seq = handmade_sequence()
    path = bags.write_sequence_bag(seq, tmp_path_factory.mktemp("bags") / "handmade")
    return seq, path


def test_round_trip(bag):
    seq, path = bag
    back = bags.read_sequence_bag(path)
    for key in ("stamps", "local_rotations", "pelvis", "joints", "object_rotation", "object_translation",
                "contact_regions", "betas"):
        np.testing.assert_allclose(np.asarray(getattr(back, key), float), np.asarray(getattr(seq, key), float),
                                   atol=1e-9, err_msg=key)
    assert back.template.name == "handmade_box" and back.frame_id == "map" and back.body_model == seq.body_model
    np.testing.assert_allclose(back.template.vertices, seq.template.vertices)
    np.testing.assert_array_equal(back.template.faces, seq.template.faces)
    assert (seq.contact_regions >= 0).any(), "the box must reach the hand in this hand-made case"


def test_bag_readable_by_the_mcap_library(bag):
    seq, path = bag
    counts, humans = {}, []
    with open(next(path.glob("*.mcap")), "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == bags.HUMAN_TOPIC:
                humans.append(decoded)
                assert schema.name == "coopdiff_msgs/msg/HumanPose" and schema.encoding == "ros2msg"
    assert counts == {bags.HUMAN_TOPIC: 40, bags.OBJECT_TOPIC: 40, bags.CONTACT_TOPIC: 40,
                      bags.MESH_TOPIC: 1, bags.OBJECT_ID_TOPIC: 1}
    p = humans[7].joint_positions[20]
    np.testing.assert_allclose([p.x, p.y, p.z], seq.joints[7, 20])
    assert humans[7].header.stamp.sec == 12 and humans[7].header.frame_id == "map"


def test_schemas_come_from_msg_schemas(bag):
    _, path = bag
    text = (bags.MSG_DIR / "HumanPose.msg").read_text()
    with open(next(path.glob("*.mcap")), "rb") as f:
        schemas = {s.name: s.data.decode() for s in make_reader(f).get_summary().schemas.values()}
    assert "geometry_msgs/Point[] joint_positions" in text
    assert "joint_positions" in schemas["coopdiff_msgs/msg/HumanPose"]
    assert "root_translation" in schemas["coopdiff_msgs/msg/HumanPose"]


def test_bad_bags(tmp_path, bag):
    with pytest.raises(bags.BagError, match="no metadata.yaml"):
        bags.read_sequence_bag(tmp_path)
    _, path = bag
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "metadata.yaml").write_text((path / "metadata.yaml").read_text())
    (broken / "broken.mcap").write_bytes((next(path.glob("*.mcap"))).read_bytes()[:300])
    with pytest.raises(bags.BagError, match="broken"):
        bags.read_sequence_bag(broken)
    with pytest.raises(bags.BagError, match="no such bag"):
        bags.find_bags([tmp_path / "nothing"])
    assert bags.find_bags([path.parent]) == [path]
    garbage = tmp_path / "garbage"
    garbage.mkdir()
    (garbage / "metadata.yaml").write_text("rosbag2_bagfile_information: [\n  {: : :\n\tnot yaml\n")
    with pytest.raises(bags.BagError) as exc:
        bags.read_sequence_bag(garbage)
    assert "garbage" in str(exc.value) and "\n" not in str(exc.value)
    with pytest.raises(bags.BagError, match="not its .mcap file"):
        bags.find_bags([next(path.glob("*.mcap"))])


def test_prediction_stamp_is_read_from_the_raw_message():
    from rclpy.serialization import serialize_message

    from coopdiff_msgs.msg import HOIPrediction

    msg = HOIPrediction()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1_700_000_123, 456_789
    assert bags.header_stamp_ns(serialize_message(msg)) == 1_700_000_123_000_456_789
    with pytest.raises(ValueError, match="CDR"):
        bags.header_stamp_ns(b"\x00\x00" + serialize_message(msg)[2:])  # big-endian encapsulation


def test_joint_name_errors_say_what_is_wrong():
    from coopdiff_core.io import messages as conv

    seq = handmade_sequence(3)
    msg = conv.human_pose_msg(bags.bag_types, seq.stamps[0], "map", seq.body_model, seq.local_rotations[0],
                              seq.pelvis[0], seq.joints[0], seq.betas)
    names = list(msg.joint_names)
    msg.joint_names = [names[1], names[0]] + names[2:]
    with pytest.raises(ValueError, match="right names in another order .'left_hip' at index 0, expected 'pelvis'"):
        conv.human_pose_arrays(msg)
    msg.joint_names = names[:21]
    with pytest.raises(ValueError, match="got 21 names"):
        conv.human_pose_arrays(msg)
    msg.joint_names = ["nose"] + names[1:]
    with pytest.raises(ValueError, match="got 'nose' at index 0"):
        conv.human_pose_arrays(msg)


def test_bags_carry_what_rosbag2_writes(bag):
    """ros_distro, each channel's topic_type_hash and offered QoS, zstd chunks: as `ros2 bag record` (Jazzy)."""
    _, path = bag
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["ros_distro"] == "jazzy" and meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    hashes = {t["topic_metadata"]["name"]: t["topic_metadata"]["type_description_hash"]
              for t in meta["topics_with_message_count"]}
    with open(next(path.glob("*.mcap")), "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        compressions = {c.compression for c in summary.chunk_indexes}
    assert compressions == {"zstd"}
    store = bags.typestore()
    for topic, msgtype in bags.TOPIC_TYPES.items():
        metadata = channels[topic].metadata
        assert metadata["topic_type_hash"] == store.hash_rihs01(msgtype) == hashes[topic]
        assert metadata["topic_type_hash"].startswith("RIHS01_")
        (qos,) = yaml.safe_load(metadata["offered_qos_profiles"])
        assert qos["durability"] == ("transient_local" if topic in bags.LATCHED_TOPICS else "volatile")
        assert qos["reliability"] == "reliable"
    assert meta["starting_time"]["nanoseconds_since_epoch"] == 12_500_000_000  # the sequence's first stamp


def test_bags_written_before_a_message_field_was_added_are_read_in_todays_definition():
    """tests/fixtures/bag_before_joint_confidence was written before HumanPose had joint_confidence: its
    messages come out of read_raw in today's definition (the field empty), for reading and for replay alike."""
    from rosbags.rosbag2 import Reader

    bag = REPO / "tests" / "fixtures" / "bag_before_joint_confidence"
    with Reader(bag) as reader:
        schema = next(c.msgdef.data for c in reader.connections if c.topic == bags.HUMAN_TOPIC)
    assert "joint_confidence" not in schema.split("\n=")[0]
    (_, _, msgtype, raw), *_ = bags.read_raw(bag, [bags.HUMAN_TOPIC])
    msg = bags.typestore().deserialize_cdr(raw, msgtype)
    assert len(msg.joint_confidence) == 0 and len(msg.joint_names) == 22
    assert bags._upgrader(msgtype, (bags.MSG_DIR / "HumanPose.msg").read_text()) is None  # today's: as is


def definition_lines(text: str) -> list[str]:
    """A message definition's field and constant lines, without comments and blank lines."""
    lines = (line.split("#", 1)[0].strip() for line in text.splitlines())
    return [" ".join(line.split()) for line in lines if line]


def test_every_bundled_bag_carries_todays_message_definitions_and_deserializes_with_the_installed_types():
    """`ros2 bag play` publishes a bag's messages as recorded: a bag in an older definition of HumanPose
    reaches no node built from today's (remake them with bags/README.md's commands)."""
    from rclpy.serialization import deserialize_message

    from coopdiff_ros.message_types import live_types

    for bag in sorted((REPO / "bags" / "synthetic").glob("*/*/")):
        counts = {}
        with open(next(bag.glob("*.mcap")), "rb") as f:
            reader = make_reader(f)
            for schema in reader.get_summary().schemas.values():
                package, _, name = schema.name.partition("/msg/")
                if package == "coopdiff_msgs":
                    embedded = schema.data.decode().split("\n" + "=" * 80)[0]
                    assert definition_lines(embedded) == definition_lines(
                        (bags.MSG_DIR / f"{name}.msg").read_text()), (bag.name, name)
            for schema, channel, message in reader.iter_messages():  # as recorded: no upgrade
                deserialize_message(message.data, live_types(schema.name))
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
        assert counts.get(bags.HUMAN_TOPIC, 0) > 30 and counts.get(bags.OBJECT_TOPIC, 0) > 30, (bag.name, counts)


