"""The body prior (coopdiff_core/model/body_prior.py): the ridge fit, a model starting as its
prediction, the ONNX graphs carrying it, and coopdiff-train adding one to a checkpoint without."""

import json

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from coopdiff_core.cli.train import main as train_main
from coopdiff_core.data.windows import WindowConfig, WindowDataset
from coopdiff_core.model import body_prior
from coopdiff_core.model.checkpoint import load_checkpoint
from coopdiff_core.model.coopdiff import CoopDiff, ModelConfig
from coopdiff_core.model.sampler import sample
from coopdiff_core.train import fit_body_prior, observed

from coopdiff_core.io.bags import write_sequence_bag
from coopdiff_core.sequence import build_sequence

from .test_bags import handmade_sequence
from .test_onnx_network import TINY

pytestmark = pytest.mark.unit


class AcceleratingJoints:
    """Windows of joints each moving at its own constant acceleration: the future's residual over
    constant velocity is linear in the history's steps, so a ridge fit must recover it."""

    def __init__(self, n: int, cfg: WindowConfig, rigid: bool = False):
        """`rigid`: the joints of a window share one velocity and acceleration, as a body's do."""
        self.cfg, self.window_weights = cfg, None
        rng = np.random.default_rng(0)
        t = np.arange(cfg.length, dtype=np.float64)[:, None, None]
        start = rng.normal(0, 0.5, (n, 1, 22, 3))
        velocity, accel = (rng.normal(0, s, (n, 1, 1 if rigid else 22, 3)) for s in (0.05, 0.002))
        self.joints = torch.from_numpy(start + velocity * t + 0.5 * accel * t**2).float()

    def __len__(self):
        return len(self.joints)

    def __getitem__(self, i):
        return {"joints": self.joints[i]}


def test_the_ridge_fit_recovers_a_linear_future():
    cfg = WindowConfig()
    train, test = AcceleratingJoints(400, cfg), AcceleratingJoints(50, cfg)
    test.joints = test.joints.flip(0) * 0.7  # other windows than the fitted ones
    weight, bias = body_prior.fit(train, ridge=1e-6, progress=False, levels=(0.0,))
    assert weight.shape == (cfg.future * 66, body_prior.feature_dim(cfg.past)) and bias.shape == (cfg.future * 66,)
    ref = body_prior.reference(test.joints[:, : cfg.past], weight, bias)
    assert torch.equal(ref[:, : cfg.past], test.joints[:, : cfg.past].reshape(50, cfg.past, 66))
    truth = test.joints[:, cfg.past:].reshape(50, cfg.future, 66)
    cv = body_prior.constant_velocity(test.joints[:, : cfg.past], cfg.future)
    assert (cv - truth).abs().max() > 0.05  # constant velocity alone misses the acceleration
    assert (ref[:, cfg.past:] - truth).abs().max() < 1e-3


def test_the_prior_fitted_under_tracker_noise_damps_it():
    """Constant velocity repeats a noisy last step over the whole future; the fit on noisy histories
    (the default) must keep far closer to the truth from a noisy history than a fit on clean ones."""
    cfg = WindowConfig()
    train, test = AcceleratingJoints(6000, cfg, rigid=True), AcceleratingJoints(200, cfg, rigid=True)
    test.joints = test.joints.flip(0) * 0.7
    truth = test.joints[:, cfg.past:].reshape(200, cfg.future, 66)
    noisy = body_prior.with_tracker_noise(test.joints[:, : cfg.past], (0.01,), torch.Generator().manual_seed(1))
    assert not torch.equal(noisy, test.joints[:, : cfg.past])

    def error(fitted, history):
        return float((body_prior.reference(history, *fitted)[:, cfg.past:] - truth).norm(dim=-1).mean())

    clean_fit = body_prior.fit(train, progress=False, levels=(0.0,))
    noisy_fit = body_prior.fit(train, progress=False)
    cv = float((body_prior.constant_velocity(noisy, cfg.future) - truth).norm(dim=-1).mean())
    assert error(noisy_fit, noisy) < 0.5 * min(error(clean_fit, noisy), cv)
    assert error(noisy_fit, test.joints[:, : cfg.past]) < 0.5 * cv  # and it still predicts clean histories


