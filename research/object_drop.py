"""Why the model's object is wrong on a set: its mean error at the last future frame, per axis, and how
that moves when the history's contacts are removed or put on the wrists, or the object is raised or
lowered against the body (the whole history and the true future shifted alike). World frame, z up.

Then whether the object would do better carried by the body: its last seen position moved as the joints
it touches at the last history frame move (their mean displacement), in the model's predicted body and,
an oracle, in the true future body; a history without contacts keeps the model's object. K = 1.

    .venv/bin/python research/object_drop.py out/real/behave [--checkpoint C] [--split test]
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from coopdiff_core.body import JOINT
from coopdiff_core.data.windows import long_enough, window_frames
from coopdiff_core.evaluate import evaluation_windows, history_of
from coopdiff_core.io.datasets import load_sequences
from coopdiff_core.predictor import Predictor

WRISTS = (JOINT["left_wrist"], JOINT["right_wrist"])


def carried(last_translation: np.ndarray, last_joints: np.ndarray, future_joints: np.ndarray,
            touching: np.ndarray) -> np.ndarray:
    """(Tf, 3): the last translation moved by the mean displacement of the `touching` joints."""
    return last_translation + (future_joints[:, touching] - last_joints[touching]).mean(axis=1)


def variant_regions(regions: np.ndarray, variant: str) -> np.ndarray:
    """The history's contact regions (Tp, V), as recorded, removed, or every touching vertex on a wrist."""
    out = regions.copy()
    if variant == "no contacts":
        out[:] = -1
    elif variant == "contacts on the wrists":
        touching = out >= 0
        out[touching] = np.asarray(WRISTS)[np.arange(touching.sum()) % 2]
    return out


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
    variants = [("as recorded", 0.0), ("no contacts", 0.0), ("contacts on the wrists", 0.0),
                ("object 0.3 m higher", 0.3), ("object 0.3 m lower", -0.3)]
    print(f"{len(windows)} windows; last future frame's mean object error (x, y, z) and trans_mm")
    print("| method | history | mean error at the last frame, mm | trans_mm |\n|---|---|---|---|")
    for name, predictor in (("model", model), ("constant velocity", cv)):
        for variant, lift in variants if name == "model" else variants[:1]:
            last, mean = [], []
            for seq, start in windows:
                frames = window_frames(seq, start, cfg)
                frames, future = frames[: cfg.past], frames[cfg.past:]
                history = history_of(seq, start, cfg)
                history.contact_regions = variant_regions(seq.contact_regions[frames], variant)
                shift = np.array([0.0, 0.0, lift])
                history.object_translation = history.object_translation + shift
                error = predictor.predict(history).object_translation[0] - (seq.object_translation[future] + shift)
                last.append(error[-1])
                mean.append(np.linalg.norm(error, axis=-1).mean())
            x, y, z = 1000 * np.mean(last, axis=0)
            print(f"| {name} | {variant} | {x:.1f}, {y:.1f}, {z:.1f} | {1000 * np.mean(mean):.1f} |")
    print_carried(windows, model, cv)


def print_carried(windows, model: Predictor, cv: Predictor) -> None:
    cfg = model.cfg
    errors = {"constant velocity": [], "model": [], "carried by the touching joints": [],
              "carried by the true body (oracle)": []}
    with_contacts = 0
    for seq, start in windows:
        frames = window_frames(seq, start, cfg)
        past, future = frames[: cfg.past], frames[cfg.past:]
        history = history_of(seq, start, cfg)
        pred = model.predict(history)
        touching = np.unique(seq.contact_regions[past[-1]])
        touching = touching[touching >= 0]
        ours = oracle = pred.object_translation[0]
        if len(touching):
            with_contacts += 1
            ours = carried(history.object_translation[-1], history.joints[-1], pred.joints[0], touching)
            oracle = carried(history.object_translation[-1], history.joints[-1], seq.joints[future], touching)
        for name, value in (("constant velocity", cv.predict(history).object_translation[0]),
                            ("model", pred.object_translation[0]), ("carried by the touching joints", ours),
                            ("carried by the true body (oracle)", oracle)):
            errors[name].append(1000 * np.linalg.norm(value - seq.object_translation[future], axis=-1).mean())
    print(f"\n{with_contacts} of {len(windows)} windows touch at the last history frame")
    print("| object translation | trans_mm |\n|---|---|")
    for name, values in errors.items():
        print(f"| {name} | {np.mean(values):.1f} |")


if __name__ == "__main__":
    main()
