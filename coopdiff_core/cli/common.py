"""Shared command-line plumbing: one clear error line and exit code 2 on bad input."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from coopdiff_core.correction import CorrectionConfig
from coopdiff_core.model.sampler import DEFAULT_DDIM_STEPS, RUNTIMES, SAMPLERS, SamplingConfig


def fail(message: str) -> None:
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(2)


def writable_dir(path: str | Path) -> Path:
    """Create `path` if needed and check it can be written; fail clearly if not."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        fail(f"{path}: cannot create output directory ({exc.strerror})")
    if not os.access(path, os.W_OK | os.X_OK):
        fail(f"{path}: output directory is not writable")
    return path


def add_sampling_arguments(parser, correction_choices=("off", "on"), samplers: bool = True) -> None:
    """The sampling flags every tool shares, named as the node's parameters (SamplingConfig); without
    `samplers`, no --sampler (the node samples with DDIM only)."""
    parser.add_argument("--num-samples", type=int, default=1, help="K futures per history (best-of-K metrics when > 1)")
    if samplers:
        parser.add_argument("--sampler", default="ddim", choices=SAMPLERS)
    parser.add_argument("--sampling-steps", type=int, default=0,
                        help=f"DDIM steps; 0: the checkpoint's own (a distilled student's count, else {DEFAULT_DDIM_STEPS})")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--correction", default="off", choices=correction_choices,
                        help="interaction correction during sampling, learned methods only")
    parser.add_argument("--anchor", default="on", choices=("on", "off"), help="anchored in-painting (default on)")
    parser.add_argument("--runtime", default="auto", choices=RUNTIMES,
                        help="what computes the network: onnxruntime (fast, CPU), torch (the reference); "
                             "auto: onnxruntime on the CPU")
    parser.add_argument("--device", default="cpu", help="torch device, e.g. cpu or cuda:0")


def sampling_from_args(args, correction: bool | None = None) -> SamplingConfig:
    """The SamplingConfig of `add_sampling_arguments`' flags; `correction` overrides --correction.
    A bad value ends the tool with one line and exit code 2."""
    on = args.correction == "on" if correction is None else correction
    try:
        return SamplingConfig(num_samples=args.num_samples, sampler=getattr(args, "sampler", "ddim"),
                              sampling_steps=args.sampling_steps,
                              seed=args.seed, correction=CorrectionConfig() if on else None,
                              anchor=args.anchor == "on", runtime=args.runtime, device=args.device)
    except (ValueError, RuntimeError) as exc:
        fail(str(exc))
