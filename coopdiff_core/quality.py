"""Self-assessment: score predictions once their future has been seen, and fall back to
constant velocity while the model is worse for long.

The node (live) and `coopdiff-evaluate --methods guarded` (offline, windows in
stream order) use these same classes, so the offline fallback is exactly the
node's. A prediction is scored with `metrics.window_metrics` in the canonical
frame of its history, against a truth made by the same code as the offline
evaluation's (`truth_from_window`), so live and offline scores agree.

Calibration of K samples: per future frame and joint, the samples' spread
radius is the `SPREAD_QUANTILE` quantile of the samples' distances from their
mean; a true joint (object centroid) is covered when it lies within that
radius (plus 1 mm) of the mean. The correlation between the mean radius and sample 0's
error, over predictions, says whether a wide spread warns of a large error.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from coopdiff_core.body import FreeBody, global_rotations
from coopdiff_core.contacts import sampled_labels
from coopdiff_core.data.windows import WindowConfig, object_point_sample, window_arrays
from coopdiff_core.geometry import sixd_to_matrix
from coopdiff_core.history import Frame
from coopdiff_core.metrics import window_metrics
from coopdiff_core.predictor import History, Prediction, Predictor
from coopdiff_core.support import DEFAULT_MIN_SHARE, ContactSupport

SCORED = ("mpjpe_h_mm", "trans_mm", "rot_q1e3", "contact_dist_mm")
PREDICTED = ("joints", "global_rotations", "object_rotation", "object_translation", "contact_labels")  # metrics' input
SPREAD_QUANTILE = 0.9
# a true point this close outside the spread still counts as covered: below any capture's precision,
# and it keeps float32 messages (the live path) and float64 arrays (offline) from disagreeing
COVERAGE_TOLERANCE_M = 0.001
FALLBACK_MODES = ("off", "auto", "always")
# The fallback's defaults (node and `guarded`), chosen on the validation split with the shipped model and
# with a model no better than constant velocity (research/results.md "Trust", research/fallback_sweep.py).
# A switch waits for 30 scores (1 s of predictions at 30 Hz) and a 1 s hold: the first scores of a stream
# are too few to tell the two apart.
DEFAULT_MARGIN, DEFAULT_HOLD_S, DEFAULT_WINDOW_S, DEFAULT_MIN_SCORED = 0.1, 1.0, 10.0, 30


def truth_from_window(w: dict, cfg: WindowConfig) -> tuple[dict, np.ndarray]:
    """The canonical future of a window (`window_arrays` of past + future frames) and its object points."""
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


def calibration(pred: dict, gt: dict, quantile: float = SPREAD_QUANTILE) -> dict[str, float]:
    """Coverage of the truth by the K samples' spread (module docstring), for one prediction."""
    def covered(samples, truth):  # samples (K, T, ..., 3), truth (T, ..., 3)
        center = samples.mean(0)
        radius = np.quantile(np.linalg.norm(samples - center, axis=-1), quantile, axis=0)
        return np.linalg.norm(truth - center, axis=-1) <= radius + COVERAGE_TOLERANCE_M, radius

    joints_in, radius = covered(pred["joints"], gt["joints"])
    object_in, _ = covered(pred["object_translation"], gt["object_translation"])
    return {"joint_coverage": float(joints_in.mean()), "object_coverage": float(object_in.mean()),
            "spread_mm": float(1000 * radius.mean())}


def correlation(x, y) -> float:
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 3 or x.std() == 0 or y.std() == 0:
        return float("nan")
    return float(np.corrcoef(x, y)[0, 1])


@dataclass
class Score:
    stamp: float                  # the scored prediction's (its history's last frame)
    model: dict[str, float]       # SCORED, sample 0
    model_best: dict[str, float]  # SCORED, best of K (contact_dist_mm: NaN, not computed live)
    cv: dict[str, float]          # SCORED, constant velocity
    calibration: dict[str, float] | None  # K > 1 only


