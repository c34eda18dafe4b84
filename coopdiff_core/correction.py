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

from coopdiff_core.body import JOINT, FreeBody, capsule_signed_distance, capsules_near, global_rotations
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
        contacts (N,T,22,S,3) from the human branch or None. Returns the blended (obj_trans, obj_rot6d)."""
        glob = global_rotations(sixd_to_matrix(rot6d))
        rot = sixd_to_matrix(obj_rot6d)
        new_trans, new_rot = obj_trans.copy(), rot.copy()
        for n in range(len(joints)):
            self._correct_one(joints[n], glob[n], new_trans[n], new_rot[n], anchors[n].mean(1), mask[n],
                              points[n], past, None if contacts is None else contacts[n].mean(2))
        w = t / 1000.0
        return w * obj_trans + (1 - w) * new_trans, w * obj_rot6d + (1 - w) * matrix_to_6d(new_rot)

    def _correct_one(self, joints, glob, trans, rot, anchors, mask, points, past, contacts) -> None:
        """Corrects trans (T,3) and rot (T,3,3) in place on the future frames."""
        f = slice(past, None)
        a, b, r = self.body.capsules(joints[f], glob[f])
        inside = self._inside_share(np.einsum("tij,pj->tpi", rot[f], points) + trans[f, None], a, b, r)
        regions = np.nonzero(mask)[0]
        part, gap = None, None
        if len(regions):
            if contacts is None:
                contact_pts = np.einsum("tij,nj->tni", rot[f], anchors[regions]) + trans[f, None]
            else:
                contact_pts = contacts[f][:, regions]
            gaps = np.maximum(capsule_signed_distance(contact_pts, a, b, r), 0.0)  # (Tf, regions)
            near = gaps < self.cfg.attach_gap_m
            counts = near.sum(0)
            wrist = [i for i, j in enumerate(regions) if j in WRISTS and counts[i] > 0]
            best = max(wrist, key=lambda i: counts[i]) if wrist else int(counts.argmax())
            if counts[best] > 0:
                part, frames = regions[best], np.nonzero(near[:, best])[0]
                gap = gaps[frames, best].mean()
        if inside <= self.cfg.skip_pene and (gap is None or gap < self.cfg.skip_gap_m):
            return
        original = trans.copy(), rot.copy()
        if part is not None:
            idx = past + frames
            trans[idx] = self._pulled_on(trans[idx], rot[idx], anchors[part], a[frames], b[frames], r,
                                         self.cfg.margin_m)
        self._push_out(trans[f], rot[f], points, a, b, r)
        trans[:] = original[0] + self.cfg.strength * (trans - original[0])
        posed = np.einsum("tij,pj->tpi", rot[f], points) + trans[f, None]
        if self._inside_share(posed, a, b, r) > inside:  # stuck between parts: keep the estimate
            trans[:], rot[:] = original

    @staticmethod
    def _pulled_on(trans, rot, anchor, a, b, r, margin) -> np.ndarray:
        """Translations (T, 3) that put each frame's anchor point `margin` outside the nearest
        capsule surface. Not on it: an anchor placed exactly there ends a few nanometres inside
        once the state is rounded to float32, and counts as penetration."""
        q = np.einsum("tij,j->ti", rot, anchor) + trans                               # (T, 3)
        depth, normal = InteractionCorrection._penetration(q[:, None], a, b, r)      # (T, 1), (T, 1, 3)
        return trans + np.where(depth < 0, depth + margin, 0.0) * normal[:, 0]       # outside: in to `margin` off it

    def _push_out(self, trans, rot, points, a, b, r) -> None:
        """Translate each frame's object out of the capsules: along the outward normal of
        its deepest point, a few times; if that does not clear it (an object wedged between
        two parts), along the mean outward normal by growing steps until no point is inside,
        at most `max_push_m` beyond the depth. The frames still inside move together, one
        array operation per iteration: per frame the same steps as one at a time."""
        posed = np.matmul(points[None], rot.transpose(0, 2, 1))                     # (T, P, 3)
        inside = np.arange(len(trans))
        for _ in range(self.cfg.iterations):
            depth, normals = self._penetration_near(posed[inside] + trans[inside, None], a[inside], b[inside], r)
            still = depth.max(-1) > 0
            inside, depth, normals = inside[still], depth[still], normals[still]
            if not len(inside):
                return
            p, rows = depth.argmax(-1), np.arange(len(inside))
            trans[inside] += (depth[rows, p] + self.cfg.margin_m)[:, None] * normals[rows, p]
        for t in inside:  # after `iterations` pushes: wedged, or cleared by the last one
            depth, normals = self._penetration_near(posed[t] + trans[t], a[t], b[t], r)
            if depth.max() <= 0:
                continue
            direction = normals[depth > 0].mean(0)
            direction = direction / max(np.linalg.norm(direction), 1e-9)
            step, limit = self.cfg.margin_m + depth.max(), depth.max() + self.cfg.max_push_m
            while self._penetration_near(posed[t] + trans[t] + step * direction, a[t], b[t], r)[0].max() > 0:
                if step * 1.5 > limit:
                    break  # a far push would trade penetration for a worse pose
                step *= 1.5
            trans[t] += step * direction

    @staticmethod
    def _inside_share(points, a, b, r) -> float:
        """Share of the points (T, P, 3) inside the capsules (T, C, 3)."""
        a, b, r = _capsules_that_may_hold(points, a, b, r)
        return float((_capsule_depths(points, a, b, r)[0].max(-1) > 0).mean()) if len(r) else 0.0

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
        depths, s = _capsule_depths(points, a, b, r)                                  # (..., P, C) x 2
        c = depths.argmax(-1)[..., None]                                              # (..., P, 1)
        ab = b - a
        on_axis = (np.take_along_axis(a, c, -2)
                   + np.take_along_axis(s, c, -1) * np.take_along_axis(ab, c, -2))  # (..., P, 3)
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


def _capsule_depths(points, a, b, r):
    """Depth of the points (..., P, 3) inside each capsule (..., C, 3), positive inside, and
    where on each axis the nearest point lies (0..1), both (..., P, C). From dot products, as
    matrix products: no (..., P, C, 3) temporaries (float64 rounding near a surface: ~1e-15 m)."""
    ab = b - a
    ab_ab = np.maximum(np.einsum("...cj,...cj->...c", ab, ab), 1e-12)[..., None, :]   # (..., 1, C)
    p_ab = points @ np.swapaxes(ab, -1, -2)                                           # (..., P, C)
    ap_ab = p_ab - np.einsum("...cj,...cj->...c", a, ab)[..., None, :]
    ap_ap = (np.einsum("...pj,...pj->...p", points, points)[..., None]
             - 2 * points @ np.swapaxes(a, -1, -2) + np.einsum("...cj,...cj->...c", a, a)[..., None, :])
    s = np.clip(ap_ab / ab_ab, 0.0, 1.0)
    squared = np.maximum(ap_ap - 2 * s * ap_ab + s * s * ab_ab, 0.0)
    return r - np.sqrt(squared), s
