"""coopdiff-calibrate: calibrate the regions around a checkpoint's predictions and constant velocity's
(coopdiff_core.regions) on the windows of people and objects it has not seen, and store them in the
checkpoint's info (`info["regions"]`; the tensors are copied unchanged).

    coopdiff-calibrate out/real/bags/OMOMO ... --split val --out coopdiff_core/checkpoints/coopdiff_cpu.safetensors

The windows start every `--stride` frames (overlapping: more windows, each a little like its neighbours);
K = 1, the published sample, seed 0.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys

import numpy as np
from safetensors import safe_open
from safetensors.torch import save_file

from coopdiff_core.cli.common import fail
from coopdiff_core.evaluate import region_errors, stride_windows
from coopdiff_core.files import write_atomic
from coopdiff_core.io.bags import BagError
from coopdiff_core.io.datasets import load_sequences
from coopdiff_core.model.checkpoint import CheckpointError, read_metadata
from coopdiff_core.model.sampler import SamplingConfig
from coopdiff_core.predictor import SHIPPED_CHECKPOINTS, Predictor
from coopdiff_core.regions import calibrate


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    p = argparse.ArgumentParser(prog="coopdiff-calibrate", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bags", nargs="+", help="bag folders")
    p.add_argument("--split", default="val", choices=["train", "val", "test", "test_indomain", "all"],
                   help="the windows to calibrate on (default val: people and objects not in training)")
    p.add_argument("--checkpoint", default="embedded", help="the model (default: the embedded one)")
    p.add_argument("--out", required=True, help="the checkpoint to write: the model's, with the regions in its info")
    p.add_argument("--stride", type=int, default=5, help="frames between window starts (default 5)")
    p.add_argument("--threads", type=int, default=0)
    args = p.parse_args(argv)
    if args.stride < 1:
        fail("--stride must be at least 1")
    source = SHIPPED_CHECKPOINTS.get(args.checkpoint, args.checkpoint)
    try:
        if args.threads:
            import torch
            torch.set_num_threads(args.threads)
        meta = read_metadata(source)
        model = Predictor.from_checkpoint(source, SamplingConfig())
        cv = Predictor.baseline("constant_velocity", model.cfg)
        sequences = load_sequences(args.bags, None if args.split == "all" else args.split)
        windows = stride_windows(sequences, model.cfg, args.stride)
        regions = {name: calibrate(*region_errors(predictor, windows, model.cfg, progress=True, desc=name)).to_dict()
                   for name, predictor in (("model", model), ("constant_velocity", cv))}
    except (BagError, CheckpointError, ValueError) as exc:
        fail(str(exc))
    info = json.loads(meta.get("info", "{}"))
    info["regions"] = {**regions, "split": args.split, "stride": args.stride, "bags": args.bags,
                       "command": "coopdiff-calibrate " + shlex.join(argv)}
    with safe_open(str(source), framework="pt") as f:
        tensors = {k: f.get_tensor(k) for k in f.keys()}
    write_atomic(args.out, lambda tmp: save_file(tensors, tmp, metadata={**meta, "info": json.dumps(info)}))
    for name in ("model", "constant_velocity"):
        q = np.asarray(regions[name]["object"])
        print(f"{name}: {regions[name]['windows']} windows; 0.9-quantile of the object's score at the last frame "
              f"{q[list(np.round(regions[name]['coverages'], 2)).index(0.9), -1]:.2f}")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
