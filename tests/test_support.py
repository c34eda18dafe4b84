"""Contact support (coopdiff_core.support): the contact regions a model learned from, recorded at
training, and the fallback's constant velocity for histories that touch others."""

from dataclasses import replace

import numpy as np
import pytest

from coopdiff_core.body import JOINT
from coopdiff_core.data.windows import WindowConfig, WindowDataset
from coopdiff_core.evaluate import Guarded, evaluate, evaluation_windows, guarded_predictions, predict_windows
from coopdiff_core.model.sampler import SamplingConfig
from coopdiff_core.predictor import Predictor
from coopdiff_core.quality import ConstantVelocityParts, Fallback
from coopdiff_core.support import DEFAULT_MIN_SHARE, ContactSupport, training_contact_support

from .test_bags import handmade_sequence

pytestmark = pytest.mark.unit

CFG = WindowConfig()
SHOULDER = JOINT["right_shoulder"]  # the handmade sequence touches it, the right elbow and wrist in every frame
ON_MODEL = {"body": False, "object": False}  # both parts start on the model, so that only the support decides


def shares_without(region: int, share: float = 0.0) -> np.ndarray:
    shares = np.ones(22)
    shares[region] = share
    return shares


def test_training_support_counts_each_history_once_with_its_draw_weight():
    touching = handmade_sequence(45)
    free = replace(touching, name="free", contact_regions=np.full_like(touching.contact_regions, -1))
    late = replace(touching, name="late", contact_regions=np.where(np.arange(45)[:, None] >= 20,
                                                                   touching.contact_regions, -1))
    plain = training_contact_support(WindowDataset([touching, free], CFG))
    assert plain[SHOULDER] == pytest.approx(0.5) and plain[JOINT["head"]] == 0.0
    weighted = training_contact_support(WindowDataset([touching, free], CFG, groups=[0, 1], group_weights=[1, 3]))
    assert weighted[SHOULDER] == pytest.approx(0.25)  # each folder draws by its weight, whatever its size
    # 11 windows (45 frames, 35 per window); the history (first 10 frames) of window s touches once s + 9 >= 20
    expected = sum(s + CFG.past - 1 >= 20 for s in range(11)) / 11
    assert training_contact_support(WindowDataset([late], CFG))[SHOULDER] == pytest.approx(expected)


def test_unsupported_regions_and_the_fallbacks_choice():
    support = ContactSupport(shares_without(SHOULDER, 0.001))
    labels = np.zeros((CFG.past, 22), dtype=bool)
    labels[-1, [SHOULDER, JOINT["right_wrist"]]] = True
    assert support.unsupported(labels, DEFAULT_MIN_SHARE) == [SHOULDER]
    assert support.unsupported(labels, 0.0) == [] and support.unsupported(labels, 0.0005) == []
    assert support.unsupported(np.zeros_like(labels), DEFAULT_MIN_SHARE) == []
    assert "right_shoulder (0.10% of training histories)" in support.describe([SHOULDER])
    model, object_only = ConstantVelocityParts(), ConstantVelocityParts(object=True)
    both = ConstantVelocityParts(body=True, object=True)
    fallback = Fallback("auto", support=support, starts_on_cv=ON_MODEL)
    # the object the model has not seen handled so: constant velocity's object, the model's body
    assert fallback.choose(labels) == (object_only, [SHOULDER]) and fallback.unsupported_histories == 1
    assert fallback.choose(np.zeros_like(labels)) == (model, []) and not fallback.active.any  # per history
    assert Fallback("off", support=support).choose(labels) == (model, [])
    assert Fallback("always", support=support).choose(labels) == (both, [])
    assert Fallback("auto", starts_on_cv=ON_MODEL).choose(labels) == (model, [])  # a model that records no support: the scores alone
    fallback.set("auto", 0.1, 0.5, 60, min_support=0.0)  # as `ros2 param set ... fallback_min_support 0.0`
    assert fallback.choose(labels) == (model, [])
    with pytest.raises(ValueError, match="min_support must be a share"):
        Fallback("auto", min_support=2.0)
    with pytest.raises(ValueError, match="contact_support must be 22"):
        ContactSupport([0.5] * 21)


def test_guarded_uses_constant_velocitys_object_from_the_first_history_beyond_the_support():
    """Zero velocity as the "model", told it never saw the right arm touch anything: every history of
    the handmade sequence touches the right elbow or wrist (as the body model finds them), so constant
    velocity's object is published from the first window on, before any score, with the model's body;
    with the check off, the first windows are the model's."""
    seq = handmade_sequence(120)
    zero, cv = Predictor.baseline("zero_velocity", CFG), Predictor.baseline("constant_velocity", CFG)
    arm = np.ones(22)
    arm[[SHOULDER, JOINT["right_elbow"], JOINT["right_wrist"]]] = 0.0
    zero.support = ContactSupport(arm)
    windows = evaluation_windows([seq], CFG)
    by_zero, by_cv = predict_windows(zero, windows, CFG), predict_windows(cv, windows, CFG)
    same = lambda a, b, key="joints": np.array_equal(a[key], b[key])  # noqa: E731
    guarded = Guarded(zero, min_scored=10)
    chosen = guarded_predictions(guarded, windows, CFG)
    assert all(same(c, v, "object_translation") for c, v in zip(chosen, by_cv))
    assert all(same(c, z) for c, z in zip(chosen, by_zero))  # the body: the model's (no switch by the scores)
    assert guarded.counts["unsupported_histories"] == guarded.counts["stream_histories"] == 120 - CFG.past + 1
    assert guarded.counts["windows_object_on_cv"] == len(windows)
    assert guarded.counts["windows_body_on_cv"] == 0 and guarded.counts["fallback_switches"] == 0
    unchecked = Guarded(zero, min_scored=10, min_support=0.0)
    chosen = guarded_predictions(unchecked, windows, CFG)
    assert same(chosen[0], by_zero[0]) and unchecked.counts["unsupported_histories"] == 0
    result = evaluate({"guarded": Guarded(zero, min_scored=10)}, [seq], CFG, progress=False)["methods"]["guarded"]
    assert result["windows_object_on_cv"] == len(windows)


def test_the_shipped_model_records_the_contacts_it_learned_from():
    support = Predictor.from_checkpoint(None, SamplingConfig(runtime="torch")).support  # no graph export
    assert support is not None and np.all((support.shares >= 0) & (support.shares <= 1))
    assert min(support.shares[JOINT["left_wrist"]], support.shares[JOINT["right_wrist"]]) > 0.3
    # no real or synthetic training clip carries an object on the back (the BEHAVE sample's backpack)
    assert all(support.shares[JOINT[n]] < DEFAULT_MIN_SHARE for n in ("spine1", "spine2", "spine3"))
