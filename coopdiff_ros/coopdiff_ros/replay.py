"""coopdiff-replay: publish a bag's topics with their original timing.

    coopdiff-replay bags/synthetic/test/synth_s1_0001_cylinder_carry --clock
    coopdiff-replay BAG --rate 0.5 --loop

Messages are published as their recorded CDR bytes (no decoding), latched
topics (mesh, object id) as transient-local, under the bag's topic names taken
as relative names (so `--ros-args -r __ns:=/robot1` publishes /robot1/hoi/...). With --clock, /clock follows the
bag's time so nodes with use_sim_time run on bag time.
"""

from __future__ import annotations

import argparse
import threading
import time
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from coopdiff_core.io import messages as conv
from coopdiff_ros.message_types import live_types
from coopdiff_core.io.bags import CONTACT_TOPIC, LATCHED_TOPICS, TOPIC_TYPES, BagError, read_raw
from coopdiff_core.cli.common import fail
from coopdiff_ros.qos import LATCHED, STREAM
from coopdiff_ros.spinner import Spinner


def read_bag(bag: str | Path) -> list[tuple[int, str, str, bytes]]:
    """The messages of every coopdiff topic the bag has, raw, in time order."""
    return read_raw(bag, TOPIC_TYPES, required=False)


class BagPlayer(Node):
    """Publishes the messages of one bag; `play()` blocks until done (or stopped)."""

    def __init__(self, messages, rate: float = 1.0, clock: bool = False, loop: bool = False, **kwargs):
        super().__init__("coopdiff_replay", **kwargs)
        if rate <= 0:
            raise ValueError(f"rate must be positive, got {rate}")
        self.messages, self.rate, self.loop = messages, rate, loop
        self.publishers_ = {}
        for _, topic, msgtype, _ in messages:
            if topic not in self.publishers_:
                qos = LATCHED if topic in LATCHED_TOPICS else STREAM
                # relative: in a namespace (`__ns`) the bag's topics move with the node's
                self.publishers_[topic] = self.create_publisher(live_types(msgtype), topic.lstrip("/"), qos)
        self.clock_pub = self.create_publisher(Clock, "/clock", 10) if clock else None
        self.stop = threading.Event()
        self.published = 0
        # (topic, bag stamp ns) -> monotonic time of the last publish; as big as the bag, even with loop
        self.sent_at: dict[tuple[str, int], float] = {}

    def wait_for_subscribers(self, timeout: float) -> bool:
        """Until every input topic of the node has a subscriber (or timeout): a late
        match would miss the first frames."""
        deadline = time.monotonic() + timeout
        inputs = [p for topic, p in self.publishers_.items() if topic != CONTACT_TOPIC]
        while any(p.get_subscription_count() == 0 for p in inputs):
            if time.monotonic() > deadline or self.stop.is_set():
                return False
            time.sleep(0.05)
        return True

    def play(self) -> None:
        while not self.stop.is_set():
            t0_bag = self.messages[0][0]
            t0_wall = time.monotonic()
            for ts, topic, _, raw in self.messages:
                delay = t0_wall + (ts - t0_bag) * 1e-9 / self.rate - time.monotonic()
                if delay > 0 and self.stop.wait(delay):
                    return
                if self.clock_pub is not None:
                    self.clock_pub.publish(Clock(clock=conv.stamp_msg(live_types, ts * 1e-9)))
                self.publishers_[topic].publish(raw)
                self.sent_at[(topic, ts)] = time.monotonic()
                self.published += 1
            if not self.loop:
                return


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="coopdiff-replay", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bag")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor")
    p.add_argument("--clock", action="store_true", help="publish /clock from the bag's time")
    p.add_argument("--loop", action="store_true", help="start again at the end")
    p.add_argument("--wait", type=float, default=2.0, help="seconds to wait for a subscriber before playing")
    args, ros_args = p.parse_known_args(argv)
    try:
        messages = read_bag(args.bag)
    except BagError as exc:
        fail(str(exc))
    if not messages:
        fail(f"{args.bag}: no messages on the coopdiff topics")
    if args.rate <= 0:
        fail(f"--rate must be positive, got {args.rate}")
    rclpy.init(args=ros_args or None)
    player = BagPlayer(messages, args.rate, args.clock, args.loop)
    spinner = Spinner(player)
    try:
        player.wait_for_subscribers(args.wait)
        player.play()
        print(f"published {player.published} messages from {args.bag}")
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        player.stop.set()
        spinner.shutdown()
        player.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    main()
