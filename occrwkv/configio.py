"""YAML-to-dataclass loading: every field's type checked, unknown fields refused, the file and
the field named in the error.

    cfg = load_dataclass(TrialConfig, data, file="e.yaml", prefix="trial", error=ConfigError)

`data` (a mapping, as `yaml.safe_load` gives it) maps onto the dataclass's fields by name,
checked against the fields' annotations: `bool`, `int`, `float` (a YAML integer is a number;
`coerce=True` stores it as a float), `str`, `None` and unions of them, `tuple[X, ...]` and
fixed-length `tuple[A, B]` (from YAML lists), `list`, `dict`, `Literal`, nested dataclasses (from
a mapping, recursively, with the nested prefix; an empty section, null, gives the defaults) and
any other class by `isinstance`. An
unknown field, a wrong type or a value the dataclass's own `__post_init__` refuses raises
`error(file, "prefix.field", message)` (a list item is named `field[i]`). `error` is any
exception class with that signature and `.field` / `.message` attributes: occrwkv's
`ModelConfigError`, occnav's `ConfigError`. `check_types(obj, prefix, error)` runs the same
checks on a constructed instance (for `__post_init__`).

This module is stdlib only (yaml is imported by `read_yaml` and `unique_key_loader` alone) so
that occnav can share it without importing torch; occrwkv never imports occnav. It is the one
YAML loader of both packages: every file it reads refuses a key given twice.
"""
from __future__ import annotations

import dataclasses
import functools
import numbers
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal, Union

from .errors import OccRWKVError

__all__ = ["load_dataclass", "check_types", "read_yaml", "describe", "unique_key_loader", "yaml_problem"]


class _Bad(Exception):
    """A type error at `field`; turned into the caller's error class with the file."""

    def __init__(self, field: str | None, message: str):
        super().__init__(message)
        self.field, self.message = field, message


@functools.lru_cache(maxsize=None)
def _hints(cls) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _join(prefix: str | None, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def _is_union(tp) -> bool:
    return typing.get_origin(tp) in (Union, types.UnionType)


def describe(tp) -> str:
    """What a value of type `tp` looks like in YAML, for messages ("an integer or null")."""
    if tp is type(None):
        return "null"
    if tp is bool:
        return "true or false"
    if tp is int:
        return "an integer"
    if tp is float:
        return "a number"
    if tp is str:
        return "a string"
    if tp is Any:
        return "anything"
    if _is_union(tp):
        args = typing.get_args(tp)
        parts = [describe(a) for a in args if a is not type(None)]
        if type(None) in args:
            parts.append("null")
        return " or ".join(parts)
    origin = typing.get_origin(tp)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(tp))
    if origin in (tuple, list) or tp in (tuple, list):
        args = typing.get_args(tp)
        if origin is tuple and args and args[-1] is not Ellipsis:
            return f"a list of {len(args)} items"
        return "a list"
    if origin is dict or tp is dict or (isinstance(tp, type) and issubclass(tp, Mapping)):
        return "a mapping"
    if dataclasses.is_dataclass(tp):
        return "a mapping"
    return f"a {getattr(tp, '__name__', tp)}"


def _convert(tp, value, where: str | None, ctx: dict):
    """`value` checked against `tp` (and converted: lists to tuples, nested mappings to
    dataclasses when loading); raises `_Bad` naming `where`."""
    load, coerce = ctx["load"], ctx["coerce"]
    if tp is Any:
        return value
    if tp is type(None):
        if value is None:
            return None
        raise _Bad(where, f"expected null, got {value!r}")
    if _is_union(tp):
        args = typing.get_args(tp)
        if value is None:
            if type(None) in args:
                return None
            raise _Bad(where, f"expected {describe(tp)}, got None")
        others = [a for a in args if a is not type(None)]
        if len(others) == 1 and not _is_scalar(others[0]):
            return _convert(others[0], value, where, ctx)  # its own, more precise message
        for a in others:
            try:
                return _convert(a, value, where, ctx)
            except _Bad:
                continue
        raise _Bad(where, f"expected {describe(tp)}, got {value!r}")
    if tp is bool:
        if isinstance(value, bool):
            return value
        raise _Bad(where, f"expected true or false, got {value!r}")
    if tp is int:
        if isinstance(value, numbers.Integral) and not isinstance(value, bool):
            return int(value) if load else value
        raise _Bad(where, f"expected an integer, got {value!r}")
    if tp is float:
        if isinstance(value, numbers.Real) and not isinstance(value, bool):
            return float(value) if (load and coerce) else value
        raise _Bad(where, f"expected a number, got {value!r}")
    if tp is str:
        if isinstance(value, str):
            return value
        raise _Bad(where, f"expected a string, got {value!r}")
    origin = typing.get_origin(tp)
    if origin is Literal:
        if value in typing.get_args(tp):
            return value
        raise _Bad(where, f"expected {describe(tp)}, got {value!r}")
    if origin in (tuple, list) or tp in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise _Bad(where, f"expected {describe(tp)}, got {value!r}")
        args = typing.get_args(tp)
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise _Bad(where, f"expected a list of {len(args)} items, got {len(value)}: {list(value)!r}")
            items = [_convert(a, v, f"{where}[{i}]", ctx) for i, (a, v) in enumerate(zip(args, value))]
        else:
            item = args[0] if args else Any
            items = [_convert(item, v, f"{where}[{i}]", ctx) for i, v in enumerate(value)]
        return (list(items) if (origin is list or tp is list) else tuple(items)) if load else value
    if origin is dict or tp is dict:
        if not isinstance(value, Mapping):
            raise _Bad(where, f"expected a mapping, got {value!r}")
        kt, vt = (typing.get_args(tp) or (Any, Any))
        return {_convert(kt, k, where, ctx): _convert(vt, v, _join(where, str(k)), ctx)
                for k, v in value.items()} if load else value
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if load and value is None:  # an empty YAML section: the defaults
            value = {}
        if load and isinstance(value, Mapping):
            return load_dataclass(tp, value, ctx["file"], where, error=ctx["error"], coerce=coerce,
                                  unknown=ctx["unknown"], base=ctx.pop("base_value", None))
        raise _Bad(where, f"expected a mapping of {tp.__name__} fields, got {value!r}")
    if isinstance(tp, type):
        if isinstance(value, tp):
            return value
        raise _Bad(where, f"expected {describe(tp)}, got {value!r}")
    return value  # an annotation this checker does not know: taken as it is


