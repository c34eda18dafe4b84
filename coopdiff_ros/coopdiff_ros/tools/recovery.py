"""How fast the node recovers from each class of bad input (`coopdiff-bench --recovery`).

A bundled bag streams into the node (its own process, default parameters) at
30 Hz. Between stretches of good frames, one class of bad input is sent: the
classes the reliability issue fuzzed. For each class this reports the
recovery time, from the last bad message to the first prediction of a history
that began after it, or, where the history had to restart, of the first
history complete again (10 frames, 0.3 s, are then part of it), and the
longest wait between two predictions around it (a stall shows there). It also
reports which of the node's diagnostics counters grew (rejected, resets,
jumps, mixed frames, unseen joints), and whether the node was still running.
"""

from __future__ import annotations

import copy
import math
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import rclpy

from coopdiff_core.io import messages as conv
from coopdiff_ros.message_types import live_types
from coopdiff_core.io.bags import HUMAN_TOPIC, MESH_TOPIC, OBJECT_ID_TOPIC, OBJECT_TOPIC, PREDICTION_TOPIC, read_sequence_bag
from coopdiff_ros.qos import LATCHED, STREAM
from coopdiff_ros.spinner import Spinner

PERIOD = 1.0 / 30
HUGE_MESH_VERTICES = 2_000_000
COUNTERS = ("rejected", "history_resets", "jumps", "mixed_frames", "unseen_joints")


class Streamer:
    """Good frames of a sequence, forwards then backwards, with continuous stamps."""

    def __init__(self, probe, seq):
        t = live_types
        self.t, self.seq, self.probe = t, seq, probe
        self.order = np.concatenate([np.arange(len(seq.stamps)), np.arange(len(seq.stamps) - 2, 0, -1)])
        self.human = probe.create_publisher(t("coopdiff_msgs/msg/HumanPose"), HUMAN_TOPIC, STREAM)
        self.obj = probe.create_publisher(t("geometry_msgs/msg/PoseStamped"), OBJECT_TOPIC, STREAM)
        self.mesh = probe.create_publisher(t("shape_msgs/msg/Mesh"), MESH_TOPIC, LATCHED)
        self.ident = probe.create_publisher(t("std_msgs/msg/String"), OBJECT_ID_TOPIC, LATCHED)
        self.n, self.start = 0, None

    def stamp(self) -> float:
        return 100.0 + self.n * PERIOD

    def human_msg(self, stamp=None):
        s, i = self.seq, int(self.order[self.n % len(self.order)])
        return conv.human_pose_msg(self.t, self.stamp() if stamp is None else stamp, s.frame_id, s.body_model,
                                   s.local_rotations[i], s.pelvis[i], s.joints[i], s.betas)

    def object_msg(self, stamp=None, frame=None):
        s, i = self.seq, int(self.order[self.n % len(self.order)])
        return conv.object_pose_msg(self.t, self.stamp() if stamp is None else stamp, frame or s.frame_id,
                                    s.object_rotation[i], s.object_translation[i])

    def frames(self, count: int, human=None, obj=None) -> None:
        """`count` frames at 30 Hz; human() / obj() may replace a message (None: leave it out)."""
        for _ in range(count):
            h = human() if human else self.human_msg()
            o = obj() if obj else self.object_msg()
            if h is not None:
                self.human.publish(h)
            if o is not None:
                self.obj.publish(o)
            self.n += 1
            self.start = self.start or time.monotonic()
            delay = self.start + self.n * PERIOD - time.monotonic()
            if delay > 0:
                time.sleep(delay)

    def pause(self, seconds: float) -> None:
        """Both streams stop; stamps move on as time does."""
        time.sleep(seconds)
        skipped = int(round(seconds / PERIOD))
        self.n += skipped


def huge_mesh_cdr(vertices: int) -> bytes:
    """A serialised shape_msgs/Mesh of one triangle and `vertices` points, made with numpy."""
    head = b"\x00\x01\x00\x00" + struct.pack("<I", 1) + struct.pack("<3I", 0, 1, 2) + struct.pack("<I", vertices)
    pad = b"\x00" * (-(len(head) - 4) % 8)
    return head + pad + np.random.default_rng(0).normal(size=(vertices, 3)).astype("<f8").tobytes()


