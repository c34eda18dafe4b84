import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from coopdiff_core import body as b

pytestmark = pytest.mark.unit

RNG = np.random.default_rng(0)


def random_pose(n, scale=0.6, seed=0):
    aa = Rotation.random(n * b.NUM_JOINTS, random_state=seed).as_rotvec() * scale
    return Rotation.from_rotvec(aa).as_matrix().reshape(n, b.NUM_JOINTS, 3, 3)


def test_joint_tree_is_smplh_body():
    assert len(b.JOINT_NAMES) == len(b.PARENTS) == 22
    assert b.JOINT_NAMES[0] == "pelvis" and b.JOINT_NAMES[20:] == ("left_wrist", "right_wrist")
    assert all(b.PARENTS[j] < j for j in range(1, 22))


def test_zero_pose_is_rest_skeleton():
    body = b.FreeBody()
    pelvis = np.array([1.0, 2.0, 3.0])
    joints, glob = body.forward(np.broadcast_to(np.eye(3), (22, 3, 3)), pelvis)
    np.testing.assert_allclose(joints, b.FREE_REST_JOINTS - b.FREE_REST_JOINTS[0] + pelvis, atol=1e-12)
    np.testing.assert_allclose(glob, np.broadcast_to(np.eye(3), (22, 3, 3)))


def test_rest_skeleton_has_documented_adult_proportions():
    rest = b.FREE_REST_JOINTS
    J = b.JOINT
    seg = lambda a, c: np.linalg.norm(rest[J[a]] - rest[J[c]])  # noqa: E731
    h = b.HEIGHT_M
    assert seg("left_hip", "left_knee") == pytest.approx(0.245 * h, rel=0.05)      # thigh
    assert seg("left_knee", "left_ankle") == pytest.approx(0.246 * h, rel=0.1)     # shank
    assert seg("left_shoulder", "left_elbow") == pytest.approx(0.186 * h, rel=0.02)
    assert seg("left_elbow", "left_wrist") == pytest.approx(0.146 * h, rel=0.02)
    assert np.allclose(rest[J["left_hip"]][1:], rest[J["right_hip"]][1:])  # left/right symmetric
    assert rest[J["left_hip"]][0] > 0  # body's left is +x in SMPL's rest frame


def test_forward_kinematics_preserves_bone_lengths_and_rotates_children():
    body = b.FreeBody()
    local = random_pose(8)
    pelvis = RNG.normal(size=(8, 3))
    joints, glob = body.forward(local, pelvis)
    rest = b.FREE_REST_JOINTS
    for j in range(1, 22):
        p = b.PARENTS[j]
        np.testing.assert_allclose(np.linalg.norm(joints[:, j] - joints[:, p], axis=-1),
                                   np.linalg.norm(rest[j] - rest[p]), atol=1e-12)
        np.testing.assert_allclose(glob[:, j], glob[:, p] @ local[:, j], atol=1e-12)
    # bending the left knee by 90 degrees about the body's x axis moves only the left leg below the knee
    knee = np.broadcast_to(np.eye(3), (22, 3, 3)).copy()
    knee[b.JOINT["left_knee"]] = Rotation.from_euler("x", 90, degrees=True).as_matrix()
    bent, _ = body.forward(knee, np.zeros(3))
    rest_pos, _ = body.forward(np.broadcast_to(np.eye(3), (22, 3, 3)), np.zeros(3))
    moved = np.flatnonzero(np.linalg.norm(bent - rest_pos, axis=1) > 1e-9)
    assert set(moved) == {b.JOINT["left_ankle"], b.JOINT["left_foot"]}


def test_forward_kinematics_checks_shapes():
    with pytest.raises(ValueError, match="local rotations"):
        b.FreeBody().forward(np.zeros((5, 21, 3, 3)), np.zeros((5, 3)))
    with pytest.raises(ValueError, match="pelvis"):
        b.FreeBody().forward(np.zeros((5, 22, 3, 3)), np.zeros((4, 3)))


def test_capsule_signed_distance_values():
    a, c = np.array([[0.0, 0, 0]]), np.array([[1.0, 0, 0]])
    r = np.array([0.1])
    pts = np.array([[0.5, 0.0, 0.0],     # on the axis: -r
                    [0.5, 0.3, 0.0],     # beside the middle: 0.3 - r
                    [1.5, 0.0, 0.0],     # beyond the end cap: 0.5 - r
                    [-0.1, 0.0, 0.0],    # exactly on the cap surface
                    [0.2, 0.05, 0.0]])   # inside
    d = b.capsule_signed_distance(pts, a, c, r)
    np.testing.assert_allclose(d, [-0.1, 0.2, 0.4, 0.0, -0.05], atol=1e-12)


