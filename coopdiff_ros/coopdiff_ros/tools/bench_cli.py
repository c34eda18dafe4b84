"""coopdiff-bench: how fast prediction is on this machine, and what speed costs in accuracy.

    coopdiff-bench --targets --json out/targets.json  # the speed targets of docs/performance.md, in one run
    coopdiff-bench --json out/bench.json              # the slower sweep: steps, samplers, the paper size
    coopdiff-bench --json out/bench.json --quick      # a few rows, a few repeats (a smoke run)
    coopdiff-bench --json out/soak.json --soak 600 --busy-core   # 10 minutes at 30 Hz, one core kept busy
    coopdiff-bench --json out/recovery.json --recovery         # each class of bad input: recovery time

--targets times, in one run: the teacher (DDIM 5) through the eager torch
reference and the ONNX Runtime path, and the distilled student (the embedded
model, its own steps) through ONNX Runtime, at K = 1 and K = 8 with the
correction off and on; how far apart the two paths' predictions are; and the
node (the student, K = 8) replaying a bag at 30 Hz with the correction on while
another process keeps one core busy (--node-seconds long). It prints the targets as a table, and the arithmetic
floor: the network's FLOPs (torch's counter) at this core's peak matmul rate,
what no runtime can go below.

Rows: the shipped teacher (the DDIM-5 model the embedded one was distilled
from; or --checkpoint) and the paper-size config (untrained weights: timing
only), each with DDIM 5/10/20/50 steps and 1000-step DDPM, K = 1 and K = 8.
Latency is `Predictor.predict` on real synthetic test histories, with history
contacts given as the node gives them (computed once per frame on arrival;
that per-frame cost is reported separately). Accuracy (shipped model only) is
scored on the same windows and seeds for every row. Then the node runs in its
own process while a test bag is replayed at 30 Hz; latency is input publish
to prediction receipt, both on this process's clock.

--soak SECONDS streams a bag's sequence into the node at 30 Hz for that long,
forwards then backwards and again (stamps and positions stay continuous, so
nothing restarts the history but the node itself), and reports the node's
resident memory over time, the share of frames predicted, latency
percentiles and the node's rejected / dropped / reset counts. --busy-core
keeps one core busy with another process meanwhile.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import rclpy
import torch
from rclpy.node import Node
from tqdm import tqdm

from diagnostic_msgs.msg import DiagnosticArray

from coopdiff_core.benchmark import (gflop_per_prediction, latencies_ms, latency_ms, machine_info,
                                     peak_matmul_gflops)
from coopdiff_core.body import FreeBody
from coopdiff_core.contacts import extract_contacts
from coopdiff_core.data.windows import window_frames
from coopdiff_core.evaluate import evaluate, evaluation_windows, history_of
from coopdiff_core.files import REPOSITORY, write_text_atomic
from coopdiff_core.report import performance_table, plot_tradeoff
from coopdiff_core.model.coopdiff import CoopDiff, ModelConfig
from coopdiff_core.correction import CorrectionConfig
from coopdiff_core.model.sampler import DEFAULT_DDIM_STEPS, RUNTIMES, SamplingConfig
from coopdiff_core.predictor import DiffusionMethod, Predictor
from coopdiff_msgs.msg import HOIPrediction
from coopdiff_core.io import messages as conv
from coopdiff_ros.message_types import live_types
from coopdiff_core.io.bags import (HUMAN_TOPIC, MESH_TOPIC, OBJECT_ID_TOPIC, OBJECT_TOPIC, PREDICTION_TOPIC, BagError,
                                find_bags, header_stamp_ns, read_sequence_bag)
from coopdiff_core.cli.common import fail
from coopdiff_core.io.datasets import load_sequences
from coopdiff_ros.qos import LATCHED, STREAM
from coopdiff_ros.tools.recovery import number, recovery
from coopdiff_ros.replay import BagPlayer, read_bag
from coopdiff_ros.spinner import Spinner

SETTINGS = [("ddim", 5), ("ddim", 10), ("ddim", 20), ("ddim", 50), ("ddpm", 1000)]
SAMPLES = (1, 8)
DEFAULT_BAGS = REPOSITORY / "bags" / "synthetic" / "test"


def histories_with_contacts(sequences, cfg, count: int):
    """`count` test histories, contacts filled in as the node's HistoryBuffer fills them."""
    out = []
    for seq, start in evaluation_windows(sequences, cfg)[:count]:
        h = history_of(seq, start, cfg)
        frames = window_frames(seq, start, cfg)[: cfg.past]  # as history_of picks them
        h.contact_regions = seq.contact_regions[frames]
        out.append(h)
    return out


