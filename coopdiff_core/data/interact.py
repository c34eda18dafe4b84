"""Read InterAct / InterMimic clips (`<dataset>/<clip>.pt`) into `Sequence`s.

Two forms (world z-up, metres, quaternions x y z w, 30 fps):
- plain: one (T, 591) float tensor. 162:318 the 52 MJCF body positions (order of
  the format's `omomo.xml`), 318:321 the object position, 321:325 its
  orientation, 330 the clip's own contact flag. The object is named by the file
  (`<subject>_<object>_<take>`).
- dict: `{"data": (T, 526 + 65 n), "objects": [n names, the handled one first,
  "<name>_base"], "metadata": ..., "joints": ...}`. Columns 0:526 are the plain
  form's without its object columns (the body positions at 162:318), then one
  65-column block per object: position 0:3, quaternion 3:7, a contact value at 12
  (nonzero while touched). The first (handled) object is read.
The object pose maps the template (`<objects>/<name>/<name>.obj`, else the
convex hull of `sample_points.npy`) to the world as R p + t.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import trimesh

from coopdiff_core.data.measured import ClipFormatError, measured_sequence
from coopdiff_core.geometry import quaternion_to_matrix
from coopdiff_core.objects import ObjectTemplate, load_template
from coopdiff_core.sequence import Sequence

FPS = 30.0
COLUMNS = 591
DICT_BODY_COLUMNS, DICT_OBJECT_COLUMNS = 526, 65  # the dict form: body columns, then one block per object
DICT_KEYS = ("data", "objects")
# The 22 SMPL-H body joints among the 52 MJCF bodies (Pelvis, L_Hip, L_Knee, L_Ankle, L_Toe, R_Hip, ...,
# Torso, Spine, Chest, Neck, Head, L_Thorax, L_Shoulder, L_Elbow, L_Wrist, 15 left fingers, R_Thorax, ...).
BODY_NAMES = ("Pelvis", "L_Hip", "L_Knee", "L_Ankle", "L_Toe", "R_Hip", "R_Knee", "R_Ankle", "R_Toe", "Torso",
              "Spine", "Chest", "Neck", "Head", "L_Thorax", "L_Shoulder", "L_Elbow", "L_Wrist")
_BODY = {n: i for i, n in enumerate(BODY_NAMES)}
_BODY.update({"R_Thorax": 33, "R_Shoulder": 34, "R_Elbow": 35, "R_Wrist": 36})
SMPL_FROM_BODY = ("Pelvis", "L_Hip", "R_Hip", "Torso", "L_Knee", "R_Knee", "Spine", "L_Ankle", "R_Ankle", "Chest",
                  "L_Toe", "R_Toe", "Neck", "L_Thorax", "R_Thorax", "Head", "L_Shoulder", "R_Shoulder", "L_Elbow",
                  "R_Elbow", "L_Wrist", "R_Wrist")
JOINT_INDEX = np.array([_BODY[n] for n in SMPL_FROM_BODY])


def object_name(clip: Path) -> str:
    """`sub2_largetable_000` -> `largetable` (subject first, take number last)."""
    parts = clip.stem.split("_")
    if len(parts) < 3:
        raise ClipFormatError(f"{clip}: cannot tell the object: the name is not <subject>_<object>_<take>")
    return "_".join(parts[1:-1])


def _load_torch_file(path: Path):
    """What a torch file holds, loaded without unpickling code (plain tensors, lists, dicts, strings)."""
    try:
        return torch.load(path, weights_only=True, map_location="cpu")
    except Exception as exc:  # torch raises several types for bad or truncated files
        raise ClipFormatError(f"{path}: not a readable tensor file: truncated, not a torch file, or holding more "
                              f"than plain tensors ({type(exc).__name__})") from exc


def load_clip_tensor(path: Path, columns: int | tuple[int, ...]) -> np.ndarray:
    """One plain float tensor of (frames, columns) (one of `columns`), loaded without unpickling code.

    Args:
        path: a `.pt` file holding one tensor.
        columns: the column count, or the counts, allowed.

    Returns:
        (T, columns) float64, T at least 2, all finite.

    Raises:
        ClipFormatError: the file is unreadable or holds something else.
    """
    data = _load_torch_file(path)
    if not isinstance(data, torch.Tensor):
        raise ClipFormatError(f"{path}: holds a {type(data).__name__}, expected one tensor")
    return _checked_frames(path, data, (columns,) if isinstance(columns, int) else columns)


def _checked_frames(path: Path, data: torch.Tensor, allowed: tuple[int, ...]) -> np.ndarray:
    """(frames, columns) float64 from a tensor whose column count is one of `allowed` and whose values are finite."""
    data = data.detach().double().numpy()
    if data.ndim != 2 or data.shape[1] not in allowed:
        raise ClipFormatError(f"{path}: tensor of shape {tuple(data.shape)}, expected (frames, "
                              f"{' or '.join(map(str, allowed))})")
    if len(data) < 2:
        raise ClipFormatError(f"{path}: {len(data)} frames, need at least 2")
    if not np.all(np.isfinite(data)):
        raise ClipFormatError(f"{path}: contains NaN or inf (first at frame {int(np.argwhere(~np.isfinite(data))[0][0])})")
    return data


@dataclass(frozen=True)
class InterActClip:
    """One clip's frames, in either form, with where its handled object's columns are."""

    frames: np.ndarray   # (T, columns) float64
    object: str          # the handled object's template name
    object_column: int   # its position at object_column + 0:3, its quaternion (x y z w) at + 3:7
    contact_column: int  # nonzero while the object is touched


def load_interact_clip(path: str | Path) -> InterActClip:
    """Read a clip of either InterAct form (module docstring).

    Args:
        path: a `.pt` file: a (T, 591) tensor named `<subject>_<object>_<take>`, or the dict form.

    Raises:
        ClipFormatError: one line naming the file and what is wrong with it.
    """
    path = Path(path)
    data = _load_torch_file(path)
    if isinstance(data, torch.Tensor):
        return InterActClip(_checked_frames(path, data, (COLUMNS,)), object_name(path), 318, 330)
    if not isinstance(data, dict):
        raise ClipFormatError(f"{path}: holds a {type(data).__name__}, expected a tensor or an InterAct dict")
    missing = [k for k in DICT_KEYS if k not in data]
    if missing:
        raise ClipFormatError(f"{path}: an InterAct dict without {' and '.join(repr(k) for k in missing)}")
    objects, frames = data["objects"], data["data"]
    if not isinstance(objects, (list, tuple)) or not objects or not all(isinstance(o, str) and o for o in objects):
        raise ClipFormatError(f"{path}: 'objects' must be a non-empty list of object names, got {objects!r:.80}")
    if not isinstance(frames, torch.Tensor):
        raise ClipFormatError(f"{path}: 'data' holds a {type(frames).__name__}, expected a tensor")
    n = len(objects)
    columns = DICT_BODY_COLUMNS + DICT_OBJECT_COLUMNS * n
    if frames.ndim == 2 and frames.shape[1] != columns:
        found = (frames.shape[1] - DICT_BODY_COLUMNS) / DICT_OBJECT_COLUMNS
        raise ClipFormatError(f"{path}: 'data' has {frames.shape[1]} columns, expected {columns} for the {n} "
                              f"object(s) in 'objects' ({found:g} object blocks of {DICT_OBJECT_COLUMNS})")
    name = objects[0].removesuffix("_base")
    return InterActClip(_checked_frames(path, frames, (columns,)), name, DICT_BODY_COLUMNS, DICT_BODY_COLUMNS + 12)


def load_object(objects_dir: Path, name: str) -> tuple[ObjectTemplate, np.ndarray, str]:
    """(centred template, centre subtracted in the object frame, where it came from).

    Args:
        objects_dir: the object templates, `<objects_dir>/<name>/<name>.obj`, else
            `<objects_dir>/<name>/sample_points.npy` (its convex hull).
        name: the object's name.

    Returns:
        The template, the centre (3,) taken off it (metres, in the file's frame), and a line saying
        which file it came from.

    Raises:
        ClipFormatError: neither file exists, or the points are unreadable or fewer than 4.
        ValueError: the mesh cannot be read.
    """
    folder = objects_dir / name
    mesh = folder / f"{name}.obj"
    if mesh.is_file():
        template, centre = load_template(mesh, name)
        return template, centre, str(mesh)
    points = folder / "sample_points.npy"
    if points.is_file():
        try:
            pts = np.load(points, allow_pickle=False).astype(np.float64)
        except (OSError, ValueError) as exc:
            raise ClipFormatError(f"{points}: unreadable ({exc})") from exc
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 4 or not np.all(np.isfinite(pts)):
            raise ClipFormatError(f"{points}: expected finite (N>=4, 3) points, got {pts.shape}")
        hull = trimesh.convex.convex_hull(pts)
        centre = np.asarray(hull.vertices).mean(axis=0)
        return ObjectTemplate(name, np.asarray(hull.vertices) - centre, hull.faces), centre, \
            f"{points} (no mesh: convex hull of the points)"
    raise ClipFormatError(f"object '{name}': neither {mesh} nor {points}")


def contact_flag(path: Path) -> np.ndarray:
    """(T,) the clip's own object-contact flag (the plain form's column 330, the dict form's contact value).

    Args:
        path: a clip of either form.

    Raises:
        ClipFormatError: as `load_interact_clip`.
    """
    clip = load_interact_clip(path)
    return clip.frames[:, clip.contact_column] > 0.5


def read_clip(path: str | Path, objects_dir: str | Path, template: tuple | None = None,
              clip: InterActClip | None = None) -> Sequence:
    """One clip, of either form, as a Sequence named after the file.

    Args:
        path: the clip file.
        objects_dir: the object templates, `<objects_dir>/<name>/<name>.obj` (or `sample_points.npy`).
        template: a `load_object` result to reuse for the clip's object; None: loaded from `objects_dir`.
        clip: the clip already read by `load_interact_clip`; None: read from `path`.

    Raises:
        ClipFormatError: the clip is unreadable or not of either form, its object quaternion is not
            unit, or its object has no template.
        ValueError: the object's mesh cannot be read.
    """
    path = Path(path)
    clip = clip or load_interact_clip(path)
    data, c = clip.frames, clip.object_column
    t = len(data)
    template, centre, _ = template or load_object(Path(objects_dir), clip.object)
    bodies = data[:, 162:318].reshape(t, 52, 3)
    quaternions = data[:, c + 3:c + 7]
    norms = np.linalg.norm(quaternions, axis=1)
    if np.any(np.abs(norms - 1) > 1e-2):
        raise ClipFormatError(f"{path}: object quaternion is not unit (norm {norms.min():.3f}..{norms.max():.3f})")
    rot = quaternion_to_matrix(quaternions)
    trans = data[:, c:c + 3] + np.einsum("tij,j->ti", rot, centre)
    return measured_sequence(path, FPS, bodies[:, JOINT_INDEX], rot, trans, template)
