"""`Predictor`: the one inference API. History in (world frame), K futures out.

The node, the replay tools and the evaluation all predict through it. A
method (CoopDiff or any ablation from a checkpoint, or a non-learned
baseline) maps canonical history windows to canonical futures; the Predictor
does the canonicalisation, the way back to the world frame, and the contacts
of each predicted future.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from coopdiff_core.body import JOINT, NUM_JOINTS, FreeBody, global_rotations
from coopdiff_core.contacts import extract_contacts, nearest, sampled_labels
from coopdiff_core.correction import InteractionCorrection
from coopdiff_core.data.windows import WindowConfig, object_point_sample, window_arrays
from coopdiff_core.geometry import CanonicalFrame, sixd_to_matrix
from coopdiff_core.model import baselines
from coopdiff_core.model import features as feat
from coopdiff_core.model.checkpoint import load_checkpoint
from coopdiff_core.model.onnx_network import ONE_GRAPH_STEPS, OnnxNetwork
from coopdiff_core.model.sampler import DEFAULT_DDIM_STEPS, SamplingConfig, sample
from coopdiff_core.objects import ObjectTemplate
from coopdiff_core.sequence import check_arrays
from coopdiff_core.support import ContactSupport

EMBEDDED_CHECKPOINT = Path(__file__).resolve().parent / "checkpoints" / "coopdiff_cpu.safetensors"
# the embedded model's teacher: the DDIM-5 sampler it was distilled from (configs/shipped.yaml)
TEACHER_CHECKPOINT = EMBEDDED_CHECKPOINT.with_name("coopdiff_cpu_teacher.safetensors")
SHIPPED_CHECKPOINTS = {"embedded": EMBEDDED_CHECKPOINT, "teacher": TEACHER_CHECKPOINT}
BASELINES = ("zero_velocity", "constant_velocity")
ROLLOUT_FIELDS = ("joints", "local_rotations", "global_rotations", "object_rotation", "object_translation",
                  "contact_points", "contact_labels")


@dataclass
class History:
    """The last T_p frames, world frame (REP-103), oldest first."""

    joints: np.ndarray              # (Tp, 22, 3)
    local_rotations: np.ndarray     # (Tp, 22, 3, 3)
    object_rotation: np.ndarray     # (Tp, 3, 3)
    object_translation: np.ndarray  # (Tp, 3)
    template: ObjectTemplate
    contact_regions: np.ndarray | None = None  # (Tp, V); computed from the body model when None
    stamps: np.ndarray | None = None           # (Tp,) seconds; seeds the sampler (see prediction_seed)

    def validate(self, past: int) -> None:
        expected = {"joints": (past, NUM_JOINTS, 3), "local_rotations": (past, NUM_JOINTS, 3, 3),
                    "object_rotation": (past, 3, 3), "object_translation": (past, 3)}
        check_arrays(self, expected, "history")


@dataclass
class Prediction:
    """K futures of T_f frames, world frame."""

    joints: np.ndarray              # (K, Tf, 22, 3)
    local_rotations: np.ndarray     # (K, Tf, 22, 3, 3)
    global_rotations: np.ndarray    # (K, Tf, 22, 3, 3)
    object_rotation: np.ndarray     # (K, Tf, 3, 3)
    object_translation: np.ndarray  # (K, Tf, 3)
    contact_points: np.ndarray      # (K, Tf, 22, 3) predicted contact point per region
    contact_labels: np.ndarray      # (K, Tf, 22) 1 where the predicted object touches the region
    frame_period: float
    canonical: dict = field(default_factory=dict)  # the same futures in the window's canonical frame


def history_frame(joints: np.ndarray) -> CanonicalFrame:
    """The canonical frame of a history with these joints (T, 22, 3): its first frame's pelvis and hips."""
    j0 = joints[0]
    return CanonicalFrame.of_pose(j0[JOINT["pelvis"]], j0[JOINT["left_hip"]], j0[JOINT["right_hip"]])


