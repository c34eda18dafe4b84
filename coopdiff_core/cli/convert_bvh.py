"""coopdiff-convert-bvh: body-only BVH takes (the Bandai Namco Research Motion datasets'
22-joint skeleton) -> OUT_DIR/<take>.npz each, the body-only training input.

Each .npz holds `joints` (T, 22, 3) float32, the SMPL-H body joints in metres, world REP-103
(x forward, y left, z up), `fps`, `name` and `source` (the .bvh it came from); read it with
`coopdiff_core.data.bvh.load_body_only`. Every take is read before anything is written, so a
bad one (one error line naming it, exit code 2) leaves OUT_DIR as it was; each file is written
under a temporary name and renamed.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from tqdm import tqdm

from coopdiff_core.cli.common import fail, writable_dir
from coopdiff_core.data.bvh import BodyClip, read_bvh, save_body_only
from coopdiff_core.data.measured import ClipFormatError


def bvh_files(paths: list[str]) -> list[Path]:
    """The .bvh files: each path is a file, or a folder searched recursively for *.bvh.

    Args:
        paths: files and folders.

    Raises:
        ClipFormatError: a path that is neither a file nor a folder.
    """
    files = []
    for p in map(Path, paths):
        if p.is_file():
            files.append(p)
        elif p.is_dir():
            files += sorted(f for f in p.rglob("*") if f.suffix.lower() == ".bvh" and f.is_file())
        else:
            raise ClipFormatError(f"{p}: no such file or folder")
    return files


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="coopdiff-convert-bvh", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("src", nargs="+", help=".bvh files, or folders searched recursively for them")
    parser.add_argument("out_dir", help="where the .npz files go, one per take")
    parser.add_argument("--overwrite", action="store_true", help="replace .npz files that already exist")
    args = parser.parse_args(argv)
    try:
        files = bvh_files(args.src)
    except ClipFormatError as exc:
        fail(str(exc))
    if not files:
        fail(f"{', '.join(args.src)}: no .bvh files found")
    stems = [f.stem for f in files]
    if len(set(stems)) != len(stems):
        dup = sorted({s for s in stems if stems.count(s) > 1})
        fail(f"takes of the same name in different folders: {dup}")
    out = Path(args.out_dir)
    existing = [out / f"{s}.npz" for s in stems if (out / f"{s}.npz").exists()]
    if existing and not args.overwrite:
        fail(f"{existing[0]}: already exists (use --overwrite to replace it)")
    clips: list[BodyClip] = []
    with tqdm(files, desc="reading", unit="take") as bar:
        for path in bar:
            try:
                clips.append(read_bvh(path))
            except ClipFormatError as exc:
                bar.close()  # the error on a line of its own, not after the bar
                fail(str(exc))
    out = writable_dir(out)  # only once every take has been read: a bad one leaves no folder
    with tqdm(clips, desc="writing", unit="take") as bar:
        for clip in bar:
            try:
                save_body_only(clip, out / f"{clip.name}.npz")
            except OSError as exc:
                bar.close()
                fail(f"{out / clip.name}.npz: cannot write ({exc.strerror or exc})")
    print(f"wrote {len(clips)} take(s), {sum(map(len, clips))} frames, to {out}")


if __name__ == "__main__":
    main()
