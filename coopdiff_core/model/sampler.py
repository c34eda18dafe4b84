"""Sampling K futures: the DDIM or DDPM loop around a network's x0 estimates,
with in-painting of the known past, anchoring, and the interaction
correction as a hook. The network only computes forward passes: the torch
module itself (the reference) or its ONNX Runtime graphs
(coopdiff_core.model.onnx_network); both give `encode(batch) -> Condition`
and `network(x_t, t, cond) -> x0 estimate`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from coopdiff_core.body import NUM_JOINTS
from coopdiff_core.correction import CorrectionConfig, InteractionCorrection, correction_steps
from coopdiff_core.model import features as feat
from coopdiff_core.model.schedule import gaussian

SAMPLERS = ("ddim", "ddpm")
# auto: onnxruntime (the fast path, coopdiff_core.model.onnx_network) on the CPU, torch on other devices
RUNTIMES = ("auto", "onnxruntime", "torch")
# DDIM steps of a checkpoint that names no count of its own (the teacher): 5 is within 1% of 50 steps on the synthetic
# test split and keeps K = 1 under one 30 fps frame on 2 CPU cores (research/performance_history.md).
DEFAULT_DDIM_STEPS = 5


@dataclass(frozen=True)
class SamplingConfig:
    """How a learned method samples: built once, from the node's parameters or a tool's flags
    (the same names), and passed down whole. Baselines read only `num_samples`.

    Args:
        num_samples: K, the futures per history; at least 1.
        sampler: "ddim" or "ddpm".
        sampling_steps: DDIM steps; 0: the checkpoint's own (a distilled student's count, else
            DEFAULT_DDIM_STEPS); ddpm visits every training step.
        seed: the seed of the sampler's noise (`coopdiff_core.predictor.prediction_seed`).
        correction: the interaction correction's settings; None: no correction.
        anchor: anchored in-painting (`sample`).
        runtime: what computes the network's forward passes: "auto" (onnxruntime on the CPU, torch
            elsewhere), "onnxruntime" (CPU only) or "torch".
        device: a torch device name, e.g. "cpu" or "cuda:0".

    Raises:
        ValueError: a value out of range, an unknown sampler or runtime, or onnxruntime on a device
            other than the CPU.
        RuntimeError: a malformed device name (from torch).
    """

    num_samples: int = 1                     # K futures per history
    sampler: str = "ddim"
    sampling_steps: int = 0                  # DDIM steps; 0: the checkpoint's own
    seed: int = 0
    correction: CorrectionConfig | None = None  # the interaction correction; None: off
    anchor: bool = True                      # anchored in-painting (`sample`)
    runtime: str = "auto"                    # what computes the network's forward passes
    device: str = "cpu"

    def __post_init__(self):
        if self.num_samples < 1:
            raise ValueError(f"num_samples must be at least 1, got {self.num_samples}")
        if self.sampling_steps < 0:
            raise ValueError(f"sampling_steps must be at least 0 (the checkpoint's own), got {self.sampling_steps}")
        if self.sampler not in SAMPLERS:
            raise ValueError(f"unknown sampler '{self.sampler}' ({' or '.join(SAMPLERS)})")
        if self.runtime not in RUNTIMES:
            raise ValueError(f"unknown runtime '{self.runtime}', expected one of {', '.join(RUNTIMES)}")
        device = torch.device(self.device)  # raises on a malformed name
        if self.runtime == "onnxruntime" and device.type != "cpu":
            raise ValueError(f"runtime onnxruntime runs on the CPU only, not on {self.device}: use runtime torch")

    @property
    def network_runtime(self) -> str:
        """The runtime `auto` stands for on this config's device."""
        if self.runtime != "auto":
            return self.runtime
        return "onnxruntime" if torch.device(self.device).type == "cpu" else "torch"


