"""Procedural BEHAVE-like interactions: walk to an object, grasp it, act on it, let go.

Each sequence is drawn from `np.random.default_rng([seed, index])`: a person
starts 1.5-4 m from an object resting on the floor, walks to it on a curve
that ends facing it (slowing to a stop), bends and reaches with one or two hands,
then lifts, carries, pushes, pulls or turns the object, sets it down, lets go
and steps back, walks away or stands. The object moves only while held, and
then rigidly with the hands: its pose is planned in the walker's ground frame
and the arms are solved onto fixed grasp points on its surface (2-link IK), so
the hand capsules of the free body touch it on every frame it moves.

Body conventions are `coopdiff_core.body`'s: SMPL-H local rotations, rest
skeleton in SMPL's frame (x left, y up, z forward), joint 0 maps the body
into the REP-103 world (x forward, y left, z up, floor at z = 0).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import trimesh

from coopdiff_core.body import FREE_CAPSULES, FREE_REST_JOINTS, JOINT, FreeBody
from coopdiff_core.geometry import axis_angle_to_matrix, matrix_to_axis_angle, yaw_rotation
from coopdiff_core.objects import ObjectTemplate
from coopdiff_core.sequence import Sequence, build_sequence

SHAPES = ("box", "chair", "cylinder", "backpack")
ACTIONS = ("lift", "carry", "push", "pull", "turn")
FPS = 30.0

_BODY = FreeBody()
_REST = FREE_REST_JOINTS
_SIDES = ("left", "right")  # hand 0 holds the object's +y (the person's left) side
# Body frame (x left, y up, z forward) -> world for a person facing world +x.
_BODY_TO_WORLD = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
_FEET = [JOINT[n] for n in ("left_ankle", "right_ankle", "left_foot", "right_foot")]
# The lowest foot joint sits one foot-capsule radius above the floor, so the sole touches z = 0.
_FOOT_CLEARANCE = next(c[4] for c in FREE_CAPSULES if c[0] == "left_ankle")
_LEG = np.linalg.norm(_REST[JOINT["left_ankle"]] - _REST[JOINT["left_hip"]])
_ARM_DROP = 1.42  # shoulder rotation (rad) from the T-pose to arms hanging by the sides
# The hand is the wrist's own capsule: its axis midpoint is the palm centre, and
# holding that axis just outside the surface keeps the hand touching, not inside.
_HAND = next(c for c in FREE_CAPSULES if c[0] == c[2] == "left_wrist")
_PALM = 0.5 * (_HAND[1][0] + _HAND[3][0])
_STANDOFF = _HAND[4] + 0.005


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _rx(angle) -> np.ndarray:
    angle = np.asarray(angle, dtype=np.float64)
    return axis_angle_to_matrix(angle[..., None] * np.array([1.0, 0.0, 0.0]))


def _ease(u) -> np.ndarray:
    """Minimum-jerk 0 -> 1 profile: zero velocity and acceleration at both ends."""
    u = np.clip(u, 0.0, 1.0)
    return u ** 3 * (10 - 15 * u + 6 * u ** 2)


def _ramp(u) -> np.ndarray:
    """Raised-cosine 0 -> 1 over u in [0, 1]: speeding up without a jolt."""
    return 0.5 * (1 - np.cos(np.pi * np.clip(u, 0.0, 1.0)))


def _wrap(angle: float) -> float:
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


def _arm_bones(side: str):
    s, e, w = (JOINT[f"{side}_{n}"] for n in ("shoulder", "elbow", "wrist"))
    upper, fore = _REST[e] - _REST[s], _REST[w] - _REST[e]
    # Elbow flexion swings the forearm forward (body +z) in the T-pose.
    flex_axis = _unit(np.cross(upper, [0.0, 0.0, 1.0]))
    return upper, fore, flex_axis


# ---------------------------------------------------------------- body pose

def _gait(speed: np.ndarray):
    """Walk-cycle phase and amplitudes from the signed walking speed (m/s).

    Cadence grows with speed and the step length is speed / cadence, so the
    legs close together as the walker slows to a stop."""
    cadence = 1.4 + 0.45 * np.abs(speed)  # steps per second
    step = np.abs(speed) / cadence
    hip_amp = np.arcsin(np.clip(step / (2 * _LEG), 0.0, 0.6))
    knee_amp = 1.1 * np.clip(step / 0.6, 0.0, 1.0)
    phase = np.cumsum(np.where(speed < 0, -1.0, 1.0) * np.pi * cadence / FPS)  # one stride = two steps
    return phase, hip_amp, knee_amp


def _free_pose(heading, lean, squat, speed):
    """Local rotations (N, 22, 3, 3) for a heading, a forward lean (rad, split
    between pelvis pitch and spine), a squat (hip flexion, rad; knees bend
    twice as much so the ankles stay under the hips), the walk cycle, and arms
    hanging plumb and swinging against the legs. Feet stay flat."""
    n = len(heading)
    phase, hip_amp, knee_amp = _gait(speed)
    swing = hip_amp * np.sin(phase)
    pitch = 0.5 * lean
    rot = np.broadcast_to(np.eye(3), (n, 22, 3, 3)).copy()
    rot[:, 0] = yaw_rotation(heading) @ _BODY_TO_WORLD @ _rx(pitch)
    for name in ("spine1", "spine2", "spine3"):
        rot[:, JOINT[name]] = _rx(lean / 6)
    for side, sign in zip(_SIDES, (1.0, -1.0)):
        # every leg rotation is about body x: thigh forward is negative, shank back is positive
        flex = squat + sign * swing
        knee = 2 * squat + knee_amp * np.maximum(0.0, sign * np.cos(phase))
        rot[:, JOINT[f"{side}_hip"]] = _rx(-(flex + pitch))
        rot[:, JOINT[f"{side}_knee"]] = _rx(knee)
        rot[:, JOINT[f"{side}_ankle"]] = _rx(flex - knee)
        arm_forward = lean - 0.6 * sign * swing
        drop = axis_angle_to_matrix(np.array([0.0, 0.0, -sign * _ARM_DROP]))
        rot[:, JOINT[f"{side}_shoulder"]] = _rx(-arm_forward) @ drop
        rot[:, JOINT[f"{side}_elbow"]] = axis_angle_to_matrix(0.25 * _arm_bones(side)[2])
    return rot


def _stand(rot: np.ndarray, root: np.ndarray):
    """Pelvis positions that put the lowest foot joint at the clearance height,
    and the joints and global rotations of that pose. This gives the pelvis
    its walking bob and lowers it in a squat."""
    flat = np.concatenate([root, np.zeros((len(root), 1))], axis=1)
    joints, glob = _BODY.forward(rot, flat)
    height = _FOOT_CLEARANCE - joints[:, _FEET, 2].min(axis=1)
    flat[:, 2] = height
    joints[..., 2] += height[:, None]
    return flat, joints, glob


def _arm_ik(side, shoulder, collar_rot, wrist, hand_dir, normal, pole):
    """Local shoulder, elbow and wrist rotations (each (N, 3, 3)) that put the
    wrist at `wrist` with the elbow bent towards `pole`, the hand pointing
    along `hand_dir` and the palm facing against the surface `normal`."""
    upper, fore, flex_rest = _arm_bones(side)
    a, b = np.linalg.norm(upper), np.linalg.norm(fore)
    reach = wrist - shoulder
    d = np.clip(np.linalg.norm(reach, axis=-1), abs(a - b) + 1e-6, a + b - 1e-6)
    n = _unit(reach)
    perp = _unit(pole - np.sum(pole * n, axis=-1, keepdims=True) * n)
    cos_a = ((a * a + d * d - b * b) / (2 * a * d))[:, None]
    u1 = cos_a * n + np.sqrt(1 - cos_a ** 2) * perp
    u2 = _unit(d[:, None] * n - a * u1)
    hinge = _unit(np.cross(perp, n))
    # upper arm: rest (bone, flexion axis) onto world (u1, hinge)
    rest_basis = np.stack([_unit(upper), flex_rest, np.cross(_unit(upper), flex_rest)], axis=-1)
    upper_rot = np.stack([u1, hinge, np.cross(u1, hinge)], axis=-1) @ rest_basis.T
    # elbow: the flexion about the rest axis that turns the forearm onto u2
    t = np.einsum("nji,nj->ni", upper_rot, u2)
    f = _unit(fore)
    bend = np.arctan2(np.cross(f, t) @ flex_rest, t @ f)
    elbow = axis_angle_to_matrix(bend[:, None] * flex_rest)
    # hand: rest capsule axis and palm-down normal (body -y) onto hand_dir and -normal
    axis_rest = np.array([1.0 if side == "left" else -1.0, 0.0, 0.0])
    hand_rest = np.stack([axis_rest, [0.0, 1.0, 0.0], np.cross(axis_rest, [0.0, 1.0, 0.0])], axis=-1)
    hand_rot = np.stack([hand_dir, normal, np.cross(hand_dir, normal)], axis=-1) @ hand_rest.T
    fore_rot = upper_rot @ elbow
    return (np.swapaxes(collar_rot, -1, -2) @ upper_rot, elbow, np.swapaxes(fore_rot, -1, -2) @ hand_rot)


def _slerp(r0: np.ndarray, r1: np.ndarray, w: np.ndarray) -> np.ndarray:
    return r0 @ axis_angle_to_matrix(w[:, None] * matrix_to_axis_angle(np.swapaxes(r0, -1, -2) @ r1))


# ------------------------------------------------------------ stance choice

_LEANS = np.linspace(0.0, 1.5, 11)
_SQUATS = np.linspace(0.0, 1.3, 11)
_GAPS = np.linspace(0.15, 0.6, 10)  # pelvis to the object's near side, metres
_HOLD_GAP = 0.2                   # pelvis to the near side of a held object
_COMFORT_REACH = 0.5              # shoulder-to-wrist distance with the arm nearly straight
# Joints kept out of the object's box, with how far their capsules reach beyond
# them (the toes also by the last, slow steps of the approach); legs swing
# _STRIDE_MARGIN further forward when walking with the object.
_PROBES = [JOINT[n] for n in ("left_knee", "right_knee", "left_foot", "right_foot", "spine3", "neck", "head")]
_PROBE_MARGINS = np.array([0.1, 0.1, 0.16, 0.16, 0.15, 0.1, 0.12])
_STRIDE_MARGIN = 0.15
_APPROACH = 0.12       # hands come in to (and leave) a grasp along the surface normal from this far


@lru_cache(maxsize=1)
def _posture_grid():
    """Joints (G, 22, 3) of every (lean, squat) candidate, standing at the origin facing +x."""
    lean, squat = (g.ravel() for g in np.meshgrid(_LEANS, _SQUATS, indexing="ij"))
    rot = _free_pose(np.zeros_like(lean), lean, squat, np.zeros_like(lean))
    _, joints, _ = _stand(rot, np.zeros((len(lean), 2)))
    return lean, squat, joints


def _shoulders(joints: np.ndarray, hands) -> np.ndarray:
    return joints[..., [JOINT[f"{_SIDES[h]}_shoulder"] for h in hands], :]


def _choose_stance(wrists: np.ndarray, hands, box: np.ndarray, walking: bool):
    """(lean, squat, gap) for wrist targets (K, H, 3) given relative to the
    object's near side (x = 0, facing +x) over K key moments: the least bent
    stance that keeps every reach comfortable and head, torso and knees out
    of the space the object takes, box (2, 3) = (low, high) corners, with room
    for strides when `walking` with it."""
    lean, squat, joints = _posture_grid()
    back = np.array([1.0, 0.0, 0.0]) * _GAPS[:, None, None, None]  # the walker stands `gap` behind x = 0
    cost = 0.3 * lean[None] ** 2 + 0.5 * squat[None] ** 2 + 2.0 * (_GAPS[:, None] - 0.35) ** 2
    shoulders = _shoulders(joints, hands)[None, :, None] - back[..., None, :]
    reach = np.linalg.norm(wrists[None, None] - shoulders, axis=-1)  # (gaps, G, K, H)
    cost = cost + 1e3 * np.sum(np.maximum(0.0, reach - _COMFORT_REACH) ** 2, axis=(2, 3))
    cost = cost + 10.0 * np.sum(np.maximum(0.0, 0.25 - reach) ** 2, axis=(2, 3))
    probes = joints[None, :, _PROBES] - back
    margin = (_PROBE_MARGINS + np.array([_STRIDE_MARGIN * walking] * 4 + [0.0] * 3))[:, None]
    inside = np.all((probes > box[0] - margin) & (probes < box[1] + margin), axis=-1)
    cost = cost + 100.0 * inside.sum(axis=-1)
    g, p = np.unravel_index(np.argmin(cost), cost.shape)
    return float(lean[p]), float(squat[p]), float(_GAPS[g])


def _hold_height(wrists: np.ndarray, hands, lateral: float) -> float:
    """Lift height of the object's bottom (m) so that, standing upright with
    the object's near side _HOLD_GAP ahead, the straightest arm reaches just
    the comfortable distance; wrists (H, 3) relative to near side and floor."""
    lean, squat, joints = _posture_grid()
    shoulders = _shoulders(joints[(lean == 0) & (squat == 0)][0], hands)
    heights = np.arange(0.08, 1.2, 0.01)
    at = wrists[None] + np.array([_HOLD_GAP, lateral, 0.0]) + heights[:, None, None] * np.array([0.0, 0.0, 1.0])
    reach = np.linalg.norm(at - shoulders, axis=-1).max(axis=1)
    above = np.maximum(0.0, at[..., 2] - shoulders[:, 2]).max(axis=1)  # hands stay below the shoulders
    return float(heights[np.argmin(np.abs(reach - _COMFORT_REACH) + 10.0 * above)])


# ------------------------------------------------------------------ objects

_LOWEST_GRASP = 0.22  # m above the floor: lower side grips are out of a squatting walker's reach
_SPACING = 0.04  # surface point spacing (m): a few points under every hand at the 2 cm threshold


def _object_mesh(shape: str, rng) -> trimesh.Trimesh:
    """A random-size object of `shape`, resting on z = 0, front towards +x,
    with vertices about _SPACING apart wherever a hand can hold it."""
    if shape == "box":
        parts = [_fine(trimesh.creation.box(extents=rng.uniform(0.25, 0.6, 3)))]
    elif shape == "chair":
        depth, width = rng.uniform(0.4, 0.5, 2)
        seat, back, t = rng.uniform(0.42, 0.5), rng.uniform(0.35, 0.5), 0.04
        parts = [_fine(trimesh.creation.box(extents=(depth, width, t), transform=_shift(0, 0, seat - t / 2))),
                 _fine(trimesh.creation.box(extents=(t, width, back),
                                            transform=_shift(-(depth - t) / 2, 0, seat + back / 2)))]
        parts += [trimesh.creation.box(extents=(t, t, seat - t), transform=_shift(
            sx * (depth - t) / 2, sy * (width - t) / 2, (seat - t) / 2)) for sx in (-1, 1) for sy in (-1, 1)]
    elif shape == "cylinder":
        radius, height = rng.uniform(0.12, 0.25), rng.uniform(0.3, 0.8)
        # revolve the outline (bottom, side, top) resampled at the spacing, so no thin triangles
        outline = np.array([[0.0, 0.0], [radius, 0.0], [radius, height], [0.0, height]])
        steps = [np.linspace(a, b, max(2, int(np.ceil(np.linalg.norm(b - a) / _SPACING)) + 1))[:-1]
                 for a, b in zip(outline[:-1], outline[1:])]
        profile = np.concatenate(steps + [outline[-1:]])
        parts = [trimesh.creation.revolve(profile, sections=int(np.ceil(2 * np.pi * radius / _SPACING)))]
    elif shape == "backpack":
        # a capsule squashed front to back: rounded like a soft bag
        depth, width, height = rng.uniform(0.14, 0.22), rng.uniform(0.28, 0.38), rng.uniform(0.38, 0.5)
        unit = trimesh.creation.capsule(height=height / width - 1.0, radius=0.5, count=[16, 16])
        unit.apply_scale((depth, width, width))
        parts = [_fine(unit)]
    else:
        raise ValueError(f"unknown shape '{shape}', expected one of {SHAPES}")
    mesh = trimesh.util.concatenate(parts)
    mesh.apply_translation((0.0, 0.0, -mesh.bounds[0, 2]))
    return mesh


def _fine(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Split faces until no edge, diagonals included, is longer than 1.5 x _SPACING."""
    vertices, faces = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, max_edge=1.5 * _SPACING)
    return trimesh.Trimesh(vertices, faces)


