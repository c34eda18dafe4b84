"""The one in-memory form of a recorded or generated interaction.

The BEHAVE reader, the synthetic generator and the bag reader produce a
`Sequence`; the bag writer and the training windows consume it. World frame
is REP-103 (x forward, y left, z up), metres, seconds.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from coopdiff_core.body import NUM_JOINTS, BodyModel, FreeBody
from coopdiff_core.contacts import CONTACT_THRESHOLD_M, extract_contacts
from coopdiff_core.objects import ObjectTemplate


def check_arrays(owner, expected: dict[str, tuple], what: str) -> None:
    """Raise ValueError, naming `what` and the field, when a field of `owner` has
    another shape than `expected[field]` or holds NaN/inf."""
    for key, shape in expected.items():
        value = np.asarray(getattr(owner, key))
        if value.shape != shape:
            raise ValueError(f"{what} {key} has shape {value.shape}, expected {shape}")
        if not np.all(np.isfinite(value)):
            raise ValueError(f"{what} {key} contains NaN or inf")


@dataclass
class Sequence:
    name: str
    stamps: np.ndarray            # (T,) seconds, strictly increasing
    local_rotations: np.ndarray   # (T, 22, 3, 3) SMPL-H pose, joint 0 = global orientation
    pelvis: np.ndarray            # (T, 3) world pelvis position
    joints: np.ndarray            # (T, 22, 3) world joint positions
    object_rotation: np.ndarray   # (T, 3, 3) template -> world
    object_translation: np.ndarray  # (T, 3) world centroid
    template: ObjectTemplate
    contact_regions: np.ndarray   # (T, V) int8: joint index of each touching template vertex, -1 if none
    betas: np.ndarray = field(default_factory=lambda: np.zeros(10, dtype=np.float32))
    body_model: str = "coopdiff-free-v1"
    contact_threshold: float = CONTACT_THRESHOLD_M
    frame_id: str = "world"

    def __post_init__(self):
        self.validate()

    def __len__(self) -> int:
        return len(self.stamps)

    @property
    def fps(self) -> float:
        return float((len(self) - 1) / (self.stamps[-1] - self.stamps[0])) if len(self) > 1 else 0.0

    def validate(self) -> None:
        """Raise ValueError naming the field when shapes or values are off."""
        t = len(self.stamps)
        v = len(self.template.vertices)
        expected = {
            "local_rotations": (t, NUM_JOINTS, 3, 3), "pelvis": (t, 3), "joints": (t, NUM_JOINTS, 3),
            "object_rotation": (t, 3, 3), "object_translation": (t, 3), "contact_regions": (t, v),
        }
        check_arrays(self, expected, f"sequence '{self.name}':")
        if t < 2:
            raise ValueError(f"sequence '{self.name}': needs at least 2 frames, has {t}")
        if np.any(np.diff(self.stamps) <= 0):
            raise ValueError(f"sequence '{self.name}': stamps are not strictly increasing")

    def slice(self, start: int, stop: int) -> "Sequence":
        """Frames start..stop-1 as a new Sequence (same name, template and metadata)."""
        per_frame = ("stamps", "local_rotations", "pelvis", "joints", "object_rotation", "object_translation",
                     "contact_regions")
        return replace(self, **{k: getattr(self, k)[start:stop] for k in per_frame})

    def object_vertices(self) -> np.ndarray:
        """(T, V, 3) world positions of the template vertices."""
        return self.template.posed(self.object_rotation, self.object_translation)


def build_sequence(name: str, stamps, local_rotations, pelvis, object_rotation, object_translation,
                   template: ObjectTemplate, body: BodyModel | None = None, betas=None,
                   threshold: float = CONTACT_THRESHOLD_M, frame_id: str = "world") -> Sequence:
    """Run forward kinematics and contact extraction, and assemble a Sequence."""
    body = body or FreeBody()
    betas = np.zeros(10, dtype=np.float32) if betas is None else np.asarray(betas, dtype=np.float32)
    local_rotations = np.asarray(local_rotations, dtype=np.float64)
    pelvis = np.asarray(pelvis, dtype=np.float64)
    joints, global_rot = body.forward(local_rotations, pelvis, betas)
    obj_verts = template.posed(np.asarray(object_rotation), np.asarray(object_translation))
    regions = extract_contacts(body, joints, global_rot, obj_verts, threshold,
                               local_rotations=local_rotations, pelvis=pelvis, betas=betas)
    return Sequence(name=name, stamps=np.asarray(stamps, dtype=np.float64), local_rotations=local_rotations,
                    pelvis=pelvis, joints=joints, object_rotation=np.asarray(object_rotation, dtype=np.float64),
                    object_translation=np.asarray(object_translation, dtype=np.float64), template=template,
                    contact_regions=regions, betas=betas, body_model=body.tag, contact_threshold=threshold,
                    frame_id=frame_id)
