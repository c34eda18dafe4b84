"""Self-assessment (coopdiff_core.quality): scores of predictions once their future is seen, the
calibration of K samples, the fallback's switching, and the guarded method offline."""

import numpy as np
import pytest

from coopdiff_core.data.windows import WindowConfig
from coopdiff_core.evaluate import (Guarded, evaluate, evaluation_windows, ground_truth, guarded_predictions,
                                    history_of, predict_windows)
from coopdiff_core.metrics import window_metrics
from coopdiff_core.predictor import Predictor
from coopdiff_core.history import Frame
from coopdiff_core.quality import Fallback, QualityMonitor, calibration
from coopdiff_core.io.bags import read_sequence_bag
from coopdiff_core.tracked_input import TrackedInput

from .test_bags import handmade_sequence

CFG = WindowConfig()


def stream(monitor, seq, frames):
    for i in frames:
        monitor.observe(Frame(float(seq.stamps[i]), seq.joints[i], seq.local_rotations[i], seq.object_rotation[i],
                              seq.object_translation[i]))


def test_a_prediction_is_scored_when_its_future_is_seen_and_as_the_offline_evaluation_scores_it():
    seq = handmade_sequence(60)
    model, cv = Predictor.baseline("zero_velocity", CFG), Predictor.baseline("constant_velocity", CFG)
    monitor = QualityMonitor(CFG)
    history = history_of(seq, 0, CFG)
    stream(monitor, seq, range(CFG.past))
    monitor.submit(history, model.predict(history), cv.predict(history))
    stream(monitor, seq, range(CFG.past, CFG.length - 1))
    assert not monitor.scores and len(monitor.pending) == 1   # one future frame still to come
    stream(monitor, seq, [CFG.length - 1])
    (score,) = monitor.scores
    gt, points = ground_truth(seq, 0, CFG)
    offline = {name: window_metrics(p.predict(history).canonical, gt, points) for name, p in
               (("model", model), ("cv", cv))}
    for key in ("mpjpe_h_mm", "trans_mm", "rot_q1e3"):
        assert score.model[key] == pytest.approx(float(offline["model"][key][0]), abs=1e-6)
        assert score.cv[key] == pytest.approx(float(offline["cv"][key][0]), abs=1e-6)
    # the box slides at constant speed and turns at a constant rate: constant velocity is right
    assert score.cv["trans_mm"] < 1.0 and score.model["trans_mm"] > 50
    summary = monitor.summary()
    assert summary["scored"] == 1 and summary["cv_trans_mm"] == score.cv["trans_mm"]


def test_a_future_with_a_gap_is_not_scored_and_counted():
    seq = handmade_sequence(60)
    cv = Predictor.baseline("constant_velocity", CFG)
    monitor = QualityMonitor(CFG)
    history = history_of(seq, 0, CFG)
    monitor.submit(history, cv.predict(history), cv.predict(history))
    stream(monitor, seq, [i for i in range(CFG.length + 5) if i != 20])
    assert not monitor.scores and not monitor.pending and monitor.unscored == 1


def test_calibration_counts_the_truth_inside_the_spread():
    rng = np.random.default_rng(0)
    samples = {"joints": rng.normal(size=(8, 25, 22, 3)), "object_translation": rng.normal(size=(8, 25, 3))}
    center = {"joints": samples["joints"].mean(0), "object_translation": samples["object_translation"].mean(0)}
    inside = calibration(samples, center)
    assert inside["joint_coverage"] == 1.0 and inside["object_coverage"] == 1.0 and inside["spread_mm"] > 0
    far = {k: v + 100.0 for k, v in center.items()}
    assert calibration(samples, far)["joint_coverage"] == 0.0


def summaries(model, cv, scored=50):
    return {"scored": scored, "model_mpjpe_h_mm": model, "cv_mpjpe_h_mm": cv, "model_trans_mm": model,
            "cv_trans_mm": cv}


