"""Self-assessment (coopdiff_core.quality): scores of predictions once their future is seen, the
calibration of K samples, the fallback's switching, and the guarded method offline."""

from collections import deque

import numpy as np
import pytest

from coopdiff_core.data.windows import WindowConfig
from coopdiff_core.evaluate import (Guarded, evaluate, evaluation_windows, ground_truth, guarded_predictions,
                                    history_of, predict_windows)
from coopdiff_core.metrics import window_metrics
from coopdiff_core.predictor import Predictor
from coopdiff_core.history import Frame
from coopdiff_core.quality import (DEFAULT_MIN_SCORED, STARTS_ON_CV, ConstantVelocityParts, Fallback, QualityMonitor,
                                   Score, calibration, combined)
from coopdiff_core.io.bags import read_sequence_bag
from coopdiff_core.tracked_input import TrackedInput

from .test_bags import handmade_sequence

pytestmark = pytest.mark.unit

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


def scored(model, cv, stamps, body=None):
    """Scores of predictions at `stamps`: the model's error `model` on the object (and on the body,
    unless `body` is given), constant velocity's `cv` on both."""
    errors = lambda b, o: {"mpjpe_h_mm": b, "trans_mm": o, "rot_q1e3": 0.0, "contact_dist_mm": 0.0}  # noqa: E731
    return [Score(float(t), errors(model if body is None else body, model), {}, errors(cv, cv), None)
            for t in np.atleast_1d(stamps)]


def replay(fb, stamps, model, cv, body=None, scores=None):
    """The fallback's state after each stamp, one new score per stamp (the node's window: all kept)."""
    scores = deque() if scores is None else scores
    out = []
    for t in stamps:
        scores.extend(scored(model, cv, t, body))
        out.append(fb.update(float(t), scores))
    return out


ON_MODEL = {"body": False, "object": False}  # both parts start on the model


def test_the_fallback_switches_after_the_hold_and_back_with_hysteresis():
    fb = Fallback("auto", margin=0.1, hold_s=1.0, min_scored=10, starts_on_cv=ON_MODEL)
    t, scores = np.arange(0, 10, 0.1), deque()
    assert not any(s.any for s in replay(fb, t[:30], 105, 100, scores=scores))   # worse, but within the margin
    states = [s.body and s.object for s in replay(fb, t[30:42], 200, 100, scores=scores)]
    # the running mean passes the margin with the second score of 200, and 1 s later both parts switch
    assert states.index(True) == 11 and fb.switches == 2
    # from now on only the predictions made after the switch count: 105 against 100 lies between the
    # thresholds, so the parts stay on constant velocity
    assert all(s.body and s.object for s in replay(fb, t[42:52], 105, 100, scores=scores))
    states = [s.any for s in replay(fb, t[52:], 90, 100, scores=scores)]
    # since the switch the mean is no worse from the fifth score of 90 (10 x 105 + 5 x 90), and 1 s later back
    assert states.index(False) == 14 and fb.switches == 4
    too_few, enough = np.zeros(DEFAULT_MIN_SCORED - 1), np.zeros(DEFAULT_MIN_SCORED)  # the default count
    assert not Fallback("auto", hold_s=0.0, starts_on_cv=ON_MODEL).update(0.0, scored(500, 100, too_few)).any
    assert Fallback("auto", hold_s=0.0, starts_on_cv=ON_MODEL).update(0.0, scored(500, 100, enough)).object
    fb = Fallback("auto", hold_s=0.0)
    fb.set("auto", 0.1, 0.0, min_scored=5)  # as the node does for `ros2 param set ... fallback_min_scored 5`
    assert fb.update(0.0, scored(500, 100, np.zeros(5))).body
    assert Fallback("always").update(0.0, scored(1, 100, 0.0)) == ConstantVelocityParts(True, True)
    assert not Fallback("off").update(0, scored(500, 1, np.zeros(100))).any
    with pytest.raises(ValueError, match="fallback must be one of"):
        Fallback("sometimes")
    with pytest.raises(ValueError, match="min_scored must be at least 1"):
        Fallback("auto", min_scored=0)


def test_the_body_and_the_object_fall_back_on_their_own():
    """A model better than constant velocity on the body and worse on the object keeps its body; after a
    switch the scores that caused it are not evidence again, so a model that has become better gets its
    part back within the hold although the window's running mean is still the worse."""
    fb = Fallback("auto", margin=0.1, hold_s=0.5, min_scored=10, starts_on_cv=ON_MODEL)
    t, scores = np.arange(0, 4, 0.1), deque()
    states = replay(fb, t[:15], 300, 100, body=50, scores=scores)  # 10 scores, then the 0.5 s hold
    assert states[-1] == ConstantVelocityParts(body=False, object=True) and states[-2].object is False
    assert fb.switches == 1
    states = replay(fb, t[15:], 80, 100, body=50, scores=scores)   # the object now better than constant velocity
    # 10 scores made since the switch, then the hold: back, while the window's mean (300s and 80s) is still worse
    assert [s.object for s in states].index(False) == 14 and fb.switches == 2
    then = list(scores)[:30]  # the window when the object came back
    window = np.mean([s.model["trans_mm"] for s in then]) / np.mean([s.cv["trans_mm"] for s in then])
    assert window > 1.1 and not any(s.body for s in states)


