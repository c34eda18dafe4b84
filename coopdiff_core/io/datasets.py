"""Sequences from bag folders, split the way the benchmark splits them."""

from __future__ import annotations

from tqdm import tqdm

from coopdiff_core.data.splits import SPLITS, split_of
from coopdiff_core.data.windows import WindowConfig, WindowDataset, long_enough
from coopdiff_core.sequence import Sequence
from coopdiff_core.io.bags import BagError, find_bags, read_sequence_bag


def load_sequences(paths, split: str | None = None, progress: bool = True,
                   frames: tuple[float, float] | None = None) -> list[Sequence]:
    """Read every bag under `paths`; keep only `split` ("train", "val" or "test") when given, and
    only the `frames` fraction (from, to) of every sequence when given."""
    bags = find_bags(paths)
    if not bags:
        raise BagError(f"no bags found under {', '.join(map(str, paths))}")
    seqs = [read_sequence_bag(b) for b in tqdm(bags, desc="reading bags", unit="bag", disable=not progress,
                                                  leave=False)]
    if split is not None:
        if split not in SPLITS:
            raise ValueError(f"unknown split '{split}', expected one of {SPLITS}")
        seqs = [s for s in seqs if split_of(s.name) == split]
        if not seqs:
            raise BagError(f"no {split} sequences among {len(bags)} bags under {', '.join(map(str, paths))}")
    if frames is not None:
        lo, hi = frames
        if not 0.0 <= lo < hi <= 1.0:
            raise ValueError(f"frame range must satisfy 0 <= from < to <= 1, got {lo} {hi}")
        seqs = [s.slice(int(round(lo * len(s))), int(round(hi * len(s)))) for s in seqs]
    return seqs


def weighted_windows(bags, split: str | None, cfg: WindowConfig, weights=None, progress: bool = True,
                     frames: tuple[float, float] | None = None) -> tuple[WindowDataset, list[list[str]]]:
    """The windows of several bag folders, each folder a group drawn with its weight (None: by window
    count), as training draws them; and per folder the names of the sequences left out as shorter than
    one window."""
    kept, short = [], []
    for bag in bags:
        k, s = long_enough(load_sequences([bag], split, progress=progress, frames=frames), cfg)
        kept.append(k)
        short.append(s)
    seqs = [seq for group in kept for seq in group]
    groups = [g for g, group in enumerate(kept) for _ in group]
    return WindowDataset(seqs, cfg, groups=groups, group_weights=weights), short
