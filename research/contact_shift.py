"""Why the shipped model fails on the BEHAVE sample: where its predicted body ends up, and which body
regions touch the object, against the real validation split.

Per set (K = 1, sample 0, the non-overlapping evaluation windows), the mean offset of the predicted
joints from the true ones at the last future frame (canonical frame: x forward, z up), as recorded;
with the object moved 20 m down (no contact); and the predicted drop from a history frozen at its last
frame. Then the share of frames in which each body region touches the object, per set and in the
training clips.

    .venv/bin/python research/contact_shift.py
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from coopdiff_core.body import JOINT, NUM_JOINTS
from coopdiff_core.contacts import region_labels
from coopdiff_core.data.windows import long_enough
from coopdiff_core.evaluate import evaluation_windows, ground_truth, history_of
from coopdiff_core.io.datasets import load_sequences
from coopdiff_core.predictor import Predictor

REAL = ["out/real/bags/OMOMO", "out/real/bags/BallPlay-M", "out/real/bags/ParaHome"]
SETS = {"behave": (["out/real/behave"], None), "val": (REAL, "val"), "train": (REAL, "train")}
NAMES = {index: name for name, index in JOINT.items()}


def frozen(h):
    last = lambda a: np.repeat(a[-1:], len(a), axis=0)  # noqa: E731
    return replace(h, joints=last(h.joints), local_rotations=last(h.local_rotations),
                   object_rotation=last(h.object_rotation), object_translation=last(h.object_translation))


def main() -> None:
    torch.set_num_threads(1)
    model = Predictor.from_checkpoint(None)
    for name in ("behave", "val"):
        bags, split = SETS[name]
        seqs, _ = long_enough(load_sequences(bags, split, progress=False), model.cfg)
        offsets = {"as recorded": [], "object 20 m away": [], "frozen history (drop)": []}
        for seq, start in evaluation_windows(seqs, model.cfg):
            h = history_of(seq, start, model.cfg)
            truth = ground_truth(seq, start, model.cfg)[0]["joints"][-1]
            far = replace(h, object_translation=h.object_translation + np.array([0.0, 0.0, -20.0]))
            offsets["as recorded"].append(model.predict(h).canonical["joints"][0][-1] - truth)
            offsets["object 20 m away"].append(model.predict(far).canonical["joints"][0][-1] - truth)
            still = model.predict(frozen(h)).canonical["joints"][0]
            offsets["frozen history (drop)"].append(still[-1] - still[0])
        for what, values in offsets.items():
            mean = 1000 * np.mean(values, axis=(0, 1))
            print(f"{name:6s} {what:24s} mean joint offset at the last future frame x {mean[0]:+6.0f} "
                  f"y {mean[1]:+6.0f} z {mean[2]:+6.0f} mm")
    for name, (bags, split) in SETS.items():
        seqs = load_sequences(bags, split, progress=False)
        labels = np.concatenate([region_labels(s.contact_regions, NUM_JOINTS) for s in seqs])
        share = labels.mean(axis=0)
        top = np.argsort(-share)[:6]
        print(f"{name:6s} frames touching, per region: " + ", ".join(f"{NAMES[j]} {100 * share[j]:.1f}%" for j in top)
              + f"; spine1-3 and collars {100 * labels[:, [JOINT[n] for n in ('spine1', 'spine2', 'spine3', 'left_collar', 'right_collar')]].any(1).mean():.1f}%")


if __name__ == "__main__":
    main()
