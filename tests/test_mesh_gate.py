"""The node's mesh receiver (coopdiff_ros.mesh_gate) over real Fast DDS: meshes within the limit
reach the node's executor as their serialised bytes, larger ones are refused with the reason, the
limit changes at run time, a receiver that dies is replaced, and close() ends it."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest
import rclpy
from rclpy.serialization import serialize_message

from coopdiff_core.io import messages as conv
from coopdiff_core.io.bags import MESH_TOPIC
from coopdiff_core.io.mesh_cdr import mesh_counts
from coopdiff_core.objects import ObjectTemplate
from coopdiff_ros.mesh_gate import MeshGate, read_frame, size_problem, write_frame
from coopdiff_ros.message_types import live_types
from coopdiff_ros.qos import LATCHED
from coopdiff_ros.spinner import Spinner

from .test_node import wait_for

pytestmark = pytest.mark.system


def mesh(vertices: int):
    rng = np.random.default_rng(vertices)
    faces = np.stack([np.arange(vertices - 2), np.arange(1, vertices - 1), np.arange(2, vertices)], 1)
    return conv.mesh_msg(live_types, ObjectTemplate("box", rng.normal(size=(vertices, 3)), faces))


def test_size_problem_reads_the_counts_without_decoding():
    raw = serialize_message(mesh(50))
    assert mesh_counts(raw) == (48, 50)
    assert size_problem(raw, 50) is None
    assert size_problem(raw, 49) == "50 vertices, more than max_mesh_vertices (49)"
    assert "truncated" in size_problem(raw[:100], 1000)
    assert "not a little-endian CDR message" in size_problem(b"\x00\x00" + raw[2:], 1000)


def test_frames_round_trip(tmp_path):
    path = tmp_path / "frames"
    with open(path, "wb") as out:
        write_frame(out, b"M", b"abc")
        write_frame(out, b"R", b"")
        out.write(b"M\x05\x00")  # cut short: the end of the stream
    with open(path, "rb") as stream:
        assert read_frame(stream) == (b"M", b"abc")
        assert read_frame(stream) == (b"R", b"")
        assert read_frame(stream) is None


@pytest.fixture
def host():
    rclpy.init()
    node = rclpy.create_node("mesh_gate_host")
    yield node
    node.destroy_node()
    rclpy.shutdown()


def test_meshes_pass_or_are_refused_and_a_dead_receiver_is_replaced(host):
    meshes, refused = [], []
    gate = MeshGate(host, MESH_TOPIC, 100, meshes.append, refused.append)
    spinner = Spinner(host)
    publisher = host.create_publisher(live_types("shape_msgs/msg/Mesh"), MESH_TOPIC, LATCHED)
    try:
        assert gate.wait_ready(30.0)
        assert wait_for(lambda: publisher.get_subscription_count() == 1, 20.0)
        small, large = mesh(10), mesh(200)
        publisher.publish(small)
        assert wait_for(lambda: meshes, 10.0)
        assert meshes == [serialize_message(small)] and not refused

        publisher.publish(large)
        assert wait_for(lambda: refused, 10.0)
        assert refused == ["200 vertices, more than max_mesh_vertices (100)"] and len(meshes) == 1

        gate.set_limit(200)  # the latched large mesh is not sent again: publish it once more
        time.sleep(0.5)
        publisher.publish(large)
        assert wait_for(lambda: len(meshes) == 2, 10.0)
        assert meshes[1] == serialize_message(large)

        first = gate.pid
        os.kill(first, signal.SIGKILL)
        # the replacement subscribes anew and gets the latched mesh, within the limit it was last given
        assert wait_for(lambda: len(meshes) == 3, 30.0), (gate.pid, first)
        assert gate.pid != first and meshes[2] == serialize_message(large)
    finally:
        process = gate._process
        spinner.shutdown()
        gate.close()
    assert process.poll() is not None  # close() ended the receiver
