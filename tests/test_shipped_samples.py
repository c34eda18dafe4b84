"""The shipped checkpoints' samples, pinned: a refactor of the model, the sampler or the
Predictor must leave them unchanged. tests/fixtures/shipped_samples.npz holds what the teacher
(DDIM 5, K = 2, seed 0, the first two test windows of a bundled bag) gave once sample 0 started
from zero noise; tests/fixtures/student_samples.npz what the embedded, distilled model gives with
its own single step. A deliberate change of the samples remakes the file (`make_fixture` below).
The eager torch network is the reference; the ONNX Runtime path (the student's in its one sampler graph)
must give the same samples within 1e-4 (the same noise: each history is seeded by its stamp)."""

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


FIXTURES = {"teacher": "shipped_samples.npz", "embedded": "student_samples.npz"}


def shipped_samples(checkpoint: str, runtime: str) -> list:
    seq = read_sequence_bag(REPO / "bags" / "synthetic" / "test" / "synth_s1_0002_cylinder_push")
    predictor = Predictor.from_checkpoint(checkpoint, SamplingConfig(num_samples=2, runtime=runtime))
    if runtime == "onnxruntime":  # the student samples in its one sampler graph, the teacher step by step
        assert predictor.method.network.sampler_steps == ((1,) if checkpoint == "embedded" else ())
    histories = [history_of(seq, s, predictor.cfg) for _, s in evaluation_windows([seq], predictor.cfg)[:2]]
    return predictor.predict_batch(histories)


def make_fixture(checkpoint: str) -> None:
    """Remake a checkpoint's fixture from the eager torch path (a deliberate change of its samples)."""
    torch.set_num_threads(1)
    arrays = {f"{key}_{i}": getattr(pred, key) for i, pred in enumerate(shipped_samples(checkpoint, "torch"))
              for key in ("joints", "object_translation", "object_rotation")}
    np.savez(REPO / "tests" / "fixtures" / FIXTURES[checkpoint], **arrays)


@pytest.mark.parametrize("checkpoint", sorted(FIXTURES))
@pytest.mark.parametrize("runtime, tolerance", [("torch", 2e-5), ("onnxruntime", 1e-4)])
def test_the_shipped_models_sample_as_they_did(checkpoint, runtime, tolerance):
    torch.set_num_threads(1)
    expected = np.load(REPO / "tests" / "fixtures" / FIXTURES[checkpoint])
    for i, pred in enumerate(shipped_samples(checkpoint, runtime)):
        for key in ("joints", "object_translation", "object_rotation"):
            np.testing.assert_allclose(getattr(pred, key), expected[f"{key}_{i}"], atol=tolerance, err_msg=key)
