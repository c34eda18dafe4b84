"""The network's forward passes as ONNX Runtime graphs: the fast path for CPU inference.

At this network's size eager torch spends most of a denoising step on
per-operation overhead, not arithmetic (research/performance_history.md). Two graphs are
exported once per checkpoint with torch.onnx (the dynamo exporter): the
condition encoders, and one denoising step's x0 estimate; a third holds the
whole anchored DDIM sampler of a distilled student (`ONE_GRAPH_STEPS`), the
encoders and its steps with no Python between them. ONNX Runtime runs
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
from coopdiff_core.model.coopdiff import Condition, CoopDiff, rows_repeated
from coopdiff_core.model.sampler import inpainted_estimate

# What the encoders read of a history batch (CoopDiff.encode); a variant's graph keeps the ones it uses.
ENCODER_INPUTS = ("joints", "rot6d", "obj_trans", "obj_rot6d", "contact_points", "contact_labels", "object_points")
# Samplers of up to this many steps (a distilled student's) get the whole-sampler graph: the exporter's
# optimiser grows with the unrolled steps (minutes for the teacher's five) while their gain shrinks to the one
# Python step between network calls it saves (docs/performance.md, "The fast path").
ONE_GRAPH_STEPS = 2
# The code the graphs are traced from: a change to it exports them again.
TRACED_SOURCES = ("coopdiff.py", "layers.py", "features.py", "body_prior.py", "schedule.py", "sampler.py",
                  "onnx_network.py")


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


class _SamplerGraph(nn.Module):
    """(noise (B, K, T, state_dim), history batch) -> the DDIM sampler's K futures per history
    (B, K, T, state_dim) in `steps` steps, anchored and in-painted (coopdiff_core.model.sampler):
    the encoders once, then every step, with no Python between them."""

    def __init__(self, model: CoopDiff, steps: int):
        super().__init__()
        self.model, self.steps = model, steps
        model.schedule.ddim_timesteps(steps)  # worked out here, not traced

    def forward(self, noise, *inputs):
        model, batch = self.model, dict(zip(ENCODER_INPUTS, inputs))
        b, k = noise.shape[0], noise.shape[1]
        cond = model.encode(batch)
        keys_values = model.memory_keys_values(cond)
        cond = cond.repeat(k)
        cond.cache = {id(mha): (rows_repeated(key, k), rows_repeated(value, k))
                      for (mha, _), (key, value) in zip(model.cross_attentions(), keys_values)}
        past = rows_repeated(model.pack(batch)[:, :model.cfg.window.past], k)
        x_t = noise.flatten(0, 1)
        x = model.schedule.ddim_sample(inpainted_estimate(model, model, cond, past), x_t.shape, self.steps,
                                       noise=lambda shape: x_t)
        x = torch.cat([past, x[:, past.shape[1]:]], dim=1)
        return x.reshape(b, k, *x.shape[1:])


def _export(module: nn.Module, args: tuple, input_names: list[str], output_names: list[str], path: Path,
            fixed: int = 0, samples: bool = False) -> None:
    """Export with the batch size free; `args` are `fixed` leading arguments, then the variadic ones;
    `samples`: the first argument's second axis (K) is free too."""
    batch = {0: torch.export.Dim("batch", min=1)}
    first = {**batch, 1: torch.export.Dim("samples", min=1)} if samples else batch
    leading = [first, *[batch] * (fixed - 1)] if fixed else []
    dynamic = (*leading, tuple([batch] * (len(args) - fixed)))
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


def export_graphs(model: CoopDiff, root: Path | None = None, sampler_steps: tuple[int, ...] = ()) -> dict[str, Path]:
    """Paths of the encoder and denoiser graphs of `model`, and of its whole DDIM sampler for each of
    `sampler_steps` (keys `sample<steps>`), each exported unless cached."""
    folder = Path(root or cache_root()) / model_digest(model)
    paths = {"encode": folder / "encode.onnx", "denoise": folder / "denoise.onnx"}
    samplers = {n: folder / f"sample{n}.onnx" for n in sampler_steps}
    if not all(p.is_file() for p in paths.values()):
        folder.mkdir(parents=True, exist_ok=True)
        _export_step_graphs(model, paths)
    for steps, path in samplers.items():
        if not path.is_file():
            _export_sampler(model, steps, path)
    return {**paths, **{f"sample{n}": path for n, path in samplers.items()}}


