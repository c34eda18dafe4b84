"""Would the object do better carried by the body? For each window, the object's predicted translation is
replaced by its last seen position moved as the joints it touches at the last history frame move in the
model's predicted body (their mean displacement); a history without contacts keeps the model's object.
The same carried by the true future body (an oracle) says how much of the gap is the body's error.
K = 1 (sample 0), world frame, `trans_mm` over the future frames, against the model and constant velocity.

    .venv/bin/python experiments/contact_carry.py out/real/bags/{OMOMO,BallPlay-M,ParaHome} --split val
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from coopdiff_core.data.windows import long_enough, window_frames
from coopdiff_core.evaluate import evaluation_windows, history_of
from coopdiff_core.io.datasets import load_sequences
from coopdiff_core.predictor import Predictor


def carried(last_translation: np.ndarray, last_joints: np.ndarray, future_joints: np.ndarray,
            touching: np.ndarray) -> np.ndarray:
    """(Tf, 3): the last translation moved by the mean displacement of the `touching` joints."""
    return last_translation + (future_joints[:, touching] - last_joints[touching]).mean(axis=1)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bags", nargs="+")
    p.add_argument("--split", default=None, help="default: every sequence")
    p.add_argument("--checkpoint", default=None, help="default: the embedded model")
    args = p.parse_args()
    torch.set_num_threads(1)
    model = Predictor.from_checkpoint(args.checkpoint)
    cv = Predictor.baseline("constant_velocity", model.cfg)
    cfg = model.cfg
    windows = evaluation_windows(long_enough(load_sequences(args.bags, args.split, progress=False), cfg)[0], cfg)
    errors = {"constant velocity": [], "model": [], "carried by the touching joints": [],
              "carried by the true body (oracle)": []}
    with_contacts = 0
    for seq, start in windows:
        frames = window_frames(seq, start, cfg)
        past, future = frames[: cfg.past], frames[cfg.past:]
        history = history_of(seq, start, cfg)
        truth = seq.object_translation[future]
        pred = model.predict(history)
        touching = np.unique(seq.contact_regions[past[-1]])
        touching = touching[touching >= 0]
        ours, oracle = pred.object_translation[0], pred.object_translation[0]
        if len(touching):
            with_contacts += 1
            ours = carried(history.object_translation[-1], history.joints[-1], pred.joints[0], touching)
            oracle = carried(history.object_translation[-1], history.joints[-1], seq.joints[future], touching)
        for name, value in (("constant velocity", cv.predict(history).object_translation[0]),
                            ("model", pred.object_translation[0]), ("carried by the touching joints", ours),
                            ("carried by the true body (oracle)", oracle)):
            errors[name].append(1000 * np.linalg.norm(value - truth, axis=-1).mean())
    print(f"{len(windows)} windows, {with_contacts} with contacts at the last history frame")
    print("| object translation | trans_mm |\n|---|---|")
    for name, values in errors.items():
        print(f"| {name} | {np.mean(values):.1f} |")


if __name__ == "__main__":
    main()
