"""Read InterAct / InterMimic clips (`<dataset>/<clip>.pt`, one (T, 591) float tensor) into `Sequence`s.

Layout (world z-up, metres, quaternions x y z w): 162:318 the 52 MJCF body
positions (order of the format's `omomo.xml`), 318:321 the object position,
321:325 its orientation, 330 the clip's own contact flag. The object pose maps
the template (`<objects>/<name>/<name>.obj`, else the convex hull of
`sample_points.npy`) to the world as R p + t. 30 fps.
"""

from __future__ import annotations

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


def load_clip_tensor(path: Path, columns: int | tuple[int, ...]) -> np.ndarray:
    """One plain float tensor of (frames, columns) (one of `columns`), loaded without unpickling code."""
    allowed = (columns,) if isinstance(columns, int) else columns
    try:
        data = torch.load(path, weights_only=True, map_location="cpu")
    except Exception as exc:  # torch raises several types for bad or truncated files
        raise ClipFormatError(f"{path}: not a readable tensor file: truncated, not a torch file, or holding more "
                              f"than plain tensors ({type(exc).__name__})") from exc
    if not isinstance(data, torch.Tensor):
        raise ClipFormatError(f"{path}: holds a {type(data).__name__}, expected one tensor")
    data = data.detach().double().numpy()
    if data.ndim != 2 or data.shape[1] not in allowed:
        raise ClipFormatError(f"{path}: tensor of shape {tuple(data.shape)}, expected (frames, "
                              f"{' or '.join(map(str, allowed))})")
    if len(data) < 2:
        raise ClipFormatError(f"{path}: {len(data)} frames, need at least 2")
    if not np.all(np.isfinite(data)):
        raise ClipFormatError(f"{path}: contains NaN or inf (first at frame {int(np.argwhere(~np.isfinite(data))[0][0])})")
    return data


def load_object(objects_dir: Path, name: str) -> tuple[ObjectTemplate, np.ndarray, str]:
    """(centred template, centre subtracted in the object frame, where it came from)."""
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
    """(T,) the clip's own object-contact flag (column 330)."""
    return load_clip_tensor(path, COLUMNS)[:, 330] > 0.5


def read_clip(path: str | Path, objects_dir: str | Path, template: tuple | None = None) -> Sequence:
    """One clip as a Sequence named after the file (`template`: a `load_object` result to reuse)."""
    path = Path(path)
    data = load_clip_tensor(path, COLUMNS)
    t = len(data)
    template, centre, _ = template or load_object(Path(objects_dir), object_name(path))
    bodies = data[:, 162:318].reshape(t, 52, 3)
    rot = quaternion_to_matrix(data[:, 321:325])
    norms = np.linalg.norm(data[:, 321:325], axis=1)
    if np.any(np.abs(norms - 1) > 1e-2):
        raise ClipFormatError(f"{path}: object quaternion is not unit (norm {norms.min():.3f}..{norms.max():.3f})")
    trans = data[:, 318:321] + np.einsum("tij,j->ti", rot, centre)
    return measured_sequence(path, FPS, bodies[:, JOINT_INDEX], rot, trans, template)
