"""Typed errors that the CLI turns into one line and a non-zero exit.

A library function raises one of these with the file and the field at fault; only
`occnav.cli` prints them. Anything else that escapes is a bug and keeps its traceback.
"""
from __future__ import annotations


class OccNavError(Exception):
    """Base class: `str(err)` is the whole line the user sees."""

    exit_code = 2


class ConfigError(OccNavError):
    """A bad config, world file, experiment file or checkpoint; names file and field."""

    def __init__(self, file: str | None, field: str | None, message: str):
        self.file, self.field, self.message = file, field, message
        where = ": ".join(p for p in (str(file) if file else None, field) if p)
        super().__init__(f"{where}: {message}" if where else message)
