"""Checkpoints: weights as safetensors, configs as JSON in the file's metadata.

A checkpoint alone rebuilds its model: `load_checkpoint(path)` reads the model
config (which owns the window config) from the metadata, builds the network
and loads the weights strictly. Nothing is unpickled.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from coopdiff_core.data.windows import WindowConfig
from coopdiff_core.files import write_atomic
from coopdiff_core.model.coopdiff import CoopDiff, ModelConfig

FORMAT = "coopdiff-checkpoint-v1"


class CheckpointError(ValueError):
    """The file is not a usable CoopDiff checkpoint; the message names it and why."""


def save_checkpoint(path: str | Path, model: CoopDiff, info: dict | None = None,
                    dtype: torch.dtype = torch.float32) -> Path:
    """Write atomically (temporary name, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tensors = {k: v.detach().to("cpu", dtype if v.is_floating_point() else v.dtype).contiguous()
               for k, v in model.state_dict().items()}
    meta = {"format": FORMAT, "model_config": json.dumps(model.cfg.to_dict()),
            "use_him": json.dumps(bool(model.use_him)), "info": json.dumps(info or {})}
    return write_atomic(path, lambda tmp: save_file(tensors, tmp, metadata=meta))


def read_metadata(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint not found")
    try:
        from safetensors import safe_open

        with safe_open(str(path), framework="pt") as f:
            meta = f.metadata() or {}
    except (SafetensorError, OSError, ValueError) as exc:
        raise CheckpointError(f"{path}: not a safetensors checkpoint or truncated ({exc})") from exc
    if meta.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a CoopDiff checkpoint (format {meta.get('format')!r}, "
                              f"expected {FORMAT!r})")
    return meta


def load_checkpoint(path: str | Path, expect_network: ModelConfig | None = None,
                    device: str | torch.device = "cpu") -> tuple[CoopDiff, WindowConfig, dict]:
    """(model in eval mode, window config, training info).

    `expect_network`: refuse a checkpoint whose config builds another network
    (its loss fields, ModelConfig.network_differences, may differ)."""
    path = Path(path)
    if torch.device(device).type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device '{device}': this torch build sees no CUDA device")
    meta = read_metadata(path)
    try:
        cfg = ModelConfig.from_dict(json.loads(meta["model_config"]))
        info = json.loads(meta.get("info", "{}"))
        use_him = json.loads(meta.get("use_him", "false"))
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"{path}: malformed checkpoint metadata ({exc})") from exc
    diff = expect_network.network_differences(cfg) if expect_network is not None else {}
    if diff:
        raise CheckpointError(f"{path}: checkpoint was trained with another config (expected, found): {diff}")
    try:
        tensors = load_file(str(path), device=str(device))
    except (SafetensorError, OSError, ValueError) as exc:
        raise CheckpointError(f"{path}: truncated or corrupt weights ({exc})") from exc
    model = CoopDiff(cfg).to(device)
    ref = model.state_dict()
    missing = sorted(set(ref) - set(tensors))
    unexpected = sorted(set(tensors) - set(ref))
    bad_shape = sorted(k for k in set(ref) & set(tensors) if ref[k].shape != tensors[k].shape)
    if missing or unexpected or bad_shape:
        raise CheckpointError(f"{path}: weights do not fit the config it declares: missing {missing[:5]}, "
                              f"unexpected {unexpected[:5]}, wrong shape {bad_shape[:5]}")
    model.load_state_dict({k: v.to(ref[k].dtype) for k, v in tensors.items()})
    model.use_him = bool(use_him)
    model.eval()
    return model, cfg.window, info