def _shift(x, y, z) -> np.ndarray:
    return trimesh.transformations.translation_matrix((x, y, z))


def _grip(shape: str, action: str, height: float, rng) -> tuple[str, tuple[int, ...]]:
    """How the object is held (sides, top or front) and with which hands."""
    both = (0, 1)
    one = (int(rng.integers(2)),)
    if shape == "chair":
        return ("front" if action == "push" else "top"), both
    if shape == "backpack" and action in ("lift", "carry", "pull"):
        return "top", one  # by the handle
    if action in ("lift", "carry") or (action == "turn" and shape == "backpack"):
        return "sides", both  # others are turned by their top: hands on wide sides would sweep too far
    if action == "push" and height >= 0.35:
        return "front", both
    return "top", both


def _grasp_sites(mesh: trimesh.Trimesh, shape: str, grip: str, hands, rng):
    """Per hand: (hand, point, outward normal, hand direction) in the mesh
    frame. Points are snapped to mesh vertices so every grasp has surface
    points within the contact threshold."""
    v = mesh.vertices
    x0, top, half_w = v[:, 0].min(), v[:, 2].max(), v[:, 1].max()
    smooth = shape in ("cylinder", "backpack")  # curved: take the surface normal at the vertex
    if grip == "sides":  # both hands at one height, no lower than 25 cm under the top (no bending over it)
        height = rng.uniform(max(0.35 * top, top - 0.25), max(0.6 * top, top - 0.1))
        height = min(max(height, _LOWEST_GRASP), top - 0.05)
    elif grip == "top":
        height = top
    else:  # a chair is pushed by the top of its backrest
        height = rng.uniform(0.85, 0.95) * top if shape == "chair" else rng.uniform(0.65, 0.85) * top
    sites = []
    for hand in hands:
        side = 1.0 if hand == 0 else -1.0
        lateral = 0.0 if len(hands) == 1 else side * min(0.18, 0.6 * half_w)
        if grip == "sides":
            x = x0 + 0.09 if shape == "box" else 0.0  # near the front edge, wrist outside; round: widest part
            point, normal, forward = (x, side * half_w, height), (0, side, 0), (1, 0, 0)
        elif grip == "top":
            x = {"chair": x0 + 0.02, "backpack": 0.0}.get(shape, x0 + 0.1)  # chair: the backrest
            point, normal, forward = (x, lateral, height), (0, 0, 1), (1, 0, 0)
        else:  # front: palms on the near side, fingers up
            point, normal, forward = (x0, lateral, height), (-1, 0, 0), (0, 0, 1)
        k = int(np.argmin(np.linalg.norm(v - np.asarray(point), axis=1)))
        normal = mesh.vertex_normals[k] if smooth else np.asarray(normal, dtype=np.float64)
        forward = _unit(np.asarray(forward, dtype=np.float64) - np.dot(forward, normal) * normal)
        sites.append((hand, v[k].copy(), normal, forward))
    return sites


