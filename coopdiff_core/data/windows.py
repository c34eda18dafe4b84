"""Training and test windows: T_p past + T_f future frames, canonicalised.

Each window is expressed in InterDiff's canonical frame (origin at the pelvis
of the window's first frame, yaw-only rotation turning the body's facing to
+x) and carries METHOD.md's contact representation:
  - N = 22 regions (one per body joint), labels M (per frame and per window);
  - a fixed subset c_i of S object points per region, chosen once per window
    among the template vertices that touch region i anywhere in the window
    (the paper samples over the window; `anchor_frames="past"` restricts the
    choice to the history, as a live predictor must), tracked over all frames
    as C_t = R_t c_i + L_t.
Train windows overlap (stride 1 by default); test windows do not.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import torch
from torch.utils.data import Dataset

from coopdiff_core.body import JOINT, NUM_JOINTS
from coopdiff_core.geometry import canonical_frame, matrix_to_6d
from coopdiff_core.sequence import Sequence


@dataclass(frozen=True)
class WindowConfig:
    past: int = 10                  # T_p
    future: int = 25                # T_f
    fps: float = 30.0
    points_per_region: int = 1      # S, size of each fixed contact subset c_i
    object_points: int = 128        # template points fed to the shape encoder and metrics
    train_stride: int = 1
    anchor_frames: str = "window"   # "window" (paper) or "past"

    @property
    def length(self) -> int:
        return self.past + self.future


class WindowError(ValueError):
    """A sequence cannot give windows under this config; the message says why."""


def is_test_sequence(name: str, synthetic_test_seeds=(1,)) -> bool:
    """BEHAVE: recorded on Date03 (InterDiff's split). Synthetic: generated from a test seed."""
    if name.startswith("synth_s"):
        seed = name[len("synth_s"):].split("_", 1)[0]
        return seed.isdigit() and int(seed) in synthetic_test_seeds
    return name.startswith("Date03")


def _stable_seed(*parts) -> int:
    return int.from_bytes(hashlib.sha256(repr(parts).encode()).digest()[:8], "little")


def frame_step(seq: Sequence, fps: float) -> int:
    """Frames to skip so the sequence plays at `fps`; refuses rates that do not divide."""
    ratio = seq.fps / fps
    step = int(round(ratio))
    if step < 1 or abs(ratio - step) > 0.02 * ratio:
        raise WindowError(f"sequence '{seq.name}': {seq.fps:.2f} fps is not a whole multiple of {fps} fps")
    return step


def window_starts(seq: Sequence, cfg: WindowConfig, test: bool) -> np.ndarray:
    """First frames (in the sequence's own frame indices) of its windows."""
    step = frame_step(seq, cfg.fps)
    span = (cfg.length - 1) * step + 1
    if len(seq) < span:
        raise WindowError(f"sequence '{seq.name}': {len(seq)} frames, shorter than one window "
                          f"({cfg.length} frames at {cfg.fps} fps)")
    stride = cfg.length * step if test else cfg.train_stride * step
    return np.arange(0, len(seq) - span + 1, stride)


def object_point_sample(seq: Sequence, count: int) -> np.ndarray:
    """A fixed sample of template vertices (same for every window of an object)."""
    rng = np.random.default_rng(_stable_seed(seq.template.name, len(seq.template.vertices)))
    verts = seq.template.vertices
    idx = rng.choice(len(verts), size=count, replace=len(verts) < count)
    return verts[idx]


def make_window(seq: Sequence, start: int, cfg: WindowConfig) -> dict[str, np.ndarray]:
    """One canonicalised window as float32 arrays (see module docstring)."""
    step = frame_step(seq, cfg.fps)
    frames = start + step * np.arange(cfg.length)
    joints0 = seq.joints[frames[0]]
    rot, origin = canonical_frame(joints0[JOINT["pelvis"]], joints0[JOINT["left_hip"]], joints0[JOINT["right_hip"]])

    joints = (seq.joints[frames] - origin) @ rot.T
    local = seq.local_rotations[frames].copy()
    local[:, 0] = rot @ local[:, 0]
    obj_rot = rot @ seq.object_rotation[frames]
    obj_trans = (seq.object_translation[frames] - origin) @ rot.T

    regions = seq.contact_regions[frames]                       # (T, V)
    labels = np.zeros((cfg.length, NUM_JOINTS), dtype=bool)
    rows, cols = np.nonzero(regions >= 0)
    labels[rows, regions[rows, cols]] = True
    anchor_rows = slice(0, cfg.past) if cfg.anchor_frames == "past" else slice(None)
    anchor_regions = regions[anchor_rows]
    rng = np.random.default_rng(_stable_seed(seq.name, int(start)))
    s = cfg.points_per_region
    anchors = np.zeros((NUM_JOINTS, s, 3))
    mask = np.zeros(NUM_JOINTS, dtype=bool)
    for j in range(NUM_JOINTS):
        candidates = np.unique(np.nonzero(anchor_regions == j)[1])
        if len(candidates):
            mask[j] = True
            anchors[j] = seq.template.vertices[rng.choice(candidates, size=s, replace=len(candidates) < s)]
    contact_points = np.einsum("tab,jsb->tjsa", obj_rot, anchors) + obj_trans[:, None, None, :]

    f32 = lambda a: np.ascontiguousarray(a, dtype=np.float32)  # noqa: E731
    return {
        "joints": f32(joints),                                  # (T, 22, 3)
        "rot6d": f32(matrix_to_6d(local)),                      # (T, 22, 6), joint 0 global
        "obj_trans": f32(obj_trans),                            # (T, 3)
        "obj_rot6d": f32(matrix_to_6d(obj_rot)),                # (T, 6)
        "contact_points": f32(contact_points),                  # (T, 22, S, 3)
        "contact_anchors": f32(anchors),                        # (22, S, 3) object frame
        "contact_mask": mask,                                   # (22,) M over the window
        "contact_labels": labels,                               # (T, 22) M per frame
        "object_points": f32(object_point_sample(seq, cfg.object_points)),  # (P, 3) object frame
        "canon_rot": f32(rot), "canon_origin": f32(origin),     # world = canon_rot.T @ x + origin
    }


class WindowDataset(Dataset):
    """All windows of the given sequences, as dicts of torch tensors."""

    def __init__(self, sequences: list[Sequence], cfg: WindowConfig = WindowConfig(), test: bool = False):
        if not sequences:
            raise WindowError("no sequences given")
        self.cfg, self.test = cfg, test
        self.sequences = sequences
        self.index = [(i, int(s)) for i, seq in enumerate(sequences) for s in window_starts(seq, cfg, test)]

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        seq_i, start = self.index[i]
        window = make_window(self.sequences[seq_i], start, self.cfg)
        return {k: torch.from_numpy(v) for k, v in window.items()}

    def describe(self, i: int) -> tuple[str, int]:
        """(sequence name, first frame) of window i."""
        seq_i, start = self.index[i]
        return self.sequences[seq_i].name, start
