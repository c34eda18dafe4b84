"""How well the fitted body follows real captures: bone directions and contacts, per dataset.

For every bag of each folder: the angle between each measured bone and the same bone posed by the
fitted rotations on the free skeleton (single-child bones, and the bones of the joints with several
children: pelvis -> hips/spine1, spine3 -> neck/collars), and how often the free body's contacts
(capsules posed on the measured joints) agree with the clip's own contact flag where it has one.

    .venv/bin/python research/body_fit.py out/real/bags/OMOMO out/real/bags/BallPlay-M out/real/bags/ParaHome \
        --flags ../shared/realdata/interact/OMOMO
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from coopdiff_core.body import NUM_JOINTS, PARENTS
from coopdiff_core.data.interact import contact_flag
from coopdiff_core.skeleton_fit import CHILDREN, bone_direction_error_deg
from coopdiff_core.io.datasets import load_sequences

MULTI = [c - 1 for c in range(1, NUM_JOINTS) if len(CHILDREN[PARENTS[c]]) > 1]  # bone columns from such joints


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bags", nargs="+")
    p.add_argument("--flags", help="InterAct clip folder: compare contacts with the clips' own flag (column 330)")
    args = p.parse_args()
    print("| dataset | clips | frames | single-child bones: max error (deg) | pelvis/spine3 bones: median (deg) | "
          "their change over a clip: median std (deg) | frames with contact |")
    print("|---|---|---|---|---|---|---|")
    for folder in args.bags:
        seqs = load_sequences([folder], progress=False)
        errs = [bone_direction_error_deg(s.joints, s.local_rotations) for s in seqs]
        single = [c for c in range(NUM_JOINTS - 1) if c not in MULTI]
        stds = [np.median(e[:, MULTI].std(0)) for e in errs]
        allerr = np.concatenate(errs)
        contact = np.mean(np.concatenate([(s.contact_regions >= 0).any(1) for s in seqs]))
        print(f"| {folder.rstrip('/').split('/')[-1]} | {len(seqs)} | {len(allerr)} | {allerr[:, single].max():.4f} | "
              f"{np.median(allerr[:, MULTI]):.1f} | {np.median(stds):.2f} | {contact:.0%} |")
        clips = [Path(args.flags) / f"{s.name}.pt" for s in seqs] if args.flags else []
        if clips and all(c.is_file() for c in clips):
            agree = [np.mean(contact_flag(c) == (s.contact_regions >= 0).any(1)) for c, s in zip(clips, seqs)]
            print(f"\n{folder}: frames where the free body's contact agrees with the clip's own flag: median "
                  f"{np.median(agree):.0%}, lowest {min(agree):.0%} ({len(agree)} clips)\n")


if __name__ == "__main__":
    main()
