"""Tracker skeletons onto the 22 body joints and back, missing joints, and tracked evaluation input."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from coopdiff_core.body import JOINT, NUM_JOINTS, FreeBody
from coopdiff_core.evaluate import evaluate, evaluation_windows, history_of
from coopdiff_core.predictor import Predictor
from coopdiff_core.skeletons import ALIASES, BODY_FROM, SKELETONS, TRACKER_JOINTS, Skeleton
from coopdiff_core.tracked_input import TrackedInput

from .test_bags import handmade_sequence

pytestmark = pytest.mark.unit

SIZES = {"coco17": 17, "blazepose33": 33, "azure_kinect32": 32, "zed34": 34, "zed38": 38, "openpose25": 25, "hoi21": 21}


def posed_body(seed: int = 0, frames: int = 1) -> np.ndarray:
    """Joints (frames, 22, 3) of a moderately bent body standing up in a z-up world, away from the origin."""
    rng = np.random.default_rng(seed)
    local = Rotation.from_rotvec(rng.normal(0, 0.2, (frames * 22, 3))).as_matrix().reshape(frames, 22, 3, 3)
    local[:, 0] = Rotation.from_rotvec([np.pi / 2, 0, 0.3]).as_matrix()  # rest y-up to z-up, turned
    joints, _ = FreeBody().forward(local, np.tile([3.0, -2.0, 0.95], (frames, 1)))
    return joints


def test_every_layout_has_its_documented_joints_and_maps_each_one():
    assert set(SKELETONS) == {"smplh", *SIZES}
    for name, size in SIZES.items():
        names = TRACKER_JOINTS[name]
        assert len(names) == size and len(set(names)) == size, name
        used = {n for src in BODY_FROM[name].values() for n in ((src,) if isinstance(src, str) else src)}
        assert used <= set(names) and used | set(ALIASES[name]) == set(names), name
    with pytest.raises(ValueError, match="unknown skeleton"):
        Skeleton("kinect_v1")


@pytest.mark.parametrize("name, mean_mm", [("smplh", 1e-6), ("zed38", 1e-6), ("hoi21", 2.0), ("azure_kinect32", 5.0),
                                           ("zed34", 5.0), ("blazepose33", 30.0), ("openpose25", 30.0),
                                           ("coco17", 30.0)])
def test_a_tracked_body_comes_back_close(name, mean_mm):
    """from_body then to_body: joints a layout has come back exactly, derived ones (spine,
    collars, feet, head) at the built-in skeleton's proportions."""
    joints = posed_body()[0]
    skeleton = Skeleton(name)
    body, usable, unseen = skeleton.to_body(skeleton.from_body(joints))
    assert unseen == 0
    assert usable == NUM_JOINTS
    error = 1000 * np.linalg.norm(body - joints, axis=-1)
    assert error.mean() <= mean_mm, error.round(1)
    for limb in ("left_knee", "right_ankle", "left_elbow", "right_wrist", "left_shoulder"):
        assert error[JOINT[limb]] < 1e-6  # every tracker has these


def test_missing_and_unconfident_joints_are_filled_and_counted():
    before, now = posed_body(1, 2)
    skeleton = Skeleton("coco17")
    tracked = skeleton.from_body(now)
    wrist = skeleton.joint_names.index("left_wrist")
    tracked[wrist] = np.nan
    body, usable, unseen = skeleton.to_body(tracked, previous=before)
    assert usable == NUM_JOINTS - 1 and unseen == 1
    w, e = JOINT["left_wrist"], JOINT["left_elbow"]
    np.testing.assert_allclose(body[w], body[e] + before[w] - before[e])  # its last offset from its parent
    confidence = np.ones(17)
    confidence[skeleton.joint_names.index("right_knee")] = 0.1
    body, usable, unseen = skeleton.to_body(skeleton.from_body(now), confidence, min_confidence=0.5, previous=before)
    assert usable == NUM_JOINTS - 1 and unseen == 1 and np.isfinite(body).all()
    with pytest.raises(ValueError, match="joint_confidence has 16 values for 17 joints"):
        skeleton.to_body(skeleton.from_body(now), np.ones(16))
    with pytest.raises(ValueError, match="coco17 needs 17 joint positions, got 22"):
        skeleton.to_body(now)
    body, usable, _ = skeleton.to_body(np.full((17, 3), np.nan))
    assert usable == 0 and not np.isfinite(body).all()  # nothing to go on: the caller rejects it


def test_tracked_input_and_its_refusals():
    seq = handmade_sequence(60)
    cfg = Predictor.baseline("constant_velocity").cfg
    history = history_of(seq, 0, cfg)
    assert TrackedInput().history(history) is history
    fitted = TrackedInput("positions").history(history)
    np.testing.assert_allclose(fitted.joints, history.joints)
    assert fitted.local_rotations.shape == history.local_rotations.shape
    noisy = TrackedInput("positions", "coco17", 0.01, 0.2, seed=3).history(history)
    assert np.isfinite(noisy.joints).all() and 0.002 < np.abs(noisy.joints - history.joints).mean() < 0.05
    again = TrackedInput("positions", "coco17", 0.01, 0.2, seed=3).history(history)
    np.testing.assert_array_equal(noisy.joints, again.joints)  # the same noise for the same window
    for bad, match in ((dict(skeleton="coco17"), "positions only"), (dict(noise_m=0.01), "tracked positions"),
                       (dict(input="depth"), "unknown input"), (dict(input="positions", missing=1.0), "missing")):
        with pytest.raises(ValueError, match=match):
            TrackedInput(**bad)


def test_positions_only_input_is_scored_in_the_true_frame():
    """Constant velocity reads only positions for the body: with positions-only input and no
    noise its body error must be exactly that of full input, which holds only if the tracked
    predictions are scored in the true history's canonical frame."""
    seqs = [handmade_sequence(80)]
    cv = Predictor.baseline("constant_velocity")
    cfg = cv.cfg
    assert evaluation_windows(seqs, cfg)
    full = evaluate({"cv": cv}, seqs, cfg, progress=False)["methods"]["cv"]
    positions = evaluate({"cv": cv}, seqs, cfg, progress=False, tracked=TrackedInput("positions"))["methods"]["cv"]
    assert positions["mpjpe_h_mm"] == pytest.approx(full["mpjpe_h_mm"], abs=1e-6)
    assert positions["trans_mm"] == pytest.approx(full["trans_mm"], abs=1e-6)
    coco = evaluate({"cv": cv}, seqs, cfg, progress=False,
                    tracked=TrackedInput("positions", "coco17", 0.01, 0.1))["methods"]["cv"]
    assert coco["mpjpe_h_mm"] > full["mpjpe_h_mm"]  # noise and derived joints cost something
