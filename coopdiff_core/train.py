"""Three-stage training of CoopDiff and its ablations.

Stage 1: both branches, HIM off. Stage 2: HIM only, branches frozen (HIM
starts as a copy of the trained object decoder). Stage 3: everything.
Variants without HIM train stage 1 only. Every stage minimises L_all.

Runs on one process, or under `torchrun --nproc_per_node=N` with
DistributedDataParallel (gloo on CPU, nccl on GPU). Resumable: `resume.pt`
in the run folder (tensors and plain data only, loaded with weights_only).
Writes `model.safetensors` (the result), `log.jsonl` (one line per logged step).
"""

from __future__ import annotations

import copy
import json
import math
import os
import random
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
from torch import nn
from torch.utils.data import DataLoader, Dataset, DistributedSampler, RandomSampler, Sampler
from tqdm import tqdm

from coopdiff_core.model import body_prior
from coopdiff_core.model.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from coopdiff_core.model.coopdiff import CoopDiff, ModelConfig
from coopdiff_core.model.losses import losses


@dataclass
class TrainConfig:
    stage_steps: tuple[int, int, int] = (12000, 4000, 4000)  # the shipped model's recipe
    batch_size: int = 32
    lr: float = 3e-4             # InterDiff: AdamW 3e-4, batch 32
    weight_decay: float = 0.01
    warmup_steps: int = 200
    grad_clip: float = 1.0
    seed: int = 0
    log_every: int = 50
    save_every: int = 500
    snapshot_every: int = 0      # > 0: also write model_stage<S>_step<N>.safetensors every N steps, to choose on validation
    device: str = "cpu"
    threads: int = 0             # 0: torch's default
    # the model is conditioned on histories under tracker noise of these levels (metres, one per window)
    tracker_noise_m: tuple[float, ...] = body_prior.TRACKER_NOISE_M


class LossModel(nn.Module):
    """Wraps the loss in forward() so DistributedDataParallel sees the whole step."""

    def __init__(self, model: CoopDiff):
        super().__init__()
        self.model = model

    def forward(self, batch: dict, history: dict | None = None) -> dict[str, torch.Tensor]:
        return losses(self.model, batch, history=history)


def observed(batch: dict, past: int, levels: tuple[float, ...]) -> dict | None:
    """The batch as a tracker would give its histories: the history joints under noise of `levels`
    (`body_prior.with_tracker_noise`); None when there is no noise to add."""
    if not any(levels):
        return None
    joints = batch["joints"]
    noisy = body_prior.with_tracker_noise(joints[:, :past], levels)
    return {**batch, "joints": torch.cat([noisy, joints[:, past:]], dim=1)}


def trainable_for_stage(model: CoopDiff, stage: int) -> list[nn.Parameter]:
    """The paper's three stages. 1: the branches, HIM off. 2: HIM only. 3: everything."""
    him_params = [p for n, p in model.named_parameters() if n.startswith(("him.", "him_in.", "him_out."))]
    if stage == 1:
        model.use_him = False
        ids = {id(p) for p in him_params}
        params = [p for p in model.parameters() if id(p) not in ids]
    elif stage == 2:
        if not him_params:
            raise ValueError(f"variant '{model.cfg.variant}' has no HIM: stage 2 does not apply")
        model.use_him = True
        params = him_params
    elif stage == 3:
        model.use_him = hasattr(model, "him")
        params = list(model.parameters())
    else:
        raise ValueError(f"stage must be 1, 2 or 3, got {stage}")
    chosen = {id(p) for p in params}
    for p in model.parameters():
        p.requires_grad_(id(p) in chosen)
    return params


def init_him_from_object_branch(model: CoopDiff) -> None:
    """Stage 2 starts HIM as a copy of the trained object decoder (ControlNet)."""
    state = {k: v for k, v in model.object_decoder.state_dict().items() if not k.startswith(("norm.", "head."))}
    model.him.load_state_dict(copy.deepcopy(state))


# Each object prior and the ModelConfig property naming the state columns it adds to.
OBJECT_PRIORS = {"rotation_prior": "object_rotation_columns", "translation_prior": "object_translation_columns"}


def stages_for(cfg: ModelConfig) -> list[int]:
    return [1, 2, 3] if cfg.flags["him"] else [1]


