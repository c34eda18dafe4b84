"""Read body-only BVH motion capture (Biovision hierarchy, `<take>.bvh`) into the 22 SMPL-H body joints.

Written for the Bandai Namco Research Motion datasets (22-joint skeleton,
`joint_Root`, `Hips`, ..., `Toes_R`; 30 fps; centimetres, y up), which have
no object: their clips teach the body's motion (the human branch, the body
prior), not the interaction. Converted clips are `.npz` files
(`coopdiff-convert-bvh`, `load_body_only`).

- Parsing: a small reader of the standard grammar (ROOT / JOINT / End Site
  blocks with OFFSET and CHANNELS, then MOTION, `Frames:`, `Frame Time:` and
  one line of channel values per frame). Every deviation is a
  ClipFormatError naming the file: a missing joint, a frame count that does
  not match the lines, a line of the wrong length, NaN or inf, a frame time
  that is not positive.
- Forward kinematics: a joint's rotation channels are intrinsic Euler angles
  (degrees) applied in the order it lists them, R = R_first @ R_second @
  R_third (scipy's upper-case order string); its position channels take the
  place of its OFFSET (the Bandai files repeat each joint's OFFSET in them:
  adding the two would double every bone, and the bone lengths of every
  frame equal the OFFSET lengths only so). World: p_j = p_parent +
  G_parent @ t_j, G_j = G_parent @ R_j.
- Units: BVH names none. They are told from the rest skeleton's size, the
  OFFSET lengths from an ankle up to the head (about 1.35 m for an adult):
  metres, centimetres or millimetres.
- World: the file's y up, z forward, x to the left (the Biovision convention,
  which the Bandai takes keep: checked on the real files, the walk takes go
  along the toes' direction, the walk-back takes against it, and the `_L`
  joints are on the person's left) turned to REP-103's x forward, y left,
  z up by a rotation (no mirroring); the file's floor (y = 0) stays the floor.
- Body: 21 of the 22 Bandai joints onto the 22 SMPL-H body joints
  (BANDAI_NAMCO; joint_Root only carries the take's origin). The Bandai
  skeleton has two spine joints where SMPL has three, so spine2 is put
  between Spine (spine1) and Chest (spine3), at the rest skeleton's fraction
  (as for the `hoi21` tracker layout). Shape differences stay: Spine and
  Chest sit at 0.38 and 0.60 of the way from the pelvis to the neck (SMPL's
  spine1 and spine3 about 0.16 and 0.76), and Head is the skull's base,
  6.5 cm above Neck, with no head top.
"""

from __future__ import annotations

import math
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from coopdiff_core.body import JOINT, JOINT_NAMES, NUM_JOINTS
from coopdiff_core.data.measured import MAX_COORDINATE_M, ClipFormatError
from coopdiff_core.files import write_atomic
from coopdiff_core.skeletons import SPINE2_BETWEEN

# SMPL-H body joint -> Bandai Namco joint (spine2 has none: it is put between spine1 and spine3)
BANDAI_NAMCO = {
    "pelvis": "Hips", "spine1": "Spine", "spine3": "Chest", "neck": "Neck", "head": "Head",
    **{f"{side}_{part}": f"{name}_{s}" for side, s in (("left", "L"), ("right", "R"))
       for part, name in (("hip", "UpperLeg"), ("knee", "LowerLeg"), ("ankle", "Foot"), ("foot", "Toes"),
                          ("collar", "Shoulder"), ("shoulder", "UpperArm"), ("elbow", "LowerArm"),
                          ("wrist", "Hand"))},
}
# (x, y, z) of the file (y up, z forward, x left) -> REP-103 (x forward, y left, z up): (z, x, y)
BVH_TO_REP103 = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
# file units -> metres, told by the OFFSET lengths from an ankle to the head, which span this in metres
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
RANGE_M = (0.6, 2.6)
CHANNELS = ("xposition", "yposition", "zposition", "xrotation", "yrotation", "zrotation")
NPZ_KEYS = ("joints", "fps", "name", "source")


