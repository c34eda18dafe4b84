"""The tables of research/results.md from the JSON files of `research/real_data.sh validate|test`.

A method's rows over sampling seeds are averaged; `±` is half the range over seeds.
    .venv/bin/python research/real_results.py out/real/test
"""

from __future__ import annotations

import json
import re
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

METRICS = ("mpjpe_h_mm", "trans_mm", "rot_q1e3", "mpjpe_o_mm", "pene_permille", "contact_dist_mm",
           "contact_precision", "contact_recall")


def load(folder: Path) -> tuple[dict, int]:
    """{row name: {metric: [values over seeds]}}, windows. Rows in name order."""
    rows: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    windows = 0
    for path in sorted(folder.glob("*.json")):
        result = json.loads(path.read_text())
        windows = result["windows"]
        row = re.sub(r"_seed\d+$", "", path.stem)
        for metrics in result["methods"].values():
            k = result["config"]["num_samples"]
            for m in METRICS:  # K > 1: only the best of K (its sample 0 is the K = 1 row's sample)
                if k == 1:
                    rows[row][m].append(metrics[m])
                elif f"{m}_best_of_{k}" in metrics:
                    rows[f"{row} best of {k}"][m].append(metrics[f"{m}_best_of_{k}"])
    return rows, windows


def table(folder: Path) -> str:
    rows, windows = load(folder)
    cv = {m: np.mean(v) for m, v in rows.get("constant_velocity", {}).items()}
    out = [f"{folder} ({windows} windows; vs CV: change against constant velocity, negative is better)", "",
           "| method | seeds | " + " | ".join(METRICS) + " | human vs CV | trans vs CV | rot vs CV |",
           "|---|---|" + "---|" * (len(METRICS) + 3)]
    for row, values in rows.items():
        cells = []
        for m in METRICS:
            v = np.array(values[m], dtype=float)
            spread = (np.nanmax(v) - np.nanmin(v)) / 2 if len(v) > 1 else None
            fmt = ".3f" if m.startswith("contact_p") or m.startswith("contact_r") else ".1f"
            cells.append(f"{np.nanmean(v):{fmt}}" + (f" ± {spread:{fmt}}" if spread is not None else ""))
        rel = [f"{100 * (np.mean(values[m]) / cv[m] - 1):+.0f}%" if cv else "" for m in METRICS[:3]]
        out.append(f"| {row} | {len(values[METRICS[0]])} | " + " | ".join(cells) + " | " + " | ".join(rel) + " |")
    return "\n".join(out)


if __name__ == "__main__":
    for arg in sys.argv[1:]:
        print(table(Path(arg)) + "\n")
