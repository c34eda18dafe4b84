"""Which difficulty normalises the regions best: plain split conformal (difficulty 1), a floor plus
speed x time, or a per-frame linear fit (coopdiff_core.regions since this comparison) of the error on speed x time (fitted on one
half of the calibration windows, calibrated on the other). Calibrated on the cross-group validation windows,
scored on the test windows: coverage and mean radius at 0.9, for the embedded model and constant velocity.

    .venv/bin/python research/region_difficulty.py [--stride 5]
"""

import argparse

import numpy as np

from coopdiff_core.evaluate import region_errors, stride_windows
from coopdiff_core.io.datasets import load_sequences
from coopdiff_core.predictor import Predictor
from coopdiff_core.regions import COVERAGES, conformal_quantiles, fit_scale

FLOOR_M = 0.02  # the floor of the speed-times-time scale tried

B = ["out/real/bags/OMOMO", "out/real/bags/BallPlay-M", "out/real/bags/ParaHome", "out/real/bags/ParaHome-InterAct"]


def fit_linear(e, vt):
    """Per frame (pooled over joints): e ~ a + b vt (`regions.fit_scale`); returns a function of vt."""
    a, b = fit_scale(e, vt)
    shape = (1, -1) + (1,) * (e.ndim - 2)
    return lambda vt_: a.reshape(shape) + b.reshape(shape) * vt_


def report(name, e_cal, vt_cal, e_test, vt_test, kind, rng):
    if kind == "plain":
        d_cal, d_test = np.ones_like(e_cal), np.ones_like(e_test)
    elif kind == "speed":
        d_cal, d_test = FLOOR_M + vt_cal, FLOOR_M + vt_test
    else:  # linear fit on half, calibrate on the other half
        idx = rng.permutation(len(e_cal))
        fit, cal = idx[: len(idx) // 2], idx[len(idx) // 2:]
        g = fit_linear(e_cal[fit], vt_cal[fit])
        e_cal, vt_cal = e_cal[cal], vt_cal[cal]
        d_cal, d_test = g(vt_cal), g(vt_test)
    scores = e_cal / d_cal
    flat = scores.transpose(0, *range(2, scores.ndim), 1).reshape(-1, scores.shape[1]) if scores.ndim == 3 else scores
    q = conformal_quantiles(flat)[COVERAGES.index(0.9)]
    shape = (1, -1) + (1,) * (e_test.ndim - 2)
    r = q.reshape(shape) * d_test
    cov = (e_test <= r).mean(axis=tuple(i for i in range(e_test.ndim) if i != 1))
    return f"{name:18s} {kind:7s} coverage {cov.min():.3f}-{cov.max():.3f} mean {cov.mean():.3f}  radius mean {1000 * r.mean():6.0f} mm, last frame {1000 * r[:, -1].mean():6.0f} mm"


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--stride", type=int, default=5)
    p.add_argument("--choose", action="store_true",
                   help="validation alone: calibrate on half of its sequences, score on the other half, both ways")
    args = p.parse_args()
    model = Predictor.from_checkpoint(None)
    cv = Predictor.baseline("constant_velocity", model.cfg)
    val_seqs = load_sequences(B, "val", progress=False)
    if args.choose:  # two halves of validation's sequences, each scored with the other's calibration
        halves = [[s for i, s in enumerate(val_seqs) if i % 2 == h] for h in (0, 1)]
        pairs = [(stride_windows(halves[a], model.cfg, args.stride), stride_windows(halves[1 - a], model.cfg, args.stride))
                 for a in (0, 1)]
    else:
        pairs = [(stride_windows(val_seqs, model.cfg, args.stride),
                  stride_windows(load_sequences(B, "test", progress=False), model.cfg, args.stride))]
    rng = np.random.default_rng(0)
    for val, test in pairs:
        for name, pred in (("constant_velocity", cv), ("embedded", model)):
            be, oe, bd, od = region_errors(pred, val, model.cfg)
            tbe, toe, tbd, tod = region_errors(pred, test, model.cfg)
            for part, (e, d, te, td) in (("body", (be, bd, tbe, tbd)), ("object", (oe, od, toe, tod))):
                for kind in ("plain", "speed", "linear"):
                    print(report(f"{name} {part}", e, d, te, td, kind, rng))


if __name__ == "__main__":
    main()