@dataclass(frozen=True, eq=False)
class BodyClip:
    """A body-only clip: (T, 22, 3) SMPL-H body joint positions, metres, world z up (REP-103),
    at `fps`, named `name` (the take), read from `source`.

    Args:
        name: the take's name.
        fps: frames per second.
        joints: (T, 22, 3) body joint positions, metres, REP-103.
        source: the file it was read from; empty when unknown.
    """
    name: str
    fps: float
    joints: np.ndarray
    source: str = ""

    def __len__(self) -> int:
        return len(self.joints)


@dataclass(frozen=True, eq=False)
class BvhSkeleton:
    """A BVH file as written: joints in file order (parents first), their parents (-1: a root),
    OFFSETs and channel names, and the (T, channels) motion; lengths in the file's units.

    Args:
        names: the joints' names, in file order.
        parents: each joint's parent index; -1 for the root.
        offsets: (J, 3) each joint's OFFSET from its parent, file units and axes.
        channels: each joint's channel names, lower case, as listed (e.g. "zrotation").
        frame_time: seconds per frame.
        motion: (T, sum of the channel counts) the channel values, joints in file order; rotations
            in degrees.
    """
    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray  # (J, 3)
    channels: tuple[tuple[str, ...], ...]
    frame_time: float
    motion: np.ndarray  # (T, sum of the channel counts)


def _number(path: Path, token: str, what: str) -> float:
    try:
        return float(token)
    except ValueError:
        raise ClipFormatError(f"{path}: {what} is {token!r}, not a number") from None


def _parse_hierarchy(path: Path, tokens: list[str]) -> tuple[list[str], list[int], list[list[float]], list[tuple]]:
    names, parents, offsets, channels = [], [], [], []
    stack: list[int] = []  # the open joints; -1 for an End Site
    i = 0

    def take(n: int = 1) -> list[str]:
        nonlocal i
        if i + n > len(tokens):
            raise ClipFormatError(f"{path}: the HIERARCHY ends inside a joint (unbalanced braces?)")
        i += n
        return tokens[i - n:i]

    if take()[0] != "HIERARCHY":
        raise ClipFormatError(f"{path}: not a BVH file (it does not start with HIERARCHY)")
    while i < len(tokens):
        word = take()[0]
        if word in ("ROOT", "JOINT"):
            if (word == "ROOT") != (not stack) or (stack and stack[-1] < 0):
                raise ClipFormatError(f"{path}: {word} {tokens[i] if i < len(tokens) else ''} out of place")
            name, brace = take(2)
            if brace != "{":
                raise ClipFormatError(f"{path}: joint {name}: expected '{{', got {brace!r}")
            if name in names:
                raise ClipFormatError(f"{path}: joint {name} defined twice")
            keyword, *xyz = take(4)
            if keyword != "OFFSET":
                raise ClipFormatError(f"{path}: joint {name}: expected OFFSET, got {keyword!r}")
            keyword, count = take(2)
            if keyword != "CHANNELS":
                raise ClipFormatError(f"{path}: joint {name}: expected CHANNELS, got {keyword!r}")
            if not count.isdigit() or int(count) > len(CHANNELS):
                raise ClipFormatError(f"{path}: joint {name}: channel count {count!r} is not 0..{len(CHANNELS)}")
            listed = tuple(c.lower() for c in take(int(count)))
            if not set(listed) <= set(CHANNELS) or len(set(listed)) != len(listed):
                raise ClipFormatError(f"{path}: joint {name}: channels {' '.join(listed)} are not distinct "
                                      f"[XYZ]position / [XYZ]rotation")
            names.append(name)
            parents.append(stack[-1] if stack else -1)
            offsets.append([_number(path, v, f"joint {name}'s OFFSET") for v in xyz])
            channels.append(listed)
            stack.append(len(names) - 1)
        elif word == "End":
            site, brace, keyword, *xyz = take(6)
            if site != "Site" or brace != "{" or keyword != "OFFSET" or not stack or stack[-1] < 0:
                raise ClipFormatError(f"{path}: malformed End Site block")
            [_number(path, v, "an End Site OFFSET") for v in xyz]
            stack.append(-1)
        elif word == "}":
            if not stack:
                raise ClipFormatError(f"{path}: unbalanced '}}' in the HIERARCHY")
            stack.pop()
            if not stack:
                break
        else:
            raise ClipFormatError(f"{path}: unexpected {word!r} in the HIERARCHY")
    if not names or stack or i != len(tokens):
        raise ClipFormatError(f"{path}: the HIERARCHY is not one ROOT block with balanced braces")
    return names, parents, offsets, channels


