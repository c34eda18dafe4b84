"""Interaction correction during sampling (InterDiff's step), physics-based.

At the sampler's steps t <= 500, at least 50 training steps apart and always
at t = 0, the x0 estimate of the object is corrected and blended in as
    x <- (t / 1000) x + (1 - t / 1000) x_corrected.
The correction, per sample, in the window's canonical frame:
  1. the contacted part: of the regions touched in the history (mask M), the
     one in contact on the most future frames, the wrists preferred; none:
     absolute motion. A region is in contact where its predicted contact
     point (the human branch's C_i, or the object estimate's R c_i + L for
     variants without contacts) is near the predicted body surface;
  2. attach: on the future frames where that region is in contact, the
     object is translated so its anchor point lies on the nearest body
     surface (pull). Following the predicted part first, and holding the
     relative rotation too, were tried and measured worse (docs/experiments.md);
  3. push out: each future frame's object is translated out of the body
     surface along the outward normal at its deepest point, a few times.
Only `strength` of the move (pull and push together) is applied: a small move
in a direction unrelated to the true error costs little accuracy, a full one
more (docs/results.md has the sweep). Samples whose penetration and contact
gap are already small are left alone, and so is a sample the correction would
leave deeper inside the body.
The human and the past are never changed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coopdiff_core.body import (JOINT, FreeBody, capsule_depths, capsule_signed_distance, capsules_near,
                                global_rotations)
from coopdiff_core.geometry import matrix_to_6d, sixd_to_matrix

WRISTS = (JOINT["left_wrist"], JOINT["right_wrist"])


@dataclass(frozen=True)
class CorrectionConfig:
    start: int = 500            # first diffusion step that is corrected
    every: int = 50             # at least this many training steps between corrections
    attach_gap_m: float = 0.05  # an anchor this close to the body counts as still in contact
    skip_pene: float = 0.0      # leave a sample alone with at most this share of object points inside...
    skip_gap_m: float = 0.01    # ...and this mean anchor gap on its contact frames
    margin_m: float = 0.0002    # pushed-out objects and pulled-on anchors end this far outside the surface
    iterations: int = 10
    max_push_m: float = 0.05    # a wedged object is pushed at most this much beyond its depth
    strength: float = 0.3       # share of the computed move that is applied (chosen on validation)


def correction_steps(visited: list[int], cfg: CorrectionConfig = CorrectionConfig()) -> set[int]:
    """Which of the sampler's steps (in visiting order, high to low) are corrected."""
    chosen, last = set(), None
    for t in visited:
        if t <= cfg.start and (last is None or last - t >= cfg.every or t == 0):
            chosen.add(t)
            last = t
    return chosen