def test_a_stream_starts_on_constant_velocitys_object_until_the_model_is_scored_better():
    """`STARTS_ON_CV`: the object on constant velocity, the body on the model, before any score; the object
    comes to the model once its running error has been no worse for the hold, and stays on constant
    velocity while the model is worse (no switch: it never left)."""
    assert STARTS_ON_CV == {"body": False, "object": True}
    fb = Fallback("auto", margin=0.1, hold_s=0.5, min_scored=10)
    assert fb.active == ConstantVelocityParts(body=False, object=True) and fb.unproven == ["object"]
    t, scores = np.arange(0, 4, 0.1), deque()
    states = replay(fb, t[:20], 80, 100, body=50, scores=scores)   # the model's object better
    # 10 scores, then 0.5 s with the mean no worse: the object comes to the model
    assert [s.object for s in states].index(False) == 14 and fb.switches == 1 and fb.unproven == []
    worse = Fallback("auto", margin=0.1, hold_s=0.5, min_scored=10)
    states = replay(worse, t, 300, 100, body=50, scores=deque())
    assert all(s.object and not s.body for s in states) and worse.switches == 0 and worse.unproven == ["object"]
    assert not Fallback("off").active.any and Fallback("always").unproven == []


def test_a_combined_prediction_takes_each_part_from_its_method():
    seq = handmade_sequence(60)
    model, cv = Predictor.baseline("zero_velocity", CFG, num_samples=3), Predictor.baseline("constant_velocity", CFG)
    history = history_of(seq, 0, CFG)
    by_model, by_cv = model.predict(history), cv.predict(history)
    mixed = combined(ConstantVelocityParts(body=False, object=True), by_model, by_cv, model, history.template)
    assert mixed.joints.shape == by_model.joints.shape and np.array_equal(mixed.joints, by_model.joints)
    assert all(np.array_equal(mixed.object_translation[k], by_cv.object_translation[0]) for k in range(3))
    assert np.array_equal(mixed.canonical["object_translation"][1], by_cv.canonical["object_translation"][0])
    assert np.array_equal(mixed.canonical["joints"], by_model.canonical["joints"])
    # the contacts are those of this body with this object: as the method itself makes them for its own pair
    assert np.array_equal(combined(ConstantVelocityParts(), by_model, by_cv, model, history.template).contact_labels,
                          by_model.contact_labels)
    again = model.combine(by_cv, by_cv, history.template)
    assert np.array_equal(again.contact_labels, by_cv.contact_labels)
    assert combined(ConstantVelocityParts(True, True), by_model, by_cv, model, history.template) is by_cv


def parts_of(chosen, by_model, by_cv, close=np.array_equal):
    """Per window, which method gave the body and which the object ("model", "cv")."""
    def which(c, m, v, key):
        return "model" if close(c[key], m[key]) else "cv" if close(c[key], v[key]) else "neither"
    return [(which(c, m, v, "joints"), which(c, m, v, "object_translation")) for c, m, v in zip(chosen, by_model, by_cv)]


def test_guarded_falls_back_from_a_bad_model_offline():
    """Zero velocity as the "model" on a bag where constant velocity is far better: the guarded method
    uses the model's body and constant velocity's object (STARTS_ON_CV) until its first futures are scored
    (10 scores) and the hold has passed, then each part from whichever its running scores say, ending on
    constant velocity for both."""
    seq = read_sequence_bag("bags/synthetic/test/synth_s1_0002_cylinder_push")
    zero, cv = Predictor.baseline("zero_velocity", CFG), Predictor.baseline("constant_velocity", CFG)
    windows = evaluation_windows([seq], CFG)
    guarded = Guarded(zero, margin=0.1, hold_s=0.5, min_scored=10)
    chosen = guarded_predictions(guarded, windows, CFG)
    by_cv = predict_windows(cv, windows, CFG)
    parts = parts_of(chosen, predict_windows(zero, windows, CFG), by_cv)
    # history ends: frame 9, 44, 79, ...; a switch needs 10 scores (frame 44) and 0.5 s more (frame 59)
    assert [body for body, _ in parts[:2]] == ["model"] * 2 and parts[-1] == ("cv", "cv") and len(windows) >= 6
    assert "neither" not in {p for pair in parts for p in pair}
    assert guarded.counts["windows_body_on_cv"] == sum(b == "cv" for b, _ in parts) >= 1
    # where the object stands still in a history the two predict the same object and `parts_of` names the model
    assert guarded.counts["windows_object_on_cv"] >= sum(o == "cv" for _, o in parts) >= 1
    result = evaluate({"zero_velocity": zero, "constant_velocity": cv,
                       "guarded": Guarded(zero, hold_s=0.5, min_scored=10)},
                      [seq], CFG, progress=False)["methods"]
    for key in ("mpjpe_h_mm", "trans_mm"):
        assert result["constant_velocity"][key] < result["guarded"][key] < result["zero_velocity"][key], key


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
    close = lambda a, b: np.allclose(a, b, atol=1e-9)  # noqa: E731
    recorded = guarded_predictions(Guarded(zero, margin=0.1, hold_s=0.5, min_scored=10), windows, CFG)
    assert parts_of(chosen, by_zero, by_cv, close) == parts_of(recorded, predict_windows(zero, windows, CFG),
                                                              predict_windows(cv, windows, CFG))
    # the fitted rotations are not the recorded ones: the tracked input reached the predictions
    assert not np.allclose(predict_windows(zero, windows, CFG)[0]["local_rotations"], by_zero[0]["local_rotations"],
                           atol=1e-3)
    with pytest.raises(ValueError, match="without noise or missing joints"):
        evaluate({"guarded": Guarded(zero)}, [seq], CFG, progress=False,
                 tracked=TrackedInput("positions", noise_m=0.01))
