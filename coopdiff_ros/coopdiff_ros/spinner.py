"""Spin nodes on a single-threaded executor in a background thread, and stop it safely."""
from __future__ import annotations

import threading

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node


class Spinner:
    """Nodes spun in a daemon thread; `shutdown()` joins that thread before the executor shuts down.

    Shutting an executor down while another thread was inside `spin()` once left that thread
    spinning at full CPU in `_wait_for_ready_callbacks`, starving the main thread of the GIL (a
    test run hung for 20 minutes). Spinning in short `spin_once` slices lets the thread notice
    the stop flag and leave before the executor goes away.
    """

    def __init__(self, *nodes: Node, slice_s: float = 0.05):
        self.executor = SingleThreadedExecutor()
        for node in nodes:
            self.executor.add_node(node)
        self._slice_s = slice_s
        self._running = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            while self._running and rclpy.ok():
                self.executor.spin_once(timeout_sec=self._slice_s)
        except ExternalShutdownException:  # Ctrl-C shut the context down: nothing left to spin
            pass

    def shutdown(self, timeout_s: float = 10.0) -> None:
        self._running = False
        self._thread.join(timeout=timeout_s)
        if self._thread.is_alive():
            raise RuntimeError(f"the executor thread did not stop within {timeout_s} s")
        self.executor.shutdown()
