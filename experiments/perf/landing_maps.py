"""Build time of the planner's three maps on a trial's own request: the inflation, the landing
guard's map and the observed-landing map (README, performance section).

    .venv/bin/python experiments/perf/landing_maps.py [--world wall-pillars:503 --seed 1 --until 40]

Runs the held-out experiment's trial settings for `--until` sim seconds, keeps the last plan
request, and prints the median of `--runs` builds of each map.
"""
from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

import occnav.trial.replanning as replanning
from occnav.trial import loop
from occnav.trial.config import TrialConfig
from planners import InflatedGrid


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="wall-pillars:503")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--until", type=float, default=40.0, help="sim seconds of the trial to run")
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--config", default="experiments/table3_heldout.yaml")
    args = ap.parse_args(argv)
    cfg = dataclasses.replace(TrialConfig.from_yaml(args.config), time_limit_s=args.until)
    requests = []
    real = replanning.plan

    def recording(req, grid=None):
        requests.append(req)
        return real(req, grid=grid)

    replanning.plan = recording
    loop.simulate(args.world, "none", args.seed, cfg)
    req = requests[-1]
    print(f"{args.world} seed {args.seed}: last of {len(requests)} requests, grid {req.grid.shape}")
    for name, build in (("inflation", InflatedGrid.from_request), ("guard", InflatedGrid.for_landings),
                        ("observed", InflatedGrid.for_observed_landings)):
        times = []
        for _ in range(args.runs):
            t0 = time.perf_counter()
            build(req)
            times.append(time.perf_counter() - t0)
        print(f"{name:10s} {1e3 * float(np.median(times)):.2f} ms (median of {args.runs})")


if __name__ == "__main__":
    main()
