"""Distillation of a trained sampler (the teacher) into a student that samples in fewer network evaluations.

The student starts as a copy of the teacher (network, body prior and object priors alike) and is trained
so that its own sampler, with `student_steps` DDIM steps (1 or 2), from the same noise and with the same
anchoring, lands where the teacher's `teacher_steps`-step sampler lands: the target of progressive
distillation (Salimans and Ho, 2022), taken over all of the teacher's steps in one round. The loss is the
squared error of the future frames' canonical state over K samples per history, sample 0 from zero noise
as the sampler draws it and the others random, so that the student follows the teacher at K = 1 and K = 8.
The histories carry tracker noise, as in training. The correction stays where it was: in the sampling
loop, at the steps it corrects (coopdiff_core.correction).

Resumable: `resume.pt` in the run folder (tensors and plain data, loaded with weights_only). Writes
`model.safetensors`, whose `info["sampling_steps"]` is the student's step count (the Predictor's default
for it), and `log.jsonl`.
"""

from __future__ import annotations

import copy
import json
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from torch.utils.data import DataLoader, Dataset
from tqdm import tqdm

from coopdiff_core.model.checkpoint import load_checkpoint, save_checkpoint
from coopdiff_core.model.sampler import DEFAULT_DDIM_STEPS, sampled_states
from coopdiff_core.train import TrainConfig, lr_at, observed, trainable_for_stage, window_sampler


@dataclass
class DistillConfig:
    """Args:
        student_steps: the student's DDIM steps (network evaluations per sample).
        teacher_steps: the teacher's DDIM steps, the sampler being distilled.
        steps: optimiser steps.
        batch_size: histories per step; each is sampled `num_samples` times.
        num_samples: K per history in the loss.
        lr: peak learning rate (AdamW; linear warm-up over `warmup_steps`, then cosine decay to 10%).
        seed: the window draws' and the noise's seed.
        save_every: steps between resume points.
        snapshot_every: > 0: also write model_step<N>.safetensors every N steps, to choose on validation.
        threads: torch CPU threads; 0: torch's default.
        device: torch device.
    """

    student_steps: int = 1
    teacher_steps: int = DEFAULT_DDIM_STEPS
    steps: int = 2000
    batch_size: int = 32
    num_samples: int = 4
    lr: float = 1e-4
    warmup_steps: int = 100
    seed: int = 0
    save_every: int = 100
    snapshot_every: int = 0
    threads: int = 0
    device: str = "cpu"

    def __post_init__(self):
        if not 1 <= self.student_steps < self.teacher_steps:
            raise ValueError(f"student_steps must be at least 1 and fewer than teacher_steps ({self.teacher_steps}), "
                             f"got {self.student_steps}")
        if self.steps < 1 or self.batch_size < 1 or self.num_samples < 1:
            raise ValueError("steps, batch_size and num_samples must be at least 1")


def distillation_loss(teacher, student, batch: dict, cfg: DistillConfig, seed: int,
                      history: dict | None = None) -> torch.Tensor:
    """The student's squared error against the teacher on `batch`'s futures, both sampling from the noise
    of `seed`; `history`: the batch as observed (tracker noise), when it differs."""
    seen = history or batch
    with torch.no_grad():
        target = sampled_states(teacher, seen, cfg.num_samples, "ddim", cfg.teacher_steps,
                                torch.Generator(batch["joints"].device).manual_seed(seed))
    out = sampled_states(student, seen, cfg.num_samples, "ddim", cfg.student_steps,
                         torch.Generator(batch["joints"].device).manual_seed(seed))
    past = student.cfg.window.past
    return torch.mean((out[:, :, past:] - target[:, :, past:]) ** 2)


def distill(teacher_path: str | Path, cfg: DistillConfig, dataset: Dataset, out_dir: str | Path,
            info: dict | None = None) -> Path:
    """Distil the teacher checkpoint on `dataset`'s windows; returns the student's checkpoint path.

    Args:
        teacher_path: the teacher checkpoint (.safetensors).
        cfg: the distillation's settings.
        dataset: training windows (a WindowDataset; its `window_weights` weigh the draws).
        out_dir: the run folder; a `resume.pt` there is continued.
        info: more plain data for the student's checkpoint info.
    """
    out_dir = Path(out_dir)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    if len(dataset) == 0:
        raise ValueError("training set has no windows")
    device = torch.device(cfg.device)
    teacher, _, teacher_info = load_checkpoint(teacher_path, device=device)
    teacher.eval()
    student = copy.deepcopy(teacher)
    params = trainable_for_stage(student, 3)
    for p in teacher.parameters():
        p.requires_grad_(False)
    optim = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=0.0)
    resume_path, start = out_dir / "resume.pt", 0
    if resume_path.is_file():
        saved = torch.load(resume_path, map_location=device, weights_only=True)
        if saved["distill_config"] != asdict(cfg):
            raise ValueError(f"{resume_path}: written for other distillation settings; use a new run folder")
        student.load_state_dict(saved["model"])
        optim.load_state_dict(saved["optimizer"])
        start = saved["step"]
    out_dir.mkdir(parents=True, exist_ok=True)
    train_cfg = TrainConfig(seed=cfg.seed)
    # each resume draws its windows afresh from its own seed; the noise of step N is always seed N
    loader = iter(DataLoader(dataset, batch_size=cfg.batch_size, drop_last=True,
                             sampler=window_sampler(dataset, train_cfg, stage=start + 1, rank=0, world=1)))
    meta = {**teacher_info, "teacher": str(teacher_path), "teacher_steps": cfg.teacher_steps,
            "sampling_steps": cfg.student_steps, "distill_config": asdict(cfg), "windows": len(dataset), **(info or {})}
    student.train()
    with open(out_dir / "log.jsonl", "a") as log:
        bar = tqdm(range(start, cfg.steps), initial=start, total=cfg.steps, desc="distil", dynamic_ncols=True)
        t0 = time.time()
        for step in bar:
            batch = {k: v.to(device) for k, v in next(loader).items()}
            for group in optim.param_groups:
                group["lr"] = lr_at(step, cfg.steps, cfg.lr, cfg.warmup_steps)
            loss = distillation_loss(teacher, student, batch, cfg, cfg.seed * 1_000_003 + step,
                                     observed(batch, student.cfg.window.past, train_cfg.tracker_noise_m))
            optim.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, train_cfg.grad_clip)
            optim.step()
            if not torch.isfinite(loss):
                raise FloatingPointError(f"distillation loss became {loss.item()} at step {step}")
            bar.set_postfix(loss=f"{loss.item():.5f}")
            done = step + 1
            if done % 50 == 0 or done == cfg.steps:
                log.write(json.dumps({"step": done, "loss": round(loss.item(), 7), "lr": optim.param_groups[0]["lr"],
                                      "seconds": round(time.time() - t0, 2)}) + "\n")
                log.flush()
            if cfg.snapshot_every and done % cfg.snapshot_every == 0 and done < cfg.steps:
                save_checkpoint(out_dir / f"model_step{done}.safetensors", student, {**meta, "snapshot": done})
            if done % cfg.save_every == 0 or done == cfg.steps:
                tmp = resume_path.with_suffix(".tmp")
                torch.save({"model": student.state_dict(), "optimizer": optim.state_dict(), "step": done,
                            "distill_config": asdict(cfg)}, tmp)
                os.replace(tmp, resume_path)
    student.eval()
    return save_checkpoint(out_dir / "model.safetensors", student, meta)