def parse_bvh(path: str | Path) -> BvhSkeleton:
    """The hierarchy and motion of a BVH file, as written (file units, file axes).

    Args:
        path: the `.bvh` file.

    Raises:
        ClipFormatError: the file is missing or unreadable, not BVH, or its motion does not match
            its hierarchy (frame count, values per line, NaN or inf, frame time not positive).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise ClipFormatError(f"{path}: cannot read ({exc.strerror or exc})") from exc
    parts = re.split(r"^\s*MOTION\s*$", text, maxsplit=1, flags=re.MULTILINE)
    if not parts[0].lstrip().startswith("HIERARCHY"):
        raise ClipFormatError(f"{path}: not a BVH file (it does not start with HIERARCHY)")
    if len(parts) == 1:
        raise ClipFormatError(f"{path}: no MOTION section")
    head, motion = parts
    names, parents, offsets, channels = _parse_hierarchy(path, head.split())
    lines = [line for line in motion.splitlines() if line.strip()]
    frames = re.fullmatch(r"\s*Frames:\s*(\S+)\s*", lines[0]) if lines else None
    frame_time = re.fullmatch(r"\s*Frame\s+Time:\s*(\S+)\s*", lines[1]) if len(lines) > 1 else None
    if not frames or not frames.group(1).isdigit():
        raise ClipFormatError(f"{path}: MOTION does not begin with 'Frames: <count>'")
    if not frame_time:
        raise ClipFormatError(f"{path}: no 'Frame Time: <seconds>' after the frame count")
    count, dt = int(frames.group(1)), _number(path, frame_time.group(1), "the frame time")
    if not (math.isfinite(dt) and dt > 0):
        raise ClipFormatError(f"{path}: frame time {dt:g} s is not positive")
    rows = lines[2:]
    if len(rows) != count:
        raise ClipFormatError(f"{path}: declares {count} frames but holds {len(rows)} frame lines")
    if count == 0:
        raise ClipFormatError(f"{path}: no frames")
    width = sum(map(len, channels))
    try:
        values = np.array(" ".join(rows).split(), dtype=np.float64)
    except ValueError:
        bad = next(k for k, row in enumerate(rows) if not _numbers(row))
        raise ClipFormatError(f"{path}: frame {bad} holds a value that is not a number") from None
    if values.size != count * width:
        bad = next(k for k, row in enumerate(rows) if len(row.split()) != width)
        raise ClipFormatError(f"{path}: frame {bad} has {len(rows[bad].split())} values, the hierarchy's "
                              f"channels are {width}")
    values = values.reshape(count, width)
    if not np.all(np.isfinite(values)):
        raise ClipFormatError(f"{path}: the motion holds NaN or inf (first at frame "
                              f"{int(np.argwhere(~np.isfinite(values))[0][0])})")
    return BvhSkeleton(tuple(names), tuple(parents), np.array(offsets, dtype=np.float64), tuple(channels), dt, values)


def _numbers(row: str) -> bool:
    try:
        [float(v) for v in row.split()]
    except ValueError:
        return False
    return True


def forward_kinematics(skeleton: BvhSkeleton) -> np.ndarray:
    """(T, J, 3) world positions of the joints, in the file's units and axes.

    Args:
        skeleton: a parsed file (`parse_bvh`).
    """
    t = len(skeleton.motion)
    positions = np.empty((t, len(skeleton.names), 3))
    rotations = np.empty((t, len(skeleton.names), 3, 3))
    column = 0
    for j, (listed, parent) in enumerate(zip(skeleton.channels, skeleton.parents)):
        values = skeleton.motion[:, column:column + len(listed)]
        column += len(listed)
        local = np.broadcast_to(skeleton.offsets[j], (t, 3)).copy()  # position channels take its place
        order, angles = "", []
        for k, channel in enumerate(listed):
            axis = "xyz".index(channel[0])
            if channel.endswith("position"):
                local[:, axis] = values[:, k]
            else:
                order += channel[0].upper()
                angles.append(values[:, k])
        rotation = (Rotation.from_euler(order, np.stack(angles, axis=1), degrees=True).as_matrix() if order
                    else np.broadcast_to(np.eye(3), (t, 3, 3)))
        if parent < 0:
            positions[:, j], rotations[:, j] = local, rotation
        else:
            positions[:, j] = positions[:, parent] + np.einsum("tij,tj->ti", rotations[:, parent], local)
            rotations[:, j] = rotations[:, parent] @ rotation
    return positions


def unit_scale(path: str | Path, skeleton: BvhSkeleton, joint_map: dict[str, str] = BANDAI_NAMCO) -> float:
    """Metres per file unit, told by the OFFSET lengths from the left ankle up to the head.

    Args:
        path: the file, for the error message.
        skeleton: the parsed file.
        joint_map: SMPL-H body joint -> the file's joint.

    Raises:
        ClipFormatError: the ankle-to-head length is a person's in none of metres, centimetres
            or millimetres.
    """
    index = {n: i for i, n in enumerate(skeleton.names)}
    length = _chain_length(skeleton, index[joint_map["left_ankle"]], index[joint_map["head"]])
    for unit, scale in UNITS.items():
        if RANGE_M[0] <= length * scale <= RANGE_M[1]:
            return scale
    raise ClipFormatError(f"{path}: cannot tell the units: the rest skeleton's ankle-to-head bones add up to "
                          f"{length:g} file units, a person in none of {', '.join(UNITS)}")


def _chain_length(skeleton: BvhSkeleton, a: int, b: int) -> float:
    """The OFFSET lengths along the tree path from joint a to joint b."""
    def up(j):
        path = [j]
        while skeleton.parents[path[-1]] >= 0:
            path.append(skeleton.parents[path[-1]])
        return path
    pa, pb = up(a), up(b)
    common = next(j for j in pa if j in pb)
    joints = pa[:pa.index(common)] + pb[:pb.index(common)]  # each joint's bone to its parent is on the path
    return float(sum(np.linalg.norm(skeleton.offsets[j]) for j in joints))


def body_joints(path: str | Path, skeleton: BvhSkeleton, joint_map: dict[str, str] = BANDAI_NAMCO) -> np.ndarray:
    """(T, 22, 3) SMPL-H body joints, metres, REP-103 (z up), from a parsed file.

    Args:
        path: the file, for error messages.
        skeleton: the parsed file.
        joint_map: SMPL-H body joint -> the file's joint, for all but spine2.

    Raises:
        ClipFormatError: a mapped joint is missing, the units cannot be told, or a position is not
            finite or too far out.
    """
    missing = [joint_map[n] for n in JOINT_NAMES if n in joint_map and joint_map[n] not in skeleton.names]
    if missing:
        raise ClipFormatError(f"{path}: missing joint(s) {', '.join(missing)} of the 22-joint skeleton")
    scale = unit_scale(path, skeleton, joint_map)
    world = forward_kinematics(skeleton) @ (BVH_TO_REP103.T * scale)
    index = {n: i for i, n in enumerate(skeleton.names)}
    body = np.empty((len(world), NUM_JOINTS, 3))
    for name, j in JOINT.items():
        if name != "spine2":
            body[:, j] = world[:, index[joint_map[name]]]
    s1, s3 = body[:, JOINT["spine1"]], body[:, JOINT["spine3"]]
    body[:, JOINT["spine2"]] = s1 + SPINE2_BETWEEN * (s3 - s1)
    if not np.all(np.abs(body) < MAX_COORDINATE_M):
        raise ClipFormatError(f"{path}: joint positions are not finite or beyond {MAX_COORDINATE_M:g} m")
    return body


def frame_rate(frame_time: float) -> float:
    """1 / frame time, snapped to a whole rate within 1e-4 of it (files write 1/30 s as 0.0333333).

    Args:
        frame_time: seconds per frame, positive.
    """
    fps = 1.0 / frame_time
    return float(round(fps)) if abs(fps - round(fps)) < 1e-4 * fps else fps


def read_bvh(path: str | Path) -> BodyClip:
    """A BVH take as a BodyClip: the 22 SMPL-H body joints, metres, REP-103, fps from `Frame Time`.

    Args:
        path: a `.bvh` file with the Bandai Namco 22-joint skeleton (BANDAI_NAMCO).

    Raises:
        ClipFormatError: one line naming the file and the problem.
    """
    path = Path(path)
    skeleton = parse_bvh(path)
    return BodyClip(path.stem, frame_rate(skeleton.frame_time), body_joints(path, skeleton), str(path))


def save_body_only(clip: BodyClip, path: str | Path) -> Path:
    """Write a clip as the body-only training input (`joints` float32 (T, 22, 3), `fps`, `name`,
    `source`), atomically: a reader never sees half a file.

    Args:
        clip: the clip.
        path: the `.npz` file to write (replaced if it exists).

    Returns:
        The path written.
    """
    arrays = {"joints": np.asarray(clip.joints, dtype=np.float32), "fps": np.float64(clip.fps),
              "name": np.str_(clip.name), "source": np.str_(clip.source)}
    return write_atomic(path, lambda tmp: np.savez(tmp, **arrays))


def load_body_only(path: str | Path) -> BodyClip:
    """A body-only clip written by `save_body_only` (`coopdiff-convert-bvh`).

    Args:
        path: the `.npz` file (read without unpickling anything).

    Raises:
        ClipFormatError: one line naming the file and the problem.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in NPZ_KEYS if k not in data.files]
            if missing:
                raise ClipFormatError(f"{path}: not a body-only clip: no {', '.join(missing)}")
            joints, fps, name, source = (data[k] for k in NPZ_KEYS)
    except ClipFormatError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ClipFormatError(f"{path}: not a readable .npz file ({type(exc).__name__}: {exc})") from exc
    if joints.ndim != 3 or joints.shape[1:] != (NUM_JOINTS, 3) or len(joints) == 0:
        raise ClipFormatError(f"{path}: joints has shape {joints.shape}, expected (frames, {NUM_JOINTS}, 3)")
    if not np.issubdtype(joints.dtype, np.floating) or not np.all(np.abs(joints) < MAX_COORDINATE_M):
        raise ClipFormatError(f"{path}: joints are not finite numbers within {MAX_COORDINATE_M:g} m")
    if fps.shape != () or not np.issubdtype(fps.dtype, np.number) or not (np.isfinite(fps) and fps > 0):
        raise ClipFormatError(f"{path}: fps is {fps!r}, expected one positive number")
    for what, value in (("name", name), ("source", source)):
        if value.shape != () or value.dtype.kind != "U":
            raise ClipFormatError(f"{path}: {what} is not a string")
    return BodyClip(str(name), float(fps), joints.astype(np.float64), str(source))
