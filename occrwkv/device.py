"""Which torch device a command runs on: `cpu`, `cuda[:N]`, or `auto` (the GPU when torch sees
one, else the CPU). CPU stays every command's default, so results never depend on a GPU."""
from __future__ import annotations

import torch

from .errors import OccRWKVError


class DeviceError(OccRWKVError, ValueError):
    """A device name this machine cannot give; `str()` is one line ("FIELD: message" when the
    caller named the setting, e.g. `--device`)."""

    def __init__(self, message: str, field: str | None = None):
        super().__init__(None, field, message)


def resolve_device(name: str, field: str | None = None) -> str:
    """The torch device string for `name`; `auto` falls back to `cpu` without CUDA. `field`
    names the setting in the error (`--device` for a command line)."""
    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    try:
        dev = torch.device(name)
    except (RuntimeError, ValueError) as err:
        raise DeviceError(f"not a torch device: {name!r} ({err}); use cpu, cuda or auto", field) from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise DeviceError(f"{name!r} requested but CUDA is not available (use cpu or auto)", field)
    if dev.type not in ("cpu", "cuda"):
        raise DeviceError(f"unsupported device {name!r}: use cpu, cuda or auto", field)
    return str(dev)
