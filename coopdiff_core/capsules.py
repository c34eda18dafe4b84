"""Points against the free body's capsules, compiled with numba: signed distances (contacts,
penetration, live scores) and the interaction correction's depths and push-out.

Every prediction labels contacts on 25 frames x 128 object points x 21 capsules, and the
correction pushes each frame's object out of the body a few times. As numpy array operations
that is hundreds of small calls whose fixed cost outweighs the arithmetic; as loops over
points and capsules, compiled, each costs microseconds.

A capsule is the segment a..b with radius r; a point's depth in it is r minus its distance to
the segment (positive inside), and the body is the union of its capsules. Coordinates are
computed in float64 (`_f64`: inputs of other types are copied), relative to each capsule's end,
so they stay exact far from the origin. `tests/test_body.py` checks them against the closest
points found directly.
"""

from __future__ import annotations

import numpy as np
from numba import njit


def _f64(x) -> np.ndarray:
    return np.require(x, np.float64, ["C_CONTIGUOUS", "WRITEABLE"])


@njit(cache=True)
def _offset(x, y, z, a, b, c):
    """The offset from capsule c's axis (a[c] to b[c]) to the point (x, y, z), and its length."""
    abx, aby, abz = b[c, 0] - a[c, 0], b[c, 1] - a[c, 1], b[c, 2] - a[c, 2]
    apx, apy, apz = x - a[c, 0], y - a[c, 1], z - a[c, 2]
    s = (apx * abx + apy * aby + apz * abz) / max(abx * abx + aby * aby + abz * abz, 1e-12)
    s = min(max(s, 0.0), 1.0)
    dx, dy, dz = apx - s * abx, apy - s * aby, apz - s * abz
    return dx, dy, dz, np.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True)
def _deepest_capsule(x, y, z, a, b, r, near):
    """Depth of the point (x, y, z) inside the union of the capsules a, b (C, 3), r (C,) that are
    `near`, and the outward offset from the deepest one's axis to it: (depth, ox, oy, oz, length)."""
    best, ox, oy, oz, best_length = -np.inf, 0.0, 0.0, 0.0, 0.0
    for c in range(a.shape[0]):
        if near[c]:
            dx, dy, dz, length = _offset(x, y, z, a, b, c)
            if r[c] - length > best:  # the first of equal depths, as numpy's argmax
                best, ox, oy, oz, best_length = r[c] - length, dx, dy, dz, length
    return best, ox, oy, oz, best_length


@njit(cache=True)
def _normal(ox, oy, oz, length):
    """The unit outward normal of an offset; straight up for a point on the axis."""
    if length < 1e-9:
        return 0.0, 0.0, 1.0
    return ox / length, oy / length, oz / length


@njit(cache=True)
def _reach(points):
    """The points' (P, 3) mean and their largest distance from it."""
    cx, cy, cz = 0.0, 0.0, 0.0
    for p in range(points.shape[0]):
        cx, cy, cz = cx + points[p, 0], cy + points[p, 1], cz + points[p, 2]
    n = max(points.shape[0], 1)
    cx, cy, cz = cx / n, cy / n, cz / n
    reach = 0.0
    for p in range(points.shape[0]):
        dx, dy, dz = points[p, 0] - cx, points[p, 1] - cy, points[p, 2] - cz
        reach = max(reach, np.sqrt(dx * dx + dy * dy + dz * dz))
    return cx, cy, cz, reach


@njit(cache=True)
def _near(cx, cy, cz, reach, a, b, r, within, near):
    """Which capsules may come closer than `within` to a point within `reach` of (cx, cy, cz):
    the others cannot, because such a point is at least (the centre's distance - reach) from a
    capsule."""
    for c in range(a.shape[0]):
        near[c] = _offset(cx, cy, cz, a, b, c)[3] - r[c] - reach < within


# Points within this of a capsule may be inside it: the 1 um keeps rounding from dropping one.
MAY_HOLD_M = 1e-6


# The entry points are compiled when this module is first imported (cached beside it, or in
# numba's user cache where that is read-only), so no prediction waits for the compiler.
@njit("(f8[:, :, ::1], f8[:, :, ::1], f8[:, :, ::1], f8[::1], f8[:, ::1], f8[:, :, ::1])", cache=True)
def _penetration(points, a, b, r, depth, normal):
    everywhere = np.ones(a.shape[1], np.bool_)
    for m in range(points.shape[0]):
        for p in range(points.shape[1]):
            d, ox, oy, oz, length = _deepest_capsule(points[m, p, 0], points[m, p, 1], points[m, p, 2],
                                                     a[m], b[m], r, everywhere)
            depth[m, p] = d
            normal[m, p, 0], normal[m, p, 1], normal[m, p, 2] = _normal(ox, oy, oz, length)


