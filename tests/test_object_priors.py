"""The object priors (ModelConfig.rotation_prior, ModelConfig.translation_prior): constant velocity's
rotation or translation as the object head's reference, a model with those head rows zeroed predicting
it, the ONNX graphs carrying it, and coopdiff-train adding it to a checkpoint without."""

import json

import pytest
import torch
from torch.utils.data import DataLoader

from coopdiff_core.cli.train import main as train_main
from coopdiff_core.data.windows import WindowConfig, WindowDataset
from coopdiff_core.model import baselines
from coopdiff_core.model.checkpoint import load_checkpoint
from coopdiff_core.model.coopdiff import CoopDiff, ModelConfig, rotation_reference, translation_reference
from coopdiff_core.model.sampler import sample
from coopdiff_core.train import OBJECT_PRIORS

from .test_bags import handmade_sequence
from .test_body_prior import bags  # noqa: F401 (a fixture)
from .test_onnx_network import TINY

pytestmark = pytest.mark.unit

# prior -> (the history's key, its reference function)
REFERENCES = {"rotation_prior": ("obj_rot6d", rotation_reference),
              "translation_prior": ("obj_trans", translation_reference)}


def histories(n: int = 3) -> dict:
    windows = WindowDataset([handmade_sequence(60)], WindowConfig(object_points=32))
    batch = next(iter(DataLoader(windows, batch_size=n, shuffle=False)))
    return {k: v[:, :10] if v.dim() > 1 and v.shape[1] == 35 else v for k, v in batch.items()}


def tiny_prior_model(prior: str, zero_rows: bool) -> CoopDiff:
    torch.manual_seed(0)
    model = CoopDiff(ModelConfig(variant="coopdiff", **{prior: True}, **TINY)).eval()
    head, rows = model.object_head_rows(getattr(model.cfg, OBJECT_PRIORS[prior]))
    with torch.no_grad():
        if zero_rows:
            head.weight[rows].zero_()
            head.bias[rows].zero_()
        else:  # a head that is not zero, so both paths must add the reference alike
            head.bias[rows].normal_(0, 0.1)
    return model


@pytest.mark.parametrize("key", ["obj_rot6d", "obj_trans"])
def test_the_reference_is_constant_velocitys(key):
    history = histories()
    reference_of = {"obj_rot6d": rotation_reference, "obj_trans": translation_reference}[key]
    reference = reference_of(history[key], 25)
    expected = baselines.extrapolate(history, 10, 25, constant_velocity=True)[key][:, 0]
    torch.testing.assert_close(reference[:, 10:], expected, atol=1e-5, rtol=0)
    torch.testing.assert_close(reference[:, :10], history[key])


@pytest.mark.parametrize("prior", sorted(REFERENCES))
def test_a_model_with_zeroed_rows_predicts_constant_velocity_there(prior):
    model, history = tiny_prior_model(prior, zero_rows=True), histories()
    x = sample(model, history, 2, "ddim", 5, torch.Generator().manual_seed(1))
    columns = getattr(model.cfg, OBJECT_PRIORS[prior])
    key, reference_of = REFERENCES[prior]
    reference = reference_of(history[key], 25)
    for k in range(2):  # noise moves the other columns, not these
        torch.testing.assert_close(x[:, k, :, columns], reference, atol=1e-5, rtol=0)
    others = torch.ones(model.cfg.state_dim, dtype=torch.bool)
    others[columns] = False
    assert not torch.allclose(x[:, 0, 10:, others], x[:, 1, 10:, others])


@pytest.mark.parametrize("prior", sorted(REFERENCES))
def test_train_adds_an_object_prior_with_its_rows_at_zero(prior, bags, tmp_path):  # noqa: F811
    tiny = dict(width=32, heads=2, encoder_layers=1, decoder_layers=1, contact_tokens=4, object_points=32)
    base = [str(bags), "--steps", "2", "1", "1", "--batch-size", "4"]
    train_main(base + ["--model-config", json.dumps(tiny), "--out", str(tmp_path / "plain")])
    plain = tmp_path / "plain" / "model.safetensors"
    train_main(base + ["--model-config", json.dumps({**tiny, prior: True}), "--out",
                       str(tmp_path / "prior"), "--init", str(plain), "--stages", "3", "--lr", "0"])
    start, model = load_checkpoint(plain)[0], load_checkpoint(tmp_path / "prior" / "model.safetensors")[0]
    columns = getattr(model.cfg, OBJECT_PRIORS[prior])
    head, rows = model.object_head_rows(columns)
    start_head = start.object_head_rows(columns)[0]
    assert getattr(model.cfg, prior) and torch.equal(head.weight[rows], torch.zeros(rows.stop - rows.start, 32))
    kept = torch.ones(head.weight.shape[0], dtype=torch.bool)
    kept[rows] = False
    assert kept.sum() > 0 and torch.equal(head.weight[kept], start_head.weight[kept])
    after, before = model.state_dict(), start.state_dict()
    assert all(torch.equal(after[k], before[k]) for k in before if "object_decoder.head" not in k)