def contact_ms_per_frame(sequences, frames: int = 200) -> float:
    """Cost of one history frame's contacts (the node computes it once per arriving frame)."""
    body, seq = FreeBody(), sequences[0]
    joints, glob = body.forward(seq.local_rotations[:frames], seq.joints[:frames, 0])
    posed = seq.template.posed(seq.object_rotation[:frames], seq.object_translation[:frames])
    start = time.perf_counter()
    for i in range(len(joints)):
        extract_contacts(body, joints[i:i + 1], glob[i:i + 1], posed[i:i + 1])
    return round(1000 * (time.perf_counter() - start) / len(joints), 3)


def predictor_rows(shipped: Predictor, sequences, args) -> list[dict]:
    cfg = shipped.cfg
    histories = histories_with_contacts(sequences, cfg, 20)
    paper_model = CoopDiff(ModelConfig.paper()).eval()
    paper_model.use_him = True
    configs = {"shipped": shipped.method.model, "paper": paper_model}
    accuracy_seqs = sequences[:1] if args.quick else sequences
    rows = []
    # paper size with 1000-step DDPM takes about a minute per prediction here: K = 1 only
    plan = [(c, s, n, k) for c in configs for s, n in SETTINGS for k in SAMPLES
            if not (c == "paper" and n >= 1000 and k > 1)]
    if args.quick:
        # the shipped model at two step counts and both K; the paper size once
        plan = [(c, s, n, k) for c, s, n, k in plan if (c == "shipped" and n in (5, 10)) or (c, n, k) == ("paper", 5, 1)]
    for config, sampler, steps, k in tqdm(plan, desc="predictor rows", unit="row"):
        model = configs[config]
        sampling = SamplingConfig(num_samples=k, sampler=sampler, sampling_steps=steps, runtime=args.runtime)
        predictor = Predictor(DiffusionMethod(model, sampling), cfg)
        # torch's FLOP counter sees only torch's own operations
        reference = Predictor(DiffusionMethod(model, replace(sampling, runtime="torch")), cfg)
        slow = steps >= 1000 or config == "paper"
        repeats = args.slow_repeats if slow else args.repeats
        row = {"config": config, "sampler": sampler, "steps": steps, "samples": k,
               "runtime": sampling.network_runtime,
               **latency_ms(predictor, histories, warmup=1 if slow else 5, repeats=repeats),
               "gflop": round(gflop_per_prediction(reference, histories[0]), 4),
               "mpjpe_h_mm": None, "trans_mm": None}
        if config == "shipped":
            result = evaluate({"m": predictor}, accuracy_seqs, cfg, seed=0, progress=False)["methods"]["m"]
            row.update(mpjpe_h_mm=round(result["mpjpe_h_mm"], 2), trans_mm=round(result["trans_mm"], 2))
            if k > 1:
                row.update(mpjpe_h_mm_best=round(result[f"mpjpe_h_mm_best_of_{k}"], 2),
                           trans_mm_best=round(result[f"trans_mm_best_of_{k}"], 2))
        rows.append(row)
        tqdm.write(json.dumps(row))
    return rows


