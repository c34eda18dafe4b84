"""Read the Human-Object Interaction recordings of Wan et al. 2022 (`<recording>.data`) into `Sequence`s.

A `.data` file is a pickled list holding one record of four lists: the 21
skeleton joints (T, 63), a contact flag (T+1,), the object pose (T+1, 7:
translation, quaternion x y z w) and the 12 object keypoints (T, 36); y up,
metres. It is read by an unpickler that builds only lists, tuples, numbers
and strings: a file that names a class or a function is refused, never run.

- Frame rate: 120 fps, although InterDiff's loader config says 30. A step's
  swing lasts about 50 frames of these recordings (0.4 s at 120 fps), and Wan
  et al. take 240 frames for 2 s of motion. Every fourth frame is kept, from
  frame `phase`, which gives the model's 30 fps.
- Object: its 12 keypoints. The template's first 12 vertices are they (in the
  frame the pose maps from: the first frame's keypoints taken back through the
  first pose), the others cover their convex hull; pose row t belongs to
  frame t, the last row to no frame.
- Body: the 21 joints map one to one onto the 22 SMPL-H body joints but
  spine2, which is derived (`coopdiff_core.skeletons`, layout `hoi21`).
- World: turned to REP-103's z up; the recordings give no floor, so it is put
  under the lowest foot joint of the recording.
"""

from __future__ import annotations

import io
import pickle
from dataclasses import replace
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError

from coopdiff_core.data.measured import ClipFormatError, measured_sequence
from coopdiff_core.geometry import quaternion_to_matrix
from coopdiff_core.objects import ObjectTemplate
from coopdiff_core.sequence import Sequence
from coopdiff_core.skeletons import Skeleton

RECORDED_FPS = 120.0
STEP = 4  # 120 fps -> 30 fps
NUM_SKELETON_JOINTS, NUM_KEYPOINTS = 21, 12
Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # (x, y, z) -> (x, -z, y)
FOOT_JOINTS = (19, 20)
SURFACE_SPACING_M = 0.05


class _ListsOnly(pickle.Unpickler):
    """Builds lists, tuples, dicts, numbers and strings; any global (class, function) is refused."""

    def find_class(self, module, name):
        raise pickle.UnpicklingError(f"refers to {module}.{name}; only plain lists and numbers are read")


def object_name(path: Path) -> str:
    """`actor5_table_push_001` -> `table` (actor first)."""
    parts = path.stem.split("_")
    if len(parts) < 3:
        raise ClipFormatError(f"{path}: cannot tell the object: the name is not <actor>_<object>_..._<take>")
    return parts[1]


def load_recording(path: str | Path) -> dict[str, np.ndarray]:
    """{"joints": (T, 21, 3), "contact": (T,), "pose": (T, 7), "keypoints": (T, 12, 3)} as recorded (y up).

    Args:
        path: a `.data` recording.

    Raises:
        ClipFormatError: the file is unreadable, names a class or function, or is not of the layout.
    """
    path = Path(path)
    try:
        data = _ListsOnly(io.BytesIO(path.read_bytes())).load()
    except (OSError, pickle.UnpicklingError, EOFError, ValueError, TypeError, IndexError, MemoryError) as exc:
        raise ClipFormatError(f"{path}: not a readable recording ({type(exc).__name__}: {exc})") from exc
    if not (isinstance(data, list) and len(data) == 1 and isinstance(data[0], (list, tuple)) and len(data[0]) == 4):
        raise ClipFormatError(f"{path}: expected a list of one record of 4 fields (joints, contact, pose, keypoints)")
    try:
        joints, contact, pose, keypoints = (np.asarray(field, dtype=np.float64) for field in data[0])
    except (ValueError, TypeError) as exc:
        raise ClipFormatError(f"{path}: a field is not a rectangular list of numbers ({exc})") from exc
    t = len(joints)
    expected = {"joints": (joints, (t, NUM_SKELETON_JOINTS * 3)), "contact": (contact, (t + 1,)),
                "pose": (pose, (t + 1, 7)), "keypoints": (keypoints, (t, NUM_KEYPOINTS, 3))}
    if keypoints.ndim == 2 and keypoints.shape[1:] == (NUM_KEYPOINTS * 3,):
        keypoints = keypoints.reshape(t, NUM_KEYPOINTS, 3)
        expected["keypoints"] = (keypoints, (t, NUM_KEYPOINTS, 3))
    for what, (values, shape) in expected.items():
        if values.shape != shape:
            raise ClipFormatError(f"{path}: {what} has shape {values.shape}, expected {shape}")
        if not np.all(np.isfinite(values)):
            raise ClipFormatError(f"{path}: {what} contains NaN or inf")
    if t < STEP * 2:
        raise ClipFormatError(f"{path}: {t} frames, need at least {STEP * 2}")
    norms = np.linalg.norm(pose[:, 3:], axis=-1)
    if np.any(np.abs(norms - 1) > 1e-3):
        raise ClipFormatError(f"{path}: object quaternion of norm {norms[np.argmax(np.abs(norms - 1))]:.4f} "
                              f"at frame {int(np.argmax(np.abs(norms - 1)))}")
    return {"joints": joints.reshape(t, NUM_SKELETON_JOINTS, 3), "contact": contact[:t], "pose": pose[:t],
            "keypoints": keypoints}


