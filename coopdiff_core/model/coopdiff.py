"""CoopDiff (AAAI 2026) and its ablations, in one file.

The denoised state per frame is one flat vector x = [human stream | object stream]:
  human stream  h (198), plus contacts C (22*S*3) when the variant uses contacts;
  object stream o (9).
The Baseline (InterDiff-style) predicts x with ONE network; every other
variant uses two branches that share only the contact anchors:
  human branch : encoder E_H over history (+ raw history contacts), decoder D_H
                 (self-attn, cross-attn to E_H, FF) over noisy [h, C], head -> [h0, C0];
  object branch: encoder E_O over history + an object-shape token, decoder D_O
                 whose blocks cross-attend to E_O AND to learnable tokens that
                 aggregated the history contacts; head -> o0;
  HIM          : a trainable copy of D_O; human decoder features enter each HIM
                 block through zero-initialised FC layers, and each HIM block's
                 output joins D_O through another zero-initialised FC layer.
The losses are in losses.py, the sampling loop in sampler.py, the training
stages in coopdiff_core/train.py: this module only computes forward passes.

Choices the paper leaves open (each alternative that was tried and not adopted
is listed, with its run, in research/experiments.md, "Options tried and not adopted"):
  the network denoises the absolute canonical state (InterDiff's), and the
  decoders see the past frames noised like the future;
  for a region without contact (M_i = 0), where the paper's c_i is undefined,
  the contact columns hold the anchor at the object frame's origin, carried by
  the object (its centroid); masked out of L_consistency (losses.py);
  with `body_prior` (the shipped model) the human head's joint positions are
  added to a fixed linear prediction of the body from its history
  (body_prior.py): the network estimates what that prediction misses;
  with `rotation_prior` the object head's rotation (6D) is added to constant
  velocity's (the history's last relative rotation repeated, `rotation_reference`),
  with `translation_prior` its translation to constant velocity's (the history's
  last step repeated, `translation_reference`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

import torch
from torch import nn

from coopdiff_core.body import NUM_JOINTS
from coopdiff_core.data.windows import WindowConfig
from coopdiff_core.geometry import matrix_to_6d, sixd_to_matrix
from coopdiff_core.model import body_prior
from coopdiff_core.model import features as feat
from coopdiff_core.model.layers import (ContactTokens, DecoderBlock, Encoder, SetEncoder, keys_values,
                                        timestep_embedding, zero_linear)
from coopdiff_core.model.schedule import CosineSchedule

# Each row of the paper's ablation.
#   decoupled: two branches; contacts: C predicted by the human branch and fed to both: the history's
#   contacts enter the human branch's encoder as a raw sequence, and the object branch's decoders
#   through learnable-token aggregation.
VARIANTS = {
    "baseline": dict(decoupled=False, contacts=False, consistency=False, him=False),
    "dcp": dict(decoupled=True, contacts=False, consistency=False, him=False),
    "cont": dict(decoupled=True, contacts=True, consistency=False, him=False),
    "ccc": dict(decoupled=True, contacts=True, consistency=True, him=False),
    "coopdiff": dict(decoupled=True, contacts=True, consistency=True, him=True),
}


# Fields that change only the training loss, not the network: a fine-tune (`--init`) may change them.
LOSS_FIELDS = ("loss", "dropout")


@dataclass
class LossWeights:
    """The training loss's weights (losses.py): L_all = human L_human + object L_object + consistency L_consistency.

    Args:
        human, object, consistency: lambda_H, lambda_O and lambda_C. consistency 1.0 costs accuracy on
            validation; 0.1 does not.
        contact: the contact columns' weight inside L_human (1: every column of [h, C] alike).
    """

    human: float = 1.0
    object: float = 1.0
    consistency: float = 0.1
    contact: float = 1.0

    def __post_init__(self):
        for name in ("human", "object", "consistency", "contact"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"loss weight {name} must be >= 0, got {getattr(self, name)}")

    @classmethod
    def from_dict(cls, data: dict) -> "LossWeights":
        unknown = sorted(set(data) - {f.name for f in fields(cls)})
        if unknown:
            raise ValueError(f"loss weights have unknown fields {unknown}")
        return cls(**data)


@dataclass
class ModelConfig:
    variant: str = "coopdiff"
    window: WindowConfig = field(default_factory=WindowConfig)  # frames, contact subsets, object points
    width: int = 96
    heads: int = 4
    encoder_layers: int = 2
    decoder_layers: int = 2
    ff_mult: int = 2
    dropout: float = 0.1
    contact_tokens: int = 8
    token_layers: int = 1
    diffusion_steps: int = 1000
    loss: LossWeights = field(default_factory=LossWeights)  # the training loss's weights (losses.py)
    body_prior: bool = False                # the head adds a fixed linear prediction of the body (body_prior.py)
    body_prior_features: str = "positions_and_steps"  # what it reads of the history (body_prior.FEATURES)
    rotation_prior: bool = False            # the object head adds constant velocity's rotation (rotation_reference)
    translation_prior: bool = False         # ... and translation (translation_reference)

    def __post_init__(self):
        if isinstance(self.window, dict):
            self.window = WindowConfig.from_dict(self.window)
        if isinstance(self.loss, dict):
            self.loss = LossWeights.from_dict(self.loss)
        if self.variant not in VARIANTS:
            raise ValueError(f"unknown variant '{self.variant}', expected one of {sorted(VARIANTS)}")
        if self.width % self.heads:
            raise ValueError(f"width {self.width} is not divisible by heads {self.heads}")
        if self.body_prior_features not in body_prior.FEATURES:
            raise ValueError(f"unknown body_prior_features '{self.body_prior_features}', expected one of "
                             f"{', '.join(body_prior.FEATURES)}")

    @classmethod
    def paper(cls, **overrides) -> "ModelConfig":
        """The paper's size: 8 encoder + 8 decoder layers per branch, width 256, 4 heads."""
        return cls(**{**dict(width=256, heads=4, encoder_layers=8, decoder_layers=8, ff_mult=4), **overrides})

    @classmethod
    def cpu(cls, **overrides) -> "ModelConfig":
        """The shipped default, sized for real-time prediction on 2 CPU cores."""
        return cls(**overrides)

    @classmethod
    def from_dict(cls, data: dict) -> "ModelConfig":
        """From a checkpoint's (or --model-config's) JSON."""
        unknown = sorted(set(data) - {f.name for f in fields(cls)})
        if unknown:
            raise ValueError(f"model config has unknown fields {unknown}")
        return cls(**data)

    def to_dict(self) -> dict:
        return asdict(self)

    def network_differences(self, other: "ModelConfig") -> dict:
        """{field: (self's, other's)} of the fields that shape the network or what it reads (all but
        LOSS_FIELDS and the window's train_stride)."""
        mine, theirs = self.to_dict(), other.to_dict()
        for d in (mine, theirs):
            d["window"].pop("train_stride")
        return {k: (v, theirs[k]) for k, v in mine.items() if k not in LOSS_FIELDS and theirs[k] != v}

    @property
    def flags(self) -> dict:
        return VARIANTS[self.variant]

    @property
    def human_stream_dim(self) -> int:
        return feat.HUMAN_DIM + (feat.contact_dim(self.window.points_per_region) if self.flags["contacts"] else 0)

    @property
    def state_dim(self) -> int:
        return self.human_stream_dim + feat.OBJECT_DIM

    @property
    def object_translation_columns(self) -> slice:
        """The object's translation (its centroid) in the state: the object stream's first 3 columns."""
        return slice(self.human_stream_dim, self.human_stream_dim + 3)

    @property
    def object_rotation_columns(self) -> slice:
        """The object's rotation (6D) in the state: the object stream is its centroid (3), then its rotation."""
        return slice(self.human_stream_dim + 3, self.state_dim)


