"""Property-based tests (hypothesis): any input to the message conversions, the HistoryBuffer and
the converters' readers gives a valid result or a clean rejection (ValueError, with a message),
never another exception and never a non-finite output."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from coopdiff_core.body import JOINT_NAMES, NUM_JOINTS
from coopdiff_core.data import skillmimic
from coopdiff_core.history import HistoryBuffer
from coopdiff_core.objects import ObjectTemplate
from coopdiff_core.io import messages as conv
from coopdiff_ros.message_types import live_types

pytestmark = pytest.mark.integration

T = live_types
anything = st.floats(allow_nan=True, allow_infinity=True, width=64)
finite = st.floats(-1e3, 1e3, allow_nan=False)
SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def points(values):
    return [T("geometry_msgs/msg/Point")(x=float(a), y=float(b), z=float(c)) for a, b, c in values]


@SETTINGS
@given(names=st.one_of(st.just(list(JOINT_NAMES)), st.lists(st.sampled_from(JOINT_NAMES + ("nose",)), max_size=24)),
       quats=st.lists(st.tuples(anything, anything, anything, anything), min_size=0, max_size=24),
       joints=st.lists(st.tuples(anything, anything, anything), min_size=0, max_size=24),
       root=st.tuples(anything, anything, anything))
def test_human_pose_gives_valid_arrays_or_a_value_error(names, quats, joints, root):
    msg = T("coopdiff_msgs/msg/HumanPose")(
        joint_names=names, joint_positions=points(joints),
        local_rotations=[T("geometry_msgs/msg/Quaternion")(x=float(a), y=float(b), z=float(c), w=float(d))
                         for a, b, c, d in quats],
        root_translation=T("geometry_msgs/msg/Vector3")(x=float(root[0]), y=float(root[1]), z=float(root[2])))
    try:
        out = conv.human_pose_arrays(msg)
    except ValueError as exc:
        assert str(exc)
        return
    assert out["joints"].shape == (NUM_JOINTS, 3) and np.all(np.isfinite(out["joints"]))
    rot = out["local_rotations"]
    assert rot.shape == (NUM_JOINTS, 3, 3) and np.all(np.isfinite(rot))
    np.testing.assert_allclose(rot @ np.swapaxes(rot, -1, -2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-6)


@SETTINGS
@given(q=st.tuples(anything, anything, anything, anything), p=st.tuples(anything, anything, anything))
def test_object_pose_gives_a_rotation_or_a_value_error(q, p):
    pose = T("geometry_msgs/msg/Pose")(
        position=T("geometry_msgs/msg/Point")(x=float(p[0]), y=float(p[1]), z=float(p[2])),
        orientation=T("geometry_msgs/msg/Quaternion")(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])))
    try:
        rot, _ = conv.pose_arrays(pose)
    except ValueError as exc:
        assert str(exc)
        return
    assert np.all(np.isfinite(rot)) and abs(np.linalg.det(rot) - 1) < 1e-6


@SETTINGS
@given(raw=st.binary(max_size=400), header=st.sampled_from([b"", b"\x00\x01\x00\x00"]))
def test_mesh_bytes_give_a_template_or_a_value_error(raw, header):
    try:
        template = conv.template_from_mesh_cdr("x", header + raw)
    except ValueError as exc:
        assert str(exc)
        return
    assert np.all(np.isfinite(template.vertices)) and (template.faces < len(template.vertices)).all()


@SETTINGS
@given(verts=arrays(np.float64, st.tuples(st.integers(1, 30), st.just(3)), elements=finite),
       faces=arrays(np.int64, st.tuples(st.integers(0, 10), st.just(3)), elements=st.integers(0, 40)))
def test_a_mesh_message_round_trips_through_cdr(verts, faces):
    from rclpy.serialization import serialize_message

    try:
        template = ObjectTemplate("x", verts, faces)
    except ValueError:
        return
    back = conv.template_from_mesh_cdr("x", serialize_message(conv.mesh_msg(T, template)))
    np.testing.assert_array_equal(back.vertices, template.vertices)
    np.testing.assert_array_equal(back.faces, template.faces)


events = st.lists(st.tuples(st.sampled_from(["human", "object"]), st.floats(-5, 5, allow_nan=False),
                            st.floats(-3, 3, allow_nan=False)), max_size=60)


@SETTINGS
@given(events=events)
def test_history_buffer_keeps_an_ordered_history_whatever_the_stamps(events):
    """Stamps in any order, repeated or with gaps: never an exception, and any history it gives
    has strictly increasing stamps at most max_gap apart and finite values."""
    import trimesh

    box = trimesh.creation.box(extents=(0.2, 0.2, 0.2))
    buf = HistoryBuffer(past=10, fps=30.0, tolerance=0.01, max_gap=0.2)
    buf.set_template(ObjectTemplate("box", box.vertices, box.faces))
    eye = np.broadcast_to(np.eye(3), (NUM_JOINTS, 3, 3)).copy()
    joints = np.zeros((NUM_JOINTS, 3))
    for kind, stamp, x in events:
        if kind == "human":
            buf.add_human(stamp, joints + x, eye)
        else:
            buf.add_object(stamp, np.eye(3), np.array([x, 0.0, 1.0]))
        if buf.ready():
            h = buf.history()
            assert np.all(np.diff(h.stamps) > 0) and np.all(np.diff(h.stamps) <= 0.2 + 1e-9)
            assert np.all(np.isfinite(h.joints)) and np.all(np.isfinite(h.object_translation))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(frames=st.integers(0, 8), columns=st.sampled_from([skillmimic.BALLPLAY_COLUMNS, 3, 336]),
       fill=st.one_of(finite, st.just(0.0), st.just(float("nan")), st.just(1e300)))
def test_a_ballplay_clip_gives_a_sequence_or_a_clip_format_error(tmp_path_factory, frames, columns, fill):
    path = tmp_path_factory.mktemp("clip") / "clip.pt"
    data = torch.full((frames, columns), fill, dtype=torch.float64)
    data += torch.linspace(0, 1, frames * columns, dtype=torch.float64).reshape(frames, columns)
    torch.save(data, path)
    try:
        seq = skillmimic.read_ballplay(path)
    except ValueError as exc:  # ClipFormatError
        assert str(path) in str(exc)
        return
    assert np.all(np.isfinite(seq.joints)) and np.all(np.isfinite(seq.local_rotations))
    assert np.all(np.isfinite(seq.object_translation)) and len(seq.stamps) == len(seq.joints) >= 2
