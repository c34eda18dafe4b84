"""The live pipeline's settings, in one table: the anticipator node's parameters.

The node declares its parameters from this table (coopdiff_ros.parameters adds their ROS descriptors), the
launch file offers each as an argument, and tests/test_parameters.py checks `config/anticipator.yaml` and
the table in docs/reference.md against it, so that none of them can drift apart. The functions below turn
settings into what the core takes.
"""

from __future__ import annotations

from dataclasses import dataclass

from coopdiff_core.body import NUM_JOINTS
from coopdiff_core.correction import CorrectionConfig
from coopdiff_core.model.sampler import DEFAULT_DDIM_STEPS, SamplingConfig
from coopdiff_core.predictor import BASELINES
from coopdiff_core.quality import DEFAULT_HOLD_S, DEFAULT_MARGIN, DEFAULT_MIN_SCORED, DEFAULT_WINDOW_S, FALLBACK_MODES
from coopdiff_core.skeletons import SKELETONS
from coopdiff_core.support import DEFAULT_MIN_SHARE


@dataclass(frozen=True)
class Parameter:
    """One node parameter.

    Args:
        name: the ROS parameter name.
        default: its value when not set; its Python type is the parameter's type.
        description: what it does, as `ros2 param describe` shows it.
        runtime: whether `ros2 param set` may change it while the node runs.
        low, high: the inclusive range of a number (None: unbounded).
        choices: the values a string may take (empty: any).
    """
    name: str
    default: bool | int | float | str
    description: str
    runtime: bool = False
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()

    @property
    def type_name(self) -> str:
        """The ROS type name (as docs/reference.md writes it)."""
        return {bool: "bool", int: "int", float: "double", str: "string"}[type(self.default)]


