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

from occnav.errors import OccNavError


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
    except OccNavError as err:
        print(f"occnav {args.command}: error: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print(f"occnav {args.command}: interrupted", file=sys.stderr)
        return 130
    return int(rc or 0)


if __name__ == "__main__":
    sys.exit(main())
