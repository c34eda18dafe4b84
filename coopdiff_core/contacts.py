"""Contacts between the body surface and the object surface.

A template vertex is in contact when its signed distance to the body surface
is below the threshold (InterDiff: 0.02 m); it belongs to the region of its
nearest body joint (N = 22 regions). Labels M mark non-empty regions.
"""

from __future__ import annotations

import numpy as np

from coopdiff_core.body import FreeBody

CONTACT_THRESHOLD_M = 0.02
_CHUNK_FRAMES = 64  # bounds memory: frames x vertices x capsules x 3 floats


def extract_contacts(body, joints: np.ndarray, global_rotmats: np.ndarray, object_vertices: np.ndarray,
                     threshold: float = CONTACT_THRESHOLD_M, **pose) -> np.ndarray:
    """(T, V) int8: nearest joint of each vertex closer than `threshold` to the
    body surface, -1 elsewhere. `pose` (local_rotations, pelvis, betas) is
    passed on to body models whose surface needs more than the joints."""
    t = len(joints)
    out = np.full(object_vertices.shape[:2], -1, dtype=np.int8)
    for s in range(0, t, _CHUNK_FRAMES):
        e = min(t, s + _CHUNK_FRAMES)
        arrays, extra = (joints[s:e], global_rotmats[s:e], object_vertices[s:e]), {}
        if pose.get("local_rotations") is not None and getattr(body, "tag", "") == "smplh":
            extra = dict(local_rotmats=pose["local_rotations"][s:e], pelvis=pose["pelvis"][s:e],
                         betas=pose.get("betas"))
        if isinstance(body, FreeBody):
            # float32 is exact enough for a 2 cm test and twice as fast (each prediction labels K x 25 frames)
            arrays, extra = tuple(np.asarray(x, dtype=np.float32) for x in arrays), dict(within=threshold)
        sdf = body.signed_distance(*arrays, **extra)
        frames, verts = np.nonzero(sdf < threshold)
        if len(frames):  # nearest joints only of the touching vertices
            points = object_vertices[s:e][frames, verts]
            d = np.linalg.norm(points[:, None, :] - joints[s:e][frames], axis=-1)
            out[s + frames, verts] = d.argmin(axis=-1)
    return out


def nearest(queries: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Index (..., Q) of the point (..., P, 3) nearest to each query (..., Q, 3) (e.g. the nearest
    joint of every object point), from dot products relative to the points' mean: no
    (..., Q, P, 3) temporary, and exact enough far from the origin too."""
    centre = points.mean(axis=-2, keepdims=True)
    q, p = queries - centre, points - centre
    squared = np.einsum("...pj,...pj->...p", p, p)[..., None, :] - 2 * q @ np.swapaxes(p, -1, -2)
    return squared.argmin(-1)


def sampled_labels(body, joints: np.ndarray, global_rotmats: np.ndarray, object_rotation: np.ndarray,
                   object_translation: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(..., T, 22) float labels M from the object point sample `points` (P, 3, object frame) posed
    on every frame: predictions and ground truth are scored from the same points with this."""
    lead = joints.shape[:-2]
    posed = points @ np.swapaxes(object_rotation, -1, -2) + object_translation[..., None, :]
    n = int(np.prod(lead))
    regions = extract_contacts(body, joints.reshape(n, *joints.shape[-2:]),
                               global_rotmats.reshape(n, *global_rotmats.shape[-3:]), posed.reshape(n, -1, 3))
    return region_labels(regions, joints.shape[-2]).astype(np.float32).reshape(*lead, joints.shape[-2])


def region_labels(contact_regions: np.ndarray, num_regions: int) -> np.ndarray:
    """(T, V) region indices -> (T, N) bool labels M."""
    t = contact_regions.shape[0]
    labels = np.zeros((t, num_regions), dtype=bool)
    rows, cols = np.nonzero(contact_regions >= 0)
    labels[rows, contact_regions[rows, cols]] = True
    return labels
