"""`occnav world check|render|generate`: thin wrappers over occnav.world."""
from __future__ import annotations

import argparse
import sys

from occnav.errors import ConfigError


def register(subparsers) -> None:
    p = subparsers.add_parser("world", help="check, render and generate world files")
    sub = p.add_subparsers(dest="world_command", metavar="ACTION", required=True)

    c = sub.add_parser("check", help="validate world files (prints OK or one error line per file)")
    c.add_argument("files", nargs="+", metavar="FILE")
    c.set_defaults(func=_check)

    r = sub.add_parser("render", help="draw a top view PNG")
    r.add_argument("file", metavar="FILE", help="world YAML file or FAMILY:SEED (generated)")
    r.add_argument("--out", required=True, metavar="PNG")
    r.set_defaults(func=_render)

    from occnav.world.generate import FAMILIES

    g = sub.add_parser("generate", help="write a generated world")
    g.add_argument("family", choices=FAMILIES, metavar="FAMILY", help=f"one of: {', '.join(FAMILIES)}")
    g.add_argument("--seed", type=int, required=True)
    g.add_argument("--out", required=True, metavar="FILE")
    g.add_argument("--name", help="world name (default FAMILY-SEED)")
    g.set_defaults(func=_generate)


def _check(args: argparse.Namespace) -> int:
    from occnav.world.spec import load_world, world_warnings

    bad = 0
    for path in args.files:
        try:
            spec = load_world(path)
        except ConfigError as err:
            print(f"occnav world: error: {err}", file=sys.stderr)
            bad += 1
            continue
        # on stdout with the OK: a warning is not an error (worlds/empty.yaml is meant to be empty)
        warn = "".join(f"; warning: {w}" for w in world_warnings(spec))
        print(f"{path}: OK ({spec.name}, {len(spec.objects)} objects{warn})")
    return ConfigError.exit_code if bad else 0


def _render(args: argparse.Namespace) -> int:
    from occnav.bench import check_out_file
    from occnav.trial import resolve_world
    from occnav.world.render import render_world

    check_out_file(args.out)
    out = render_world(resolve_world(args.file), args.out)
    print(out)
    return 0


def _generate(args: argparse.Namespace) -> int:
    import dataclasses

    from occnav.bench import check_out_file, check_seed
    from occnav.world.generate import generate
    from occnav.world.spec import save_world

    check_seed(args.seed)
    if args.name is not None and not args.name.strip():  # a world file must have a name to load again
        raise ConfigError(None, "--name", f"must be a non-empty world name, got {args.name!r}")
    check_out_file(args.out)
    spec = generate(args.family, args.seed)
    if args.name is not None:
        spec = dataclasses.replace(spec, name=args.name)
    save_world(spec, args.out)
    print(f"{args.out}: {spec.name}, {len(spec.objects)} objects")
    return 0