def sample(model, batch: dict, num_samples: int = 1, sampler: str = "ddim", sampling_steps: int = 10,
           generator: torch.Generator | list[torch.Generator] | None = None,
           correction: InteractionCorrection | None = None, anchor: bool = True, network=None) -> torch.Tensor:
    """K futures per history of `model` (a CoopDiff): (B, K, T, state_dim), the past frames in-painted exactly.

    `anchor`: at every step, the future body joint positions and object pose in
    the x0 estimate are moved by the estimate's error on the last past frame
    (known there), so the body and the object continue from where they were
    seen instead of from where the network thinks they were.

    Sample 0 of each history starts from zero noise, the prior's mode (`central_first`): it is the
    model's central estimate, the point prediction a planner reads; samples 1..K-1 are random draws.

    Args:
        model: a CoopDiff: its config, noise schedule and state layout.
        batch: the histories' windows (`coopdiff_core.data.windows.window_arrays`), stacked on a first
            axis B, as tensors on the model's device; their first `past` frames are read.
        num_samples: K.
        sampler: "ddim" or "ddpm".
        sampling_steps: DDIM steps, 1 to the schedule's training steps; ddpm visits every training step.
        generator: one generator for the batch, or a list of one per history, which makes each
            history's samples independent of what else is in the batch; None: torch's global generator.
        correction: refines the object's x0 estimate at its steps (coopdiff_core.correction); None: off.
        anchor: anchored in-painting, as above.
        network: computes the forward passes; None: `model` itself.

    Returns:
        (B, K, T, state_dim) canonical states, T = past + future, the past frames the batch's own.

    Raises:
        ValueError: an unknown sampler, DDIM steps out of range, or a list of generators that is not
            one per history.
    """
    with torch.inference_mode():
        return sampled_states(model, batch, num_samples, sampler, sampling_steps, generator, correction, anchor,
                              network)


def sampled_states(model, batch: dict, num_samples: int = 1, sampler: str = "ddim", sampling_steps: int = 10,
                   generator: torch.Generator | list[torch.Generator] | None = None,
                   correction: InteractionCorrection | None = None, anchor: bool = True,
                   network=None) -> torch.Tensor:
    """`sample` outside inference mode, so that gradients flow through its steps (the distilled
    student is trained through its own sampler: coopdiff_core.distill). Same arguments and result.

    A network with the whole DDIM sampler in one graph for these steps (`OnnxNetwork.sample`) samples
    there, unless the correction corrects a step before the last: the correction is numpy geometry
    between steps, and the last step's correction is applied to the graph's output."""
    if sampler not in SAMPLERS:
        raise ValueError(f"unknown sampler '{sampler}' ({' or '.join(SAMPLERS)})")
    network = network or model
    cfg, schedule = model.cfg, model.schedule
    p = cfg.window.past
    visited = schedule.ddim_timesteps(sampling_steps) if sampler == "ddim" else list(range(schedule.steps - 1, -1, -1))
    corrected = correction_steps(visited) if correction is not None else set()
    scene = {k: batch[k].repeat_interleave(num_samples, dim=0).double().cpu().numpy()
             for k in ("contact_anchors", "contact_mask", "object_points")} if corrected else {}
    b = batch["joints"].shape[0]
    shape = (b * num_samples, cfg.window.length, cfg.state_dim)
    device = batch["joints"].device
    noise = central_first(history_noise(generator, b, num_samples, device), num_samples)
    one_graph = (sampler == "ddim" and anchor and corrected <= set(visited[-1:])
                 and sampling_steps in getattr(network, "sampler_steps", ()))
    if one_graph:  # its output's past is the batch's, in-painted in the graph
        x = network.sample(batch, noise(shape).reshape(b, num_samples, *shape[1:]), sampling_steps).flatten(0, 1)
        if corrected:  # the last step's estimate is the output: corrected in full, as at t = 0
            x = torch.cat([x[:, :p], corrected_object(model, x, correction, scene, 0)[:, p:]], dim=1)
        return x.reshape(b, num_samples, *x.shape[1:])
    past = model.pack(batch)[:, :p].repeat_interleave(num_samples, dim=0)
    cond = network.encode(batch).repeat(num_samples)
    cond.cache = {}
    estimate = inpainted_estimate(model, network, cond, past, anchor)

    def denoise(x_t, t):
        x0 = estimate(x_t, t)
        step = int(t[0])
        if step in corrected:  # the last step's estimate is the output: corrected in full, as at t = 0
            blend = 0 if step == visited[-1] else step
            x0 = torch.cat([past, corrected_object(model, x0, correction, scene, blend)[:, p:]], dim=1)
        return x0

    if sampler == "ddim":
        x = schedule.ddim_sample(denoise, shape, sampling_steps, noise=noise, device=device)
    else:
        x = schedule.ddpm_sample(denoise, shape, noise=noise, device=device)
    x = torch.cat([past, x[:, p:]], dim=1)  # past bit-exact
    return x.reshape(b, num_samples, *x.shape[1:])


