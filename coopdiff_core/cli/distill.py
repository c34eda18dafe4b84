"""coopdiff-distill: distil a checkpoint's DDIM sampler into a student of 1 or 2 steps (coopdiff_core.distill).

    coopdiff-distill --recipe configs/student.yaml                     # remake the shipped student
    coopdiff-distill bags/synthetic --out runs/student --student-steps 2 --teacher runs/x/model.safetensors

Resumable: run the same command again after an interruption.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from dataclasses import fields

from coopdiff_core.cli.common import fail
from coopdiff_core.cli.train import recipe_defaults
from coopdiff_core.data.windows import WindowError
from coopdiff_core.distill import DistillConfig, distill
from coopdiff_core.io.bags import BagError
from coopdiff_core.io.datasets import weighted_windows
from coopdiff_core.model.checkpoint import CheckpointError, load_checkpoint
from coopdiff_core.predictor import SHIPPED_CHECKPOINTS

RECIPE_KEYS = ("bags", "out", "teacher", "split", *(f.name for f in fields(DistillConfig) if f.name != "device"))


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    d = DistillConfig()
    p = argparse.ArgumentParser(prog="coopdiff-distill", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bags", nargs="*", help="bag folders; their train split is used")
    p.add_argument("--recipe", help="YAML file of these options and the bags with their weights (configs/student.yaml)")
    p.add_argument("--weights", nargs="+", type=float, metavar="W", help="one weight per bag folder, as coopdiff-train's")
    p.add_argument("--split", default="train", choices=["train", "val", "test"])
    p.add_argument("--teacher", default="teacher", help="the teacher checkpoint; teacher: the shipped teacher "
                                                         "(coopdiff_core/checkpoints/coopdiff_cpu_teacher.safetensors)")
    p.add_argument("--out", help="run folder: model.safetensors, log.jsonl, resume.pt")
    p.add_argument("--student-steps", type=int, default=d.student_steps, help="the student's DDIM steps")
    p.add_argument("--teacher-steps", type=int, default=d.teacher_steps, help="the teacher's DDIM steps")
    p.add_argument("--steps", type=int, default=d.steps, help="optimiser steps")
    p.add_argument("--batch-size", type=int, default=d.batch_size)
    p.add_argument("--num-samples", type=int, default=d.num_samples, help="K per history in the loss")
    p.add_argument("--lr", type=float, default=d.lr)
    p.add_argument("--warmup-steps", type=int, default=d.warmup_steps)
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--save-every", type=int, default=d.save_every)
    p.add_argument("--snapshot-every", type=int, default=0, metavar="N",
                   help="also write model_step<N>.safetensors every N steps (to choose on validation)")
    p.add_argument("--threads", type=int, default=0)
    p.add_argument("--device", default="cpu")
    args = p.parse_args(argv)
    recipe = None
    if args.recipe:
        try:
            recipe = recipe_defaults(args.recipe, RECIPE_KEYS)
        except ValueError as exc:
            fail(str(exc))
        p.set_defaults(**{k: v for k, v in recipe.items() if k != "bags"})
        args = p.parse_args(argv)
        if not args.bags:
            args.bags = recipe["bags"]
        elif "--weights" not in argv:
            args.weights = None  # the recipe's weights are for its own bags
    if not args.bags:
        fail("no bag folders: name them, or give --recipe")
    if not args.out:
        fail("--out is required (or an `out` in the recipe)")
    teacher = SHIPPED_CHECKPOINTS.get(args.teacher, args.teacher)
    try:
        cfg = DistillConfig(**{f.name: getattr(args, f.name) for f in fields(DistillConfig)})
        window_cfg = load_checkpoint(teacher)[1]
        if args.weights is not None and len(args.weights) != len(args.bags):
            raise ValueError(f"--weights: {len(args.weights)} weights for {len(args.bags)} bag folders")
        dataset, _ = weighted_windows(args.bags, args.split, window_cfg, args.weights)
        info = {"command": "coopdiff-distill " + shlex.join(argv), "teacher": args.teacher,
                **({"recipe": recipe} if recipe else {})}
        path = distill(teacher, cfg, dataset, args.out, info)
    except (BagError, WindowError, CheckpointError, ValueError) as exc:
        fail(str(exc))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