def keypoint_template(name: str, keypoints: np.ndarray, pose: np.ndarray, path: Path) -> tuple[ObjectTemplate, np.ndarray]:
    """The template (centred: the 12 keypoints as its first vertices, more covering their convex hull)
    from the first frame's keypoints and pose, and the centre taken off it (in the frame the poses
    map from).

    Args:
        name: the template's name (the object's).
        keypoints: (12, 3) the first frame's object keypoints, metres, as recorded (y up).
        pose: (7,) the first frame's object pose: translation, then quaternion x y z w.
        path: the recording, for the error message.

    Returns:
        (template, centre (3,)).

    Raises:
        ClipFormatError: the keypoints span no volume.
    """
    rotation = quaternion_to_matrix(pose[3:])
    zero = (keypoints - pose[:3]) @ rotation  # R^T (p - t), row-wise
    centre = zero.mean(axis=0)
    try:
        faces = ConvexHull(zero).simplices
    except QhullError as exc:
        raise ClipFormatError(f"{path}: the 12 object keypoints span no volume ({exc})") from exc
    mesh = trimesh.Trimesh(zero - centre, faces, process=False)
    trimesh.repair.fix_normals(mesh)
    # contacts are found at template vertices: the hull is subdivided so that they cover its surface
    # (subdivision appends vertices, so the keypoints stay the first 12)
    vertices, faces = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, max_edge=SURFACE_SPACING_M)
    return ObjectTemplate(name, vertices, faces), centre


def read_recording(path: str | Path, phase: int | None = None) -> Sequence:
    """One recording at 30 fps as a Sequence: frames 0, 4, 8, ... named after the file, or with
    `phase` frames phase, phase + 4, ... named `<file>_phase<phase>`.

    Args:
        path: a `<actor>_<object>_..._<take>.data` recording.
        phase: the first recorded frame kept, 0 to 3; None: frame 0, and the name without a phase.

    Raises:
        ValueError: `phase` is not 0 to 3.
        ClipFormatError: the file is unreadable or not of the layout, or its name tells no object.
    """
    path = Path(path)
    name = path.stem if phase is None else f"{path.stem}_phase{phase}"
    phase = phase or 0
    if not 0 <= phase < STEP:
        raise ValueError(f"phase must be 0..{STEP - 1}, got {phase}")
    rec = load_recording(path)
    template, centre = keypoint_template(object_name(path), rec["keypoints"][0], rec["pose"][0], path)
    keep = slice(phase, None, STEP)
    rotation = Y_UP_TO_Z_UP @ quaternion_to_matrix(rec["pose"][keep, 3:])
    translation = (rec["pose"][keep, :3] @ Y_UP_TO_Z_UP.T) + rotation @ centre  # the template is centred
    skeleton = rec["joints"][keep] @ Y_UP_TO_Z_UP.T
    floor = skeleton[:, FOOT_JOINTS, 2].min()
    skeleton[..., 2] -= floor
    translation[:, 2] -= floor
    layout, body = Skeleton("hoi21"), []
    for frame in skeleton:
        body.append(layout.to_body(frame, previous=body[-1] if body else None)[0])
    seq = measured_sequence(path, RECORDED_FPS / STEP, np.array(body), rotation, translation, template)
    return replace(seq, name=name)
