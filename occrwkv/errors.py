"""The one error family of `occrwkv`: every typed error it raises derives from `OccRWKVError`.

Each carries `.file`, `.field` and `.message` (any may be None but the message), and `str()`
is the one line "FILE: FIELD: message" (the parts that are set). A caller that shows errors to
a person (`occnav.cli`) catches the base class once instead of each type. Stdlib only: no torch.
"""
from __future__ import annotations

import os


def error_line(file: str | os.PathLike | None, field: str | None, message: str) -> str:
    """"FILE: FIELD: message", leaving out the parts that are not set."""
    where = ": ".join(p for p in (str(file) if file else None, field) if p)
    return f"{where}: {message}" if where else message


def _rebuild(cls, file, field, message):
    err = cls.__new__(cls)
    OccRWKVError.__init__(err, file, field, message)
    return err


class OccRWKVError(Exception):
    """Base class; subclasses keep their own constructor signatures."""

    exit_code = 2

    def __init__(self, file: str | os.PathLike | None = None, field: str | None = None, message: str = ""):
        self.file = str(file) if file else None
        self.field, self.message = field, message
        super().__init__(error_line(self.file, field, message))

    def __reduce__(self):  # picklable across processes whatever the subclass's signature
        return _rebuild, (type(self), self.file, self.field, self.message)
