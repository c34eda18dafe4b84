"""The Predictor's run-time settings (what the node's run-time parameters call)."""

import pytest

from coopdiff_core.predictor import Predictor


def test_settings_change_the_learned_predictor_and_bad_values_are_refused():
    predictor = Predictor.from_checkpoint()
    predictor.set_num_samples(3)
    predictor.set_sampling_steps(7)
    predictor.set_correction(True)
    predictor.set_seed(11)
    assert predictor.num_samples == 3 and predictor.method.steps == 7 and predictor.seed == 11
    assert predictor.name == "coopdiff+correction" and predictor.method.correction is not None
    predictor.set_correction(False)
    assert predictor.name == "coopdiff" and predictor.method.correction is None
    with pytest.raises(ValueError, match="num_samples"):
        predictor.set_num_samples(0)
    with pytest.raises(ValueError, match="sampling_steps"):
        predictor.set_sampling_steps(0)
    assert predictor.num_samples == 3 and predictor.method.steps == 7


def test_a_baseline_refuses_sampling_settings():
    predictor = Predictor.baseline("constant_velocity")
    with pytest.raises(ValueError, match="learned methods only"):
        predictor.set_correction(True)
    with pytest.raises(ValueError, match="learned methods only"):
        predictor.set_sampling_steps(5)
    predictor.set_correction(False)  # off is what it does anyway
    predictor.set_num_samples(2)
    assert predictor.num_samples == 2
