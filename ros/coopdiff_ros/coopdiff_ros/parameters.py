"""The anticipator's parameters, in one table.

The node declares them from it, the launch file offers each as an argument, and
tests/test_parameters.py checks `config/anticipator.yaml` and the table in
docs/reference.md against it, so that the four cannot drift apart.
"""

from __future__ import annotations

from dataclasses import dataclass

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from coopdiff_core.body import NUM_JOINTS
from coopdiff_core.model.sampler import DEFAULT_DDIM_STEPS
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
    Parameter("checkpoint", "", "CoopDiff checkpoint (.safetensors); empty: the embedded default; or a baseline: "
              + ", ".join(BASELINES)),
    Parameter("num_samples", 1, "K futures per prediction", True, 1, 64),
    Parameter("sampling_steps", DEFAULT_DDIM_STEPS, "DDIM steps", True, 1, 1000),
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
    Parameter("quality_window", DEFAULT_WINDOW_S, "seconds (stream time) of scored predictions in the running means",
              True, 0.5, 600.0),
)

BY_NAME = {p.name: p for p in PARAMETERS}
RUNTIME_PARAMETERS = tuple(p.name for p in PARAMETERS if p.runtime)


def descriptor(p: Parameter) -> ParameterDescriptor:
    """The ROS descriptor of a table entry: its description, range and whether it is read-only."""
    d = ParameterDescriptor(description=p.description, read_only=not p.runtime)
    if p.low is not None and isinstance(p.default, int) and not isinstance(p.default, bool):
        d.integer_range = [IntegerRange(from_value=int(p.low), to_value=int(p.high), step=1)]
    elif p.low is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(p.low), to_value=float(p.high), step=0.0)]
    if p.choices:
        d.additional_constraints = "one of " + ", ".join(p.choices)
    # YAML reads a bare `off` as false (`-p fallback:=off`): the parameter takes either
    d.dynamic_typing = p.name == "fallback"
    return d
