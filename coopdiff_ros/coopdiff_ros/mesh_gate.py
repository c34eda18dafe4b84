"""The node's object-mesh receiver: a child process, so that a huge mesh never stalls the node.

rclpy copies a message out of the middleware while holding the GIL. For a mesh of 2,000,000
vertices (48 MB) that takes several frames' time (research/performance_history.md), and inside the node's
process it would hold back the executor and the inference thread alike. The child subscribes to the mesh topic (raw,
transient-local), refuses a mesh above the vertex limit from the counts in its header, and
forwards the serialised bytes of the others. In the node, a reader thread waits on the pipe
without the GIL and hands each result to the executor through a guard condition, so the node's
mesh callback runs where its other callbacks run.

Protocol. The child's stdout carries frames: one kind byte (READY: it has subscribed; MESH: a
mesh's serialised bytes follow; REFUSED: why it was refused, UTF-8), an 8-byte little-endian
length, the payload. Its stdin takes the vertex limit as a decimal line whenever it changes; the
end of stdin (the node closed it, or the node ended) ends the child.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from typing import BinaryIO, Callable

from coopdiff_core.io.mesh_cdr import mesh_counts

READY, MESH, REFUSED = b"S", b"M", b"R"
# between a receiver that ended unexpectedly and its replacement; doubled for each one in a row that ended
# within STABLE_S of its start, up to the maximum: one that cannot start is not retried in a tight loop
RESTART_DELAY_S, MAX_RESTART_DELAY_S, STABLE_S = 1.0, 30.0, 10.0
CLOSE_TIMEOUT_S = 5.0
READY_TIMEOUT_S = 30.0


def size_problem(raw: bytes, max_vertices: int) -> str | None:
    """Why a serialised mesh is refused before it is decoded, or None."""
    try:
        _, vertices = mesh_counts(raw)
    except ValueError as exc:
        return str(exc)
    if vertices > max_vertices:
        return f"{vertices} vertices, more than max_mesh_vertices ({max_vertices})"
    return None


def write_frame(out: BinaryIO, kind: bytes, payload: bytes) -> None:
    out.write(kind + len(payload).to_bytes(8, "little"))
    out.write(payload)
    out.flush()


def read_frame(stream: BinaryIO) -> tuple[bytes, bytes] | None:
    """The next (kind, payload), or None at the end of the stream."""
    head = stream.read(9)
    if len(head) < 9:
        return None
    size = int.from_bytes(head[1:], "little")
    payload = stream.read(size)
    return (head[:1], payload) if len(payload) == size else None


class MeshGate:
    """Starts the receiver for `topic` (resolved in `node`'s namespace and remappings) and calls
    `on_mesh(raw)` or `on_refused(why)` on `node`'s executor; restarts a receiver that ends."""

    def __init__(self, node, topic: str, max_vertices: int, on_mesh: Callable[[bytes], None],
                 on_refused: Callable[[str], None]):
        self._node, self._topic = node, node.resolve_topic_name(topic)
        self._on_mesh, self._on_refused = on_mesh, on_refused
        self._limit = max_vertices
        self._received: deque[tuple[bytes, bytes]] = deque()
        self._lock = threading.Lock()  # the process and its stdin: set_limit, a restart and close
        self._closing = False
        self._ready = threading.Event()
        self._guard = node.create_guard_condition(self._deliver)
        self._process = self._start()
        self._reader = threading.Thread(target=self._read, name="mesh-gate-reader", daemon=True)
        self._reader.start()

    def _start(self) -> subprocess.Popen:
        # the node's context may name its domain itself (rclpy.init(domain_id=...)), and the node may have
        # found its packages through a path set in its process rather than in the environment
        env = dict(os.environ, ROS_DOMAIN_ID=str(self._node.context.get_domain_id()),
                   PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
        return subprocess.Popen([sys.executable, "-m", "coopdiff_ros.mesh_gate", self._topic, str(self._limit),
                                 f"{self._node.get_name()}_mesh_receiver", self._node.get_namespace()],
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env)

    @property
    def pid(self) -> int:
        return self._process.pid

    def wait_ready(self, timeout: float = READY_TIMEOUT_S) -> bool:
        """Whether the receiver has subscribed (a mesh published from now on reaches the node)."""
        return self._ready.wait(timeout)

    def set_limit(self, max_vertices: int) -> None:
        with self._lock:
            self._limit = max_vertices
            try:
                self._process.stdin.write(f"{max_vertices}\n".encode())
                self._process.stdin.flush()
            except (BrokenPipeError, ValueError):  # it ended: its replacement starts with the new limit
                pass

    def _read(self) -> None:
        quick, started = 0, time.monotonic()  # receivers in a row that ended soon after their start
        while True:
            process = self._process
            frame = read_frame(process.stdout)
            if frame is not None:
                if frame[0] == READY:
                    self._ready.set()
                else:
                    self._received.append(frame)
                    self._trigger()
                continue
            code = process.wait()
            with self._lock:
                if self._closing:
                    return
            quick = quick + 1 if time.monotonic() - started < STABLE_S else 0
            delay = min(RESTART_DELAY_S * 2 ** max(quick - 1, 0), MAX_RESTART_DELAY_S)
            self._node.get_logger().error(f"the mesh receiver (pid {process.pid}) ended with exit code {code}: "
                                          f"restarting it in {delay:g} s")
            time.sleep(delay)
            with self._lock:
                if self._closing:
                    return
                self._process, started = self._start(), time.monotonic()

    def _trigger(self) -> None:
        try:
            self._guard.trigger()
        except Exception:  # the node is being destroyed: nothing will take the mesh
            pass

    def _deliver(self) -> None:
        while self._received:
            kind, payload = self._received.popleft()
            if kind == MESH:
                self._on_mesh(payload)
            else:
                self._on_refused(payload.decode("utf-8", "replace"))

    def close(self) -> None:
        with self._lock:
            self._closing = True
            process = self._process
        try:
            process.stdin.close()
        except BrokenPipeError:
            pass
        try:
            process.wait(CLOSE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
        self._reader.join(CLOSE_TIMEOUT_S)
        self._node.destroy_guard_condition(self._guard)


def receive(topic: str, max_vertices: int, name: str, namespace: str) -> None:
    """The child: forward meshes until stdin ends (module docstring)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from shape_msgs.msg import Mesh

    from coopdiff_ros.qos import LATCHED

    # Ctrl-C reaches the whole process group; the node ends this child by closing its stdin
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    # the frames keep the original stdout to themselves: anything else printed goes to stderr
    out = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())
    node = rclpy.create_node(name, namespace=namespace)
    limit, done = [max_vertices], threading.Event()

    def on_mesh(raw: bytes) -> None:
        problem = size_problem(raw, limit[0])
        try:
            write_frame(out, REFUSED, problem.encode()) if problem else write_frame(out, MESH, raw)
        except BrokenPipeError:  # the node is gone
            done.set()

    def read_limits() -> None:
        for line in sys.stdin:
            limit[0] = int(line)
        done.set()

    node.create_subscription(Mesh, topic, on_mesh, LATCHED, raw=True)
    write_frame(out, READY, b"")
    threading.Thread(target=read_limits, daemon=True).start()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    while not done.is_set():
        executor.spin_once(timeout_sec=0.1)
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    receive(sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4])
