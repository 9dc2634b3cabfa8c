"""Checkpoints that carry their model name, config, class names and metadata.

The file is a plain dict saved with torch.save (tensors, str, numbers, lists, dicts only), so
it loads with `weights_only=True`; a save goes to a temporary file then `os.replace`s it.
"""
from __future__ import annotations

import dataclasses
import os
import tempfile
from pathlib import Path
from typing import Any

from .errors import OccRWKVError

FORMAT = "occrwkv-checkpoint"
VERSION = 1


class CheckpointError(OccRWKVError, ValueError):
    """A checkpoint that cannot be used; `str()` is one line naming the file and the cause."""

    def __init__(self, file: str | os.PathLike, message: str):
        super().__init__(file, None, message)


def _plain(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, (str, int, float, bool)) or v is None:
        return v
    if hasattr(v, "item") and getattr(v, "ndim", 1) == 0:
        return v.item()
    if hasattr(v, "tolist"):
        return v.tolist()
    return str(v)


def save_checkpoint(model, path: str | os.PathLike, **meta: Any) -> Path:
    import torch

    from .data.labels import CLASS_NAMES

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    blob = {
        "format": FORMAT, "version": VERSION, "model": model.model_name,
        "config": _plain(model.cfg.to_dict()), "class_names": list(CLASS_NAMES),
        "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "meta": _plain(meta),
    }
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        torch.save(blob, tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def read_checkpoint(path: str | os.PathLike, map_location: Any = "cpu") -> dict[str, Any]:
    """The raw dict, validated as ours; CheckpointError otherwise."""
    import torch

    path = Path(path)
    if not path.is_file():
        raise CheckpointError(path, "no such checkpoint file")
    try:
        blob = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as e:  # torch raises many types for a corrupt or foreign file
        first = (str(e).strip().splitlines() or [type(e).__name__])[0]
        raise CheckpointError(path, f"not a readable checkpoint ({type(e).__name__}: {first[:120]})") from None
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise CheckpointError(path, f"not an occrwkv checkpoint (no '{FORMAT}' header)")
    if blob.get("version") != VERSION:
        raise CheckpointError(path, f"checkpoint version {blob.get('version')} != supported {VERSION}")
    for k in ("model", "config", "state_dict", "class_names"):
        if k not in blob:
            raise CheckpointError(path, f"checkpoint lacks '{k}'")
    return blob


def _config_diff(a: dict, b: dict, prefix: str = "") -> list[str]:
    out = []
    for k in list(a) + [k for k in b if k not in a]:  # field order: geometry first
        va, vb = a.get(k), b.get(k)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += _config_diff(va, vb, f"{prefix}{k}.")
        elif va != vb:
            out.append(f"{prefix}{k} ({va!r} in file, {vb!r} expected)")
    return out


def load_checkpoint(path: str | os.PathLike, expect_model: str | None = None, expect_config: Any = None,
                    map_location: Any = "cpu"):
    """Rebuild the model saved at `path`. `expect_model` / `expect_config` (a preset name,
    ModelConfig or YAML path) must match what the file holds, or CheckpointError."""
    from .config import ModelConfigError, config_from_dict, resolve_config
    from .data.labels import CLASS_NAMES
    from .registry import MODEL_NAMES, model_class

    blob = read_checkpoint(path, map_location)
    name = blob["model"]
    if name not in MODEL_NAMES:
        raise CheckpointError(path, f"unknown model {name!r} in checkpoint")
    if expect_model is not None and name != expect_model:
        raise CheckpointError(path, f"holds model {name!r}, expected {expect_model!r}")
    if list(blob["class_names"]) != list(CLASS_NAMES):
        raise CheckpointError(path, "class names differ from occrwkv.data.labels.CLASS_NAMES")
    try:
        cfg = config_from_dict(blob["config"], str(path))
    except ModelConfigError as e:
        raise CheckpointError(path, f"bad config in checkpoint: {e.field}: {e.message}") from None
    if expect_config is not None:
        want = resolve_config(expect_config)
        a, b = _plain(cfg.to_dict()), _plain(want.to_dict())
        a.pop("name", None), b.pop("name", None)
        diff = _config_diff(a, b)
        if diff:
            more = f" and {len(diff) - 2} more" if len(diff) > 2 else ""
            raise CheckpointError(path, f"config {cfg.name!r} does not match expected {want.name!r}: "
                                        f"{'; '.join(diff[:2])}{more}")
    model = model_class(name)(cfg)
    try:
        model.load_state_dict(blob["state_dict"], strict=True)
    except RuntimeError as e:
        first = str(e).strip().splitlines()[0]
        raise CheckpointError(path, f"weights do not fit model {name!r} with config {cfg.name!r}: {first[:160]}") from None
    model.checkpoint_meta = dict(blob.get("meta") or {})
    model.eval()
    return model


def average_checkpoints(paths, out: str | os.PathLike) -> Path:
    """Save the uniform average of the weights of several checkpoints of one model and config (the
    files one run keeps at its validations, say) as `out`. Floating tensors are averaged (BatchNorm
    running statistics too); integer ones (`num_batches_tracked`) are the last file's. Why: at a
    small batch the weights wander between validations, and what a navigation screen asks for
    (hidden obstacles at the fusion gate) swings with them; an average of the run's late weights is
    one candidate instead of a pick among noisy ones."""
    import torch

    paths = [Path(p) for p in paths]
    if len(paths) < 2:
        raise CheckpointError(paths[0] if paths else Path(out), "averaging needs at least two checkpoints")
    first = load_checkpoint(paths[0])
    sums = {k: v.detach().to(torch.float64).clone() if v.is_floating_point() else v.detach().clone()
            for k, v in first.state_dict().items()}
    steps = [first.checkpoint_meta.get("step")]
    for p in paths[1:]:
        m = load_checkpoint(p, expect_model=first.model_name, expect_config=first.cfg)
        steps.append(m.checkpoint_meta.get("step"))
        for k, v in m.state_dict().items():
            sums[k] = sums[k] + v.detach().to(torch.float64) if v.is_floating_point() else v.detach().clone()
    state = first.state_dict()
    first.load_state_dict({k: (sums[k] / len(paths)).to(state[k].dtype) if state[k].is_floating_point() else sums[k]
                           for k in state})
    meta = dict(first.checkpoint_meta, averaged_from=[str(p) for p in paths], steps=steps)
    return save_checkpoint(first, out, **meta)
