"""Object templates: the rigid mesh whose pose the model predicts.

The template is centred at its vertex mean (BEHAVE's and InterDiff's
convention), so the object pose maps template vertices P to the world as
V = R @ P + t, with t the centroid.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import trimesh


@dataclass
class ObjectTemplate:
    name: str
    vertices: np.ndarray  # (V, 3) float64, object frame, centred
    faces: np.ndarray     # (F, 3) int64

    def __post_init__(self):
        self.vertices = np.asarray(self.vertices, dtype=np.float64)
        self.faces = np.asarray(self.faces, dtype=np.int64).reshape(-1, 3)
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3 or len(self.vertices) == 0:
            raise ValueError(f"object '{self.name}': vertices must be (V>0, 3), got {self.vertices.shape}")
        if not np.all(np.isfinite(self.vertices)):
            raise ValueError(f"object '{self.name}': vertices are not finite")
        if len(self.faces) and (self.faces.min() < 0 or self.faces.max() >= len(self.vertices)):
            raise ValueError(f"object '{self.name}': face indices out of range")

    @cached_property
    def digest(self) -> str:
        """SHA-256 of the vertices: tells apart objects of one name and vertex count but another shape.
        Computed once per template (templates are not changed after they are made)."""
        return hashlib.sha256(np.ascontiguousarray(self.vertices).tobytes()).hexdigest()

    def posed(self, rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
        """World vertices (..., V, 3) for rotations (..., 3, 3) and translations (..., 3)."""
        # a matrix product, not einsum: 10 frames of a 26,000-vertex mesh take 1 ms instead of 24
        return self.vertices @ np.swapaxes(rotation, -1, -2) + translation[..., None, :]


def load_template(path: str | Path, name: str | None = None) -> tuple[ObjectTemplate, np.ndarray]:
    """Read a mesh file (.obj, .ply, ...) and centre it.

    Returns the template and the centre that was subtracted (the vertex mean
    in the file's frame)."""
    path = Path(path)
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for bad files
        raise ValueError(f"{path}: cannot read object mesh ({exc})") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.vertices) == 0:
        raise ValueError(f"{path}: no mesh vertices found")
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    centre = verts.mean(axis=0)
    return ObjectTemplate(name or path.stem, verts - centre, np.asarray(mesh.faces)), centre