def test_the_fallback_switches_after_the_hold_and_back_with_hysteresis():
    fb = Fallback("auto", margin=0.1, hold_s=1.0, min_scored=10)
    t = np.arange(0, 10, 0.1)
    assert not any(fb.update(s, summaries(105, 100)) for s in t[:30])       # worse, but within the margin
    states = [fb.update(s, summaries(130, 100)) for s in t[30:60]]
    assert states.index(True) == 10 and fb.switches == 1                   # after 1 s of being worse
    assert all(fb.update(s, summaries(105, 100)) for s in t[60:70])         # between the thresholds: stays
    states = [fb.update(s, summaries(90, 100)) for s in t[70:]]
    assert states.index(False) == 10 and fb.switches == 2                  # back after 1 s of being no worse
    assert not Fallback("auto", hold_s=0.0).update(0.0, summaries(500, 100, scored=59))  # too few scores to judge
    assert Fallback("auto", hold_s=0.0).update(0.0, summaries(500, 100, scored=60))  # the default: 60
    fb = Fallback("auto", hold_s=0.0)
    fb.set("auto", 0.1, 0.0, min_scored=5)  # as the node does for `ros2 param set ... fallback_min_scored 5`
    assert fb.update(0.0, summaries(500, 100, scored=5))
    assert Fallback("always").update(0.0, summaries(1, 100)) and not Fallback("off").update(0, summaries(500, 1))
    with pytest.raises(ValueError, match="fallback must be one of"):
        Fallback("sometimes")
    with pytest.raises(ValueError, match="min_scored must be at least 1"):
        Fallback("auto", min_scored=0)


def test_guarded_falls_back_from_a_bad_model_offline():
    """Zero velocity as the "model" on a bag where constant velocity is far better: the guarded method
    uses the model until its first futures are scored (10 scores) and the hold has passed, then
    constant velocity for every later window."""
    seq = read_sequence_bag("bags/synthetic/test/synth_s1_0002_cylinder_push")
    zero, cv = Predictor.baseline("zero_velocity", CFG), Predictor.baseline("constant_velocity", CFG)
    windows = evaluation_windows([seq], CFG)
    chosen = guarded_predictions(Guarded(zero, margin=0.1, hold_s=0.5, min_scored=10), windows, CFG)
    by_zero, by_cv = predict_windows(zero, windows, CFG), predict_windows(cv, windows, CFG)
    same = lambda a, b: np.array_equal(a["joints"], b["joints"])  # noqa: E731
    # history ends: frame 9, 44, 79, ...; the switch needs 10 scores (frame 44) and 0.5 s more (frame 59)
    assert same(chosen[0], by_zero[0]) and same(chosen[1], by_zero[1])
    assert all(same(c, v) for c, v in zip(chosen[2:], by_cv[2:])) and len(windows) >= 6
    result = evaluate({"zero_velocity": zero, "constant_velocity": cv, "guarded": Guarded(zero, min_scored=10)},
                      [seq], CFG, progress=False)["methods"]
    assert result["constant_velocity"]["mpjpe_h_mm"] < result["guarded"]["mpjpe_h_mm"] < \
        result["zero_velocity"]["mpjpe_h_mm"]


def test_guarded_takes_tracked_positions_as_the_node_would():
    """From joint positions alone (rotations fitted), the guarded method predicts and scores from the
    tracked stream: the same switch as from the recorded poses here (the positions are the bag's own),
    and its windows are the tracked predictions of the model or of constant velocity."""
    seq = read_sequence_bag("bags/synthetic/test/synth_s1_0002_cylinder_push")
    zero, cv = Predictor.baseline("zero_velocity", CFG), Predictor.baseline("constant_velocity", CFG)
    windows = evaluation_windows([seq], CFG)
    positions = TrackedInput("positions")
    chosen = guarded_predictions(Guarded(zero, margin=0.1, hold_s=0.5, min_scored=10), windows, CFG,
                                 tracked=positions)
    by_zero, by_cv = (predict_windows(m, windows, CFG, tracked=positions) for m in (zero, cv))
    close = lambda a, b: np.allclose(a["joints"], b["joints"], atol=1e-9)  # noqa: E731
    assert close(chosen[0], by_zero[0]) and close(chosen[1], by_zero[1])
    assert all(close(c, v) for c, v in zip(chosen[2:], by_cv[2:])) and len(windows) >= 6
    # the fitted rotations are not the recorded ones: the tracked input reached the predictions
    recorded = predict_windows(zero, windows, CFG)
    assert not np.allclose(recorded[0]["local_rotations"], by_zero[0]["local_rotations"], atol=1e-3)
    with pytest.raises(ValueError, match="without noise or missing joints"):
        evaluate({"guarded": Guarded(zero)}, [seq], CFG, progress=False,
                 tracked=TrackedInput("positions", noise_m=0.01))
