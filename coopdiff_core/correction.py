"""Interaction correction during sampling (InterDiff's step), physics-based.

At the sampler's steps t <= 500, at least 50 training steps apart, and always
at its last step, the x0 estimate of the object is corrected and blended in as
    x <- (t / 1000) x + (1 - t / 1000) x_corrected,
t counted as 0 at the last step, whose estimate is the output (t = 0 for the
teacher's samplers; t = 999 for a distilled student of one step).
The correction, per sample, in the window's canonical frame:
  1. the contacted part: of the regions touched in the history (mask M), the
     one in contact on the most future frames, the wrists preferred; none:
     absolute motion. A region is in contact where its predicted contact
     point (the human branch's C_i, or the object estimate's R c_i + L for
     variants without contacts) is near the predicted body surface;
  2. attach: on the future frames where that region is in contact, the
     object is translated so its anchor point lies on the nearest body
     surface (pull). Following the predicted part first, and holding the
     relative rotation too, were tried and measured worse (research/experiments.md);
  3. push out: each future frame's object is translated out of the body
     surface along the outward normal at its deepest point, a few times.
Only `strength` of the move (pull and push together) is applied: a small move
in a direction unrelated to the true error costs little accuracy, a full one
more (research/results.md has the sweep). Samples whose penetration and contact
gap are already small are left alone, and so is a sample the correction would
leave deeper inside the body.
The human and the past are never changed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coopdiff_core.body import JOINT, FreeBody, global_rotations
from coopdiff_core.capsules import inside_shares, penetration, push_out, signed_distance
from coopdiff_core.geometry import matrix_to_6d, sixd_to_matrix

WRISTS = (JOINT["left_wrist"], JOINT["right_wrist"])


# The correction's schedule and geometry: InterDiff's schedule, and tolerances of the body model's scale.
START_STEP = 500        # first diffusion step that is corrected
EVERY = 50              # at least this many training steps between corrections
ATTACH_GAP_M = 0.05     # an anchor this close to the body counts as still in contact
SKIP_GAP_M = 0.01       # a sample with no object point inside and at most this mean anchor gap is left alone
MARGIN_M = 0.0002       # pushed-out objects and pulled-on anchors end this far outside the surface
PUSH_ITERATIONS = 10
MAX_PUSH_M = 0.05       # a wedged object is pushed at most this much beyond its depth


@dataclass(frozen=True)
class CorrectionConfig:
    """The interaction correction, switched on.

    Args:
        strength: the share of the computed move that is applied (chosen on validation: a full move in a
            direction unrelated to the true error costs accuracy).
    """

    strength: float = 0.3


def correction_steps(visited: list[int]) -> set[int]:
    """Which of the sampler's steps (in visiting order, high to low) are corrected.

    Args:
        visited: the diffusion steps the sampler visits, in order.

    Returns:
        The steps at or below START_STEP, each at least EVERY below the last one chosen, and the
        last step visited, whose estimate is the sampler's output.
    """
    chosen, last = set(), None
    for t in visited:
        if t <= START_STEP and (last is None or last - t >= EVERY or t == 0):
            chosen.add(t)
            last = t
    return chosen | set(visited[-1:])


class InteractionCorrection:
    """Callable on absolute canonical states, split into their parts by the model.

    Args:
        cfg: the correction's settings.
        body: the body whose capsule surface objects are pulled onto and pushed out of; None: FreeBody.
    """

    def __init__(self, cfg: CorrectionConfig = CorrectionConfig(), body: FreeBody | None = None):
        self.cfg = cfg
        self.body = body or FreeBody()

    def __call__(self, joints, rot6d, obj_trans, obj_rot6d, anchors, mask, points, past: int, t: int,
                 contacts=None):
        """Correct the object of N samples (numpy arrays, the window's canonical frame, metres).
        All samples and frames at once: per sample the same steps as one at a time.

        Args:
            joints: (N, T, 22, 3) body joint positions, T = past + future frames.
            rot6d: (N, T, 22, 6) local joint rotations with a global root.
            obj_trans: (N, T, 3) object translations.
            obj_rot6d: (N, T, 6) object rotations.
            anchors: (N, 22, S, 3) each region's contact anchors, in the object's frame.
            mask: (N, 22) bool, the regions touched in the history.
            points: (N, P, 3) the object's point sample, in its frame.
            past: the history frames at the start of T; they are not moved.
            t: the diffusion step; the result keeps t / 1000 of the estimate.
            contacts: (N, T, 22, S, 3) the human branch's contact points; None: the anchors carried
                by the object estimate.

        Returns:
            The blended (obj_trans (N, T, 3), obj_rot6d (N, T, 6)).
        """
        f = slice(past, None)
        rot = sixd_to_matrix(obj_rot6d)
        glob = global_rotations(sixd_to_matrix(rot6d[:, f]))                       # the future's only
        a, b, r = self.body.capsules(joints[:, f], glob)                            # (N, Tf, C, 3)
        rot_f, trans = rot[:, f], obj_trans[:, f].copy()
        posed = points[:, None] @ np.swapaxes(rot_f, -1, -2)                        # (N, Tf, P, 3), unmoved
        inside = inside_shares(posed + trans[:, :, None], a, b, r)                 # (N,)
        anchor_points = anchors.mean(2)                                             # (N, 22, 3)
        if contacts is None:
            contact_pts = anchor_points[:, None] @ np.swapaxes(rot_f, -1, -2) + trans[:, :, None]
        else:
            contact_pts = contacts[:, f].mean(3)                                    # (N, Tf, 22, 3)
        gaps = np.maximum(signed_distance(contact_pts, a, b, r), 0.0)              # (N, Tf, 22)
        near = (gaps < ATTACH_GAP_M) & mask[:, None, :]
        counts = near.sum(1)                                                        # (N, 22)
        wrist_counts = counts[:, list(WRISTS)]
        part = np.where(wrist_counts.max(1) > 0, np.asarray(WRISTS)[wrist_counts.argmax(1)],
                        np.where(mask, counts, -1).argmax(1))                       # (N,)
        rows = np.arange(len(trans))
        attached = counts[rows, part] > 0
        part_frames = near[rows, :, part] & attached[:, None]                       # (N, Tf)
        frames_used = np.maximum(part_frames.sum(1), 1)
        gap = np.where(part_frames, gaps[rows, :, part], 0.0).sum(1) / frames_used
        moved = (inside > 0) | (attached & (gap >= SKIP_GAP_M))
        m = np.nonzero(moved)[0]  # the samples corrected; the others are left alone
        if len(m):
            original = trans.copy()
            n_idx, t_idx = np.nonzero(part_frames & moved[:, None])
            trans[n_idx, t_idx] = self._pulled_on(trans[n_idx, t_idx], rot_f[n_idx, t_idx],
                                                  anchor_points[n_idx, part[n_idx]], a[n_idx, t_idx],
                                                  b[n_idx, t_idx], r)
            cfg = self.cfg
            pushed = push_out(trans[m].reshape(-1, 3), posed[m].reshape(-1, *posed.shape[2:]),
                              a[m].reshape(-1, *a.shape[2:]), b[m].reshape(-1, *b.shape[2:]), r,
                              PUSH_ITERATIONS, MARGIN_M, MAX_PUSH_M)
            trans[m] = original[m] + cfg.strength * (pushed.reshape(trans[m].shape) - original[m])
            after = inside_shares(posed[m] + trans[m][:, :, None], a[m], b[m], r)
            stuck = m[after > inside[m]]  # stuck between parts: keep the estimate
            trans[stuck] = original[stuck]
        new_trans = obj_trans.copy()
        new_trans[:, f] = trans
        # the rotation is never corrected: blending re-orthonormalises it only
        w = t / 1000.0
        return w * obj_trans + (1 - w) * new_trans, w * obj_rot6d + (1 - w) * matrix_to_6d(rot)

    def _pulled_on(self, trans, rot, anchor, a, b, r) -> np.ndarray:
        """Translations (T, 3) that put each frame's anchor point (T, 3) `margin` outside the nearest
        capsule surface. Not on it: an anchor placed exactly there ends a few nanometres inside
        once the state is rounded to float32, and counts as penetration."""
        q = np.einsum("tij,tj->ti", rot, anchor) + trans                              # (T, 3)
        depth, normal = penetration(q[:, None], a, b, r)                             # (T, 1), (T, 1, 3)
        margin = MARGIN_M
        return trans + np.where(depth < 0, depth + margin, 0.0) * normal[:, 0]       # outside: in to `margin` off it
