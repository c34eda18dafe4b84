"""CoopDiff: shapes, masks, HIM initialisation, loss terms, in-painting, overfitting, checkpoints."""

import json

import pytest
import torch
from torch.utils.data import DataLoader

from coopdiff_core.data.windows import WindowConfig, WindowDataset
from coopdiff_core.geometry import sixd_to_matrix
from coopdiff_core.model import features as feat
from coopdiff_core.model.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from coopdiff_core.model.coopdiff import VARIANTS, CoopDiff, ModelConfig
from coopdiff_core.model.schedule import CosineSchedule

from .test_bags import handmade_sequence

TINY = dict(width=32, heads=2, encoder_layers=1, decoder_layers=2, contact_tokens=4, object_points=32)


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
    losses = model.losses(batch)
    assert set(losses) >= {"human", "object", "total"}
    assert ("consistency" in losses) == VARIANTS[variant]["consistency"]
    assert torch.isfinite(losses["total"])
    out = model.sample(batch, num_samples=3, steps=2)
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
    model.trainable_for_stage(1)
    cond = model.encode(batch)
    x_t = torch.randn(4, 35, model.cfg.state_dim)
    t = torch.tensor([10, 200, 600, 999])
    before = model(x_t, t, cond)
    params = model.trainable_for_stage(2)
    model.init_him_from_object_branch()
    assert model.use_him
    after = model(x_t, t, cond)
    torch.testing.assert_close(after, before, atol=1e-5, rtol=0)
    # stage 2 trains HIM only
    names = {n for n, p in model.named_parameters() if p.requires_grad}
    assert names and all(n.startswith(("him.", "him_in.", "him_out.")) for n in names)
    assert len(params) == len(names)
    # and HIM is a copy of the object decoder
    torch.testing.assert_close(model.him.blocks[0].ff[0].weight, model.object_decoder.blocks[0].ff[0].weight)


def test_human_sees_object_starts_as_the_model_it_grew_from_then_reads_the_object(batch):
    torch.manual_seed(0)
    old = CoopDiff(ModelConfig(**TINY, empty_contacts="joint")).eval()
    cfg = ModelConfig(**TINY, empty_contacts="joint", human_sees_object=True)
    grown = CoopDiff(cfg).eval()
    grown.load_grown(old.state_dict())
    x_t = torch.randn(4, 35, cfg.state_dim)
    t = torch.tensor([10, 200, 600, 999])
    hs = cfg.human_stream_dim
    torch.testing.assert_close(grown(x_t, t, grown.encode(batch)), old(x_t, t, old.encode(batch)))
    # once its input layer is trained, the human branch's output moves with the object stream alone
    loss = grown.losses(batch)["human"]
    loss.backward()
    assert grown.human_object_in.weight.grad.abs().sum() > 0
    with torch.no_grad():
        grown.human_object_in.weight.normal_()
    other = x_t.clone()
    other[..., hs:] += 1.0
    cond = grown.encode(batch)
    assert not torch.allclose(grown(x_t, t, cond)[..., :hs], grown(other, t, cond)[..., :hs])
    assert ModelConfig.from_dict({}).human_sees_object is False  # checkpoints from before the field
    # a fine-tune may switch it on, not off, and it is still another network
    assert cfg.network_differences(old.cfg, grown=True) == {}
    assert "human_sees_object" in old.cfg.network_differences(cfg, grown=True)
    assert "human_sees_object" in cfg.network_differences(old.cfg)
    with pytest.raises(ValueError, match="do not fit"):
        grown.load_grown({**old.state_dict(), "stray.weight": torch.zeros(1)})