class QualityMonitor:
    """Pending predictions wait for their future frames; `observe` scores those it completes."""

    def __init__(self, cfg: WindowConfig, window_s: float = DEFAULT_WINDOW_S, body=None):
        self.cfg, self.window_s = cfg, window_s
        self.period = 1.0 / cfg.fps
        self.body = body or FreeBody()
        self.frames: deque[Frame] = deque(maxlen=cfg.past + cfg.future + 5)
        self.pending: dict[float, tuple[History, Prediction, Prediction]] = {}
        self.scores: deque[Score] = deque()
        self.unscored = 0  # predictions whose future was not seen whole (a gap or a restart)
        self._points: dict[tuple, np.ndarray] = {}

    def reset(self) -> None:
        """The stream restarted: pending futures will never be seen."""
        self.unscored += len(self.pending)
        self.pending.clear()
        self.frames.clear()

    def submit(self, history: History, model: Prediction, cv: Prediction) -> None:
        self.pending[float(history.stamps[-1])] = (history, model, cv)

    def observe(self, frame: Frame) -> list[Score]:
        """A newly observed frame (stamps increasing); the scores of the predictions it completes."""
        if self.frames and frame.stamp <= self.frames[-1].stamp:
            return []
        self.frames.append(frame)
        done = []
        for stamp in sorted(self.pending):
            last_target = stamp + self.cfg.future * self.period
            if frame.stamp < last_target - self.period / 4:
                break
            history, model, cv = self.pending.pop(stamp)
            future = self._future(stamp)
            if future is None:
                self.unscored += 1
                continue
            done.append(self._score(history, future, model, cv))
        self.scores.extend(done)
        trim(self.scores, self.window_s)
        return done

    def observe_history(self, history: History) -> list[Score]:
        """Every frame of a history not seen yet (the node sees the stream through its histories)."""
        done = []
        for i, stamp in enumerate(history.stamps):
            done += self.observe(Frame(float(stamp), history.joints[i], history.local_rotations[i],
                                       history.object_rotation[i], history.object_translation[i]))
        return done

    def _future(self, stamp: float) -> list[Frame] | None:
        """The observed frames at the prediction's future times (within a quarter period), or None."""
        indices = future_indices(np.array([f.stamp for f in self.frames]), stamp, self.cfg.future, self.period)
        return None if indices is None else [self.frames[i] for i in indices]

    def _score(self, history: History, future: list[Frame], model: Prediction, cv: Prediction) -> Score:
        template = history.template
        key = (template.name, template.digest)
        if key not in self._points:
            self._points[key] = object_point_sample(template, self.cfg.object_points)
        stack = lambda name: np.concatenate([getattr(history, name), [getattr(f, name) for f in future]])  # noqa: E731
        length = len(history.joints) + len(future)
        w = window_arrays(stack("joints"), stack("local_rotations"), stack("object_rotation"),
                          stack("object_translation"), np.full((length, 1), -1), template.vertices,
                          self._points[key], self.cfg)
        gt, points = truth_from_window(w, self.cfg)
        # the body-surface metrics (contact distance) for sample 0 only: over K samples they cost too much
        # live. The model's sample 0 and constant velocity are scored as two samples of one call.
        pair = {k: np.concatenate([model.canonical[k][:1], cv.canonical[k][:1]]) for k in PREDICTED}
        both = window_metrics(pair, gt, points, self.body)
        first = {k: float(both[k][0]) for k in SCORED}
        best_of_k, calib = first, None  # with one sample, best of K is sample 0
        if len(model.joints) > 1:
            best = window_metrics(model.canonical, gt, points, self.body, surface=False)
            best_of_k = {k: float(best[k].min()) if k in best else float("nan") for k in SCORED}
            calib = calibration(model.canonical, gt)
        return Score(float(history.stamps[-1]), first, best_of_k, {k: float(both[k][1]) for k in SCORED}, calib)

    def summary(self) -> dict:
        """Running means over the window: model (sample 0 and best of K) and constant velocity."""
        out = {"scored": len(self.scores), "unscored": self.unscored,
               "stamp": self.scores[-1].stamp if self.scores else float("nan")}
        for side in ("model", "model_best", "cv"):
            for k in SCORED:
                values = np.array([getattr(s, side)[k] for s in self.scores], float)
                out[f"{side}_{k}"] = float(np.nanmean(values)) if np.isfinite(values).any() else float("nan")
        calibrated = [s for s in self.scores if s.calibration is not None]
        for k in ("joint_coverage", "object_coverage", "spread_mm"):
            out[k] = float(np.mean([s.calibration[k] for s in calibrated])) if calibrated else float("nan")
        out["spread_error_correlation"] = correlation([s.calibration["spread_mm"] for s in calibrated],
                                                      [s.model["mpjpe_h_mm"] for s in calibrated])
        return out


