"""Which split a sequence belongs to: train, val or test, by clip.

- Real clips listed in `real_split.json` (made once by `make_real_split`
  from the clip names under ../shared/realdata: per dataset, clips ranked by
  the SHA-256 of their name, the first 70% train, the next 15% val, the rest
  test) take the split written there. A clip listed as "excluded" belongs to
  no split: it repeats the frames of a clip on another side (BallPlay's
  `023pickle_layup_7` is `034_023pickle_layup_007_019` again, found after the
  split was made; ParaHome's `pour_kettlecup` repeats `pour_kettle_2`).
- BEHAVE: sequences recorded on Date03 are test (InterDiff's split).
- Synthetic: sequences generated from a test seed are test.
- Anything else is train.
"""

from __future__ import annotations

import hashlib
import json
from functools import lru_cache
from pathlib import Path

SPLITS = ("train", "val", "test")
REAL_SPLIT_FILE = Path(__file__).with_name("real_split.json")
FRACTIONS = (0.70, 0.15)  # train, val; test takes the rest


@lru_cache(maxsize=1)
def real_split() -> dict[str, str]:
    """clip name -> split, from the committed table."""
    table = json.loads(REAL_SPLIT_FILE.read_text())
    return {clip: split for dataset in table.values() for split, clips in dataset.items() for clip in clips}



def make_real_split(clips_by_dataset: dict[str, list[str]]) -> dict[str, dict[str, list[str]]]:
    """Per dataset, rank clips by the hash of their name and cut 70 / 15 / 15 (at least one clip in val
    and test when a dataset has three or more)."""
    out = {}
    for dataset, clips in sorted(clips_by_dataset.items()):
        ranked = sorted(clips, key=lambda c: hashlib.sha256(c.encode()).hexdigest())
        n = len(ranked)
        n_train = int(round(FRACTIONS[0] * n))
        n_val = int(round(FRACTIONS[1] * n))
        if n >= 3:
            n_val = max(1, n_val)
            n_train = min(n_train, n - n_val - 1)
        out[dataset] = {"train": sorted(ranked[:n_train]), "val": sorted(ranked[n_train:n_train + n_val]),
                        "test": sorted(ranked[n_train + n_val:])}
    return out


def split_of(name: str, synthetic_test_seeds=(1,)) -> str:
    real = real_split().get(name)
    if real is not None:
        return real
    if name.startswith("synth_s"):
        seed = name[len("synth_s"):].split("_", 1)[0]
        return "test" if seed.isdigit() and int(seed) in synthetic_test_seeds else "train"
    return "test" if name.startswith("Date03") else "train"


def is_test_sequence(name: str, synthetic_test_seeds=(1,)) -> bool:
    return split_of(name, synthetic_test_seeds) == "test"
