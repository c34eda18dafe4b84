"""Metrics against hand-computed values; offline evaluation; replay through the node scores the same."""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from coopdiff_core.body import NUM_JOINTS
from coopdiff_core.data.windows import WindowConfig
from coopdiff_core.metrics import aggregate, window_metrics
from coopdiff_core.model.checkpoint import save_checkpoint
from coopdiff_core.model.coopdiff import CoopDiff, ModelConfig
from coopdiff_core.io.bags import write_sequence_bag
from coopdiff_ros.tools.evaluate_bag import run, score_recording
from coopdiff_core.cli.evaluate import main as evaluate_main

from .test_bags import handmade_sequence

pytestmark = pytest.mark.integration


def far_future(t=5):
    """A body at rest and an object 3 m away from it (no contact, no penetration)."""
    from coopdiff_core.body import FreeBody

    joints, glob = FreeBody().forward(np.broadcast_to(np.eye(3), (t, 22, 3, 3)), np.zeros((t, 3)))
    return {"joints": joints, "global_rotations": glob, "object_rotation": np.broadcast_to(np.eye(3), (t, 3, 3)),
            "object_translation": np.tile([3.0, 0, 0], (t, 1)), "contact_labels": np.zeros((t, NUM_JOINTS), bool)}


def test_metrics_hand_computed():
    gt = far_future()
    points = np.array([[0.1, 0, 0], [-0.1, 0, 0]])
    angle = np.radians(10)
    pred = {k: np.array(v, dtype=float)[None] for k, v in gt.items()}
    pred["joints"] = pred["joints"] + np.array([0.03, 0.04, 0.0])       # 50 mm on every joint
    pred["object_translation"] = pred["object_translation"] + [0, 0, 0.02]  # 20 mm
    pred["object_rotation"] = np.broadcast_to(Rotation.from_rotvec([0, 0, angle]).as_matrix(), (1, 5, 3, 3))
    pred["contact_labels"] = np.zeros((1, 5, NUM_JOINTS))
    pred["contact_labels"][0, 0, 20] = 1                                    # one false positive
    m = window_metrics(pred, gt, points)
    assert m["mpjpe_h_mm"][0] == pytest.approx(50.0)
    assert m["trans_mm"][0] == pytest.approx(20.0)
    assert m["rot_deg"][0] == pytest.approx(10.0)
    q = Rotation.from_rotvec([0, 0, angle]).as_quat()
    assert m["rot_q1e3"][0] == pytest.approx(1000 * (abs(q[2]) + abs(q[3] - 1)))
    # object points: rotated by 10 degrees about z at 0.1 m radius, then shifted 20 mm up
    chord = 2 * 0.1 * np.sin(angle / 2)
    assert m["mpjpe_o_mm"][0] == pytest.approx(1000 * np.hypot(chord, 0.02))
    assert m["pene_permille"][0] == 0.0 and np.isnan(m["contact_dist_mm"][0])
    assert (m["tp"][0], m["fp"][0], m["fn"][0]) == (0, 1, 0)


def test_penetration_contact_distance_and_best_of_k():
    gt = far_future()
    gt["contact_labels"][:, 20] = True  # ground truth: the left wrist touches on every frame
    inside = {k: np.array(v, dtype=float)[None] for k, v in gt.items()}
    inside["object_translation"] = gt["joints"][None, :, 6]  # object centre on spine2: inside the body
    inside["contact_labels"] = gt["contact_labels"][None].astype(float)
    far = {k: np.array(v, dtype=float)[None] for k, v in gt.items()}
    far["contact_labels"] = np.zeros((1, 5, NUM_JOINTS))
    pred = {k: np.concatenate([inside[k], far[k]]) for k in gt}
    points = np.array([[0.0, 0, 0], [0.0, 0, 5.0]])  # one point at the centre, one 5 m off
    m = window_metrics(pred, gt, points)
    assert m["pene_permille"].tolist() == [500.0, 0.0]
    assert m["contact_dist_mm"][0] == 0.0 and m["contact_dist_mm"][1] > 2000
    agg = aggregate([m])
    assert agg["pene_permille"] == 500.0 and agg["pene_permille_best_of_2"] == 0.0
    assert agg["contact_precision"] == 1.0 and agg["contact_recall"] == 1.0
    assert agg["contact_recall_best_of_2"] == 1.0


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory):
    path = tmp_path_factory.mktemp("ckpt") / "tiny.safetensors"
    cfg = ModelConfig(width=32, heads=2, encoder_layers=1, decoder_layers=1, contact_tokens=4, window=WindowConfig(object_points=32))
    return save_checkpoint(path, CoopDiff(cfg).eval())