# The speed issue's goals (docs/performance.md): (comparison, value); None: reported only.
# The teacher's absolute latencies (k1_p50_ms ...) come from an earlier goal; the student's are ratios to
# the teacher in the same run, so that they hold however fast the machine is that day.
TARGETS = {"k1_p50_ms": ("<=", 5.0), "k8_p50_ms": ("<=", 15.0), "k1_correction_p50_ms": ("<=", 10.0),
           "speedup_vs_eager": (">=", 4.0), "student_k1_p50_ms": None, "student_k8_p50_ms": None,
           "student_k1_correction_p50_ms": None, "student_k8_over_teacher_k1": ("<=", 1.0),
           "student_k1_over_teacher_k1": ("<=", 0.25),
           "student_k1_correction_over_teacher_k1_correction": ("<=", 0.4),
           "node_predicted_fraction": (">=", 0.995), "node_history_resets": ("<=", 0), "node_p95_ms": None}


def target_rows(teacher, student, student_steps: int, cfg, histories, repeats: int) -> tuple[list[dict], float]:
    """Latency of the teacher (DDIM 5) on the eager reference and the ONNX Runtime path and of the student
    (`student_steps`) on ONNX Runtime, K = 1 and 8, correction off and on; and the largest difference
    between the teacher's two paths' predictions (m)."""
    rows, predictors = [], {}
    plan = [("teacher", r, k, c) for r in ("torch", "onnxruntime") for k in (1, 8) for c in (False, True)]
    plan += [("student", "onnxruntime", k, c) for k in (1, 8) for c in (False, True)]
    for which, runtime, k, corrected in plan:
        model, steps = (teacher, DEFAULT_DDIM_STEPS) if which == "teacher" else (student, student_steps)
        sampling = SamplingConfig(num_samples=k, sampling_steps=steps, runtime=runtime,
                                  correction=CorrectionConfig() if corrected else None)
        predictors[which, runtime, k, corrected] = Predictor(DiffusionMethod(model, sampling, steps), cfg)
        rows.append({"model": which, "steps": steps, "runtime": runtime, "num_samples": k, "correction": corrected})
    # every row timed in rounds, a block of calls of each in turn: the ratios are of rows timed at the same moments
    timed = latencies_ms(list(predictors.values()), histories, warmup=3, repeats=repeats, desc="target rows")
    for row, latency in zip(rows, timed):
        row.update(latency)
        print(json.dumps(row))
    difference = 0.0
    for k, corrected in ((8, False), (8, True)):  # stamped histories: the same noise on both paths
        pairs = zip(*(predictors["teacher", r, k, corrected].predict_batch(histories[:4])
                      for r in ("torch", "onnxruntime")))
        for ref, fast in pairs:
            for key in ("joints", "object_translation"):
                difference = max(difference, float(np.abs(getattr(ref, key) - getattr(fast, key)).max()))
    return rows, difference


def arithmetic_floor(model, cfg, history, peak_gflops: float) -> dict:
    """What the arithmetic alone costs at the core's peak matmul rate: the floor under any runtime's
    latency for this network (DDIM 5, correction off), at K = 1 and 8."""
    out = {"peak_gflops": round(peak_gflops, 2)}
    for k in (1, 8):
        reference = Predictor(DiffusionMethod(model, SamplingConfig(num_samples=k, runtime="torch")), cfg)
        gflop = gflop_per_prediction(reference, history)
        out[f"k{k}_gflop"] = round(gflop, 4)
        out[f"k{k}_ms"] = round(1000 * gflop / peak_gflops, 2)
    return out


def targets_summary(rows: list[dict], node: dict) -> dict:
    def p50(model, runtime, k, corrected):
        return next(r["p50_ms"] for r in rows if (r["model"], r["runtime"], r["num_samples"], r["correction"])
                    == (model, runtime, k, corrected))

    teacher_k1, teacher_k1_corrected = p50("teacher", "onnxruntime", 1, False), p50("teacher", "onnxruntime", 1, True)
    student = {(k, c): p50("student", "onnxruntime", k, c) for k, c in ((1, False), (8, False), (1, True))}
    return {"k1_p50_ms": teacher_k1, "k8_p50_ms": p50("teacher", "onnxruntime", 8, False),
            "k1_correction_p50_ms": teacher_k1_corrected,
            "speedup_vs_eager": round(p50("teacher", "torch", 1, False) / teacher_k1, 2),
            "student_k1_p50_ms": student[1, False], "student_k8_p50_ms": student[8, False],
            "student_k1_correction_p50_ms": student[1, True],
            "student_k8_over_teacher_k1": round(student[8, False] / teacher_k1, 3),
            "student_k1_over_teacher_k1": round(student[1, False] / teacher_k1, 3),
            "student_k1_correction_over_teacher_k1_correction": round(student[1, True] / teacher_k1_corrected, 3),
            "node_predicted_fraction": node["predicted_fraction"],
            "node_history_resets": node["node_history_resets"], "node_p95_ms": node["p95_ms"]}


