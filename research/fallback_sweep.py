"""Choose the fallback's settings (margin, hold, quality window) on the validation split.

For each sequence the model and constant velocity predict at every frame once; the scores
the node would see (quality.QualityMonitor) and the evaluation windows' metrics are computed
once; then each setting replays only the fallback's decisions (quality.Fallback), as
`coopdiff-evaluate --methods guarded` does. Prints, per setting, the guarded method's
mpjpe_h_mm and trans_mm against the better of the model and constant velocity.

    .venv/bin/python research/fallback_sweep.py out/real/bags/* --split val
    .venv/bin/python research/fallback_sweep.py out/real/behave --split all
"""

from __future__ import annotations

import argparse
import itertools
from collections import deque

import numpy as np
import torch
from tqdm import tqdm

from coopdiff_core.data.windows import WindowConfig, frame_step, long_enough, window_starts
from coopdiff_core.evaluate import ground_truth, stream_predictions
from coopdiff_core.metrics import window_metrics
from coopdiff_core.predictor import Predictor
from coopdiff_core.quality import (DEFAULT_MIN_SCORED, DEFAULT_WINDOW_S, PART_ERRORS, STARTS_ON_CV, Fallback,
                                   QualityMonitor, trim)
from coopdiff_core.io.datasets import load_sequences
from coopdiff_core.support import DEFAULT_MIN_SHARE

KEYS = ("mpjpe_h_mm", "trans_mm")


def sequence_timeline(seq, model: Predictor, cv: Predictor, cfg: WindowConfig):
    """Per stream frame: (its stamp, the scores it completes, its history's contact labels), as the node
    sees them; per evaluation window: (index of its last history frame in the stream, model metrics, cv
    metrics)."""
    preds = stream_predictions(seq, model, cv, cfg)
    monitor, frames = QualityMonitor(cfg, DEFAULT_WINDOW_S), []
    for end, history, model_pred, cv_pred, labels in preds:  # as live.GuardedPredictor.assess
        done = monitor.observe_history(history)
        monitor.submit(history, model_pred, cv_pred)
        frames.append((float(seq.stamps[end]), done, labels))
    position = {end: k for k, (end, *_) in enumerate(preds)}
    windows = []
    for start in window_starts(seq, cfg, test=True):
        k = position[int(start) + (cfg.past - 1) * frame_step(seq, cfg.fps)]
        gt, points = ground_truth(seq, int(start), cfg)
        _, _, m, c, _ = preds[k]
        windows.append((k, window_metrics(m.canonical, gt, points, surface=False),
                        window_metrics(c.canonical, gt, points, surface=False)))
    return frames, windows


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bags", nargs="+")
    p.add_argument("--split", default="val")
    p.add_argument("--checkpoint", default=None, help="default: the embedded model")
    p.add_argument("--margins", nargs="+", type=float, default=[0.0, 0.1, 0.2, 0.3])
    p.add_argument("--holds", nargs="+", type=float, default=[0.5, 1.0, 2.0])
    p.add_argument("--windows", nargs="+", type=float, default=[3.0, 10.0])
    p.add_argument("--min-scored", nargs="+", type=int, default=[DEFAULT_MIN_SCORED],
                   help="scores needed before a decision")
    p.add_argument("--object-starts", nargs="+", choices=["cv", "model"],
                   default=["cv" if STARTS_ON_CV["object"] else "model"],
                   help="what gives a stream's object before the model has been scored")
    p.add_argument("--min-support", type=float, default=DEFAULT_MIN_SHARE,
                   help="constant velocity's object for histories touching regions below this training share "
                        "(0: off)")
    args = p.parse_args()
    torch.set_num_threads(1)
    cfg = WindowConfig()
    model, cv = Predictor.from_checkpoint(args.checkpoint), Predictor.baseline("constant_velocity", cfg)
    seqs, _ = long_enough(load_sequences(args.bags, None if args.split == "all" else args.split, progress=False), cfg)
    timelines = [sequence_timeline(s, model, cv, cfg) for s in tqdm(seqs, desc="sequences")]
    model_mean = {k: np.mean([m[k][0] for _, w in timelines for _, m, _ in w]) for k in KEYS}
    cv_mean = {k: np.mean([c[k][0] for _, w in timelines for _, _, c in w]) for k in KEYS}
    n = sum(len(w) for _, w in timelines)
    print(f"{len(seqs)} sequences, {n} windows; model {model_mean}, constant velocity {cv_mean}")
    print("| object starts | margin | hold s | window s | min scored | mpjpe_h_mm | vs better | trans_mm | vs better "
          "| windows on cv: body, object |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    better = {k: min(model_mean[k], cv_mean[k]) for k in KEYS}
    for start, margin, hold, window_s, min_scored in itertools.product(args.object_starts, args.margins, args.holds,
                                                                       args.windows, args.min_scored):
        starts_on_cv = {**STARTS_ON_CV, "object": start == "cv"}
        picked, on_cv = {k: [] for k in KEYS}, {part: 0 for part in PART_ERRORS}
        for frames, windows in timelines:
            fallback = Fallback("auto", margin, hold, min_scored, model.support, args.min_support, starts_on_cv)
            states, scores = [], deque()
            for stamp, done, history_labels in frames:
                states.append(fallback.choose(history_labels)[0])  # before this frame's scores, as the node
                scores.extend(done)
                trim(scores, window_s)
                fallback.update(stamp, scores)
            for k_end, m, c in windows:
                for part, key in PART_ERRORS.items():
                    use_cv = getattr(states[k_end], part)
                    on_cv[part] += use_cv
                    picked[key].append((c if use_cv else m)[key][0])
        row = [f"{np.mean(picked[k]):.1f} | {100 * (np.mean(picked[k]) / better[k] - 1):+.1f}%" for k in KEYS]
        print(f"| {start} | {margin:g} | {hold:g} | {window_s:g} | {min_scored} | {row[0]} | {row[1]} "
              f"| {on_cv['body']}, {on_cv['object']} of {n} |")


if __name__ == "__main__":
    main()
