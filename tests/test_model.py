"""CoopDiff: shapes, masks, HIM initialisation, loss terms, in-painting, overfitting, checkpoints."""

import json

import pytest
import torch
from safetensors.torch import load_file, save_file
from torch.utils.data import DataLoader

from coopdiff_core.data.windows import WindowConfig, WindowDataset
from coopdiff_core.model import features as feat
from coopdiff_core.model.checkpoint import CheckpointError, load_checkpoint, read_metadata, save_checkpoint
from coopdiff_core.model.coopdiff import VARIANTS, CoopDiff, LossWeights, ModelConfig
from coopdiff_core.model.losses import consistency, loss_terms, losses
from coopdiff_core.model.sampler import central_first, sample
from coopdiff_core.train import init_him_from_object_branch, trainable_for_stage
from coopdiff_core.model.schedule import CosineSchedule, gaussian
from coopdiff_core.predictor import EMBEDDED_CHECKPOINT

from .test_bags import handmade_sequence

pytestmark = pytest.mark.unit

TINY = dict(width=32, heads=2, encoder_layers=1, decoder_layers=2, contact_tokens=4, window=WindowConfig(object_points=32))


@pytest.fixture(scope="module")
def batch():
    ds = WindowDataset([handmade_sequence(60)], WindowConfig(object_points=32))
    return next(iter(DataLoader(ds, batch_size=4, shuffle=False)))


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_every_variant_builds_from_its_config(variant, batch):
    cfg = ModelConfig(variant=variant, **TINY)
    model = CoopDiff(cfg)
    x0 = model.pack(batch)
    assert x0.shape == (4, 35, cfg.state_dim)
    has_contacts = VARIANTS[variant]["contacts"]
    assert cfg.state_dim == feat.HUMAN_DIM + feat.OBJECT_DIM + (66 if has_contacts else 0)
    terms = losses(model, batch)
    assert set(terms) >= {"human", "object", "total"}
    assert ("consistency" in terms) == VARIANTS[variant]["consistency"]
    assert torch.isfinite(terms["total"])
    out = sample(model, batch, num_samples=3, sampling_steps=2)
    assert out.shape == (4, 3, 35, cfg.state_dim)
    # config fields reach the code they name
    widths = {m.embed_dim for m in model.modules() if isinstance(m, torch.nn.MultiheadAttention)}
    assert widths == {32}


def test_config_fields_change_the_network():
    small = sum(p.numel() for p in CoopDiff(ModelConfig(**TINY)).parameters())
    deeper = sum(p.numel() for p in CoopDiff(ModelConfig(**{**TINY, "decoder_layers": 3})).parameters())
    wider = sum(p.numel() for p in CoopDiff(ModelConfig(**{**TINY, "width": 64})).parameters())
    assert small < deeper and small < wider
    paper = ModelConfig.paper()
    assert (paper.encoder_layers, paper.decoder_layers, paper.width, paper.heads) == (8, 8, 256, 4)
    with pytest.raises(ValueError, match="unknown variant"):
        ModelConfig(variant="nope")
    with pytest.raises(ValueError, match="unknown fields"):
        ModelConfig.from_dict({"variant": "coopdiff", "layers": 3})


def test_zero_initialised_him_leaves_stage_one_outputs_unchanged(batch):
    torch.manual_seed(0)
    model = CoopDiff(ModelConfig(**TINY)).eval()
    trainable_for_stage(model, 1)
    cond = model.encode(batch)
    x_t = torch.randn(4, 35, model.cfg.state_dim)
    t = torch.tensor([10, 200, 600, 999])
    before = model(x_t, t, cond)
    params = trainable_for_stage(model, 2)
    init_him_from_object_branch(model)
    assert model.use_him
    after = model(x_t, t, cond)
    torch.testing.assert_close(after, before, atol=1e-5, rtol=0)
    # stage 2 trains HIM only
    names = {n for n, p in model.named_parameters() if p.requires_grad}
    assert names and all(n.startswith(("him.", "him_in.", "him_out.")) for n in names)
    assert len(params) == len(names)
    # and HIM is a copy of the object decoder
    torch.testing.assert_close(model.him.blocks[0].ff[0].weight, model.object_decoder.blocks[0].ff[0].weight)