def test_capsule_distances_agree_with_the_closest_points_far_from_the_origin_too():
    """Against the closest point on each axis found directly (numpy), for a posed body at the
    origin and 10 km away, from float64 and float32 coordinates, over all capsules and with
    `within` (exact below it, +inf or a distance at least `within` above)."""
    rng = np.random.default_rng(0)
    body = b.FreeBody()
    local = np.broadcast_to(np.eye(3), (6, 22, 3, 3))
    for offset in (0.0, 1e4):
        joints, glob = body.forward(local, np.full((6, 3), offset))
        sa, sb, r = body.capsules(joints, glob)
        pts = joints[:, :1] + rng.normal(0, 0.4, (6, 200, 3))
        ab = sb - sa
        ap = pts[:, :, None] - sa[:, None]
        t = np.clip(np.einsum("tpcd,tcd->tpc", ap, ab) / np.einsum("tcd,tcd->tc", ab, ab)[:, None], 0, 1)
        direct = np.linalg.norm(ap - t[..., None] * ab[:, None], axis=-1) - r            # (T, P, C)
        nearest = direct.min(-1)
        np.testing.assert_allclose(b.capsule_signed_distance(pts, sa, sb, r), nearest, atol=1e-9)
        for within in (0.0, 0.05):
            culled = b.capsule_signed_distance(pts, sa, sb, r, within)
            below = nearest < within
            np.testing.assert_allclose(culled[below], nearest[below], atol=1e-9)
            assert (culled[~below] >= within).all()
        assert np.isinf(b.capsule_signed_distance(pts + 5.0, sa, sb, r, 0.05)).all()  # no capsule that near
        single = b.capsule_signed_distance(*(x.astype(np.float32) for x in (pts, sa, sb, r)))
        np.testing.assert_allclose(single, nearest, atol=2e-3 if offset else 2e-5)  # float32 coordinates


def test_free_body_surface_sign():
    body = b.FreeBody()
    joints, glob = body.forward(np.broadcast_to(np.eye(3), (22, 3, 3)), np.zeros(3))
    inside = joints[[b.JOINT["spine2"], b.JOINT["left_knee"], b.JOINT["head"]]]
    far = joints[b.JOINT["pelvis"]] + np.array([[0, 0, 2.0], [3.0, 0, 0]])
    d = body.signed_distance(joints, glob, np.concatenate([inside, far]))
    assert np.all(d[:3] < 0) and np.all(d[3:] > 1.0)
    # straight in front of the head sphere (radius 0.10): distance is exact
    head_centre = joints[b.JOINT["head"]] + np.array([0, 0.095, 0.02])
    probe = head_centre + np.array([[0, 0, 0.5], [0, 0, 0.05]])
    np.testing.assert_allclose(body.signed_distance(joints, glob, probe), [0.4, -0.05], atol=1e-12)


def make_standin_smplh(path, seed=0):
    """A tiny file in SMPL-H's npz layout: 52 joints (22 body + 2x15 hand), one
    small sphere of vertices per joint, rigidly skinned, one shape direction."""
    rng = np.random.default_rng(seed)
    rest = np.concatenate([b.FREE_REST_JOINTS, np.repeat(b.FREE_REST_JOINTS[20:22], 15, axis=0)
                           + rng.normal(scale=0.02, size=(30, 3))])
    parents = list(b.PARENTS)
    for wrist in (20, 21):
        for finger in range(5):
            for k in range(3):
                parents.append(wrist if k == 0 else len(parents) - 1)
    sphere = trimesh.creation.icosphere(subdivisions=1, radius=0.05)
    nv = len(sphere.vertices)
    verts = np.concatenate([sphere.vertices + j for j in rest])
    faces = np.concatenate([sphere.faces + i * nv for i in range(52)])
    weights = np.kron(np.eye(52), np.ones((nv, 1)))
    regressor = weights.T / nv
    shapedirs = np.zeros((len(verts), 3, 1))
    shapedirs[:, 1, 0] = 0.01 * verts[:, 1]  # beta 0 stretches the body vertically
    kintree = np.array([[4294967295] + parents[1:], list(range(52))], dtype=np.int64)
    np.savez(path, v_template=verts, shapedirs=shapedirs, J_regressor=regressor, kintree_table=kintree,
             weights=weights, f=faces)
    return rest


def test_smplh_model_file_path(tmp_path):
    (tmp_path / "neutral").mkdir()
    rest = make_standin_smplh(tmp_path / "neutral" / "model.npz")
    body = b.load_body_model(tmp_path)
    assert isinstance(body, b.SMPLHBody) and body.tag == "smplh"
    np.testing.assert_allclose(body.rest_joints(), rest[:22], atol=1e-9)
    assert body.rest_joints(np.array([1.0]))[15, 1] == pytest.approx(rest[15, 1] * 1.01)
    local = random_pose(3, seed=4)
    pelvis = RNG.normal(size=(3, 3))
    joints, glob = body.forward(local, pelvis)
    for j in range(1, 22):
        p = b.PARENTS[j]
        np.testing.assert_allclose(np.linalg.norm(joints[:, j] - joints[:, p], axis=-1),
                                   np.linalg.norm(rest[j] - rest[p]), atol=1e-9)
    verts = body.vertices(local, pelvis)
    # rigid skinning: each joint's sphere centre follows that joint
    centres = verts.reshape(3, 52, -1, 3).mean(axis=2)[:, :22]
    np.testing.assert_allclose(centres, joints, atol=1e-9)
    d = body.signed_distance(joints, glob, joints[:, [5, 18]], local_rotmats=local, pelvis=pelvis)
    assert np.all(d < 0)
    d_far = body.signed_distance(joints, glob, joints[:, :1] + 3.0, local_rotmats=local, pelvis=pelvis)
    assert np.all(d_far > 2.0)


def test_smplh_bad_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="no SMPL-H model.npz"):
        b.load_body_model(tmp_path)
    np.savez(tmp_path / "model.npz", v_template=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="missing keys"):
        b.load_body_model(tmp_path)
    (tmp_path / "model.npz").write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(ValueError, match="cannot read"):
        b.load_body_model(tmp_path)
