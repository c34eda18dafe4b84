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


def test_live_adaptation_brings_a_shifted_stream_back_to_the_target_coverage():
    """A stream whose errors are twice the calibration's: at a fixed level its regions cover far less
    than asked; adapted online (RegionMonitor), the coverage over the stream moves to the target."""
    from coopdiff_core.live.region_monitor import Region, RegionMonitor

    rng = np.random.default_rng(3)
    cal = calibrate(*windows(400, rng))
    body_e, object_e, body_m, object_m = windows(1500, rng)
    period, target = 1 / FPS, 0.9

    def stream_coverage(rate):
        monitor = RegionMonitor(period, TF, window_s=1e9, rate=rate)
        for i in range(len(body_e)):
            stamp = i * period
            # the truth: sample 0 plus errors twice as large as the calibration's, in a random direction
            joints = np.zeros((TF, 22, 3))
            direction = rng.normal(size=(TF, 22, 3))
            truth_joints = 2 * body_e[i][..., None] * direction / np.linalg.norm(direction, axis=-1, keepdims=True)
            d = rng.normal(size=(TF, 3))
            truth_object = 2 * object_e[i][:, None] * d / np.linalg.norm(d, axis=-1, keepdims=True)
            joint_r = cal.radii(body_m[i], object_m[i], monitor.level("body", target))[0]
            object_r = cal.radii(body_m[i], object_m[i], monitor.level("object", target))[1]
            # each region is scored at once on its own future (the monitor's matching of frames is below)
            region = Region(stamp, joints, np.zeros((TF, 3)), joint_r, object_r)
            monitor.pending[stamp] = region
            monitor.frames.clear()
            for f in range(TF):
                monitor.frames.append((stamp + (f + 1) * period, truth_joints[f], truth_object[f]))
            monitor.observe(stamp + (TF + 0.5) * period, truth_joints[-1], truth_object[-1], target)
        return monitor.coverage()

    fixed, adapted = stream_coverage(0.0), stream_coverage(0.01)
    assert fixed["region_coverage_body"] < 0.8 and fixed["region_coverage_object"] < 0.8
    assert abs(adapted["region_coverage_body"] - target) < 0.05
    assert abs(adapted["region_coverage_object"] - target) < 0.05
