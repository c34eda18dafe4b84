"""Score many checkpoints on one split in one process (the bags are read once), writing one JSON per
(method, K, sampling seed) in coopdiff-evaluate's format: the same code as `coopdiff-evaluate`.

    .venv/bin/python research/real_eval.py --split val --out out/real/val --seeds 0 \\
        ft_real_synth_step2000=runs/real/ft_real_synth/model_stage3_step2000.safetensors ...
    .venv/bin/python research/real_eval.py --split behave --out out/real/behave --num-samples 1 8 embedded
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from coopdiff_core.data.windows import long_enough
from coopdiff_core.evaluate import evaluate
from coopdiff_core.files import write_text_atomic
from coopdiff_core.model.sampler import SamplingConfig
from coopdiff_core.predictor import BASELINES, Predictor
from coopdiff_core.io.datasets import load_sequences
from coopdiff_core.tracked_input import INPUTS, TrackedInput

REAL = ["out/real/bags/OMOMO", "out/real/bags/BallPlay-M", "out/real/bags/ParaHome", "out/real/bags/ParaHome-InterAct"]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("methods", nargs="+", help="baseline names, 'embedded' or NAME=CHECKPOINT")
    p.add_argument("--split", required=True, choices=["val", "test", "test_indomain", "behave"])
    p.add_argument("--out", required=True)
    p.add_argument("--num-samples", nargs="+", type=int, default=[1])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2], help="sampling seeds (K > 1 only: sample 0, "
                   "all of K = 1, does not depend on the seed)")
    p.add_argument("--input", choices=INPUTS, default="full", help="as coopdiff-evaluate's --input")
    p.add_argument("--noise", type=float, default=0.0, metavar="METRES", help="as coopdiff-evaluate's --noise")
    p.add_argument("--missing", type=float, default=0.0, metavar="SHARE", help="as coopdiff-evaluate's --missing")
    args = p.parse_args()
    tracked = TrackedInput(input=args.input, noise_m=args.noise, missing=args.missing)
    torch.set_num_threads(1)
    bags, split = (["out/real/behave"], None) if args.split == "behave" else (REAL, args.split)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    seqs = None
    for spec in args.methods:
        name, _, path = spec.partition("=")
        for k in args.num_samples:
            for seed in ([0] if name in BASELINES or k == 1 else args.seeds):
                target = out / (f"{name}.json" if name in BASELINES else f"{name}_k{k}_seed{seed}.json")
                if target.exists() or (name in BASELINES and k > 1):
                    continue
                predictor = (Predictor.baseline(name, num_samples=k) if name in BASELINES else
                             Predictor.from_checkpoint(None if name == "embedded" else path,
                                                       SamplingConfig(num_samples=k)))
                if seqs is None:
                    seqs, short = long_enough(load_sequences(bags, split, progress=False), predictor.cfg)
                result = evaluate({name: predictor}, seqs, predictor.cfg, seed=seed, progress=False,
                                  tracked=tracked)
                result["config"] = {"bags": bags, "split": args.split, "num_samples": k, "sampler": "ddim",
                                    "sampling_steps": 5, "seed": seed, "input": args.input,
                                    "noise_m": args.noise, "missing": args.missing,
                                    "sequences": [s.name for s in seqs], "left_out_short": short}
                write_text_atomic(target, json.dumps(result, indent=2))
                m = result["methods"][name]
                print(f"{target.name}: human {m['mpjpe_h_mm']:.1f} trans {m['trans_mm']:.1f} rot {m['rot_q1e3']:.1f}",
                      flush=True)


if __name__ == "__main__":
    main()
