"""Training and test windows: T_p past + T_f future frames, canonicalised.

Each window is expressed in InterDiff's canonical frame (origin at the pelvis
of the window's first frame, yaw-only rotation turning the body's facing to
+x) and carries METHOD.md's contact representation:
  - N = 22 regions (one per body joint), labels M (per frame and per window);
  - a fixed subset c_i of S object points per region, chosen once per window
    among the template vertices that touch region i, tracked over all frames
    as C_t = R_t c_i + L_t. The paper samples c_i over the whole window, which
    needs the future; a live predictor only knows the history, so c_i comes
    from the history frames, in training and at inference alike. Regions
    without history contact have M_i = 0 and c_i = 0 (their C is the object's
    centroid path).
Train windows overlap (stride 1 by default); test windows do not.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import torch
from torch.utils.data import Dataset

from coopdiff_core.body import JOINT, NUM_JOINTS
from coopdiff_core.geometry import CanonicalFrame, matrix_to_6d
from coopdiff_core.objects import ObjectTemplate
from coopdiff_core.sequence import Sequence


@dataclass(frozen=True)
class WindowConfig:
    past: int = 10                  # T_p
    future: int = 25                # T_f
    fps: float = 30.0
    points_per_region: int = 1      # S, size of each fixed contact subset c_i
    object_points: int = 128        # template points fed to the shape encoder and metrics
    train_stride: int = 1

    @property
    def length(self) -> int:
        return self.past + self.future

    @classmethod
    def from_dict(cls, data: dict) -> "WindowConfig":
        """From a checkpoint's metadata; `anchor_frames` (its "window" option was not adopted and is
        removed) is accepted only as "past", the behaviour kept."""
        data = dict(data)
        if data.pop("anchor_frames", "past") != "past":
            raise ValueError("window config sets anchor_frames, an option tried and not adopted and since "
                             "removed (research/experiments.md); only 'past' is supported")
        return cls(**data)


class WindowError(ValueError):
    """A sequence cannot give windows under this config; the message says why."""


def _stable_seed(*parts) -> int:
    return int.from_bytes(hashlib.sha256(repr(parts).encode()).digest()[:8], "little")


def frame_step(seq: Sequence, fps: float) -> int:
    """Frames to skip so the sequence plays at `fps`; refuses rates that do not divide."""
    ratio = seq.fps / fps
    step = int(round(ratio))
    if step < 1 or abs(ratio - step) > 0.02 * ratio:
        raise WindowError(f"sequence '{seq.name}': {seq.fps:.2f} fps is not a whole multiple of {fps} fps")
    return step


def window_span(seq: Sequence, cfg: WindowConfig) -> int:
    """Frames of `seq` (at its own rate) that one window covers."""
    return (cfg.length - 1) * frame_step(seq, cfg.fps) + 1


def window_frames(seq: Sequence, start: int, cfg: WindowConfig) -> np.ndarray:
    """Indices in `seq` of the window at `start`'s `cfg.length` frames, at the config's rate: the history's
    `cfg.past` first, then the future's."""
    return start + frame_step(seq, cfg.fps) * np.arange(cfg.length)


def window_starts(seq: Sequence, cfg: WindowConfig, test: bool) -> np.ndarray:
    """First frames (in the sequence's own frame indices) of its windows."""
    step = frame_step(seq, cfg.fps)
    span = window_span(seq, cfg)
    if len(seq) < span:
        raise WindowError(f"sequence '{seq.name}': {len(seq)} frames, shorter than one window "
                          f"({cfg.length} frames at {cfg.fps} fps)")
    stride = cfg.length * step if test else cfg.train_stride * step
    return np.arange(0, len(seq) - span + 1, stride)


def long_enough(sequences: list[Sequence], cfg: WindowConfig) -> tuple[list[Sequence], list[str]]:
    """(sequences that hold at least one window, names of those that do not)."""
    keep, short = [], []
    for seq in sequences:
        (keep if len(seq) >= window_span(seq, cfg) else short).append(seq)
    return keep, [s.name for s in short]


def object_point_sample(template: ObjectTemplate, count: int) -> np.ndarray:
    """A fixed sample of template vertices (the same for every window of an object)."""
    rng = np.random.default_rng(_stable_seed(template.name, len(template.vertices)))
    verts = template.vertices
    idx = rng.choice(len(verts), size=count, replace=len(verts) < count)
    return verts[idx]


