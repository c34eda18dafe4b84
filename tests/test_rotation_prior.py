"""The rotation prior (ModelConfig.rotation_prior): constant velocity's rotation as the object head's
reference, a model with zeroed rotation rows predicting it, the ONNX graphs carrying it, and
coopdiff-train adding it to a checkpoint without."""

import json

import torch
from torch.utils.data import DataLoader

from coopdiff_core.cli.train import main as train_main
from coopdiff_core.data.windows import WindowConfig, WindowDataset
from coopdiff_core.model import baselines
from coopdiff_core.model.checkpoint import load_checkpoint
from coopdiff_core.model.coopdiff import CoopDiff, ModelConfig, rotation_reference
from coopdiff_core.model.onnx_network import OnnxNetwork
from coopdiff_core.model.sampler import sample

from .test_bags import handmade_sequence
from .test_body_prior import bags  # noqa: F401 (a fixture)
from .test_onnx_network import TINY


def histories(n: int = 3) -> dict:
    windows = WindowDataset([handmade_sequence(60)], WindowConfig(object_points=32))
    batch = next(iter(DataLoader(windows, batch_size=n, shuffle=False)))
    return {k: v[:, :10] if v.dim() > 1 and v.shape[1] == 35 else v for k, v in batch.items()}


def tiny_rotation_model(zero_rows: bool) -> CoopDiff:
    torch.manual_seed(0)
    model = CoopDiff(ModelConfig(variant="coopdiff", rotation_prior=True, **TINY)).eval()
    head, rows = model.object_rotation_rows()
    with torch.no_grad():
        if zero_rows:
            head.weight[rows].zero_()
            head.bias[rows].zero_()
        else:  # a head that is not zero, so both paths must add the reference alike
            head.bias[rows].normal_(0, 0.1)
    return model


def test_the_reference_is_constant_velocitys_rotation():
    history = histories()
    reference = rotation_reference(history["obj_rot6d"], 25)
    expected = baselines.extrapolate(history, 10, 25, constant_velocity=True)["obj_rot6d"][:, 0]
    torch.testing.assert_close(reference[:, 10:], expected, atol=1e-5, rtol=0)
    torch.testing.assert_close(reference[:, :10], history["obj_rot6d"])


def test_a_model_with_zeroed_rotation_rows_predicts_constant_velocitys_rotation():
    model, history = tiny_rotation_model(zero_rows=True), histories()
    x = sample(model, history, 2, "ddim", 5, torch.Generator().manual_seed(1))
    r = model.cfg.human_stream_dim + 3
    reference = rotation_reference(history["obj_rot6d"], 25)
    for k in range(2):  # noise moves the other columns, not the rotation
        torch.testing.assert_close(x[:, k, :, r:], reference, atol=1e-5, rtol=0)
    assert not torch.allclose(x[:, 0, 10:, :r], x[:, 1, 10:, :r])


def test_the_onnx_graphs_carry_the_rotation_prior(tmp_path):
    model, history = tiny_rotation_model(zero_rows=False), histories()
    network = OnnxNetwork(model, threads=1, cache=tmp_path)
    runs = [sample(model, history, 2, "ddim", 5, torch.Generator().manual_seed(7), network=n) for n in (None, network)]
    torch.testing.assert_close(runs[1], runs[0], atol=1e-4, rtol=0)


def test_train_adds_a_rotation_prior_with_the_rotation_rows_at_zero(bags, tmp_path):  # noqa: F811
    tiny = dict(width=32, heads=2, encoder_layers=1, decoder_layers=1, contact_tokens=4, object_points=32)
    base = [str(bags), "--steps", "2", "1", "1", "--batch-size", "4"]
    train_main(base + ["--model-config", json.dumps(tiny), "--out", str(tmp_path / "plain")])
    plain = tmp_path / "plain" / "model.safetensors"
    train_main(base + ["--model-config", json.dumps({**tiny, "rotation_prior": True}), "--out",
                       str(tmp_path / "rotation"), "--init", str(plain), "--stages", "3", "--lr", "0"])
    start, model = load_checkpoint(plain)[0], load_checkpoint(tmp_path / "rotation" / "model.safetensors")[0]
    head, rows = model.object_rotation_rows()
    assert model.cfg.rotation_prior and torch.equal(head.weight[rows], torch.zeros(6, 32))
    assert torch.equal(head.weight[:3], start.object_rotation_rows()[0].weight[:3])
    after, before = model.state_dict(), start.state_dict()
    assert all(torch.equal(after[k], before[k]) for k in before if "object_decoder.head" not in k)