@pytest.fixture(scope="module")
def test_bag(tmp_path_factory):
    seq = handmade_sequence(75)
    seq.name = "synth_s1_0000_box_lift"  # a test-split name
    return write_sequence_bag(seq, tmp_path_factory.mktemp("bags") / seq.name)


def test_offline_evaluation_outputs(test_bag, tiny_checkpoint, tmp_path):
    out = tmp_path / "eval.json"
    evaluate_main([str(test_bag.parent), "--methods", "zero_velocity", "constant_velocity",
                   f"tiny={tiny_checkpoint}", "--json", str(out), "--num-samples", "3", "--sampling-steps", "2"])
    result = json.loads(out.read_text())
    assert set(result) >= {"methods", "windows", "config"} and result["windows"] == 2
    assert set(result["methods"]) == {"zero_velocity", "constant_velocity", "tiny"}
    m = result["methods"]["tiny"]
    for name in ("mpjpe_h_mm", "mpjpe_o_mm", "trans_mm", "rot_q1e3", "rot_deg", "pene_permille",
                 "contact_dist_mm", "contact_precision", "contact_recall", "mpjpe_h_mm_best_of_3"):
        assert name in m
    assert m["mpjpe_h_mm_best_of_3"] <= m["mpjpe_h_mm"]
    # the body stands still in this sequence: both baselines are exact on it
    assert result["methods"]["constant_velocity"]["mpjpe_h_mm"] < 1e-6
    assert "| tiny |" in out.with_suffix(".md").read_text()
    assert out.with_suffix(".png").stat().st_size > 10_000
    with pytest.raises(SystemExit):
        evaluate_main([str(tmp_path / "none"), "--json", str(out)])


def test_evaluation_with_correction_and_rollout(test_bag, tiny_checkpoint, tmp_path):
    out = tmp_path / "corr.json"
    evaluate_main([str(test_bag.parent), "--methods", f"tiny={tiny_checkpoint}", "--json", str(out),
                   "--sampling-steps", "2", "--correction", "both"])
    result = json.loads(out.read_text())
    assert set(result["methods"]) == {"tiny", "tiny+correction"} and result["config"]["correction"] == "both"
    roll = tmp_path / "roll.json"
    evaluate_main([str(test_bag.parent), "--methods", "constant_velocity", f"tiny={tiny_checkpoint}",
                   "--json", str(roll), "--sampling-steps", "2", "--horizon", "40"])
    result = json.loads(roll.read_text())
    assert result["horizon"] == 40 and len(result["curves"]["tiny"]["mpjpe_h_mm"]) == 40


@pytest.mark.parametrize("method", ["constant_velocity", "tiny"])
def test_replay_through_the_node_scores_like_offline(test_bag, tiny_checkpoint, tmp_path, method):
    checkpoint = str(tiny_checkpoint) if method == "tiny" else method
    # fallback off: the node publishes the model's own predictions, as the offline method scores them
    params = {"checkpoint": checkpoint, "num_samples": 2, "sampling_steps": 3, "seed": 5, "fallback": "off"}
    count, cfg = run(test_bag, tmp_path / "pred", params, rate=0.2, overwrite=False)
    assert 0 < count <= 75 - 10 + 1  # one per history frame, fewer when the machine is busy
    live = score_recording(test_bag, tmp_path / "pred", cfg)
    assert live["scored"] == live["windows"] == 2
    out = tmp_path / "offline.json"
    spec = f"x={checkpoint}" if method == "tiny" else method
    evaluate_main([str(test_bag), "--methods", spec, "--json", str(out), "--num-samples", "2", "--sampling-steps", "3",
                   "--seed", "5"])
    offline = next(iter(json.loads(out.read_text())["methods"].values()))
    for name, value in offline.items():
        if np.isfinite(value):
            assert live["metrics"][name] == pytest.approx(value, rel=1e-3, abs=1e-3), name


def test_predictor_refuses_bad_histories():
    from coopdiff_core.evaluate import history_of
    from coopdiff_core.predictor import Predictor

    seq = handmade_sequence(40)
    predictor = Predictor.baseline("constant_velocity")
    good = history_of(seq, 0, predictor.cfg)
    pred = predictor.predict(good)
    assert pred.joints.shape == (1, 25, 22, 3) and np.all(np.isfinite(pred.joints))
    short = history_of(seq, 0, predictor.cfg)
    short.joints = short.joints[:5]
    with pytest.raises(ValueError, match=r"history joints has shape \(5, 22, 3\), expected \(10, 22, 3\)"):
        predictor.predict(short)
    bad = history_of(seq, 0, predictor.cfg)
    bad.object_translation = bad.object_translation.copy()
    bad.object_translation[3, 1] = np.nan
    with pytest.raises(ValueError, match="history object_translation contains NaN"):
        predictor.predict(bad)
