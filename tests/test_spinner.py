"""The background executor used by the replay, the bag evaluator, the bench and the node tests."""
from __future__ import annotations

import time

import pytest
import rclpy

from coopdiff_ros.spinner import Spinner

pytestmark = pytest.mark.system


@pytest.fixture
def ros():
    rclpy.init()
    yield
    if rclpy.ok():
        rclpy.shutdown()


def test_spinner_runs_callbacks_and_stops_its_thread(ros):
    node = rclpy.create_node("spinner_test")
    ticks = []
    node.create_timer(0.01, lambda: ticks.append(time.monotonic()))
    spinner = Spinner(node)
    deadline = time.monotonic() + 5.0
    while len(ticks) < 5 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert len(ticks) >= 5, "the timer never fired: nothing is spinning"
    spinner.shutdown()
    assert not spinner._thread.is_alive()
    stopped = len(ticks)
    time.sleep(0.1)
    assert len(ticks) == stopped, "callbacks ran after shutdown()"
    node.destroy_node()


def test_spinner_stops_when_the_context_was_shut_down_first(ros):
    """Ctrl-C in the replay shuts the context down before the spinner: its thread must still end."""
    node = rclpy.create_node("spinner_test")
    spinner = Spinner(node)
    rclpy.shutdown()
    spinner.shutdown(timeout_s=5.0)
    assert not spinner._thread.is_alive()
    node.destroy_node()
