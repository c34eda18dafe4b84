"""The Predictor's sampling settings: one SamplingConfig, changed between predictions by
`configure` (what the node's run-time parameters call)."""

import pytest

from coopdiff_core.correction import CorrectionConfig
from coopdiff_core.model.sampler import SamplingConfig
from coopdiff_core.predictor import Predictor

pytestmark = pytest.mark.unit


def test_settings_change_the_learned_predictor_and_bad_values_are_refused():
    predictor = Predictor.from_checkpoint(None, SamplingConfig(runtime="torch"))
    predictor.configure(num_samples=3, sampling_steps=7, correction=CorrectionConfig(), seed=11)
    assert (predictor.num_samples, predictor.sampling.sampling_steps, predictor.seed) == (3, 7, 11)
    assert predictor.name == "coopdiff+correction" and predictor.method.correction is not None
    predictor.configure(correction=None)
    assert predictor.name == "coopdiff" and predictor.method.correction is None
    with pytest.raises(ValueError, match="num_samples"):
        predictor.configure(num_samples=0)
    with pytest.raises(ValueError, match="sampling_steps"):
        predictor.configure(sampling_steps=-1)
    with pytest.raises(ValueError, match="start-up"):
        predictor.configure(runtime="onnxruntime")
    assert predictor.num_samples == 3 and predictor.sampling.sampling_steps == 7  # unchanged by the refusals
    predictor.configure(sampling_steps=0)  # the checkpoint's own
    assert predictor.method.steps == predictor.method.own_steps >= 1


def test_bad_sampling_values_are_refused_with_their_name():
    for bad, match in ((dict(sampler="euler"), "sampler"), (dict(runtime="tensorrt"), "runtime"),
                       (dict(runtime="onnxruntime", device="cuda:0"), "CPU only"), (dict(num_samples=0), "num_samples")):
        with pytest.raises(ValueError, match=match):
            SamplingConfig(**bad)
    assert SamplingConfig().network_runtime == "onnxruntime"
    assert SamplingConfig(device="cuda:0").network_runtime == "torch"


def test_a_baseline_refuses_sampling_settings():
    predictor = Predictor.baseline("constant_velocity")
    with pytest.raises(ValueError, match="learned methods only"):
        predictor.configure(correction=CorrectionConfig())
    with pytest.raises(ValueError, match="learned methods only"):
        predictor.configure(sampling_steps=5)
    predictor.configure(correction=None)  # off is what it does anyway
    predictor.configure(num_samples=2)
    assert predictor.num_samples == 2
