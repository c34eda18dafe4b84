"""Predictor.predict time per bundled test bag, for checkpoints side by side (one torch thread,
checkpoints alternating so machine noise hits them alike). Median ms per prediction, as the
node predicts (DDIM 5 unless --sampling-steps, K = 1).

    .venv/bin/python research/predict_time_per_bag.py [NAME=CHECKPOINT ...]   # default: the embedded model
    .venv/bin/python research/predict_time_per_bag.py --correction            # and with the interaction correction
"""

import argparse
import time

import numpy as np
import torch

from coopdiff_core.correction import CorrectionConfig
from coopdiff_core.model.sampler import DEFAULT_DDIM_STEPS, SamplingConfig
from coopdiff_core.predictor import Predictor
from coopdiff_ros.tools.bench_cli import DEFAULT_BAGS, histories_with_contacts
from coopdiff_core.io.datasets import load_sequences


def main(specs, steps: int, correction: bool, repeats: int = 3):
    torch.set_num_threads(1)
    predictors = {}
    for name, _, path in (s.partition("=") for s in specs or ("shipped=",)):
        predictors[name] = Predictor.from_checkpoint(path or None, SamplingConfig(sampling_steps=steps))
        if correction:
            predictors[f"{name}+correction"] = Predictor.from_checkpoint(
                path or None, SamplingConfig(sampling_steps=steps, correction=CorrectionConfig()))
    cfg = next(iter(predictors.values())).cfg
    sequences = load_sequences([DEFAULT_BAGS], None, progress=False)
    warm_up = histories_with_contacts(sequences[:1], cfg, 5)
    for predictor in predictors.values():
        for h in warm_up:
            predictor.predict(h)
    print("| bag | histories | " + " | ".join(f"{n} ms" for n in predictors) + " |")
    print("|---|---|" + "---|" * len(predictors))
    for seq in sequences:
        histories = histories_with_contacts([seq], cfg, 30)
        times = {n: [] for n in predictors}
        for _ in range(repeats):
            for name, predictor in predictors.items():
                for h in histories:
                    start = time.perf_counter()
                    predictor.predict(h)
                    times[name].append(1000 * (time.perf_counter() - start))
        print(f"| {seq.name} | {len(histories)} | " + " | ".join(f"{np.median(v):.1f}" for v in times.values()) + " |")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("specs", nargs="*", metavar="NAME=CHECKPOINT", help="empty CHECKPOINT: the embedded model")
    parser.add_argument("--sampling-steps", type=int, default=DEFAULT_DDIM_STEPS, help="DDIM steps")
    parser.add_argument("--correction", action="store_true", help="each checkpoint also with the correction")
    args = parser.parse_args()
    main(args.specs, args.sampling_steps, args.correction)