def test_consistency_loss_is_zero_exactly_for_consistent_contacts(batch):
    model = CoopDiff(ModelConfig(**TINY))
    x0 = model.pack(batch)
    assert batch["contact_mask"].any()
    assert model.consistency(x0, batch).item() == pytest.approx(0.0, abs=1e-9)
    shifted = x0.clone()
    shifted[..., feat.HUMAN_DIM:model.cfg.human_stream_dim] += 0.1  # move C_H 0.1 m on each axis
    assert model.consistency(shifted, batch).item() == pytest.approx(3 * 0.01, rel=1e-4)
    # masked regions do not count
    no_mask = dict(batch, contact_mask=torch.zeros_like(batch["contact_mask"]))
    assert model.consistency(shifted, no_mask).item() == 0.0


def test_empty_contacts_joint_puts_each_untouched_regions_joint_in_its_place(batch):
    mask = batch["contact_mask"].bool()
    assert mask.any() and (~mask).any()
    centroid = CoopDiff(ModelConfig(**TINY)).pack(batch)
    model = CoopDiff(ModelConfig(**TINY, empty_contacts="joint"))
    joint = model.pack(batch)
    b, t = joint.shape[:2]
    c_old = centroid[..., feat.HUMAN_DIM:model.cfg.human_stream_dim].reshape(b, t, 22, 3)
    c_new = joint[..., feat.HUMAN_DIM:model.cfg.human_stream_dim].reshape(b, t, 22, 3)
    m = mask[:, None, :, None].expand_as(c_new)
    torch.testing.assert_close(c_new[m], c_old[m])  # touched regions keep their object-carried point
    torch.testing.assert_close(c_new[~m], batch["joints"][~m])  # the others hold their joint
    # the old form: an untouched region's zero anchor is carried to the object's centroid
    centroids = batch["obj_trans"][:, :, None, :].expand_as(c_old)
    torch.testing.assert_close(c_old[~m], centroids[~m])
    # the consistency loss is masked, so the fill does not enter it
    assert model.consistency(joint, batch).item() == pytest.approx(0.0, abs=1e-9)
    assert model.losses(batch)["total"].isfinite()
    assert model.sample(batch, num_samples=2, steps=2).shape == (4, 2, 35, model.cfg.state_dim)
    assert ModelConfig.from_dict({}).empty_contacts == "centroid"  # checkpoints from before the field
    assert "empty_contacts" in ModelConfig().network_differences(ModelConfig(empty_contacts="joint"))
    with pytest.raises(ValueError, match="empty_contacts"):
        ModelConfig(empty_contacts="zero")


def test_empty_contacts_nearest_carries_the_object_point_nearest_each_untouched_joint(batch):
    mask = batch["contact_mask"].bool()
    model = CoopDiff(ModelConfig(**TINY, empty_contacts="nearest"))
    x0 = model.pack(batch)
    b, t = x0.shape[:2]
    p = model.cfg.past
    c = x0[..., feat.HUMAN_DIM:model.cfg.human_stream_dim].reshape(b, t, 22, 3)
    centroid = CoopDiff(ModelConfig(**TINY)).pack(batch)[..., feat.HUMAN_DIM:model.cfg.human_stream_dim]
    m = mask[:, None, :, None].expand_as(c)
    torch.testing.assert_close(c[m], centroid.reshape(b, t, 22, 3)[m])  # touched regions keep their point
    rot = sixd_to_matrix(batch["obj_rot6d"])
    posed = torch.einsum("btij,bpj->btpi", rot, batch["object_points"]) + batch["obj_trans"][:, :, None]
    gap = torch.cdist(batch["joints"][:, p - 1], posed[:, p - 1])  # (B, 22, P)
    filled = torch.linalg.norm(c[:, p - 1] - batch["joints"][:, p - 1], dim=-1)
    torch.testing.assert_close(filled[~mask], gap.min(-1).values[~mask])  # the nearest point at the last seen frame
    local = torch.einsum("btji,btnj->btni", rot, c - batch["obj_trans"][:, :, None])  # back in the object frame
    for frame in (0, t - 1):  # carried rigidly: the same object-frame point on every frame
        torch.testing.assert_close(local[:, frame][~mask], local[:, p - 1][~mask], atol=1e-5, rtol=0)
    assert model.consistency(x0, batch).item() == pytest.approx(0.0, abs=1e-9)
    assert model.sample(batch, num_samples=2, steps=2).isfinite().all()
    with pytest.raises(ValueError, match="observed frames"):
        feat.contacts(batch, "nearest")


