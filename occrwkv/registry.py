"""`build(name, config)`: the one constructor of every completion model."""
from __future__ import annotations

from pathlib import Path

from .config import ModelConfig, ModelConfigError, resolve_config

MODEL_NAMES = ("occrwkv", "sconet", "lmscnet")


def available_models() -> tuple[str, ...]:
    return MODEL_NAMES


def model_class(name: str):
    if name == "occrwkv":
        from .models.occrwkv import OccRWKV
        return OccRWKV
    if name == "sconet":
        from .models.sconet import SCONet
        return SCONet
    if name == "lmscnet":
        from .models.sconet import LMSCNet
        return LMSCNet
    raise ModelConfigError(None, "model", f"unknown model {name!r} (one of {', '.join(MODEL_NAMES)})")


def build(name: str, config: "str | Path | ModelConfig | dict | None" = "nav", device=None):
    """A fresh model: name in occrwkv | sconet | lmscnet; config a preset name
    (paper | nav | tiny), a ModelConfig, a dict or a YAML path."""
    cls = model_class(name)
    model = cls(resolve_config(config))
    return model.to(device) if device is not None else model
