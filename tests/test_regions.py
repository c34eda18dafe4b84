"""Calibrated regions (coopdiff_core.regions): split conformal coverage on held-out windows, radii that
are non-negative and grow with the horizon, the calibration as plain data."""

import json

import numpy as np
import pytest

from coopdiff_core.regions import (COVERAGES, MIN_SCALE_M, RegionCalibration, calibrate, conformal_quantiles,
                                   coverage_and_radius, motion)

pytestmark = pytest.mark.unit

TF, FPS = 25, 30.0


def windows(n: int, rng: np.random.Generator):
    """Synthetic windows whose errors grow with each joint's speed and the horizon, with heavy tails:
    (body errors, object errors, body motion, object motion)."""
    body_d, object_d = [], []
    for _ in range(n):
        joints = rng.normal(size=(10, 22, 3)) * 0.01
        joints[-1] = joints[-2] + rng.uniform(0, 0.05, size=(22, 3))  # the last step: each joint's speed
        trans = np.zeros((10, 3))
        trans[-1] = rng.uniform(0, 0.06, size=3)
        b, o = motion(joints, trans, TF, 1 / FPS)
        body_d.append(b)
        object_d.append(o)
    body_d, object_d = np.array(body_d), np.array(object_d)
    body_e = (0.02 + 0.5 * body_d) * np.abs(rng.standard_t(3, size=body_d.shape))
    object_e = (0.03 + 0.3 * object_d) * np.abs(rng.standard_t(3, size=object_d.shape))
    return body_e, object_e, body_d, object_d


def test_split_conformal_regions_cover_held_out_windows_at_every_horizon_frame():
    rng = np.random.default_rng(0)
    cal = calibrate(*windows(2000, rng))
    body_e, object_e, body_d, object_d = windows(2000, rng)  # held out
    for coverage in (0.8, 0.9, 0.95):
        radii = [cal.radii(b, o, coverage) for b, o in zip(body_d, object_d)]
        report = coverage_and_radius(body_e, object_e, np.array([r[0] for r in radii]), np.array([r[1] for r in radii]))
        assert np.all(np.abs(np.array(report["coverage"]["body"]) - coverage) < 0.02), report["coverage"]["body"]
        # one object per window: 2,000 draws per frame, a binomial spread of about 1% on each side
        obj = np.array(report["coverage"]["object"])
        assert np.all(np.abs(obj - coverage) < 0.04) and abs(obj.mean() - coverage) < 0.01, obj


def test_regions_are_non_negative_and_grow_with_the_horizon_and_the_coverage():
    rng = np.random.default_rng(1)
    cal = calibrate(*windows(300, rng))
    _, _, body_d, object_d = windows(1, rng)
    joint_r, object_r = cal.radii(body_d[0], object_d[0], 0.9)
    assert joint_r.shape == (TF, 22) and object_r.shape == (TF,)
    assert np.all(joint_r >= 0) and np.all(object_r >= 0)
    assert joint_r.mean(1)[-1] > joint_r.mean(1)[0] and object_r[-1] > object_r[0]
    wider = cal.radii(body_d[0], object_d[0], 0.95)
    assert np.all(wider[0] >= joint_r) and np.all(wider[1] >= object_r)
    # a still joint or object keeps a region of at least the smallest expected error
    still_b, still_o = motion(np.zeros((10, 22, 3)), np.zeros((10, 3)), TF, 1 / FPS)
    assert np.all(still_b == 0) and np.all(still_o == 0)
    joint_still, object_still = cal.radii(still_b, still_o, 0.9)
    assert np.all(joint_still > MIN_SCALE_M) and np.all(object_still > MIN_SCALE_M)
    assert np.all(joint_still <= joint_r + 1e-12)  # moving joints get the wider regions


def test_the_calibration_is_plain_data_and_refuses_what_it_cannot_give():
    rng = np.random.default_rng(2)
    cal = calibrate(*windows(50, rng))
    again = RegionCalibration.from_dict(json.loads(json.dumps(cal.to_dict())))
    np.testing.assert_allclose(again.body, cal.body, atol=1e-6)
    np.testing.assert_allclose(again.object_scale, cal.object_scale, atol=1e-6)
    assert again.windows == 50
    with pytest.raises(ValueError, match="coverage must be in"):
        cal.radii(np.ones((TF, 22)), np.ones(TF), 0.999)
    with pytest.raises(ValueError, match="too few"):
        calibrate(*windows(10, rng))


def test_the_conformal_quantile_is_the_finite_sample_rank():
    scores = np.arange(1, 10, dtype=float)[:, None]  # n = 9: ceil(10 c)-th smallest
    q = conformal_quantiles(scores)[:, 0]
    assert q[COVERAGES.index(0.5)] == 5 and q[COVERAGES.index(0.8)] == 8 and q[COVERAGES.index(0.9)] == 9
    assert q[COVERAGES.index(0.95)] == 9  # the rank passes n: the largest score