def _flat(points, a, b):
    """Points (..., P, 3) and capsule ends (..., C, 3) broadcast to one leading shape and
    flattened to (M, P, 3), (M, C, 3): (the leading shape, points, a, b)."""
    lead = np.broadcast_shapes(np.shape(points)[:-2], np.shape(a)[:-2], np.shape(b)[:-2])
    flat = [_f64(np.broadcast_to(x, (*lead, *np.shape(x)[-2:]))).reshape(-1, *np.shape(x)[-2:])
            for x in (points, a, b)]
    return (lead, *flat)


def penetration(points, a, b, r) -> tuple[np.ndarray, np.ndarray]:
    """Depth inside the body (..., P), positive inside, and the outward unit normal (..., P, 3)
    of the deepest capsule, for points (..., P, 3) and capsules (..., C, 3), (..., C, 3), (C,)."""
    lead, pts, a, b = _flat(points, a, b)
    depth, normal = np.empty(pts.shape[:-1]), np.empty(pts.shape)
    if pts.size:
        _penetration(pts, a, b, _f64(r), depth, normal)
    return depth.reshape(*lead, pts.shape[1]), normal.reshape(*lead, *pts.shape[1:])


@njit(cache=True)
def _deepest_boxed(x, y, z, a, b, r, near, lo, hi):
    """`_deepest_capsule`'s depth over the `near` capsules whose box (lo, hi: (C, 3)) holds the point;
    a capsule whose box does not hold it is farther than the box's margin."""
    best = -np.inf
    for c in range(a.shape[0]):
        if (near[c] and lo[c, 0] <= x <= hi[c, 0] and lo[c, 1] <= y <= hi[c, 1] and lo[c, 2] <= z <= hi[c, 2]):
            depth = r[c] - _offset(x, y, z, a, b, c)[3]
            if depth > best:
                best = depth
    return best


@njit("(f8[:, :, ::1], f8[:, :, ::1], f8[:, :, ::1], f8[::1], f8, f8[:, ::1])", cache=True)
def _signed_distance(points, a, b, r, within, out):
    near = np.ones(a.shape[1], np.bool_)
    lo, hi = np.empty((a.shape[1], 3)), np.empty((a.shape[1], 3))
    for m in range(points.shape[0]):
        if within < np.inf:
            cx, cy, cz, reach = _reach(points[m])
            _near(cx, cy, cz, reach, a[m], b[m], r, within, near)
            for c in range(a.shape[1]):  # each capsule's box, grown by `within`: six comparisons per point
                for k in range(3):
                    margin = r[c] + within
                    lo[c, k] = min(a[m, c, k], b[m, c, k]) - margin
                    hi[c, k] = max(a[m, c, k], b[m, c, k]) + margin
            for p in range(points.shape[1]):  # no capsule near: -(-inf), +inf
                out[m, p] = -_deepest_boxed(points[m, p, 0], points[m, p, 1], points[m, p, 2], a[m], b[m], r, near,
                                            lo, hi)
        else:
            for p in range(points.shape[1]):
                out[m, p] = -_deepest_capsule(points[m, p, 0], points[m, p, 1], points[m, p, 2], a[m], b[m], r,
                                              near)[0]


def signed_distance(points, a, b, r, within: float | None = None) -> np.ndarray:
    """Signed distance (..., P) of points (..., P, 3) to the union of capsules (..., C, 3),
    (..., C, 3), (C,): negative inside, metres. With `within`, only distances below it are exact
    and the rest are +inf or at least `within`: each frame tests only the capsules that may come
    that close to its points (those farther from the points' centre than `within` plus their reach
    cannot), and each point only those whose box, grown by `within`, holds it."""
    lead, pts, a, b = _flat(points, a, b)
    out = np.empty(pts.shape[:-1])
    if pts.size:
        _signed_distance(pts, a, b, _f64(r), np.inf if within is None else float(within), out)
    return out.reshape(*lead, pts.shape[1])


@njit("(f8[:, :, :, ::1], f8[:, :, :, ::1], f8[:, :, :, ::1], f8[::1], f8[::1])", cache=True)
def _inside_shares(points, a, b, r, out):
    near = np.empty(a.shape[2], np.bool_)
    for n in range(points.shape[0]):
        inside = 0
        for t in range(points.shape[1]):
            cx, cy, cz, reach = _reach(points[n, t])
            _near(cx, cy, cz, reach, a[n, t], b[n, t], r, MAY_HOLD_M, near)
            for p in range(points.shape[2]):
                if _deepest_capsule(points[n, t, p, 0], points[n, t, p, 1], points[n, t, p, 2],
                                    a[n, t], b[n, t], r, near)[0] > 0:
                    inside += 1
        out[n] = inside / max(points.shape[1] * points.shape[2], 1)


