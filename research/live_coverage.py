"""The live regions' coverage over replayed held-out streams: each sequence's frames fed to the node's own
pipeline (coopdiff_core.live.LivePipeline, default settings: the embedded model, fallback auto, coverage 0.9)
one at a time, each history predicted before the next frame; reported over every region whose future the
stream showed, with the online adaptation on (as the node runs) and off.

    .venv/bin/python research/live_coverage.py out/real/behave --split all
    .venv/bin/python research/live_coverage.py out/real/bags/OMOMO out/real/bags/ParaHome-InterAct --split test
"""

import argparse
import time

from coopdiff_core.io.datasets import load_sequences
from coopdiff_core.live import LivePipeline
from coopdiff_core.live.region_monitor import ADAPTATION_RATE


def replay(seqs, rate: float) -> dict:
    body, obj, scored = [], [], 0
    for seq in seqs:
        published = []
        live = LivePipeline({"quality_window": 1e6}, lambda step, f, o: published.append(step))
        live.region_monitor.rate = rate
        live.gate.buffer.set_template(seq.template)
        try:
            step = max(1, int(round(seq.fps / live.predictor.cfg.fps)))
            for i in range(0, len(seq.stamps), step):
                live.gate.arrived("HumanPose")
                live.gate.human(float(seq.stamps[i]), "world", {"positions": seq.joints[i], "confidence": None,
                                                                  "local_rotations": seq.local_rotations[i]})
                live.gate.arrived("PoseStamped")
                if live.gate.object(float(seq.stamps[i]), "world", seq.object_rotation[i], seq.object_translation[i]):
                    n = len(published)
                    live.submit()
                    deadline = time.monotonic() + 10
                    while len(published) == n and time.monotonic() < deadline:
                        time.sleep(0.001)
        finally:
            live.close()
        c = live.region_monitor.coverage()
        if c["regions_scored"]:
            body.append(c["region_coverage_body"] * c["regions_scored"])
            obj.append(c["region_coverage_object"] * c["regions_scored"])
            scored += c["regions_scored"]
    return {"regions": scored, "body": sum(body) / scored, "object": sum(obj) / scored}


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bags", nargs="+")
    p.add_argument("--split", default="test")
    args = p.parse_args()
    seqs = load_sequences(args.bags, None if args.split == "all" else args.split, progress=False)
    for label, rate in (("adapted (the node's default)", ADAPTATION_RATE), ("fixed at 0.9", 0.0)):
        r = replay(seqs, rate)
        print(f"{label}: {r['regions']} regions scored; coverage over the stream: body {r['body']:.3f}, "
              f"object {r['object']:.3f}")


if __name__ == "__main__":
    main()
