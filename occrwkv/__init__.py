"""OccRWKV, SCONet and LMSCNet semantic scene completion in PyTorch (CPU-first).

`import occrwkv` stays cheap (no torch): the entry points import their modules on first call.
"""
from __future__ import annotations

from typing import Any

__all__ = ["build", "load_checkpoint", "save_checkpoint", "available_models"]


def build(name: str, config: Any = "nav", device: Any = None):
    from .registry import build as _build
    return _build(name, config, device)


def available_models() -> tuple[str, ...]:
    from .registry import MODEL_NAMES
    return MODEL_NAMES


def save_checkpoint(model: Any, path: Any, **meta: Any):
    from .checkpoint import save_checkpoint as _save
    return _save(model, path, **meta)


def load_checkpoint(path: Any, expect_model: str | None = None, expect_config: Any = None,
                    map_location: Any = "cpu"):
    from .checkpoint import load_checkpoint as _load
    return _load(path, expect_model=expect_model, expect_config=expect_config, map_location=map_location)