def rotation_reference(rot6d_past: torch.Tensor, future: int) -> torch.Tensor:
    """(B, Tp, 6) history rotations -> (B, Tp + Tf, 6): the history, then constant velocity's future (the last
    relative rotation repeated), in torch so that it is part of the exported encoder graph."""
    rots = sixd_to_matrix(rot6d_past)
    step, current, out = rots[:, -1] @ rots[:, -2].transpose(-1, -2), rots[:, -1], []
    for _ in range(future):
        current = step @ current
        out.append(current)
    return torch.cat([rot6d_past, matrix_to_6d(torch.stack(out, dim=1))], dim=1)


def translation_reference(trans_past: torch.Tensor, future: int) -> torch.Tensor:
    """(B, Tp, 3) history translations -> (B, Tp + Tf, 3): the history, then constant velocity's future
    (the last step repeated)."""
    k = torch.arange(1, future + 1, dtype=trans_past.dtype, device=trans_past.device).reshape(1, future, 1)
    last = trans_past[:, -1:]
    return torch.cat([trans_past, last + (last - trans_past[:, -2:-1]) * k], dim=1)


def rows_repeated(x: torch.Tensor, k: int) -> torch.Tensor:
    """Each row of `x` k times in a row (repeat_interleave on the first axis, in a form the ONNX export
    keeps with k free)."""
    return x.unsqueeze(1).expand(x.shape[0], k, *x.shape[1:]).reshape(-1, *x.shape[1:])


