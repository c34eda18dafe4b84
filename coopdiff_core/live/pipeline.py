"""The live pipeline assembled from its settings: the input gate, the guarded predictor and the worker
thread that predicts. The anticipator node converts messages into its calls and publishes what it gives;
every decision is made here, and tested without DDS (tests/test_live.py)."""

from __future__ import annotations

import threading
import time
from collections import deque
from typing import Callable

import numpy as np
import torch

from coopdiff_core.live.gate import STALE_INPUT_S, GateLimits, InputGate, Log
from coopdiff_core.live.guarded import GuardedPredictor, Step
from coopdiff_core.live.region_monitor import Region, RegionMonitor
from coopdiff_core.live.settings import DEFAULTS, FALLBACK_SETTINGS, fallback_mode, sampling_changes, sampling_config
from coopdiff_core.objects import load_template
from coopdiff_core.predictor import BASELINES, Predictor
from coopdiff_core.quality import SCORED, SPREAD_QUANTILE, Fallback
from coopdiff_core.regions import RegionCalibration, motion
from coopdiff_core.skeletons import Skeleton

Publish = Callable[[Step, str, str], None]  # (the step, its frame id, its object's name), on the worker thread


def make_predictor(settings: dict) -> Predictor:
    """The model (or baseline) the settings name, sampling as they say."""
    if settings["threads"]:
        torch.set_num_threads(settings["threads"])
    if settings["checkpoint"] in BASELINES:
        return Predictor.baseline(settings["checkpoint"], num_samples=settings["num_samples"])
    return Predictor.from_checkpoint(settings["checkpoint"] or None, sampling_config(settings))


