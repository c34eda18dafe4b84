"""coopdiff-render: draw one window of a bag and its prediction, as in the paper's figures.

    coopdiff-render bags/synthetic/synth_s1_0000_chair_push --method constant_velocity --out fig.png
    coopdiff-render BAG --start 70 --method coopdiff=runs/coopdiff/model.safetensors --out fig.gif --num-samples 4

History and ground-truth future are grey, the prediction is in colour (with K
samples the first is solid, the others faint), contacts are red. A method is
a baseline name (zero_velocity, constant_velocity), `embedded` (the shipped
checkpoint) or NAME=CHECKPOINT, as in coopdiff-evaluate. PNG: key frames side
by side; GIF: every frame of the window in real time.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from coopdiff_core.data.windows import WindowError, window_starts
from coopdiff_core.evaluate import history_of
from coopdiff_core.model.checkpoint import CheckpointError
from coopdiff_core.predictor import Predictor
from coopdiff_core.render import FORMATS, render_window, window_frames
from coopdiff_core.io.bags import BagError, read_sequence_bag
from coopdiff_core.cli.common import add_sampling_arguments, fail, sampling_from_args, writable_dir


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="coopdiff-render", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bag", help="one sequence bag")
    p.add_argument("--start", type=int, help="first (history) frame of the window; default: the first test window")
    p.add_argument("--method", required=True, help="constant_velocity, zero_velocity, embedded or NAME=CHECKPOINT")
    p.add_argument("--out", required=True, help="output picture, .png or .gif")
    add_sampling_arguments(p)
    args = p.parse_args(argv)
    out = Path(args.out)
    # checked before the (possibly slow) prediction, so a typo costs nothing
    if out.suffix.lower() not in FORMATS:
        fail(f"{out}: unsupported extension '{out.suffix}', expected one of {', '.join(FORMATS)}")
    sampling = sampling_from_args(args)
    writable_dir(out.parent)
    try:
        name, predictor = Predictor.from_spec(args.method, sampling)
        seq = read_sequence_bag(args.bag)
        cfg = predictor.cfg
        start = int(window_starts(seq, cfg, test=True)[0]) if args.start is None else args.start
        window_frames(seq, start, cfg)  # a clear error before history_of would index past the end
        prediction = predictor.predict(history_of(seq, start, cfg))
        render_window(seq, start, cfg, prediction, out, name)
    except (BagError, CheckpointError, WindowError, ValueError) as exc:
        fail(str(exc))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
