"""Frames predicted while one kind of bad input arrives, against a clean run (the reliability issue, #41).

A fresh node per case (its own process, default parameters), fed the bundled test bag at 30 Hz by
`coopdiff_ros.tools.recovery.Streamer`: 3 s of good frames, then the case's 5 s (150 frames), then 1 s
more. Reported per case: the predictions whose input stamps fall in the case's 5 s, their share of
the clean run's, the diagnostics messages seen while input arrived, and the counters that grew.

    .venv/bin/python research/input_cases.py [--json out/input_cases.json]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import rclpy

from coopdiff_core.io import messages as conv
from coopdiff_core.io.bags import PREDICTION_TOPIC, read_sequence_bag
from coopdiff_ros.tools.bench_cli import Probe, start_node, stop
from coopdiff_ros.tools.recovery import PERIOD, HugeMeshSender, Streamer
from coopdiff_ros.spinner import Spinner

BAG = Path(__file__).resolve().parents[1] / "bags" / "synthetic" / "test" / "synth_s1_0000_chair_push"
CASE_FRAMES = 150


class MessageProbe(Probe):
    """The bench's probe, keeping every diagnostics message text as well."""

    def __init__(self):
        super().__init__()
        self.messages: list[str] = []

    def on_diagnostics(self, msg) -> None:
        super().on_diagnostics(msg)
        self.messages += [s.message for s in msg.status if s.name.endswith("anticipator")]


def run_case(name: str) -> dict:
    seq = read_sequence_bag(BAG)
    node = start_node({})
    rclpy.init()
    sender = None
    try:
        probe = MessageProbe()
        s = Streamer(probe, seq)
        spinner = Spinner(probe)
        deadline = time.monotonic() + 90.0
        while (s.human.get_subscription_count() == 0 or probe.count_publishers(PREDICTION_TOPIC) == 0) \
                and time.monotonic() < deadline:
            time.sleep(0.05)
        s.mesh.publish(conv.mesh_msg(s.t, seq.template))
        s.ident.publish(s.t("std_msgs/msg/String")(data=seq.template.name))
        time.sleep(1.0)
        if name == "huge mesh":
            sender = HugeMeshSender()
            sender.ready(s)
        s.frames(90)
        before, n_messages = dict(probe.diagnostics), len(probe.messages)
        first = s.stamp()
        if name == "clean":
            s.frames(CASE_FRAMES)
        elif name == "NaN joint for 5 s":
            def nan_pose():
                msg = s.human_msg()
                msg.joint_positions[3].x = math.nan
                return msg
            s.frames(CASE_FRAMES, human=nan_pose)
        elif name == "one bad object stamp":
            s.frames(1, obj=lambda: s.object_msg(stamp=s.stamp() + 100.0))
            s.frames(CASE_FRAMES - 1)
        elif name == "huge mesh":
            sent_at = s.n
            sender.send(s)  # good frames go on until it is sent, then 30 more
            s.frames(max(0, CASE_FRAMES - (s.n - sent_at)))
        last = first + (CASE_FRAMES - 0.5) * PERIOD
        s.frames(30)
        said = sorted(set(probe.messages[n_messages:]))  # while input arrived: the stream ends next
        time.sleep(1.5)
        predicted = sum(1 for stamp in probe.arrived if first - 1e-3 <= stamp * 1e-9 <= last)
        grew = sorted(k for k, v in probe.diagnostics.items()
                      if k in before and v != before[k] and v.replace(".", "", 1).isdigit())
        spinner.shutdown()
        return {"case": name, "predicted": predicted, "frames": CASE_FRAMES, "counters_changed": grew,
                "messages": said, "node_running": node.poll() is None}
    finally:
        if sender:
            sender.close()
        stop(node)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--json", help="write the rows here")
    p.add_argument("--cases", nargs="+", default=["clean", "NaN joint for 5 s", "one bad object stamp", "huge mesh"])
    p.add_argument("--repeat", type=int, default=1, help="run the cases this many times, in turn")
    args = p.parse_args()
    rows = [run_case(name) for _ in range(args.repeat) for name in args.cases]
    cleans = [r["predicted"] for r in rows if r["case"] == "clean"]
    clean = sum(cleans) / len(cleans) if cleans else None  # the clean runs' mean
    for r in rows:
        share = f"{100 * r['predicted'] / clean:.1f}% of clean" if clean else ""
        print(f"{r['case']}: {r['predicted']}/{r['frames']} frames predicted {share}; counters {r['counters_changed']};"
              f" running {r['node_running']}")
        for m in r["messages"]:
            print(f"    diagnostics: {m}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