class LivePipeline:
    """Poses in (through `gate`), guarded predictions out (through `publish`), on one worker thread.

    The worker holds ONE pending history: when prediction is slower than the input, the newest history
    replaces the waiting one (counted as dropped), so nothing queues without bound and `submit` returns at
    once. After publishing, the worker scores each earlier prediction whose future the history completes
    and lets the fallback switch, unless a newer history waits: then that one is predicted first.

    Args:
        settings: the settings by name (coopdiff_core.live.settings.PARAMETERS); missing ones take their
            defaults. A bad value raises ValueError (or CheckpointError, OSError for files).
        publish: called on the worker thread with each step, its frame id and its object's name.
        clock: the receiver's clock, as InputGate's.
        log: where lines go, (level, text); repeated causes are throttled.
    """

    def __init__(self, settings: dict, publish: Publish, clock: Callable[[], float | None] = lambda: None,
                 log: Log = lambda level, text: None):
        s = self.settings = {**DEFAULTS, **settings}
        s["fallback"] = fallback_mode(s["fallback"])
        sampling_config(s)  # a bad sampling value ends here, with its reason
        self.predictor = make_predictor(s)
        fallback = Fallback(s["fallback"], s["fallback_margin"], s["fallback_hold"], s["fallback_min_scored"],
                            self.predictor.support, s["fallback_min_support"])
        self.guarded = GuardedPredictor(self.predictor, fallback, s["quality_window"], s["horizon"] or None)
        self.gate = InputGate(self.predictor.cfg.past, self.predictor.cfg.fps, GateLimits.from_parameters(s),
                              Skeleton(s["skeleton"]), clock, log)
        # the regions of each method that can publish a part: the model's, constant velocity's
        self.calibrations = {name: RegionCalibration.from_dict(data)
                             for name, data in (self.predictor.regions or {}).items()
                             if name in ("model", "constant_velocity")}
        self.region_monitor = RegionMonitor(1.0 / self.predictor.cfg.fps, self.predictor.cfg.future,
                                            s["quality_window"])
        self._region_resets = 0
        if s["template_file"]:
            template, _ = load_template(s["template_file"])
            self.gate.buffer.set_template(template)
            self.gate.object_id = template.name
        self.counts = {"predictions": 0, "dropped": 0}
        self.latencies: deque = deque(maxlen=200)  # ms
        self.last_prediction_wall: float | None = None
        self.first_submit_wall: float | None = None
        self._publish, self._log = publish, log
        self._lock = threading.Lock()  # held while predicting or scoring, and while a change applies
        self._pending: tuple | None = None
        self._last_submitted: float | None = None
        self._wake = threading.Condition()
        self._running = True
        self._worker = threading.Thread(target=self._work, name="anticipator-inference", daemon=True)
        self._worker.start()

    @property
    def frame_id(self) -> str:
        """The outputs' frame: the `frame_id` setting, or the input's."""
        return self.settings["frame_id"] or self.gate.input_frame

    # ------------------------------------------------------------------ settings
    def check(self, changes: dict) -> None:
        """Raise ValueError, naming the value, for a change that cannot be applied; applies nothing."""
        if "fallback" in changes:
            fallback_mode(changes["fallback"])
        sampling = sampling_changes(changes)
        if sampling:
            try:
                self.predictor.check(**sampling)
            except ValueError as exc:
                raise ValueError(f"{exc} ('{self.predictor.name}')") from None

    def apply(self, changes: dict) -> None:
        """Apply a change that `check` accepted, between two predictions."""
        changes = {**changes, **({"fallback": fallback_mode(changes["fallback"])} if "fallback" in changes else {})}
        with self._lock:
            sampling = sampling_changes(changes)
            if sampling:
                self.predictor.configure(**sampling)
            self.settings.update(changes)
            s = self.settings
            if "horizon" in changes:
                self.guarded.horizon = s["horizon"] or self.predictor.cfg.future
            if "quality_window" in changes:
                self.guarded.monitor.window_s = self.region_monitor.window_s = s["quality_window"]
            if "coverage" in changes:
                self.region_monitor.restart_adaptation()
            if set(GateLimits.__dataclass_fields__) & set(changes):
                self.gate.limits = GateLimits.from_parameters(s)
            if set(FALLBACK_SETTINGS) & set(changes):
                self.guarded.fallback.set(*(s[name] for name in FALLBACK_SETTINGS))

    # ------------------------------------------------------------------ prediction
    def regions_of(self, step: Step) -> tuple | None:
        """(coverage, joint radius (Tf, 22), object radius (Tf,)) around what `step` published: each part's
        region from the calibration of the method that gave it, at the level the region monitor has adapted
        to; None without both calibrations, or for a rollout (the calibration covers the model's own horizon)."""
        body = self.calibrations.get("constant_velocity" if step.parts.body else "model")
        obj = self.calibrations.get("constant_velocity" if step.parts.object else "model")
        if body is None or obj is None or self.guarded.rolls_out:
            return None
        cfg, target, monitor = self.predictor.cfg, self.settings["coverage"], self.region_monitor
        body_motion, object_motion = motion(step.history.joints, step.history.object_translation, cfg.future,
                                            1.0 / cfg.fps)
        joint_radius = body.radius("body", body_motion, monitor.level("body", target))
        object_radius = obj.radius("object", object_motion, monitor.level("object", target))
        return target, joint_radius, object_radius

    def _watch_regions(self, step: Step, resets: int) -> None:
        """Score the regions this history's frames complete (and adapt), then keep this one's."""
        history, target = step.history, self.settings["coverage"]
        if resets != self._region_resets:
            self._region_resets = resets
            self.region_monitor.reset()
        self.region_monitor.observe_history(history.stamps, history.joints, history.object_translation, target)
        if step.regions is not None:
            self.region_monitor.submit(Region(float(history.stamps[-1]), step.published.joints[0],
                                              step.published.object_translation[0], step.regions[1], step.regions[2]))

    def submit(self) -> None:
        """Hand the current history to the worker; a history still waiting is replaced. A history is
        predicted once: polled at a fixed rate with the input stopped, nothing is repeated."""
        buffer = self.gate.buffer
        if not buffer.ready():
            if buffer.template is None:
                self.gate.note("info", "waiting for the object mesh (hoi/object/mesh or template_file)")
            return
        if buffer.last_stamp == self._last_submitted:
            return
        self._last_submitted = buffer.last_stamp
        self.first_submit_wall = self.first_submit_wall or time.monotonic()
        with self._wake:
            if self._pending is not None:
                self.counts["dropped"] += 1
            self._pending = (buffer.history(), self.frame_id, self.gate.object_id, buffer.resets)
            self._wake.notify()

    def _work(self) -> None:
        while True:
            with self._wake:
                while self._running and self._pending is None:
                    self._wake.wait()
                if not self._running:
                    return
                history, frame_id, object_id, resets = self._pending
                self._pending = None
            try:
                with self._lock:
                    started = time.perf_counter()
                    step = self.guarded.predict(history, behind=lambda: self._pending is not None)
                    step.regions = self.regions_of(step)
                    self.latencies.append(1000 * (time.perf_counter() - started))
                if step.unsupported:
                    self.gate.note("warning", "publishing constant velocity's object: the history touches contact "
                                   "regions the model did not learn: "
                                   + self.guarded.fallback.support.describe(step.unsupported))
                self._publish(step, frame_id, object_id)
            except Exception as exc:  # a bad history must not kill the worker
                self.gate.note("error", f"prediction failed: {exc}")
                continue
            self.counts["predictions"] += 1
            self.last_prediction_wall = time.monotonic()
            try:  # cheap: before the shedding below
                with self._lock:
                    self._watch_regions(step, resets)
            except Exception as exc:  # must not stop the predictions
                self.gate.note("error", f"region scoring failed: {exc}")
            if self._pending is not None:
                # behind: the next history is predicted first; it brings this one's frames again, for
                # the predictions they complete, so only this prediction goes unscored
                self.guarded.scoring_skipped += 1
                continue
            try:  # scoring after publishing: off the latency
                with self._lock:
                    for line in self.guarded.assess(step, resets):
                        self._log("warning", line)
            except Exception as exc:  # scoring must not stop the predictions either
                self.gate.note("error", f"scoring failed: {exc}")

    def close(self) -> None:
        """Stop the worker (after the prediction it is making)."""
        with self._wake:
            self._running = False
            self._wake.notify()
        self._worker.join(timeout=5.0)

    # ------------------------------------------------------------------ reports
    def status(self) -> tuple[bool, str]:
        """(whether it is a warning, what the pipeline is doing or what stops it)."""
        problem = self.gate.problem()
        if problem:
            return True, problem
        buffer = self.gate.buffer
        if not buffer.ready():
            return False, f"filling history ({len(buffer.frames)}/{buffer.past})"
        now, last = time.monotonic(), self.last_prediction_wall or self.first_submit_wall
        if last is not None and now - last > STALE_INPUT_S:
            waited = f"for {now - last:.1f} s" if self.last_prediction_wall else "yet"
            return True, f"no prediction {waited} while input arrives (last history restart: {buffer.last_reset_reason})"
        return self.guarded.problem() or (False, "predicting")

    def quality_fields(self) -> dict | None:
        """The running scores as hoi/prediction/quality's fields (all but header and window; `stamp` is
        the last scored history's, NaN before any), or None before the first summary."""
        q, guarded, fallback = self.guarded.quality, self.guarded, self.guarded.fallback
        if q is None:
            return None
        return dict(stamp=q["stamp"], method=guarded.method, object_method=guarded.object_method,
                    model=self.predictor.name, fallback=fallback.mode, fallback_active=fallback.active.any,
                    fallback_switches=fallback.switches, scored=q["scored"], unscored=q["unscored"],
                    num_samples=self.predictor.num_samples, spread_quantile=SPREAD_QUANTILE,
                    joint_coverage=q["joint_coverage"], object_coverage=q["object_coverage"], spread_mm=q["spread_mm"],
                    spread_error_correlation=q["spread_error_correlation"], **self.region_values(),
                    **{f"{side}_{k}": q[f"{side}_{k}"] for side in ("model", "model_best", "cv") for k in SCORED})

    def region_values(self) -> dict:
        """The regions' running coverage and adapted levels, as hoi/prediction/quality names them."""
        target, monitor = self.settings["coverage"], self.region_monitor
        return {"coverage": target, **monitor.coverage(), "region_level_body": monitor.level("body", target),
                "region_level_object": monitor.level("object", target)}

    def diagnostic_values(self) -> dict[str, str]:
        """The counters, latencies and running scores /diagnostics carries, as text."""
        lat, buffer, fallback = np.array(self.latencies), self.gate.buffer, self.guarded.fallback
        p50, p95 = (f"{np.percentile(lat, q):.2f}" for q in (50, 95)) if len(lat) else ("-", "-")
        counts = {**self.counts, **self.gate.counts, "scoring_skipped": self.guarded.scoring_skipped}
        values = {"inference_latency_ms_p50": p50, "inference_latency_ms_p95": p95,
                  "buffer_fill": f"{buffer.fill:.2f}", "history_resets": str(buffer.resets),
                  "last_reset_reason": buffer.last_reset_reason, "method": self.predictor.name,
                  "fallback": fallback.mode, "fallback_body": str(fallback.active.body),
                  "fallback_object": str(fallback.active.object), "fallback_switches": str(fallback.switches),
                  "unsupported_histories": str(fallback.unsupported_histories),
                  **{k: str(v) for k, v in counts.items()},
                  **{k: f"{v:.3f}" if isinstance(v, float) else str(v) for k, v in self.region_values().items()}}
        quality = self.guarded.quality
        if quality is not None:  # the running scores, as on hoi/prediction/quality
            values.update({k: f"{v:.1f}" if isinstance(v, float) else str(v) for k, v in quality.items()
                           if k != "stamp"})
        return values
