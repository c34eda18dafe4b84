"""Offline evaluation: every method predicts through `Predictor` on the same
non-overlapping test windows with the same seeds, scored by `metrics`."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from tqdm import tqdm

from coopdiff_core.data.windows import (WindowConfig, frame_step, long_enough, make_window, window_frames,
                                         window_span, window_starts)
from coopdiff_core.metrics import aggregate, window_metrics
from coopdiff_core.predictor import History, Prediction, Predictor, canonical_of, history_frame
from coopdiff_core.live import GuardedPredictor
from coopdiff_core.quality import (DEFAULT_HOLD_S, DEFAULT_MARGIN, DEFAULT_MIN_SCORED, DEFAULT_WINDOW_S,
                                   PART_ERRORS, SPREAD_QUANTILE, ConstantVelocityParts, Fallback, calibration,
                                   correlation, truth_from_window)
from coopdiff_core.regions import RegionCalibration, coverage_and_radius, motion
from coopdiff_core.sequence import Sequence
from coopdiff_core.support import DEFAULT_MIN_SHARE
from coopdiff_core.tracked_input import TrackedInput


def evaluation_windows(sequences: list[Sequence], cfg: WindowConfig) -> list[tuple[Sequence, int]]:
    """(sequence, first frame) of every non-overlapping window; sequences shorter than one window are an error."""
    if not sequences:
        raise ValueError("no sequences to evaluate")
    return [(seq, int(s)) for seq in sequences for s in window_starts(seq, cfg, test=True)]


def stride_windows(sequences: list[Sequence], cfg: WindowConfig, stride: int) -> list[tuple[Sequence, int]]:
    """(sequence, first frame) of windows starting every `stride` frames (at the config's rate), overlapping;
    sequences shorter than one window are left out."""
    windows = []
    for seq in long_enough(sequences, cfg)[0]:
        step = frame_step(seq, cfg.fps)
        windows += [(seq, int(s)) for s in range(0, len(seq) - window_span(seq, cfg) + 1, stride * step)]
    if not windows:
        raise ValueError("no window to calibrate on")
    return windows


def region_errors(predictor: "Predictor | Guarded", windows: list[tuple[Sequence, int]], cfg: WindowConfig,
                  batch_size: int = 16, progress: bool = False, desc: str = "") -> tuple[np.ndarray, ...]:
    """What the regions are calibrated on and scored by (coopdiff_core.regions), for the published sample 0
    of each window: (body errors (n, Tf, 22), object centre errors (n, Tf), body motion (n, Tf, 22),
    object motion (n, Tf)), metres (`regions.motion`). A `Guarded` predictor publishes what its fallback
    chose over each window's stream (`guarded_predictions`)."""
    predictions = (guarded_predictions(predictor, windows, cfg, batch_size, progress) if isinstance(predictor, Guarded)
                   else predict_windows(predictor, windows, cfg, batch_size, progress, desc))
    body_e, object_e, body_d, object_d = [], [], [], []
    for pred, (seq, start) in zip(predictions, windows):
        gt, _ = ground_truth(seq, start, cfg)
        body_e.append(np.linalg.norm(pred["joints"][0] - gt["joints"], axis=-1))
        object_e.append(np.linalg.norm(pred["object_translation"][0] - gt["object_translation"], axis=-1))
        history = history_of(seq, start, cfg)
        b, o = motion(history.joints, history.object_translation, cfg.future, 1.0 / cfg.fps)
        body_d.append(b)
        object_d.append(o)
    return np.array(body_e), np.array(object_e), np.array(body_d), np.array(object_d)


def region_report(predictor: "Predictor | Guarded", calibration: RegionCalibration,
                  windows: list[tuple[Sequence, int]], cfg: WindowConfig, coverage: float, progress: bool = False,
                  desc: str = "", cv_calibration: RegionCalibration | None = None) -> dict:
    """Empirical coverage and mean radius per future frame of the regions around `predictor`'s published
    predictions at `coverage` (`regions.coverage_and_radius`): `calibration`'s, and for a `Guarded`
    predictor `cv_calibration`'s for each part it published constant velocity's, as the node switches them."""
    body_e, object_e, body_d, object_d = region_errors(predictor, windows, cfg, progress=progress, desc=desc)
    parts = predictor.parts if isinstance(predictor, Guarded) else [ConstantVelocityParts(False, False)] * len(windows)
    if cv_calibration is None and any(p.body or p.object for p in parts):
        raise ValueError("constant velocity was published: its region calibration is needed too")
    pick = lambda on_cv: cv_calibration if on_cv else calibration  # noqa: E731
    body = np.array([pick(p.body).radius("body", b, coverage) for p, b in zip(parts, body_d)])
    obj = np.array([pick(p.object).radius("object", o, coverage) for p, o in zip(parts, object_d)])
    return coverage_and_radius(body_e, object_e, body, obj)


def history_of(seq: Sequence, start: int, cfg: WindowConfig) -> History:
    """The first `past` frames of the window at `start`, at the config's frame rate.

    History contacts are left to the Predictor, which computes them from the
    poses exactly as the live node does, so offline and live predictions agree."""
    frames = window_frames(seq, start, cfg)[: cfg.past]
    return History(seq.joints[frames], seq.local_rotations[frames], seq.object_rotation[frames],
                   seq.object_translation[frames], seq.template, None, seq.stamps[frames])


def ground_truth(seq: Sequence, start: int, cfg: WindowConfig) -> tuple[dict, np.ndarray]:
    """Canonical future of a window (with the window's canonical transform), and its object point sample."""
    return truth_from_window(make_window(seq, start, cfg), cfg)


def score(predictions: list[dict], truths: list[tuple[dict, np.ndarray]]) -> tuple[dict, dict]:
    """Aggregate metrics and per-frame error curves (sample 0) of canonical predictions
    (`Prediction.canonical`) against `ground_truth` of the same windows; with K > 1 also the
    calibration of the samples (`quality.calibration`, quantile in the key)."""
    per_window = [window_metrics(pred, gt, points) for pred, (gt, points) in zip(predictions, truths)]
    h_curve = [1000 * np.linalg.norm(p["joints"][0] - gt["joints"], axis=-1).mean(-1)
               for p, (gt, _) in zip(predictions, truths)]
    t_curve = [1000 * np.linalg.norm(p["object_translation"][0] - gt["object_translation"], axis=-1)
               for p, (gt, _) in zip(predictions, truths)]
    curves = {"mpjpe_h_mm": np.mean(h_curve, 0).round(2).tolist(), "trans_mm": np.mean(t_curve, 0).round(2).tolist()}
    result = aggregate(per_window)
    if len(predictions[0]["joints"]) > 1:
        calib = [calibration(pred, gt) for pred, (gt, _) in zip(predictions, truths)]
        q = round(100 * SPREAD_QUANTILE)
        result[f"joint_coverage_q{q}"] = float(np.mean([c["joint_coverage"] for c in calib]))
        result[f"object_coverage_q{q}"] = float(np.mean([c["object_coverage"] for c in calib]))
        result[f"spread_q{q}_mm"] = float(np.mean([c["spread_mm"] for c in calib]))
        result["spread_error_correlation"] = correlation([c["spread_mm"] for c in calib],
                                                         [w["mpjpe_h_mm"][0] for w in per_window])
    return result, curves


def predict_windows(predictor: Predictor, windows: list[tuple[Sequence, int]], cfg: WindowConfig,
                    batch_size: int = 16, progress: bool = False, desc: str = "",
                    tracked: TrackedInput = TrackedInput()) -> list[dict]:
    """Canonical predictions (`Prediction.canonical`) of the windows, in batches. With `tracked`
    input the predictions are put in the true history's canonical frame (the one ground truth
    is scored in), not in that of the tracked history they were made from."""
    canonical = []
    for i in tqdm(range(0, len(windows), batch_size), desc=desc, disable=not progress, leave=False):
        truths = [history_of(seq, s, cfg) for seq, s in windows[i:i + batch_size]]
        predictions = predictor.predict_batch([tracked.history(h) for h in truths])
        canonical += [in_true_frame(p, h, tracked) for p, h in zip(predictions, truths)]
    return canonical


def in_true_frame(prediction: Prediction, true_history: History, tracked: TrackedInput) -> dict:
    """The prediction's canonical arrays in the true history's canonical frame, the one ground truth
    is scored in: a prediction from a tracked history was made in that history's own frame."""
    return canonical_of(prediction, history_frame(true_history.joints)) if tracked.changes_input \
        else prediction.canonical


def evaluate(predictors: dict[str, Predictor], sequences: list[Sequence], cfg: WindowConfig, seed: int = 0,
             batch_size: int = 16, progress: bool = True, horizon: int | None = None,
             tracked: TrackedInput = TrackedInput()) -> dict:
    """{"methods": {name: metrics}, "windows": N, "curves": {name: {metric: per-frame list}}}.

    With `horizon` longer than the model's future, every method rolls out
    autoregressively (`Predictor.rollout`) on the non-overlapping windows of
    past + horizon frames; sequences shorter than that are left out. `tracked`
    makes every method see the histories as a body tracker would give them."""
    rolled = horizon is not None and horizon != cfg.future
    if tracked.changes_input and rolled:
        raise ValueError("tracked input (positions, a tracker skeleton, noise) applies to plain windows: "
                         "not with a rollout horizon")
    if (tracked.noise_m or tracked.missing) and any(isinstance(p, Guarded) for p in predictors.values()):
        # the guarded method follows one stream: a frame must be the same in every history that holds it
        raise ValueError("the guarded method takes tracked input without noise or missing joints (their draws "
                         "differ between the histories that hold a frame)")
    if rolled:
        return _evaluate_rollouts(predictors, sequences, cfg, seed, horizon, progress)
    windows = evaluation_windows(sequences, cfg)
    truths = [ground_truth(seq, s, cfg) for seq, s in windows]
    results, curves = {}, {}
    for name, predictor in predictors.items():
        if (predictor.cfg.past, predictor.cfg.future) != (cfg.past, cfg.future):
            raise ValueError(f"method '{name}' predicts {predictor.cfg.past}+{predictor.cfg.future} frames, "
                             f"the evaluation uses {cfg.past}+{cfg.future}")
        predictor.configure(seed=seed)  # each window is sampled with prediction_seed(seed, its last stamp)
        if isinstance(predictor, Guarded):
            canonical = guarded_predictions(predictor, windows, cfg, batch_size, progress, tracked)
        else:
            canonical = predict_windows(predictor, windows, cfg, batch_size, progress, name, tracked)
        results[name], curves[name] = score(canonical, truths)
        if isinstance(predictor, Guarded):  # how often, and why, constant velocity was published
            results[name].update(predictor.counts)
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
        predictor.configure(seed=seed)
        canonical = [predictor.rollout(history_of(seq, s, cfg), horizon).canonical
                     for seq, s in tqdm(windows, desc=f"{name} rollout", disable=not progress, leave=False)]
        results[name], curves[name] = score(canonical, truths)
    return {"methods": results, "windows": len(windows), "curves": curves, "horizon": horizon}


class Guarded:
    """`--methods guarded`: the node's `live.GuardedPredictor` (its fallback in `auto`) around a model,
    run over each sequence in stream order with a prediction at every frame, as the node does."""

    def __init__(self, model: Predictor, margin: float = DEFAULT_MARGIN, hold_s: float = DEFAULT_HOLD_S,
                 window_s: float = DEFAULT_WINDOW_S, min_scored: int = DEFAULT_MIN_SCORED,
                 min_support: float = DEFAULT_MIN_SHARE):
        self.model, self.margin, self.hold_s = model, margin, hold_s
        self.window_s, self.min_scored = window_s, min_scored
        self.min_support = min_support
        self.cfg, self.name = model.cfg, f"guarded {model.name}"
        self.counts: dict[str, int] = {}  # of the last guarded_predictions run
        self.parts: list[ConstantVelocityParts] = []  # of the last run, per window: what it published

    @property
    def regions(self) -> dict | None:
        """Its model's region calibrations (`Predictor.regions`): the model's and constant velocity's."""
        return self.model.regions

    def configure(self, **changes) -> None:
        self.model.configure(**changes)


def stream_predictions(seq: Sequence, model: Predictor, cv: Predictor, cfg: WindowConfig, batch_size: int = 16,
                       tracked: TrackedInput = TrackedInput()
                       ) -> list[tuple[int, History, Prediction, Prediction, np.ndarray]]:
    """Every history of `seq` as a live stream gives them (one per frame at the model's rate), as the
    node holds it after `tracked`: (its last frame's index, the history, the model's prediction,
    constant velocity's, the history's (Tp, 22) contact labels)."""
    step = frame_step(seq, cfg.fps)
    stream = np.arange(0, len(seq.stamps), step)
    ends = [int(stream[e]) for e in range(cfg.past - 1, len(stream))]
    histories = [tracked.history(history_of(seq, end - (cfg.past - 1) * step, cfg)) for end in ends]
    model_preds, cv_preds, labels = [], [], []
    for i in range(0, len(histories), batch_size):
        windows = [model.history_window(h) for h in histories[i:i + batch_size]]
        model_preds += model.predict_batch(histories[i:i + batch_size], windows=windows)
        cv_preds += cv.predict_batch(histories[i:i + batch_size], windows=windows)
        labels += [w["contact_labels"] for w in windows]
    return list(zip(ends, histories, model_preds, cv_preds, labels))


def guarded_predictions(guarded: Guarded, windows: list[tuple[Sequence, int]], cfg: WindowConfig,
                        batch_size: int = 16, progress: bool = False,
                        tracked: TrackedInput = TrackedInput()) -> list[dict]:
    """Canonical predictions of `windows`: per window, the model's or constant velocity's,
    as the fallback chose at the window's last history frame. With `tracked` input the node
    predicts from and scores against the tracked stream; the chosen predictions are put in the true
    history's canonical frame, as `predict_windows` does."""
    chosen: dict[tuple[int, int], Prediction] = {}  # (sequence, last history frame) -> the published one
    on_cv: dict[tuple[int, int], ConstantVelocityParts] = {}
    counts = {"stream_histories": 0, "unsupported_histories": 0, "fallback_switches": 0}
    sequences = list({id(seq): seq for seq, _ in windows}.values())
    for seq in tqdm(sequences, desc=guarded.name, disable=not progress, leave=False):
        live = GuardedPredictor(guarded.model, Fallback("auto", guarded.margin, guarded.hold_s, guarded.min_scored,
                                                        guarded.model.support, guarded.min_support), guarded.window_s)
        preds = stream_predictions(seq, guarded.model, live.cv, cfg, batch_size, tracked)
        for end, history, model_pred, cv_pred, labels in preds:
            # the node's order: publish by the state so far, then update it with what this frame completes
            step = live.choose(history, labels, model_pred, cv_pred)
            on_cv[(id(seq), end)], chosen[(id(seq), end)] = step.parts, step.published
            live.assess(step, summarise=False)
        counts["stream_histories"] += len(preds)
        counts["unsupported_histories"] += live.fallback.unsupported_histories
        counts["fallback_switches"] += live.fallback.switches
    ends = [(id(seq), start + (cfg.past - 1) * frame_step(seq, cfg.fps)) for seq, start in windows]
    guarded.counts = {**counts, **{f"windows_{part}_on_cv": int(sum(getattr(on_cv[e], part) for e in ends))
                                   for part in PART_ERRORS}}
    guarded.parts = [on_cv[e] for e in ends]
    return [in_true_frame(chosen[end], history_of(seq, start, cfg), tracked)
            for end, (seq, start) in zip(ends, windows)]
