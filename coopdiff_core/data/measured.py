"""A `Sequence` from measured joint positions (real captures without SMPL-H parameters).

The 22 joint positions are kept as measured; local rotations are fitted to
them (`coopdiff_core.skeleton_fit`); contacts come from the free body's
capsules posed on the measured joints, so the surface follows the subject's
own bone lengths. Readers of real formats map their skeleton onto the 22
SMPL-H body joints and call `measured_sequence`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from coopdiff_core.body import FreeBody, global_rotations
from coopdiff_core.contacts import CONTACT_THRESHOLD_M, extract_contacts
from coopdiff_core.objects import ObjectTemplate
from coopdiff_core.sequence import Sequence
from coopdiff_core.skeleton_fit import fit_rotations

MEASURED_BODY = "measured"  # HumanPose.body_model of measured joints with fitted rotations


class ClipFormatError(ValueError):
    """A clip file is missing, unreadable or not of the expected layout; the message names it."""


def list_clip_files(paths, suffix: str) -> list[Path]:
    """Clip files: each path is a file or a folder searched for `*<suffix>` and `*/*<suffix>`.

    Args:
        paths: files (taken whatever their suffix) and folders.
        suffix: the clip files' ending, e.g. ".pt".

    Returns:
        The files in the order of `paths`, each folder's sorted.

    Raises:
        ClipFormatError: a path that is neither a file nor a folder.
    """
    clips = []
    for p in map(Path, paths):
        if p.is_file():
            clips.append(p)
        elif p.is_dir():
            clips += sorted(set(p.glob(f"*{suffix}")) | set(p.glob(f"*/*{suffix}")))
        else:
            raise ClipFormatError(f"{p}: no such file or folder")
    return clips


# Positions beyond this are not a capture of a person in a room; float32 messages keep 6 cm there.
MAX_COORDINATE_M = 1e4


def measured_sequence(source: str | Path, fps: float, joints: np.ndarray, object_rotation: np.ndarray,
                      object_translation: np.ndarray, template: ObjectTemplate, frame_id: str = "world") -> Sequence:
    """Assemble a Sequence named after the clip file `source` from (T, 22, 3) measured joints and
    (T, 3, 3) / (T, 3) object poses; values a Sequence cannot hold raise ClipFormatError naming `source`.

    Args:
        source: the clip file; the sequence is named after its stem.
        fps: the frames' rate; the stamps are 0, 1 / fps, ... seconds.
        joints: (T, 22, 3) SMPL-H body joint positions, metres, z up.
        object_rotation: (T, 3, 3) the template's rotations into the world.
        object_translation: (T, 3) its translations, metres.
        template: the object (the poses map its vertices to the world as R p + t).
        frame_id: the world frame's name.
    """
    joints = np.asarray(joints, dtype=np.float64)
    object_rotation = np.asarray(object_rotation, dtype=np.float64)
    object_translation = np.asarray(object_translation, dtype=np.float64)
    for what, values in (("joint positions", joints), ("object positions", object_translation)):
        if not np.all(np.abs(values) < MAX_COORDINATE_M):  # also false for NaN
            raise ClipFormatError(f"{source}: {what} are not finite or beyond {MAX_COORDINATE_M:g} m")
    local = fit_rotations(joints)
    glob = global_rotations(local)
    try:
        regions = extract_contacts(FreeBody(), joints, glob, template.posed(object_rotation, object_translation))
        return Sequence(name=Path(source).stem, stamps=np.arange(len(joints)) / fps, local_rotations=local,
                        pelvis=joints[:, 0].copy(), joints=joints, object_rotation=object_rotation,
                        object_translation=object_translation, template=template, contact_regions=regions,
                        body_model=MEASURED_BODY, contact_threshold=CONTACT_THRESHOLD_M, frame_id=frame_id)
    except ValueError as exc:
        raise ClipFormatError(f"{source}: {exc}") from exc