# The parts of a prediction the fallback switches on their own, each with the error that judges it: a
# model can be better than constant velocity on the body and worse on the object (a person unlike the
# training data may be, handling an object it is not): one switch for both would give up one of them.
PART_ERRORS = {"body": "mpjpe_h_mm", "object": "trans_mm"}
# The parts a stream starts on constant velocity in `auto`, until the model has shown it is better. The
# object: on people and objects that training did not have, the model's object is no better than a straight
# line (docs/model_card.md), and before any prediction has been scored nothing tells which case a stream
# is; the body: the model's is better than constant velocity's on new people too, so it starts on the model.
STARTS_ON_CV = {"body": False, "object": True}


@dataclass(frozen=True)
class ConstantVelocityParts:
    """Which parts of a published prediction constant velocity gives; the model gives the rest."""

    body: bool = False
    object: bool = False

    @property
    def any(self) -> bool:
        return self.body or self.object


def future_indices(stamps: np.ndarray, first: float, future: int, period: float) -> list[int] | None:
    """Indices into `stamps` of the observed frames at a prediction's future times, first + k period for
    k = 1..future, each within a quarter period; None when one of them was not observed."""
    out = []
    for k in range(1, future + 1):
        i = int(np.argmin(np.abs(stamps - (first + k * period))))
        if abs(stamps[i] - (first + k * period)) > period / 4:
            return None
        out.append(i)
    return out


def trim(scores: deque, window_s: float) -> None:
    """Drop the scores more than `window_s` older than the newest (by their predictions' stamps)."""
    while scores and scores[0].stamp < scores[-1].stamp - window_s:
        scores.popleft()


def combined(parts: ConstantVelocityParts, model: Prediction, cv: Prediction, predictor: Predictor,
             template) -> Prediction:
    """What is published: the model's prediction, constant velocity's, or the body of one with the object of the
    other (contacts made again for the pair, `Predictor.combine`)."""
    if parts.body == parts.object:
        return cv if parts.body else model
    return predictor.combine(cv, model, template) if parts.body else predictor.combine(model, cv, template)


class _PartSwitch:
    """One part's switch (`Fallback`): whether constant velocity gives it, and since when the condition to
    change has held."""

    def __init__(self, error: str, active: bool = False):
        self.error, self.active, self.switches = error, active, 0
        self.started_on_cv = active  # while it has not switched: on constant velocity unproven, not for its scores
        self.since: float | None = None    # when the condition for switching began to hold
        self.decided = float("-inf")       # the last switch's stamp: only predictions made after it count

    def update(self, stamp: float, scores, margin: float, hold_s: float, min_scored: int) -> None:
        evidence = [(s.model[self.error], s.cv[self.error]) for s in scores if s.stamp > self.decided]
        model, cv = np.mean(evidence, axis=0) if len(evidence) >= min_scored else (np.nan, np.nan)
        if not cv > 0:  # too few scores to judge (or nothing to compare with)
            self.since = None
            return
        ratio = model / cv
        wants_switch = ratio <= 1.0 if self.active else ratio > 1 + margin
        if not wants_switch:
            self.since = None
        elif self.since is None:
            self.since = stamp
        if wants_switch and stamp - self.since >= hold_s:
            self.active, self.since, self.decided = not self.active, None, stamp
            self.switches += 1


