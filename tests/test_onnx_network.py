"""The ONNX Runtime path: the same samples as the eager torch network for fixed noise, for
variants with and without two branches, contacts and HIM, step by step and with the whole sampler in
one graph; exported once and cached by content.

The two paths' x0 estimates differ by about 1e-6 (float32 rounding in other operation orders).
Without the correction the samples stay that close. The correction's discrete choices (which
part is in contact, whether a sample is left alone) can flip on such a difference and move a
few values further, so with it on the test asks for almost all of them to agree."""

import pytest
import torch
from torch.utils.data import DataLoader

from coopdiff_core.correction import InteractionCorrection
from coopdiff_core.data.windows import WindowConfig, WindowDataset
from coopdiff_core.model.coopdiff import CoopDiff, ModelConfig
from coopdiff_core.model.onnx_network import OnnxExportError, OnnxNetwork, export_graphs, model_digest
from coopdiff_core.model.sampler import sample

from .test_bags import handmade_sequence

pytestmark = pytest.mark.integration

TINY = dict(width=32, heads=2, encoder_layers=1, decoder_layers=2, contact_tokens=4, window=WindowConfig(object_points=32),
            diffusion_steps=50)


@pytest.fixture(scope="module")
def batch():
    ds = WindowDataset([handmade_sequence(60)], WindowConfig(object_points=32))
    full = next(iter(DataLoader(ds, batch_size=3, shuffle=False)))
    return {k: v[:, :10] if v.dim() > 1 and v.shape[1] == 35 else v for k, v in full.items()}  # histories


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """One graph cache for the module: a model exported by one test is found by the next."""
    return tmp_path_factory.mktemp("onnx")


def tiny_model(variant: str) -> CoopDiff:
    torch.manual_seed(0)
    model = CoopDiff(ModelConfig(variant=variant, **TINY)).eval()
    model.use_him = hasattr(model, "him")
    for name, p in model.named_parameters():  # HIM's zero-initialised layers must count too
        if name.startswith(("him_in", "him_out")):
            torch.nn.init.normal_(p, std=0.05)
    return model


@pytest.mark.parametrize("variant", ["baseline", "cont", "coopdiff"])
def test_the_onnx_runtime_samples_match_the_torch_ones(variant, batch, cache):
    """One DDIM step runs in the one sampler graph, its correction after it; DDIM-5, DDPM and the
    correction between steps run step by step."""
    model = tiny_model(variant)
    network = OnnxNetwork(model, threads=1, cache=cache, sampler_steps=(1,))
    in_one_graph = []
    whole = network.sample
    network.sample = lambda *args: in_one_graph.append(args[-1]) or whole(*args)
    for k, sampler, steps in ((1, "ddim", 1), (4, "ddim", 1), (2, "ddim", 5), (2, "ddpm", 5)):
        runs = [sample(model, batch, k, sampler, steps, torch.Generator().manual_seed(7), network=n)
                for n in (None, network)]
        assert runs[0].shape == (3, k, 35, model.cfg.state_dim)
        torch.testing.assert_close(runs[1], runs[0], atol=1e-4, rtol=0)
    assert in_one_graph == [1, 1]
    for steps in (5, 1):
        corrected = [sample(model, batch, 2, "ddim", steps, torch.Generator().manual_seed(7), InteractionCorrection(),
                            network=n) for n in (None, network)]
        off = (corrected[1] - corrected[0]).abs() > 1e-4
        assert off.float().mean() < 0.01
    assert in_one_graph == [1, 1, 1]
    plain = sample(model, batch, 2, "ddim", 1, torch.Generator().manual_seed(7), network=network)
    assert (plain - corrected[1]).abs().max() > 1e-3  # the correction moved the one graph's output


def test_graphs_are_exported_once_and_follow_the_weights(cache):
    model = tiny_model("coopdiff")
    first = export_graphs(model, cache, sampler_steps=(1,))
    assert set(first) == {"encode", "denoise", "sample1"}
    stamps = {k: p.stat().st_mtime_ns for k, p in first.items()}
    assert export_graphs(model, cache, sampler_steps=(1,)) == first
    assert {k: p.stat().st_mtime_ns for k, p in first.items()} == stamps  # from the cache
    assert first["denoise"].parent.name == model_digest(model)
    with torch.no_grad():
        model.object_decoder.head.bias.add_(0.1)
    assert model_digest(model) != first["denoise"].parent.name  # other weights, other graphs


def test_a_damaged_cached_graph_is_reported_with_its_path(cache):
    model = tiny_model("cont")
    paths = export_graphs(model, cache)  # exported by the first test
    paths["denoise"].write_bytes(b"not a graph")
    with pytest.raises(OnnxExportError, match="denoise.onnx: not a loadable ONNX graph"):
        OnnxNetwork(model, cache=cache)
