"""coopdiff-convert-interact: InterAct / InterMimic clips (<dataset>/<clip>.pt, the plain (T, 591) tensor or the
dict form with n objects) -> one rosbag2/MCAP bag each."""

from __future__ import annotations

import argparse
from pathlib import Path

from coopdiff_core.data import interact
from coopdiff_core.data.measured import ClipFormatError, list_clip_files
from coopdiff_core.cli.common import fail
from coopdiff_core.cli.clips import clip_arguments, convert, objects_folder, select


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="coopdiff-convert-interact", description=__doc__)
    clip_arguments(parser, "object templates: DIR/<name>/<name>.obj, else DIR/<name>/sample_points.npy")
    args = parser.parse_args(argv)
    objects = objects_folder(args)
    if not objects.is_dir():
        fail(f"{objects}: no such objects folder (give --objects DIR)")
    try:
        clips = select(list_clip_files(args.src, ".pt"), args.clips, ", ".join(args.src))
    except ClipFormatError as exc:
        fail(str(exc))
    templates: dict[str, tuple] = {}

    def read(path: Path):
        clip = interact.load_interact_clip(path)
        name = clip.object
        if name not in templates:
            templates[name] = interact.load_object(objects, name)
            if "convex hull" in templates[name][2]:
                print(f"object '{name}': {templates[name][2]}")
        return interact.read_clip(path, objects, templates[name], clip)

    convert(clips, read, args.out_dir, args.overwrite)


if __name__ == "__main__":
    main()