def test_training_conditions_on_noisy_histories_and_scores_against_the_truth():
    batch = {"joints": torch.zeros(4, 35, 22, 3), "object_translation": torch.zeros(4, 35, 3)}
    seen = observed(batch, 10, (0.01,))
    assert seen["joints"][:, :10].abs().max() > 0 and torch.equal(seen["joints"][:, 10:], batch["joints"][:, 10:])
    assert seen["object_translation"] is batch["object_translation"] and batch["joints"].abs().max() == 0
    assert observed(batch, 10, (0.0,)) is None


def tiny_prior_model() -> CoopDiff:
    torch.manual_seed(0)
    return CoopDiff(ModelConfig(variant="coopdiff", body_prior=True, **TINY)).eval()


@pytest.fixture(scope="module")
def windows():
    return WindowDataset([handmade_sequence(60)], WindowConfig(object_points=32))


def test_a_model_with_a_fitted_prior_starts_as_its_prediction(windows):
    model = tiny_prior_model()
    fit_body_prior(model, windows, progress=False)
    assert torch.equal(model.human_head.bias[:66], torch.zeros(66))
    with torch.no_grad():  # the handmade clip moves at constant velocity: a prior that is not just that
        model.prior_weight.normal_(0, 0.01)
    batch = next(iter(DataLoader(windows, batch_size=3, shuffle=False)))
    history = {k: v[:, :10] if v.dim() > 1 and v.shape[1] == 35 else v for k, v in batch.items()}
    x = sample(model, history, 2, "ddim", 5, torch.Generator().manual_seed(1))
    ref = body_prior.reference(history["joints"], model.prior_weight, model.prior_bias)
    for k in range(2):  # noise moves the other columns, not the joint positions
        torch.testing.assert_close(x[:, k, :, :66], ref, atol=1e-5, rtol=0)
    assert not torch.allclose(x[:, 0, 10:, 66:], x[:, 1, 10:, 66:])


def speeding_up(name: str, frames: int = 60):
    """The handmade clip with the person sliding sideways ever faster: a future constant velocity misses."""
    seq = handmade_sequence(frames)
    t = np.arange(frames) / 30.0
    pelvis = seq.pelvis + np.stack([np.zeros(frames), 0.4 * t**2, np.zeros(frames)], axis=1)
    return build_sequence(name, seq.stamps, seq.local_rotations, pelvis, seq.object_rotation,
                          seq.object_translation, seq.template, frame_id="map")


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp("bags")
    for name in ("synth_s0_0000_box_lift", "synth_s0_0001_box_lift", "synth_s1_0000_box_lift"):
        write_sequence_bag(speeding_up(name), root / name)
    return root


def test_train_adds_a_fitted_prior_to_a_checkpoint_without_one(bags, tmp_path, capsys):
    tiny = dict(width=32, heads=2, encoder_layers=1, decoder_layers=1, contact_tokens=4, object_points=32)
    base = [str(bags), "--steps", "2", "1", "1", "--batch-size", "4"]
    train_main(base + ["--model-config", json.dumps(tiny), "--out", str(tmp_path / "plain")])
    plain = tmp_path / "plain" / "model.safetensors"
    with_prior = json.dumps({**tiny, "body_prior": True})
    # lr 0: only the fit changes the weights
    train_main(base + ["--model-config", with_prior, "--out", str(tmp_path / "prior"), "--init", str(plain),
                       "--stages", "3", "--lr", "0"])
    start = load_checkpoint(plain)[0]
    model = load_checkpoint(tmp_path / "prior" / "model.safetensors")[0]
    assert model.cfg.body_prior and model.prior_weight.abs().sum() > 0
    assert torch.equal(model.human_head.weight[:66], torch.zeros(66, 32))
    assert torch.equal(model.human_head.weight[66:], start.human_head.weight[66:])
    after, before = model.state_dict(), start.state_dict()
    assert all(torch.equal(after[k], before[k]) for k in before if "human_decoder.head" not in k)
    with pytest.raises(SystemExit) as exc:  # a prior is never dropped by a fine-tune
        train_main(base + ["--model-config", json.dumps(tiny), "--out", str(tmp_path / "dropped"), "--init",
                           str(tmp_path / "prior" / "model.safetensors"), "--stages", "3"])
    assert exc.value.code == 2 and "body_prior" in capsys.readouterr().err