def test_consistency_loss_is_zero_exactly_for_consistent_contacts(batch):
    model = CoopDiff(ModelConfig(**TINY))
    x0 = model.pack(batch)
    assert batch["contact_mask"].any()
    assert consistency(model, x0, batch).item() == pytest.approx(0.0, abs=1e-9)
    shifted = x0.clone()
    shifted[..., feat.HUMAN_DIM:model.cfg.human_stream_dim] += 0.1  # move C_H 0.1 m on each axis
    assert consistency(model, shifted, batch).item() == pytest.approx(3 * 0.01, rel=1e-4)
    # masked regions do not count
    no_mask = dict(batch, contact_mask=torch.zeros_like(batch["contact_mask"]))
    assert consistency(model, shifted, no_mask).item() == 0.0


def test_an_option_removed_from_the_model_config_is_refused_by_name():
    with pytest.raises(ValueError, match=r"unknown fields \['reference'\]"):
        ModelConfig.from_dict({**ModelConfig().to_dict(), "reference": "none"})
    with pytest.raises(TypeError):
        ModelConfig(reference="none")


def test_the_contact_weight_scales_the_contacts_share_of_the_human_loss(batch):
    model = CoopDiff(ModelConfig(**TINY))
    x0 = model.pack(batch)
    hd, hs = feat.HUMAN_DIM, model.cfg.human_stream_dim
    pred = x0.clone()
    pred[..., :hd] += 0.1    # every human column 0.1 off ...
    pred[..., hd:hs] += 0.2  # ... every contact column 0.2 off
    plain = loss_terms(model, pred, x0, batch)["human"].item()
    assert plain == pytest.approx((hd * 0.01 + (hs - hd) * 0.04) / hs, rel=1e-4)  # weight 1: one MSE over [h, C]
    model.cfg.loss.contact = 0.25
    assert loss_terms(model, pred, x0, batch)["human"].item() == pytest.approx(
        (hd * 0.01 + 0.25 * (hs - hd) * 0.04) / hs, rel=1e-4)
    assert ModelConfig.from_dict({"loss": {"object": 2.0}}).loss == LossWeights(object=2.0)  # the rest: defaults
    with pytest.raises(ValueError, match="loss weight contact must be >= 0"):
        ModelConfig(loss={"contact": -1.0})
    with pytest.raises(ValueError, match=r"unknown fields \['lambda_object'\]"):
        ModelConfig.from_dict({"loss": {"lambda_object": 2.0}})


def test_loss_terms_are_zero_for_a_perfect_prediction(batch):
    model = CoopDiff(ModelConfig(**TINY))
    x0 = model.pack(batch)
    terms = loss_terms(model, x0, x0, batch)
    assert all(v.item() == pytest.approx(0.0, abs=1e-9) for v in terms.values())
    worse = loss_terms(model, x0 + 0.5, x0, batch)
    assert worse["human"].item() == pytest.approx(0.25) and worse["object"].item() == pytest.approx(0.25)


@pytest.mark.parametrize("sampler", ["ddim", "ddpm"])
def test_inpainting_keeps_the_past_exact(batch, sampler):
    cfg = ModelConfig(**{**TINY, "diffusion_steps": 50})
    model = CoopDiff(cfg).eval()
    out = sample(model, batch, num_samples=2, sampler=sampler, sampling_steps=5, generator=torch.Generator().manual_seed(1))
    past = model.pack(batch)[:, : cfg.window.past]
    assert torch.equal(out[:, 0, : cfg.window.past], past) and torch.equal(out[:, 1, : cfg.window.past], past)
    assert not torch.equal(out[:, 0, cfg.window.past:], out[:, 1, cfg.window.past:])  # K samples differ


