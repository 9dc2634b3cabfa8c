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
    p.add_argument("--set", action="append", default=[], metavar="trial.FIELD=VALUE", dest="overrides",
                   help="change one trial setting of the experiment (YAML value; repeatable), e.g. "
                        "trial.prediction_risk_j_per_m=300 or trial.map.carve_stride=1; it enters the task keys")
    p.add_argument("--out", default="results/table3")
    p.add_argument("--workers", type=int, default=None, help="processes (default: CPU count; 0: in this process)")
    p.add_argument("--backend", choices=("pool", "ray"), default="pool")
    p.add_argument("--device", default="cpu",
                   help="where network modules run: cpu (default), cuda[:N], or auto (GPU if present); "
                        "a device other than cpu enters the network trials' keys")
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
    from occnav.bench import (check_device, check_out_dir, check_perception_names, check_rows_file, check_seed,
                              check_trials, check_workers, load_experiment, override_trial, run_bench)
    from occnav.errors import ConfigError

    # the flags first: nothing may start on a sweep that cannot write its rows
    check_workers(args.workers)
    device = check_device(args.device)
    if args.seed is not None:
        check_seed(args.seed)
    if args.trials is not None:
        check_trials(args.trials)
    perception = None
    if args.perception is not None:  # "" is a flag given empty, not the experiment's modules
        perception = check_perception_names([p.strip() for p in args.perception.split(",")])
    for flag, on in (("--keep-errors", args.keep_errors), ("--keep-trial-errors", args.keep_trial_errors)):
        if on and not args.resume:
            raise ConfigError(None, flag, "only means something with --resume")
    check_out_dir(args.out)  # creates nothing: a bad experiment below leaves no folder behind
    check_rows_file(f"{args.out}/trials.jsonl")
    exp = load_experiment(args.experiment)
    changes = {}
    if args.overrides:
        changes["trial"] = override_trial(exp.trial, args.overrides)
    if args.worlds:
        changes["worlds"] = tuple(args.worlds)
    ck = dict(exp.checkpoints)
    if perception is not None:
        changes["perception"] = perception
        # the file's checkpoints of modules the flag leaves out are not given for this run
        ck = {k: v for k, v in ck.items() if k in perception}
    if args.trials is not None:
        changes["trials_per_world"] = args.trials
    if args.seed is not None:
        changes["seed"] = args.seed
    running = changes.get("perception", exp.perception)
    for item in args.checkpoint:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise ConfigError(None, "--checkpoint", f"expected NAME=FILE, got {item!r}")
        check_checkpoint_name(name, running)
        ck[name] = path
    changes["checkpoints"] = tuple(sorted(ck.items()))
    exp = dataclasses.replace(exp, **changes)
    import sys

    run_bench(exp, args.out, workers=args.workers, backend=args.backend, resume=args.resume,
              report=False, progress=not args.no_progress, device=device,
              rerun_errors="none" if args.keep_errors else "infrastructure" if args.keep_trial_errors else "all")
    from occnav.report import build_report, is_error, load_rows

    print(build_report(args.out, plots=not args.no_plots))
    print(f"rows: {args.out}/trials.jsonl; tables and plots: {args.out}/")
    # every error row in the file, not only this call's: a resume that kept them is not done
    rows = load_rows(f"{args.out}/trials.jsonl", warn=lambda message: None)  # build_report warned already
    errors = sum(1 for r in rows if is_error(r))
    if errors:
        print(f"occnav bench: {errors} of {len(rows)} trials ended in an error (see the 'error' field "
              f"of their rows in {args.out}/trials.jsonl; --resume runs them again)", file=sys.stderr)
        return 1
    return 0


def check_checkpoint_name(name: str, running) -> None:
    """`--checkpoint NAME=FILE` for a module the sweep does not run would be ignored silently."""
    from occnav.errors import ConfigError
    from occnav.perception import BUILTIN, REGISTRY

    if name in running:
        return
    if name.partition(":")[0] not in REGISTRY and ":" not in name:
        raise ConfigError(None, "--checkpoint", f"'{name}' is not a perception module "
                                                f"(one of {', '.join(BUILTIN)} or 'pkg.mod:Class')")
    raise ConfigError(None, "--checkpoint", f"'{name}' is not among the modules this sweep runs "
                                            f"({', '.join(running)}): its checkpoint would be ignored")
