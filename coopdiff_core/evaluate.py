"""Offline evaluation: every method predicts through `Predictor` on the same
non-overlapping test windows with the same seeds, scored by `metrics`."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from tqdm import tqdm

from coopdiff_core.body import FreeBody, global_rotations
from coopdiff_core.contacts import sampled_labels
from coopdiff_core.data.windows import WindowConfig, frame_step, long_enough, make_window, window_starts
from coopdiff_core.geometry import sixd_to_matrix
from coopdiff_core.metrics import aggregate, window_metrics
from coopdiff_core.predictor import History, Predictor
from coopdiff_core.sequence import Sequence


def evaluation_windows(sequences: list[Sequence], cfg: WindowConfig) -> list[tuple[Sequence, int]]:
    """(sequence, first frame) of every non-overlapping window; sequences shorter than one window are an error."""
    if not sequences:
        raise ValueError("no sequences to evaluate")
    return [(seq, int(s)) for seq in sequences for s in window_starts(seq, cfg, test=True)]


def history_of(seq: Sequence, start: int, cfg: WindowConfig) -> History:
    """The first `past` frames of the window at `start`, at the config's frame rate.

    History contacts are left to the Predictor, which computes them from the
    poses exactly as the live node does, so offline and live predictions agree."""
    frames = start + frame_step(seq, cfg.fps) * np.arange(cfg.past)
    return History(seq.joints[frames], seq.local_rotations[frames], seq.object_rotation[frames],
                   seq.object_translation[frames], seq.template, None, seq.stamps[frames])


def ground_truth(seq: Sequence, start: int, cfg: WindowConfig) -> tuple[dict, np.ndarray]:
    """Canonical future of a window (with the window's canonical transform), and its object point sample."""
    w = make_window(seq, start, cfg)
    f = slice(cfg.past, None)
    joints, local = w["joints"][f].astype(np.float64), sixd_to_matrix(w["rot6d"][f].astype(np.float64))
    obj_rot, obj_trans = sixd_to_matrix(w["obj_rot6d"][f].astype(np.float64)), w["obj_trans"][f].astype(np.float64)
    points = w["object_points"].astype(np.float64)
    # labelled from the same object point sample as the predictions, so the true future scores 1
    labels = sampled_labels(FreeBody(), joints, global_rotations(local), obj_rot, obj_trans, points) > 0.5
    gt = {"joints": joints, "local_rotations": local, "object_rotation": obj_rot, "object_translation": obj_trans,
          "contact_labels": labels,
          "canon_rot": w["canon_rot"].astype(np.float64), "canon_origin": w["canon_origin"].astype(np.float64)}
    return gt, points


def score(predictions: list[dict], truths: list[tuple[dict, np.ndarray]]) -> tuple[dict, dict]:
    """Aggregate metrics and per-frame error curves (sample 0) of canonical predictions
    (`Prediction.canonical`) against `ground_truth` of the same windows."""
    per_window = [window_metrics(pred, gt, points) for pred, (gt, points) in zip(predictions, truths)]
    h_curve = [1000 * np.linalg.norm(p["joints"][0] - gt["joints"], axis=-1).mean(-1)
               for p, (gt, _) in zip(predictions, truths)]
    t_curve = [1000 * np.linalg.norm(p["object_translation"][0] - gt["object_translation"], axis=-1)
               for p, (gt, _) in zip(predictions, truths)]
    curves = {"mpjpe_h_mm": np.mean(h_curve, 0).round(2).tolist(), "trans_mm": np.mean(t_curve, 0).round(2).tolist()}
    return aggregate(per_window), curves


def predict_windows(predictor: Predictor, windows: list[tuple[Sequence, int]], cfg: WindowConfig,
                    batch_size: int = 16, progress: bool = False, desc: str = "") -> list[dict]:
    """Canonical predictions (`Prediction.canonical`) of the windows, in batches."""
    canonical = []
    for i in tqdm(range(0, len(windows), batch_size), desc=desc, disable=not progress, leave=False):
        chunk = windows[i:i + batch_size]
        canonical += [p.canonical for p in predictor.predict_batch([history_of(seq, s, cfg) for seq, s in chunk])]
    return canonical


def evaluate(predictors: dict[str, Predictor], sequences: list[Sequence], cfg: WindowConfig, seed: int = 0,
             batch_size: int = 16, progress: bool = True, horizon: int | None = None) -> dict:
    """{"methods": {name: metrics}, "windows": N, "curves": {name: {metric: per-frame list}}}.

    With `horizon` longer than the model's future, every method rolls out
    autoregressively (`Predictor.rollout`) on the non-overlapping windows of
    past + horizon frames; sequences shorter than that are left out."""
    if horizon is not None and horizon != cfg.future:
        return _evaluate_rollouts(predictors, sequences, cfg, seed, horizon, progress)
    windows = evaluation_windows(sequences, cfg)
    truths = [ground_truth(seq, s, cfg) for seq, s in windows]
    results, curves = {}, {}
    for name, predictor in predictors.items():
        if (predictor.cfg.past, predictor.cfg.future) != (cfg.past, cfg.future):
            raise ValueError(f"method '{name}' predicts {predictor.cfg.past}+{predictor.cfg.future} frames, "
                             f"the evaluation uses {cfg.past}+{cfg.future}")
        predictor.set_seed(seed)  # each window is sampled with prediction_seed(seed, its last stamp)
        canonical = predict_windows(predictor, windows, cfg, batch_size, progress, name)
        results[name], curves[name] = score(canonical, truths)
    return {"methods": results, "windows": len(windows), "curves": curves}


def _evaluate_rollouts(predictors, sequences, cfg: WindowConfig, seed: int, horizon: int, progress: bool) -> dict:
    long_cfg = replace(cfg, future=horizon)
    rollable, _ = long_enough(sequences, long_cfg)
    if not rollable:
        raise ValueError(f"no sequence is long enough for a {cfg.past} + {horizon} frame rollout window")
    windows = evaluation_windows(rollable, long_cfg)
    truths = [ground_truth(seq, s, long_cfg) for seq, s in windows]
    results, curves = {}, {}
    for name, predictor in predictors.items():
        predictor.set_seed(seed)
        canonical = [predictor.rollout(history_of(seq, s, cfg), horizon).canonical
                     for seq, s in tqdm(windows, desc=f"{name} rollout", disable=not progress, leave=False)]
        results[name], curves[name] = score(canonical, truths)
    return {"methods": results, "windows": len(windows), "curves": curves, "horizon": horizon}