def test_a_prior_on_steps_alone_moves_with_the_history():
    """`body_prior_features` "steps": the prediction of a history shifted by a constant offset is the
    prediction shifted by it (the prior reads no positions), and it still recovers a linear future."""
    cfg = WindowConfig()
    train, test = AcceleratingJoints(400, cfg), AcceleratingJoints(50, cfg)
    weight, bias = body_prior.fit(train, ridge=1e-6, progress=False, levels=(0.0,), kind="steps")
    assert weight.shape == (cfg.future * 66, body_prior.feature_dim(cfg.past, "steps")) == (cfg.future * 66,
                                                                                            (cfg.past - 1) * 66)
    history = test.joints[:, : cfg.past]
    offset = torch.tensor([0.3, -1.2, 0.5]).repeat(22)
    ref = body_prior.reference(history, weight, bias, "steps")
    shifted = body_prior.reference(history + offset.reshape(22, 3), weight, bias, "steps")
    torch.testing.assert_close(shifted, ref + offset, atol=1e-4, rtol=0)
    assert (ref[:, cfg.past:] - test.joints[:, cfg.past:].reshape(50, cfg.future, 66)).abs().max() < 1e-3
    # a prior on positions and steps does read the positions (weights at random: the fit above would find
    # these windows' futures independent of them)
    g = torch.Generator().manual_seed(0)
    positions = torch.randn(cfg.future * 66, body_prior.feature_dim(cfg.past), generator=g)
    moved = body_prior.reference(history + offset.reshape(22, 3), 0.01 * positions, bias)
    assert (moved - body_prior.reference(history, 0.01 * positions, bias) - offset).abs().max() > 1e-2


def test_an_unknown_prior_feature_set_is_refused():
    with pytest.raises(ValueError, match="body_prior_features"):
        ModelConfig(body_prior=True, body_prior_features="velocities")


def test_train_refits_a_prior_that_reads_other_features(bags, tmp_path):
    tiny = dict(width=32, heads=2, encoder_layers=1, decoder_layers=1, contact_tokens=4, object_points=32,
                body_prior=True)
    base = [str(bags), "--steps", "2", "1", "1", "--batch-size", "4"]
    train_main(base + ["--model-config", json.dumps(tiny), "--out", str(tmp_path / "positions")])
    start_path = tmp_path / "positions" / "model.safetensors"
    train_main(base + ["--model-config", json.dumps({**tiny, "body_prior_features": "steps"}), "--out",
                       str(tmp_path / "steps"), "--init", str(start_path), "--stages", "3", "--lr", "0"])
    start, model = load_checkpoint(start_path)[0], load_checkpoint(tmp_path / "steps" / "model.safetensors")[0]
    assert model.cfg.body_prior_features == "steps"
    assert model.prior_weight.shape == (25 * 66, 9 * 66) and model.prior_weight.abs().sum() > 0
    assert torch.equal(model.human_head.weight[:66], torch.zeros(66, 32))  # the network starts as the new prior
    after, before = model.state_dict(), start.state_dict()
    kept = [k for k in before if "human_decoder.head" not in k and not k.startswith("prior_")]
    assert kept and all(torch.equal(after[k], before[k]) for k in kept)
