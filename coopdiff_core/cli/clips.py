"""The loop every clip converter shares: check the outputs, read each clip, write one bag per clip."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from tqdm import tqdm

from coopdiff_core.data.measured import ClipFormatError
from coopdiff_core.sequence import Sequence
from coopdiff_core.io.bags import write_sequence_bag
from coopdiff_core.cli.common import fail, writable_dir


def clip_arguments(parser: argparse.ArgumentParser, objects_help: str) -> None:
    """The arguments every clip converter takes."""
    parser.add_argument("src", nargs="+", help="folders holding <group>/<clip>.pt or <clip>.pt, or clip files")
    parser.add_argument("out_dir", help="where the bags go, one folder per clip")
    parser.add_argument("--objects", help=objects_help + " (default: the 'objects' folder beside the first SRC folder)")
    parser.add_argument("--clips", nargs="+", metavar="NAME", help="only these clips (file names without .pt)")
    parser.add_argument("--overwrite", action="store_true", help="replace bags that already exist")


def objects_folder(args: argparse.Namespace) -> Path:
    first = Path(args.src[0])
    return Path(args.objects) if args.objects else (first if first.is_dir() else first.parent).parent / "objects"


def summary(seq: Sequence, path: Path) -> str:
    """One line per converted sequence."""
    return (f"{seq.name}: {len(seq)} frames at {seq.fps:.1f} fps, object '{seq.template.name}', "
            f"{int((seq.contact_regions >= 0).any(1).sum())} frames with contact -> {path}")


def select(clips: list[Path], names: list[str] | None, where: str) -> list[Path]:
    """The clips named in `names` (file stems), all when None; unknown names fail."""
    if not clips:
        fail(f"{where}: no clips found")
    if names is None:
        return clips
    by_name = {c.stem: c for c in clips}
    unknown = [n for n in names if n not in by_name]
    if unknown:
        fail(f"{where}: no such clips {unknown}")
    return [by_name[n] for n in names]


def convert(clips: list, read: Callable[[object], Sequence], out_dir: str, overwrite: bool,
            names: list[str] | None = None) -> None:
    """Read each clip (a file, or whatever `read` takes) and write it as `out_dir/<name>` (`names`,
    default the clip files' stems; the sequence `read` returns carries the same name); one error
    line and exit code 2 on a bad clip."""
    names = names or [c.stem for c in clips]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        fail(f"clips of the same name in different folders: {dup}")
    out = Path(out_dir)
    existing = [n for n in names if (out / n).exists()]
    if existing and not overwrite:
        fail(f"{out / existing[0]}: already exists (use --overwrite to replace it)")
    total = 0
    for clip in tqdm(clips, desc="converting", unit="clip"):
        try:
            seq = read(clip)
        except (ClipFormatError, ValueError) as exc:
            fail(str(exc))
        out = writable_dir(out_dir)  # only once a clip has been read: a bad first clip leaves no folder
        try:
            write_sequence_bag(seq, out / seq.name, overwrite=overwrite)
        except ValueError as exc:  # a value the bag's messages cannot hold
            fail(str(exc))
        except OSError as exc:
            fail(f"{out / seq.name}: cannot write bag ({exc})")
        total += len(seq)
        tqdm.write(summary(seq, out / seq.name))
    print(f"wrote {len(clips)} bag(s), {total} frames, to {out_dir}")
