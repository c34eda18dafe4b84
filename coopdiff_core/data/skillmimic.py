"""Read SkillMimic clips (BallPlay basketball, ParaHome household) into `Sequence`s.

Both are one (T, C) float tensor per clip, world z-up, metres:
  - BallPlay (C = 337, 60 fps): 165:324 the 53 MJCF body positions
    (`mocap_humanoid.xml` order), 324:327 the ball position, 327:330 its
    rotation (exponential map, negated as SkillMimic's own loader does), 336
    contact. Resampled to 30 fps. The ball is a sphere of a size-7 basketball.
  - ParaHome (C = 409, or 415 with a second object; 30 fps): 189:402 the
    ParaHome skeleton's joint positions (61 bodies used, 71 slots), 402:405
    the object position, 405:408 its rotation vector, 408:414 a second object.
    The object's name is the clip folder's second word (`place_kettle` ->
    `kettle`); its mesh is `<objects>/<name>.obj`. Of two objects the one that
    moves more is taken.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from coopdiff_core.body import JOINT_NAMES
from coopdiff_core.data.interact import load_clip_tensor
from coopdiff_core.data.measured import ClipFormatError, measured_sequence
from coopdiff_core.geometry import axis_angle_to_matrix
from coopdiff_core.objects import ObjectTemplate, load_template
from coopdiff_core.sequence import Sequence

FPS = 30.0
BALL_RADIUS_M = 0.119  # FIBA size 7: circumference 0.749-0.780 m
BALLPLAY_COLUMNS, PARAHOME_COLUMNS = 337, (409, 415)

# SMPL-H body joint order -> index among the clip's bodies.
BALLPLAY_JOINTS = {  # mocap_humanoid.xml: Pelvis, L_Hip..L_Toe, R_Hip..R_Toe, Torso, Spine, Spine2, Chest, Neck, Head,
    # L_Thorax, L_Shoulder, L_Elbow, L_Wrist, 15 left fingers, R_Thorax (34), ...
    "pelvis": 0, "left_hip": 1, "right_hip": 5, "spine1": 9, "left_knee": 2, "right_knee": 6, "spine2": 11,
    "left_ankle": 3, "right_ankle": 7, "spine3": 12, "left_foot": 4, "right_foot": 8, "neck": 13, "left_collar": 15,
    "right_collar": 34, "head": 14, "left_shoulder": 16, "right_shoulder": 35, "left_elbow": 17, "right_elbow": 36,
    "left_wrist": 18, "right_wrist": 37,
}
PARAHOME_JOINTS = {  # pHipOrigin, jL5S1, jL4L3, jL1T12, jT9T8, jT1C7, jC1Head, jRightT4Shoulder (7), jRightShoulder,
    # jRightElbow, jRightWrist, 19 right finger joints, jLeftT4Shoulder (30), ..., jRightHip (53), ..., jLeftHip (57), ...
    "pelvis": 0, "left_hip": 57, "right_hip": 53, "spine1": 2, "left_knee": 58, "right_knee": 54, "spine2": 3,
    "left_ankle": 59, "right_ankle": 55, "spine3": 4, "left_foot": 60, "right_foot": 56, "neck": 5, "left_collar": 30,
    "right_collar": 7, "head": 6, "left_shoulder": 31, "right_shoulder": 8, "left_elbow": 32, "right_elbow": 9,
    "left_wrist": 33, "right_wrist": 10,
}


def _indices(table: dict) -> np.ndarray:
    return np.array([table[n] for n in JOINT_NAMES])


def ball_template() -> ObjectTemplate:
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=BALL_RADIUS_M)
    return ObjectTemplate("ball", sphere.vertices, sphere.faces)


def read_clip(path: str | Path, objects_dir: str | Path) -> Sequence:
    """A BallPlay or a ParaHome clip, told by its columns.

    Args:
        path: the clip's `.pt` file, a (T, C) tensor (module docstring).
        objects_dir: the folder of ParaHome object meshes, `<name>.obj` (not read for BallPlay).

    Raises:
        ClipFormatError: the file is unreadable or not of either layout, or the object cannot be told
            or has no mesh.
        ValueError: the object's mesh cannot be read.
    """
    path = Path(path)
    data = load_clip_tensor(path, (BALLPLAY_COLUMNS, *PARAHOME_COLUMNS))
    if data.shape[1] == BALLPLAY_COLUMNS:
        return _ballplay_sequence(path, data)
    return _parahome_sequence(path, data, Path(objects_dir))


def read_ballplay(path: str | Path) -> Sequence:
    """A BallPlay clip, resampled to 30 fps.

    Args:
        path: the clip's `.pt` file, a (T, 337) tensor at 60 fps.

    Raises:
        ClipFormatError: the file is unreadable or not of the layout.
    """
    path = Path(path)
    return _ballplay_sequence(path, load_clip_tensor(path, BALLPLAY_COLUMNS))


def read_parahome(path: str | Path, objects_dir: str | Path) -> Sequence:
    """A ParaHome clip, with the object that moves more of its one or two.

    Args:
        path: the clip's `.pt` file, a (T, 409) or (T, 415) tensor at 30 fps, in a folder
            `<action>_<object>`.
        objects_dir: the folder of object meshes, `<name>.obj`.

    Raises:
        ClipFormatError: the file is unreadable or not of the layout, or the object cannot be told or
            has no mesh.
        ValueError: the object's mesh cannot be read.
    """
    path = Path(path)
    return _parahome_sequence(path, load_clip_tensor(path, PARAHOME_COLUMNS), Path(objects_dir))


def _ballplay_sequence(path: Path, data: np.ndarray) -> Sequence:
    data = data[::2]  # 60 -> 30 fps
    if len(data) < 2:
        raise ClipFormatError(f"{path}: too few frames at 30 fps")
    t = len(data)
    bodies = data[:, 165:324].reshape(t, 53, 3)
    rot = axis_angle_to_matrix(-data[:, 327:330])
    return measured_sequence(path, FPS, bodies[:, _indices(BALLPLAY_JOINTS)], rot, data[:, 324:327],
                             ball_template())


def parahome_object_names(path: Path, objects_dir: Path, count: int) -> list[str]:
    """Names of the clip's `count` objects from its folder (`pour_kettlecup` -> kettle, cup).

    Args:
        path: the clip file, in a folder `<action>_<object>`.
        objects_dir: the folder of object meshes: with two objects, the first name is the mesh
            (`<name>.obj`) the folder's object word starts with, the second the rest.
        count: 1 or 2.

    Raises:
        ClipFormatError: the folder name tells no object, or, for two, no mesh name starts it.
    """
    words = path.parent.name.split("_")
    if len(words) < 2:
        raise ClipFormatError(f"{path}: cannot tell the object: the folder is not <action>_<object>")
    word = words[1]
    if count == 1:
        return [word]
    for mesh in sorted(objects_dir.glob("*.obj")):
        if word.startswith(mesh.stem) and len(word) > len(mesh.stem):
            return [mesh.stem, word[len(mesh.stem):]]
    raise ClipFormatError(f"{path}: two objects, but '{word}' does not start with a mesh name in {objects_dir}")


def _parahome_sequence(path: Path, data: np.ndarray, objects_dir: Path) -> Sequence:
    t = len(data)
    objects = [data[:, 402:408]] + ([data[:, 408:414]] if data.shape[1] == PARAHOME_COLUMNS[1] else [])
    names = parahome_object_names(path, objects_dir, len(objects))
    travel = [np.linalg.norm(np.diff(o[:, :3], axis=0), axis=1).sum() for o in objects]
    moving = int(np.argmax(travel))
    name, pose = names[moving], objects[moving]
    mesh = objects_dir / f"{name}.obj"
    if not mesh.is_file():
        raise ClipFormatError(f"{path}: no mesh for its object '{name}' ({mesh} not found)")
    template, centre = load_template(mesh, name)
    rot = axis_angle_to_matrix(pose[:, 3:6])
    trans = pose[:, :3] + np.einsum("tij,j->ti", rot, centre)
    joints = data[:, 189:402].reshape(t, 71, 3)[:, _indices(PARAHOME_JOINTS)]
    return measured_sequence(path, FPS, joints, rot, trans, template)
