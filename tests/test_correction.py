"""Interaction correction and long-horizon rollout (issue: physical plausibility)."""

from pathlib import Path

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from coopdiff_core.body import JOINT, FreeBody, capsule_signed_distance
from coopdiff_core.capsules import inside_shares, penetration
from coopdiff_core import correction
from coopdiff_core.correction import CorrectionConfig, InteractionCorrection, correction_steps
from coopdiff_core.data.windows import WindowConfig, WindowDataset
from coopdiff_core.evaluate import evaluate, evaluation_windows, ground_truth, history_of
from coopdiff_core.geometry import matrix_to_6d
from coopdiff_core.metrics import window_metrics
from coopdiff_core.model.coopdiff import CoopDiff, ModelConfig
from coopdiff_core.model.sampler import SamplingConfig, sample
from coopdiff_core.model.schedule import CosineSchedule
from coopdiff_core.predictor import Predictor
from coopdiff_core.io.datasets import load_sequences

from .test_bags import handmade_sequence
from .test_model import TINY

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[1]
TEST_BAGS = REPO / "bags" / "synthetic" / "test"


@pytest.fixture(scope="module")
def test_sequences():
    return load_sequences([TEST_BAGS], None, progress=False)


def test_correction_steps_follow_interdiff():
    s = CosineSchedule(1000)
    assert correction_steps(list(range(999, -1, -1))) == set(range(0, 501, 50))
    assert correction_steps(s.ddim_timesteps(10)) == {444, 333, 222, 111, 0}
    chosen = sorted(correction_steps(s.ddim_timesteps(50)), reverse=True)
    assert chosen[0] <= 500 and chosen[-1] == 0 and set(chosen) <= set(s.ddim_timesteps(50))
    assert all(a - b >= 50 for a, b in zip(chosen[:-2], chosen[1:-1]))  # 50 apart, and t = 0 always
    # a distilled student's one step is its last: its output is corrected too
    assert correction_steps(s.ddim_timesteps(1)) == {999} and correction_steps(s.ddim_timesteps(2)) == {0}


def test_depths_and_normals_agree_with_the_signed_distance():
    """The correction's depths and normals against the signed distance (whose values test_body
    checks against the closest points), per point: the same inside/outside, the same depth, and
    a unit normal that leads out of the body."""
    body = FreeBody()
    seq = handmade_sequence(12)
    joints, glob = body.forward(seq.local_rotations, seq.joints[:, 0])
    a, b, r = body.capsules(joints, glob)
    rng = np.random.default_rng(0)
    # per frame an object-sized cloud by one joint (a different one each frame)
    points = joints[np.arange(12), rng.permutation(22)[:12], None] + rng.normal(0, 0.06, (12, 200, 3))
    full = capsule_signed_distance(points, a, b, r)
    assert 0.05 < (full < 0).mean() < 0.45
    depth, normal = penetration(points, a, b, r)
    inside = full < 0
    np.testing.assert_array_equal(depth > 0, inside)
    np.testing.assert_allclose(depth, -full, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(normal, axis=-1), 1.0, atol=1e-12)
    out = capsule_signed_distance(points + 1e-4 * normal, a, b, r)  # a small step along the normal...
    assert (out[inside] > full[inside]).all()                      # ...leads outwards
    shares = inside_shares(points[None], a[None], b[None], r)
    assert shares.shape == (1,) and shares[0] == inside.mean()
    assert inside_shares(points[None] + 3.0, a[None], b[None], r)[0] == 0.0  # far from the body
    # float32 input is computed in float64, like the rest of the correction
    np.testing.assert_allclose(penetration(points.astype(np.float32), a, b, r)[0], -full, atol=1e-6)


def test_the_correction_of_all_samples_at_once_gives_what_one_at_a_time_gave():
    """tests/fixtures/correction_calls.npz: three calls of the correction (t = 500, 250, 0) on K = 8
    states the shipped model sampled for bundled test windows, their futures moved by
    differing amounts towards the pelvis or away, and what the per-sample loop returned
    for them (the code before commit "correction vectorised")."""
    calls = np.load(REPO / "tests" / "fixtures" / "correction_calls.npz")
    keys = ("joints", "rot6d", "obj_trans", "obj_rot6d", "anchors", "mask", "points")
    moved = 0
    for i in range(3):
        args = [calls[f"{i}_{k}"].astype(np.float64) if calls[f"{i}_{k}"].dtype == np.float32 else calls[f"{i}_{k}"]
                for k in keys]
        contacts = calls[f"{i}_contacts"].astype(np.float64)
        trans, rot6d = InteractionCorrection()(*args, int(calls[f"{i}_past"]), int(calls[f"{i}_t"]), contacts)
        np.testing.assert_allclose(trans, calls[f"{i}_out_trans"], atol=1e-9)
        np.testing.assert_allclose(rot6d, calls[f"{i}_out_rot6d"], atol=1e-9)
        moved += int((np.abs(trans - args[2]).max(axis=(1, 2)) > 1e-3).sum())
    assert moved >= 12  # most samples are corrected, so the comparison covers the moves


