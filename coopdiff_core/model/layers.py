"""Transformer pieces shared by the branches: timestep embedding, a decoder
block with one or two cross-attentions, a condition encoder and a set encoder
for the object's shape. Pre-norm residual blocks throughout."""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn


def timestep_embedding(t: torch.Tensor, dim: int) -> torch.Tensor:
    """Sinusoidal embedding of integer diffusion steps (B,) -> (B, dim)."""
    half = dim // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=t.device, dtype=torch.float32) / half)
    args = t.float()[:, None] * freqs[None]
    return torch.cat([torch.cos(args), torch.sin(args)], dim=-1)


class FeedForward(nn.Sequential):
    def __init__(self, width: int, mult: int, dropout: float):
        super().__init__(nn.Linear(width, mult * width), nn.GELU(), nn.Dropout(dropout), nn.Linear(mult * width, width))


def attend(mha: nn.MultiheadAttention, query: torch.Tensor, context: torch.Tensor | None,
           cache: dict | None = None) -> torch.Tensor:
    """`mha(query, context, context)` with the module's own weights, through
    scaled_dot_product_attention: the same result without nn.MultiheadAttention's
    per-call checks, which cost more than the arithmetic at these sizes.
    `cache` maps the module to the keys and values of its context, which stays
    fixed across calls (the encoder memory over the denoising steps); the
    context is not read when they are there."""
    b, t, d = query.shape
    h = mha.num_heads
    if query is context:
        qkv = F.linear(query, mha.in_proj_weight, mha.in_proj_bias).reshape(b, t, 3, h, d // h)
        q, k, v = qkv.permute(2, 0, 3, 1, 4).unbind(0)
    else:
        q = F.linear(query, mha.in_proj_weight[:d], mha.in_proj_bias[:d]).reshape(b, t, h, d // h).transpose(1, 2)
        if cache is not None and id(mha) in cache:
            k, v = cache[id(mha)]
        else:
            k, v = keys_values(mha, context)
            if cache is not None:
                cache[id(mha)] = k, v
    out = F.scaled_dot_product_attention(q, k, v, dropout_p=mha.dropout if mha.training else 0.0)
    return mha.out_proj(out.transpose(1, 2).reshape(b, t, d))


def keys_values(mha: nn.MultiheadAttention, context: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The attention's keys and values of `context` (B, L, W), split into heads: 2 x (B, heads, L, W / heads)."""
    b, n, d = context.shape
    h = mha.num_heads
    kv = F.linear(context, mha.in_proj_weight[d:], mha.in_proj_bias[d:]).reshape(b, n, 2, h, d // h)
    k, v = kv.permute(2, 0, 3, 1, 4).unbind(0)
    return k, v


class DecoderBlock(nn.Module):
    """Self-attention, cross-attention to `memory`, optionally a second
    cross-attention to `tokens`, feed-forward."""

    def __init__(self, width: int, heads: int, ff_mult: int, dropout: float, second_cross: bool):
        super().__init__()
        self.norm_self = nn.LayerNorm(width)
        self.self_attn = nn.MultiheadAttention(width, heads, dropout=dropout, batch_first=True)
        self.norm_cross = nn.LayerNorm(width)
        self.cross_attn = nn.MultiheadAttention(width, heads, dropout=dropout, batch_first=True)
        self.second_cross = second_cross
        if second_cross:
            self.norm_tokens = nn.LayerNorm(width)
            self.token_attn = nn.MultiheadAttention(width, heads, dropout=dropout, batch_first=True)
        self.norm_ff = nn.LayerNorm(width)
        self.ff = FeedForward(width, ff_mult, dropout)

    def forward(self, x: torch.Tensor, memory: torch.Tensor, tokens: torch.Tensor | None = None,
                cache: dict | None = None) -> torch.Tensor:
        h = self.norm_self(x)
        x = x + attend(self.self_attn, h, h)
        x = x + attend(self.cross_attn, self.norm_cross(x), memory, cache)
        if self.second_cross:
            x = x + attend(self.token_attn, self.norm_tokens(x), tokens, cache)
        return x + self.ff(self.norm_ff(x))


class Encoder(nn.Module):
    """Per-frame features (B, T, D) plus optional extra tokens (B, E, W) ->
    memory (B, T + E, W), with learned positions for the frames."""

    def __init__(self, in_dim: int, frames: int, width: int, heads: int, layers: int, ff_mult: int, dropout: float):
        super().__init__()
        self.proj = nn.Linear(in_dim, width)
        self.pos = nn.Parameter(torch.zeros(1, frames, width))
        layer = nn.TransformerEncoderLayer(width, heads, ff_mult * width, dropout, activation="gelu",
                                           batch_first=True, norm_first=True)
        self.blocks = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(width)

    def forward(self, frames: torch.Tensor, extra: torch.Tensor | None = None) -> torch.Tensor:
        x = self.proj(frames) + self.pos
        if extra is not None:
            x = torch.cat([x, extra], dim=1)
        return self.norm(self.blocks(x))


class SetEncoder(nn.Module):
    """PointNet-style shape embedding: shared MLP on points, max-pool -> one token (B, 1, W)."""

    def __init__(self, width: int):
        super().__init__()
        self.mlp = nn.Sequential(nn.Linear(3, width), nn.GELU(), nn.Linear(width, width), nn.GELU(),
                                 nn.Linear(width, width))

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        return self.mlp(points).max(dim=1, keepdim=True).values


class ContactTokens(nn.Module):
    """Early aggregation of history contacts: learnable tokens self-attend
    together with per-frame contact features; the tokens' outputs are kept."""

    def __init__(self, in_dim: int, count: int, width: int, heads: int, layers: int, ff_mult: int, dropout: float):
        super().__init__()
        self.tokens = nn.Parameter(torch.randn(1, count, width) * 0.02)
        self.proj = nn.Linear(in_dim, width)
        layer = nn.TransformerEncoderLayer(width, heads, ff_mult * width, dropout, activation="gelu",
                                           batch_first=True, norm_first=True)
        self.blocks = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(width)

    def forward(self, contacts: torch.Tensor) -> torch.Tensor:
        b = contacts.shape[0]
        x = torch.cat([self.tokens.expand(b, -1, -1), self.proj(contacts)], dim=1)
        return self.norm(self.blocks(x)[:, : self.tokens.shape[1]])


def zero_linear(width_in: int, width_out: int) -> nn.Linear:
    """FC layer whose weight and bias start at zero (ControlNet's 'zero convolution')."""
    layer = nn.Linear(width_in, width_out)
    nn.init.zeros_(layer.weight)
    nn.init.zeros_(layer.bias)
    return layer
