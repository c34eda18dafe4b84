"""The priors (body, object rotation and translation) inside the ONNX Runtime graphs: they sample as the
eager torch module does. Apart from the priors' own tests because each export takes seconds."""

import pytest
import torch
from torch.utils.data import DataLoader

from coopdiff_core.model.coopdiff import CoopDiff, ModelConfig
from coopdiff_core.model.onnx_network import OnnxNetwork
from coopdiff_core.model.sampler import sample

from .test_body_prior import tiny_prior_model as tiny_body_prior_model
from .test_body_prior import windows  # noqa: F401 (a fixture)
from .test_object_priors import REFERENCES, histories, tiny_prior_model
from .test_onnx_network import TINY

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("prior", sorted(REFERENCES))
def test_the_onnx_graphs_carry_the_prior(prior, tmp_path):
    model, history = tiny_prior_model(prior, zero_rows=False), histories()
    network = OnnxNetwork(model, threads=1, cache=tmp_path)
    runs = [sample(model, history, 2, "ddim", 5, torch.Generator().manual_seed(7), network=n) for n in (None, network)]
    torch.testing.assert_close(runs[1], runs[0], atol=1e-4, rtol=0)


def test_the_priors_together_in_the_onnx_graphs(tmp_path):
    torch.manual_seed(0)
    model = CoopDiff(ModelConfig(variant="coopdiff", rotation_prior=True, translation_prior=True, **TINY)).eval()
    history = histories()
    network = OnnxNetwork(model, threads=1, cache=tmp_path)
    runs = [sample(model, history, 2, "ddim", 5, torch.Generator().manual_seed(7), network=n) for n in (None, network)]
    torch.testing.assert_close(runs[1], runs[0], atol=1e-4, rtol=0)


def test_the_onnx_graphs_carry_the_body_prior(windows, tmp_path):  # noqa: F811
    model = tiny_body_prior_model()
    with torch.no_grad():  # a prior and a head that are not zero, so both paths must add them alike
        model.prior_weight.normal_(0, 0.01)
        model.prior_bias.normal_(0, 0.01)
    batch = next(iter(DataLoader(windows, batch_size=3, shuffle=False)))
    history = {k: v[:, :10] if v.dim() > 1 and v.shape[1] == 35 else v for k, v in batch.items()}
    network = OnnxNetwork(model, threads=1, cache=tmp_path)
    runs = [sample(model, history, 2, "ddim", 5, torch.Generator().manual_seed(7), network=n) for n in (None, network)]
    torch.testing.assert_close(runs[1], runs[0], atol=1e-4, rtol=0)