def _wrist_target(point, normal, forward):
    """Where the wrist goes so the palm lies along `forward` just off the surface."""
    return point + _STANDOFF * normal - _PALM * forward


# ----------------------------------------------------------------- timeline

class _Timeline:
    """Per-frame plan of the walker's ground frame, posture, hand attachment
    and object pose, appended segment by segment. While `held` is set, the
    object keeps a fixed pose in the walker's ground frame (x, y, heading)."""

    def __init__(self, root, heading, obj_rot, obj_pos):
        self.root, self.heading = np.asarray(root, dtype=np.float64), float(heading)
        self.lean = self.squat = 0.0
        self.weight = np.zeros(2)
        self.obj_rot, self.obj_pos = obj_rot, obj_pos
        self.held = None
        self.tracks = {k: [] for k in ("root", "heading", "lean", "squat", "weight", "obj_rot", "obj_pos")}
        self._emit(self.root[None], np.array([self.heading]), np.zeros(1), np.zeros(1), np.zeros((1, 2)))

    def _emit(self, root, heading, lean, squat, weight, obj_rot=None, obj_pos=None, rel_pos=None):
        """Append n frames; the object follows `held` (at `rel_pos`, if given,
        instead of the held position), or the given pose, or stays put."""
        n = len(heading)
        if obj_rot is None and self.held is not None:
            rel_rot, rel = self.held
            rel_pos = np.broadcast_to(rel, (n, 3)) if rel_pos is None else rel_pos
            yaw = yaw_rotation(heading)
            obj_rot = yaw @ rel_rot
            obj_pos = np.concatenate([root, np.zeros((n, 1))], axis=1) + np.einsum("nij,nj->ni", yaw, rel_pos)
            self.held = (rel_rot, rel_pos[-1])
        elif obj_rot is None:
            obj_rot, obj_pos = np.repeat(self.obj_rot[None], n, 0), np.repeat(self.obj_pos[None], n, 0)
        for key, value in zip(self.tracks, (root, heading, lean, squat, weight, obj_rot, obj_pos)):
            self.tracks[key].append(value)
        self.root, self.heading, self.lean, self.squat = root[-1], float(heading[-1]), float(lean[-1]), float(squat[-1])
        self.weight, self.obj_rot, self.obj_pos = weight[-1], obj_rot[-1], obj_pos[-1]

    def _hold_still(self, n):
        return (np.repeat(self.root[None], n, 0), np.full(n, self.heading), np.full(n, self.lean),
                np.full(n, self.squat), np.repeat(self.weight[None], n, 0))

    def grab(self):
        """From now on the object keeps its current pose in the ground frame; returns its position there."""
        yaw = yaw_rotation(self.heading)
        self.held = (yaw.T @ self.obj_rot, yaw.T @ (self.obj_pos - np.append(self.root, 0.0)))
        return self.held[1]

    def let_go(self):
        self.held = None

    def idle(self, seconds):
        self._emit(*self._hold_still(max(1, round(seconds * FPS))))

    def walk(self, goal, speed, via=None, backward=False, ramp=0.6):
        """To `goal` along a straight line, or along a quadratic Bezier curve
        bent towards `via`, facing along the path (or away from it when
        `backward`); speeds up and slows to a stop over `ramp` seconds."""
        start, goal = self.root, np.asarray(goal, dtype=np.float64)
        via = (start + goal) / 2 if via is None else np.asarray(via, dtype=np.float64)

        def curve(p):
            return (1 - p) ** 2 * start + 2 * p * (1 - p) * via + p ** 2 * goal

        samples = np.linspace(0.0, 1.0, 200)[:, None]
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(curve(samples), axis=0), axis=1))])
        n = max(2, round(max(arc[-1] / speed + ramp, 2 * ramp) * FPS))
        t = np.arange(1, n + 1) / FPS
        travelled = np.cumsum(_ramp(t / ramp) * _ramp((n / FPS - t) / ramp))  # speed profile, integrated
        p = np.interp(travelled / travelled[-1] * arc[-1], arc, samples[:, 0])[:, None]
        tangent = 2 * (1 - p) * (via - start) + 2 * p * (goal - via)
        heading = np.unwrap(np.arctan2(tangent[:, 1], tangent[:, 0]) + (np.pi if backward else 0.0))
        heading += 2 * np.pi * np.round((self.heading - heading[0]) / (2 * np.pi))  # carry on from the current heading
        _, _, lean, squat, weight = self._hold_still(n)
        self._emit(curve(p), heading, lean, squat, weight)

    def turn(self, heading, rate=1.5):
        """Turn in place (stepping, see `_gait_speed`) to `heading`."""
        delta = _wrap(heading - self.heading)
        n = round((0.4 + abs(delta) / rate) * FPS)
        root, _, lean, squat, weight = self._hold_still(n)
        self._emit(root, self.heading + delta * _ease(np.arange(1, n + 1) / n), lean, squat, weight)

    def blend(self, seconds, lean, squat, weight, rel_pos=None):
        """Change posture and hand attachment; with `rel_pos`, also move the held
        object to that position in the ground frame, vertical motion leading on
        the way up and trailing on the way down so it never drags on the floor."""
        n = max(1, round(seconds * FPS))
        lin = np.arange(1, n + 1) / n
        u = _ease(lin)
        root, heading, _, _, _ = self._hold_still(n)
        blended = [cur + (new - cur) * u for cur, new in ((self.lean, lean), (self.squat, squat))]
        weight = self.weight + (np.asarray(weight, dtype=np.float64) - self.weight) * u[:, None]
        path = None
        if rel_pos is not None:
            start = self.held[1]
            rising = rel_pos[2] > start[2]
            lead, lag = _ease(lin / 0.7), _ease((lin - 0.3) / 0.7)
            u_z, u_xy = (lead, lag) if rising else (lag, lead)
            path = start + (np.asarray(rel_pos) - start) * np.stack([u_xy, u_xy, u_z], axis=1)
        self._emit(root, heading, *blended, weight, rel_pos=path)

    def rotate_object(self, angle, seconds):
        """Spin the (not ground-frame-held) object about its vertical axis in place."""
        n = round(seconds * FPS)
        spins = yaw_rotation(angle * _ease(np.arange(1, n + 1) / n))
        self._emit(*self._hold_still(n), obj_rot=spins @ self.obj_rot, obj_pos=np.repeat(self.obj_pos[None], n, 0))

    def seconds(self) -> float:
        return sum(len(h) for h in self.tracks["heading"]) / FPS

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.concatenate(v) for k, v in self.tracks.items()}


