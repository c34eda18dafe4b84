"""The proportions skeletons.py derives a tracker's missing body joints with, measured on the
real training clips (mean offsets in the body's frame, metres; fractions along segments):

    .venv/bin/python research/fit_skeleton_proportions.py

prints the OFFSETS and ALONG that coopdiff_core/skeletons.py holds. Needs the converted real
bags of research/real_data.sh under out/real/bags.
"""

from __future__ import annotations

import numpy as np

from coopdiff_core.body import JOINT
from coopdiff_core.skeletons import body_frame
from coopdiff_core.io.datasets import load_sequences

REAL = ["out/real/bags/OMOMO", "out/real/bags/BallPlay-M", "out/real/bags/ParaHome"]


def main() -> None:
    seqs = load_sequences(REAL, "train", progress=False)
    joints = np.concatenate([s.joints[::3] for s in seqs])  # (N, 22, 3)
    j = {n: joints[:, i] for n, i in JOINT.items()}
    hips, shoulders = (j["left_hip"] + j["right_hip"]) / 2, (j["left_shoulder"] + j["right_shoulder"]) / 2
    frames = np.stack([body_frame(a, b, c, d) for a, b, c, d in zip(j["left_hip"], j["right_hip"], hips, shoulders)])

    def local(v):  # world vectors (N, 3) in each frame's body coordinates (left, up, forward)
        return np.einsum("nji,nj->ni", frames, v)

    def mirrored_mean(left, right):  # a left and right offset as one, the right one mirrored in x
        both = np.concatenate([left, right * [-1, 1, 1]])
        return both.mean(0)

    def along(a, b, c):  # fraction of c along a->b and the residual in body coordinates
        ab = b - a
        f = np.einsum("nd,nd->n", c - a, ab) / np.einsum("nd,nd->n", ab, ab)
        f_mean = float(f.mean())
        return f_mean, local(c - a - f_mean * ab).mean(0)

    out = {"pelvis_from_hips": local(j["pelvis"] - hips).mean(0), "neck_from_shoulders": local(j["neck"] - shoulders).mean(0)}
    for s in ("spine1", "spine2", "spine3"):
        out[s] = along(j["pelvis"], j["neck"], j[s])
    collar = [along(j["neck"], j[f"{side}_shoulder"], j[f"{side}_collar"]) for side in ("left", "right")]
    out["collar"] = ((collar[0][0] + collar[1][0]) / 2, (collar[0][1] + collar[1][1] * [-1, 1, 1]) / 2)
    out["head_from_neck"] = local(j["head"] - j["neck"]).mean(0)
    out["foot_from_ankle"] = mirrored_mean(local(j["left_foot"] - j["left_ankle"]), local(j["right_foot"] - j["right_ankle"]))
    print(f"# {len(seqs)} training clips, {len(joints)} frames")
    def vec(v):
        return f"({v[0]:.4f}, {v[1]:.4f}, {v[2]:.4f})"

    print("OFFSETS = {" + ", ".join(f'"{k}": {vec(v)}' for k, v in out.items() if not isinstance(v, tuple)) + "}")
    print("ALONG = {" + ", ".join(f'"{k}": ({v[0]:.4f}, {vec(v[1])})' for k, v in out.items() if isinstance(v, tuple))
          + "}")


if __name__ == "__main__":
    main()
