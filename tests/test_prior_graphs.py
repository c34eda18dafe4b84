"""The priors (body, object rotation and translation) inside the ONNX Runtime graphs: they sample as the
eager torch module does. Apart from the priors' own tests because an export takes seconds; one model with
all three priors, none of them zero, so that a prior missing from the graphs changes the samples."""

import pytest
import torch

from coopdiff_core.model.coopdiff import CoopDiff, ModelConfig
from coopdiff_core.model.onnx_network import OnnxNetwork
from coopdiff_core.model.sampler import sample

from .test_object_priors import histories
from .test_onnx_network import TINY

pytestmark = pytest.mark.integration


def test_the_priors_together_in_the_onnx_graphs(tmp_path):
    torch.manual_seed(0)
    model = CoopDiff(ModelConfig(variant="coopdiff", body_prior=True, rotation_prior=True, translation_prior=True,
                                 **TINY)).eval()
    with torch.no_grad():  # a body prior that is not zero, so both paths must add it alike
        model.prior_weight.normal_(0, 0.01)
        model.prior_bias.normal_(0, 0.01)
    history = histories()
    network = OnnxNetwork(model, threads=1, cache=tmp_path, sampler_steps=(1,))
    for steps in (1, 5):  # in the one sampler graph, then step by step
        runs = [sample(model, history, 2, "ddim", steps, torch.Generator().manual_seed(7), network=n)
                for n in (None, network)]
        torch.testing.assert_close(runs[1], runs[0], atol=1e-4, rtol=0)
    without = CoopDiff(ModelConfig(variant="coopdiff", **TINY)).eval()
    without.load_state_dict({k: v for k, v in model.state_dict().items() if k in without.state_dict()})
    plain = sample(without, history, 2, "ddim", 5, torch.Generator().manual_seed(7))
    assert (plain - runs[0]).abs().max() > 1e-3  # the priors move the samples: the check above can fail