def test_sample_zero_is_central_and_the_others_are_random_draws(batch):
    model = CoopDiff(ModelConfig(**{**TINY, "diffusion_steps": 50})).eval()
    a, b = (sample(model, batch, num_samples=3, sampling_steps=5, generator=torch.Generator().manual_seed(s))
            for s in (1, 2))
    assert torch.equal(a[:, 0], b[:, 0])  # sample 0 does not depend on the draw
    assert not torch.equal(a[:, 1:], b[:, 1:]) and not torch.equal(a[:, 1], a[:, 2])
    draws = central_first(gaussian(torch.Generator().manual_seed(1)), 3)((6, 4, 2))
    plain = gaussian(torch.Generator().manual_seed(1))((6, 4, 2))
    assert torch.equal(draws[0::3], torch.zeros(2, 4, 2))
    assert torch.equal(draws[1::3], plain[1::3]) and torch.equal(draws[2::3], plain[2::3])


@pytest.mark.parametrize("variant", ["baseline", "coopdiff"])
def test_anchoring_moves_the_body_joints_and_object_by_the_estimates_error_on_the_last_past_frame(batch, variant):
    model = CoopDiff(ModelConfig(variant=variant, **TINY)).eval()
    p, hs, j = model.cfg.window.past, model.cfg.human_stream_dim, 3 * 22
    # one DDIM step returns the x0 estimate at t = 999 itself: the shift is visible exactly
    on, off = (sample(model, batch, sampling_steps=1, generator=torch.Generator().manual_seed(3), anchor=a)[:, 0]
               for a in (True, False))
    noise = torch.zeros(on.shape)  # sample 0 starts from zero noise (central_first)
    est = model(noise, torch.full((on.shape[0],), 999), model.encode(batch))
    error = est[:, p - 1] - model.pack(batch)[:, p - 1]
    assert error.abs().min() > 1e-4  # an untrained network is off, so the test can fail
    for cols in (slice(0, j), slice(hs, None)):  # the joint positions and the object stream move
        torch.testing.assert_close(off[:, p:, cols] - on[:, p:, cols],
                                   error[:, None, cols].expand(-1, model.cfg.window.future, -1))
    assert torch.equal(on[..., j:hs], off[..., j:hs])  # joint rotations (and contacts) are left alone
    assert torch.equal(on[:, :p], off[:, :p])
    # the first predicted frame continues from the last seen one instead of jumping
    seen = model.pack(batch)[:, p - 1, :j]
    assert (on[:, p, :j] - seen).abs().mean() < (off[:, p, :j] - seen).abs().mean()


def test_schedule():
    s = CosineSchedule(1000)
    ab = s.alphas_cumprod
    assert ab[0] > 0.999 and ab[-1] < 1e-3 and torch.all(ab[1:] < ab[:-1])
    steps = s.ddim_timesteps(10)
    assert steps[0] == 999 and steps[-1] == 0 and len(steps) == 10
    with pytest.raises(ValueError):
        s.ddim_timesteps(0)
    # x0-prediction that is exact gives back x0 from any sampler
    x0 = torch.randn(2, 5, 3)
    for out in (s.ddim_sample(lambda x, t: x0, x0.shape, 7), s.ddpm_sample(lambda x, t: x0, x0.shape)):
        torch.testing.assert_close(out, x0)


def test_tiny_model_overfits_one_window(batch):
    torch.manual_seed(0)
    one = {k: v[:1] for k, v in batch.items()}
    cfg = ModelConfig(**{**TINY, "dropout": 0.0, "variant": "ccc"})
    model = CoopDiff(cfg)
    opt = torch.optim.Adam(model.parameters(), lr=6e-3)
    gen = torch.Generator().manual_seed(0)
    first = None
    for step in range(120):
        loss = losses(model, one, generator=gen)["total"]
        first = first if first is not None else loss.item()
        opt.zero_grad()
        loss.backward()
        opt.step()
    model.eval()
    out = sample(model, one, sampling_steps=10, generator=torch.Generator().manual_seed(0))[0, 0, cfg.window.past:]
    target = model.pack(one)[0, cfg.window.past:]
    err = (out - target).abs().mean().item()
    assert loss.item() < 0.1 * first
    assert err < 0.05, f"mean abs error {err:.3f} after overfitting"