def targets_table(targets: dict) -> str:
    lines = ["| target | goal | measured | met |", "|---|---|---|---|"]
    for name, value in targets.items():
        goal = TARGETS.get(name)
        if goal is None:
            lines.append(f"| {name} | - | {value} | - |")
            continue
        op, bound = goal
        met = value is not None and (value <= bound if op == "<=" else value >= bound)
        lines.append(f"| {name} | {op} {bound} | {value} | {'yes' if met else 'no'} |")
    return "\n".join(lines)


class Probe(Node):
    """Records when each prediction arrived, and the node's last diagnostics.
    Predictions are taken raw and only their stamp is read: deserialising every
    26 kB prediction in Python starved the replay in this process (stalls of
    up to 1.8 s), which measured the harness instead of the node."""

    def __init__(self):
        super().__init__("coopdiff_bench_probe")
        self.arrived: dict[int, float] = {}
        self.diagnostics: dict[str, str] = {}
        self.diagnostics_at = 0.0  # monotonic time of the last diagnostics message
        self.create_subscription(HOIPrediction, PREDICTION_TOPIC, self.on_prediction, 100, raw=True)
        self.create_subscription(DiagnosticArray, "/diagnostics", self.on_diagnostics, 10)

    def on_prediction(self, raw: bytes) -> None:
        self.arrived[header_stamp_ns(raw)] = time.monotonic()

    def on_diagnostics(self, msg) -> None:
        for status in msg.status:
            if status.name.endswith("anticipator"):
                self.diagnostics = {kv.key: kv.value for kv in status.values}
                self.diagnostics_at = time.monotonic()


