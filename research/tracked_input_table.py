"""The table of research/tracked_input.sh: per split and input, the shipped model's and
constant velocity's body and object errors, the model against its own full-input result and
against constant velocity.

    .venv/bin/python research/tracked_input_table.py [out/tracked]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ORDER = ("full", "positions", "coco17", "blazepose33", "azure_kinect32", "zed34", "zed38", "openpose25",
         "noise1cm_missing10", "noise3cm_missing10")


def main(root: Path) -> None:
    print("| split | input | model body mm | model translation mm | CV body mm | CV translation mm "
          "| body vs full input | translation vs full input | body vs CV |")
    print("|---|---|---|---|---|---|---|---|---|")
    for split in ("val", "test"):
        runs = {p.stem: json.loads(p.read_text())["methods"] for p in (root / split).glob("*.json")}
        if "full" not in runs:
            continue
        model = next(k for k in runs["full"] if k != "constant_velocity")
        full = runs["full"][model]
        for name in (n for n in ORDER if n in runs):
            m, cv = runs[name][model], runs[name]["constant_velocity"]
            print(f"| {split} | {name} | {m['mpjpe_h_mm']:.1f} | {m['trans_mm']:.1f} | {cv['mpjpe_h_mm']:.1f} "
                  f"| {cv['trans_mm']:.1f} | {100 * (m['mpjpe_h_mm'] / full['mpjpe_h_mm'] - 1):+.1f}% "
                  f"| {100 * (m['trans_mm'] / full['trans_mm'] - 1):+.1f}% "
                  f"| {100 * (m['mpjpe_h_mm'] / cv['mpjpe_h_mm'] - 1):+.1f}% |")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "out/tracked"))