class Fallback:
    """Constant velocity instead of the model, per part, while the model is worse.

    auto: the body and the object (`PART_ERRORS`) switch on their own, from `starts_on_cv` at the start
    (`STARTS_ON_CV`: the object on constant velocity, the body on the model). A part switches to constant
    velocity once the model's running error on it (mpjpe_h_mm, trans_mm) has exceeded constant
    velocity's by more than `margin` (a fraction) for `hold_s` of stream time, with at least `min_scored`
    scored predictions; it switches back once the model has been no worse for `hold_s` (the gap between
    the two thresholds is the hysteresis). After a switch only the predictions made since count: the
    scores that caused it are not evidence again. Besides, a history touching contact regions that the
    model's training did not (`coopdiff_core.support`) gets constant velocity's object at once
    (`choose`): what the model has not seen is the object there, not the person.
    always: constant velocity throughout; off: the model."""

    def __init__(self, mode: str = "off", margin: float = DEFAULT_MARGIN, hold_s: float = DEFAULT_HOLD_S,
                 min_scored: int = DEFAULT_MIN_SCORED, support: ContactSupport | None = None,
                 min_support: float = DEFAULT_MIN_SHARE, starts_on_cv: dict[str, bool] = STARTS_ON_CV):
        self.support = support
        self.parts = {part: _PartSwitch(error, mode == "auto" and starts_on_cv[part])
                      for part, error in PART_ERRORS.items()}
        self.unsupported_histories = 0
        self.set(mode, margin, hold_s, min_scored, min_support)

    def set(self, mode: str, margin: float, hold_s: float, min_scored: int,
            min_support: float = DEFAULT_MIN_SHARE) -> None:
        if mode not in FALLBACK_MODES:
            raise ValueError(f"fallback must be one of {', '.join(FALLBACK_MODES)}, got '{mode}'")
        if margin < 0 or hold_s < 0:
            raise ValueError(f"fallback margin and hold must be >= 0, got {margin} and {hold_s}")
        if min_scored < 1:
            raise ValueError(f"fallback min_scored must be at least 1, got {min_scored}")
        if not 0 <= min_support <= 1:
            raise ValueError(f"fallback min_support must be a share in [0, 1], got {min_support}")
        self.mode, self.margin, self.hold_s, self.min_scored = mode, margin, hold_s, min_scored
        self.min_support = min_support
        if mode != "auto":
            for switch in self.parts.values():
                switch.active, switch.since, switch.decided = mode == "always", None, float("-inf")

    @property
    def active(self) -> ConstantVelocityParts:
        """The parts on constant velocity by the running scores (the contact check aside)."""
        return ConstantVelocityParts(**{part: switch.active for part, switch in self.parts.items()})

    @property
    def switches(self) -> int:
        return sum(switch.switches for switch in self.parts.values())

    @property
    def unproven(self) -> list[str]:
        """The parts on constant velocity since the stream started (`STARTS_ON_CV`), the model not yet shown
        better on them, rather than for the model's scores."""
        return [part for part, switch in self.parts.items() if switch.active and switch.started_on_cv
                and switch.switches == 0]

    def choose(self, contact_labels: np.ndarray) -> tuple[ConstantVelocityParts, list[int]]:
        """For a history about to be predicted, with its (Tp, 22) contact labels: (the parts constant
        velocity gives, the regions it touches that the model did not learn, `support`). auto gives
        constant velocity's object for such a history whatever the running scores; off and always
        ignore them."""
        regions = ([] if self.mode != "auto" or self.support is None else
                   self.support.unsupported(contact_labels, self.min_support))
        self.unsupported_histories += bool(regions)
        active = self.active
        return ConstantVelocityParts(body=active.body, object=active.object or bool(regions)), regions

    def update(self, stamp: float, scores) -> ConstantVelocityParts:
        """The state after `scores` (the quality window's `Score`s, oldest first) up to `stamp`."""
        if self.mode == "auto":
            for switch in self.parts.values():
                switch.update(stamp, scores, self.margin, self.hold_s, self.min_scored)
        return self.active