@pytest.mark.parametrize("grad", ["both", "object"])
def test_consistency_grad_object_holds_the_human_contacts_fixed(batch, grad):
    model = CoopDiff(ModelConfig(**TINY, consistency_grad=grad))
    x = model.pack(batch).clone().requires_grad_(True)
    shifted = x + torch.full_like(x, 0.1)  # inconsistent contacts and object pose
    model.consistency(shifted, batch).backward()
    hs = model.cfg.human_stream_dim
    contacts_grad = x.grad[..., feat.HUMAN_DIM:hs].abs().sum().item()
    assert (contacts_grad == 0.0) == (grad == "object")
    assert x.grad[..., hs:].abs().sum() > 0  # the object side always moves
    assert ModelConfig.from_dict({}).consistency_grad == "both"  # checkpoints from before the field
    with pytest.raises(ValueError, match="consistency_grad"):
        ModelConfig(consistency_grad="human")


@pytest.mark.parametrize("grad", ["both", "object"])
def test_him_grad_object_keeps_the_object_loss_out_of_the_human_branch(batch, grad):
    torch.manual_seed(0)
    model = CoopDiff(ModelConfig(**TINY, him_grad=grad))
    model.trainable_for_stage(3)
    for fc in [*model.him_in, *model.him_out]:  # as after stage 2: zero-initialised layers pass no gradient
        torch.nn.init.normal_(fc.weight, std=0.1)
    model.losses(batch, torch.Generator().manual_seed(0))["object"].backward()
    human_grad = sum(p.grad.abs().sum().item() for p in model.human_decoder.parameters() if p.grad is not None)
    assert (human_grad == 0.0) == (grad == "object")
    assert sum(p.grad.abs().sum().item() for p in model.him.parameters() if p.grad is not None) > 0
    assert ModelConfig.from_dict({}).him_grad == "both"  # checkpoints from before the field
    with pytest.raises(ValueError, match="him_grad"):
        ModelConfig(him_grad="human")


def test_contact_weight_scales_the_contacts_share_of_the_human_loss(batch):
    model = CoopDiff(ModelConfig(**TINY))
    x0 = model.pack(batch)
    hd, hs = feat.HUMAN_DIM, model.cfg.human_stream_dim
    pred = x0.clone()
    pred[..., :hd] += 0.1    # every human column 0.1 off ...
    pred[..., hd:hs] += 0.2  # ... every contact column 0.2 off
    plain = model.loss_terms(pred, x0, batch)["human"].item()
    assert plain == pytest.approx((hd * 0.01 + (hs - hd) * 0.04) / hs, rel=1e-4)  # weight 1: one MSE over [h, C]
    model.cfg.contact_weight = 0.25
    assert model.loss_terms(pred, x0, batch)["human"].item() == pytest.approx(
        (hd * 0.01 + 0.25 * (hs - hd) * 0.04) / hs, rel=1e-4)
    assert ModelConfig.from_dict({}).contact_weight == 1.0  # checkpoints from before the field
    with pytest.raises(ValueError, match="contact_weight"):
        ModelConfig(contact_weight=-1.0)


def test_loss_terms_are_zero_for_a_perfect_prediction(batch):
    model = CoopDiff(ModelConfig(**TINY))
    x0 = model.pack(batch)
    terms = model.loss_terms(x0, x0, batch)
    assert all(v.item() == pytest.approx(0.0, abs=1e-9) for v in terms.values())
    worse = model.loss_terms(x0 + 0.5, x0, batch)
    assert worse["human"].item() == pytest.approx(0.25) and worse["object"].item() == pytest.approx(0.25)


