"""coopdiff-convert-behave: BEHAVE sequences -> one rosbag2/MCAP bag each."""

from __future__ import annotations

import argparse

from coopdiff_core.body import load_body_model
from coopdiff_core.data.behave import BehaveFormatError, list_sequences, read_sequence
from coopdiff_core.cli.common import fail
from coopdiff_core.cli.clips import convert


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="coopdiff-convert-behave", description=__doc__)
    parser.add_argument("behave_root", help="folder holding sequences/ and objects/")
    parser.add_argument("out_dir", help="where the bags go, one folder per sequence")
    parser.add_argument("--sequences", nargs="+", metavar="NAME", help="only these sequences (default: all)")
    parser.add_argument("--smplh-dir", help="folder with real SMPL-H model files (<gender>/model.npz); "
                                            "default: the built-in free body model")
    parser.add_argument("--overwrite", action="store_true", help="replace bags that already exist")
    args = parser.parse_args(argv)

    try:
        available = {p.name: p for p in list_sequences(args.behave_root)}
        body = load_body_model(args.smplh_dir)
    except (BehaveFormatError, FileNotFoundError, ValueError) as exc:
        fail(str(exc))
    names = args.sequences or sorted(available)
    unknown = [n for n in names if n not in available]
    if unknown:
        fail(f"{args.behave_root}: no such sequences {unknown}")
    if not names:
        fail(f"{args.behave_root}: no sequences found")
    convert(names, lambda name: read_sequence(args.behave_root, name, body), args.out_dir, args.overwrite,
            names=names)


if __name__ == "__main__":
    main()