def start_node(parameters: dict) -> subprocess.Popen:
    """The anticipator in its own process, default parameters except `parameters`."""
    args = [a for name, value in parameters.items() for a in ("-p", f"{name}:={value}")]
    return subprocess.Popen([sys.executable, "-m", "coopdiff_ros.anticipator", "--ros-args", *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)


def stop(node: subprocess.Popen) -> None:
    """End the node's process and this process's rclpy context."""
    node.terminate()
    node.wait(timeout=20)
    if rclpy.ok():
        rclpy.shutdown()


def matched_latencies_ms(sent: dict, arrived: dict, run: str) -> tuple[list, np.ndarray]:
    """The input stamps that got a prediction, and each one's latency from its publish (ms)."""
    matched = sorted(s for s in arrived if s in sent)
    if not matched:
        raise RuntimeError(f"the node published no prediction during {run}")
    return matched, np.array([1000 * (arrived[s] - sent[s]) for s in matched])


QUICK_NODE_SECONDS = 3.0  # --quick: the node replays this much of the bag


def node_latency(bag: Path, parameters: dict, seconds: float | None = None) -> dict:
    """Replay `bag` (its first `seconds`, all when None) at 30 Hz into the node (its own process,
    default parameters except `parameters`) and time every prediction from its input frame."""
    messages = read_bag(bag)
    if seconds is not None:
        messages = [m for m in messages if m[0] <= messages[0][0] + seconds * 1e9]
    node = start_node(parameters)
    rclpy.init()
    try:
        probe, player = Probe(), BagPlayer(messages, rate=1.0)
        spinner = Spinner(probe, player)
        if not player.wait_for_subscribers(60.0):
            raise RuntimeError("the anticipator did not subscribe within 60 s")
        deadline = time.monotonic() + 60.0
        while probe.count_publishers(PREDICTION_TOPIC) == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)  # latched mesh and id first
        player.play()
        time.sleep(2.0)  # the last predictions
        spinner.shutdown()
        sent = {ts: at for (topic, ts), at in player.sent_at.items() if topic == HUMAN_TOPIC}
        arrived, diagnostics = dict(probe.arrived), dict(probe.diagnostics)
    finally:
        stop(node)
    matched, lat = matched_latencies_ms(sent, arrived, "the replay")
    # frames that can make a full history: every frame after the first `past` - 1
    eligible = len(sent) - 9
    quarter = max(1, len(lat) // 4)
    first, last = float(np.median(lat[:quarter])), float(np.median(lat[-quarter:]))
    predicted = len(matched) / eligible
    return {"bag": str(bag), "frames": len(sent), "predictions": len(matched),
            "predicted_fraction": round(predicted, 3),
            "p50_ms": round(float(np.percentile(lat, 50)), 2), "p95_ms": round(float(np.percentile(lat, 95)), 2),
            "first_quarter_p50_ms": round(first, 2), "last_quarter_p50_ms": round(last, 2),
            # newest-wins hand-off: a slow model skips frames instead of queueing; both count as falling behind
            "backlog": bool(last > 2 * first + 10 or predicted < 0.95),
            # the node's own view: time inside Predictor.predict, histories superseded while it worked
            "inference_p50_ms": number(diagnostics.get("inference_latency_ms_p50")),
            "inference_p95_ms": number(diagnostics.get("inference_latency_ms_p95")),
            "dropped": number(diagnostics.get("dropped")),
            "parameters": parameters}


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError(f"no VmRSS for process {pid}")


def soak(bag: Path, seconds: float, parameters: dict, busy_core: bool) -> dict:
    """Stream `bag` at 30 Hz for `seconds` into the node in its own process (module docstring)."""
    seq = read_sequence_bag(bag)
    order = np.concatenate([np.arange(len(seq.stamps)), np.arange(len(seq.stamps) - 2, 0, -1)])  # ping-pong
    node = start_node(parameters)
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if busy_core else None
    rclpy.init()
    t = live_types
    try:
        probe = Probe()
        pub_human = probe.create_publisher(t("coopdiff_msgs/msg/HumanPose"), HUMAN_TOPIC, STREAM)
        pub_object = probe.create_publisher(t("geometry_msgs/msg/PoseStamped"), OBJECT_TOPIC, STREAM)
        pub_mesh = probe.create_publisher(t("shape_msgs/msg/Mesh"), MESH_TOPIC, LATCHED)
        pub_id = probe.create_publisher(t("std_msgs/msg/String"), OBJECT_ID_TOPIC, LATCHED)
        spinner = Spinner(probe)
        deadline = time.monotonic() + 60.0
        while (pub_human.get_subscription_count() == 0 or probe.count_publishers(PREDICTION_TOPIC) == 0) \
                and time.monotonic() < deadline:
            time.sleep(0.05)
        pub_mesh.publish(conv.mesh_msg(t, seq.template))
        pub_id.publish(t("std_msgs/msg/String")(data=seq.template.name))
        time.sleep(1.0)
        sent, memory, period = {}, [], 1.0 / 30
        start = time.monotonic()
        frames = int(seconds * 30)
        for n in tqdm(range(frames), desc="soak", unit="frame", mininterval=5.0):
            i = int(order[n % len(order)])
            stamp = 100.0 + n * period
            pub_human.publish(conv.human_pose_msg(t, stamp, seq.frame_id, seq.body_model, seq.local_rotations[i],
                                                  seq.pelvis[i], seq.joints[i], seq.betas))
            pub_object.publish(conv.object_pose_msg(t, stamp, seq.frame_id, seq.object_rotation[i],
                                                    seq.object_translation[i]))
            sent[int(round(stamp * 1e9))] = time.monotonic()
            if n % 300 == 0:  # every 10 s
                memory.append((round(time.monotonic() - start, 1), round(rss_mb(node.pid), 1)))
            delay = start + (n + 1) * period - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        time.sleep(2.0)
        memory.append((round(time.monotonic() - start, 1), round(rss_mb(node.pid), 1)))
        time.sleep(1.5)  # one more diagnostics message
        spinner.shutdown()
        arrived, diagnostics = dict(probe.arrived), dict(probe.diagnostics)
    finally:
        if busy is not None:
            busy.kill()
            busy.wait()
        stop(node)
    matched, lat = matched_latencies_ms(sent, arrived, "the soak")
    after_first_minute = [m for at, m in memory if at >= 60.0]
    growth = (after_first_minute[-1] / after_first_minute[0] - 1) if len(after_first_minute) > 1 else None
    return {"bag": str(bag), "seconds": seconds, "busy_core": busy_core, "frames": len(sent),
            "predictions": len(matched), "predicted_fraction": round(len(matched) / (len(sent) - 9), 4),
            "p50_ms": round(float(np.percentile(lat, 50)), 2), "p95_ms": round(float(np.percentile(lat, 95)), 2),
            "p99_ms": round(float(np.percentile(lat, 99)), 2), "max_ms": round(float(lat.max()), 2),
            "rss_mb": memory, "rss_growth_after_first_minute": None if growth is None else round(growth, 4),
            # the node's own counts, from its last diagnostics
            **{f"node_{k}": number(diagnostics.get(k)) for k in ("predictions", "rejected", "dropped",
                                                                  "scoring_skipped", "history_resets", "jumps",
                                                                  "mixed_frames")},
            "parameters": parameters}


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="coopdiff-bench", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--json", required=True, help="output JSON")
    p.add_argument("--bags", default=str(DEFAULT_BAGS), help="synthetic test bags (histories, accuracy, replay)")
    p.add_argument("--checkpoint", default=None, help="the model to time (default: the embedded one)")
    p.add_argument("--threads", type=int, default=1, help="torch threads for the predictor and the node")
    p.add_argument("--repeats", type=int, default=50, help="timed predictions per row")
    p.add_argument("--slow-repeats", type=int, default=3,
                   help="timed predictions for the slow rows (1000-step DDPM, every paper-size row)")
    p.add_argument("--node-steps", type=int, help="sampling_steps for the node run (default: the node's default)")
    p.add_argument("--node-correction", action="store_true", help="the node run with the interaction correction on")
    p.add_argument("--skip-node", action="store_true")
    p.add_argument("--node-only", action="store_true", help="only the node's end-to-end run")
    p.add_argument("--quick", action="store_true", help="few rows and repeats: checks the script, not the machine")
    p.add_argument("--soak", type=float, metavar="SECONDS", help="only a soak run of this length (module docstring)")
    p.add_argument("--targets", action="store_true", help="only the speed targets, in one run (module docstring)")
    p.add_argument("--recovery", action="store_true",
                   help="only the recovery from each class of bad input (coopdiff_ros/tools/recovery.py)")
    p.add_argument("--node-seconds", type=float, default=90.0, help="with --targets: the node run's length")
    p.add_argument("--runtime", default="auto", choices=RUNTIMES, help="the sweep's network runtime")
    p.add_argument("--busy-core", action="store_true", help="with --soak: keep one core busy meanwhile")
    args = p.parse_args(argv)
    if args.quick:
        args.repeats, args.slow_repeats = 3, 1
    out = Path(args.json)
    try:  # before the long run, not after it
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        fail(f"{out.parent}: cannot create the output folder ({exc})")
    torch.set_num_threads(args.threads)
    try:
        bags = find_bags([args.bags])
        if not bags:
            raise BagError(f"no bags under {args.bags}")
        sequences = load_sequences([args.bags], None, progress=False)
        shipped = Predictor.from_checkpoint(args.checkpoint)
    except (BagError, ValueError) as exc:
        fail(str(exc))
    # the model itself: the node's fallback to constant velocity would time something else
    node_params = {"threads": args.threads, "fallback": "off",
                   **({"sampling_steps": args.node_steps} if args.node_steps else {}),
                   **({"checkpoint": str(Path(args.checkpoint).resolve())} if args.checkpoint else {}),
                   **({"correction": "true"} if args.node_correction else {})}
    if args.recovery:
        try:
            result = {"machine": machine_info(), "recovery": recovery(bags[0], start_node, stop, Probe,
                                                                      {"threads": args.threads, "fallback": "off"},
                                                                      quick=args.quick)}
        except RuntimeError as exc:
            fail(f"recovery: {exc}")
        write_text_atomic(out, json.dumps(result, indent=2))
        print("| bad input | recovery ms | longest gap between predictions ms | counted in | node running |\n"
              "|---|---|---|---|---|")
        for row in result["recovery"]["classes"]:
            print(f"| {row['class']} | {row['recovery_ms']} | {row['longest_gap_ms']} | "
                  f"{', '.join(row['counted']) or '-'} | {'yes' if row['node_running'] else 'no'} |")
        print(f"worst recovery: {result['recovery']['worst_recovery_ms']} ms; wrote {out}")
        return
    if args.targets:
        histories = histories_with_contacts(sequences, shipped.cfg, 20)
        teacher = Predictor.from_checkpoint("teacher")
        rows, difference = target_rows(teacher.method.model, shipped.method.model, shipped.method.steps, shipped.cfg,
                                       histories, args.repeats)
        node_params.update(correction="true", fallback="off", num_samples=8)
        try:
            node = soak(bags[0], args.node_seconds, node_params, busy_core=True)
        except RuntimeError as exc:
            fail(f"node run: {exc}")
        targets = targets_summary(rows, node)
        peak = peak_matmul_gflops()
        floor = arithmetic_floor(teacher.method.model, shipped.cfg, histories[0], peak)
        result = {"machine": machine_info(), "peak_gflops": round(peak, 2), "rows": rows,
                  "max_abs_difference_m": difference, "node": node, "targets": targets, "arithmetic_floor": floor}
        write_text_atomic(out, json.dumps(result, indent=2))
        print(targets_table(targets))
        print(f"arithmetic alone at this core's peak ({floor['peak_gflops']} GFLOP/s): K = 1 {floor['k1_ms']} ms "
              f"({floor['k1_gflop']} GFLOP), K = 8 {floor['k8_ms']} ms ({floor['k8_gflop']} GFLOP)")
        print(f"largest difference between the torch and ONNX Runtime predictions: {difference:.2e} m")
        print(f"wrote {out}")
        return
    if args.soak:
        try:
            result = {"machine": machine_info(), "soak": soak(bags[0], args.soak, node_params, args.busy_core)}
        except RuntimeError as exc:
            fail(f"soak: {exc}")
        write_text_atomic(out, json.dumps(result, indent=2))
        print(json.dumps({k: v for k, v in result["soak"].items() if k != "rss_mb"}, indent=2))
        print(f"wrote {out}")
        return
    result = {"machine": machine_info(), "peak_gflops": round(peak_matmul_gflops(), 2),
              "windows": len(evaluation_windows(sequences, shipped.cfg)),
              "contact_ms_per_frame": contact_ms_per_frame(sequences)}
    if not args.node_only:
        # the sweep varies DDIM steps: the teacher's (config "shipped"), unless --checkpoint names another model
        result["predictor"] = predictor_rows(shipped if args.checkpoint else Predictor.from_checkpoint("teacher"),
                                             sequences, args)
        default = next(r for r in result["predictor"] if (r["config"], r["sampler"], r["steps"], r["samples"])
                       == ("shipped", "ddim", DEFAULT_DDIM_STEPS, 1))
        result["default_share_of_peak"] = round(default["gflop"] / (default["p50_ms"] / 1000)
                                                / result["peak_gflops"], 5)
    if not args.skip_node:
        try:
            result["node"] = node_latency(bags[0], node_params, QUICK_NODE_SECONDS if args.quick else None)
        except RuntimeError as exc:
            fail(f"node run: {exc}")
    write_text_atomic(out, json.dumps(result, indent=2))
    if args.node_only:
        print(json.dumps(result["node"], indent=2))
        print(f"wrote {out}")
        return
    table = performance_table(result)
    write_text_atomic(out.with_suffix(".md"), table)
    plot_tradeoff(result, out.with_suffix(".png"))
    print(table)
    print(f"wrote {out}, {out.with_suffix('.md')}, {out.with_suffix('.png')}")


if __name__ == "__main__":
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    main()
