"""coopdiff-convert-hoi-skeleton: the Human-Object Interaction recordings of Wan et al. 2022
(<recording>.data, the paper's skeleton benchmark) -> one rosbag2/MCAP bag each.

The recordings are at 120 fps; every fourth frame is kept (30 fps). With --all-phases each
recording gives four bags, <recording>_phase0 .. _phase3, one per starting frame: four times
the windows of these short recordings, for evaluation (they are not independent).
The object is its 12 keypoints (the template's first 12 vertices, on their convex hull).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from coopdiff_core.cli.common import fail
from coopdiff_core.cli.clips import convert, select
from coopdiff_core.data import hoi_skeleton
from coopdiff_core.data.measured import ClipFormatError, list_clip_files


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="coopdiff-convert-hoi-skeleton", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("src", nargs="+", help="folders holding <recording>.data or <group>/<recording>.data, "
                                               "or recording files")
    parser.add_argument("out_dir", help="where the bags go, one folder per bag")
    parser.add_argument("--clips", nargs="+", metavar="NAME", help="only these recordings (file names without .data)")
    parser.add_argument("--all-phases", action="store_true", help="four bags per recording, one per starting frame")
    parser.add_argument("--overwrite", action="store_true", help="replace bags that already exist")
    args = parser.parse_args(argv)
    try:
        recordings = select(list_clip_files(args.src, ".data"), args.clips, ", ".join(args.src))
    except ClipFormatError as exc:
        fail(str(exc))
    phases = range(hoi_skeleton.STEP) if args.all_phases else (None,)
    jobs = [(path, phase) for path in recordings for phase in phases]

    def read(job: tuple[Path, int | None]):
        return hoi_skeleton.read_recording(*job)

    convert(jobs, read, args.out_dir, args.overwrite,
            names=[p.stem if k is None else f"{p.stem}_phase{k}" for p, k in jobs])


if __name__ == "__main__":
    main()
