"""coopdiff-demo: the main job on the embedded default.

1. Convert the real BEHAVE sample (if present) into a bag and summarise it
   with the bundled synthetic bags.
2. Replay a bag through the anticipator node with the embedded checkpoint,
   record /hoi/prediction, and print its scores beside constant velocity's:
   a real test clip (an OMOMO capture of the real-data test split) when
   ../shared/realdata is present, else a bundled synthetic test bag.
3. Render one picture of a predicted window.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

from coopdiff_core.body import JOINT_NAMES
from coopdiff_core.data.behave import BehaveFormatError, list_sequences, read_sequence
from coopdiff_core.data.measured import ClipFormatError
from coopdiff_core.data.splits import is_test_sequence
from coopdiff_core.data.windows import WindowConfig, WindowError, window_starts
from coopdiff_core.data import interact
from coopdiff_core.evaluate import evaluate, evaluation_windows, history_of
from coopdiff_core.predictor import Predictor
from coopdiff_core.files import REPOSITORY
from coopdiff_core.render import render_window
from coopdiff_core.io.bags import BagError, find_bags, read_sequence_bag, write_sequence_bag
from coopdiff_core.cli.common import fail, writable_dir
from coopdiff_ros.tools.evaluate_bag import run, score_recording

REPO = REPOSITORY
DEFAULT_BEHAVE = REPO.parent / "shared" / "behave_sample"
BUNDLED_BAGS = REPO / "bags"
DEFAULT_BAG = BUNDLED_BAGS / "synthetic" / "test" / "synth_s1_0001_cylinder_carry"
DEFAULT_REALDATA = REPO.parent / "shared" / "realdata"
REAL_DEMO_CLIP = "sub2_largetable_014"  # in the real-data test split (coopdiff_core/data/real_split.json)


def real_demo_bag(realdata: Path, out: Path) -> Path | None:
    """The real test clip converted into `out` (licensed data: never into the repository), or None."""
    clip = realdata / "interact" / "OMOMO" / f"{REAL_DEMO_CLIP}.pt"
    if not clip.is_file():
        return None
    seq = interact.read_clip(clip, realdata / "interact" / "objects")
    return write_sequence_bag(seq, out / "real" / seq.name, overwrite=True)


def summarize(bag: Path, cfg: WindowConfig) -> str:
    seq = read_sequence_bag(bag)
    touching = seq.contact_regions >= 0
    counts = np.bincount(seq.contact_regions[touching].astype(int), minlength=len(JOINT_NAMES))
    top = ", ".join(JOINT_NAMES[i] for i in np.argsort(-counts)[:3] if counts[i])
    test = is_test_sequence(seq.name)
    try:
        windows = len(window_starts(seq, cfg, test=test))
    except WindowError:
        windows = 0
    return (f"| {seq.name} | {'test' if test else 'train'} | {len(seq)} | {seq.fps:.1f} | "
            f"{seq.stamps[-1] - seq.stamps[0]:.1f} | {seq.template.name} | {touching.any(1).mean():.0%} | "
            f"{top or '-'} | {windows} |")


def convert_and_summarize(behave: Path, out: Path) -> None:
    bags = []
    if (behave / "sequences").is_dir():
        for seq_dir in list_sequences(behave):
            seq = read_sequence(behave, seq_dir.name)
            bags.append(write_sequence_bag(seq, out / "behave" / seq_dir.name, overwrite=True))
            print(f"converted {seq_dir.name} -> {bags[-1]}")
    else:
        print(f"no BEHAVE sample at {behave}; summarising the bundled bags only")
    bags += find_bags([BUNDLED_BAGS]) if BUNDLED_BAGS.is_dir() else []
    cfg = WindowConfig()
    print(f"\n| bag | split | frames | fps | seconds | object | frames in contact | top contact regions | "
          f"windows ({cfg.past}+{cfg.future}) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for bag in bags:
        print(summarize(bag, cfg))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="coopdiff-demo", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--behave", default=os.environ.get("BEHAVE_SAMPLE", str(DEFAULT_BEHAVE)),
                        help="BEHAVE folder to convert (default: the shared sample)")
    parser.add_argument("--bag", help="bag to replay through the node (default: a real test clip from "
                                      "../shared/realdata when present, else a bundled synthetic test bag)")
    parser.add_argument("--realdata", default=str(DEFAULT_REALDATA), help="real interaction data folder")
    parser.add_argument("--checkpoint", default="", help="default: the embedded checkpoint")
    parser.add_argument("--rate", type=float, default=0.25, help="replay speed factor (slow: every window gets its prediction)")
    parser.add_argument("--out", default=str(REPO / "out" / "demo"), help="output folder")
    args = parser.parse_args(argv)
    out = writable_dir(args.out)
    try:
        convert_and_summarize(Path(args.behave), out)
        bag = Path(args.bag) if args.bag else (real_demo_bag(Path(args.realdata), out) or DEFAULT_BAG)
        print(f"\nreplaying {bag.name} through the anticipator node ({args.checkpoint or 'embedded checkpoint'})")
        # the model itself, without the fallback to constant velocity: its own scores are the point here
        params = {"checkpoint": args.checkpoint, "num_samples": 1, "sampling_steps": 0, "seed": 0, "fallback": "off"}
        count, cfg = run(bag, out / "predictions", params, args.rate, overwrite=True)
        result = score_recording(bag, out / "predictions", cfg)
        print(f"recorded {count} predictions -> {out / 'predictions'}; "
              f"scored {result['scored']} of {result['windows']} test windows")
        seq = read_sequence_bag(bag)
        cv = evaluate({"constant_velocity": Predictor.baseline("constant_velocity", cfg)}, [seq], cfg,
                      progress=False)["methods"]["constant_velocity"]
        print("| metric | node (embedded model) | constant velocity |\n|---|---|---|")
        for name, value in result.get("metrics", {}).items():
            print(f"| {name} | {value:.3f} | {cv.get(name, float('nan')):.3f} |")
        predictor = Predictor.from_checkpoint(args.checkpoint or None)
        _, start = evaluation_windows([seq], predictor.cfg)[1]
        picture = out / "prediction.png"
        render_window(seq, start, predictor.cfg, predictor.predict(history_of(seq, start, predictor.cfg)), picture,
                      predictor.name)
        print(f"wrote {picture}")
    except (BagError, BehaveFormatError, ClipFormatError, WindowError, ValueError, RuntimeError) as exc:
        fail(str(exc))


if __name__ == "__main__":
    main()