def make_window(seq: Sequence, start: int, cfg: WindowConfig) -> dict[str, np.ndarray]:
    """One canonicalised window of `seq` starting at frame `start`."""
    frames = window_frames(seq, start, cfg)
    return window_arrays(seq.joints[frames], seq.local_rotations[frames], seq.object_rotation[frames],
                         seq.object_translation[frames], seq.contact_regions[frames], seq.template.vertices,
                         object_point_sample(seq.template, cfg.object_points), cfg,
                         seed=_stable_seed(seq.name, int(start)))


def window_arrays(joints, local_rotations, object_rotation, object_translation, contact_regions,
                  template_vertices, object_points, cfg: WindowConfig, seed: int = 0) -> dict[str, np.ndarray]:
    """Canonicalise T frames of world-frame arrays (T = past + future for
    training, T = past for a live history) into the dict the model reads."""
    j0 = joints[0]
    frame = CanonicalFrame.of_pose(j0[JOINT["pelvis"]], j0[JOINT["left_hip"]], j0[JOINT["right_hip"]])
    local = frame.local_in(local_rotations)
    obj_rot = frame.rotations_in(object_rotation)
    obj_trans = frame.points_in(object_translation)

    regions = np.asarray(contact_regions)
    # one pass over the (frames, vertices) regions for the labels and the anchors: meshes have 10,000s
    # of vertices
    frames, vertices = np.nonzero(regions >= 0)
    touched = regions[frames, vertices].astype(np.intp)
    labels = np.zeros((len(regions), NUM_JOINTS), dtype=bool)
    labels[frames, touched] = True
    in_past = frames < cfg.past
    vertices, touched = vertices[in_past], touched[in_past]
    rng = np.random.default_rng(seed)
    s = cfg.points_per_region
    anchors = np.zeros((NUM_JOINTS, s, 3))
    mask = np.zeros(NUM_JOINTS, dtype=bool)
    for j in np.unique(touched):  # ascending, as the draws have always been made
        candidates = np.unique(vertices[touched == j])
        mask[j] = True
        anchors[j] = template_vertices[rng.choice(candidates, size=s, replace=len(candidates) < s)]
    contact_points = anchors[None] @ np.swapaxes(obj_rot, -1, -2)[:, None] + obj_trans[:, None, None, :]

    f32 = lambda a: np.ascontiguousarray(a, dtype=np.float32)  # noqa: E731
    return {
        "joints": f32(frame.points_in(joints)),                 # (T, 22, 3)
        "rot6d": f32(matrix_to_6d(local)),                      # (T, 22, 6), joint 0 global
        "obj_trans": f32(obj_trans),                            # (T, 3)
        "obj_rot6d": f32(matrix_to_6d(obj_rot)),                # (T, 6)
        "contact_points": f32(contact_points),                  # (T, 22, S, 3)
        "contact_anchors": f32(anchors),                        # (22, S, 3) object frame
        "contact_mask": mask,                                   # (22,) M over the window
        "contact_labels": labels,                               # (T, 22) M per frame
        "object_points": f32(object_points),                    # (P, 3) object frame
        "canon_rot": f32(frame.rot), "canon_origin": f32(frame.origin),  # world = x @ canon_rot + origin
    }


class WindowDataset(Dataset):
    """All windows of the given sequences, as dicts of torch tensors."""

    def __init__(self, sequences: list[Sequence], cfg: WindowConfig = WindowConfig(), test: bool = False,
                 groups: list[int] | None = None, group_weights: list[float] | None = None):
        """`groups` (one per sequence) and `group_weights` (one per group): training draws a window
        of group g with probability proportional to its weight, whatever the group's size."""
        if not sequences:
            raise WindowError("no sequences given")
        self.cfg, self.test = cfg, test
        self.sequences = sequences
        self.index = [(i, int(s)) for i, seq in enumerate(sequences) for s in window_starts(seq, cfg, test)]
        self.window_weights = None
        if group_weights is not None:
            per_window = np.array([groups[i] for i, _ in self.index])
            counts = np.bincount(per_window, minlength=len(group_weights))
            if np.any(counts == 0):
                raise WindowError(f"a weighted group has no windows (windows per group: {counts.tolist()})")
            self.window_weights = np.asarray(group_weights, dtype=np.float64)[per_window] / counts[per_window]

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
