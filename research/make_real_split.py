"""Write coopdiff_core/data/real_split.json again by its rule (splits.make_real_split), from the clips in
../shared/realdata, keeping the table's rule text, held-out groups, in-domain test and excluded clips.

    .venv/bin/python research/make_real_split.py
"""

from __future__ import annotations

import json
from pathlib import Path

from coopdiff_core.data.splits import REAL_SPLIT_FILE, make_real_split
from coopdiff_core.files import write_text_atomic

REALDATA = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"
CLIPS = {"OMOMO": "interact/OMOMO/*.pt", "ParaHome-InterAct": "interact/ParaHome/*.pt",
         "BallPlay-M": "skillmimic/BallPlay-M/*/*.pt"}


def main() -> None:
    table = json.loads(REAL_SPLIT_FILE.read_text())
    splits = table["splits"]
    clips = {d: [c for s in v.values() for c in s] for d, v in splits.items()}  # ParaHome: the clips with meshes
    clips.update({d: [p.stem for p in REALDATA.glob(pattern)] for d, pattern in CLIPS.items()})
    table["splits"] = make_real_split(clips, table["held_out"],
                                      {d: v.get("test_indomain", []) for d, v in splits.items()},
                                      {d: v.get("excluded", []) for d, v in splits.items()})
    write_text_atomic(REAL_SPLIT_FILE, json.dumps(table, indent=1) + "\n")
    for dataset, sides in table["splits"].items():
        print(dataset, {side: len(names) for side, names in sides.items()})


if __name__ == "__main__":
    main()