class Condition:
    """Encoder outputs for one batch of histories, computed once and reused by every denoising step."""

    def __init__(self, **memories):
        self.memories = memories
        # keys/values of the memories per attention layer, filled by the first denoising
        # step and reused by the rest; only while sampling (training sees each batch once)
        self.cache: dict | None = None

    def repeat(self, k: int) -> "Condition":
        """Each history k times in a row (K samples in one batch)."""
        return Condition(**{n: (rows_repeated(m, k) if m is not None else None) for n, m in self.memories.items()})

    def __getitem__(self, name: str):
        return self.memories[name]


class StreamDecoder(nn.Module):
    """Embeds a noisy stream, runs decoder blocks, projects back; exposes per-block features."""

    def __init__(self, cfg: ModelConfig, dim: int, second_cross: bool):
        super().__init__()
        w = cfg.width
        self.proj = nn.Linear(dim, w)
        self.pos = nn.Parameter(torch.zeros(1, cfg.window.length, w))
        self.time = nn.Sequential(nn.Linear(w, w), nn.SiLU(), nn.Linear(w, w))
        self.blocks = nn.ModuleList(DecoderBlock(w, cfg.heads, cfg.ff_mult, cfg.dropout, second_cross)
                                    for _ in range(cfg.decoder_layers))
        self.norm = nn.LayerNorm(w)
        self.head = nn.Linear(w, dim)

    def embed(self, x: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        temb = self.time(timestep_embedding(t, self.pos.shape[-1]))
        return self.proj(x) + self.pos + temb[:, None]


class CoopDiff(nn.Module):
    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        self.schedule = CosineSchedule(cfg.diffusion_steps)
        f = cfg.flags
        w, c = cfg.width, feat.contact_dim(cfg.window.points_per_region)
        hist_dim = feat.HUMAN_DIM + feat.OBJECT_DIM
        contact_hist_dim = c + NUM_JOINTS  # contact positions + labels per history frame
        enc = dict(width=w, heads=cfg.heads, layers=cfg.encoder_layers, ff_mult=cfg.ff_mult, dropout=cfg.dropout)
        tok = dict(count=cfg.contact_tokens, width=w, heads=cfg.heads, layers=cfg.token_layers,
                   ff_mult=cfg.ff_mult, dropout=cfg.dropout)
        self.shape = SetEncoder(w)
        if cfg.body_prior:  # fitted when training starts (coopdiff_core.train), fixed after
            p, out = cfg.window.past, cfg.window.future * body_prior.POSITIONS
            self.register_buffer("prior_weight", torch.zeros(out, body_prior.feature_dim(p, cfg.body_prior_features)))
            self.register_buffer("prior_bias", torch.zeros(out))
        if not f["decoupled"]:
            self.encoder = Encoder(hist_dim, cfg.window.past, **enc)
            self.decoder = StreamDecoder(cfg, cfg.state_dim, second_cross=False)
            return
        use = f["contacts"]
        self.human_raw = self.object_tok = use
        self.human_encoder = Encoder(hist_dim + (contact_hist_dim if self.human_raw else 0), cfg.window.past, **enc)
        self.object_encoder = Encoder(hist_dim, cfg.window.past, **enc)
        self.object_tokens = ContactTokens(contact_hist_dim, **tok) if self.object_tok else None
        self.human_decoder = StreamDecoder(cfg, cfg.human_stream_dim, second_cross=False)
        self.object_decoder = StreamDecoder(cfg, feat.OBJECT_DIM, second_cross=self.object_tok)
        if f["him"]:
            self.him = StreamDecoder(cfg, feat.OBJECT_DIM, second_cross=self.object_tok)
            del self.him.norm, self.him.head  # HIM ends in its per-block output FCs
            self.him_in = nn.ModuleList(zero_linear(w, w) for _ in range(cfg.decoder_layers))
            self.him_out = nn.ModuleList(zero_linear(w, w) for _ in range(cfg.decoder_layers))
        self.use_him = False  # stage 1 trains without HIM

    @property
    def anchored_columns(self) -> torch.Tensor:
        """(state_dim,) 1 on the columns anchored in-painting shifts (the body's joint positions and
        the object stream), 0 on the others (joint rotations, contact points)."""
        cols = torch.zeros(self.cfg.state_dim)
        cols[: 3 * NUM_JOINTS] = 1.0
        cols[self.cfg.human_stream_dim:] = 1.0
        return cols

    # ------------------------------------------------------------------ state layout
    def pack(self, batch: dict) -> torch.Tensor:
        """Clean state x0 (B, T, state_dim) of a batch of windows."""
        parts = [feat.human(batch)]
        if self.cfg.flags["contacts"]:
            parts.append(feat.contacts(batch))
        parts.append(feat.object_(batch))
        return torch.cat(parts, dim=-1)

    def split(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        """State -> human (..,198), contacts (.., 22*S*3) or None, object (.., 9)."""
        h = x[..., : feat.HUMAN_DIM]
        contacts = x[..., feat.HUMAN_DIM: self.cfg.human_stream_dim] if self.cfg.flags["contacts"] else None
        return {"human": h, "contacts": contacts, "object": x[..., self.cfg.human_stream_dim:]}

    # ------------------------------------------------------------------ conditioning
    def encode(self, batch: dict) -> Condition:
        """Encode the history (first `past` frames of the batch) once."""
        p = self.cfg.window.past
        hist = torch.cat([feat.human(batch), feat.object_(batch)], dim=-1)[:, :p]
        shape = self.shape(batch["object_points"])
        reference = (body_prior.reference(batch["joints"][:, :p], self.prior_weight, self.prior_bias,
                                          self.cfg.body_prior_features) if self.cfg.body_prior else None)
        rotation = (rotation_reference(batch["obj_rot6d"][:, :p], self.cfg.window.future)
                    if self.cfg.rotation_prior else None)
        translation = (translation_reference(batch["obj_trans"][:, :p], self.cfg.window.future)
                       if self.cfg.translation_prior else None)
        priors = dict(body_reference=reference, rotation_reference=rotation, translation_reference=translation)
        if not self.cfg.flags["decoupled"]:
            return Condition(memory=self.encoder(hist, shape), **priors)
        contact_hist = torch.cat([feat.contacts(batch), feat.labels(batch)], dim=-1)[:, :p]
        human_in = torch.cat([hist, contact_hist], -1) if self.human_raw else hist
        return Condition(
            human=self.human_encoder(human_in),
            object=self.object_encoder(hist, shape),
            human_tokens=None,
            object_tokens=self.object_tokens(contact_hist) if self.object_tok else None,
            **priors,
        )

    def cross_attentions(self) -> list[tuple[nn.MultiheadAttention, str]]:
        """Every decoder attention over a condition memory, with the memory's name, in forward order."""
        if not self.cfg.flags["decoupled"]:
            return [(block.cross_attn, "memory") for block in self.decoder.blocks]
        decoders = [(self.human_decoder, "human"), (self.object_decoder, "object")]
        if hasattr(self, "him"):
            decoders.append((self.him, "object"))
        out = []
        for decoder, branch in decoders:
            for block in decoder.blocks:
                out.append((block.cross_attn, branch))
                if block.second_cross:
                    out.append((block.token_attn, f"{branch}_tokens"))
        return out

    def memory_keys_values(self, cond: Condition) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """Keys and values of every `cross_attentions` entry: what the denoising steps reuse."""
        return [keys_values(mha, cond[name]) for mha, name in self.cross_attentions()]

    def object_head_rows(self, columns: slice) -> tuple[nn.Linear, slice]:
        """The layer whose outputs hold the state's object `columns` (a part of the object stream), and
        those rows."""
        if self.cfg.flags["decoupled"]:  # the object head outputs the object stream alone
            start = self.cfg.human_stream_dim
            return self.object_decoder.head, slice(columns.start - start, columns.stop - start)
        return self.decoder.head, columns

    @property
    def human_head(self) -> nn.Linear:
        """The layer whose first outputs are the body's joint positions."""
        return self.human_decoder.head if self.cfg.flags["decoupled"] else self.decoder.head

    # ------------------------------------------------------------------ denoising
    def forward(self, x_t: torch.Tensor, t: torch.Tensor, cond: Condition) -> torch.Tensor:
        """x0 estimate (B, T, state_dim) from the noisy state at steps t (B,)."""
        out = self._estimate(x_t, t, cond)
        if self.cfg.body_prior:
            n = body_prior.POSITIONS
            out = torch.cat([out[..., :n] + cond["body_reference"], out[..., n:]], dim=-1)
        if self.cfg.translation_prior:
            c = self.cfg.object_translation_columns
            out = torch.cat([out[..., :c.start], out[..., c] + cond["translation_reference"], out[..., c.stop:]],
                            dim=-1)
        if self.cfg.rotation_prior:
            r = self.cfg.object_rotation_columns
            out = torch.cat([out[..., :r.start], out[..., r] + cond["rotation_reference"]], dim=-1)
        return out

    def _estimate(self, x_t: torch.Tensor, t: torch.Tensor, cond: Condition) -> torch.Tensor:
        if not self.cfg.flags["decoupled"]:
            d = self.decoder
            y = d.embed(x_t, t)
            for block in d.blocks:
                y = block(y, cond["memory"], cache=cond.cache)
            return d.head(d.norm(y))
        parts = self.split(x_t)
        human_x = x_t[..., : self.cfg.human_stream_dim]
        hd = self.human_decoder
        y = hd.embed(human_x, t)
        human_feats = []
        for block in hd.blocks:
            y = block(y, cond["human"], cond["human_tokens"], cond.cache)
            human_feats.append(y)
        human_out = hd.head(hd.norm(y))

        od = self.object_decoder
        z = od.embed(parts["object"], t)
        use_him = self.use_him and hasattr(self, "him")
        if use_him:
            g = self.him.embed(parts["object"], t)
        for i, block in enumerate(od.blocks):
            z = block(z, cond["object"], cond["object_tokens"], cond.cache)
            if use_him:
                g = self.him.blocks[i](g + self.him_in[i](human_feats[i]), cond["object"], cond["object_tokens"],
                                       cond.cache)
                z = z + self.him_out[i](g)
        object_out = od.head(od.norm(z))
        return torch.cat([human_out, object_out], dim=-1)
