"""Record a checkpoint's contact support (coopdiff_core.support) from the bag folders and weights it was
trained on, for checkpoints trained before `coopdiff-train` recorded it. Only the metadata's `info`
changes: the weights are copied as they are. The shipped checkpoint's last training (experiments
row 79) drew from the real train clips and the synthetic train bags at weights 1 1 0.1 0.7:

    .venv/bin/python research/contact_support.py coopdiff_core/checkpoints/coopdiff_cpu.safetensors \\
        out/real/bags/OMOMO out/real/bags/BallPlay-M out/real/bags/ParaHome bags/synthetic/train \\
        --weights 1 1 0.1 0.7
"""

from __future__ import annotations

import argparse
import json

from safetensors import safe_open
from safetensors.torch import load_file, save_file

from coopdiff_core.files import write_atomic
from coopdiff_core.io.datasets import weighted_windows
from coopdiff_core.model.checkpoint import load_checkpoint
from coopdiff_core.support import REGION_NAMES, training_contact_support


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoint")
    p.add_argument("bags", nargs="+", help="the bag folders it was trained on (their train split)")
    p.add_argument("--weights", nargs="+", type=float, required=True)
    args = p.parse_args()
    _, cfg, _ = load_checkpoint(args.checkpoint)
    dataset = weighted_windows(args.bags, "train", cfg, args.weights, progress=False)[0]
    support = training_contact_support(dataset)
    with safe_open(args.checkpoint, framework="pt") as f:
        meta = f.metadata()
    info = json.loads(meta["info"])
    info["contact_support"] = support
    meta["info"] = json.dumps(info)
    tensors = load_file(args.checkpoint)
    write_atomic(args.checkpoint, lambda tmp: save_file(tensors, tmp, metadata=meta))
    print(f"{args.checkpoint}: contact support of {len(dataset)} training windows:")
    print(", ".join(f"{REGION_NAMES[j]} {100 * s:.2f}%" for j, s in enumerate(support)))


if __name__ == "__main__":
    main()