def inside_shares(points, a, b, r) -> np.ndarray:
    """Per sample, the share of its points (N, T, P, 3) inside the capsules (N, T, C, 3)."""
    out = np.empty(len(points))
    _inside_shares(_f64(points), _f64(a), _f64(b), _f64(r), out)
    return out


@njit(cache=True)
def _deepest_point(posed, tx, ty, tz, a, b, r, cx, cy, cz, reach, near):
    """Of the points posed (P, 3), mean (cx, cy, cz) and reach, moved by (tx, ty, tz): the
    largest depth and its normal. Exact when positive: only the capsules near are tested."""
    _near(cx + tx, cy + ty, cz + tz, reach, a, b, r, MAY_HOLD_M, near)
    best, nx, ny, nz = -np.inf, 0.0, 0.0, 0.0
    for p in range(posed.shape[0]):
        d, ox, oy, oz, length = _deepest_capsule(posed[p, 0] + tx, posed[p, 1] + ty, posed[p, 2] + tz,
                                                 a, b, r, near)
        if d > best:
            best = d
            nx, ny, nz = _normal(ox, oy, oz, length)
    return best, nx, ny, nz


@njit("(f8[:, ::1], f8[:, :, ::1], f8[:, :, ::1], f8[:, :, ::1], f8[::1], i8, f8, f8)", cache=True)
def _push_out(trans, posed, a, b, r, iterations, margin, max_push):
    near = np.empty(a.shape[1], np.bool_)
    for f in range(trans.shape[0]):
        cx, cy, cz, reach = _reach(posed[f])  # moving the object keeps its reach
        af, bf = a[f], b[f]
        cleared = False
        for _ in range(iterations):
            d, nx, ny, nz = _deepest_point(posed[f], trans[f, 0], trans[f, 1], trans[f, 2], af, bf, r,
                                           cx, cy, cz, reach, near)
            if d <= 0:
                cleared = True
                break
            trans[f, 0] += (d + margin) * nx
            trans[f, 1] += (d + margin) * ny
            trans[f, 2] += (d + margin) * nz
        if cleared:
            continue
        # after `iterations` pushes: wedged, or cleared by the last one
        tx, ty, tz = trans[f, 0], trans[f, 1], trans[f, 2]
        _near(cx + tx, cy + ty, cz + tz, reach, af, bf, r, MAY_HOLD_M, near)
        deepest, ux, uy, uz = -np.inf, 0.0, 0.0, 0.0
        for p in range(posed.shape[1]):
            d, ox, oy, oz, length = _deepest_capsule(posed[f, p, 0] + tx, posed[f, p, 1] + ty,
                                                     posed[f, p, 2] + tz, af, bf, r, near)
            deepest = max(deepest, d)
            if d > 0:
                nx, ny, nz = _normal(ox, oy, oz, length)
                ux, uy, uz = ux + nx, uy + ny, uz + nz
        if deepest <= 0:
            continue
        norm = max(np.sqrt(ux * ux + uy * uy + uz * uz), 1e-9)
        ux, uy, uz = ux / norm, uy / norm, uz / norm
        step, limit = margin + deepest, deepest + max_push
        while True:
            still = _deepest_point(posed[f], tx + step * ux, ty + step * uy, tz + step * uz, af, bf, r,
                                   cx, cy, cz, reach, near)[0] > 0
            if not (still and step * 1.5 <= limit):  # a far push would trade penetration for a worse pose
                break
            step *= 1.5
        trans[f, 0] += step * ux
        trans[f, 1] += step * uy
        trans[f, 2] += step * uz


def push_out(trans, posed, a, b, r, iterations: int, margin: float, max_push: float) -> np.ndarray:
    """Each frame's object, points `posed` (F, P, 3) before its translation `trans` (F, 3),
    translated out of its frame's capsules (F, C, 3), (F, C, 3), (C,): along the outward normal
    of its deepest point, `iterations` times at most; if that does not clear it (an object
    wedged between two parts), along the mean outward normal of the points inside, by steps
    growing 1.5x until no point is inside, at most `max_push` beyond the depth. Ends `margin`
    outside. Returns the new translations."""
    out = _f64(trans).copy()
    _push_out(out, _f64(posed), _f64(a), _f64(b), _f64(r), iterations, margin, max_push)
    return out