def test_checkpoint_round_trip_and_errors(tmp_path, batch):
    cfg = ModelConfig(**TINY)
    model = CoopDiff(cfg).eval()
    trainable_for_stage(model, 3)
    path = save_checkpoint(tmp_path / "m.safetensors", model, {"note": "test"})
    back, wcfg, info = load_checkpoint(path)
    assert back.cfg == cfg and wcfg.object_points == 32 and info == {"note": "test"} and back.use_him
    cond_a, cond_b = model.encode(batch), back.encode(batch)
    x_t, t = torch.randn(4, 35, cfg.state_dim), torch.full((4,), 300)
    torch.testing.assert_close(back(x_t, t, cond_b), model(x_t, t, cond_a))
    with pytest.raises(CheckpointError, match="another config"):
        load_checkpoint(path, expect_network=ModelConfig(**{**TINY, "width": 64}))
    truncated = tmp_path / "truncated.safetensors"
    truncated.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(CheckpointError, match="truncated"):
        load_checkpoint(truncated)
    foreign = tmp_path / "foreign.safetensors"
    save_file({"w": torch.zeros(2)}, foreign)
    with pytest.raises(CheckpointError, match="not a CoopDiff checkpoint"):
        load_checkpoint(foreign)
    pickled = tmp_path / "model.pt"
    torch.save({"w": torch.zeros(2)}, pickled)
    with pytest.raises(CheckpointError, match="not a safetensors"):
        load_checkpoint(pickled)
    with pytest.raises(CheckpointError, match="not found"):
        load_checkpoint(tmp_path / "missing.safetensors")
    # weights that do not fit the declared config
    tensors = load_file(str(path))
    tensors.pop(next(iter(tensors)))
    with open(path, "rb") as f:
        header_len = int.from_bytes(f.read(8), "little")
        meta = json.loads(f.read(header_len))["__metadata__"]
    save_file(tensors, tmp_path / "short.safetensors", metadata=meta)
    with pytest.raises(CheckpointError, match="missing"):
        load_checkpoint(tmp_path / "short.safetensors")


def test_lean_attention_matches_multihead_attention():
    from torch import nn

    from coopdiff_core.model.layers import attend

    mha = nn.MultiheadAttention(32, 4, batch_first=True).eval()
    q, c = torch.randn(3, 35, 32), torch.randn(3, 11, 32)
    torch.testing.assert_close(attend(mha, q, c), mha(q, c, c, need_weights=False)[0])
    torch.testing.assert_close(attend(mha, q, q), mha(q, q, q, need_weights=False)[0])


def test_cached_memory_keys_and_values_change_nothing(batch):
    model = CoopDiff(ModelConfig(**TINY)).eval()
    model.use_him = True
    cond = model.encode(batch)
    x, t = torch.randn(4, 35, model.cfg.state_dim), torch.full((4,), 300)
    with torch.inference_mode():
        plain = model(x, t, cond)
        cond.cache = {}
        first, second = model(x, t, cond), model(x, t, cond)
    assert torch.equal(plain, first) and torch.equal(first, second) and cond.cache


def test_the_model_config_owns_its_window(tmp_path):
    cfg = ModelConfig(**TINY)
    path = save_checkpoint(tmp_path / "m.safetensors", CoopDiff(cfg))
    meta = read_metadata(path)
    assert "window_config" not in meta and json.loads(meta["model_config"])["window"]["object_points"] == 32
    model, window_cfg, _ = load_checkpoint(EMBEDDED_CHECKPOINT)
    assert window_cfg is model.cfg.window and window_cfg.length == 35
