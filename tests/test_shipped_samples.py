"""The shipped checkpoint's samples, pinned: a refactor of the model, the sampler or the
Predictor must leave them unchanged. tests/fixtures/shipped_samples.npz holds what the code
produced once sample 0 started from zero noise (DDIM 5, K = 2, seed 0, the first two test
windows of a bundled bag); sample 1 stayed as it was since anchored in-painting took in the
body's joints, within 3e-7. A deliberate change of the samples remakes the file.
The eager torch network is the reference; the ONNX Runtime path must give the same samples
within 1e-4 (the same noise: each history is seeded by its stamp)."""

from pathlib import Path

import numpy as np
import pytest
import torch

from coopdiff_core.evaluate import evaluation_windows, history_of
from coopdiff_core.model.sampler import SamplingConfig
from coopdiff_core.predictor import Predictor
from coopdiff_core.io.bags import read_sequence_bag

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("runtime, tolerance", [("torch", 2e-5), ("onnxruntime", 1e-4)])
def test_the_shipped_model_samples_as_it_did(runtime, tolerance):
    torch.set_num_threads(1)
    expected = np.load(REPO / "tests" / "fixtures" / "shipped_samples.npz")
    seq = read_sequence_bag(REPO / "bags" / "synthetic" / "test" / "synth_s1_0002_cylinder_push")
    predictor = Predictor.from_checkpoint(None, SamplingConfig(num_samples=2, runtime=runtime))
    histories = [history_of(seq, s, predictor.cfg) for _, s in evaluation_windows([seq], predictor.cfg)[:2]]
    for i, pred in enumerate(predictor.predict_batch(histories)):
        for key in ("joints", "object_translation", "object_rotation"):
            np.testing.assert_allclose(getattr(pred, key), expected[f"{key}_{i}"], atol=tolerance, err_msg=key)