@pytest.mark.parametrize("sampler", ["ddim", "ddpm"])
def test_inpainting_keeps_the_past_exact(batch, sampler):
    cfg = ModelConfig(**{**TINY, "diffusion_steps": 50})
    model = CoopDiff(cfg).eval()
    out = model.sample(batch, num_samples=2, sampler=sampler, steps=5, generator=torch.Generator().manual_seed(1))
    past = model.pack(batch)[:, : cfg.past]
    assert torch.equal(out[:, 0, : cfg.past], past) and torch.equal(out[:, 1, : cfg.past], past)
    assert not torch.equal(out[:, 0, cfg.past:], out[:, 1, cfg.past:])  # K samples differ


@pytest.mark.parametrize("variant", ["baseline", "coopdiff"])
def test_anchoring_moves_the_object_future_by_the_estimates_error_on_the_last_past_frame(batch, variant):
    model = CoopDiff(ModelConfig(variant=variant, **TINY)).eval()
    p, hs = model.cfg.past, model.cfg.human_stream_dim
    # one DDIM step returns the x0 estimate at t = 999 itself: the shift is visible exactly
    on, off = (model.sample(batch, steps=1, generator=torch.Generator().manual_seed(3), anchor_object=a)[:, 0]
               for a in (True, False))
    noise = torch.randn(on.shape, generator=torch.Generator().manual_seed(3))
    est = model(noise, torch.full((on.shape[0],), 999), model.encode(batch))
    error = est[:, p - 1, hs:] - model.pack(batch)[:, p - 1, hs:]
    assert error.abs().min() > 1e-4  # an untrained network is off, so the test can fail
    torch.testing.assert_close(off[:, p:, hs:] - on[:, p:, hs:], error[:, None].expand(-1, model.cfg.future, -1))
    assert torch.equal(on[..., :hs], off[..., :hs])  # the human stream is left alone
    assert torch.equal(on[:, :p], off[:, :p])


@pytest.mark.parametrize("past_input", ["noisy", "clean"])
def test_clean_past_input_hides_the_noise_on_the_past(batch, past_input):
    model = CoopDiff(ModelConfig(**{**TINY, "past_input": past_input})).eval()
    past = model.pack(batch)[:, : model.cfg.past]
    x_t = torch.randn(past.shape[0], model.cfg.frames, model.cfg.state_dim, generator=torch.Generator().manual_seed(0))
    other = x_t.clone()
    other[:, : model.cfg.past] += 1.0  # different noise on the past frames only
    cond, t = model.encode(batch), torch.full((past.shape[0],), 500)
    a, b = (model(model.with_known_past(x, past), t, cond) for x in (x_t, other))
    assert torch.equal(a, b) == (past_input == "clean")
    assert ModelConfig.from_dict({}).past_input == "noisy"  # checkpoints from before the field
    with pytest.raises(ValueError, match="past_input"):
        ModelConfig(past_input="dirty")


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
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    gen = torch.Generator().manual_seed(0)
    first = None
    for step in range(300):
        loss = model.losses(one, generator=gen)["total"]
        first = first if first is not None else loss.item()
        opt.zero_grad()
        loss.backward()
        opt.step()
    model.eval()
    out = model.sample(one, steps=10, generator=torch.Generator().manual_seed(0))[0, 0, cfg.past:]
    target = model.pack(one)[0, cfg.past:]
    err = (out - target).abs().mean().item()
    assert loss.item() < 0.1 * first
    assert err < 0.05, f"mean abs error {err:.3f} after overfitting"


def test_checkpoint_round_trip_and_errors(tmp_path, batch):
    cfg = ModelConfig(**TINY)
    model = CoopDiff(cfg).eval()
    model.trainable_for_stage(3)
    path = save_checkpoint(tmp_path / "m.safetensors", model, WindowConfig(object_points=32), {"note": "test"})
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
    from safetensors.torch import save_file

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
    from safetensors.torch import load_file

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
