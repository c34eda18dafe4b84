"""coopdiff-train: train CoopDiff (or an ablation) on bags.

    coopdiff-train --recipe configs/shipped.yaml                      # remake the embedded checkpoint
    coopdiff-train bags/synthetic --out runs/coopdiff                 # all stages
    coopdiff-train bags/synthetic --out runs/x --variant baseline
    coopdiff-train bags/synthetic --out runs/coopdiff --stages 2 3    # resume with stages 2 and 3
    torchrun --nproc_per_node=2 -m coopdiff_core.cli.train ...         # DistributedDataParallel
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys

import yaml

from coopdiff_core.data.windows import WindowError
from coopdiff_core.data.windows import WindowConfig
from coopdiff_core.model.coopdiff import VARIANTS, ModelConfig
from coopdiff_core.train import TrainConfig, train
from coopdiff_core.io.bags import BagError
from coopdiff_core.cli.common import fail
from coopdiff_core.io.datasets import weighted_windows
from coopdiff_core.support import training_contact_support

SIZES = {"cpu": ModelConfig.cpu, "paper": ModelConfig.paper}
# A recipe's keys: the options of the same names (dashes as underscores), and `bags`, a list of
# {path, weight}. Options given on the command line win over the recipe's.
RECIPE_KEYS = ("bags", "out", "variant", "size", "model_config", "stages", "steps", "batch_size", "lr", "seed",
               "threads", "snapshot_every", "init", "split")


def recipe_defaults(path: str, keys: tuple[str, ...] = RECIPE_KEYS) -> dict:
    """The argparse defaults a recipe file (YAML, plain data) of these `keys` sets; ValueError naming the file
    and the problem."""
    try:
        with open(path) as f:
            recipe = yaml.safe_load(f)
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"{path}: cannot read the recipe ({' '.join(str(exc).split())})") from exc
    if not isinstance(recipe, dict):
        raise ValueError(f"{path}: a recipe is a mapping of option names to values")
    unknown = sorted(set(recipe) - set(keys))
    if unknown:
        raise ValueError(f"{path}: unknown recipe keys {unknown} (known: {', '.join(keys)})")
    values = dict(recipe)
    bags = values.pop("bags", None)
    if not isinstance(bags, list) or not bags or not all(isinstance(b, dict) and set(b) == {"path", "weight"}
                                                         for b in bags):
        raise ValueError(f"{path}: bags must be a list of {{path, weight}} mappings")
    values["bags"] = [str(b["path"]) for b in bags]
    values["weights"] = [float(b["weight"]) for b in bags]
    if "model_config" in values:
        values["model_config"] = json.dumps(values["model_config"])
    return values


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    p = argparse.ArgumentParser(prog="coopdiff-train", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bags", nargs="*", help="bag folders; their train split is used")
    p.add_argument("--recipe", help="YAML file of these options and the bags with their weights (configs/shipped.yaml); "
                                    "options given here win over it")
    p.add_argument("--weights", nargs="+", type=float, metavar="W",
                   help="one weight per bag folder: windows are drawn from folder i with probability W_i / sum(W), "
                        "whatever its size (default: every window equally)")
    p.add_argument("--split", default="train", choices=["train", "val", "test"],
                   help="which split of the bags to train on (default: train)")
    p.add_argument("--out", help="run folder: model.safetensors, log.jsonl, resume.pt")
    p.add_argument("--variant", default="coopdiff", choices=sorted(VARIANTS))
    p.add_argument("--size", default="cpu", choices=sorted(SIZES), help="cpu: the shipped default; paper: 8+8 layers, width 256")
    p.add_argument("--model-config", help="JSON object of ModelConfig fields overriding the size")
    p.add_argument("--stages", nargs="+", type=int, help="stages to run (default: 1 2 3 with HIM, else 1)")
    p.add_argument("--steps", nargs=3, type=int, metavar=("S1", "S2", "S3"), default=TrainConfig.stage_steps)
    p.add_argument("--batch-size", type=int, default=TrainConfig.batch_size)
    p.add_argument("--lr", type=float, default=TrainConfig.lr)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="cpu")
    p.add_argument("--threads", type=int, default=0)
    p.add_argument("--snapshot-every", type=int, default=0, metavar="N",
                   help="also write model_stage<S>_step<N>.safetensors every N steps (to choose on validation)")
    p.add_argument("--all-sequences", action="store_true", help="train on every bag, ignoring the split")
    p.add_argument("--frames", nargs=2, type=float, metavar=("FROM", "TO"),
                   help="use only this fraction of every sequence, e.g. 0 0.7 (a within-sequence split)")
    p.add_argument("--init", help="start from this checkpoint's weights (same network; --model-config may change "
                        "the loss fields), e.g. with --stages 3")
    args = p.parse_args(argv)
    recipe = None
    if args.recipe:
        try:
            recipe = recipe_defaults(args.recipe)
        except ValueError as exc:
            fail(str(exc))
        p.set_defaults(**{k: v for k, v in recipe.items() if k != "bags"})
        args = p.parse_args(argv)
        args.bags = args.bags or recipe["bags"]
        if args.bags != recipe["bags"] and "--weights" not in argv:
            args.weights = None  # the recipe's weights are for its own bags
    if not args.bags:
        fail("no bag folders: name them, or give --recipe")
    if not args.out:
        fail("--out is required (or an `out` in the recipe)")
    try:
        overrides = json.loads(args.model_config) if args.model_config else {}
        if not isinstance(overrides, dict):
            raise ValueError("expected a JSON object of ModelConfig fields")
        base = SIZES[args.size](variant=args.variant).to_dict()
        window = {**base.pop("window"), **overrides.pop("window", {}),
                  **{k: overrides.pop(k) for k in WindowConfig.__dataclass_fields__ if k in overrides}}
        loss = {**base.pop("loss"), **overrides.pop("loss", {})}
        model_cfg = ModelConfig.from_dict({**base, **overrides, "window": window, "loss": loss})
    except (ValueError, TypeError) as exc:
        fail(f"--model-config: {exc}")
    window_cfg = model_cfg.window
    train_cfg = TrainConfig(stage_steps=tuple(args.steps), batch_size=args.batch_size, lr=args.lr, seed=args.seed,
                            device=args.device, threads=args.threads, snapshot_every=args.snapshot_every)
    try:
        rank0 = os.environ.get("RANK", "0") == "0"
        if args.weights is not None and len(args.weights) != len(args.bags):
            raise ValueError(f"--weights: {len(args.weights)} weights for {len(args.bags)} bag folders")
        if args.weights is not None and min(args.weights) <= 0:
            raise ValueError("--weights: every weight must be positive")
        split = None if args.all_sequences else args.split
        frames = tuple(args.frames) if args.frames else None
        dataset, left_out = weighted_windows(args.bags, split, window_cfg, args.weights, progress=rank0, frames=frames)
        for bag, short in zip(args.bags, left_out):
            if short and rank0:
                print(f"{bag}: left out {len(short)} sequence(s) shorter than one window ({window_cfg.length} "
                      f"frames): {', '.join(short[:3])}{' ...' if len(short) > 3 else ''}", file=sys.stderr)
    except (BagError, WindowError, ValueError) as exc:
        fail(str(exc))
    # the contact regions the model learns from: the node's fallback trusts it only on these
    info = {"command": "coopdiff-train " + shlex.join(argv), "sequences": len(dataset.sequences),
            "contact_support": training_contact_support(dataset)}
    if recipe is not None:
        info["recipe"] = recipe
    try:
        path = train(model_cfg, train_cfg, dataset, args.out, stages=args.stages, info=info,
                     init=args.init)
    except ValueError as exc:
        fail(str(exc))
    if rank0:
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
