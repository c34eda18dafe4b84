"""coopdiff-evaluate-bag: replay a bag through the anticipator node, record
/hoi/prediction into a new bag, and score it against the bag's own future.

    coopdiff-evaluate-bag bags/synthetic/test/synth_s1_0001_cylinder_carry --record out/pred_bag

Node, replay and recorder run in one process over real DDS. Scoring uses the
offline evaluation's code on the same non-overlapping windows: the
prediction stamped with a window's last history frame is that window's; with
the same checkpoint, sampler and seed the numbers equal `coopdiff-evaluate`'s.
Replay runs slower than real time by default (--rate 0.25) so no history is
superseded while the model is busy; windows left without a prediction are
reported as missing.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter

from coopdiff_core.evaluate import evaluation_windows, ground_truth, score
from coopdiff_core.geometry import CanonicalFrame, quaternion_to_matrix
from coopdiff_msgs.msg import HOIPrediction
from coopdiff_core.io import messages as conv
from coopdiff_ros.anticipator import Anticipator
from coopdiff_core.io.bags import PREDICTION_TOPIC, BagError, header_stamp_ns, read_raw, read_sequence_bag, typestore
from coopdiff_core.cli.common import add_sampling_arguments, fail, sampling_from_args
from coopdiff_ros.replay import BagPlayer, read_bag
from coopdiff_ros.spinner import Spinner
from coopdiff_core.io.rosbag2_writer import Rosbag2Writer, qos_profile

PREDICTION_TYPE = "coopdiff_msgs/msg/HOIPrediction"


class Recorder(Node):
    """Keeps every /hoi/prediction as its serialized bytes."""

    def __init__(self):
        super().__init__("coopdiff_recorder")
        self.messages: list[tuple[int, bytes]] = []
        self.create_subscription(HOIPrediction, PREDICTION_TOPIC, self.on_prediction, 1000, raw=True)

    def on_prediction(self, raw: bytes) -> None:  # only the stamp: decoding every prediction costs the replay
        self.messages.append((header_stamp_ns(raw), bytes(raw)))


def write_prediction_bag(messages: list[tuple[int, bytes]], out: Path, overwrite: bool) -> None:
    """A rosbag2/MCAP bag of /hoi/prediction with the node's publisher QoS, written under a
    temporary name, then renamed."""
    with Rosbag2Writer(out, typestore(), overwrite) as bag:
        bag.add_topic(PREDICTION_TOPIC, PREDICTION_TYPE, [qos_profile()])
        for stamp, raw in sorted(messages):
            bag.write(PREDICTION_TOPIC, stamp, raw)


def read_predictions(bag: Path) -> dict[int, dict]:
    """Recorded predictions by header stamp (ns), as arrays."""
    out = {}
    for _, _, _, raw in read_raw(bag, [PREDICTION_TOPIC]):
        msg = typestore().deserialize_cdr(raw, PREDICTION_TYPE)
        out[conv.stamp_nanoseconds(msg.header.stamp)] = conv.prediction_arrays(msg)
    return out


def canonical(arrays: dict, rot: np.ndarray, origin: np.ndarray) -> dict:
    """World-frame prediction arrays -> the window's canonical frame (as Prediction.canonical)."""
    frame = CanonicalFrame(rot, origin)
    return {"joints": frame.points_in(arrays["joints"]),
            "global_rotations": frame.rotations_in(quaternion_to_matrix(arrays["joint_rotations"])),
            "object_rotation": frame.rotations_in(arrays["object_rotation"]),
            "object_translation": frame.points_in(arrays["object_translation"]),
            "contact_labels": arrays["contact_probability"]}


def score_recording(source: Path, recorded: Path, cfg) -> dict:
    seq = read_sequence_bag(source)
    preds = read_predictions(recorded)
    found, truths = [], []
    windows = evaluation_windows([seq], cfg)
    for _, start in windows:
        stamp = int(round(seq.stamps[start + cfg.past - 1] * 1e9))
        if stamp in preds:
            gt, points = ground_truth(seq, start, cfg)
            found.append(canonical(preds[stamp], gt["canon_rot"], gt["canon_origin"]))
            truths.append((gt, points))
    result = {"windows": len(windows), "scored": len(found), "predictions": len(preds)}
    if found:
        metrics, curves = score(found, truths)
        result.update(metrics=metrics, curves=curves)
    return result


def run(bag: Path, record: Path, params: dict, rate: float, overwrite: bool, settle_s: float = 3.0):
    """Replay `bag` through the node and record; returns (predictions recorded, the node's window config)."""
    messages = read_bag(bag)
    rclpy.init()
    try:
        node = Anticipator(parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
        recorder = Recorder()
        player = BagPlayer(messages, rate)
        # one executor thread: the node infers in its own thread, and a multi-threaded executor
        # here stalled the replay for seconds at a time (frames lost in bursts of up to 18)
        spinner = Spinner(node, recorder, player)
        if not player.wait_for_subscribers(20.0):
            raise RuntimeError("the node did not subscribe to the replayed topics within 20 s")
        time.sleep(0.5)  # latched mesh and id first
        player.play()
        last, quiet_since = -1, time.monotonic()
        while time.monotonic() - quiet_since < settle_s:  # until predictions stop coming
            if len(recorder.messages) != last:
                last, quiet_since = len(recorder.messages), time.monotonic()
            time.sleep(0.1)
        spinner.shutdown()
        for n in (node, recorder, player):
            n.destroy_node()
        write_prediction_bag(recorder.messages, record, overwrite)
        return len(recorder.messages), node.live.predictor.cfg
    finally:
        if rclpy.ok():
            rclpy.shutdown()


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="coopdiff-evaluate-bag", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bag", help="source bag (BEHAVE-converted or synthetic)")
    p.add_argument("--record", required=True, help="bag to write /hoi/prediction into")
    p.add_argument("--checkpoint", default="", help="checkpoint path, a baseline name, or empty for the embedded model")
    add_sampling_arguments(p, samplers=False)
    p.add_argument("--rate", type=float, default=0.25, help="replay speed factor")
    p.add_argument("--fallback", default="off", choices=["off", "auto", "always"],
                   help="the node's fallback to constant velocity (default off: score the model itself)")
    p.add_argument("--json", help="also write the scores here")
    p.add_argument("--overwrite", action="store_true")
    args = p.parse_args(argv)
    bag, record = Path(args.bag), Path(args.record)
    if record.exists() and not args.overwrite:
        fail(f"{record}: already exists (use --overwrite to replace it)")
    sampling_from_args(args)  # a bad value fails here, before the node starts
    params = {"checkpoint": args.checkpoint, "num_samples": args.num_samples,
              "sampling_steps": args.sampling_steps, "seed": args.seed, "correction": args.correction == "on",
              "anchor": args.anchor == "on", "runtime": args.runtime, "device": args.device,
              "fallback": args.fallback}
    try:
        count, cfg = run(bag, record, params, args.rate, args.overwrite)
        result = score_recording(bag, record, cfg)
    except (BagError, ValueError, RuntimeError, FileExistsError) as exc:
        fail(str(exc))
    result["config"] = {"bag": str(bag), **params, "rate": args.rate}
    print(f"recorded {count} predictions into {record}; scored {result['scored']} of {result['windows']} windows")
    for name, value in result.get("metrics", {}).items():
        print(f"  {name}: {value:.3f}")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