def _export_step_graphs(model: CoopDiff, paths: dict[str, Path]) -> None:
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


def _export_sampler(model: CoopDiff, steps: int, path: Path) -> None:
    model.eval()
    batch = example_batch(model)  # 2 histories of 3 samples: sizes the exporter cannot take for one another
    noise = torch.randn(2, 3, model.cfg.window.length, model.cfg.state_dim)
    try:
        _export(_SamplerGraph(model, steps), (noise, *(batch[k] for k in ENCODER_INPUTS)),
                ["noise", *ENCODER_INPUTS], ["states"], path, fixed=1, samples=True)
    except Exception as exc:  # the exporter's failures come in many types
        raise OnnxExportError(f"exporting the {model.cfg.variant} DDIM-{steps} sampler to ONNX failed: {exc}") from exc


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
    """`encode` and the x0 estimate of a CoopDiff model through ONNX Runtime (CPU), and its whole
    anchored DDIM sampler in one graph for each of `sampler_steps` (`sample`).

    Args:
        model: the CoopDiff to export (or find in the cache).
        threads: ONNX Runtime's intra-op threads; None: torch's.
        cache: the graph cache's folder; None: `cache_root()`.
        sampler_steps: DDIM step counts to export the whole sampler for (the checkpoint's own).
    """

    def __init__(self, model: CoopDiff, threads: int | None = None, cache: Path | None = None,
                 sampler_steps: tuple[int, ...] = ()):
        paths = export_graphs(model, cache, sampler_steps)
        threads = threads or torch.get_num_threads()
        self.encoder = _session(paths["encode"], threads)
        self.denoiser = _session(paths["denoise"], threads)
        self.samplers = {n: _session(paths[f"sample{n}"], threads) for n in sampler_steps}
        self.encoder_inputs = [i.name for i in self.encoder.get_inputs()]
        self.sampler_inputs = {n: [i.name for i in session.get_inputs()][1:] for n, session in self.samplers.items()}
        self.names = [o.name for o in self.encoder.get_outputs()]

    @property
    def sampler_steps(self) -> tuple[int, ...]:
        """The DDIM step counts it holds the whole sampler of in one graph (`sample`)."""
        return tuple(self.samplers)

    def sample(self, batch: dict, noise: torch.Tensor, steps: int) -> torch.Tensor:
        """The anchored DDIM sampler of `steps` steps in one graph: (B, K, T, state_dim) futures of the
        histories in `batch`, from `noise` (B, K, T, state_dim), the past in-painted."""
        feed = {"noise": np.ascontiguousarray(noise.numpy(), dtype=np.float32),
                **{n: batch[n].detach().cpu().numpy() for n in self.sampler_inputs[steps]}}
        return torch.from_numpy(self.samplers[steps].run(None, feed)[0])

    def encode(self, batch: dict) -> Condition:
        feed = {n: batch[n].detach().cpu().numpy() for n in self.encoder_inputs}
        keys_values = dict(zip(self.names, self.encoder.run(None, feed)))
        return Condition(**{n: torch.from_numpy(x) for n, x in keys_values.items()})

    def __call__(self, x_t: torch.Tensor, t: torch.Tensor, cond: Condition) -> torch.Tensor:
        feed = {"x_t": np.ascontiguousarray(x_t.numpy(), dtype=np.float32), "t": t.numpy().astype(np.int64),
                **{n: np.ascontiguousarray(cond[n].numpy()) for n in self.names}}
        return torch.from_numpy(self.denoiser.run(None, feed)[0])