def test_push_out_leaves_no_point_inside_and_never_touches_the_past():
    body = FreeBody()
    seq = handmade_sequence(35)
    joints, glob = body.forward(seq.local_rotations, seq.joints[:, 0])
    rot6d = matrix_to_6d(seq.local_rotations)
    points = seq.template.vertices[::max(1, len(seq.template.vertices) // 64)]
    trans = np.repeat(joints[:, JOINT["spine2"]][None], 1, 0).copy()  # object centred in the chest: deep inside
    rot = np.repeat(np.eye(3)[None, None], 35, 1)
    full = InteractionCorrection(CorrectionConfig(strength=1.0))
    new_trans, new_rot6d = full(joints[None], rot6d[None], trans, matrix_to_6d(rot), np.zeros(
        (1, 22, 1, 3)), np.zeros((1, 22), bool), points[None], past=10, t=0)
    a, b, r = body.capsules(joints, glob)
    before = capsule_signed_distance(np.einsum("tij,pj->tpi", rot[0], points) + trans[0, :, None], a, b, r)
    after = capsule_signed_distance(np.einsum("tij,pj->tpi", rot[0], points) + new_trans[0, :, None], a, b, r)
    assert (before[10:] < 0).mean() > 0.2 and (after[10:] < 0).sum() == 0
    np.testing.assert_array_equal(new_trans[0, :10], trans[0, :10])
    # halfway (t = 500) the estimate moves half of the way
    half, _ = full(joints[None], rot6d[None], trans, matrix_to_6d(rot), np.zeros((1, 22, 1, 3)),
                  np.zeros((1, 22), bool), points[None], past=10, t=500)
    np.testing.assert_allclose(half[0, 10:], 0.5 * (trans[0, 10:] + new_trans[0, 10:]))
    # with strength 0.7 at t = 0, 70% of the move is applied
    weak, _ = InteractionCorrection(CorrectionConfig(strength=0.7))(
        joints[None], rot6d[None], trans, matrix_to_6d(rot), np.zeros((1, 22, 1, 3)), np.zeros((1, 22), bool),
        points[None], past=10, t=0)
    np.testing.assert_allclose(weak[0, 10:], trans[0, 10:] + 0.7 * (new_trans[0, 10:] - trans[0, 10:]))


def test_a_sample_already_touching_and_outside_is_left_alone(monkeypatch):
    body = FreeBody()
    seq = handmade_sequence(35)
    joints, glob = body.forward(seq.local_rotations, seq.joints[:, 0])
    wrist = JOINT["right_wrist"]
    a, b, r = body.capsules(joints, glob)
    depth, normal = penetration(joints[:, wrist][:, None], a, b, r)
    trans = joints[:, wrist] + (depth + 0.005) * normal[:, 0]  # the object's origin 5 mm outside, by the wrist
    points = np.stack([np.zeros(3), 0.5 * normal[0, 0]])       # its anchor at the origin, one point further out
    mask = np.zeros((1, 22), bool)
    mask[0, wrist] = True
    args = (joints[None], matrix_to_6d(seq.local_rotations)[None], trans[None],
            matrix_to_6d(np.repeat(np.eye(3)[None], 35, 0))[None], np.zeros((1, 22, 1, 3)), mask, points[None])
    kept, _ = InteractionCorrection(CorrectionConfig(strength=1.0))(*args, past=10, t=0)
    np.testing.assert_array_equal(kept, trans[None])  # nothing inside, gap under SKIP_GAP_M: skipped
    monkeypatch.setattr(correction, "SKIP_GAP_M", 0.001)
    pulled, _ = InteractionCorrection(CorrectionConfig(strength=1.0))(*args, past=10, t=0)
    assert np.abs(pulled[0, 10:] - trans[10:]).max() > 0.004  # a stricter skip pulls it onto the skin
    # ...to MARGIN_M outside it (here the push-out would leave it there too; the window test below
    # is the one that failed while the pull put anchors exactly onto the surface)
    gap = capsule_signed_distance(pulled[0, 10:, None].astype(np.float32).astype(np.float64), a[10:], b[10:], r)
    np.testing.assert_allclose(gap, correction.MARGIN_M, atol=1e-6)


@pytest.mark.parametrize("steps", [5, 1])  # the teacher's, and a distilled student's
def test_sampling_with_correction_keeps_the_past_exact(steps):
    ds = WindowDataset([handmade_sequence(60)], WindowConfig(object_points=32))
    batch = next(iter(DataLoader(ds, batch_size=2, shuffle=False)))
    model = CoopDiff(ModelConfig(**TINY)).eval()
    g = torch.Generator().manual_seed(0)
    out = sample(model, batch, num_samples=2, sampling_steps=steps, generator=g, correction=InteractionCorrection())
    past = model.pack(batch)[:, :10]
    assert torch.equal(out[:, 0, :10], past) and torch.equal(out[:, 1, :10], past)
    plain = sample(model, batch, num_samples=2, sampling_steps=steps, generator=torch.Generator().manual_seed(0))
    assert not torch.equal(plain[..., 10:, -9:], out[..., 10:, -9:])  # the object was corrected
    torch.testing.assert_close(plain[..., :198], out[..., :198])        # the human was not


def test_correction_never_raises_penetration_on_a_test_window(test_sequences):
    """Embedded model, bundled synthetic test windows, seed 0: at the default strength and at
    full strength, per window, the share of object points inside the body with correction is
    at most the share without; at full strength it at least halves on average. (Full strength
    once raised it in 2 of 51 windows: anchors pulled exactly onto the surface ended a few
    nanometres inside after rounding to float32.)"""
    off = Predictor.from_checkpoint(None)
    windows = evaluation_windows(test_sequences, off.cfg)
    histories = [history_of(seq, s, off.cfg) for seq, s in windows]
    truths = [ground_truth(seq, s, off.cfg) for seq, s in windows]

    def penetration(predictor):
        return np.array([window_metrics(p.canonical, gt, points)["pene_permille"][0]
                         for p, (gt, points) in zip(predictor.predict_batch(histories), truths)])

    without = penetration(off)
    corrected = {strength: penetration(Predictor.from_checkpoint(None, SamplingConfig(correction=CorrectionConfig(strength=strength))))
                 for strength in (CorrectionConfig().strength, 1.0)}
    default, full = corrected[CorrectionConfig().strength], corrected[1.0]
    for with_ in (default, full):
        assert np.all(with_ <= without), np.nonzero(with_ > without)
        assert with_.mean() < without.mean() and np.any(with_ < without)  # and it does something
    assert full.mean() < 0.5 * without.mean()


def test_rollout_length_and_seams(test_sequences):
    seq = test_sequences[0]
    cv = Predictor.baseline("constant_velocity", num_samples=2)
    history = history_of(seq, 0, cv.cfg)
    pred = cv.rollout(history, 60)
    assert pred.joints.shape == (2, 60, 22, 3) and pred.object_translation.shape == (2, 60, 3)
    assert pred.canonical["joints"].shape == (2, 60, 22, 3) and pred.contact_labels.shape == (2, 60, 22)
    # constant velocity continued from its own frames is one straight line: no seam at 25 or 50
    v = history.joints[-1] - history.joints[-2]
    expected = history.joints[-1] + np.arange(1, 61)[:, None, None] * v
    np.testing.assert_allclose(pred.joints[0], expected, atol=1e-6)
    # a learned model: every frame-to-frame step, seams included, stays a walking-speed step
    model = Predictor.from_checkpoint(None, SamplingConfig(num_samples=2))
    out = model.rollout(history, 60)
    steps = np.linalg.norm(np.diff(out.joints, axis=1), axis=-1).mean(-1)  # (K, 59)
    assert out.joints.shape == (2, 60, 22, 3) and np.all(np.isfinite(out.joints))
    assert steps[:, [24, 49]].max() < 0.1, steps[:, [24, 49]]  # < 3 m/s at 30 fps
    short = model.rollout(history, 7)
    assert short.joints.shape == (2, 7, 22, 3)
    with pytest.raises(ValueError, match="horizon"):
        model.rollout(history, 0)


def test_rollout_evaluation_against_constant_velocity(test_sequences):
    cfg = WindowConfig()
    result = evaluate({"constant_velocity": Predictor.baseline("constant_velocity")}, test_sequences, cfg,
                      horizon=100, progress=False)
    assert result["horizon"] == 100 and result["windows"] > 0
    assert len(result["curves"]["constant_velocity"]["mpjpe_h_mm"]) == 100
    with pytest.raises(ValueError, match="long enough"):
        evaluate({"cv": Predictor.baseline("constant_velocity")}, test_sequences, cfg, horizon=100000,
                 progress=False)
