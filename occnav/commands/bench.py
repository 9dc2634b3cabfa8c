"""`occnav bench`: the benchmark sweep (Table III analog); prints the table at the end."""
from __future__ import annotations

import dataclasses


def register(subparsers) -> None:
    p = subparsers.add_parser("bench", help="run the navigation benchmark (default: experiments/table3.yaml)",
                              description="Worlds x seeds x perception modules; rows in OUT/trials.jsonl, "
                                          "tables and plots in OUT.")
    p.add_argument("experiment", nargs="?", default=None, help="experiment YAML (default: experiments/table3.yaml)")
    p.add_argument("--worlds", nargs="+", default=None, help="world files or FAMILY:SEED (replace the experiment's)")
    p.add_argument("--perception", default=None, help="comma-separated modules (replace the experiment's)")
    p.add_argument("--trials", type=int, default=None, help="trials (seeds) per world")
    p.add_argument("--seed", type=int, default=None, help="first trial seed")
    p.add_argument("--checkpoint", action="append", default=[], metavar="NAME=FILE",
                   help="checkpoint of a module, e.g. occrwkv=path.pt (repeatable)")
    p.add_argument("--out", default="results/table3")
    p.add_argument("--workers", type=int, default=None, help="processes (default: CPU count; 0: in this process)")
    p.add_argument("--backend", choices=("pool", "ray"), default="pool")
    p.add_argument("--resume", action="store_true",
                   help="skip trials already in OUT/trials.jsonl; error rows run again")
    errs = p.add_mutually_exclusive_group()
    errs.add_argument("--keep-errors", action="store_true", help="with --resume: keep every error row")
    errs.add_argument("--keep-trial-errors", action="store_true",
                      help="with --resume: run again only trials whose worker died, keep those that raised")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=run)


def run(args) -> int:
    from occnav.bench import check_out_dir, check_seed, check_workers, load_experiment, run_bench
    from occnav.errors import ConfigError

    # the flags first: nothing may start on a sweep that cannot write its rows
    check_workers(args.workers)
    if args.seed is not None:
        check_seed(args.seed)
    for flag, on in (("--keep-errors", args.keep_errors), ("--keep-trial-errors", args.keep_trial_errors)):
        if on and not args.resume:
            raise ConfigError(None, flag, "only means something with --resume")
    check_out_dir(args.out)  # creates nothing: a bad experiment below leaves no folder behind
    exp = load_experiment(args.experiment)
    changes = {}
    if args.worlds:
        changes["worlds"] = tuple(args.worlds)
    if args.perception:
        changes["perception"] = tuple(p.strip() for p in args.perception.split(",") if p.strip())
    if args.trials is not None:
        if args.trials < 1:
            raise ConfigError(None, "--trials", "must be at least 1")
        changes["trials_per_world"] = args.trials
    if args.seed is not None:
        changes["seed"] = args.seed
    if args.checkpoint:
        ck = dict(exp.checkpoints)
        for item in args.checkpoint:
            name, sep, path = item.partition("=")
            if not sep:
                raise ConfigError(None, "--checkpoint", f"expected NAME=FILE, got {item!r}")
            ck[name] = path
        changes["checkpoints"] = tuple(sorted(ck.items()))
    exp = dataclasses.replace(exp, **changes)
    import sys

    run_bench(exp, args.out, workers=args.workers, backend=args.backend, resume=args.resume,
              report=False, progress=not args.no_progress,
              rerun_errors="none" if args.keep_errors else "infrastructure" if args.keep_trial_errors else "all")
    from occnav.report import build_report, is_error, load_rows

    print(build_report(args.out, plots=not args.no_plots))
    print(f"rows: {args.out}/trials.jsonl; tables and plots: {args.out}/")
    # every error row in the file, not only this call's: a resume that kept them is not done
    rows = load_rows(f"{args.out}/trials.jsonl")
    errors = sum(1 for r in rows if is_error(r))
    if errors:
        print(f"occnav bench: {errors} of {len(rows)} trials ended in an error (see the 'error' field "
              f"of their rows in {args.out}/trials.jsonl; --resume runs them again)", file=sys.stderr)
        return 1
    return 0