class HugeMeshSender:
    """Another process that publishes a serialised mesh of HUGE_MESH_VERTICES points when told, as a second
    publisher would. It is started, has built the 48 MB and has found the node before the classes are
    timed: its interpreter's start would otherwise take a core of the two from the node, and that
    pause would be the start's, not the mesh's."""

    def __init__(self):
        self.process = subprocess.Popen([sys.executable, "-m", "coopdiff_ros.tools.recovery", "--send-huge-mesh",
                                         str(HUGE_MESH_VERTICES)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                        text=True)
        self.lines: list[str] = []  # what the sender has said, appended by the reading thread
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.process.stdout:
            self.lines.append(line.strip())

    def _stream_until(self, s: Streamer, word: str, timeout: float = 30.0) -> None:
        deadline = time.monotonic() + timeout
        while word not in self.lines and time.monotonic() < deadline:
            s.frames(1)  # good frames go on meanwhile
        if word not in self.lines:
            raise RuntimeError(f"the huge-mesh sender did not say '{word}' within {timeout:g} s")

    def ready(self, s: Streamer) -> None:
        self._stream_until(s, "ready")

    def send(self, s: Streamer) -> None:
        self.process.stdin.write("go\n")
        self.process.stdin.flush()
        self._stream_until(s, "sent")
        s.frames(30)

    def close(self) -> None:
        self.process.terminate()
        try:
            self.process.wait(10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


def _spoiled(make, change):
    def build():
        msg = make()
        change(msg)
        return msg
    return build


def bad_inputs(s: Streamer, mesh_sender: HugeMeshSender) -> dict:
    """class name -> a function that sends that bad input (and only that)."""
    t = s.t

    def nan_joint(m):
        m.joint_positions[3].x = math.nan

    def inf_joint(m):
        m.joint_positions[5].y = math.inf

    def huge(m):
        m.joint_positions[0].x = 1e12

    def nan_quat(m):
        m.local_rotations[2].w = math.nan

    def zero_quat(m):
        q = m.local_rotations[4]
        q.x = q.y = q.z = q.w = 0.0

    def non_unit(m):
        m.local_rotations[1].w = 7.0

    def joints(k):
        def change(m):
            m.joint_names = (list(m.joint_names) * 50)[:k]
            m.joint_positions = (list(m.joint_positions) * 50)[:k]
            m.local_rotations = (list(m.local_rotations) * 50)[:k]
        return change

    def reorder(m):
        names = list(m.joint_names)
        names[1], names[2] = names[2], names[1]
        m.joint_names = names

    def unknown(m):
        m.joint_names = ["nose"] + list(m.joint_names)[1:]

    def human_stream(change, frames=15):
        return lambda: s.frames(frames, human=_spoiled(s.human_msg, change))

    def object_nan():
        msg = s.object_msg()
        msg.pose.orientation.w = math.nan
        msg.pose.orientation.x = math.nan
        return msg

    def mesh(vertices):
        msg = conv.mesh_msg(t, s.seq.template)
        bad = copy.deepcopy(msg)
        if vertices == "empty":
            bad.vertices, bad.triangles = [], []
        else:
            bad.vertices[0].x = math.nan

        def send():
            s.mesh.publish(bad)
            s.frames(10)
            s.mesh.publish(msg)  # the good mesh back
        return send

    def jump():
        far = s.human_msg()
        for p in far.joint_positions:
            p.x += 1e6
        s.frames(1, human=lambda: far)

    def burst():
        msg = s.human_msg()
        for _ in range(1000):
            s.human.publish(msg)
        s.frames(1)

    def duplicate():
        msg = s.human_msg(stamp=s.stamp() - PERIOD)
        s.frames(1, human=lambda: msg)

    def huge_mesh():
        mesh_sender.send(s)
        s.mesh.publish(conv.mesh_msg(t, s.seq.template))  # the good mesh back

    def object_id():
        s.ident.publish(t("std_msgs/msg/String")(data="something_else"))
        s.frames(5)
        s.ident.publish(t("std_msgs/msg/String")(data=s.seq.template.name))

    return {
        "NaN position": human_stream(nan_joint), "inf position": human_stream(inf_joint),
        "huge position": human_stream(huge), "NaN quaternion": human_stream(nan_quat),
        "zero quaternion": human_stream(zero_quat), "non-unit quaternion": human_stream(non_unit),
        "0 joints": human_stream(joints(0)), "21 joints": human_stream(joints(21)),
        "23 joints": human_stream(joints(23)), "1000 joints": human_stream(joints(1000)),
        "reordered names": human_stream(reorder), "unknown name": human_stream(unknown),
        "empty message": lambda: s.frames(15, human=lambda: t("coopdiff_msgs/msg/HumanPose")()),
        "stamp backwards": lambda: s.frames(1, human=lambda: s.human_msg(stamp=s.stamp() - 5.0)),
        "stamp duplicated": duplicate,
        "stamp 1000 s ahead": lambda: s.frames(1, human=lambda: s.human_msg(stamp=time.time() + 1000)),
        "gap of 0.5 s": lambda: s.pause(0.5),
        "mixed frames": lambda: s.frames(5, obj=lambda: s.object_msg(frame="odom")),
        "object stamp +1000 s": lambda: s.frames(1, obj=lambda: s.object_msg(stamp=s.stamp() + 1000)),
        "object NaN quaternion": lambda: s.frames(5, obj=object_nan),
        "object stream stops 1 s": lambda: s.frames(30, obj=lambda: None),
        "jump of 1e6 m": jump,
        "empty mesh": mesh("empty"), "NaN mesh": mesh("nan"), "mesh of 2,000,000 vertices": huge_mesh,
        "object id change": object_id,
        "burst of 1000 poses": burst,
    }


QUICK = ("jump of 1e6 m", "mesh of 2,000,000 vertices")


def recovery(bag: Path, start_node, stop, probe_class, parameters: dict, quick: bool = False) -> dict:
    """Each class's recovery time, counters and the node's survival (module docstring);
    `quick`: the QUICK classes only."""
    seq = read_sequence_bag(bag)
    node = start_node(parameters)
    rclpy.init()
    mesh_sender = None
    try:
        probe = probe_class()
        s = Streamer(probe, seq)
        spinner = Spinner(probe)
        deadline = time.monotonic() + 60.0
        while (s.human.get_subscription_count() == 0 or probe.count_publishers(PREDICTION_TOPIC) == 0) \
                and time.monotonic() < deadline:
            time.sleep(0.05)
        s.mesh.publish(conv.mesh_msg(s.t, seq.template))
        s.ident.publish(s.t("std_msgs/msg/String")(data=seq.template.name))
        time.sleep(1.0)
        mesh_sender = HugeMeshSender()
        mesh_sender.ready(s)
        s.frames(90)  # 3 s of good frames first
        rows = []
        for name, send in bad_inputs(s, mesh_sender).items():
            if quick and name not in QUICK:
                continue
            before = _fresh_counters(probe, s)
            started = time.monotonic()
            send()
            ended, first_stamp = time.monotonic(), s.stamp()
            s.frames(45)  # 1.5 s of good frames
            after = _fresh_counters(probe, s)
            arrivals = [at for stamp, at in probe.arrived.items() if stamp >= int(round(first_stamp * 1e9))]
            around = sorted(at for at in probe.arrived.values() if started - 0.5 <= at <= ended + 1.0)
            rows.append({"class": name,
                         "recovery_ms": round(1000 * (min(arrivals) - ended), 1) if arrivals else None,
                         # the longest wait between two predictions from just before the bad input on
                         "longest_gap_ms": round(1000 * float(np.diff(around).max()), 1) if len(around) > 1 else None,
                         "counted": sorted(k for k in COUNTERS if (after[k] or 0) > (before[k] or 0)),
                         "node_running": node.poll() is None})
            s.frames(15)
        spinner.shutdown()
    finally:
        if mesh_sender:
            mesh_sender.close()
        stop(node)
    worst = max((r["recovery_ms"] for r in rows if r["recovery_ms"] is not None), default=None)
    return {"bag": str(bag), "classes": rows, "worst_recovery_ms": worst,
            "all_recovered": all(r["recovery_ms"] is not None for r in rows),
            "all_running": all(r["node_running"] for r in rows), "parameters": parameters}


def _fresh_counters(probe, s: Streamer) -> dict:
    """The node's counters from a diagnostics message sent after now (good frames go on meanwhile)."""
    asked = time.monotonic()
    while probe.diagnostics_at <= asked and time.monotonic() < asked + 3.0:
        s.frames(1)
    return {k: number(probe.diagnostics.get(k)) for k in COUNTERS}


def number(text):
    """A diagnostics value as a float, or None when absent or not a number."""
    try:
        return float(text)
    except (TypeError, ValueError):
        return None


def send_huge_mesh(vertices: int) -> None:
    """Build one serialised mesh of `vertices` points, print "ready" once the node subscribes to the mesh
    topic, publish it on a line "go" from stdin, print "sent", and stay until terminated (a latched sample
    lives as long as its publisher)."""
    raw = huge_mesh_cdr(vertices)
    rclpy.init()
    node = rclpy.create_node("coopdiff_huge_mesh_sender")
    publisher = node.create_publisher(live_types("shape_msgs/msg/Mesh"), MESH_TOPIC, LATCHED)
    deadline = time.monotonic() + 20.0
    while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.02)
    print("ready", flush=True)
    if sys.stdin.readline().strip() == "go":
        publisher.publish(raw)
        print("sent", flush=True)
    while rclpy.ok():  # rclpy's own handler ends the context on SIGTERM
        time.sleep(0.05)


if __name__ == "__main__":
    if sys.argv[1:2] == ["--send-huge-mesh"]:
        send_huge_mesh(int(sys.argv[2]))
