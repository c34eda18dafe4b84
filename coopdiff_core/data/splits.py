"""Which split a sequence belongs to, by clip: train, val, test or test_indomain.

Real clips listed in `real_split.json` take the split written there. The file
holds its rule and the lists the rule gives (`make_real_split`):
- val and test hold out whole groups: subjects (OMOMO's `subN`), scenes
  (ParaHome's `sN`) and the objects handled only by them, so that no val or
  test person, scene or object is in training. These are the cross-group splits
  every model, prior and fallback setting is chosen on (val) and reported on
  (test).
- test_indomain: clips of people and objects that are in training (new takes of
  them), kept as the in-domain test the project reported before its cross-group
  split.
- A dataset that is not in the table at all (BEHAVE) is the dataset left out:
  BEHAVE's Date03 sequences are its test (InterDiff's split).
- excluded: a clip that repeats the frames of another (BallPlay's
  `023pickle_layup_7` is `034_023pickle_layup_007_019` again; ParaHome's
  `pour_kettlecup` repeats `pour_kettle_2`).
Synthetic sequences generated from a test seed are test; anything else is train.
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path

SPLITS = ("train", "val", "test", "test_indomain")
REAL_SPLIT_FILE = Path(__file__).with_name("real_split.json")


@lru_cache(maxsize=1)
def real_split() -> dict[str, str]:
    """clip name -> split, from the committed table."""
    table = json.loads(REAL_SPLIT_FILE.read_text())["splits"]
    return {clip: split for dataset in table.values() for split, clips in dataset.items() for clip in clips}


def clip_group(dataset: str, clip: str) -> str:
    """The person (OMOMO's subject, ParaHome's scene) a clip of `dataset` belongs to; BallPlay has one person."""
    if dataset == "OMOMO":
        return clip.split("_")[0]
    if dataset == "ParaHome-InterAct":
        return clip.split("_")[0]
    if dataset == "ParaHome":  # SkillMimic's ParaHome names: <index>_<scene>_<task>...
        return clip.split("_")[1]
    return dataset


def make_real_split(clips_by_dataset: dict[str, list[str]], held_out: dict[str, dict[str, list[str]]],
                    indomain: dict[str, list[str]], excluded: dict[str, list[str]]) -> dict[str, dict[str, list[str]]]:
    """The lists of `real_split.json` from its rule.

    Args:
        clips_by_dataset: every clip name per dataset.
        held_out: per dataset, split ("val" or "test") -> the groups (`clip_group`) held out on that side.
        indomain: per dataset, the clips of training groups kept as the in-domain test.
        excluded: per dataset, the clips that belong to no split.
    """
    out = {}
    for dataset, clips in sorted(clips_by_dataset.items()):
        sides = {"train": [], "val": [], "test": [], "test_indomain": [], "excluded": []}
        side_of_group = {g: side for side, groups in held_out.get(dataset, {}).items() for g in groups}
        for clip in sorted(clips):
            if clip in excluded.get(dataset, []):
                sides["excluded"].append(clip)
            elif clip_group(dataset, clip) in side_of_group:
                sides[side_of_group[clip_group(dataset, clip)]].append(clip)
            elif clip in indomain.get(dataset, []):
                sides["test_indomain"].append(clip)
            else:
                sides["train"].append(clip)
        out[dataset] = {side: names for side, names in sides.items() if names}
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
