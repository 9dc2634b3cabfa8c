"""`occnav report DIR`: rebuild tables and plots from DIR/trials.jsonl."""
from __future__ import annotations


def register(subparsers) -> None:
    p = subparsers.add_parser("report", help="rebuild the benchmark tables and plots from DIR/trials.jsonl")
    p.add_argument("dir", help="benchmark output directory")
    p.add_argument("--no-plots", action="store_true")
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    from occnav.errors import ConfigError
    from occnav.report import build_report

    from occnav.bench import check_out_dir

    if not (Path(args.dir) / "trials.jsonl").is_file():
        raise ConfigError(str(Path(args.dir) / "trials.jsonl"), None, "no such file (run occnav bench first)")
    check_out_dir(args.dir, "DIR")  # the tables and plots are written next to the rows
    print(build_report(args.dir, plots=not args.no_plots))
    return 0