def canonical_of(prediction: "Prediction", frame: CanonicalFrame) -> dict:
    """The world-frame futures of `prediction` in `frame` (the arrays metrics read).

    Args:
        prediction: K world-frame futures.
        frame: the canonical frame to express them in, e.g. `history_frame` of their history.

    Returns:
        joints (K, Tf, 22, 3), local_rotations and global_rotations (K, Tf, 22, 3, 3),
        object_rotation (K, Tf, 3, 3), object_translation (K, Tf, 3) in `frame`, and
        contact_labels (K, Tf, 22) as they are.
    """
    return {"joints": frame.points_in(prediction.joints), "local_rotations": frame.local_in(prediction.local_rotations),
            "global_rotations": frame.rotations_in(prediction.global_rotations),
            "object_rotation": frame.rotations_in(prediction.object_rotation),
            "object_translation": frame.points_in(prediction.object_translation),
            "contact_labels": prediction.contact_labels}


def prediction_seed(seed: int, stamp: float) -> int:
    """The sampler's seed for the history ending at `stamp`: the same history
    gives the same samples whether predicted live, replayed or offline.

    Args:
        seed: the predictor's seed (plus the history's stream, `Predictor.predict_batch`).
        stamp: the stamp of the history's last frame, seconds; read to the microsecond.

    Returns:
        A seed in 0 .. 2**63 - 2.
    """
    return (seed * 1_000_003 + int(round(stamp * 1e6))) % (2**63 - 1)


class DiffusionMethod:
    """A learned model sampled as `sampling` says; `configure` takes the settings that may change
    between predictions (all but the runtime and the device).

    Args:
        model: a CoopDiff (`coopdiff_core.model.coopdiff`), as `load_checkpoint` gives it, on
            `sampling.device`.
        sampling: how it samples; with the onnxruntime runtime the network's graphs are built here, with the
            whole sampler in one graph for `own_steps` where they are few (`ONE_GRAPH_STEPS`).
        own_steps: the DDIM steps it samples with when `sampling.sampling_steps` is 0: a distilled
            student's count (its checkpoint's `info["sampling_steps"]`), else DEFAULT_DDIM_STEPS.
    """

    @property
    def steps(self) -> int:
        """The DDIM steps it samples with."""
        return self.sampling.sampling_steps or self.own_steps

    def __init__(self, model, sampling: SamplingConfig = SamplingConfig(), own_steps: int = DEFAULT_DDIM_STEPS):
        self.model, self.sampling, self.own_steps = model, sampling, own_steps
        one_graph = (own_steps,) if own_steps <= ONE_GRAPH_STEPS else ()
        self.network = (OnnxNetwork(model, sampler_steps=one_graph) if sampling.network_runtime == "onnxruntime"
                        else None)
        self.configure(sampling)

    def check(self, sampling: SamplingConfig, changed=()) -> None:
        """Raise ValueError if `sampling` cannot replace the current settings.

        Args:
            sampling: the whole new config.
            changed: the names of the settings that differ (unused here: every other setting may change).
        """
        if (sampling.network_runtime, sampling.device) != (self.sampling.network_runtime, self.sampling.device):
            raise ValueError("runtime and device are chosen at start-up and cannot change")

    def configure(self, sampling: SamplingConfig, changed=()) -> None:
        """Sample as `sampling` says from the next prediction on; refused as by `check`.

        Args:
            sampling: the whole new config.
            changed: the names of the settings that differ.
        """
        self.check(sampling, changed)
        self.sampling = sampling
        self.correction = InteractionCorrection(sampling.correction) if sampling.correction else None
        self.name = (self.model.cfg.variant + ("+correction" if sampling.correction else "")
                     + ("" if sampling.anchor else " (unanchored)"))

    def __call__(self, batch: dict, num_samples: int, generator: torch.Generator) -> dict[str, torch.Tensor]:
        """K canonical futures of each history in a batch.

        Args:
            batch: the histories' `Predictor.history_window` arrays, stacked on a first axis B, as
                tensors on the model's device.
            num_samples: K.
            generator: one generator for the batch, or a list of one per history (`sample`).

        Returns:
            joints (B, K, Tf, 22, 3), rot6d (B, K, Tf, 22, 6) local with a global root, obj_trans
            (B, K, Tf, 3), obj_rot6d (B, K, Tf, 6), and, from a model with contacts, contacts
            (B, K, Tf, 22, 3) (the mean of each region's points); all in the windows' canonical frames.
        """
        s = self.sampling
        x = sample(self.model, batch, num_samples, s.sampler, self.steps, generator, self.correction,
                   s.anchor, self.network)[:, :, self.model.cfg.window.past:]
        parts = self.model.split(x)
        joints, rot6d = feat.split_human(parts["human"])
        trans, obj6d = feat.split_object(parts["object"])
        out = {"joints": joints, "rot6d": rot6d, "obj_trans": trans, "obj_rot6d": obj6d}
        if parts["contacts"] is not None:
            b, k, t = x.shape[:3]
            out["contacts"] = parts["contacts"].reshape(b, k, t, NUM_JOINTS, -1, 3).mean(dim=-2)
        return out


