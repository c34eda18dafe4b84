"""The node worker's calls per frame, outside ROS, timed one by one on a bundled test bag: the
history buffer (with its contacts), the shared canonical window, the model (K = 1, DDIM 5,
one torch thread), constant velocity, the prediction message and the live scoring. Median ms
per frame; the parts a loaded worker leaves out (constant velocity, scoring) are counted too.

    .venv/bin/python research/node_work.py [--correction] [--frames 300] [--bag BAG]
"""

import argparse
import time

import numpy as np
import torch

from coopdiff_core.correction import CorrectionConfig
from coopdiff_core.history import HistoryBuffer
from coopdiff_core.io import messages as conv
from coopdiff_core.io.bags import find_bags, read_sequence_bag
from coopdiff_core.model.sampler import SamplingConfig
from coopdiff_core.predictor import Predictor
from coopdiff_core.quality import QualityMonitor
from coopdiff_ros.tools.bench_cli import DEFAULT_BAGS
from coopdiff_ros.message_types import live_types


def main(correction: bool, frames: int, bag: str) -> None:
    torch.set_num_threads(1)
    model = Predictor.from_checkpoint(None, SamplingConfig(correction=CorrectionConfig() if correction else None))
    cv = Predictor.baseline("constant_velocity", model.cfg)
    seq = read_sequence_bag(find_bags([bag])[0])
    buffer, monitor = HistoryBuffer(model.cfg.past, model.cfg.fps), QualityMonitor(model.cfg)
    buffer.set_template(seq.template)
    times = {part: [] for part in ("buffer", "window", "model", "constant_velocity", "message", "scoring")}

    def timed(part, call):
        started = time.perf_counter()
        out = call()
        times[part].append(1000 * (time.perf_counter() - started))
        return out

    for i in range(min(frames, len(seq.stamps))):
        stamp = float(seq.stamps[i])
        timed("buffer", lambda: (buffer.add_human(stamp, seq.joints[i], seq.local_rotations[i]),
                                 buffer.add_object(stamp, seq.object_rotation[i], seq.object_translation[i])))
        if not buffer.ready():
            continue
        history = buffer.history()
        window = timed("window", lambda: model.history_window(history))
        pred = timed("model", lambda: model.predict(history, window))
        base = timed("constant_velocity", lambda: cv.predict(history, window))
        timed("message", lambda: conv.prediction_msg(live_types, stamp, "map", seq.template.name, pred, model.name))
        timed("scoring", lambda: (monitor.observe_history(history), monitor.submit(history, pred, base),
                                  monitor.summary()))
    medians = {part: round(float(np.median(t)), 2) for part, t in times.items()}
    print(f"{seq.name} ({len(seq.template.vertices)} vertices): {len(times['model'])} frames, correction {'on' if correction else 'off'}, median ms: {medians}, "
          f"sum {sum(medians.values()):.2f}")


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--correction", action="store_true")
    p.add_argument("--frames", type=int, default=300)
    p.add_argument("--bag", default=str(DEFAULT_BAGS), help="default: the first bundled test bag")
    args = p.parse_args()
    main(args.correction, args.frames, args.bag)