PARAMETERS: tuple[Parameter, ...] = (
    Parameter("checkpoint", "", "CoopDiff checkpoint (.safetensors); empty: the embedded default; teacher: the "
              "DDIM-5 sampler it was distilled from; or a baseline: " + ", ".join(BASELINES)),
    Parameter("num_samples", 1, "K futures per prediction", True, 1, 64),
    Parameter("sampling_steps", 0, f"DDIM steps; 0: the checkpoint's own (a distilled student's count, else "
              f"{DEFAULT_DDIM_STEPS})", True, 0, 1000),
    Parameter("device", "cpu", "torch device, e.g. cpu or cuda:0"),
    Parameter("runtime", "auto", "what computes the network: onnxruntime (the fast path, CPU) or torch (the "
              "reference); auto: onnxruntime on the CPU, torch on other devices",
              choices=("auto", "onnxruntime", "torch")),
    Parameter("threads", 1, "torch CPU threads for inference; 0: torch's default. One thread avoids OpenMP stalls "
              "when the CPU is shared", low=0, high=256),
    Parameter("correction", False, "interaction correction during sampling (pull onto the contacted part, push out "
              "of the body); learned methods only", True),
    Parameter("anchor", True, "anchored in-painting: the predicted body joints and object continue from their last "
              "observed positions (learned methods only)"),
    Parameter("horizon", 0, "future frames per prediction; 0: the model's own (25); longer: autoregressive rollout",
              True, 0, 3000),
    Parameter("seed", 0, "sampler seed; the same history gives the same samples", True, 0, 2**31 - 1),
    Parameter("rate", 0.0, "predictions per second; 0: one per new history frame", True, 0.0, 200.0),
    Parameter("stamp_tolerance", 0.010, "max stamp difference (s) to pair a human and an object pose", low=0.0,
              high=0.1),
    Parameter("max_gap", 0.2, "a longer input gap (s) restarts the history", low=0.01, high=10.0),
    Parameter("frame_id", "", "frame_id of the outputs; empty: the input's", True),
    Parameter("template_file", "", "object mesh file, used until hoi/object/mesh arrives"),
    Parameter("skeleton", "smplh", "HumanPose layout: smplh (the 22 body joints) or a tracker's: "
              + ", ".join(SKELETONS[1:]) + " (joint maps: docs/reference.md)", choices=tuple(SKELETONS)),
    Parameter("min_joint_confidence", 0.0, "a joint whose joint_confidence is lower counts as not seen and is filled "
              "from the skeleton and the history", True, 0.0, 1e6),
    Parameter("min_usable_joints", 8, "a pose with fewer usable body joints (seen, or derived from seen ones) is "
              "rejected", True, 1, NUM_JOINTS),
    Parameter("max_future", 1.0, "s; with the wall clock, an input stamped further ahead of the node's clock is "
              "dropped", True, 0.0, 3600.0),
    Parameter("max_human_speed", 10.0, "m/s; a faster move of the pelvis between two poses restarts the history",
              True, 0.1, 1e6),
    Parameter("max_object_speed", 20.0, "m/s; a faster move of the object between two poses restarts the history",
              True, 0.1, 1e6),
    Parameter("max_mesh_vertices", 200_000, "a larger object mesh is refused (counted, logged)", True, 3,
              100_000_000),
    Parameter("fallback", "auto", "publish constant velocity instead of the model: off, auto (the object until the "
              "model has been scored better on it, then the body and the object each while the model scores worse "
              "on it, see fallback_margin) or always", True, choices=FALLBACK_MODES),
    Parameter("fallback_margin", DEFAULT_MARGIN, "auto: fall back on the body (object) once the model's running body "
              "(object) error exceeds constant velocity's by this fraction", True, 0.0, 10.0),
    Parameter("fallback_hold", DEFAULT_HOLD_S, "auto: seconds (stream time) a condition must hold before a switch",
              True, 0.0, 60.0),
    Parameter("fallback_min_scored", DEFAULT_MIN_SCORED, "auto: scored predictions in the window, made since the "
              "part's last switch, before it may switch (30: 1 s at 30 Hz)", True, 1, 100_000),
    Parameter("fallback_min_support", DEFAULT_MIN_SHARE, "auto: constant velocity's object for a history touching a "
              "contact region that fewer than this share of the model's training histories touched (0: never)",
              True, 0.0, 1.0),
    Parameter("coverage", 0.9, "the probability that each published region (joint_radius, object_radius) holds "
              "the true position; the checkpoint's calibration (coopdiff-calibrate)", True, 0.5, 0.99),
    Parameter("region_frame", 0, "the future frame whose regions the markers draw as spheres; 0: the last", True,
              0, 3000),
    Parameter("quality_window", DEFAULT_WINDOW_S, "seconds (stream time) of scored predictions in the running means",
              True, 0.5, 600.0),
)

BY_NAME = {p.name: p for p in PARAMETERS}
RUNTIME_PARAMETERS = tuple(p.name for p in PARAMETERS if p.runtime)
DEFAULTS = {p.name: p.default for p in PARAMETERS}
# the ones the Predictor applies (SamplingConfig fields of the same names), and the fallback's
SAMPLING_SETTINGS = ("num_samples", "sampling_steps", "correction", "seed")
FALLBACK_SETTINGS = ("fallback", "fallback_margin", "fallback_hold", "fallback_min_scored", "fallback_min_support")


def sampling_config(settings: dict) -> SamplingConfig:
    """The SamplingConfig of a full set of settings (the same names)."""
    return SamplingConfig(num_samples=settings["num_samples"], sampling_steps=settings["sampling_steps"],
                          seed=settings["seed"], correction=CorrectionConfig() if settings["correction"] else None,
                          anchor=settings["anchor"], runtime=settings["runtime"], device=settings["device"])


def sampling_changes(changes: dict) -> dict:
    """The Predictor's share of a change (SAMPLING_SETTINGS), as `Predictor.configure` takes it."""
    sampling = {name: value for name, value in changes.items() if name in SAMPLING_SETTINGS}
    if "correction" in sampling:
        sampling["correction"] = CorrectionConfig() if sampling["correction"] else None
    return sampling


def fallback_mode(value) -> str:
    """The `fallback` setting's mode; False is `off` (YAML's reading of a bare off)."""
    mode = "off" if value is False else value
    if mode not in FALLBACK_MODES:
        raise ValueError(f"parameter fallback must be one of {', '.join(FALLBACK_MODES)}, got '{value}'")
    return mode
