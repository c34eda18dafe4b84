"""The guarded predictor: the model with constant velocity beside it, the quality monitor and the fallback,
in one order, for the node and for offline evaluation alike."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from coopdiff_core.predictor import History, Prediction, Predictor
from coopdiff_core.quality import PART_ERRORS, ConstantVelocityParts, Fallback, QualityMonitor, combined


@dataclass
class Step:
    """One history's predictions: what was published, and what it was made of."""

    history: History
    published: Prediction
    model: Prediction
    cv: Prediction | None            # None when skipped: the worker was behind and the model's was published
    parts: ConstantVelocityParts     # the parts constant velocity gave
    unsupported: list[int]           # contact regions of the history the model did not learn
    regions: tuple | None = None     # (coverage, joint radius (Tf, 22), object radius (Tf,)) of `published`


class GuardedPredictor:
    """The model with constant velocity beside it, the quality monitor and the fallback, in one order.

    For each history: the fallback chooses by what it has scored so far, the model and constant
    velocity predict, the choice is published (`predict`); then the frames the history brings score
    the earlier predictions they complete, and the fallback updates for the next one (`assess`).

    Args:
        predictor: the model (or a baseline).
        fallback: the switch between the model and constant velocity (`quality.Fallback`).
        window_s: stream seconds of scored predictions the running means cover.
        horizon: future frames per prediction; None or the model's own: one prediction, longer: a rollout.
    """

    def __init__(self, predictor: Predictor, fallback: Fallback, window_s: float, horizon: int | None = None):
        self.predictor, self.fallback = predictor, fallback
        # deterministic, so one sample: it is scored beside the model and published under fallback
        self.cv = Predictor.baseline("constant_velocity", predictor.cfg)
        self.monitor = QualityMonitor(predictor.cfg, window_s)
        self.horizon = horizon or predictor.cfg.future
        self.unsupported: list[int] = []  # of the last history
        # what gave the last published body and object
        self.method = self.object_method = "constant_velocity" if fallback.mode == "always" else predictor.name
        self.quality: dict | None = None  # the monitor's summary after the last `assess` that made one
        self.scoring_skipped = 0
        self._seen_resets = 0

    @property
    def rolls_out(self) -> bool:
        return self.horizon != self.predictor.cfg.future

    def predict(self, history: History, behind: Callable[[], bool] = lambda: False) -> Step:
        """Predict `history` and choose what to publish. When `behind()` (a newer history waits) after the
        model's prediction, constant velocity's is made only if it is published, and nothing is scored."""
        window = self.predictor.history_window(history)  # one canonical window for all three
        parts, unsupported = self.fallback.choose(window["contact_labels"])
        model = self._predict(self.predictor, history, window)
        cv = self._predict(self.cv, history, window) if parts.any or not behind() else None
        return self._published(history, parts, unsupported, model, cv)

    def choose(self, history: History, contact_labels: np.ndarray, model: Prediction, cv: Prediction) -> Step:
        """`predict` for predictions already made (batched: offline evaluation)."""
        parts, unsupported = self.fallback.choose(contact_labels)
        return self._published(history, parts, unsupported, model, cv)

    def _published(self, history, parts, unsupported, model, cv) -> Step:
        self.method, self.object_method = ("constant_velocity" if on_cv else self.predictor.name
                                           for on_cv in (parts.body, parts.object))
        self.unsupported = unsupported
        return Step(history, combined(parts, model, cv, self.predictor, history.template), model, cv, parts,
                    unsupported)

    def _predict(self, predictor: Predictor, history: History, window: dict) -> Prediction:
        return predictor.rollout(history, self.horizon) if self.rolls_out else predictor.predict(history, window)

    def assess(self, step: Step, resets: int = 0, summarise: bool = True) -> list[str]:
        """Score the predictions this history's frames complete, update the fallback for the next
        prediction and keep this one (the model's own horizon only; not without constant velocity's)
        until its future is seen. `resets`: the history's restart count (a restart drops pending futures).
        Returns a line for each part the fallback switched; with `summarise`, `quality` is brought up to date."""
        if resets != self._seen_resets:
            self._seen_resets = resets
            self.monitor.reset()
        was = self.fallback.active
        self.monitor.observe_history(step.history)
        if not self.rolls_out:
            if step.cv is None:
                self.scoring_skipped += 1
            else:
                self.monitor.submit(step.history, step.model, step.cv)
        now = self.fallback.update(float(step.history.stamps[-1]), self.monitor.scores)
        switched = [part for part in PART_ERRORS if getattr(now, part) != getattr(was, part)]
        if summarise or switched:
            self.quality = self.monitor.summary()
        return [self._switch_line(part, getattr(now, part)) for part in switched]

    def _switch_line(self, part: str, on: bool) -> str:
        error, q = PART_ERRORS[part], self.quality
        return (f"fallback {'on' if on else 'off'} for the {part}: publishing "
                f"{'constant velocity' if on else 'the model'}'s {part} ({error} over the window: the model "
                f"{q[f'model_{error}']:.0f} against {q[f'cv_{error}']:.0f} for constant velocity; the switch judged "
                f"the predictions since the part's last switch)")

    def problem(self) -> tuple[bool, str] | None:
        """(whether it is a warning, what) when constant velocity gives a part, or None."""
        active, unproven = self.fallback.active, self.fallback.unproven
        auto = self.fallback.mode == "auto"
        worse = " and ".join(p for p in PART_ERRORS if auto and getattr(active, p) and p not in unproven)
        if worse:
            return True, (f"the model scores worse than constant velocity on the {worse}: "
                          f"publishing constant velocity's {worse}")
        if self.unsupported:
            return True, ("contact outside the model's training (" + self.fallback.support.describe(
                self.unsupported) + "): publishing constant velocity's object")
        if auto and unproven:
            return False, (f"publishing constant velocity's {' and '.join(unproven)} until the model "
                           f"has been scored better on it")
        return None
