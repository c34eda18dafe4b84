"""coopdiff-demo: the main job on the embedded default.

For now (the model and node are being built): convert the real BEHAVE sample
to a bag, read it and the bundled synthetic bags back, and print a summary.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

from coopdiff_core.body import JOINT_NAMES
from coopdiff_core.data.behave import BehaveFormatError, list_sequences, read_sequence
from coopdiff_core.data.windows import WindowConfig, WindowError, is_test_sequence, window_starts
from coopdiff_ros.bagio import BagError, find_bags, read_sequence_bag, write_sequence_bag
from coopdiff_ros.cli import fail, writable_dir

REPO = Path(__file__).resolve().parents[1]
DEFAULT_BEHAVE = REPO.parent / "shared" / "behave_sample"
BUNDLED_BAGS = REPO / "bags"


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


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="coopdiff-demo", description=__doc__)
    parser.add_argument("--behave", default=os.environ.get("BEHAVE_SAMPLE", str(DEFAULT_BEHAVE)),
                        help="BEHAVE folder to convert (default: the shared sample)")
    parser.add_argument("--out", default=str(REPO / "out" / "demo"), help="where converted bags go")
    args = parser.parse_args(argv)

    out = writable_dir(args.out)
    bags = []
    if (Path(args.behave) / "sequences").is_dir():
        try:
            for seq_dir in list_sequences(args.behave):
                seq = read_sequence(args.behave, seq_dir.name)
                bags.append(write_sequence_bag(seq, out / seq_dir.name, overwrite=True))
                print(f"converted {seq_dir.name} -> {bags[-1]}")
        except (BehaveFormatError, ValueError) as exc:
            fail(str(exc))
    else:
        print(f"no BEHAVE sample at {args.behave}; summarising the bundled bags only")
    try:
        bags += find_bags([BUNDLED_BAGS]) if BUNDLED_BAGS.is_dir() else []
        if not bags:
            fail("no bags to summarise")
        cfg = WindowConfig()
        print(f"\n| bag | split | frames | fps | seconds | object | frames in contact | top contact regions | "
              f"windows ({cfg.past}+{cfg.future}) |")
        print("|---|---|---|---|---|---|---|---|---|")
        for bag in bags:
            print(summarize(bag, cfg))
    except BagError as exc:
        fail(str(exc))


if __name__ == "__main__":
    main()
