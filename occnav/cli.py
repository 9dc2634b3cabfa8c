"""The `occnav` command: thin argument parsing over library functions.

Each subcommand lives in `occnav/commands/<name>.py` and exposes
`register(subparsers)`, which adds its parser and sets `func=run(args)`. Keeping one
file per command means the library stays importable without the CLI and each
command's parsing sits next to nothing else.
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from occnav.errors import OccNavError, error_line

# The error family: one base per package (see occnav/errors.py). The other packages' bases are
# looked up only once their module is loaded: an error of a package never imported cannot have
# been raised, and `occnav --help` stays free of torch and OMPL.
_FAMILY = (("occrwkv.errors", "OccRWKVError"), ("planners.api", "PlannerError"))


def library_errors() -> tuple[type[Exception], ...]:
    """The typed errors the library raises (loaded so far): each is one line and exit 2."""
    bases = [OccNavError]
    for module, name in _FAMILY:
        loaded = sys.modules.get(module)
        if loaded is not None and hasattr(loaded, name):
            bases.append(getattr(loaded, name))
    return tuple(bases)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="occnav",
        description="Perception-aware navigation benchmark for aerial-ground robots.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    import occnav.commands as commands

    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"occnav.commands.{info.name}")
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        rc = args.func(args)
    except KeyboardInterrupt:
        print(f"occnav {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as err:
        if not isinstance(err, library_errors()):
            raise  # a bug: keep the traceback
        line = error_line(getattr(err, "file", None), getattr(err, "field", None), getattr(err, "message", str(err)))
        print(f"occnav {args.command}: error: {line}", file=sys.stderr)
        return int(getattr(err, "exit_code", 2))
    return int(rc or 0)


if __name__ == "__main__":
    sys.exit(main())