def _load_init(model: CoopDiff, path: str | Path, device) -> bool:
    """Load checkpoint `path` into `model` (the same network; the loss fields may differ, a body prior, a
    rotation prior or a translation prior may be added to a checkpoint without one, and a body prior may
    change what it reads, `body_prior_features`). True when the checkpoint brought a fitted body prior the
    model can use. An added object prior starts with the object head's rows of its columns at zero, so the
    model starts from constant velocity's rotation or translation."""
    start = load_checkpoint(path, device=device)[0]
    diff = model.cfg.network_differences(start.cfg)
    added = {name for name in ("body_prior", *OBJECT_PRIORS) if diff.get(name) == (True, False)}
    for name in added:
        del diff[name]
    refit = diff.pop("body_prior_features", None) is not None and model.cfg.body_prior
    if diff:
        raise CheckpointError(f"{path}: checkpoint was trained with another config (expected, found): {diff}")
    state = start.state_dict()
    if refit:  # another prior's weights, of another shape: fitted again when training starts
        state = {k: v for k, v in state.items() if k not in ("prior_weight", "prior_bias")}
    model.load_state_dict(state, strict="body_prior" not in added and not refit)
    for name in added & set(OBJECT_PRIORS):
        head, rows = model.object_head_rows(getattr(model.cfg, OBJECT_PRIORS[name]))
        with torch.no_grad():
            head.weight[rows].zero_()
            head.bias[rows].zero_()
    return start.cfg.body_prior and not refit


def fit_body_prior(model: CoopDiff, dataset: Dataset, progress: bool = True) -> None:
    """Fit the model's body prior on `dataset` and zero its head's joint-position outputs, so the model
    starts as the prior's prediction (coopdiff_core.model.body_prior)."""
    weight, bias = body_prior.fit(dataset, progress=progress, kind=model.cfg.body_prior_features)
    with torch.no_grad():
        model.prior_weight.copy_(weight)
        model.prior_bias.copy_(bias)
        model.human_head.weight[: body_prior.POSITIONS].zero_()
        model.human_head.bias[: body_prior.POSITIONS].zero_()


def _seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def lr_at(step: int, total: int, lr: float, warmup_steps: int) -> float:
    """Linear warm-up to `lr`, then cosine decay to 10% at `total` steps."""
    if step < warmup_steps:
        return lr * (step + 1) / warmup_steps
    frac = (step - warmup_steps) / max(1, total - warmup_steps)
    return lr * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * min(1.0, frac))))


