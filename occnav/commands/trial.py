"""`occnav trial`: one navigation trial, its metrics, trajectory and a top-view plot."""
from __future__ import annotations

import json


def register(subparsers) -> None:
    p = subparsers.add_parser("trial", help="run one navigation trial",
                              description="Run one trial (world, perception module, seed) and write metrics.json, "
                                          "trajectory.csv and trajectory.png into --out.")
    p.add_argument("--world", required=True, help="world file, or FAMILY:SEED for a generated world")
    p.add_argument("--perception", default="none", help="none, sconet, occrwkv, oracle, oracle:recall=R,fp=F, oracle-seen or pkg.mod:Class")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--checkpoint", default=None, help="model checkpoint (default: the shipped one)")
    p.add_argument("--device", default="cpu",
                   help="where a network module runs: cpu (default), cuda[:N], or auto (GPU if present); "
                        "the row records it as perception_device")
    p.add_argument("--config", default=None, help="trial config YAML (TrialConfig fields, or a 'trial:' mapping)")
    p.add_argument("--set", action="append", default=[], metavar="trial.FIELD=VALUE", dest="overrides",
                   help="change one setting of the config (YAML value; repeatable), as occnav bench --set")
    p.add_argument("--animate", action="store_true",
                   help="also write replay.gif: the top view over time (observed and predicted voxels, the "
                        "current plan, driven and flown segments)")
    p.add_argument("--animate-every", type=float, default=0.5, metavar="S", help="sim seconds per replay frame")
    p.add_argument("--plan-log", action="store_true",
                   help="write OUT/plan_log.txt: one line per planning decision (where, why, the new path's"
                        " first waypoints, kept or replaced), and each path the new map invalidated")
    p.set_defaults(func=run)


def run(args) -> int:
    from occnav.bench import check_checkpoint, check_device, check_out_dir, check_seed, override_trial
    from occnav.trial import TrialConfig, simulate, write_trial_outputs

    # before the simulation: a result that cannot be written would be lost at the last step
    check_seed(args.seed)
    device = check_device(args.device)
    check_checkpoint(args.perception, args.checkpoint)
    check_out_dir(args.out)
    config = TrialConfig.from_yaml(args.config) if args.config else TrialConfig()
    if args.overrides:
        config = override_trial(config, args.overrides)
    if args.animate and not args.animate_every > 0:
        from occnav.errors import ConfigError

        raise ConfigError(None, "--animate-every", f"must be > 0, got {args.animate_every}")
    from contextlib import nullcontext
    from pathlib import Path

    # written as the trial goes (line-buffered), so that a trial that dies keeps its log
    if args.plan_log:
        Path(args.out).mkdir(parents=True, exist_ok=True)
    with (open(Path(args.out) / "plan_log.txt", "w", buffering=1, encoding="utf-8") if args.plan_log
          else nullcontext()) as plan_log:
        result = simulate(args.world, args.perception, args.seed, config, checkpoint=args.checkpoint,
                          log=(lambda line: plan_log.write(line + "\n")) if plan_log else None,
                          record_s=args.animate_every if args.animate else None, device=device)
    write_trial_outputs(result, args.out)
    if args.animate:
        from occnav.report import animate_trial

        animate_trial(result, Path(args.out) / "replay.gif")
    r = result.row
    keys = ("status", "movement_time_s", "energy_j", "fly_fraction", "path_length_m", "replans", "min_clearance_m")
    print(json.dumps({k: r[k] for k in keys}))
    return 0 if r["success"] else 1
