"""`occnav compare BASE NEW`: the same trials before and after a change, row by row."""
from __future__ import annotations


def register(subparsers) -> None:
    p = subparsers.add_parser("compare", help="compare two runs of the same trials row by row (what a change did)")
    p.add_argument("base", help="the run before the change: a benchmark directory or its trials.jsonl")
    p.add_argument("new", help="the run after it")
    p.add_argument("--by", action="append", default=[], choices=("family", "seed"),
                   help="also the table split by this row field (repeatable)")
    p.add_argument("--changed", action="store_true", help="also list every pair whose outcome changed")
    p.set_defaults(func=run)


def _rows_path(arg: str):
    from pathlib import Path

    from occnav.errors import ConfigError

    path = Path(arg)
    if path.is_dir():
        path = path / "trials.jsonl"
    if not path.is_file():
        raise ConfigError(str(path), None, "no such file (a benchmark directory or its trials.jsonl)")
    return path


def run(args) -> int:
    from occnav.compare import compare_by, compare_rows, format_changed, format_comparison, format_table
    from occnav.errors import ConfigError
    from occnav.report import load_rows_or_fail

    base_path, new_path = _rows_path(args.base), _rows_path(args.new)
    base, new = load_rows_or_fail(base_path), load_rows_or_fail(new_path)
    summary, only_base, only_new = compare_rows(base, new)
    if not summary:
        raise ConfigError(str(new_path), None,
                          "no (world, seed, perception) in common with the base run: not the same trials")
    print(format_comparison(summary, only_base, only_new), end="")
    for field in args.by:
        print(f"\nby {field}:\n" + format_table(compare_by(base, new, field)), end="")
    if args.changed:
        print("\nchanged pairs:\n" + format_changed(base, new), end="")
    return 0
