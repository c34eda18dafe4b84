"""coopdiff-evaluate: score methods on the test windows of bags.

    coopdiff-evaluate bags/synthetic --methods constant_velocity coopdiff=runs/coopdiff/model.safetensors \\
        --json out/eval.json --num-samples 8

A method is a baseline name (zero_velocity, constant_velocity), `embedded`
(the shipped checkpoint), `teacher` (the DDIM-5 model it was distilled from),
NAME=CHECKPOINT, or `guarded` / `guarded=CHECKPOINT`:
the node's fallback to constant velocity (`fallback:=auto`) around the embedded
model (or that checkpoint), run over each sequence in stream order. Writes the JSON, the same table
as markdown (OUT with .md) and a plot of error against future frame (.png).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import torch

from coopdiff_core.data.windows import WindowConfig, WindowError, long_enough
from coopdiff_core.evaluate import Guarded, evaluate, region_report, stride_windows
from coopdiff_core.regions import RegionCalibration
from coopdiff_core.files import write_text_atomic
from coopdiff_core.model.checkpoint import CheckpointError, read_metadata
from coopdiff_core.correction import CorrectionConfig
from coopdiff_core.model.sampler import SamplingConfig
from coopdiff_core.predictor import BASELINES, EMBEDDED_CHECKPOINT, Predictor
from coopdiff_core.skeletons import SKELETONS
from coopdiff_core.tracked_input import INPUTS, TrackedInput
from coopdiff_core.quality import DEFAULT_HOLD_S, DEFAULT_MARGIN, DEFAULT_MIN_SCORED, DEFAULT_WINDOW_S
from coopdiff_core.support import DEFAULT_MIN_SHARE
from coopdiff_core.report import markdown_table, plot_curves
from coopdiff_core.io.bags import BagError
from coopdiff_core.cli.common import add_sampling_arguments, fail, sampling_from_args
from coopdiff_core.io.datasets import load_sequences


def build_predictors(specs: list[str], sampling: SamplingConfig, both_corrections: bool = False,
                     guard: dict | None = None) -> dict:
    """Methods by name (`Predictor.from_spec`); with `both_corrections`, each learned method with
    the correction off and as NAME+correction; `guarded` / `guarded=CHECKPOINT` with the fallback
    settings `guard` (and the correction off)."""
    predictors = {}
    for spec in specs:
        if spec == "guarded" or spec.startswith("guarded="):
            model_spec = f"model={spec.partition('=')[2]}" if "=" in spec else "embedded"
            _, model = Predictor.from_spec(model_spec, replace(sampling, correction=None))
            predictors[spec] = Guarded(model, **(guard or {}))
            continue
        learned = spec not in BASELINES
        for corrected in ((None, CorrectionConfig()) if both_corrections else (sampling.correction,)):
            name, predictor = Predictor.from_spec(spec, replace(sampling, correction=corrected if learned else None))
            predictors[name] = predictor
    return predictors


def score_regions(predictors: dict, seqs, cfg, coverage: float, stride: int, result: dict) -> str:
    """Add each method's region `coverage` and `radius_mm` per future frame to `result`; the table of them.
    A learned method uses its checkpoint's calibration, constant velocity the embedded checkpoint's (or the
    first learned method's) calibration of constant velocity; the guarded output its model's calibrations of
    the model and of constant velocity, each part's as the fallback published it."""
    learned = [p.regions for p in predictors.values() if p.regions]
    # else the embedded checkpoint's, from its metadata: no model to load for that
    source = learned[0] if learned else json.loads(read_metadata(EMBEDDED_CHECKPOINT).get("info", "{}")).get("regions")
    cv_regions = (source or {}).get("constant_velocity")
    windows = stride_windows(seqs, cfg, stride)
    lines = [f"regions at coverage {coverage} ({len(windows)} windows, one every {stride} frames): per future frame",
             "| method | body coverage (min-max) | object coverage (min-max) | body radius mm (mean, last frame) "
             "| object radius mm (mean, last frame) |", "|---|---|---|---|---|"]
    for name, predictor in predictors.items():
        own = predictor.regions or {}
        calibration = cv_regions if name == "constant_velocity" else own.get("model")
        if calibration is None:
            if name in BASELINES and name != "constant_velocity":
                continue
            raise ValueError(f"method '{name}': its checkpoint holds no region calibration (run coopdiff-calibrate)")
        cv_calibration = own.get("constant_velocity") if isinstance(predictor, Guarded) else None
        report = region_report(predictor, RegionCalibration.from_dict(calibration), windows, cfg, coverage,
                               cv_calibration=RegionCalibration.from_dict(cv_calibration) if cv_calibration else None)
        result["methods"][name].update(report)
        b, o = report["coverage"]["body"], report["coverage"]["object"]
        rb, ro = report["radius_mm"]["body"], report["radius_mm"]["object"]
        lines.append(f"| {name} | {min(b):.3f}-{max(b):.3f} | {min(o):.3f}-{max(o):.3f} | "
                     f"{sum(rb) / len(rb):.0f}, {rb[-1]:.0f} | {sum(ro) / len(ro):.0f}, {ro[-1]:.0f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="coopdiff-evaluate", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bags", nargs="+", help="bag folders or bags")
    p.add_argument("--methods", nargs="+", default=["zero_velocity", "constant_velocity", "embedded"])
    p.add_argument("--json", required=True, help="output JSON path (.md and .png written beside it)")
    add_sampling_arguments(p, correction_choices=("off", "on", "both"))
    p.add_argument("--threads", type=int, default=1,
                   help="torch CPU threads (0: torch's default); one avoids OpenMP stalls on a shared CPU")
    p.add_argument("--split", default="test", choices=["test", "val", "test_indomain", "train", "all"],
                   help="which sequences (default: the test split)")
    p.add_argument("--title", default="", help="caption for the markdown table")
    p.add_argument("--frames", nargs=2, type=float, metavar=("FROM", "TO"),
                   help="use only this fraction of every sequence, e.g. 0 0.7 (a within-sequence split)")
    p.add_argument("--input", default="full", choices=INPUTS,
                   help="full: poses as recorded; positions: joint positions only, rotations fitted (as the node "
                        "does for a tracker)")
    p.add_argument("--skeleton", default="smplh", choices=SKELETONS,
                   help="with --input positions: the tracker layout the histories are mapped through")
    p.add_argument("--noise", type=float, default=0.0, metavar="METRES",
                   help="with --input positions: Gaussian noise per joint (standard deviation)")
    p.add_argument("--missing", type=float, default=0.0, metavar="FRACTION",
                   help="with --input positions: joints dropped at random per frame")
    p.add_argument("--horizon", type=int,
                   help="frames to predict; longer than the model's future: autoregressive rollout")
    p.add_argument("--fallback-margin", type=float, default=DEFAULT_MARGIN,
                   help="guarded: how much worse than constant velocity (a fraction) before falling back")
    p.add_argument("--fallback-hold", type=float, default=DEFAULT_HOLD_S, help="guarded: seconds a condition must hold")
    p.add_argument("--quality-window", type=float, default=DEFAULT_WINDOW_S, help="guarded: seconds of running scores")
    p.add_argument("--fallback-min-scored", type=int, default=DEFAULT_MIN_SCORED,
                   help="guarded: scored predictions in the window, made since the part's last switch, "
                        "before it may switch")
    p.add_argument("--fallback-min-support", type=float, default=DEFAULT_MIN_SHARE, metavar="SHARE",
                   help="guarded: constant velocity's object for a history touching a contact region that fewer "
                        "than this share of the model's training histories touched (0: never)")
    p.add_argument("--coverage", type=float, metavar="C",
                   help="also score the calibrated regions (coopdiff-calibrate) at this coverage, e.g. 0.9: "
                        "per future frame the share of true joints and objects inside them, and their mean radius")
    p.add_argument("--coverage-stride", type=int, default=5, metavar="FRAMES",
                   help="with --coverage: the regions are scored on windows starting every this many frames")
    args = p.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        guard = {"margin": args.fallback_margin, "hold_s": args.fallback_hold, "window_s": args.quality_window,
                 "min_scored": args.fallback_min_scored, "min_support": args.fallback_min_support}
        predictors = build_predictors(args.methods, sampling_from_args(args, args.correction == "on"),
                                      args.correction == "both", guard)
        seqs = load_sequences(args.bags, None if args.split == "all" else args.split,
                              frames=tuple(args.frames) if args.frames else None)
        cfg = next(iter(predictors.values())).cfg if predictors else WindowConfig()
        seqs, short = long_enough(seqs, cfg)
        if short:
            print(f"left out {len(short)} sequence(s) shorter than one window ({cfg.length} frames): "
                  f"{', '.join(short[:3])}{' ...' if len(short) > 3 else ''}", file=sys.stderr)
        tracked = TrackedInput(args.input, args.skeleton, args.noise, args.missing, args.seed)
        result = evaluate(predictors, seqs, cfg, seed=args.seed, horizon=args.horizon, tracked=tracked)
        if args.coverage is not None:
            regions_table = score_regions(predictors, seqs, cfg, args.coverage, args.coverage_stride, result)
    except (BagError, CheckpointError, WindowError, ValueError) as exc:
        fail(str(exc))
    result["config"] = {"bags": args.bags, "split": args.split, "num_samples": args.num_samples,
                        "sampler": args.sampler, "sampling_steps": args.sampling_steps, "runtime": args.runtime,
                        "seed": args.seed, "past": cfg.past, "future": cfg.future,
                        "horizon": args.horizon or cfg.future, "input": args.input, "skeleton": args.skeleton,
                        "noise_m": args.noise, "missing": args.missing, "correction": args.correction, "anchor": args.anchor,
                        "fps": cfg.fps, "frames": args.frames, "sequences": [s.name for s in seqs],
                        "left_out_short": short}
    write_text_atomic(out, json.dumps(result, indent=2))
    table = markdown_table(result, args.title)
    write_text_atomic(out.with_suffix(".md"), table)
    plot_curves(result, out.with_suffix(".png"), 1.0 / cfg.fps)
    print(table)
    if args.coverage is not None:
        print(regions_table)
    print(f"wrote {out}, {out.with_suffix('.md')}, {out.with_suffix('.png')}")


if __name__ == "__main__":
    main()
