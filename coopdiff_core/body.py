"""Human body: the SMPL-H body joint tree, forward kinematics and a body surface.

Two body models share one interface (`BodyModel`):

- `FreeBody` needs no licensed files: a rest skeleton built from documented
  adult segment proportions and a surface of capsules (closed-form signed
  distance). This is the default everywhere.
- `SMPLHBody` reads a user-supplied SMPL-H model file (`model.npz`, never a
  pickle) and uses its joint regressor and skinned mesh.

Conventions. Pose parameters are SMPL-H's: per-joint rotations relative to
the parent (joint 0: global orientation). The rest skeleton lives in SMPL's
native frame (x to the body's left, y up, z forward). Every call takes the
WORLD position of the pelvis instead of SMPL's `transl`, so the world frame
(REP-103 in bags) is entirely in the global orientation and pelvis position:
  joint_j = pelvis + G_parent(j) @ (rest_j - rest_parent(j)) accumulated down the tree.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from coopdiff_core.capsules import signed_distance as capsule_signed_distance

JOINT_NAMES = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee",
    "spine2", "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot",
    "neck", "left_collar", "right_collar", "head", "left_shoulder", "right_shoulder",
    "left_elbow", "right_elbow", "left_wrist", "right_wrist",
)
PARENTS = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19)
NUM_JOINTS = len(JOINT_NAMES)
JOINT = {name: i for i, name in enumerate(JOINT_NAMES)}

# Adult proportions from Winter, "Biomechanics and Motor Control of Human
# Movement" (4th ed., Fig. 4.1, after Drillis & Contini 1966), as fractions of
# standing height H: hip 0.530, knee 0.285, ankle 0.039, shoulder 0.818,
# chin 0.870; upper arm 0.186, forearm 0.146, hand 0.108; foot length 0.152.
HEIGHT_M = 1.75
# SMPL's `transl` is relative to the template origin, which lies about 0.22 m
# above the pelvis joint of the mean body; BEHAVE's fits assume it, so the free
# model places its pelvis there too (only used when converting SMPL parameters).
PELVIS_REST = np.array([0.0, -0.22, 0.0])


def _free_rest_joints() -> np.ndarray:
    h = HEIGHT_M
    floor = PELVIS_REST[1] - (0.530 * h + 0.08)  # pelvis sits 8 cm above the hip joints
    up = lambda frac: floor + frac * h  # noqa: E731 - height above the floor
    shoulder_x = 0.185  # joint centres, inside the biacromial width (0.259 H)
    elbow_x = shoulder_x + 0.186 * h
    wrist_x = elbow_x + 0.146 * h
    y_sh = up(0.818)
    pelvis_y = PELVIS_REST[1]
    rest = {
        "pelvis": (0.0, pelvis_y, 0.0),
        "left_hip": (0.09, up(0.530), 0.0),
        "right_hip": (-0.09, up(0.530), 0.0),
        "spine1": (0.0, pelvis_y + 0.11, -0.02),
        "left_knee": (0.10, up(0.285), 0.01),
        "right_knee": (-0.10, up(0.285), 0.01),
        "spine2": (0.0, pelvis_y + 0.245, -0.01),
        "left_ankle": (0.10, up(0.039) + 0.03, -0.03),
        "right_ankle": (-0.10, up(0.039) + 0.03, -0.03),
        "spine3": (0.0, pelvis_y + 0.30, 0.0),
        "left_foot": (0.11, up(0.02), 0.11),
        "right_foot": (-0.11, up(0.02), 0.11),
        "neck": (0.0, up(0.870) - 0.02, -0.02),
        "left_collar": (0.08, y_sh - 0.03, -0.01),
        "right_collar": (-0.08, y_sh - 0.03, -0.01),
        "head": (0.0, up(0.870) + 0.05, 0.02),
        "left_shoulder": (shoulder_x, y_sh, -0.02),
        "right_shoulder": (-shoulder_x, y_sh, -0.02),
        "left_elbow": (elbow_x, y_sh, -0.03),
        "right_elbow": (-elbow_x, y_sh, -0.03),
        "left_wrist": (wrist_x, y_sh, -0.03),
        "right_wrist": (-wrist_x, y_sh, -0.03),
    }
    return np.array([rest[n] for n in JOINT_NAMES], dtype=np.float64)


FREE_REST_JOINTS = _free_rest_joints()

# Body surface as capsules: (joint, offset, joint, offset, radius); an end point
# is joint position + global rotation of that joint @ offset (offsets in the
# rest frame). Radii are adult girths; the torso is two parallel capsules so its
# cross-section is wider than deep; it sits forward of the spine joints, which
# lie close to the back (checked against backpacks worn in BEHAVE).
_HAND = 0.108 * HEIGHT_M
FREE_CAPSULES = (
    ("left_hip", (0, 0, -0.01), "right_hip", (0, 0, -0.01), 0.10),
    ("pelvis", (0.06, 0, 0.03), "spine3", (0.07, 0, 0.03), 0.095),
    ("pelvis", (-0.06, 0, 0.03), "spine3", (-0.07, 0, 0.03), 0.095),
    ("spine3", (0.08, 0.05, 0.02), "spine3", (-0.08, 0.05, 0.02), 0.095),
    ("spine3", (0, 0, 0), "neck", (0, 0, 0), 0.06),
    ("neck", (0, 0, 0), "head", (0, 0.05, 0.01), 0.06),
    ("head", (0, 0.09, 0.02), "head", (0, 0.10, 0.02), 0.10),
    ("left_collar", (0, 0, 0), "left_shoulder", (0, 0, 0), 0.055),
    ("right_collar", (0, 0, 0), "right_shoulder", (0, 0, 0), 0.055),
    ("left_shoulder", (0, 0, 0), "left_elbow", (0, 0, 0), 0.045),
    ("right_shoulder", (0, 0, 0), "right_elbow", (0, 0, 0), 0.045),
    ("left_elbow", (0, 0, 0), "left_wrist", (0, 0, 0), 0.035),
    ("right_elbow", (0, 0, 0), "right_wrist", (0, 0, 0), 0.035),
    ("left_wrist", (0.02, 0, 0), "left_wrist", (_HAND - 0.04, 0, 0), 0.03),
    ("right_wrist", (-0.02, 0, 0), "right_wrist", (-_HAND + 0.04, 0, 0), 0.03),
    ("left_hip", (0, 0, 0), "left_knee", (0, 0, 0), 0.07),
    ("right_hip", (0, 0, 0), "right_knee", (0, 0, 0), 0.07),
    ("left_knee", (0, 0, 0), "left_ankle", (0, 0, 0), 0.05),
    ("right_knee", (0, 0, 0), "right_ankle", (0, 0, 0), 0.05),
    ("left_ankle", (0, -0.02, -0.03), "left_foot", (0, -0.0, 0.04), 0.04),
    ("right_ankle", (0, -0.02, -0.03), "right_foot", (0, -0.0, 0.04), 0.04),
)


def forward_kinematics(local_rotmats: np.ndarray, pelvis: np.ndarray, rest_joints: np.ndarray,
                       parents=PARENTS) -> tuple[np.ndarray, np.ndarray]:
    """Joint world positions and global rotations.

    local_rotmats (..., J, 3, 3), pelvis (..., 3), rest_joints (J, 3) ->
    positions (..., J, 3), global rotations (..., J, 3, 3).
    """
    local_rotmats = np.asarray(local_rotmats, dtype=np.float64)
    pelvis = np.asarray(pelvis, dtype=np.float64)
    n = len(parents)
    if local_rotmats.shape[-3:] != (n, 3, 3):
        raise ValueError(f"local rotations must be (..., {n}, 3, 3), got {local_rotmats.shape}")
    if pelvis.shape[-1] != 3 or pelvis.shape[:-1] != local_rotmats.shape[:-3]:
        raise ValueError(f"pelvis must be {local_rotmats.shape[:-3] + (3,)}, got {pelvis.shape}")
    glob = np.empty_like(local_rotmats)
    pos = np.empty(local_rotmats.shape[:-1], dtype=np.float64)
    glob[..., 0, :, :] = local_rotmats[..., 0, :, :]
    pos[..., 0, :] = pelvis
    for j in range(1, n):
        p = parents[j]
        glob[..., j, :, :] = glob[..., p, :, :] @ local_rotmats[..., j, :, :]
        bone = rest_joints[j] - rest_joints[p]
        pos[..., j, :] = pos[..., p, :] + glob[..., p, :, :] @ bone
    return pos, glob


def global_rotations(local_rotmats: np.ndarray, parents=PARENTS) -> np.ndarray:
    """Chain local rotations (..., J, 3, 3) down the joint tree (no positions)."""
    out = np.empty_like(local_rotmats)
    out[..., 0, :, :] = local_rotmats[..., 0, :, :]
    for j in range(1, len(parents)):
        out[..., j, :, :] = out[..., parents[j], :, :] @ local_rotmats[..., j, :, :]
    return out


@dataclass(frozen=True)
class FreeBody:
    """The built-in body: no licensed files, shape parameters are ignored."""

    tag: str = "coopdiff-free-v1"

    def rest_joints(self, betas=None) -> np.ndarray:
        return FREE_REST_JOINTS

    def forward(self, local_rotmats, pelvis, betas=None):
        return forward_kinematics(local_rotmats, pelvis, FREE_REST_JOINTS)

    def capsules(self, joints: np.ndarray, global_rotmats: np.ndarray):
        """Capsule end points (..., C, 3) x 2 and radii (C,) for posed joints."""
        ja = [JOINT[c[0]] for c in FREE_CAPSULES]
        jb = [JOINT[c[2]] for c in FREE_CAPSULES]
        dtype = np.result_type(joints, np.float32)  # float32 poses stay float32
        off_a = np.array([c[1] for c in FREE_CAPSULES], dtype=dtype)
        off_b = np.array([c[3] for c in FREE_CAPSULES], dtype=dtype)
        radius = np.array([c[4] for c in FREE_CAPSULES], dtype=dtype)
        a = joints[..., ja, :] + (global_rotmats[..., ja, :, :] @ off_a[:, :, None])[..., 0]
        b = joints[..., jb, :] + (global_rotmats[..., jb, :, :] @ off_b[:, :, None])[..., 0]
        return a, b, radius

    def signed_distance(self, joints, global_rotmats, points, within: float | None = None):
        """Signed distance of points (..., P, 3) to the posed body surface, metres.

        With `within`, only distances below it are exact and the rest are +inf:
        capsules farther than `within` from the points' bounding sphere are
        skipped, which makes contact tests cheap when few body parts are near."""
        a, b, r = self.capsules(joints, global_rotmats)
        return capsule_signed_distance(points, a, b, r, within)


SMPLH_KEYS = ("v_template", "shapedirs", "J_regressor", "kintree_table", "weights", "f")


class SMPLHBody:
    """A real SMPL-H model from a user-supplied `model.npz` (body joints only;
    hand joints are held at rest). Loaded without pickle."""

    def __init__(self, model_path: str | Path):
        self.path = Path(model_path)
        self.tag = "smplh"
        try:
            with np.load(self.path, allow_pickle=False) as data:
                missing = [k for k in SMPLH_KEYS if k not in data.files]
                if missing:
                    raise ValueError(f"{self.path}: not an SMPL-H model file, missing keys {missing}")
                arrays = {k: np.asarray(data[k]) for k in SMPLH_KEYS}
        except (OSError, EOFError, zipfile.BadZipFile) as exc:
            raise ValueError(f"{self.path}: cannot read SMPL-H model file ({exc})") from exc
        self.v_template = arrays["v_template"].astype(np.float64)
        self.shapedirs = arrays["shapedirs"].astype(np.float64)
        self.j_regressor = arrays["J_regressor"].astype(np.float64)
        self.weights = arrays["weights"].astype(np.float64)
        self.faces = arrays["f"].astype(np.int64)
        parents = arrays["kintree_table"][0].astype(np.int64)
        parents[0] = -1
        self.all_parents = tuple(int(p) for p in parents)
        if self.all_parents[:NUM_JOINTS] != PARENTS:
            raise ValueError(f"{self.path}: kinematic tree does not start with the SMPL-H body tree")

    def _shaped(self, betas):
        betas = np.zeros(self.shapedirs.shape[-1]) if betas is None else np.asarray(betas, dtype=np.float64)
        nb = min(len(betas), self.shapedirs.shape[-1])
        verts = self.v_template + self.shapedirs[..., :nb] @ betas[:nb]
        return verts, self.j_regressor @ verts

    def rest_joints(self, betas=None) -> np.ndarray:
        return self._shaped(betas)[1][:NUM_JOINTS]

    def forward(self, local_rotmats, pelvis, betas=None):
        return forward_kinematics(local_rotmats, pelvis, self.rest_joints(betas))

    def vertices(self, local_rotmats, pelvis, betas=None) -> np.ndarray:
        """Skinned vertices (..., V, 3) with hands at rest (no pose blend shapes)."""
        verts, rest = self._shaped(betas)
        lead = np.asarray(pelvis).shape[:-1]
        full = np.broadcast_to(np.eye(3), lead + (len(self.all_parents), 3, 3)).copy()
        full[..., :NUM_JOINTS, :, :] = local_rotmats
        pos, glob = forward_kinematics(full, pelvis, rest, self.all_parents)
        # per-joint affine map rest -> posed: x -> G (x - rest_j) + pos_j
        shift = pos - np.einsum("...jab,jb->...ja", glob, rest)
        transforms = np.einsum("vj,...jab->...vab", self.weights, glob)
        offsets = np.einsum("vj,...ja->...va", self.weights, shift)
        return np.einsum("...vab,vb->...va", transforms, verts) + offsets

    def signed_distance(self, joints, global_rotmats, points, local_rotmats=None, pelvis=None, betas=None):
        """Signed distance to the skinned mesh by the nearest vertex and its
        normal (InterDiff's approximation). Needs the pose, not just joints."""
        if local_rotmats is None or pelvis is None:
            raise ValueError("SMPLHBody.signed_distance needs local_rotmats and pelvis")
        import trimesh

        verts = self.vertices(local_rotmats, pelvis, betas)
        flat_v = verts.reshape(-1, *verts.shape[-2:])
        flat_p = np.asarray(points).reshape(-1, *np.asarray(points).shape[-2:])
        out = []
        for v, p in zip(flat_v, flat_p):
            mesh = trimesh.Trimesh(v, self.faces, process=False)
            d, idx = mesh.kdtree.query(p)
            side = np.sum((p - v[idx]) * mesh.vertex_normals[idx], axis=-1)
            out.append(np.where(side < 0, -d, d))
        return np.stack(out).reshape(np.asarray(points).shape[:-1])


BodyModel = FreeBody | SMPLHBody


def load_body_model(smplh_dir: str | Path | None = None, gender: str = "neutral") -> BodyModel:
    """The free body, or SMPL-H from `<smplh_dir>/<gender>/model.npz` when given."""
    if smplh_dir is None:
        return FreeBody()
    root = Path(smplh_dir)
    for candidate in (root / gender / "model.npz", root / "neutral" / "model.npz", root / "model.npz"):
        if candidate.is_file():
            return SMPLHBody(candidate)
    raise FileNotFoundError(f"{root}: no SMPL-H model.npz for gender '{gender}' (looked for {gender}/model.npz, "
                            "neutral/model.npz, model.npz)")