class BaselineMethod:
    """A non-learned method: the history extrapolated (`coopdiff_core.model.baselines`).

    Args:
        name: `zero_velocity` (the last frame held) or `constant_velocity` (the last frame-to-frame
            motion repeated).
        past: history frames read.
        future: frames predicted.
        num_samples: K; every sample is the same future.

    Raises:
        ValueError: `name` is not one of BASELINES.
    """

    def __init__(self, name: str, past: int, future: int, num_samples: int = 1):
        if name not in BASELINES:
            raise ValueError(f"unknown baseline '{name}', expected one of {BASELINES}")
        self.name, self.past, self.future = name, past, future
        self.sampling = SamplingConfig(num_samples=num_samples)

    def check(self, sampling: SamplingConfig, changed=()) -> None:
        """Only `num_samples` and `seed` apply; any sampling setting named in `changed` is refused
        (correction only when turned on: off is what a baseline does anyway).

        Args:
            sampling: the whole new config.
            changed: the names of the settings that differ.

        Raises:
            ValueError: `changed` names sampling_steps, sampler or anchor, or turns correction on.
        """
        for setting in changed:
            if setting in ("sampling_steps", "sampler", "anchor") or (setting == "correction" and sampling.correction):
                raise ValueError(f"{setting}: {self.name} does not sample (learned methods only)")

    def configure(self, sampling: SamplingConfig, changed=()) -> None:
        """Take `sampling` (its `num_samples` and `seed`) from the next prediction on; refused as by `check`.

        Args:
            sampling: the whole new config.
            changed: the names of the settings that differ.
        """
        self.check(sampling, changed)
        self.sampling = sampling

    def __call__(self, batch: dict, num_samples: int, generator: torch.Generator) -> dict[str, torch.Tensor]:
        """As `DiffusionMethod`'s, without contacts: the one extrapolated future, repeated K times
        (`generator` is not used)."""
        out = baselines.extrapolate(batch, self.past, self.future, self.name == "constant_velocity")
        return {k: v.expand(-1, num_samples, *v.shape[2:]) for k, v in out.items()}


