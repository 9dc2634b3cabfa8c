"""occnav's YAML-to-dataclass loader: `occrwkv.configio` raising `occnav.errors.ConfigError`.

The loader lives in occrwkv (stdlib only, no torch) because occrwkv must never import occnav;
this module binds it to occnav's error type. Used by `TrialConfig` (with `MapConfig` nested),
`MapConfig`, `RobotConfig` (with `EnergyParams` nested) and the bench experiment's `trial:`.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from occnav.errors import ConfigError
from occrwkv import configio as _io

__all__ = ["load_dataclass", "check_types", "read_yaml"]


def load_dataclass(cls, data, file: str | Path | None = None, prefix: str | None = None, **options):
    """`occrwkv.configio.load_dataclass` raising ConfigError(file, "prefix.field", message)."""
    return _io.load_dataclass(cls, data, file, prefix, error=ConfigError, **options)


def check_types(obj, prefix: str | None = None) -> None:
    """ConfigError(None, "prefix.field", message) for the first field of `obj` of a wrong type."""
    _io.check_types(obj, prefix, ConfigError)


def read_yaml(path: str | Path) -> Any:
    """The YAML document at `path` (None if empty); ConfigError(path, None, ...) if unreadable."""
    return _io.read_yaml(path, ConfigError)