def _distributed() -> tuple[int, int]:
    """(rank, world size); starts the process group when launched by torchrun."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    return (dist.get_rank(), world) if world > 1 else (0, 1)


def train(model_cfg: ModelConfig, cfg: TrainConfig, dataset: Dataset, out_dir: str | Path,
          stages: list[int] | None = None, info: dict | None = None, init: str | Path | None = None) -> Path:
    """Train and write `out_dir/model.safetensors`; returns its path.

    `init`: a checkpoint of the same network to start from (fine-tuning, e.g.
    `stages=[3]` for more joint training); `model_cfg` may change its loss
    (LOSS_FIELDS) and add a body prior, which is then fitted on `dataset`. A
    resumable run ignores it."""
    out_dir = Path(out_dir)
    rank, world = _distributed()
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    if len(dataset) == 0:
        raise ValueError("training set has no windows")
    device = torch.device(cfg.device if cfg.device != "cuda" else f"cuda:{int(os.environ.get('LOCAL_RANK', 0))}")
    _seed_everything(cfg.seed)
    model = CoopDiff(model_cfg).to(device)
    stages = stages or stages_for(model_cfg)
    resume_path = out_dir / "resume.pt"
    state = {"stage": stages[0], "step": 0}
    if resume_path.is_file():
        saved = torch.load(resume_path, map_location=device, weights_only=True)
        if saved["model_config"] != model_cfg.to_dict():
            raise ValueError(f"{resume_path}: written for another model config; use a new run folder")
        model.load_state_dict(saved["model"])
        state = {"stage": saved["stage"], "step": saved["step"]}
        if saved["step"] > 0:  # mid-stage: the optimizer's moments belong to this stage
            state["optimizer"] = saved["optimizer"]
        torch.set_rng_state(saved["rng"].cpu())
    else:
        fitted = _load_init(model, init, device) if init is not None else False
        if model_cfg.body_prior and not fitted:
            fit_body_prior(model, dataset, progress=rank == 0)
    if rank == 0:
        out_dir.mkdir(parents=True, exist_ok=True)
    log = open(out_dir / "log.jsonl", "a") if rank == 0 else None
    try:
        for stage in stages:
            if stage < state["stage"]:
                continue  # finished before the resume
            if stage > state["stage"]:
                state["step"] = 0
            total = cfg.stage_steps[stage - 1]
            params = trainable_for_stage(model, stage)
            if stage == 2 and state["step"] == 0:
                init_him_from_object_branch(model)
            optim = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
            if "optimizer" in state:
                optim.load_state_dict(state.pop("optimizer"))
            wrapped = LossModel(model)
            if world > 1:
                wrapped = nn.parallel.DistributedDataParallel(wrapped)
            sampler = window_sampler(dataset, cfg, stage, rank, world)
            loader = iter(DataLoader(dataset, batch_size=cfg.batch_size, sampler=sampler, drop_last=True))
            epoch = 0
            model.train()
            start = state["step"]
            bar = tqdm(range(start, total), initial=start, total=total, desc=f"stage {stage}", disable=rank != 0,
                       dynamic_ncols=True)
            t0 = time.time()
            for step in bar:
                try:
                    batch = next(loader)
                except StopIteration:  # the distributed sampler ends with each epoch
                    epoch += 1
                    sampler.set_epoch(epoch)
                    loader = iter(DataLoader(dataset, batch_size=cfg.batch_size, sampler=sampler, drop_last=True))
                    batch = next(loader)
                batch = {k: v.to(device) for k, v in batch.items()}
                for group in optim.param_groups:
                    group["lr"] = lr_at(step, total, cfg.lr, cfg.warmup_steps)
                losses = wrapped(batch, observed(batch, model_cfg.window.past, cfg.tracker_noise_m))
                optim.zero_grad(set_to_none=True)
                losses["total"].backward()
                grad_norm = torch.nn.utils.clip_grad_norm_(params, cfg.grad_clip)
                optim.step()
                if not torch.isfinite(losses["total"]):
                    raise FloatingPointError(f"loss became {losses['total'].item()} at stage {stage} step {step}")
                values = {k: round(float(v.detach()), 6) for k, v in losses.items()}
                bar.set_postfix(loss=f"{values['total']:.4f}")
                done = step + 1
                if log and (done % cfg.log_every == 0 or done == total):
                    log.write(json.dumps({"stage": stage, "step": done, "lr": optim.param_groups[0]["lr"],
                                          "grad_norm": round(float(grad_norm), 4), **values,
                                          "seconds": round(time.time() - t0, 2)}) + "\n")
                    log.flush()
                if rank == 0 and cfg.snapshot_every and done % cfg.snapshot_every == 0 and done < total:
                    save_checkpoint(out_dir / f"model_stage{stage}_step{done}.safetensors", model,
                                    {"train_config": asdict(cfg), "stages": stages, "windows": len(dataset),
                                     "snapshot": {"stage": stage, "step": done}, **(info or {})})
                if rank == 0 and (done % cfg.save_every == 0 or done == total):
                    _save_resume(resume_path, model, optim, stage if done < total else stage + 1,
                                 done if done < total else 0, model_cfg)
            state = {"stage": stage + 1, "step": 0}
        if rank == 0:
            meta = {"train_config": asdict(cfg), "stages": stages, "windows": len(dataset), "world_size": world,
                    **(info or {})}
            return save_checkpoint(out_dir / "model.safetensors", model, meta)
        return out_dir / "model.safetensors"
    finally:
        if log:
            log.close()
        if world > 1 and dist.is_initialized():
            dist.barrier()
            dist.destroy_process_group()


class EndlessWeightedSampler(Sampler):
    """Window indices drawn with replacement by weight, a chunk at a time (torch's
    WeightedRandomSampler draws all of its samples at once)."""

    def __init__(self, weights: torch.Tensor, generator: torch.Generator, chunk: int = 4096):
        self.weights, self.generator, self.chunk = weights.double(), generator, chunk

    def __iter__(self):
        while True:
            yield from torch.multinomial(self.weights, self.chunk, replacement=True, generator=self.generator).tolist()


def window_sampler(dataset: Dataset, cfg: TrainConfig, stage: int, rank: int, world: int):
    """Windows drawn with replacement, by the dataset's `window_weights` where it has them."""
    weights = getattr(dataset, "window_weights", None)
    if world > 1:
        if weights is not None:
            raise ValueError("weighted bag folders are not supported under torchrun; give no --weights")
        return DistributedSampler(dataset, world, rank, seed=cfg.seed + stage)
    generator = torch.Generator().manual_seed(cfg.seed + stage)
    if weights is not None:
        return EndlessWeightedSampler(torch.as_tensor(weights), generator)
    return RandomSampler(dataset, replacement=True, num_samples=10**9, generator=generator)


def _save_resume(path: Path, model: CoopDiff, optim, stage: int, step: int, cfg: ModelConfig) -> None:
    """`stage` and `step` say where to continue (stage + 1, step 0 once a stage is done)."""
    tmp = path.with_suffix(".tmp")
    torch.save({"model": model.state_dict(), "optimizer": optim.state_dict(), "stage": stage,
                "step": step, "rng": torch.get_rng_state(), "model_config": cfg.to_dict()}, tmp)
    os.replace(tmp, path)
