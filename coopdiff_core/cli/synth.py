"""coopdiff-synth: procedural BEHAVE-like interactions as rosbag2/MCAP bags."""

from __future__ import annotations

import argparse

from tqdm import tqdm

from coopdiff_core.data.synthetic import generate_sequence
from coopdiff_core.io.bags import write_sequence_bag
from coopdiff_core.cli.common import fail, writable_dir


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="coopdiff-synth", description=__doc__)
    p.add_argument("out_dir", help="where the bags go, one folder per sequence")
    p.add_argument("--sequences", type=int, required=True, help="how many sequences")
    p.add_argument("--seed", type=int, required=True, help="seed; the benchmark's test split is seed 1")
    p.add_argument("--overwrite", action="store_true", help="replace bags that already exist")
    args = p.parse_args(argv)
    if args.sequences < 1:
        fail("--sequences must be at least 1")
    out = writable_dir(args.out_dir)
    frames = 0
    for index in tqdm(range(args.sequences), desc=f"synthesising (seed {args.seed})", unit="seq"):
        seq = generate_sequence(args.seed, index)
        try:
            write_sequence_bag(seq, out / seq.name, overwrite=args.overwrite)
        except FileExistsError as exc:
            fail(str(exc))
        frames += len(seq)
    print(f"wrote {args.sequences} bag(s), {frames} frames, to {out}")


if __name__ == "__main__":
    main()
