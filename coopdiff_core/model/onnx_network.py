"""The network's forward passes as ONNX Runtime graphs: the fast path for CPU inference.

At this network's size eager torch spends most of a denoising step on
per-operation overhead, not arithmetic (research/performance_history.md). Two graphs are
exported once per checkpoint with torch.onnx (the dynamo exporter): the
condition encoders, and one denoising step's x0 estimate. ONNX Runtime runs
them with its own fusions, and releases the GIL while it does, so a node's
callbacks keep running during a prediction. The sampler
(coopdiff_core.model.sampler) calls an `OnnxNetwork` exactly as it calls the
torch module, which stays the reference. Graphs are cached by the weights'
content in $COOPDIFF_CACHE (default ~/.cache/coopdiff)/onnx.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import logging
import os
import warnings
from pathlib import Path

import numpy as np
import torch
from torch import nn

from coopdiff_core.body import NUM_JOINTS
from coopdiff_core.files import write_atomic
from coopdiff_core.model.coopdiff import Condition, CoopDiff

# What the encoders read of a history batch (CoopDiff.encode); a variant's graph keeps the ones it uses.
ENCODER_INPUTS = ("joints", "rot6d", "obj_trans", "obj_rot6d", "contact_points", "contact_labels", "object_points")
# The code the graphs are traced from: a change to it exports them again.
TRACED_SOURCES = ("coopdiff.py", "layers.py", "features.py", "body_prior.py", "onnx_network.py")


class OnnxExportError(RuntimeError):
    """The model could not be exported to, or loaded as, ONNX graphs."""


def cache_root() -> Path:
    return Path(os.environ.get("COOPDIFF_CACHE") or Path.home() / ".cache" / "coopdiff") / "onnx"


def model_digest(model: CoopDiff) -> str:
    """Content hash of what the graphs depend on: weights, config, HIM switch, the traced code and
    the exporter's versions."""
    import onnxscript

    h = hashlib.sha256()
    h.update(json.dumps([model.cfg.to_dict(), bool(model.use_him), torch.__version__, onnxscript.__version__],
                        sort_keys=True).encode())
    for name in TRACED_SOURCES:
        h.update((Path(__file__).parent / name).read_bytes())
    for name, value in sorted(model.state_dict().items()):
        h.update(name.encode())
        h.update(value.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()[:24]


def example_batch(model: CoopDiff, size: int = 2) -> dict[str, torch.Tensor]:
    """A history batch of the shapes the Predictor hands over (values do not matter for export)."""
    cfg, g = model.cfg, torch.Generator().manual_seed(0)
    p, s = cfg.window.past, cfg.window.points_per_region
    j = NUM_JOINTS
    shapes = {"joints": (size, p, j, 3), "rot6d": (size, p, j, 6), "obj_trans": (size, p, 3),
              "obj_rot6d": (size, p, 6), "contact_points": (size, p, j, s, 3), "object_points": (size, cfg.window.object_points, 3)}
    batch = {k: torch.randn(v, generator=g) for k, v in shapes.items()}
    batch["contact_labels"] = torch.rand((size, p, j), generator=g) > 0.5
    return batch


def references(model: CoopDiff) -> list[str]:
    """The condition's prior references the model has (CoopDiff.encode), in the graphs' order."""
    return [name for name, used in (("body_reference", model.cfg.body_prior),
                                    ("rotation_reference", model.cfg.rotation_prior),
                                    ("translation_reference", model.cfg.translation_prior)) if used]


class _EncodeGraph(nn.Module):
    """History batch -> the keys and values of every cross-attention (CoopDiff.memory_keys_values),
    then the prior references where the model has them (`references`)."""

    def __init__(self, model: CoopDiff):
        super().__init__()
        self.model = model

    def forward(self, *inputs):
        cond = self.model.encode(dict(zip(ENCODER_INPUTS, inputs)))
        prior = tuple(cond[name] for name in references(self.model))
        return (*(x for kv in self.model.memory_keys_values(cond) for x in kv), *prior)


class _DenoiseGraph(nn.Module):
    """(x_t, t, keys and values[, prior references]) -> the x0 estimate."""

    def __init__(self, model: CoopDiff):
        super().__init__()
        self.model = model

    def forward(self, x_t, t, *inputs):
        names = references(self.model)
        keys_values = inputs[:len(inputs) - len(names)]
        given = dict(zip(names, inputs[len(keys_values):]))
        cond = Condition(memory=None, human=None, object=None, human_tokens=None, object_tokens=None,
                         body_reference=given.get("body_reference"),
                         rotation_reference=given.get("rotation_reference"),
                         translation_reference=given.get("translation_reference"))
        pairs = zip(keys_values[0::2], keys_values[1::2])
        cond.cache = {id(mha): kv for (mha, _), kv in zip(self.model.cross_attentions(), pairs)}
        return self.model(x_t, t, cond)


def _export(module: nn.Module, args: tuple, input_names: list[str], output_names: list[str], path: Path,
            fixed: int = 0) -> None:
    """Export with the batch size free; `args` are `fixed` leading arguments, then the variadic ones."""
    batch = {0: torch.export.Dim("batch", min=1)}
    dynamic = (*([batch] * fixed), tuple([batch] * (len(args) - fixed)))
    quiet = logging.getLogger("torch.onnx")
    level = quiet.level
    quiet.setLevel(logging.ERROR)  # its notes on optional packages (torchvision) are not for a node's log
    try:
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            program = torch.onnx.export(module.eval(), args, input_names=input_names, output_names=output_names,
                                        dynamic_shapes=dynamic, dynamo=True, optimize=True, verbose=False)
    finally:
        quiet.setLevel(level)
    write_atomic(path, lambda tmp: program.save(tmp))


def export_graphs(model: CoopDiff, root: Path | None = None) -> dict[str, Path]:
    """Paths of the encoder and denoiser graphs of `model`, exported unless cached."""
    folder = Path(root or cache_root()) / model_digest(model)
    paths = {"encode": folder / "encode.onnx", "denoise": folder / "denoise.onnx"}
    if all(p.is_file() for p in paths.values()):
        return paths
    folder.mkdir(parents=True, exist_ok=True)
    model.eval()
    batch = example_batch(model)
    with torch.no_grad():
        cond = model.encode(batch)
        kv = [x for pair in model.memory_keys_values(cond) for x in pair]
    names = [f"{kind}{i}" for i in range(len(kv) // 2) for kind in ("k", "v")]
    for name in references(model):
        kv.append(cond[name])
        names.append(name)
    # history batches of one size and denoising batches of another, so the export keeps both free
    rows = 3
    x_t = torch.randn(rows, model.cfg.window.length, model.cfg.state_dim)
    t = torch.full((rows,), 500, dtype=torch.long)
    kv_rows = tuple(x[:1].expand(rows, *x.shape[1:]).contiguous() for x in kv)
    try:
        _export(_EncodeGraph(model), tuple(batch[k] for k in ENCODER_INPUTS), list(ENCODER_INPUTS), names,
                paths["encode"])
        _export(_DenoiseGraph(model), (x_t, t, *kv_rows), ["x_t", "t", *names], ["x0"], paths["denoise"], fixed=2)
    except Exception as exc:  # the exporter's failures come in many types
        raise OnnxExportError(f"exporting the {model.cfg.variant} network to ONNX failed: {exc}") from exc
    return paths


def _session(path: Path, threads: int):
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    options.log_severity_level = 3
    try:
        return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    except Exception as exc:
        raise OnnxExportError(f"{path}: not a loadable ONNX graph ({exc}); delete it to export again") from exc


class OnnxNetwork:
    """`encode` and the x0 estimate of a CoopDiff model through ONNX Runtime (CPU)."""

    def __init__(self, model: CoopDiff, threads: int | None = None, cache: Path | None = None):
        paths = export_graphs(model, cache)
        threads = threads or torch.get_num_threads()
        self.encoder = _session(paths["encode"], threads)
        self.denoiser = _session(paths["denoise"], threads)
        self.encoder_inputs = [i.name for i in self.encoder.get_inputs()]
        self.names = [o.name for o in self.encoder.get_outputs()]

    def encode(self, batch: dict) -> Condition:
        feed = {n: batch[n].detach().cpu().numpy() for n in self.encoder_inputs}
        keys_values = dict(zip(self.names, self.encoder.run(None, feed)))
        return Condition(**{n: torch.from_numpy(x) for n, x in keys_values.items()})

    def __call__(self, x_t: torch.Tensor, t: torch.Tensor, cond: Condition) -> torch.Tensor:
        feed = {"x_t": np.ascontiguousarray(x_t.numpy(), dtype=np.float32), "t": t.numpy().astype(np.int64),
                **{n: np.ascontiguousarray(cond[n].numpy()) for n in self.names}}
        return torch.from_numpy(self.denoiser.run(None, feed)[0])
