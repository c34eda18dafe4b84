"""Markdown tables (mean +- spread over seeds) from out/results/<split>_..._seed<S>.json
(every method inside each file counts, under the split named by the file's prefix).

    .venv/bin/python research/results_table.py [FOLDER] [FOLDER=LABEL ...]

Rows of a FOLDER=LABEL are named "METHOD (LABEL)"; its non-learned baselines
are left out (they are the same in every folder)."""

import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from coopdiff_core.predictor import BASELINES

COLUMNS = ("mpjpe_h_mm", "mpjpe_o_mm", "trans_mm", "rot_q1e3", "rot_deg", "pene_permille", "contact_dist_mm",
           "contact_precision", "contact_recall")
ORDER = ("zero_velocity", "constant_velocity", "baseline", "dcp", "cont", "ccc_uniform", "ccc", "coopdiff_uniform",
         "coopdiff", "coopdiff (training seed 1)", "coopdiff+correction", "human_aligned", "object_aligned")


def main(*folders):
    runs = defaultdict(list)
    windows = {}
    for spec in folders or ("out/results",):
        folder, _, label = spec.partition("=")
        for path in sorted(Path(folder).glob("*_seed*.json")):
            split = path.stem.split("_", 1)[0]
            result = json.loads(path.read_text())
            for method, metrics in result["methods"].items():
                if label and method in BASELINES:
                    continue
                runs[(split, f"{method} ({label})" if label else method)].append(metrics)
            windows[split] = result["windows"]
    for split in sorted({s for s, _ in runs}):
        print(f"\n**{split}** ({windows[split]} windows; mean over sampling seeds, +- half the range)\n")
        print("| method | seeds | " + " | ".join(COLUMNS) + " |")
        print("|---|---|" + "---|" * len(COLUMNS))
        methods = sorted({m for s, m in runs if s == split}, key=lambda m: (ORDER.index(m) if m in ORDER else 99, m))
        for m in methods:
            rows = runs[(split, m)]
            cells = []
            for c in COLUMNS:
                v = np.array([r[c] for r in rows], dtype=float)
                v = v[np.isfinite(v)]
                if not len(v):
                    cells.append("-")
                    continue
                fmt = "{:.3f}" if abs(v.mean()) < 1.5 else "{:.1f}"
                spread = (v.max() - v.min()) / 2
                cells.append(fmt.format(v.mean()) + (f" +- {fmt.format(spread)}" if len(v) > 1 else ""))
            print(f"| {m} | {len(rows)} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(*sys.argv[1:])