def inpainted_estimate(model, network, cond, past: torch.Tensor, anchor: bool = True):
    """The denoising step's x0 estimate with the known past in-painted: `(x_t, t) -> x0`.

    `anchor`: the future body joint positions and object pose are moved by the estimate's error on the
    last past frame (known there), so the body and the object continue from where they were seen
    instead of from where the network thinks they were.

    Args:
        model: the CoopDiff whose state layout the estimates have.
        network: computes `network(x_t, t, cond)`, the x0 estimate (the model, or its ONNX graphs).
        cond: the histories' condition, one row per sample.
        past: (N, past, state_dim) the known past states, one row per sample.
        anchor: anchored in-painting, as above.
    """
    p = past.shape[1]
    anchored_cols = model.anchored_columns.to(past)

    def estimate(x_t, t):
        est = network(x_t, t, cond)
        future = est[:, p:]
        if anchor:  # shift the future by the estimate's error on the last known frame
            future = future - (est[:, p - 1: p] - past[:, p - 1: p]) * anchored_cols
        return torch.cat([past, future], dim=1)

    return estimate


def history_noise(generator, histories: int, num_samples: int, device):
    """The sampler's noise draws: `shape -> tensor` from one generator, or from one per history (a list),
    rows i*K .. i*K+K-1 from history i's, so that a history's samples do not depend on its batch.

    Raises:
        ValueError: a list that is not one generator per history.
    """
    if not isinstance(generator, (list, tuple)):
        return gaussian(generator, device)
    if len(generator) != histories:
        raise ValueError(f"{len(generator)} generators for {histories} histories")

    def noise(shape):
        return torch.cat([torch.randn((num_samples, *shape[1:]), generator=g, device=device) for g in generator])

    return noise


def central_first(noise, num_samples: int):
    """`noise` with sample 0 of every history (rows 0, K, 2K, ...) set to zero. A sample drawn from
    the prior's mode follows the sampler's deterministic path to a central future, the point
    prediction a planner reads. The other rows keep their draws.

    Args:
        noise: draws noise of a shape whose first axis holds K rows per history (`shape -> tensor`).
        num_samples: K.

    Returns:
        A draw of the same kind.
    """
    def draw(shape):
        x = noise(shape)
        x.view(-1, num_samples, *x.shape[1:])[:, 0] = 0.0
        return x
    return draw


def corrected_object(model, x: torch.Tensor, correction: InteractionCorrection, scene: dict,
                     step: int) -> torch.Tensor:
    """The absolute state x with its object stream corrected (numpy geometry, float64).

    Args:
        model: the CoopDiff whose state layout `x` has.
        x: (N, T, state_dim) canonical x0 estimates, N = B * K rows.
        correction: the interaction correction.
        scene: per row, float64 numpy arrays: contact_anchors (N, 22, S, 3), contact_mask (N, 22)
            and object_points (N, P, 3).
        step: the diffusion step t being corrected; the result keeps t / 1000 of the estimate.

    Returns:
        `x`'s shape, dtype and device, the human columns unchanged.
    """
    cfg = model.cfg
    parts = model.split(x.double().cpu())
    joints, rot6d = (v.numpy() for v in feat.split_human(parts["human"]))
    obj = parts["object"].numpy()
    contacts = None if parts["contacts"] is None else parts["contacts"].numpy()
    if contacts is not None:
        contacts = contacts.reshape(*contacts.shape[:2], NUM_JOINTS, cfg.window.points_per_region, 3)
    trans, rot = correction(joints, rot6d, obj[..., :3], obj[..., 3:9], scene["contact_anchors"],
                            scene["contact_mask"] > 0, scene["object_points"], cfg.window.past, step, contacts)
    new_obj = torch.from_numpy(np.concatenate([trans, rot], -1)).to(x)
    return torch.cat([x[..., : cfg.human_stream_dim], new_obj], dim=-1)