class InteractionCorrection:
    """Callable on absolute canonical states, split into their parts by the model."""

    def __init__(self, cfg: CorrectionConfig = CorrectionConfig(), body: FreeBody | None = None):
        self.cfg = cfg
        self.body = body or FreeBody()

    def __call__(self, joints, rot6d, obj_trans, obj_rot6d, anchors, mask, points, past: int, t: int,
                 contacts=None):
        """Numpy arrays for N samples: joints (N,T,22,3), rot6d (N,T,22,6) local with a global root,
        obj_trans (N,T,3), obj_rot6d (N,T,6), anchors (N,22,S,3), mask (N,22), points (N,P,3),
        contacts (N,T,22,S,3) from the human branch or None. Returns the blended (obj_trans, obj_rot6d).
        All samples and frames at once: per sample the same steps as one at a time."""
        glob = global_rotations(sixd_to_matrix(rot6d))
        rot = sixd_to_matrix(obj_rot6d)
        f = slice(past, None)
        a, b, r = self.body.capsules(joints[:, f], glob[:, f])                     # (N, Tf, C, 3)
        rot_f, trans = rot[:, f], obj_trans[:, f].copy()
        posed = np.einsum("ntij,npj->ntpi", rot_f, points)                          # (N, Tf, P, 3), unmoved
        inside = self._inside_shares(posed + trans[:, :, None], a, b, r)            # (N,)
        anchor_points = anchors.mean(2)                                             # (N, 22, 3)
        if contacts is None:
            contact_pts = np.einsum("ntij,nrj->ntri", rot_f, anchor_points) + trans[:, :, None]
        else:
            contact_pts = contacts[:, f].mean(3)                                    # (N, Tf, 22, 3)
        gaps = np.maximum(capsule_signed_distance(contact_pts, a, b, r), 0.0)      # (N, Tf, 22)
        near = (gaps < self.cfg.attach_gap_m) & mask[:, None, :]
        counts = near.sum(1)                                                        # (N, 22)
        wrist_counts = counts[:, list(WRISTS)]
        part = np.where(wrist_counts.max(1) > 0, np.asarray(WRISTS)[wrist_counts.argmax(1)],
                        np.where(mask, counts, -1).argmax(1))                       # (N,)
        rows = np.arange(len(trans))
        attached = counts[rows, part] > 0
        part_frames = near[rows, :, part] & attached[:, None]                       # (N, Tf)
        frames_used = np.maximum(part_frames.sum(1), 1)
        gap = np.where(part_frames, gaps[rows, :, part], 0.0).sum(1) / frames_used
        moved = (inside > self.cfg.skip_pene) | (attached & (gap >= self.cfg.skip_gap_m))
        m = np.nonzero(moved)[0]  # the samples corrected; the others are left alone
        if len(m):
            original = trans.copy()
            n_idx, t_idx = np.nonzero(part_frames & moved[:, None])
            trans[n_idx, t_idx] = self._pulled_on(trans[n_idx, t_idx], rot_f[n_idx, t_idx],
                                                  anchor_points[n_idx, part[n_idx]], a[n_idx, t_idx],
                                                  b[n_idx, t_idx], r, self.cfg.margin_m)
            pushed = trans[m].reshape(-1, 3)
            self._push_out(pushed, posed[m].reshape(-1, *posed.shape[2:]), a[m].reshape(-1, *a.shape[2:]),
                           b[m].reshape(-1, *b.shape[2:]), r)
            trans[m] = original[m] + self.cfg.strength * (pushed.reshape(trans[m].shape) - original[m])
            after = self._inside_shares(posed[m] + trans[m][:, :, None], a[m], b[m], r)
            stuck = m[after > inside[m]]  # stuck between parts: keep the estimate
            trans[stuck] = original[stuck]
        new_trans = obj_trans.copy()
        new_trans[:, f] = trans
        # the rotation is never corrected: blending re-orthonormalises it only
        w = t / 1000.0
        return w * obj_trans + (1 - w) * new_trans, w * obj_rot6d + (1 - w) * matrix_to_6d(rot)

    @staticmethod
    def _pulled_on(trans, rot, anchor, a, b, r, margin) -> np.ndarray:
        """Translations (T, 3) that put each frame's anchor point (T, 3) `margin` outside the nearest
        capsule surface. Not on it: an anchor placed exactly there ends a few nanometres inside
        once the state is rounded to float32, and counts as penetration."""
        q = np.einsum("tij,tj->ti", rot, anchor) + trans                              # (T, 3)
        depth, normal = InteractionCorrection._penetration(q[:, None], a, b, r)      # (T, 1), (T, 1, 3)
        return trans + np.where(depth < 0, depth + margin, 0.0) * normal[:, 0]       # outside: in to `margin` off it

    def _push_out(self, trans, posed, a, b, r) -> None:
        """Translate each frame's object, points `posed` (F, P, 3) before its translation `trans`
        (F, 3), out of the capsules: along the outward normal of its deepest point, a few times;
        if that does not clear it (an object wedged between two parts), along the mean outward
        normal by growing steps until no point is inside, at most `max_push_m` beyond the depth.
        The frames still inside move together, one array operation per iteration: per frame
        the same steps as one at a time."""
        inside = np.arange(len(trans))
        for _ in range(self.cfg.iterations):
            depth, normals = self._penetration_near(posed[inside] + trans[inside, None], a[inside], b[inside], r)
            still = depth.max(-1) > 0
            inside, depth, normals = inside[still], depth[still], normals[still]
            if not len(inside):
                return
            p, rows = depth.argmax(-1), np.arange(len(inside))
            trans[inside] += (depth[rows, p] + self.cfg.margin_m)[:, None] * normals[rows, p]
        # after `iterations` pushes: wedged, or cleared by the last one
        depth, normals = self._penetration_near(posed[inside] + trans[inside, None], a[inside], b[inside], r)
        wedged = depth.max(-1) > 0
        inside, depth, normals = inside[wedged], depth[wedged], normals[wedged]
        if not len(inside):
            return
        direction = np.where((depth > 0)[..., None], normals, 0.0).sum(1)
        direction /= np.maximum(np.linalg.norm(direction, axis=-1, keepdims=True), 1e-9)
        deepest = depth.max(-1)
        step, limit = self.cfg.margin_m + deepest, deepest + self.cfg.max_push_m
        growing = np.arange(len(inside))  # the frames whose step may still grow
        while len(growing):
            f = inside[growing]
            moved = posed[f] + (trans[f] + step[growing, None] * direction[growing])[:, None]
            still = self._penetration_near(moved, a[f], b[f], r)[0].max(-1) > 0
            growing = growing[still & (step[growing] * 1.5 <= limit[growing])]  # a far push would trade
            step[growing] *= 1.5                                                 # penetration for a worse pose
        trans[inside] += step[:, None] * direction

    @staticmethod
    def _inside_shares(points, a, b, r) -> np.ndarray:
        """Per sample, the share of its points (N, T, P, 3) inside the capsules (N, T, C, 3)."""
        a, b, r = _capsules_that_may_hold(points, a, b, r)
        if not len(r):
            return np.zeros(len(points))
        return (capsule_depths(points, a, b, r)[0].max(-2) > 0).mean(axis=(1, 2))

    @staticmethod
    def _penetration_near(points, a, b, r) -> tuple[np.ndarray, np.ndarray]:
        """`_penetration` against only the capsules that may hold a point: exact for the points
        inside (positive depth), all that pushing out reads; a point outside may get another
        negative depth, or -inf where no capsule is near."""
        a, b, r = _capsules_that_may_hold(points, a, b, r)
        if not len(r):
            return np.full(points.shape[:-1], -np.inf), np.zeros(points.shape)
        return InteractionCorrection._penetration(points, a, b, r)

    @staticmethod
    def _penetration(points, a, b, r) -> tuple[np.ndarray, np.ndarray]:
        """Depth inside the body (..., P), positive inside, and the outward unit normal
        (..., P, 3) of the deepest capsule, for points (..., P, 3) and capsules (..., C, 3)."""
        depths, s = capsule_depths(points, a, b, r)                                  # (..., C, P) x 2
        deepest = depths.argmax(-2)[..., None, :]                                     # (..., 1, P)
        c = np.swapaxes(deepest, -1, -2)                                              # (..., P, 1)
        ab = b - a
        on_axis = (np.take_along_axis(a, c, -2)
                   + np.swapaxes(np.take_along_axis(s, deepest, -2), -1, -2) * np.take_along_axis(ab, c, -2))
        offset = points - on_axis
        length = np.sqrt(np.einsum("...j,...j->...", offset, offset))
        normal = offset / np.maximum(length, 1e-9)[..., None]
        normal[length < 1e-9] = (0.0, 0.0, 1.0)
        return r[c[..., 0]] - length, normal


def _capsules_that_may_hold(points, a, b, r):
    """The capsules (a, b, r) that some frame's points (..., P, 3) may be inside, for all frames
    alike: testing only those is the full test, at a fraction of the cost when the object is
    near a few body parts. The 1 um tolerance keeps rounding from dropping a capsule."""
    near = capsules_near(points, a, b, r, within=1e-6)
    keep = np.nonzero(near.reshape(-1, near.shape[-1]).any(axis=0))[0]
    return a[..., keep, :], b[..., keep, :], r[keep]
