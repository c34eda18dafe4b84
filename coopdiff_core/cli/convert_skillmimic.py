"""coopdiff-convert-skillmimic: SkillMimic clips (BallPlay-M, ParaHome) -> one rosbag2/MCAP bag each.

The format is told by the clip's columns: 337 is BallPlay (60 fps, resampled
to 30), 409 or 415 is ParaHome (30 fps; with two objects, the one that moves).
"""

from __future__ import annotations

import argparse

from coopdiff_core.data import skillmimic
from coopdiff_core.data.measured import ClipFormatError, list_clip_files
from coopdiff_core.cli.common import fail
from coopdiff_core.cli.clips import clip_arguments, convert, objects_folder, select


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="coopdiff-convert-skillmimic", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    clip_arguments(parser, "ParaHome meshes DIR/<name>.obj; BallPlay's ball needs none")
    args = parser.parse_args(argv)
    objects = objects_folder(args)
    try:
        clips = select(list_clip_files(args.src, ".pt"), args.clips, ", ".join(args.src))
    except ClipFormatError as exc:
        fail(str(exc))
    convert(clips, lambda clip: skillmimic.read_clip(clip, objects), args.out_dir, args.overwrite)


if __name__ == "__main__":
    main()