class Predictor:
    """World-frame histories in, K futures each out, through one method.

    Args:
        method: what maps canonical history windows to canonical futures (a `DiffusionMethod` or a
            `BaselineMethod`); its `sampling` gives the device, the seed and K.
        window_cfg: the method's window (past and future frames, frame rate, object points).
        body: the body model contacts are computed on (of histories without `contact_regions`, and of
            the predicted futures); None: `FreeBody`.
        support: the contact regions the model learned from (a checkpoint's `contact_support`); None
            for the baselines and for checkpoints that do not record it.
        regions: the calibrated regions of a checkpoint (`info["regions"]`: a
            `regions.RegionCalibration` dict per method that can publish, "model" and "constant_velocity");
            None where the checkpoint has none.
    """

    def __init__(self, method, window_cfg: WindowConfig, body=None, support: ContactSupport | None = None,
                 regions: dict | None = None):
        self.method, self.cfg, self.support, self.regions = method, window_cfg, support, regions
        self.device = torch.device(method.sampling.device)
        self.generator = torch.Generator(device=self.device).manual_seed(self.seed)
        self.body = body or FreeBody()
        self._points_cache: dict[tuple, np.ndarray] = {}

    @property
    def sampling(self) -> SamplingConfig:
        return self.method.sampling

    @property
    def num_samples(self) -> int:
        return self.sampling.num_samples

    @property
    def seed(self) -> int:
        return self.sampling.seed

    def check(self, **changes) -> None:
        """Raise ValueError, changing nothing, if `configure(**changes)` would refuse them.

        Args:
            **changes: as `configure`'s.

        Raises:
            ValueError: a bad value, or a setting the method does not take.
            TypeError: a name that is not a SamplingConfig field.
        """
        self.method.check(replace(self.sampling, **changes), changed=set(changes))

    def configure(self, **changes) -> None:
        """Change sampling settings between predictions (the node's run-time parameters); a bad
        value or one the method does not take is refused with ValueError and changes nothing.

        Args:
            **changes: SamplingConfig fields and their new values (num_samples, sampling_steps, seed, correction).

        Raises:
            ValueError: a bad value, or a setting the method does not take.
            TypeError: a name that is not a SamplingConfig field.
        """
        self.method.configure(replace(self.sampling, **changes), changed=set(changes))
        if "seed" in changes:
            self.generator = torch.Generator(device=self.device).manual_seed(self.seed)

    @classmethod
    def from_checkpoint(cls, path: str | Path | None = None, sampling: SamplingConfig = SamplingConfig()) -> "Predictor":
        """A checkpoint's model (default: the embedded one shipped in the package), sampled as `sampling` says.

        Args:
            path: a `.safetensors` checkpoint, or a shipped one by name (`embedded`, `teacher`);
                None: EMBEDDED_CHECKPOINT.
            sampling: how the model samples; the model is loaded onto its `device`.

        Raises:
            CheckpointError: the file is missing or not a usable checkpoint (a ValueError).
            ValueError: a CUDA device where torch sees none.
        """
        path = SHIPPED_CHECKPOINTS.get(str(path), path) if path else EMBEDDED_CHECKPOINT
        model, window_cfg, info = load_checkpoint(path, device=sampling.device)
        support = ContactSupport(info["contact_support"]) if "contact_support" in info else None
        own_steps = int(info.get("sampling_steps", DEFAULT_DDIM_STEPS))  # a distilled student's count
        return cls(DiffusionMethod(model, sampling, own_steps), window_cfg, support=support,
                   regions=info.get("regions"))

    @classmethod
    def from_spec(cls, spec: str, sampling: SamplingConfig = SamplingConfig()) -> tuple[str, "Predictor"]:
        """(name, predictor) of a method as the tools name it: a baseline (zero_velocity,
        constant_velocity), `embedded` (the shipped checkpoint), `teacher` (the DDIM-5 sampler it was
        distilled from) or NAME=CHECKPOINT.

        Args:
            spec: the method, in one of those forms.
            sampling: how a checkpoint's model samples (a baseline reads only `num_samples`); with a
                correction, the name of a checkpoint's method ends in `+correction`.

        Raises:
            ValueError: `spec` is in none of those forms (and as `from_checkpoint`).
        """
        if spec in BASELINES:
            return spec, cls.baseline(spec, num_samples=sampling.num_samples)
        name, _, path = spec.partition("=")
        if spec in SHIPPED_CHECKPOINTS:
            name, path = f"coopdiff ({spec})", spec
        elif not path:
            raise ValueError(f"method '{spec}': expected a baseline ({', '.join(BASELINES)}), 'embedded', "
                             "'teacher' or NAME=CHECKPOINT")
        if sampling.correction:
            name += "+correction"
        return name, cls.from_checkpoint(path, sampling)

    @classmethod
    def baseline(cls, name: str, window_cfg: WindowConfig = WindowConfig(), num_samples: int = 1) -> "Predictor":
        """A non-learned baseline (`BaselineMethod`).

        Args:
            name: one of BASELINES.
            window_cfg: its window (past frames read, future frames predicted, frame rate).
            num_samples: K; every sample is the same future.

        Raises:
            ValueError: `name` is not one of BASELINES.
        """
        return cls(BaselineMethod(name, window_cfg.past, window_cfg.future, num_samples), window_cfg)

    @property
    def name(self) -> str:
        return self.method.name

    def _object_points(self, template: ObjectTemplate) -> np.ndarray:
        key = (template.name, template.digest)  # by content: objects of one name may differ in size
        if key not in self._points_cache:
            self._points_cache[key] = object_point_sample(template, self.cfg.object_points)
        return self._points_cache[key]

    def history_window(self, history: History) -> dict[str, np.ndarray]:
        """The canonical arrays the method reads (the same code as training windows).

        Args:
            history: `cfg.past` world-frame frames.

        Returns:
            `coopdiff_core.data.windows.window_arrays` of the history: float32 arrays of its past frames
            in its canonical frame, and the frame itself (`canon_rot`, `canon_origin`).

        Raises:
            ValueError: a history array has another shape than History lists, or holds NaN or inf.
        """
        history.validate(self.cfg.past)
        regions = history.contact_regions
        if regions is None:
            # the body surface is posed on the joints as given (measured joints keep the subject's bones)
            posed = history.template.posed(history.object_rotation, history.object_translation)
            regions = extract_contacts(self.body, history.joints, global_rotations(history.local_rotations), posed)
        return window_arrays(history.joints, history.local_rotations, history.object_rotation,
                             history.object_translation, regions, history.template.vertices,
                             self._object_points(history.template), self.cfg)

    def predict(self, history: History, window: dict[str, np.ndarray] | None = None) -> Prediction:
        """K futures of one history (`predict_batch` of one).

        Args:
            history: `cfg.past` world-frame frames.
            window: its `history_window`, already made by a predictor of the same WindowConfig; None:
                made here.

        Raises:
            ValueError: as `history_window`.
        """
        return self.predict_batch([history], windows=None if window is None else [window])[0]

    def predict_batch(self, histories: list[History], num_samples: int | None = None,
                      streams: list[int] | None = None,
                      windows: list[dict[str, np.ndarray]] | None = None) -> list[Prediction]:
        """Histories with stamps are sampled with their own seeds (`prediction_seed`, the
        predictor's seed plus the history's `streams` entry), independent of batching;
        without stamps the predictor's running generator is used. `windows`: the histories'
        `history_window`s, already made by a predictor of the same WindowConfig (the node and
        the guarded evaluation predict each history with the model and constant velocity).

        Args:
            histories: world-frame histories of `cfg.past` frames each.
            num_samples: K for this call; None: the predictor's `num_samples`.
            streams: per history, an offset added to the seed, so that equal histories can get
                different samples (`rollout`); None: 0 for every history.
            windows: one per history, or None to make them here.

        Returns:
            One Prediction of K futures per history, in order.

        Raises:
            ValueError: as `history_window`.
        """
        windows = windows or [self.history_window(h) for h in histories]
        batch = {k: torch.from_numpy(np.stack([w[k] for w in windows])).to(self.device) for k in windows[0]}
        streams = streams or [0] * len(histories)
        if all(h.stamps is not None for h in histories):
            generator = [torch.Generator(device=self.device).manual_seed(prediction_seed(self.seed + s, h.stamps[-1]))
                         for h, s in zip(histories, streams)]
        else:
            generator = self.generator
        with torch.inference_mode():
            out = self.method(batch, num_samples or self.num_samples, generator)
        out = {k: v.detach().double().cpu().numpy() for k, v in out.items()}
        return [self._to_world(i, windows[i], histories[i].template, out) for i in range(len(histories))]

    def rollout(self, history: History, horizon: int) -> Prediction:
        """`horizon` future frames, autoregressively: each of the K futures goes on from
        its own last `past` predicted frames as the next history. The canonical arrays
        are in the first history's canonical frame (the frame ground truth is scored in).

        Args:
            history: `cfg.past` world-frame frames; with stamps, the later histories get stamps one
                frame period apart after them.
            horizon: future frames to predict, at least 1; may exceed `cfg.future`.

        Returns:
            K futures of `horizon` frames.

        Raises:
            ValueError: `horizon` is below 1, the model predicts fewer frames than it reads, or as
                `history_window`.
        """
        past, future = self.cfg.past, self.cfg.future
        if horizon < 1:
            raise ValueError(f"horizon must be at least 1 frame, got {horizon}")
        if future < past:
            raise ValueError(f"a rollout needs future >= past frames, the model has {past} + {future}")
        chunks = [self.predict(history)]
        done, period = future, 1.0 / self.cfg.fps
        while done < horizon:
            last = chunks[-1]
            stamps = (None if history.stamps is None else
                      float(history.stamps[-1]) + period * np.arange(done - past + 1, done + 1))
            nexts = [History(last.joints[k, -past:], last.local_rotations[k, -past:], last.object_rotation[k, -past:],
                             last.object_translation[k, -past:], history.template, stamps=stamps)
                     for k in range(self.num_samples)]
            preds = self.predict_batch(nexts, num_samples=1, streams=list(range(self.num_samples)))
            chunks.append(Prediction(**{f: np.concatenate([getattr(p, f) for p in preds]) for f in ROLLOUT_FIELDS},
                                     frame_period=period))
            done += future
        out = {f: np.concatenate([getattr(c, f) for c in chunks], axis=1)[:, :horizon] for f in ROLLOUT_FIELDS}
        rolled = Prediction(**out, frame_period=period)
        rolled.canonical = canonical_of(rolled, history_frame(history.joints))
        return rolled

    def combine(self, body: Prediction, obj: Prediction, template: ObjectTemplate) -> Prediction:
        """The body of `body` with the object of `obj` (two predictions of one history, so one canonical
        frame); a one-sample prediction is repeated to the other's K. The contacts are made again for
        the pair, as `_to_world` makes them, the contact points being the object's nearest points.

        Args:
            body: the prediction whose body is kept.
            obj: the prediction whose object is kept; its K equals `body`'s, or one of them is 1.
            template: the object of their history.
        """
        k = max(len(body.joints), len(obj.joints))
        rep = lambda a: np.repeat(a, k // len(a), axis=0)  # noqa: E731
        joints, glob = rep(body.joints), rep(body.global_rotations)
        obj_rot, obj_trans = rep(obj.object_rotation), rep(obj.object_translation)
        labels = self._contact_labels(joints, glob, obj_rot, obj_trans, template)
        canonical = {**{f: rep(body.canonical[f]) for f in ("joints", "local_rotations", "global_rotations")},
                     **{f: rep(obj.canonical[f]) for f in ("object_rotation", "object_translation")},
                     "contact_labels": labels}
        return Prediction(joints=joints, local_rotations=rep(body.local_rotations), global_rotations=glob,
                          object_rotation=obj_rot, object_translation=obj_trans,
                          contact_points=self._nearest_object_points(joints, obj_rot, obj_trans, template),
                          contact_labels=labels, frame_period=body.frame_period, canonical=canonical)

    def _contact_labels(self, joints, glob, obj_rot, obj_trans, template: ObjectTemplate) -> np.ndarray:
        """(K, Tf, 22) contact labels of a predicted body and object, from the object's point sample."""
        return sampled_labels(self.body, joints, glob, obj_rot, obj_trans, self._object_points(template))

    def _nearest_object_points(self, joints, obj_rot, obj_trans, template: ObjectTemplate) -> np.ndarray:
        """(K, Tf, 22, 3) each joint's nearest point of the posed object sample (the contact points of a
        method without a contact head)."""
        points = self._object_points(template)
        posed = points @ np.swapaxes(obj_rot, -1, -2) + obj_trans[..., None, :]
        return np.take_along_axis(posed, nearest(joints, posed)[..., None], axis=2)

    def _to_world(self, i: int, window: dict, template: ObjectTemplate, out: dict) -> Prediction:
        frame = CanonicalFrame(window["canon_rot"].astype(np.float64), window["canon_origin"].astype(np.float64))
        joints_c = out["joints"][i]
        local_c = sixd_to_matrix(out["rot6d"][i])
        obj_rot_c = sixd_to_matrix(out["obj_rot6d"][i])
        obj_trans_c = out["obj_trans"][i]
        canonical = {"joints": joints_c, "local_rotations": local_c, "global_rotations": global_rotations(local_c),
                     "object_rotation": obj_rot_c, "object_translation": obj_trans_c}
        local = frame.local_out(local_c)
        glob = frame.rotations_out(canonical["global_rotations"])  # only the root turns: the chain need not run again
        joints = frame.points_out(joints_c)
        obj_rot = frame.rotations_out(obj_rot_c)
        obj_trans = frame.points_out(obj_trans_c)
        labels = self._contact_labels(joints, glob, obj_rot, obj_trans, template)
        contact_points = (frame.points_out(out["contacts"][i]) if "contacts" in out else
                          self._nearest_object_points(joints, obj_rot, obj_trans, template))
        canonical["contact_labels"] = labels
        return Prediction(joints=joints, local_rotations=local, global_rotations=glob, object_rotation=obj_rot,
                          object_translation=obj_trans, contact_points=contact_points,
                          contact_labels=labels, frame_period=1.0 / self.cfg.fps,
                          canonical=canonical)
