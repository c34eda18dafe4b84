"""CoopDiff's training losses, apart from the network (coopdiff.py):

    L_all = lambda_H L_human + lambda_O L_object + lambda_C L_consistency,
    L_consistency = mean over regions with M_i = 1 of |C_H^i - (R_hat c_i + L_hat)|^2.

Choices the paper leaves open (the alternatives tried are in research/experiments.md):
  L_consistency is weighted per sample by alpha_bar_t, so it acts on near-clean
  estimates (at high noise the x0 estimate is a blurred mean whose contacts
  need not agree), and trains both branches;
  loss.contact: the contact columns' weight inside L_human (1: every column
  of [h, C] alike, as one MSE). The contacts are points carried by the object,
  so they ask the human branch to predict the object's motion as well.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from coopdiff_core.body import NUM_JOINTS
from coopdiff_core.geometry import sixd_to_matrix
from coopdiff_core.model import features as feat


def losses(model, batch: dict, generator: torch.Generator | None = None,
           history: dict | None = None) -> dict[str, torch.Tensor]:
    """The loss terms of one training batch: a random step per window, its noisy state, the x0 estimate.
    `history`: the batch as the model observes it, when that differs from the truth (tracker noise)."""
    x0 = model.pack(batch)
    b = x0.shape[0]
    t = torch.randint(0, model.schedule.steps, (b,), generator=generator, device=x0.device)
    noise = torch.randn(x0.shape, generator=generator, device=x0.device)
    pred = model(model.schedule.q_sample(x0, t, noise), t, model.encode(batch if history is None else history))
    return loss_terms(model, pred, x0, batch, t)


def loss_terms(model, pred: torch.Tensor, x0: torch.Tensor, batch: dict,
               t: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
    """Losses of the x0 estimate `pred` against `x0`; `t` (B,) weights L_consistency by alpha_bar_t."""
    cfg = model.cfg
    hs = cfg.human_stream_dim
    if cfg.flags["contacts"] and cfg.loss.contact != 1.0:  # at weight 1: the plain MSE below
        hd = feat.HUMAN_DIM
        human = (F.mse_loss(pred[..., :hd], x0[..., :hd]) * hd
                 + cfg.loss.contact * F.mse_loss(pred[..., hd:hs], x0[..., hd:hs]) * (hs - hd)) / hs
    else:
        human = F.mse_loss(pred[..., :hs], x0[..., :hs])
    obj = F.mse_loss(pred[..., hs:], x0[..., hs:])
    out = {"human": human, "object": obj}
    total = cfg.loss.human * human + cfg.loss.object * obj
    if cfg.flags["consistency"]:
        weight = None if t is None else model.schedule.alphas_cumprod.to(pred.device, pred.dtype)[t]
        out["consistency"] = consistency(model, pred, batch, weight)
        total = total + cfg.loss.consistency * out["consistency"]
    out["total"] = total
    return out


def object_contacts(model, x: torch.Tensor, anchors: torch.Tensor) -> torch.Tensor:
    """C_O = R c + L: anchors (B, 22, S, 3) carried by the object state of x -> (B, T, 22, S, 3)."""
    trans, rot6d = feat.split_object(model.split(x)["object"])
    rot = sixd_to_matrix(rot6d)
    return torch.einsum("btij,bnsj->btnsi", rot, anchors) + trans[:, :, None, None, :]


def consistency(model, x: torch.Tensor, batch: dict, weight: torch.Tensor | None = None) -> torch.Tensor:
    """Masked squared distance between the human branch's and the object branch's contacts
    of the absolute state x; `weight` (B,) scales each window's share."""
    b, t = x.shape[:2]
    s = model.cfg.window.points_per_region
    c_h = model.split(x)["contacts"].reshape(b, t, NUM_JOINTS, s, 3)
    c_o = object_contacts(model, x, batch["contact_anchors"])
    err = ((c_h - c_o) ** 2).sum(-1).mean(dim=(1, 3))  # (B, 22)
    mask = batch["contact_mask"].float()
    if weight is not None:
        err = err * weight[:, None]
    return (err * mask).sum() / mask.sum().clamp(min=1.0)