def _is_scalar(tp) -> bool:
    return tp in (bool, int, float, str) or typing.get_origin(tp) is Literal


def load_dataclass(cls, data: Mapping | None, file: str | Path | None = None, prefix: str | None = None, *,
                   error: type[Exception] = OccRWKVError, coerce: bool = False, unknown: str = "unknown field",
                   base: Any = None):
    """A `cls` instance from `data` (see the module doc). `base`: an instance whose values the
    fields that `data` leaves out keep (and whose nested dataclasses partial mappings update);
    `coerce`: store YAML integers of float fields as floats; `unknown`: the message for an
    unknown field."""
    file = str(file) if file else None
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise error(file, prefix or None, f"expected a mapping, got {data!r}")
    hints = _hints(cls)
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    values = {}
    for key, value in data.items():
        name = _join(prefix, str(key))
        if key not in names:
            raise error(file, name, unknown)
        ctx = {"load": True, "coerce": coerce, "file": file, "error": error, "unknown": unknown}
        if base is not None and dataclasses.is_dataclass(getattr(base, key)):
            ctx["base_value"] = getattr(base, key)
        try:
            values[key] = _convert(hints[key], value, name, ctx)
        except _Bad as bad:
            raise error(file, bad.field, bad.message) from None
    try:
        return dataclasses.replace(base, **values) if base is not None else cls(**values)
    except error as err:  # the dataclass's own checks: name the file
        if file and not getattr(err, "file", None):
            raise error(file, getattr(err, "field", None), getattr(err, "message", str(err))) from None
        raise
    except TypeError as err:  # a required field left out
        raise error(file, prefix or None, str(err)) from None


def check_types(obj, prefix: str | None = None, error: type[Exception] = OccRWKVError) -> None:
    """Raise `error(None, "prefix.field", message)` for the first field of the dataclass
    instance `obj` whose value does not match its annotation (nested dataclasses must be
    instances: they checked themselves)."""
    hints = _hints(type(obj))
    ctx = {"load": False, "coerce": False, "file": None, "error": error, "unknown": "unknown field"}
    for f in dataclasses.fields(obj):
        try:
            _convert(hints[f.name], getattr(obj, f.name), _join(prefix, f.name), ctx)
        except _Bad as bad:
            raise error(None, bad.field, bad.message) from None


@functools.lru_cache(maxsize=None)
def unique_key_loader():
    """(UniqueKeyLoader, DuplicateKeyError): a `yaml.SafeLoader` subclass that refuses a key
    given twice in one mapping (plain YAML keeps the last one silently), raising
    `DuplicateKeyError` (a `yaml.YAMLError` with `.key` and `.mark`). Built on first use, so
    that importing this module does not import yaml. World, experiment, trial, model and
    training files all load through it."""
    import yaml

    class DuplicateKeyError(yaml.YAMLError):
        def __init__(self, key, mark):
            super().__init__(f"duplicate key {key!r}")
            self.key, self.mark = key, mark

    class UniqueKeyLoader(yaml.SafeLoader):
        def construct_mapping(self, node, deep=False):
            seen = set()
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":  # `<<: *anchor` may override what it merges
                    continue
                key = self.construct_object(key_node, deep=True)
                if not isinstance(key, (str, int, float, bool)):
                    continue
                if key in seen:
                    raise DuplicateKeyError(key, key_node.start_mark)
                seen.add(key)
            return super().construct_mapping(node, deep=deep)

    return UniqueKeyLoader, DuplicateKeyError


def yaml_problem(err: Exception) -> str:
    """One line for a `yaml.YAMLError`: "malformed YAML at line L, column C: problem" (PyYAML's
    own `str()` spans several lines, with the offending text quoted)."""
    mark = getattr(err, "problem_mark", None)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
    problem = getattr(err, "problem", None) or (str(err).splitlines() or [type(err).__name__])[0]
    return f"malformed YAML{where}: {problem}"


def read_yaml(path: str | Path, error: type[Exception] = OccRWKVError) -> Any:
    """The document in the YAML file at `path` (None for an empty file); an unreadable file,
    malformed YAML or a key given twice raise `error(path, None or the key, one line)`."""
    import yaml

    loader, duplicate = unique_key_loader()
    try:
        return yaml.load(Path(path).read_text(encoding="utf-8"), Loader=loader)  # noqa: S506 (a SafeLoader)
    except OSError as err:
        raise error(str(path), None, f"cannot read: {err.strerror or err}") from None
    except UnicodeDecodeError:
        raise error(str(path), None, "not a UTF-8 text file") from None
    except duplicate as err:
        raise error(str(path), str(err.key), f"duplicate key at line {err.mark.line + 1} "
                                             "(YAML would keep the last one silently)") from None
    except yaml.YAMLError as err:
        raise error(str(path), None, yaml_problem(err)) from None