def _gait_speed(root: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Signed walking speed for the gait: ground speed, negative when moving
    backwards, plus 0.3 m per radian of turning so turns are stepped."""
    vel = np.gradient(root, axis=0) * FPS
    forward = vel[:, 0] * np.cos(heading) + vel[:, 1] * np.sin(heading)
    turning = 0.3 * np.abs(np.gradient(heading)) * FPS
    return np.where(forward < -1e-6, -1.0, 1.0) * (np.linalg.norm(vel, axis=1) + turning)


# ---------------------------------------------------------------- generator

def generate_sequence(seed: int, index: int, name: str | None = None, *,
                      shape: str | None = None, action: str | None = None) -> Sequence:
    """One interaction, fully determined by (seed, index); `shape` and `action`
    override the random choice of object and action."""
    rng = np.random.default_rng([seed, index])
    drawn_shape, drawn_action = SHAPES[rng.integers(len(SHAPES))], ACTIONS[rng.integers(len(ACTIONS))]
    shape, action = shape or drawn_shape, action or drawn_action
    if shape not in SHAPES or action not in ACTIONS:
        raise ValueError(f"shape must be one of {SHAPES} and action one of {ACTIONS}, got '{shape}', '{action}'")
    mesh = _object_mesh(shape, rng)
    centre = mesh.vertices.mean(axis=0)
    template = ObjectTemplate(f"synth_{shape}", mesh.vertices - centre, mesh.faces)
    grip, hands = _grip(shape, action, mesh.bounds[1, 2], rng)
    sites = _grasp_sites(mesh, shape, grip, hands, rng)
    spin = rng.choice([-1.0, 1.0]) * rng.uniform(0.4, 0.9)  # used by "turn" only

    # Plan in the mesh frame shifted so the object's near side is x = 0: the
    # walker ends the approach facing +x, `gap` behind it.
    near = np.array([mesh.bounds[0, 0], 0.0, 0.0])
    wrists = np.stack([_wrist_target(p, n, f) for _, p, n, f in sites]) - near
    keys, box = [wrists], mesh.bounds - near
    if action == "turn":  # the stance must suit the hands, and clear the object, all through the spin
        axis = np.array([centre[0] - near[0], centre[1], 0.0])
        radius = np.linalg.norm((wrists - axis)[:, :2], axis=1).max()
        spin = np.sign(spin) * min(abs(spin), 0.25 / radius)  # the hands travel at most 25 cm
        spins = yaw_rotation(spin * np.linspace(0.0, 1.0, 9))
        keys = [(wrists - axis) @ r.T + axis for r in spins[::4]]
        swept = np.einsum("kij,vj->kvi", spins, mesh.vertices - near - axis) + axis
        box = np.stack([swept.min(axis=(0, 1)), swept.max(axis=(0, 1))])
    lean, squat, gap = _choose_stance(np.stack(keys), hands, box, walking=action in ("push", "pull"))

    facing = rng.uniform(-np.pi, np.pi)
    obj_rot = yaw_rotation(facing)
    origin = np.append(rng.uniform(-1.5, 1.5, 2), 0.0)  # the mesh frame's origin, on the floor
    obj_pos = origin + obj_rot @ centre
    stance = origin[:2] + (near[0] - gap) * _heading_dir(facing)
    approach = facing + np.pi + rng.uniform(-1.0, 1.0)  # start somewhere behind the near side
    far = 2.5 if action == "carry" else 4.0  # carrying takes longest: start nearer to stay near 12 s
    start = obj_pos[:2] + rng.uniform(1.5, far) * _heading_dir(approach)
    # curve in to arrive facing the object, never coming alongside it
    via = stance - 0.4 * np.linalg.norm(stance - start) * _heading_dir(facing)

    tl = _Timeline(start, np.arctan2(*(via - start)[::-1]), obj_rot, obj_pos)
    tl.idle(rng.uniform(0.1, 0.4))
    tl.walk(stance, rng.uniform(0.6, 1.4), via=via, ramp=1.4)  # slow last steps: toes stay off the object
    weight = np.isin([0, 1], hands).astype(np.float64)
    tl.blend(rng.uniform(0.8, 1.3), lean, squat, weight)
    if action in ("lift", "carry"):
        lateral = 0.0 if len(hands) == 2 else (0.12 if hands[0] == 0 else -0.12)  # one hand: hold it at that side
        lift = np.array([_HOLD_GAP - gap, lateral, _hold_height(wrists, hands, lateral)])
        _lift_and_set_down(tl, rng, action == "carry", lift, (lean, squat, weight))
    elif action in ("push", "pull"):
        tl.grab()
        direction = 1.0 if action == "push" else -1.0
        tl.walk(tl.root + direction * rng.uniform(0.6, 1.5) * _heading_dir(tl.heading), rng.uniform(0.3, 0.6),
                backward=action == "pull")
    else:
        tl.rotate_object(spin, rng.uniform(1.5, 2.5))
    tl.let_go()
    tl.blend(rng.uniform(0.6, 1.0), 0.0, 0.0, np.zeros(2))
    _walk_off(tl, rng)

    plan = tl.arrays()
    stamps = rng.uniform(0.0, 0.5) + np.arange(len(plan["heading"])) / FPS
    rot, pelvis = _posed(plan, sites, centre)
    name = name or f"synth_s{seed}_{index:04d}_{shape}_{action}"
    return build_sequence(name, stamps, rot, pelvis, plan["obj_rot"], plan["obj_pos"], template, body=_BODY)


def _lift_and_set_down(tl: _Timeline, rng, carry: bool, lift: np.ndarray, stance) -> None:
    """Lift the grasped object by `lift` (ground frame), hold it, maybe turn
    (lift) or turn and walk (carry) with it, and set it down on the floor."""
    on_floor = tl.grab()
    tl.blend(rng.uniform(0.8, 1.4), 0.0, 0.0, stance[2], rel_pos=on_floor + lift)
    tl.idle(rng.uniform(0.2, 0.8))
    if carry:
        tl.turn(tl.heading + rng.uniform(-1.6, 1.6))
        tl.walk(tl.root + rng.uniform(0.8, 1.8) * _heading_dir(tl.heading), rng.uniform(0.7, 1.1))
    elif rng.random() < 0.5:  # put it down somewhere else
        tl.turn(tl.heading + rng.choice([-1.0, 1.0]) * rng.uniform(0.6, 1.6))
    tl.blend(rng.uniform(0.8, 1.3), *stance, rel_pos=on_floor)


def _walk_off(tl: _Timeline, rng, budget_s: float = 11.0) -> None:
    """Step back, or turn and walk away, or just stand, within about `budget_s` in all."""
    left = budget_s - tl.seconds()
    ending = rng.integers(3)
    if ending == 0 and left > 2.5:
        tl.walk(tl.root - rng.uniform(0.3, 0.6) * _heading_dir(tl.heading), 0.4, backward=True)
    elif ending == 1 and left > 4.5:
        tl.turn(tl.heading + rng.choice([-1.0, 1.0]) * rng.uniform(2.0, 3.0))
        tl.walk(tl.root + rng.uniform(1.0, 2.0) * _heading_dir(tl.heading), rng.uniform(0.8, 1.3))
    tl.idle(rng.uniform(0.3, 0.8))


def _heading_dir(heading: float) -> np.ndarray:
    return np.array([np.cos(heading), np.sin(heading)])


def _posed(plan, sites, centre):
    """Local rotations and pelvis positions for the plan: the free body, then
    each attached arm solved onto its grasp site on the posed object and
    blended in by its weight."""
    heading = plan["heading"]
    rot = _free_pose(heading, plan["lean"], plan["squat"], _gait_speed(plan["root"], heading))
    pelvis, joints, glob = _stand(rot, plan["root"])
    for hand, point, normal, forward in sites:
        side, w = _SIDES[hand], plan["weight"][:, hand]
        on = w > 0
        obj_rot = plan["obj_rot"][on]
        target = np.einsum("nij,j->ni", obj_rot, _wrist_target(point - centre, normal, forward)) + plan["obj_pos"][on]
        # first half of the weight swings the arm to a point off the surface, the second moves it in
        target += _APPROACH * (1 - _ease(2 * w[on] - 1))[:, None] * (obj_rot @ normal)
        out = 1.0 if hand == 0 else -1.0
        pole = np.einsum("nij,j->ni", yaw_rotation(heading[on]), [-0.4, 0.8 * out, -1.0])
        solved = _arm_ik(side, joints[on, JOINT[f"{side}_shoulder"]], glob[on, JOINT[f"{side}_collar"]], target,
                         obj_rot @ forward, obj_rot @ normal, pole)
        for joint, local in zip(("shoulder", "elbow", "wrist"), solved):
            j = JOINT[f"{side}_{joint}"]
            rot[on, j] = _slerp(rot[on, j], local, _ease(2 * w[on]))
    return rot, pelvis


def generate_sequences(count: int, seed: int) -> list[Sequence]:
    """Sequences for indices 0..count-1 of `seed`."""
    return [generate_sequence(seed, i) for i in range(count)]
