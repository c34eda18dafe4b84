"""The live pipeline without DDS (coopdiff_core.live): the input gate's checks and counts, its status
lines, and the guarded predictor that the node and `coopdiff-evaluate --methods guarded` share."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from coopdiff_core.data.windows import WindowConfig
from coopdiff_core.evaluate import Guarded, evaluation_windows, guarded_predictions, history_of
from coopdiff_core.live import GateLimits, GuardedPredictor, InputGate
from coopdiff_core.predictor import Predictor
from coopdiff_core.quality import Fallback

from .test_bags import handmade_sequence

pytestmark = pytest.mark.unit

CFG = WindowConfig()


def pose(seq, i):
    return {"positions": seq.joints[i], "confidence": None, "local_rotations": seq.local_rotations[i]}


def gate_for(seq, **limits):
    notes = []
    gate = InputGate(CFG.past, CFG.fps, GateLimits(**limits), log=lambda level, text: notes.append((level, text)))
    gate.buffer.set_template(seq.template)
    return gate, notes


def feed(gate, seq, frames, frame="map"):
    made = 0
    for i in frames:
        gate.arrived("HumanPose")
        made += gate.human(float(seq.stamps[i]), frame, pose(seq, i))
        gate.arrived("PoseStamped")
        made += gate.object(float(seq.stamps[i]), frame, seq.object_rotation[i], seq.object_translation[i])
    return made


def test_the_gate_makes_one_history_frame_per_paired_pose_and_reports_nothing_wrong():
    seq = handmade_sequence(20)
    gate, notes = gate_for(seq)
    assert gate.problem() == "waiting for hoi/human/pose"
    assert feed(gate, seq, range(20)) == 20
    assert gate.buffer.ready() and gate.problem() is None
    np.testing.assert_allclose(gate.buffer.history().joints, seq.joints[-CFG.past:], atol=1e-9)
    assert gate.counts["rejected"] == 0 and not [n for n in notes if n[0] == "warning"]


def test_the_gate_drops_what_it_cannot_use_counts_it_and_names_the_reason():
    seq = handmade_sequence(20)
    gate, notes = gate_for(seq, min_usable_joints=8)
    feed(gate, seq, range(10))
    gate.arrived("HumanPose")
    assert not gate.human(float(seq.stamps[5]), "map", pose(seq, 10))       # before the last stamp
    blind = pose(seq, 10) | {"positions": np.full((22, 3), np.nan)}
    gate.arrived("HumanPose")
    assert not gate.human(float(seq.stamps[10]), "map", blind)               # no usable joint
    gate.arrived("PoseStamped")
    assert not gate.object(float(seq.stamps[10]), "odom", seq.object_rotation[10], seq.object_translation[10])
    assert gate.counts["rejected"] == 2 and gate.counts["mixed_frames"] == 1
    warnings = [text for level, text in notes if level == "warning"]
    assert any("not after" in w for w in warnings) and any("usable body joints" in w for w in warnings)
    assert any("odom" in w for w in warnings)


def test_a_jump_restarts_the_history_and_a_missing_joint_is_filled_and_counted():
    seq = handmade_sequence(30)
    gate, notes = gate_for(seq)
    feed(gate, seq, range(12))
    moved = pose(seq, 12) | {"positions": seq.joints[12] + [5.0, 0, 0]}
    gate.human(float(seq.stamps[12]), "map", moved)
    assert gate.counts["jumps"] == 1 and not gate.buffer.ready() and "jumped" in gate.buffer.last_reset_reason
    missing = pose(seq, 13) | {"positions": seq.joints[13].copy()}
    missing["positions"][20] = np.nan
    gate.human(float(seq.stamps[13]), "map", missing)
    assert gate.counts["unseen_joints"] == 1


def test_the_gate_says_what_holds_the_input_up():
    seq = handmade_sequence(5)
    gate, _ = gate_for(seq)
    assert gate.problem() == "waiting for hoi/human/pose"
    for i in range(3):
        gate.arrived("HumanPose")
        gate.reject("HumanPose", "HumanPose contains NaN or inf")
        gate.arrived("PoseStamped")
        gate.object(float(seq.stamps[i]), "map", seq.object_rotation[i], seq.object_translation[i])
    assert gate.problem() == "no usable HumanPose yet: rejected 3 of the last 3 HumanPose messages: " \
                             "HumanPose contains NaN or inf"


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(["human", "object", "reject"]), st.integers(0, 39),
                          st.sampled_from(["map", "odom"]), st.floats(-3.0, 3.0)), max_size=60))
def test_any_message_sequence_leaves_the_gate_consistent(events):
    seq = handmade_sequence(40)
    gate, _ = gate_for(seq)
    for kind, i, frame, shift in events:
        stamp = float(seq.stamps[i])
        if kind == "human":
            gate.arrived("HumanPose")
            gate.human(stamp, frame, pose(seq, i) | {"positions": seq.joints[i] + shift})
        elif kind == "object":
            gate.arrived("PoseStamped")
            gate.object(stamp, frame, seq.object_rotation[i], seq.object_translation[i] + shift)
        else:
            gate.reject("HumanPose", f"bad message {i}")
        frames = gate.buffer.frames
        assert len(frames) <= CFG.past and all(b.stamp > a.stamp for a, b in zip(frames, list(frames)[1:]))
        assert all(np.isfinite(f.joints).all() and np.isfinite(f.object_translation).all() for f in frames)
        if gate.buffer.ready():
            assert len(gate.buffer.history().stamps) == CFG.past
        assert gate.problem() is None or isinstance(gate.problem(), str)


def test_the_guarded_predictor_starts_the_object_on_constant_velocity_and_scores_as_the_evaluation_does():
    seq = handmade_sequence(80)
    model = Predictor.baseline("zero_velocity", CFG)
    live = GuardedPredictor(model, Fallback("auto", min_scored=10, hold_s=0.5), window_s=10.0)
    first = live.predict(history_of(seq, 0, CFG))
    assert first.parts.object and not first.parts.body
    assert (live.method, live.object_method) == ("zero_velocity", "constant_velocity")
    warn, line = live.problem()
    assert not warn and "until the model has been scored better" in line
    # the same object offline: per window, what the stream published at the window's last history frame
    chosen = guarded_predictions(Guarded(model, min_scored=10, hold_s=0.5), evaluation_windows([seq], CFG), CFG)
    assert len(chosen) == len(evaluation_windows([seq], CFG))


def test_a_history_restart_drops_the_pending_predictions():
    seq = handmade_sequence(60)
    live = GuardedPredictor(Predictor.baseline("constant_velocity", CFG), Fallback("off"), window_s=10.0)
    for start in range(5):
        live.assess(live.predict(history_of(seq, start, CFG)))
    assert len(live.monitor.pending) == 5
    live.assess(live.predict(history_of(seq, 5, CFG)), resets=1)
    assert live.monitor.unscored == 5 and len(live.monitor.pending) == 1


def _pipeline(seq, published, **settings):
    from coopdiff_core.live import LivePipeline

    def publish(step, frame_id, object_id):
        published.append((float(step.history.stamps[-1]), frame_id, object_id, step))

    live = LivePipeline({"checkpoint": "constant_velocity", "fallback": "off", **settings}, publish)
    live.gate.buffer.set_template(seq.template)
    return live


def _wait(condition, timeout=20.0):
    import time
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.01)
    return condition()


def test_the_pipeline_predicts_each_history_once_on_its_worker_and_reports_it():
    seq = handmade_sequence(CFG.past + 5)
    published = []
    live = _pipeline(seq, published, frame_id="base_link")
    try:
        assert live.status() == (True, "waiting for hoi/human/pose")
        feed(live.gate, seq, range(CFG.past - 1))
        live.submit()  # not ready yet: nothing goes to the worker
        assert live.status()[1].startswith("filling history")
        for i in range(CFG.past - 1, CFG.past + 5):
            feed(live.gate, seq, [i])
            live.submit()
            live.submit()  # the same history again: predicted once
            assert _wait(lambda: live.counts["predictions"] + live.counts["dropped"] == i - CFG.past + 2)
    finally:
        live.close()
    assert live.counts["predictions"] == len(published) >= 1
    stamps = [p[0] for p in published]
    assert stamps == sorted(set(stamps)) and stamps[-1] == pytest.approx(seq.stamps[-1])
    assert {p[1] for p in published} == {"base_link"} and {p[2] for p in published} == {"object"}
    assert published[-1][3].published.joints.shape[-2:] == (22, 3)
    values = live.diagnostic_values()
    assert values["predictions"] == str(len(published)) and values["inference_latency_ms_p50"] != "-"
    assert live.status() == (False, "predicting")


def test_the_pipeline_checks_a_change_before_it_applies_it():
    seq = handmade_sequence(CFG.past)
    live = _pipeline(seq, [])
    try:
        with pytest.raises(ValueError, match="fallback must be one of"):
            live.check({"fallback": "sometimes"})
        assert live.settings["fallback"] == "off"  # checking applies nothing
        live.check({"fallback": False, "max_gap": 0.5})
        live.apply({"fallback": False, "max_gap": 0.5, "quality_window": 3.0, "horizon": 40})
        assert live.gate.limits.max_gap == 0.5 and live.guarded.monitor.window_s == 3.0
        assert live.guarded.horizon == 40 and live.guarded.fallback.mode == "off"
        live.apply({"fallback": "always"})
        assert live.guarded.fallback.mode == "always"
    finally:
        live.close()
    with pytest.raises(ValueError, match="fallback"):
        _pipeline(seq, [], fallback="never")


def test_a_worker_behind_predicts_the_waiting_history_before_it_scores():
    seq = handmade_sequence(CFG.past + 3)
    published = []
    live = _pipeline(seq, published)
    nxt = iter(range(CFG.past, CFG.past + 3))

    def newer_frame_arrives(step, frame_id, object_id):  # while the worker publishes
        published.append(float(step.history.stamps[-1]))
        i = next(nxt, None)
        if i is not None:
            feed(live.gate, seq, [i])
            live.submit()

    live._publish = newer_frame_arrives
    try:
        feed(live.gate, seq, range(CFG.past))
        live.submit()
        assert _wait(lambda: len(published) == 4)
    finally:
        live.close()
    assert published == [pytest.approx(t) for t in seq.stamps[CFG.past - 1:]]  # every history, none dropped
    assert live.counts["dropped"] == 0
    assert live.guarded.scoring_skipped == 3  # each one with a newer history waiting went unscored


def test_the_regions_follow_what_is_published_and_the_coverage_setting():
    from coopdiff_core.regions import calibrate

    from .test_regions import windows

    rng = np.random.default_rng(0)
    model_cal, cv_cal = calibrate(*windows(100, rng)), calibrate(*(3 * a for a in windows(100, rng)))
    seq = handmade_sequence(CFG.past + 2)
    published = []
    live = _pipeline(seq, published, coverage=0.8)
    live.calibrations = {"model": model_cal, "constant_velocity": cv_cal}
    try:
        feed(live.gate, seq, range(CFG.past))
        live.submit()
        assert _wait(lambda: len(published) == 1)
        step = published[-1][3]
        coverage, joint_r, object_r = step.regions
        assert coverage == 0.8 and joint_r.shape == (CFG.future, 22) and object_r.shape == (CFG.future,)
        assert np.all(joint_r > 0) and np.all(object_r > 0)
        # fallback off: both parts the model's, so both regions its calibration's
        from coopdiff_core.regions import motion
        body_m, object_m = motion(step.history.joints, step.history.object_translation, CFG.future, 1 / CFG.fps)
        np.testing.assert_allclose(joint_r, model_cal.radii(body_m, object_m, 0.8)[0])
        live.apply({"fallback": "always", "coverage": 0.95})  # constant velocity publishes: its regions
        feed(live.gate, seq, [CFG.past])
        live.submit()
        assert _wait(lambda: len(published) == 2)
        step = published[-1][3]
        body_m, object_m = motion(step.history.joints, step.history.object_translation, CFG.future, 1 / CFG.fps)
        assert step.regions[0] == 0.95
        np.testing.assert_allclose(step.regions[2], cv_cal.radii(body_m, object_m, 0.95)[1])
        live.calibrations = {"model": model_cal}  # constant velocity's missing: no regions rather than wrong ones
        feed(live.gate, seq, [CFG.past + 1])
        live.submit()
        assert _wait(lambda: len(published) == 3) and published[-1][3].regions is None
    finally:
        live.close()


def test_the_pipeline_scores_its_published_regions_and_reports_them():
    from coopdiff_core.regions import calibrate

    from .test_regions import windows

    cal = calibrate(*windows(100, np.random.default_rng(0)))
    seq = handmade_sequence(CFG.past + CFG.future + 6)
    published = []
    live = _pipeline(seq, published)
    live.calibrations = {"model": cal, "constant_velocity": cal}
    try:
        for i in range(len(seq.stamps)):
            feed(live.gate, seq, [i])
            live.submit()
            if i >= CFG.past - 1:
                assert _wait(lambda: len(published) == i - CFG.past + 2)
    finally:
        live.close()
    report = live.region_values()
    assert report["regions_scored"] >= 5  # the predictions whose whole future the stream showed
    assert 0 <= report["region_coverage_body"] <= 1 and 0 <= report["region_coverage_object"] <= 1
    assert report["coverage"] == 0.9 and report["region_level_body"] != 0.9  # adapted after the first score
    values = live.diagnostic_values()
    assert values["regions_scored"] == str(report["regions_scored"]) and "region_coverage_body" in values
