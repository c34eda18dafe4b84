import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from coopdiff_core import geometry as g

pytestmark = pytest.mark.unit

RNG = np.random.default_rng(0)


def random_rotvecs(n):
    return Rotation.random(n, random_state=1).as_rotvec()


@pytest.mark.parametrize("lib", ["numpy", "torch"])
def test_conversions_match_scipy(lib):
    aa = random_rotvecs(50).reshape(5, 10, 3)
    ref = Rotation.from_rotvec(aa.reshape(-1, 3))
    x = torch.from_numpy(aa) if lib == "torch" else aa
    as_np = lambda v: v.numpy() if isinstance(v, torch.Tensor) else v  # noqa: E731
    m = g.axis_angle_to_matrix(x)
    assert m.shape == (5, 10, 3, 3)
    np.testing.assert_allclose(as_np(m).reshape(-1, 3, 3), ref.as_matrix(), atol=1e-9)
    q = as_np(g.matrix_to_quaternion(m)).reshape(-1, 4)
    ref_q = ref.as_quat()
    assert np.allclose(np.abs(np.sum(q * ref_q, axis=1)), 1.0, atol=1e-9)  # same up to sign
    np.testing.assert_allclose(as_np(g.quaternion_to_matrix(g.matrix_to_quaternion(m))), as_np(m), atol=1e-9)
    np.testing.assert_allclose(as_np(g.axis_angle_to_matrix(g.matrix_to_axis_angle(m))), as_np(m), atol=1e-9)
    np.testing.assert_allclose(as_np(g.quaternion_to_matrix(g.axis_angle_to_quaternion(x))), as_np(m), atol=1e-9)
    np.testing.assert_allclose(as_np(g.axis_angle_to_matrix(g.quaternion_to_axis_angle(g.axis_angle_to_quaternion(x)))),
                               as_np(m), atol=1e-9)
    d6 = g.matrix_to_6d(m)
    assert d6.shape == (5, 10, 6)
    np.testing.assert_allclose(as_np(d6)[..., :3], as_np(m)[..., :, 0])  # first column
    np.testing.assert_allclose(as_np(g.sixd_to_matrix(d6)), as_np(m), atol=1e-9)


@pytest.mark.parametrize("lib", ["numpy", "torch"])
def test_sixd_of_noisy_input_is_a_rotation(lib):
    d6 = RNG.normal(size=(100, 6))
    m = g.sixd_to_matrix(torch.from_numpy(d6) if lib == "torch" else d6)
    m = np.asarray(m)
    np.testing.assert_allclose(m @ np.swapaxes(m, -1, -2), np.broadcast_to(np.eye(3), m.shape), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(m), 1.0, atol=1e-9)


def test_quaternion_distance_is_sign_invariant():
    q = Rotation.random(20, random_state=2).as_quat()
    assert np.allclose(g.quaternion_distance_l1(q, -q), 0.0)
    r = Rotation.random(20, random_state=3).as_quat()
    expected = np.minimum(np.abs(q - r).sum(1), np.abs(q + r).sum(1))
    np.testing.assert_allclose(g.quaternion_distance_l1(q, r), expected)
    np.testing.assert_allclose(g.quaternion_distance_l1(torch.from_numpy(q), torch.from_numpy(r)).numpy(), expected)


def test_canonical_frame_faces_plus_x():
    heading = 2.1
    fwd = np.array([np.cos(heading), np.sin(heading), 0.0])
    left = np.array([-np.sin(heading), np.cos(heading), 0.0])
    pelvis = np.array([3.0, -2.0, 0.9])
    rot, origin = g.canonical_frame(pelvis, pelvis + 0.1 * left, pelvis - 0.1 * left)
    np.testing.assert_allclose(g.CanonicalFrame(rot, origin).points_in(pelvis), 0.0, atol=1e-12)
    np.testing.assert_allclose(rot @ fwd, [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(rot @ g.UP, g.UP, atol=1e-12)  # yaw only
    assert g.facing_yaw(pelvis + left, pelvis - left) == pytest.approx(heading)


def test_wrong_shape_is_refused():
    with pytest.raises(ValueError, match="trailing shape"):
        g.axis_angle_to_matrix(np.zeros((4, 2)))


def test_canonical_frame_goes_in_and_back_out():
    from scipy.spatial.transform import Rotation

    from coopdiff_core.geometry import CanonicalFrame

    rng = np.random.default_rng(0)
    frame = CanonicalFrame.of_pose(np.array([2.0, -1.0, 0.9]), np.array([2.1, -0.8, 0.9]), np.array([1.9, -1.2, 0.9]))
    points = rng.normal(size=(5, 22, 3))
    rotations = Rotation.random(7, random_state=1).as_matrix()
    local = Rotation.random(4 * 22, random_state=2).as_matrix().reshape(4, 22, 3, 3)
    np.testing.assert_allclose(frame.points_out(frame.points_in(points)), points, atol=1e-12)
    np.testing.assert_allclose(frame.rotations_out(frame.rotations_in(rotations)), rotations, atol=1e-12)
    np.testing.assert_allclose(frame.local_out(frame.local_in(local)), local, atol=1e-12)
    np.testing.assert_array_equal(frame.local_in(local)[:, 1:], local[:, 1:])  # only the root turns
    np.testing.assert_allclose(frame.points_in(np.array([2.0, -1.0, 0.9])), 0.0, atol=1e-12)  # pelvis at origin
