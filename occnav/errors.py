"""Typed errors that the CLI turns into one line and a non-zero exit.

A library function raises one of these with the file and the field at fault; only
`occnav.cli` prints them. Anything else that escapes is a bug and keeps its traceback.

The error family, one base per package, each with `.file`, `.field`, `.message` and a one-line
`str()`: `OccNavError` here, `occrwkv.errors.OccRWKVError` (TrainingDiverged,
TrainingSetupError, ModelConfigError, CheckpointError, SSCDataError, DeviceError) and
`planners.api.PlannerError`. `occnav.cli` catches all three in one place.
"""
from __future__ import annotations

import os


# The same few lines as occrwkv/errors.py on purpose: importing them from there would run
# occrwkv/__init__.py, which imports torch, and `import occnav` must stay light.
def error_line(file: str | os.PathLike | None, field: str | None, message: str) -> str:
    """"FILE: FIELD: message", leaving out the parts that are not set."""
    where = ": ".join(p for p in (str(file) if file else None, field) if p)
    return f"{where}: {message}" if where else message


def _rebuild(cls, file, field, message):
    err = cls.__new__(cls)
    OccNavError.__init__(err, file, field, message)
    return err


class OccNavError(Exception):
    """Base class: `str(err)` is the whole line the user sees (after "occnav CMD: error: ")."""

    exit_code = 2

    def __init__(self, file: str | os.PathLike | None, field: str | None, message: str):
        self.file = str(file) if file else None
        self.field, self.message = field, message
        super().__init__(error_line(self.file, field, message))

    def __reduce__(self):  # picklable across processes (bench workers)
        return _rebuild, (type(self), self.file, self.field, self.message)


class ConfigError(OccNavError):
    """A bad config, world file, experiment file or checkpoint; names file and field."""
